"""What the terminal shows: a failing run explains itself, warnings in words with units,
100-column tables, colour only where it belongs, progress, clean ``--help``, escaped user
strings, folder arguments, ``--spawn`` without a display, and the README's Python blocks.

Every CLI test goes through ``typer.testing.CliRunner`` (stdout is not a terminal there, so
no colour and no progress unless a test makes a terminal on purpose). Scenarios are 2-4 s
variants of the template (dt = 0.01 s) or of the shipped files.
"""

from __future__ import annotations

import io
import re
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w
from typer.testing import CliRunner

import cbca
import cbca.cli
import cbca.run
from cbca import output
from cbca.cli import app
from cbca.scenario import template

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def cli(*args, env=None):
    res = runner.invoke(app, [str(a) for a in args], env=env)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        raise res.exception
    return res


def flat(text: str) -> str:
    """Whitespace runs as one space: wrapped explanations read as one line."""
    return " ".join(text.split())


def small(name: str, **top) -> dict:
    raw = tomllib.loads(template(name))
    raw["duration"] = 4.0
    raw["dt"] = 0.01
    raw.update(top)
    return raw


def write(path: Path, raw: dict | str) -> Path:
    path.write_text(raw if isinstance(raw, str) else tomli_w.dumps(raw), encoding="utf-8")
    return path


def fast_obstacle(tmp_path: Path, speed: float = 2.5) -> Path:
    """The template with the pursuer at `speed` > the eta_y = 2 m/s the vehicle assumes."""
    raw = small("fast")
    raw["agents"][1]["params"]["speed"] = speed
    return write(tmp_path / "fast.toml", raw)


def shipped(name: str) -> dict:
    return tomllib.loads((ROOT / "scenarios" / name).read_text(encoding="utf-8"))


# -- 1. a failing run explains itself ----------------------------------------------------------


def test_an_obstacle_faster_than_eta_y_says_which_check_by_how_much_and_when(tmp_path):
    p = fast_obstacle(tmp_path)
    rep = tmp_path / "r.json"
    res = cli("run", p, "--no-record", "--report", rep)
    assert res.exit_code == 1
    import json

    (s,) = json.loads(rep.read_text())["scenarios"]
    (broken,) = s["broken_assumptions"]
    assert broken["agent"] == "y" and broken["kind"] == "speed"
    top = s["max_speed"]["y"]
    assert top == pytest.approx(2.5)
    out = flat(res.stdout)
    assert "fast: FAILED, not guaranteed" in res.stdout
    # the check, the agent, the limit, the value, the excess, the time: from the terminal alone
    assert (
        f"failed speed_bounds: 'y' moved faster than eta_y = 2 m/s: up to {top:.4g} m/s "
        f"({broken['excess']:.4g} m/s over), first at t = {broken['time']:.4g} s"
    ) in out
    # and why it is not guaranteed, in words with units
    assert "warning x/y: 'y' may move at 2.5 m/s, faster than the 2 m/s assumed by 'x'" in out


def test_a_broken_assumption_without_its_check_says_why_it_is_not_guaranteed(tmp_path):
    raw = small("nocheck")
    raw["agents"][1]["params"]["speed"] = 2.5
    raw["checks"] = {"speed_bounds": False}
    res = cli("run", write(tmp_path / "nocheck.toml", raw), "--no-record")
    assert res.exit_code == 0
    assert "nocheck: ok, not guaranteed" in res.stdout
    assert (
        "broken 'y' moved faster than eta_y = 2 m/s: up to 2.5 m/s (0.5 m/s over), first at t = 0 s"
    ) in flat(res.stdout)


def test_an_entry_into_omega_gives_the_pair_the_distance_r_and_the_time(tmp_path):
    raw = shipped("violation-T0-too-large.toml")
    raw["expect"] = "pass"
    raw["name"] = "entered"
    p = write(tmp_path / "entered.toml", raw)
    rep = tmp_path / "r.json"
    res = cli("run", p, "--no-record", "--report", rep)
    assert res.exit_code == 1
    import json

    (pair,) = json.loads(rep.read_text())["scenarios"][0]["pairs"]
    d, t = pair["min_distance"], pair["min_distance_time"]
    assert (
        f"failed omega: x-pursuer came to {d:.4g} m < r = 3.75 m ({3.75 - d:.4g} m inside) "
        f"at t = {t:.4g} s"
    ) in flat(res.stdout)
    assert re.search(
        r"came to 1\.5\d* m < r = 3\.75 m \(2\.2\d* m inside\) at t = 8\.0", res.stdout
    )
    # the conditions that failed beforehand, named in words with their numbers and units
    assert (
        "x/pursuer: the avoidance radius 3.75 m is below the 15 m the smallest sampling step "
        "needs [cbca explain r-lower-bound]"
    ) in flat(res.stdout)


def test_an_expected_violation_that_did_not_happen_says_how_close_it_came(tmp_path):
    p = write(tmp_path / "calm.toml", small("calm", expect="violation"))
    res = cli("run", p, "--no-record")
    assert res.exit_code == 1
    assert re.search(
        r"failed expected a violation, but every pair stayed out of Omega: closest [\d.]+ m "
        r"to r = 3\.75 m at t = [\d.]+ s",
        flat(res.stdout),
    )


def test_design_choices_are_shown_once_per_choice(tmp_path):
    raw = small("coop")
    strategy = dict(raw["agents"][0]["strategy"])
    raw["agents"][1] = {
        "name": "y",
        "position": [-20.0, 0.0],
        "behaviour": "vehicle",
        "desired": {"type": "circle", "center": [0.0, 0.0], "radius": 20.0, "omega": -0.1},
        "strategy": strategy,
    }
    res = cli("run", write(tmp_path / "coop.toml", raw), "--no-record")
    assert res.exit_code in (0, 1), res.output
    lines = [line for line in res.stdout.splitlines() if "optimal: Theorem" in line]
    assert len(lines) == 1
    assert re.search(r"design +optimal: Theorem 4\.3 for x, y \(r = [\d.]+ m, theta = ", lines[0])


def test_warnings_are_grouped_per_condition_and_short(tmp_path):
    """swap-four: one line for the note about its six pairs, not six lines."""
    res = cli("run", ROOT / "scenarios" / "swap-four.toml", "--no-record")
    assert res.exit_code == 0
    notes = [line for line in res.stdout.splitlines() if "the theorems cover pairs" in line]
    assert len(notes) == 1
    assert "warning 4 agents: the theorems cover pairs" in flat(res.stdout)


def test_every_line_fits_100_columns_and_has_no_internal_names(monkeypatch):
    monkeypatch.chdir(ROOT)
    res = cli("run", "scenarios/", "--no-record")
    assert res.exit_code == 0
    lines = (res.stdout + res.stderr).splitlines()
    assert max(len(line) for line in lines) <= 100
    assert "cbca C3" not in res.stdout and "does not hold" not in res.stdout
    # the warning of (4.9), with its numbers and units and a pointer to the long form
    assert (
        "x/y: the chapter's sampling (4.9) may hold an observation 1.33 s; inside W the proof "
        "allows 0.55 s [cbca explain chapter-sampling-gap]"
    ) in flat(res.stdout)


def test_wide_shows_every_column(tmp_path):
    p = write(tmp_path / "s.toml", small("s"))
    narrow = cli("run", p, "--no-record")
    wide = cli("run", p, "--no-record", "--wide")
    head = next(line for line in wide.stdout.splitlines() if line.startswith("scenario "))
    for col in ("pairs", "T_k range (s)", "gamma ev", "chapter cond"):
        assert col in head and col not in narrow.stdout


def test_quiet_prints_only_what_failed(tmp_path):
    ok = write(tmp_path / "ok.toml", small("ok"))
    fast = fast_obstacle(tmp_path)
    res = cli("run", ok, "--no-record", "-q")
    assert (res.exit_code, res.stdout, res.stderr) == (0, "", "")
    res = cli("run", ok, fast, "--no-record", "--quiet")
    assert res.exit_code == 1
    assert "scenario " not in res.stdout  # no table
    assert "ok:" not in res.stdout
    assert "failed speed_bounds: 'y' moved faster than eta_y = 2 m/s" in flat(res.stdout)


def test_explain_gives_the_long_form_of_a_condition():
    res = cli("explain", "chapter_sampling_gap")
    assert res.exit_code == 0
    assert "(4.9) may hold one taken outside W for up to rho R/(eta_x + eta_y)" in flat(res.stdout)
    assert max(len(line) for line in res.stdout.splitlines()) <= 100
    assert cli("explain", "chapter-sampling-gap").stdout == res.stdout
    bad = cli("explain", "no_such_condition")
    assert bad.exit_code == 2
    assert "unknown condition 'no_such_condition'; known: " in bad.stderr
    assert "r-lower-bound" in bad.stderr


def test_structured_warnings_are_one_line_each_with_their_explain_hint():
    assert output.warning_lines([_Structured()]) == [
        "x/y: a sample may be held 1.3 s, limit 0.55 s [cbca explain chapter-gap]"
    ]


class _Structured:
    """A warning in the structured form the scenario layer gives (code, title, agents...)."""

    code = "chapter-gap"
    title = "a sample may be held too long"
    agents = ("x", "y")
    value = 1.3
    limit = 0.55
    unit = "s"
    message = "1.3 s, limit 0.55 s"

    def __str__(self) -> str:
        return "x/y: a sample may be held 1.3 s, limit 0.55 s"


# -- 2. rich: colour, progress, --version, folders, --help, user strings ----------------------


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


COLOUR = re.compile(r"\x1b\[[\d;]*;?(3[0-8]|9[0-7])[\d;]*m")  # a foreground colour


def test_colour_only_on_a_terminal_without_no_color(monkeypatch):
    monkeypatch.delenv("NO_COLOR", raising=False)
    rows = [["scenario", "result"], ["s", "FAILED"]]
    monkeypatch.setattr(sys, "stdout", _Tty())
    output.emit(output.console(), output.table(rows))
    assert COLOUR.search(sys.stdout.getvalue())
    monkeypatch.setenv("NO_COLOR", "1")  # no-color.org: no colour (bold stays)
    monkeypatch.setattr(sys, "stdout", _Tty())
    output.emit(output.console(), output.table(rows))
    assert not COLOUR.search(sys.stdout.getvalue()) and "FAILED" in sys.stdout.getvalue()
    monkeypatch.delenv("NO_COLOR")
    monkeypatch.setattr(sys, "stdout", io.StringIO())  # not a terminal: no escape codes at all
    output.emit(output.console(), output.table(rows))
    assert "\x1b[" not in sys.stdout.getvalue()


def test_a_run_off_a_terminal_has_no_escape_codes(tmp_path):
    res = cli("run", fast_obstacle(tmp_path), "--no-record")
    assert "\x1b" not in res.stdout + res.stderr


def test_a_cold_cache_shows_the_compiling_step(tmp_path, monkeypatch):
    monkeypatch.setattr(cbca.run.warm, "cache_cold", lambda loops: True)
    warmed = []
    monkeypatch.setattr(cbca.run, "warm_up", lambda loops: warmed.append(loops))
    monkeypatch.setattr(output, "_isatty", lambda stream: True)  # stderr as a terminal
    res = cli("run", write(tmp_path / "s.toml", small("s")), "--no-record")
    assert res.exit_code == 0
    assert warmed == [("pair",)]
    assert "compiling the numba core (first run only, ~15-30 s)" in res.stderr


def test_cold_cache_detection(tmp_path, monkeypatch):
    from cbca.api import simulate
    from cbca.api.examples import example_461

    simulate(example_461("corrected"), 0.01, 0.001)  # whatever the cache folder, now filled
    assert cbca.run.cache_cold() is False
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert cbca.run.cache_cold() is True


def test_progress_renders_the_runners_events(monkeypatch):
    monkeypatch.setattr(output, "_isatty", lambda stream: True)
    monkeypatch.setattr(sys, "stderr", _Tty())
    with output.Progress(enabled=True, total=2) as show:
        show.event("compiling")
        assert "compiling the numba core" in sys.stderr.getvalue()
        show.event("start", file="a.toml", name="a")
        show.event("progress", 0.5, name="a")
        show._progress.refresh()
        assert "[1/2] a" in sys.stderr.getvalue() and "50%" in sys.stderr.getvalue()
        show.event("done", name="a")
        show._progress.refresh()
        assert "[1/2] done" in sys.stderr.getvalue()
    # the same events as objects (a kind and attributes) or with a dict of details
    from types import SimpleNamespace

    monkeypatch.setattr(sys, "stderr", _Tty())
    with output.Progress(enabled=True, total=1) as show:
        show.event(SimpleNamespace(kind="start", name="b", file="b.toml"))
        show.event("progress", {"fraction": 0.25, "name": "b"})
        show._progress.refresh()
        assert "b" in sys.stderr.getvalue() and "25%" in sys.stderr.getvalue()
    off = output.Progress(enabled=False, total=1)
    with off:
        off.event("compiling")  # draws nothing, and does not fail
    assert off._progress is None


def test_run_files_events_and_an_interrupt(tmp_path, monkeypatch):
    """Against the runner's contract: ``on_event`` callbacks and a result that says it was
    interrupted, with the outcomes that finished."""
    real = cbca.run.run_files
    seen = []

    def run_files(paths, options=None, *, jobs=1, on_event=None):
        ev = cbca.run.Event
        on_event(ev("start", file=paths[0], index=0, total=len(paths)))
        on_event(ev("progress", file=paths[0], index=0, total=len(paths), fraction=0.5))
        outs = real(paths[:1], options).outcomes
        on_event(ev("done", file=paths[0], index=0, total=len(paths), outcome=outs[0]))
        seen.append(len(paths))
        return cbca.run.RunResult(outs, interrupted=signal.SIGINT)

    monkeypatch.setattr(cbca.run, "run_files", run_files)
    a = write(tmp_path / "a.toml", small("a"))
    b = write(tmp_path / "b.toml", small("b"))
    rep = tmp_path / "r.json"
    res = cli("run", a, b, "--no-record", "--report", rep)
    assert seen == [2]
    assert res.exit_code == 130
    assert res.stderr.endswith("cbca: interrupted\n")
    import json

    assert [s["name"] for s in json.loads(rep.read_text())["scenarios"]] == ["a"]


def test_version():
    res = cli("--version")
    assert (res.exit_code, res.stdout) == (0, f"cbca {cbca.__version__}\n")


def test_a_folder_runs_its_toml_files_sorted(tmp_path):
    for n in ("b", "a", "c"):
        write(tmp_path / f"{n}.toml", small(n))
    (tmp_path / "notes.txt").write_text("not a scenario")
    res = cli("run", tmp_path, "--no-record")
    assert res.exit_code == 0
    names = [line.split()[0] for line in res.stdout.splitlines()[2:5]]
    assert names == ["a", "b", "c"]
    v = cli("validate", tmp_path)
    assert v.exit_code == 0
    assert [line.split(":")[0] for line in v.stdout.splitlines()] == [
        str(tmp_path / f"{n}.toml") for n in "abc"
    ]
    empty = tmp_path / "empty"
    empty.mkdir()
    e = cli("run", empty, "--no-record")
    assert (e.exit_code, e.stderr) == (2, f"{empty}: no *.toml files in this folder\n")


COMMANDS = ["run", "validate", "design", "new", "schema", "behaviours", "explain", "sweep"]


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_help_has_plain_metavars_and_unbroken_sentences(command):
    width = 100
    res = cli(*([command] if command else []), "--help", env={"COLUMNS": str(width)})
    assert res.exit_code == 0
    text = res.stdout
    assert not re.search(r"<(list|int|float|bool|path|str|Path)", text, re.I), text
    assert "x>=" not in text and "{files}" not in text
    assert max(len(line) for line in text.splitlines()) <= width
    # the description: a line ends early only where its paragraph ends
    lines = text.splitlines()
    stop = next((i for i, line in enumerate(lines) if line.startswith("╭")), len(lines))
    body = [line.strip() for line in lines[:stop]]
    for here, nxt in zip(body, body[1:], strict=False):
        if here and nxt and not here.startswith("Usage:"):
            first = nxt.split()[0]
            assert len(here) + 1 + len(first) > width - 4, (here, nxt)


def test_design_names_every_missing_option_at_once():
    res = cli("design", "--eta-y", "2")
    assert res.exit_code == 2
    assert res.stderr == (
        "cbca design: error: missing options: --mu, --eta-x (or --kappa), --R, --T0, --rho\n"
    )
    one = cli("design", "--mu", "200", "--eta-y", "2", "--R", "10", "--T0", "0.5", "--rho", "0.8")
    assert one.stderr == "cbca design: error: --eta-x: required (or --kappa)\n"


def test_new_prints_a_hint_that_survives_the_shell(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = cli("new", "my scenario")
    assert res.exit_code == 0
    assert res.stdout == "wrote my scenario.toml; run it with: cbca run 'my scenario.toml'\n"
    assert cli("run", "my scenario.toml", "--no-record").exit_code == 0


def test_user_strings_cannot_drive_the_terminal(tmp_path):
    raw = small("x")
    raw["name"] = "\x1b[2J\x1b]0;owned\x07evil"
    raw["description"] = "\x1b[31mred"
    p = write(tmp_path / "evil.toml", raw)
    for args in (("run", p, "--no-record"), ("validate", p)):
        res = cli(*args)
        assert res.exit_code == 0, res.output
        both = res.stdout + res.stderr
        assert "\x1b" not in both and "\x07" not in both
        assert "\\x1b[2J\\x1b]0;owned\\x07evil" in both
    # in an error message that quotes the name
    raw["agents"][1]["name"] = raw["agents"][0]["name"] = "\x1b[2J"
    bad = cli("validate", write(tmp_path / "dup.toml", raw))
    assert bad.exit_code == 2 and "\x1b" not in bad.stderr and "\\x1b[2J" in bad.stderr
    assert output.safe("a\u202eb\x00c\nd") == "a\\u202eb\\x00c\\nd"


# -- 6. --spawn without a display ----------------------------------------------------------------


def test_spawn_without_a_display_fails_at_once_and_starts_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)

    def never(*a, **k):
        raise AssertionError("nothing may run or start a viewer")

    monkeypatch.setattr(cbca.run, "run_files", never)
    res = cli("run", write(tmp_path / "s.toml", small("s")), "--spawn")
    assert res.exit_code == 2
    assert res.stderr.startswith("cbca run: error: --spawn: no display to open the Rerun viewer")
    assert res.stdout == ""


def test_a_recording_error_before_the_runs_is_one_clear_line(tmp_path, monkeypatch):
    """The recorder refuses at once (contract: RecordingError naming the cause): one line,
    exit 2, no traceback."""
    import cbca.errors

    def refuse(*a, **k):
        raise cbca.errors.RecordingError("--spawn", "the Rerun viewer could not start: no display")

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(cbca.run, "run_files", refuse)
    res = cli("run", write(tmp_path / "s.toml", small("s")), "--spawn")
    assert res.exit_code == 2
    assert res.stderr == (
        "cbca run: error: --spawn: recording failed: the Rerun viewer could not start: no display\n"
    )


# -- 3. start-up: what the commands import ------------------------------------------------------


def _modules_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys; print(' '.join(sys.modules))"],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout
    return set(out.split())


def test_validate_does_not_import_numba():
    """Validation is pure Python: `cbca validate` <= 0.4 s needs numba left unimported
    (benchmarks/README.md, start-up)."""
    code = (
        "import sys\nsys.argv = ['cbca', 'validate', 'scenarios/paper-4.6.1-noncooperative.toml']"
        "\nfrom cbca.cli import main\ntry:\n    main()\nexcept SystemExit:\n    pass"
    )
    mods = _modules_after(code)
    assert "cbca.scenario" in mods  # it did validate
    assert "numba" not in mods
    assert "scipy.linalg" not in mods


def test_a_run_loads_only_what_it_needs():
    """A run of one built-in behaviour compiles or loads its kernel only
    (cbca.behaviours.kernels): the unused slots repeat its entry, no idle kernel."""
    code = (
        "from cbca.scenario import load\nfrom cbca.api import simulate\n"
        "sc = load('scenarios/paper-4.6.1-noncooperative.toml')\n"
        "simulate(sc.agents, 1.0, sc.dt)\n"
        "from cbca.behaviours import kernels\n"
        "print(' '.join('kernel:' + k for k in kernels.__dict__ if k in kernels._PLAIN))"
    )
    mods = _modules_after(code)
    assert "cbca.core.simulate" in mods
    assert {m for m in mods if m.startswith("kernel:")} == {"kernel:trajectory_kinematic"}


def test_commands_parse_their_options_without_pydantic():
    """typer's per-parameter pydantic adapters (and the pydantic import) are not needed for
    cbca's plain option types: a large share of start-up."""
    code = (
        "import sys\nsys.argv = ['cbca', 'validate', 'scenarios/paper-4.6.1-noncooperative.toml']"
        "\nfrom cbca.cli import main\ntry:\n    main()\nexcept SystemExit:\n    pass"
    )
    mods = _modules_after(code)
    assert "cbca.scenario" in mods  # it did validate
    assert not any(m == "pydantic" or m.startswith("pydantic.") for m in mods)
    assert "rerun" not in mods


def test_plain_option_types_are_still_checked(tmp_path):
    p = write(tmp_path / "s.toml", small("s"))
    for args, message in (
        (("--jobs", "0"), "must be >= 1, got 0"),
        (("--jobs", "many"), "must be an integer, got 'many'"),
        (("--record-rate", "0"), "must be >= 1e-06, got 0"),
        (("--record-rate", "fast"), "must be a number, got 'fast'"),
    ):
        res = cli("run", p, "--no-record", *args)
        assert res.exit_code == 2 and message in res.stderr, (args, res.stderr)
    ok = cli("run", p, "--no-record", "-j", "2", "--record-rate", "50")
    assert ok.exit_code == 0


def test_help_and_the_plugin_import_neither_numba_nor_rerun():
    for code in (
        "from cbca.cli import app",
        "import cbca.pytest_plugin, cbca.output",
    ):
        mods = _modules_after(code)
        assert "numba" not in mods and "rerun" not in mods, code


# -- 5. every Python block of the README runs ---------------------------------------------------


def _readme_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"^```python\n(.*?)^```", text, re.S | re.M)


def test_the_readme_shows_what_the_terminal_shows(tmp_path):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("### What the terminal shows") :]
    shown = re.search(r"^```\n(.*?)^```", section, re.S | re.M).group(1)
    res = cli("run", fast_obstacle(tmp_path), "--no-record")
    lines = res.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("fast: FAILED"))
    assert "\n".join(lines[start:]) + "\n" == shown


def test_the_readme_has_python_blocks():
    assert len(_readme_blocks()) >= 2


@pytest.mark.parametrize("k", range(len(_readme_blocks())))
def test_readme_python_block_runs(k, monkeypatch):
    monkeypatch.chdir(ROOT)
    code = _readme_blocks()[k]
    exec(compile(code, f"README.md python block {k + 1}", "exec"), {"__name__": "__readme__"})
