"""The scenario runner and its command line: `cbca run`, `validate`, `new`, `schema`, `behaviours`.

Every test drives the CLI through ``typer.testing.CliRunner`` and asserts exit codes and text
(0 every expectation met, 1 some not met or crashed, 2 some file invalid, 3 a bug in cbca).
Nothing is written outside ``tmp_path``: runs pass ``--no-record`` or ``--out tmp_path``. The
shipped scenarios run a few times per module (fixtures); everything else uses 2 s scenarios
made from the template with dt = 0.01 s (<= T0 = 0.5 s).

The sample plugin ``plugins/cbca-orbit`` must be installed (``pip install -e
plugins/cbca-orbit``, as the README and ``.ci/run`` do).
"""

from __future__ import annotations

import copy
import importlib.metadata as metadata
import json
import math
import re
import shlex
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import cbca.api
import cbca.run
from cbca.api import simulate
from cbca.api.examples import DURATION_461, DURATION_462, example_461, example_462
from cbca.behaviours.registry import ENTRY_POINT_GROUP, default_registry
from cbca.cli import app
from cbca.errors import SimulationError
from cbca.scenario import template
from cbca.scenario.schema import TABLES

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "scenarios").glob("*.toml"))
SHIPPED_REL = [f"scenarios/{p.name}" for p in SHIPPED]
BUILTIN_NAMES = ("cooperative", "pursuing", "scripted", "trajectory", "vehicle")
PLUGIN_NAMES = ("orbit", "zigzag")
BUG_HINT = "(this is a bug in cbca; --debug shows the traceback)"

#: The keys of a scenario's entry in the JSON report (the issue's list).
REPORT_KEYS = {
    "name",
    "file",
    "passed",
    "expected",
    "guaranteed",
    "min_distance",
    "min_distance_time",
    "r",
    "pairs",
    "sampling",
    "chapter_conditions_hold",
    "observations",
    "Tk_min",
    "Tk_max",
    "gamma_events",
    "max_speed",
    "max_control",
    "final_tracking_error",
    "conditions",
}
PAIR_KEYS = {"a", "b", "min_distance", "min_distance_time", "r"}
#: The summary table's columns (at most 100 characters wide; --wide shows more).
DEFAULT_COLUMNS = [
    "scenario",
    "min (m)",
    "at (s)",
    "r (m)",
    "margin",
    "obs",
    "guaranteed",
    "expected",
    "result",
]

runner = CliRunner()


# -- helpers ---------------------------------------------------------------------------------


def cli(*args: str | Path):
    """Invoke the CLI; it must end through its exit code, never an escaped exception."""
    res = runner.invoke(app, [str(a) for a in args])
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        import traceback

        tb = "".join(traceback.format_exception(res.exception))
        pytest.fail(f"cbca {' '.join(map(str, args))} raised:\n{tb}")
    assert "Traceback" not in res.output or "--debug" in args
    return res


def _no_constant(name: str):
    raise AssertionError(f"non-finite number {name} in a JSON report")


def read_json(path: Path) -> dict:
    """The report, refusing NaN and Infinity anywhere."""
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)


def small(name: str = "small", **top) -> dict:
    """The template as a 2 s scenario (dt = 0.01 s): the vehicle and its pursuer stay apart."""
    raw = tomllib.loads(template(name))
    raw["duration"] = 2.0
    raw["dt"] = 0.01
    raw.update(top)
    return raw


def given_design(raw: dict, r: float = 3.75, theta: float = 0.1) -> dict:
    s = raw["agents"][0]["strategy"]
    s["design"] = "given"
    s["r"] = r
    s["theta"] = theta
    return raw


def write(path: Path, raw: dict | str | bytes) -> Path:
    if isinstance(raw, bytes):
        path.write_bytes(raw)
    else:
        path.write_text(raw if isinstance(raw, str) else tomli_w.dumps(raw), encoding="utf-8")
    return path


def shipped(name: str) -> dict:
    return tomllib.loads((ROOT / "scenarios" / name).read_text(encoding="utf-8"))


def table_rows(stdout: str) -> dict[str, dict[str, str]]:
    """The summary table's rows by scenario name: {header: cell}. The columns are the runs
    of dashes of the line under the header."""
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("scenario "))
    assert set(lines[start + 1]) <= {"-", " "}
    spans = [m.span() for m in re.finditer(r"-+", lines[start + 1])]

    def cells(line: str) -> list[str]:
        return [line[a:b].strip() for a, b in spans]

    head = cells(lines[start])
    rows = {}
    for line in lines[start + 2 :]:
        row = dict(zip(head, cells(line), strict=True))
        if row["result"] not in ("ok", "FAILED", "ERROR", "BUG", "INVALID", "STOPPED"):
            break  # the explanations under the table
        rows[row["scenario"]] = row
    return rows


def by_name(report: dict) -> dict[str, dict]:
    return {s["name"]: s for s in report["scenarios"]}


def strip_recordings(report: dict) -> dict:
    out = copy.deepcopy(report)
    for s in out["scenarios"]:
        s.pop("recording", None)
    return out


# -- the main job: every shipped scenario ------------------------------------------------------


@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    """`cbca run scenarios/*.toml --report r.json --junit r.xml`, recordings to a tmp folder."""
    out = tmp_path_factory.mktemp("main")
    with pytest.MonkeyPatch.context() as m:
        m.chdir(ROOT)
        res = cli(
            "run",
            *SHIPPED_REL,
            "--out",
            out / "rec",
            "--report",
            out / "r.json",
            "--junit",
            out / "r.xml",
        )
    return res, out


@pytest.fixture(scope="module")
def no_record_runs(tmp_path_factory):
    """The shipped scenarios with --no-record: twice with --jobs 1, once with --jobs 2."""
    out = tmp_path_factory.mktemp("jobs")
    runs = {}
    with pytest.MonkeyPatch.context() as m:
        m.chdir(ROOT)
        for key, jobs in (("j1", "1"), ("j1-again", "1"), ("j2", "2")):
            rep = out / f"{key}.json"
            xml = out / f"{key}.xml"
            res = cli("run", *SHIPPED_REL, "--no-record", "--jobs", jobs, "--report", rep)
            res_x = None
            if key == "j2":
                res_x = cli("run", *SHIPPED_REL, "--no-record", "-j", "2", "--junit", xml)
            runs[key] = (res, read_json(rep), res_x, xml)
    return runs


def test_main_job_prints_the_table_writes_both_files_and_exits_0(main_job):
    res, out = main_job
    assert res.exit_code == 0, res.output
    rows = table_rows(res.stdout)
    names = [p.stem for p in SHIPPED]
    assert list(rows) == names  # every scenario is named `stem` in its file
    for cells in rows.values():
        assert list(cells) == DEFAULT_COLUMNS and cells["result"] == "ok", cells
    # one recording per scenario, printed after the table
    for stem in names:
        rrd = out / "rec" / f"{stem}.rrd"
        assert f"recording: {rrd}" in res.stdout
        assert rrd.stat().st_size > 0
    report = read_json(out / "r.json")
    assert report["cbca_report"] == 1 and report["exit_code"] == 0
    assert [s["file"] for s in report["scenarios"]] == SHIPPED_REL
    for s in report["scenarios"]:
        assert s["passed"] is True
        assert s["recording"] == str(out / "rec" / f"{Path(s['file']).stem}.rrd")
    suite = ET.parse(out / "r.xml").getroot()
    assert suite.tag == "testsuite"
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == (
        str(len(SHIPPED)),
        "0",
        "0",
    )
    assert [c.get("name") for c in suite.iter("testcase")] == names
    assert not list(suite.iter("failure")) and not list(suite.iter("error"))


def test_ci_runs_the_main_job():
    # README: `cbca run scenarios/*.toml --report r.json --junit r.xml`; .ci/run runs it
    # (without writing recordings, the one option it may add)
    assert "cbca run scenarios/*.toml --report r.json --junit r.xml" in (
        ROOT / "README.md"
    ).read_text(encoding="utf-8")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    jobs = [ln.strip() for ln in ci.splitlines() if ln.strip().startswith("cbca run")]
    assert len(jobs) == 1, jobs
    words = shlex.split(jobs[0])
    assert words[:3] == ["cbca", "run", "scenarios/*.toml"]
    opts = words[3:]
    assert opts[opts.index("--report") + 1].endswith(".json")
    assert opts[opts.index("--junit") + 1].endswith(".xml")
    flags = [w for w in opts if w.startswith("-")]
    assert sorted(flags) in (["--junit", "--report"], ["--junit", "--no-record", "--report"])
    assert 'python -m pip install --quiet -e ".[test]" -e plugins/cbca-orbit' in ci


def test_report_keys_and_no_nan(main_job):
    report = read_json(main_job[1] / "r.json")
    for s in report["scenarios"]:
        assert REPORT_KEYS <= set(s), REPORT_KEYS - set(s)
        assert isinstance(s["passed"], bool) and isinstance(s["guaranteed"], bool)
        assert isinstance(s["chapter_conditions_hold"], bool)
        assert s["expected"] in ("pass", "violation")
        assert s["pairs"], s["name"]
        for p in s["pairs"]:
            assert PAIR_KEYS <= set(p)
            assert p["min_distance"] >= 0 and 0 <= p["min_distance_time"] <= s["duration"]
        closest = min(s["pairs"], key=lambda p: p["min_distance"] - p["r"])
        assert (s["min_distance"], s["min_distance_time"], s["r"]) == (
            closest["min_distance"],
            closest["min_distance_time"],
            closest["r"],
        )
        assert s["sampling"] and set(s["sampling"]) <= {"chapter", "corrected", "fixed"}
        assert isinstance(s["observations"], int) and isinstance(s["gamma_events"], int)
        assert s["Tk_min"] <= s["Tk_max"]
        agents = {p["a"] for p in s["pairs"]} | {p["b"] for p in s["pairs"]}
        assert set(s["max_speed"]) == set(s["max_control"]) == agents
        assert set(s["final_tracking_error"]) <= agents
        for c in s["conditions"]:
            assert {"name", "equation", "value", "limit", "holds", "margin", "pair"} <= set(c)
    scn = by_name(report)
    assert scn["paper-4.6.1-noncooperative"]["sampling"] == ["chapter"]
    assert scn["swap-four"]["guaranteed"] is False and len(scn["swap-four"]["pairs"]) == 6
    assert scn["antagonistic-pursuer"]["guaranteed"] is True


def test_jobs_2_gives_the_output_and_report_of_jobs_1(no_record_runs):
    res1, rep1, _, _ = no_record_runs["j1"]
    res2, rep2, res2x, xml2 = no_record_runs["j2"]
    assert res1.exit_code == res2.exit_code == res2x.exit_code == 0
    assert rep2 == rep1
    assert res2.stdout == res1.stdout == res2x.stdout
    assert res2.stderr == res1.stderr  # the warnings too, in input order
    assert [c.get("name") for c in ET.parse(xml2).getroot().iter("testcase")] == [
        p.stem for p in SHIPPED
    ]


def test_runs_are_deterministic(no_record_runs, main_job):
    res_a, rep_a, _, _ = no_record_runs["j1"]
    res_b, rep_b, _, _ = no_record_runs["j1-again"]
    assert json.dumps(rep_a, sort_keys=True) == json.dumps(rep_b, sort_keys=True)
    assert res_a.stdout == res_b.stdout
    # recording does not change any result
    assert strip_recordings(read_json(main_job[1] / "r.json")) == rep_a


# -- the chapter's examples ------------------------------------------------------------------


@pytest.fixture(scope="module")
def api_examples():
    return {
        "paper-4.6.1-noncooperative": simulate(example_461("chapter"), DURATION_461, 1e-3),
        "paper-4.6.2-cooperative": simulate(example_462("chapter"), DURATION_462, 1e-3),
    }


@pytest.mark.parametrize("name", ["paper-4.6.1-noncooperative", "paper-4.6.2-cooperative"])
def test_paper_scenarios_match_the_api_examples(name, no_record_runs, api_examples):
    s = by_name(no_record_runs["j1"][1])[name]
    res = api_examples[name]
    p = res.pairs[0]
    assert s["duration"] == pytest.approx(res.times[-1], rel=1e-12)
    assert s["min_distance"] == pytest.approx(p.min_distance, rel=1e-12, abs=1e-12)
    assert s["min_distance_time"] == pytest.approx(p.min_distance_time, rel=1e-12, abs=1e-12)
    assert s["observations"] == len(res.observations)
    assert s["gamma_events"] == len(res.gamma_switches)
    assert s["Tk_min"] == pytest.approx(res.observations.T_k.min(), rel=1e-12)
    assert s["Tk_max"] == pytest.approx(res.observations.T_k.max(), rel=1e-12)
    assert s["chapter_conditions_hold"] is p.chapter_conditions_hold is True
    assert s["guaranteed"] is False  # (4.9) as printed is never called guaranteed
    assert s["passed"] is True


def test_paper_scenarios_show_what_the_chapter_shows(no_record_runs):
    scn = by_name(no_record_runs["j1"][1])
    s1 = scn["paper-4.6.1-noncooperative"]
    # Fig. 4.5: never inside Omega (r = 3.75 m); (4.9): T0 = 0.5 <= T_k <= rho R/(eta_x+eta_y)
    assert s1["r"] == 3.75 and s1["min_distance"] > 3.75
    assert 0.5 <= s1["Tk_min"] and s1["Tk_max"] == pytest.approx(0.8 * 10 / 6, rel=1e-12)
    assert s1["gamma_events"] == 0  # no (4.24) in 4.6.1
    assert s1["max_speed"]["x"] <= 4.0 * (1 + 1e-6)  # Lemma 4.1
    assert s1["max_control"]["x"] <= 400.0 * (1 + 1e-6)  # (4.2)
    s2 = scn["paper-4.6.2-cooperative"]
    # Fig. 4.9: never inside Omega (r = 3.7 m); Fig. 4.8: (4.24) breaks the deadlock
    assert s2["r"] == 3.7 and s2["min_distance"] > 3.7
    assert s2["gamma_events"] > 0
    assert max(s2["final_tracking_error"].values()) < 1e-3


# -- the plugin ------------------------------------------------------------------------------


def test_plugin_package_is_installed_and_used(tmp_path, no_record_runs):
    dist = metadata.distribution("cbca-orbit")
    eps = {ep.name: ep.value for ep in dist.entry_points if ep.group == ENTRY_POINT_GROUP}
    assert eps == {"orbit": "cbca_orbit:Orbit", "zigzag": "cbca_orbit:Zigzag"}
    # the shipped scenario with the orbit obstacle ran and kept out of Omega
    s = by_name(no_record_runs["j1"][1])["plugin-orbit"]
    assert s["passed"] and s["pairs"][0]["b"] == "satellite"
    assert s["min_distance"] > s["r"]
    # a zigzag obstacle from a scenario of ours
    raw = small("zz")
    raw["agents"][1] = {
        "name": "zig",
        "position": [-20.0, 0.0],
        "behaviour": "zigzag",
        "params": {"speed": 2.0, "heading": [0.0, 1.0], "amplitude": 1.0},
    }
    p = write(tmp_path / "zz.toml", raw)
    res = cli("run", p, "--no-record", "--report", tmp_path / "zz.json")
    assert res.exit_code == 0, res.output
    (z,) = read_json(tmp_path / "zz.json")["scenarios"]
    assert z["pairs"][0]["b"] == "zig"
    assert 1.9 < z["max_speed"]["zig"] <= 2.0 * (1 + 1e-9)


def test_behaviours_lists_builtins_and_the_plugin():
    res = cli("behaviours")
    assert res.exit_code == 0
    rows = {
        line.split()[0]: line.split()
        for line in res.stdout.splitlines()
        if line and not line.startswith(" ")
    }
    assert rows.pop("NAME") == ["NAME", "PACKAGE", "VERSION", "TYPE", "SUMMARY"]
    version = metadata.version("cbca")
    for name in BUILTIN_NAMES:
        assert rows[name][1:3] == ["cbca", version]
    for name in PLUGIN_NAMES:
        assert rows[name][1:4] == ["cbca-orbit", metadata.version("cbca-orbit"), "kinematic"]
    assert rows["vehicle"][3] == rows["cooperative"][3] == "strategy"
    assert "FAILED" not in res.stdout
    # every parameter is listed under its behaviour
    assert "    center (vector, [m], required): centre of the circle" in res.stdout
    assert "    target (agent, required): name of the agent it chases" in res.stdout


BROKEN_MODULE = 'raise RuntimeError("kaboom at import")\n'


@pytest.fixture
def broken_plugin(tmp_path, monkeypatch):
    """An installed distribution whose behaviour `boom` raises when imported."""
    root = tmp_path / "site"
    info = root / "cbcatest_broken-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: cbcatest-broken\nVersion: 0.1\n", encoding="utf-8"
    )
    (info / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\nboom = cbcatest_boom:Boom\n", encoding="utf-8"
    )
    (root / "cbcatest_boom.py").write_text(BROKEN_MODULE, encoding="utf-8")
    monkeypatch.syspath_prepend(str(root))
    default_registry.cache_clear()
    before = set(sys.modules)
    yield
    default_registry.cache_clear()
    for mod in set(sys.modules) - before:
        if mod.startswith("cbcatest_"):
            del sys.modules[mod]


BOOM_ERROR = (
    "importing 'cbcatest_boom:Boom' raised RuntimeError: kaboom at import (at cbcatest_boom.py:1)"
)


def test_broken_plugin_appears_as_failed_and_the_rest_still_list(broken_plugin):
    res = cli("behaviours")
    assert res.exit_code == 0
    lines = res.stdout.splitlines()
    assert lines[-1] == f"FAILED  boom  cbcatest-broken==0.1: {BOOM_ERROR}"
    listed = {line.split()[0] for line in lines if line and not line.startswith((" ", "FAILED"))}
    assert set(BUILTIN_NAMES + PLUGIN_NAMES) <= listed


def test_broken_plugin_fails_only_the_scenario_that_uses_it(tmp_path, broken_plugin):
    raw = small("uses-boom")
    raw["agents"][1] = {"name": "b", "position": [-20.0, 0.0], "behaviour": "boom"}
    bad = write(tmp_path / "boom.toml", raw)
    good = write(tmp_path / "good.toml", small("good"))
    res = cli("run", bad, good, "--no-record", "--report", tmp_path / "r.json")
    assert res.exit_code == 2
    installed = ", ".join(sorted(BUILTIN_NAMES + PLUGIN_NAMES))
    assert res.stderr == (
        f"{bad}: agents[1].behaviour: unknown behaviour 'boom' (installed: {installed}); a "
        f"plugin of that name failed to load: cbcatest-broken==0.1: {BOOM_ERROR}\n"
    )
    rows = table_rows(res.stdout)
    assert rows["boom"]["result"] == "INVALID" and rows["good"]["result"] == "ok"
    assert [s.get("status") for s in read_json(tmp_path / "r.json")["scenarios"]] == [
        "invalid",
        None,
    ]


# -- error classes: exact message, exit 2, for `validate` and `run` --------------------------


def assert_invalid(path: Path, expected: list[str]) -> None:
    """Both commands exit 2 with exactly these lines (prefixed `FILE`) on stderr."""
    lines = [f"{path}{e}" for e in expected]
    v = cli("validate", path)
    assert v.exit_code == 2, v.output
    assert v.stderr.splitlines() == lines
    assert v.stdout == ""
    r = cli("run", path, "--no-record")
    assert r.exit_code == 2, r.output
    assert r.stderr.splitlines() == lines
    assert table_rows(r.stdout)[path.stem]["result"] == "INVALID"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('schema = 1\nname = "x\n', ":2:10: TOML syntax error: Illegal character '\\n'"),
        ("schema = 1\nname = [1,\n", ":3:1: TOML syntax error: Invalid value (at end of document)"),
        ("schema = 1\n[a]\nb = 1\n[a]\n", ":4:3: TOML syntax error: Cannot declare ('a',) twice"),
        (b"name = '\xff'", ":1:9: TOML syntax error: not UTF-8 text (invalid start byte)"),
    ],
)
def test_toml_syntax_error_names_file_line_and_column(tmp_path, text, message):
    assert_invalid(write(tmp_path / "syntax.toml", text), [message])


def _set(raw: dict, path: tuple, value) -> dict:
    node = raw
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return raw


_DELETE = object()
_S = ("agents", 0, "strategy")
_INSTALLED = ", ".join(sorted(BUILTIN_NAMES + PLUGIN_NAMES))

# (change, given design?, expected lines after `FILE`)
ERROR_CASES = {
    "unknown key": (
        [(("durration",), 2.0)],
        False,
        [
            ": durration: unknown key (allowed: schema, name, description, duration, dt, seed, "
            "dim, record_rate, expect, deadlock, checks, agents); did you mean 'duration'?"
        ],
    ),
    "unknown nested key": (
        [((*_S, "t0"), 0.5)],
        False,
        [
            ": agents[0].strategy.t0: unknown key (allowed: mu, eta_x, kappa, R, T0, rho, "
            "eta_y, kappa_g, mu_g, sampling, period, first_sample, beyond_R, observation, combine, design, r, theta); "
            "did you mean 'T0'?"
        ],
    ),
    "wrong type": (
        [(("agents", 1, "params", "speed"), "fast")],
        False,
        [": agents[1].params.speed: must be a number, got str 'fast'"],
    ),
    "wrong type of a table": (
        [(("checks",), 3)],
        False,
        [": checks: must be a table, got int 3"],
    ),
    "missing key": (
        [(("description",), _DELETE)],
        False,
        [": description: missing (required: what the scenario shows)"],
    ),
    "missing nested key": (
        [((*_S, "mu"), _DELETE)],
        False,
        [
            ": agents[0].strategy.mu: missing (required: saturation level of ||ua|| and ||ud||; "
            "the input bound is ||u|| <= 2 mu (unit mass))"
        ],
    ),
    "r = 0": ([((*_S, "r"), 0.0)], True, [": agents[0].strategy.r: must be > 0, got 0.0"]),
    "r < 0": ([((*_S, "r"), -1.0)], True, [": agents[0].strategy.r: must be > 0, got -1.0"]),
    "r = R": (
        [((*_S, "r"), 10.0)],
        True,
        [": agents[0].strategy.r: must be < R = 10.0, got 10.0"],
    ),
    "r > R": (
        [((*_S, "r"), 12.0)],
        True,
        [": agents[0].strategy.r: must be < R = 10.0, got 12.0"],
    ),
    "rho = 0": (
        [((*_S, "rho"), 0.0)],
        False,
        [": agents[0].strategy.rho: must be in (0, 1), got 0.0"],
    ),
    "rho = 1": (
        [((*_S, "rho"), 1.0)],
        False,
        [": agents[0].strategy.rho: must be in (0, 1), got 1.0"],
    ),
    "rho > 1": (
        [((*_S, "rho"), 1.2)],
        False,
        [": agents[0].strategy.rho: must be in (0, 1), got 1.2"],
    ),
    "T0 = 0": ([((*_S, "T0"), 0.0)], False, [": agents[0].strategy.T0: must be > 0, got 0.0"]),
    "T0 < 0": ([((*_S, "T0"), -0.5)], False, [": agents[0].strategy.T0: must be > 0, got -0.5"]),
    "dt = 0": ([(("dt",), 0.0)], False, [": dt: must be > 0, got 0.0"]),
    "dt < 0": ([(("dt",), -0.01)], False, [": dt: must be > 0, got -0.01"]),
    "dt > T0": (
        [(("dt",), 0.7), (("duration",), 2.8)],
        False,
        [": dt: must be <= T0 of every strategy agent, got 0.7 > agents[0].strategy.T0 = 0.5"],
    ),
    "nan": ([(("duration",), math.nan)], False, [": duration: must be finite, got nan"]),
    "inf": ([((*_S, "mu"), math.inf)], False, [": agents[0].strategy.mu: must be finite, got inf"]),
    "-inf in a vector": (
        [(("agents", 1, "position"), [-math.inf, 0.0])],
        False,
        [": agents[1].position[0]: must be finite, got -inf"],
    ),
    "unknown behaviour": (
        [(("agents", 1, "behaviour"), "pursuit")],
        False,
        [
            f": agents[1].behaviour: unknown behaviour 'pursuit' (installed: {_INSTALLED}); "
            "did you mean 'pursuing'?"
        ],
    ),
    "behaviour given as a path": (
        [(("agents", 1, "behaviour"), "cbca.behaviours.builtin:Pursuing")],
        False,
        [
            ": agents[1].behaviour: must be the name of a registered behaviour, not a module "
            "or a path, got 'cbca.behaviours.builtin:Pursuing' (registered: "
            f"{_INSTALLED})"
        ],
    ),
    "unknown sampling law": (
        [((*_S, "sampling"), "corected")],
        False,
        [
            ": agents[0].strategy.sampling: must be one of chapter, corrected, fixed, "
            "continuous; got 'corected'; did you mean 'corrected'?"
        ],
    ),
    "starting inside Omega": (
        [(("agents", 1, "position"), [18.0, 0.0])],
        False,
        [": agents[1].position: starts 2 m from 'x', inside the Omega of 'x' (r = 3.75 m)"],
    ),
    "several errors at once": (
        [(("dt",), -0.001), ((*_S, "rho"), 1.2), (("agents", 1, "params", "speed"), "fast")],
        False,
        [
            ": dt: must be > 0, got -0.001",
            ": agents[0].strategy.rho: must be in (0, 1), got 1.2",
            ": agents[1].params.speed: must be a number, got str 'fast'",
        ],
    ),
}


@pytest.mark.parametrize("case", list(ERROR_CASES), ids=list(ERROR_CASES))
def test_invalid_scenario_names_file_and_key(tmp_path, case):
    changes, given, expected = ERROR_CASES[case]
    raw = small("bad")
    if given:
        given_design(raw)
    for path, value in changes:
        _set(raw, path, value)
    assert_invalid(write(tmp_path / "bad.toml", raw), expected)


def test_missing_file(tmp_path):
    missing = tmp_path / "nowhere.toml"
    v = cli("validate", missing)
    assert (v.exit_code, v.stderr) == (2, f"{missing}: no such file\n")
    good = write(tmp_path / "good.toml", small("good"))
    r = cli("run", missing, good, "--no-record", "--report", tmp_path / "r.json")
    assert r.exit_code == 2
    assert r.stderr == f"{missing}: no such file\n"
    assert table_rows(r.stdout)["good"]["result"] == "ok"  # the others still run
    rep = read_json(tmp_path / "r.json")  # the missing file is reported like an invalid one
    assert [(s["name"], s.get("status")) for s in rep["scenarios"]] == [
        ("nowhere", "invalid"),
        ("good", None),
    ]
    assert rep["exit_code"] == 2


def test_invalid_file_gives_2_while_the_valid_ones_run_and_are_reported(tmp_path):
    good = write(tmp_path / "good.toml", small("good"))
    raw = small("bad")
    raw["agents"][0]["strategy"]["rho"] = 1.5
    bad = write(tmp_path / "bad.toml", raw)
    fail = write(tmp_path / "fail.toml", small("fail", expect="violation"))
    rep, xml = tmp_path / "r.json", tmp_path / "r.xml"
    res = cli("run", good, bad, fail, "--no-record", "--report", rep, "--junit", xml)
    assert res.exit_code == 2  # invalid wins over a failed expectation
    assert res.stderr == f"{bad}: agents[0].strategy.rho: must be in (0, 1), got 1.5\n"
    rows = table_rows(res.stdout)
    assert [rows[n]["result"] for n in ("good", "bad", "fail")] == ["ok", "INVALID", "FAILED"]
    report = read_json(rep)
    assert report["exit_code"] == 2
    g, b, f = report["scenarios"]
    assert g["name"] == "good" and g["passed"] is True and REPORT_KEYS <= set(g)
    assert b == {
        "name": "bad",
        "file": str(bad),
        "passed": False,
        "status": "invalid",
        "error": f"{bad}: agents[0].strategy.rho: must be in (0, 1), got 1.5",
    }
    assert f["name"] == "fail" and f["passed"] is False
    suite = ET.parse(xml).getroot()
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("3", "1", "1")
    cases = {c.get("name"): c for c in suite.iter("testcase")}
    assert cases["good"].find("failure") is None and cases["good"].find("error") is None
    err = cases["bad"].find("error")
    assert err.get("type") == "invalid" and err.get("message") == b["error"]
    assert cases["fail"].find("failure") is not None


# -- warnings: shown with their margin, the run goes on --------------------------------------

WARNING_CASES = {
    "eta_x <= eta_y": (
        [((*_S, "eta_y"), 4.0), (("agents", 1, "params", "speed"), 4.0)],
        True,
        "x/y: its speed bound 4 m/s is not above the 4 m/s it assumes for the other (Theorem 4.2)",
        "x/y: its speed bound 4 m/s is not above the 4 m/s it assumes for the other (Theorem 4.2) "
        "[cbca explain eta-order]",
        0,
    ),
    "(4.5) broken": (
        [((*_S, "mu_g"), 150.0)],
        False,
        "x: its desired trajectory needs up to 100 m/s^2, more than the 50 m/s^2 left by the "
        "tracking saturation (4.5)",
        "x: its desired trajectory needs up to 100 m/s^2, more than the 50 m/s^2 left by the "
        "tracking saturation (4.5) [cbca explain desired-trajectory-bound]",
        0,
    ),
    "||xdot(0)|| > eta_x": (
        [(("agents", 0, "velocity"), [0.0, 5.0])],
        False,
        "x: it starts at 5 m/s, faster than its speed bound 4 m/s",
        "x: it starts at 5 m/s, faster than its speed bound 4 m/s [cbca explain initial-speed]",
        1,  # the run goes on, and its speed check then fails (Lemma 4.1 needs it)
    ),
    "theorem inequality": (
        [((*_S, "T0"), 2.0)],
        True,
        "x/y: the avoidance radius 3.75 m is below the 15 m the smallest sampling step needs",
        "x/y: the avoidance radius 3.75 m is below the 15 m the smallest sampling step needs "
        "[cbca explain r-lower-bound]",
        0,
    ),
}


@pytest.mark.parametrize("case", list(WARNING_CASES), ids=list(WARNING_CASES))
def test_warnings_show_the_margin_and_not_guaranteed_and_the_run_goes_on(tmp_path, case):
    changes, given, warning, shown, code = WARNING_CASES[case]
    raw = small("warned")
    if given:
        given_design(raw)
    for path, value in changes:
        _set(raw, path, value)
    p = write(tmp_path / "warned.toml", raw)
    line = f"warning: {p}: {shown} -> not guaranteed"  # in words, value and limit with units
    v = cli("validate", p)
    assert v.exit_code == 0
    assert line in v.stderr.splitlines()
    assert v.stdout == f"{p}: ok (warned, 2 agents, 2 s)\n"
    xml = tmp_path / "r.xml"
    r = cli("run", p, "--no-record", "--report", tmp_path / "r.json", "--junit", xml)
    assert r.exit_code == code, r.output
    assert r.stderr == ""  # under the table, in the explanation of the scenario
    assert f"warned: {'ok' if code == 0 else 'FAILED'}, not guaranteed" in r.stdout
    assert f"warning {shown}" in " ".join(r.stdout.split())
    row = table_rows(r.stdout)["warned"]
    assert row["guaranteed"] == "no" and row["result"] == ("ok" if code == 0 else "FAILED")
    (s,) = read_json(tmp_path / "r.json")["scenarios"]
    assert s["guaranteed"] is False
    assert warning in s["warnings"]
    assert warning in ET.parse(xml).getroot().find("testcase").find("system-out").text
    if code == 1:
        (failed,) = [c for c in s["checks"] if not c["passed"]]
        assert failed["name"] == "speed_bounds"


# -- exit 1: an expectation not met ------------------------------------------------------------


def test_expected_violation_that_did_not_happen(tmp_path):
    p = write(tmp_path / "fail.toml", small("fail", expect="violation"))
    xml = tmp_path / "r.xml"
    res = cli("run", p, "--no-record", "--report", tmp_path / "r.json", "--junit", xml)
    assert res.exit_code == 1 and res.stderr == ""
    row = table_rows(res.stdout)["fail"]
    assert (row["expected"], row["result"]) == ("violation", "FAILED")
    (s,) = read_json(tmp_path / "r.json")["scenarios"]
    failure = ET.parse(xml).getroot().find("testcase").find("failure")
    assert failure.get("message") == (
        "expected a violation, but every pair stayed out of Omega: closest "
        f"{s['min_distance']:.6g} m to r = {s['r']:g} m at t = {s['min_distance_time']:.4f} s"
    )
    assert failure.text == failure.get("message")


def test_failing_scenario_says_which_pair_came_how_close_to_which_r_and_when(tmp_path):
    raw = shipped("violation-T0-too-large.toml")
    raw["expect"] = "pass"
    raw["name"] = "entered"
    p = write(tmp_path / "entered.toml", raw)
    xml = tmp_path / "r.xml"
    res = cli("run", p, "--no-record", "--report", tmp_path / "r.json", "--junit", xml)
    assert res.exit_code == 1
    (s,) = read_json(tmp_path / "r.json")["scenarios"]
    (pair,) = s["pairs"]
    assert (pair["a"], pair["b"], pair["r"]) == ("x", "pursuer", 3.75)
    assert pair["min_distance"] < 3.75 and pair["entered_omega"] is True
    suite = ET.parse(xml).getroot()
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("1", "1", "0")
    msg = suite.find("testcase").find("failure").get("message")
    assert msg == (
        f"omega: x-pursuer came to {pair['min_distance']:.6g} m < r = 3.75 m at t = "
        f"{pair['min_distance_time']:.4f} s"
    )
    assert re.fullmatch(r"omega: x-pursuer came to 1\.5\d* m < r = 3\.75 m at t = 8\.\d{4} s", msg)
    row = table_rows(res.stdout)["entered"]
    assert row["result"] == "FAILED" and row["margin"].startswith("-2.")


def test_a_crashed_scenario_is_its_own_error_and_the_others_are_kept(tmp_path, monkeypatch):
    real = cbca.api.simulate

    def simulate_or_crash(agents, duration, dt, **kw):
        if duration == 3.0:
            raise SimulationError("non-finite state of agent 'x' at t = 1.25 s")
        return real(agents, duration, dt, **kw)

    monkeypatch.setattr(cbca.api, "simulate", simulate_or_crash)
    good = write(tmp_path / "good.toml", small("good"))
    crash = write(tmp_path / "crash.toml", small("crash", duration=3.0))
    rep, xml = tmp_path / "r.json", tmp_path / "r.xml"
    res = cli("run", good, crash, "--no-record", "--report", rep, "--junit", xml)
    assert res.exit_code == 1
    message = f"{crash}: non-finite state of agent 'x' at t = 1.25 s"
    assert res.stderr == f"error: {message}\n"
    rows = table_rows(res.stdout)
    assert rows["good"]["result"] == "ok" and rows["crash"]["result"] == "ERROR"
    assert [v for k, v in rows["crash"].items() if k not in ("scenario", "expected", "result")] == [
        "-"
    ] * 6
    g, c = read_json(rep)["scenarios"]
    assert g["passed"] is True and REPORT_KEYS <= set(g)
    assert c == {
        "name": "crash",
        "file": str(crash),
        "passed": False,
        "status": "crashed",
        "error": message,
    }
    suite = ET.parse(xml).getroot()
    assert (suite.get("failures"), suite.get("errors")) == ("0", "1")
    err = [t for t in suite.iter("testcase") if t.get("name") == "crash"][0].find("error")
    assert (err.get("type"), err.get("message"), err.text) == ("crashed", message, message)


# -- exit 3: a bug in cbca ------------------------------------------------------------------


def _boom(*args, **kwargs):
    raise RuntimeError("boom")


def test_a_bug_in_cbca_exits_3_with_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(cbca.run, "evaluate", _boom)
    p = write(tmp_path / "s.toml", small("s"))
    res = cli(
        "run", p, "--no-record", "--report", tmp_path / "r.json", "--junit", tmp_path / "r.xml"
    )
    assert res.exit_code == 3
    assert (
        res.stderr == f"cbca: internal error: {p}: internal error: RuntimeError: boom {BUG_HINT}\n"
    )
    assert "Traceback" not in res.output
    assert table_rows(res.stdout)["s"]["result"] == "BUG"
    (s,) = read_json(tmp_path / "r.json")["scenarios"]
    assert (s["status"], s["error"]) == ("bug", f"{p}: internal error: RuntimeError: boom")
    err = ET.parse(tmp_path / "r.xml").getroot().find("testcase").find("error")
    assert err.get("type") == "bug"


def test_debug_shows_the_traceback_of_a_bug(tmp_path, monkeypatch):
    monkeypatch.setattr(cbca.run, "evaluate", _boom)
    p = write(tmp_path / "s.toml", small("s"))
    res = cli("run", p, "--no-record", "--debug")
    assert res.exit_code == 3
    lines = res.stderr.splitlines()
    assert lines[0] == f"cbca: internal error: {p}: internal error: RuntimeError: boom {BUG_HINT}"
    assert lines[1] == "Traceback (most recent call last):"
    assert "in run_file" in res.stderr
    assert res.stderr.rstrip().splitlines()[-1] == "RuntimeError: boom"


def test_invalid_wins_over_a_bug_and_a_bug_over_a_failure(tmp_path, monkeypatch):
    bad = write(tmp_path / "bad.toml", small("bad", dt=-1.0))
    ok = write(tmp_path / "ok.toml", small("ok"))
    fail = write(tmp_path / "fail.toml", small("fail", expect="violation"))
    assert cli("run", ok, fail, "--no-record").exit_code == 1
    assert cli("run", ok, "--no-record").exit_code == 0
    monkeypatch.setattr(cbca.run, "evaluate", _boom)
    assert cli("run", ok, "--no-record").exit_code == 3
    assert cli("run", bad, ok, "--no-record").exit_code == 2


def test_jobs_2_equals_jobs_1_with_every_kind_of_outcome(tmp_path):
    files = [
        write(tmp_path / "a.toml", small("a")),
        write(tmp_path / "b.toml", small("b", expect="violation")),
        write(tmp_path / "c.toml", small("c", dt=0.7)),
        write(tmp_path / "d.toml", 'name = "d"\nx = [\n'),
        write(tmp_path / "e.toml", given_design(small("e"), r=3.9)),
    ]
    outs = []
    for jobs in ("1", "2"):
        rep, xml = tmp_path / f"{jobs}.json", tmp_path / f"{jobs}.xml"
        res = cli("run", *files, "--no-record", "-j", jobs, "--report", rep, "--junit", xml)
        untimed = re.sub(r' time="[0-9.]+"', "", xml.read_text())  # wall times differ
        outs.append((res.exit_code, res.stdout, res.stderr, read_json(rep), untimed))
    assert outs[0] == outs[1]
    assert outs[0][0] == 2


def test_recording_is_written_to_out(tmp_path):
    p = write(tmp_path / "rec.toml", small("rec"))
    res = cli("run", p, "--out", tmp_path / "recs", "--report", tmp_path / "r.json")
    assert res.exit_code == 0, res.output
    rrd = tmp_path / "recs" / "rec.rrd"
    assert res.stdout.splitlines()[-2:] == [
        f"recording: {rrd}",
        f"open paused at the closest approach: cbca view {rrd}",
    ]
    assert rrd.stat().st_size > 0
    assert read_json(tmp_path / "r.json")["scenarios"][0]["recording"] == str(rrd)
    res = cli("run", p, "--no-record", "--out", tmp_path / "none")
    assert "recording:" not in res.stdout and not (tmp_path / "none").exists()


def test_extreme_record_rates_run(tmp_path):
    # rate * dt underflows to 0 (5e-324) or its inverse overflows (1e-300 with dt 1e-10):
    # a valid scenario, so the run records its first and last state instead of failing
    for k, (rate, dt, duration) in enumerate(
        [(5e-324, 0.01, 2.0), (1e-300, 1e-10, 1e-8), (1e308, 0.01, 2.0)]
    ):
        p = write(
            tmp_path / f"r{k}.toml", small(f"r{k}", record_rate=rate, dt=dt, duration=duration)
        )
        res = cli("run", p, "--out", tmp_path / "rec")
        assert res.exit_code == 0, res.output
        assert (tmp_path / "rec" / f"r{k}.rrd").is_file()


# distances of agents ~1e200 m apart overflow: numpy warns in cbca.api (pair_guarantees
# called by simulate without np.errstate), reported to the lead
_OVERFLOW = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")


@_OVERFLOW
@pytest.mark.parametrize("expect", ["pass", "violation"])
def test_non_finite_distance_is_null_in_the_reports(tmp_path, expect):
    raw = small("far", expect=expect)
    raw["agents"][1]["position"] = [1e200, 0.0]
    p = write(tmp_path / "far.toml", raw)
    rep, xml = tmp_path / "r.json", tmp_path / "r.xml"
    res = cli("run", p, "--no-record", "--report", rep, "--junit", xml)
    assert res.exit_code == (0 if expect == "pass" else 1), res.output
    (s,) = read_json(rep)["scenarios"]
    assert s["min_distance"] is None and s["pairs"][0]["min_distance"] is None
    assert table_rows(res.stdout)["far"]["min (m)"] == "-"
    failure = ET.parse(xml).getroot().find("testcase").find("failure")
    if expect == "pass":
        assert failure is None
    else:
        assert failure.get("message") == (
            "expected a violation, but every pair stayed out of Omega: closest non-finite m "
            f"to r = 3.75 m at t = {s['min_distance_time']:.4f} s"
        )


def test_junit_is_well_formed_whatever_the_names(tmp_path):
    # XML 1.0 cannot carry control characters; TOML strings can
    raw = small("ctl\x1b[31m\x07 <&>", expect="violation")
    p = write(tmp_path / "ctl.toml", raw)
    xml = tmp_path / "r.xml"
    res = cli("run", p, "--no-record", "--junit", xml)
    assert res.exit_code == 1
    case = ET.parse(xml).getroot().find("testcase")
    assert case.get("name") == "ctl\\x1b[31m\\x07 <&>"
    assert case.find("failure").get("message").startswith("expected a violation")


# -- new, schema -------------------------------------------------------------------------------


def test_new_writes_a_template_that_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = cli("new", "demo")
    assert res.exit_code == 0
    assert res.stdout == "wrote demo.toml; run it with: cbca run demo.toml\n"
    text = (tmp_path / "demo.toml").read_text(encoding="utf-8")
    assert text == template("demo")
    assert tomllib.loads(text)["name"] == "demo"
    v = cli("validate", "demo.toml")
    assert v.exit_code == 0 and v.stderr == ""  # no warning: the template is guaranteed
    r = cli("run", "demo.toml", "--no-record", "--report", "r.json")
    assert r.exit_code == 0, r.output
    (s,) = read_json(tmp_path / "r.json")["scenarios"]
    assert s["passed"] and s["guaranteed"] and s["min_distance"] > s["r"]


def test_new_refuses_to_overwrite_without_force(tmp_path):
    out = tmp_path / "sub" / "mine.toml"
    assert cli("new", "mine", "-o", out).exit_code == 0
    assert out.read_text(encoding="utf-8") == template("mine")
    out.write_text("# edited\n", encoding="utf-8")
    res = cli("new", "mine", "--output", out)
    assert res.exit_code == 2
    assert res.stderr == f"{out}: exists already (use --force to overwrite)\n"
    assert out.read_text(encoding="utf-8") == "# edited\n"
    res = cli("new", "other", "-o", out, "--force")
    assert res.exit_code == 0
    assert out.read_text(encoding="utf-8") == template("other")
    assert sorted(p.name for p in out.parent.iterdir()) == ["mine.toml"]  # no temporary left


def test_schema_prints_every_key(tmp_path):
    res = cli("schema")
    assert res.exit_code == 0
    text = res.stdout
    for table in TABLES:
        for key in table.all_keys():
            path = f"{table.path}.{key.name}" if table.path else key.name
            assert f"| `{path}` |" in text, path
    # every behaviour's parameters, in its own section
    reg = default_registry()
    sections = re.split(r"^### ", text, flags=re.M)
    for name in reg.names():
        (sec,) = [s for s in sections if s.startswith(f"`{name}`\n")]
        for p in reg.get(name).params:
            assert f"| `params.{p.name}` |" in sec, (name, p.name)
    assert set(BUILTIN_NAMES + PLUGIN_NAMES) <= set(reg.names())
    res = cli("schema", "-o", tmp_path / "fmt.md")
    assert res.exit_code == 0 and res.stdout == f"wrote {tmp_path / 'fmt.md'}\n"
    assert (tmp_path / "fmt.md").read_text(encoding="utf-8") == text


# -- fuzzing: no traceback, never 3, every 2 names the line or the key ------------------------

_SEG = r'(?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*")(?:\[\d+\])*'
_KEY_PATH = rf"{_SEG}(?:\.{_SEG})*"
#: Steps a fuzzed run may take (its duration is cut to this many steps dt).
FUZZ_STEPS = 100


def _blame(path: Path) -> re.Pattern:
    """An error line naming the line and column, or the key path, at fault."""
    return re.compile(
        rf"{re.escape(str(path))}(?::\d+:\d+: TOML syntax error: \S.*|: {_KEY_PATH}: \S.*)"
    )


def check_cli(path: Path, *args: str) -> int:
    """Run a command on a fuzzed file and check the rules; return its exit code."""
    res = cli(*args)
    assert "Traceback" not in res.output
    assert res.exit_code in (0, 1, 2), res.output
    blame = _blame(path)
    # lines end at "\n" only (a "\r" inside a quoted agent name does not end one)
    errors = [ln for ln in res.stderr.split("\n") if ln and not ln.startswith("warning: ")]
    if res.exit_code == 2:
        assert errors, res.output
        for ln in errors:
            assert blame.fullmatch(ln), ln
    else:
        assert all(ln.startswith(f"error: {path}: ") for ln in errors), errors
    return res.exit_code


def _number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def shortened(raw: dict) -> dict:
    """The same document, its duration cut to FUZZ_STEPS steps when it is longer."""
    d, dt = raw.get("duration"), raw.get("dt")
    if _number(d) and _number(dt) and dt > 0 and d / dt > FUZZ_STEPS:
        return {**raw, "duration": FUZZ_STEPS * dt}
    return raw


def fuzz_file(path: Path, raw: dict | str | bytes) -> tuple[int, int] | None:
    """Validate the document as it is and run it shortened: (validate code, run code)."""
    try:
        text = raw if isinstance(raw, str | bytes) else tomli_w.dumps(raw)
        short = text if isinstance(raw, str | bytes) else tomli_w.dumps(shortened(raw))
    except (TypeError, ValueError):
        return None  # not representable in TOML
    write(path, text)
    v = check_cli(path, "validate", path)
    write(path, short)
    rep, xml = path.with_suffix(".json"), path.with_suffix(".xml")
    r = check_cli(path, "run", path, "--no-record", "--report", rep, "--junit", xml)
    (s,) = read_json(rep)["scenarios"]  # no NaN or Infinity
    assert s["passed"] is (r == 0)
    assert len(list(ET.parse(xml).getroot().iter("testcase"))) == 1
    return v, r


_WEIRD = [
    0,
    -1,
    0.0,
    -0.0,
    1e308,
    -1e308,
    5e-324,
    1e-300,
    math.nan,
    math.inf,
    -math.inf,
    2**63 - 1,
    -(2**63),
    2**70,
    "",
    "x",
    "vehicle",
    "orbit",
    "scripted",
    "fixed",
    "continuous",
    "optimal",
    "waypoints",
    [],
    {},
    True,
    [1.0],
    [1.0, 2.0, 3.0],
    [[0.0, 1.0, 2.0], [1.0, 3.0, 2.0]],
    {"a": 1},
]
_KEYS = sorted(
    {k.name for t in TABLES for k in t.all_keys()}
    | {"type", "target", "speed", "center", "radius", "waypoints"}
)
_scalars = (
    st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**63 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=10)
    | st.sampled_from(_WEIRD)
)
_SCALE = [-1.0, 0.0, 1e-9, 0.5, 1.5, 1e9, 1e300, math.inf, math.nan]


def _paths(node, prefix=()):
    if isinstance(node, dict):
        items = node.items()
    elif isinstance(node, list):
        items = enumerate(node)
    else:
        return
    for k, v in items:
        yield (*prefix, k)
        yield from _paths(v, (*prefix, k))


def _get(raw, path):
    for k in path:
        raw = raw[k]
    return raw


@st.composite
def mutations(draw, base: dict):
    """The document with 0-3 keys deleted, retyped, scaled to extremes or added."""
    raw = copy.deepcopy(base)
    for _ in range(draw(st.integers(0, 3))):
        paths = list(_paths(raw))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _get(raw, path[:-1]), path[-1]
        op = draw(st.sampled_from(["delete", "set", "scale", "add"]))
        if op == "delete":
            del parent[key]
        elif op == "set":  # a copy: _WEIRD's lists and tables must stay as they are
            parent[key] = copy.deepcopy(draw(_scalars))
        elif op == "scale":
            v = parent[key]
            if isinstance(v, int | float) and not isinstance(v, bool):
                parent[key] = v * draw(st.sampled_from(_SCALE))
        else:
            v = parent[key]
            if isinstance(v, dict):
                k = draw(st.sampled_from(_KEYS) | st.text(min_size=1, max_size=6))
                v[k] = copy.deepcopy(draw(_scalars))
    return raw


_FUZZ = settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@pytest.mark.parametrize("odd", ["\x85", "\u2028", "\x1c", "\r"])
def test_an_agent_name_with_a_line_separator_stays_on_its_error_line(tmp_path, odd):
    """Found by the fuzzer below: an agent named '0\\x85' was refused, and the error of
    another agent's target listed the names raw; the CLI then split that line at the NEL
    (str.splitlines), so its second half named no file."""
    raw = shipped("antagonistic-pursuer.toml")
    raw["agents"][0]["name"] = f"0{odd}"
    path = tmp_path / "odd.toml"
    path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    assert check_cli(path, "validate", path) == 2


@_OVERFLOW
@pytest.mark.parametrize("name", [p.name for p in SHIPPED])
def test_fuzz_mutated_shipped_scenarios(tmp_path, name):
    base = shipped(name)
    codes: list[tuple[int, int]] = []

    @_FUZZ
    @given(mutations(base))
    def check(raw):
        out = fuzz_file(tmp_path / "fuzz.toml", raw)
        if out is not None:
            codes.append(out)

    check()
    # the unmutated scenario is among the examples: some runs did simulate
    assert any(r in (0, 1) for _, r in codes), codes


_values = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.sampled_from(_KEYS) | st.text(max_size=6), inner, max_size=5)
    ),
    max_leaves=20,
)


@_OVERFLOW
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(doc=st.dictionaries(st.sampled_from(_KEYS) | st.text(max_size=8), _values, max_size=12))
def test_fuzz_random_documents(doc, fuzz_dir):
    fuzz_file(fuzz_dir / "doc.toml", doc)


@_OVERFLOW
@settings(max_examples=60, deadline=None)
@given(text=st.text(max_size=200) | st.binary(max_size=200))
def test_fuzz_random_text(text, fuzz_dir):
    fuzz_file(fuzz_dir / "text.toml", text)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def test_fuzz_blame_pattern():
    p = Path("/tmp/x/f.toml")
    blame = _blame(p)
    assert blame.fullmatch(f"{p}: agents[1].params.speed: must be a number, got str 'fast'")
    assert blame.fullmatch(f'{p}: agents[0]."two words": unknown key (allowed: name)')
    assert blame.fullmatch(f"{p}:3:1: TOML syntax error: Invalid value")
    assert not blame.fullmatch(f"{p}: cannot read: Permission denied")
    assert not blame.fullmatch("Usage: cbca run [OPTIONS] FILES...")
    assert shortened({"duration": 60.0, "dt": 1e-3})["duration"] == pytest.approx(0.1)
    assert shortened({"duration": 0.05, "dt": 1e-3})["duration"] == 0.05
