"""The pytest plugin (cbca.pytest_plugin, entry point ``pytest11``): ``pytest scenarios/`` runs
every scenario file as a test item, as pytest users expect of ``-k``, ``-x`` and
``--junitxml``, and a failure prints the same explanation as ``cbca run``.

Scenario files are 4 s variants of the template (dt = 0.01 s), written into pytester's folder.
"""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import tomli_w
from typer.testing import CliRunner

from cbca.cli import app
from cbca.scenario import template

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True, scope="module")
def _core_loaded():
    """Load the numba core (and what numba imports lazily) before the in-process runs:
    pytester removes the modules a run imported, and numba cannot register them twice.
    Hypothesis too: its plugin's summary would import (and rewrite) it again in every run."""
    import hypothesis.core  # noqa: F401

    from cbca.run import warm_up

    warm_up()


def small(name: str, **top) -> dict:
    raw = tomllib.loads(template(name))
    raw["duration"] = 4.0
    raw["dt"] = 0.01
    raw.update(top)
    return raw


def fast(name: str = "fast") -> dict:
    """The pursuer at 2.5 m/s, above the eta_y = 2 m/s the vehicle assumes: speed_bounds fails."""
    raw = small(name)
    raw["agents"][1]["params"]["speed"] = 2.5
    return raw


def put(pytester, name: str, raw: dict | str) -> Path:
    p = pytester.path / name
    p.write_text(raw if isinstance(raw, str) else tomli_w.dumps(raw), encoding="utf-8")
    return p


def flat(text: str) -> str:
    return " ".join(text.split())


def project(pytester) -> None:
    """A folder with scenarios, TOML files that are not scenarios, and a plain test."""
    put(pytester, "ok.toml", small("ok"))
    put(pytester, "fast.toml", fast())
    put(pytester, "pyproject.toml", '[project]\nname = "x"\nversion = "1"\n')
    put(pytester, "other.toml", '[[agents]]\nname = "not a scenario: no schema"\n')
    pytester.makepyfile(test_plain="def test_plain():\n    assert 1 + 1 == 2\n")


def test_collects_scenario_files_only(pytester):
    project(pytester)
    res = pytester.runpytest("--collect-only", "-q")
    ids = [line for line in res.outlines if "::" in line]
    assert sorted(ids) == ["fast.toml::fast", "ok.toml::ok", "test_plain.py::test_plain"]


def test_a_run_passes_the_good_and_fails_the_bad_with_the_explanation(pytester):
    project(pytester)
    res = pytester.runpytest()
    res.assert_outcomes(passed=2, failed=1)
    out = flat(res.stdout.str())
    assert "fast: FAILED, not guaranteed" in out
    assert (
        "failed speed_bounds: 'y' moved faster than eta_y = 2 m/s: up to 2.5 m/s (0.5 m/s over), "
        "first at t = 0 s"
    ) in out
    assert "Traceback" not in out


def test_the_failure_reads_as_cbca_run_explains_it(pytester):
    p = put(pytester, "fast.toml", fast())
    res = pytester.runpytest()
    res.assert_outcomes(failed=1)
    cli = CliRunner().invoke(app, ["run", str(p), "--no-record"])
    lines = cli.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("fast: FAILED"))
    explained = flat("\n".join(lines[start:]))
    assert explained in flat(res.stdout.str())


def test_k_selects_by_name_and_by_file_stem(pytester):
    project(pytester)
    put(pytester, "stem-differs.toml", small("named-otherwise"))
    res = pytester.runpytest("-k", "ok")
    res.assert_outcomes(passed=1, deselected=3)
    res = pytester.runpytest("-k", "named-otherwise")
    res.assert_outcomes(passed=1, deselected=3)
    res = pytester.runpytest("-k", "stem")
    res.assert_outcomes(passed=1, deselected=3)


def test_x_stops_at_the_first_failure(pytester):
    put(pytester, "a.toml", fast("a"))
    put(pytester, "b.toml", fast("b"))
    pytester.runpytest().assert_outcomes(failed=2)
    pytester.runpytest("-x").assert_outcomes(failed=1)


def test_junitxml_has_a_case_per_scenario_with_the_explanation(pytester):
    project(pytester)
    xml = pytester.path / "junit.xml"
    pytester.runpytest(f"--junitxml={xml}").assert_outcomes(passed=2, failed=1)
    cases = {c.get("name"): c for c in ET.parse(xml).getroot().iter("testcase")}
    assert set(cases) == {"ok", "fast", "test_plain"}
    assert cases["ok"].find("failure") is None
    assert float(cases["ok"].get("time")) > 0
    failure = cases["fast"].find("failure")
    assert "failed speed_bounds: 'y' moved faster than eta_y = 2 m/s" in flat(failure.text)
    props = {p.get("name"): p.get("value") for p in cases["ok"].iter("property")}
    assert float(props["r"]) == 3.75 and float(props["min_distance"]) > 3.75


def test_an_invalid_scenario_fails_with_its_error(pytester):
    raw = small("bad")
    raw["agents"][0]["strategy"]["rho"] = 1.5
    p = put(pytester, "bad.toml", raw)
    put(pytester, "broken.toml", 'schema = 1\n[[agents]]\nname = "x"\nposition = [0, 0\n')
    res = pytester.runpytest()
    res.assert_outcomes(failed=2)
    out = res.stdout.str()
    assert f"{p}: agents[0].strategy.rho: must be in (0, 1), got 1.5" in out
    assert "broken.toml" in out and "Traceback" not in out


def test_the_plugin_can_be_switched_off_and_leaves_other_tests_alone(pytester):
    project(pytester)
    off = pytester.runpytest("-p", "no:cbca", "--collect-only", "-q")
    assert [line for line in off.outlines if "::" in line] == ["test_plain.py::test_plain"]
    pytester.makeini("[pytest]\ncbca_scenarios = false\n")
    ini_off = pytester.runpytest("--collect-only", "-q")
    assert [line for line in ini_off.outlines if "::" in line] == ["test_plain.py::test_plain"]


def test_a_plain_pytest_of_the_testpaths_collects_no_scenarios(pytester):
    """The project's own `python -m pytest` (its testpaths) is unchanged by the plugin, even
    with scenario files among its tests; naming the folder collects them."""
    tests = pytester.mkdir("tests")
    (tests / "fixture.toml").write_text(tomli_w.dumps(fast("fixture")), encoding="utf-8")
    (tests / "test_plain.py").write_text("def test_plain():\n    pass\n", encoding="utf-8")
    pytester.makeini("[pytest]\ntestpaths = tests\n")
    pytester.runpytest().assert_outcomes(passed=1)
    pytester.runpytest("tests").assert_outcomes(passed=1, failed=1)


def test_a_cold_cache_is_warmed_once_for_the_loops_of_the_selected_items(pytester, monkeypatch):
    """On a cold numba cache the first scenario item asks the warm-up for the step loops of
    the items selected, once per session, as cbca run does (a cold pytest scenarios/ took
    72-75 s when each loop compiled inside the first run that needed it, 36-39 s with it)."""
    import cbca.run

    monkeypatch.setattr(cbca.run.warm, "cache_cold", lambda loops: True)
    asked = []
    monkeypatch.setattr(cbca.run, "warm_up", lambda loops: asked.append(loops))
    put(pytester, "ok.toml", small("ok"))
    crowd = small("crowd", duration=-1.0)  # invalid: it fails before it would compile
    crowd["agents"][0]["strategy"]["observation"] = "scan"
    put(pytester, "crowd.toml", crowd)
    res = pytester.runpytest("-p", "no:cacheprovider")
    res.assert_outcomes(passed=1, failed=1)
    assert asked == [("pair", "scan")]
    res.stdout.fnmatch_lines(["cbca: compiling the numba core (first run only*"])
    asked.clear()
    pytester.runpytest("-p", "no:cacheprovider", "-k", "ok").assert_outcomes(passed=1)
    assert asked == [("pair",)]
    asked.clear()
    monkeypatch.setattr(cbca.run.warm, "cache_cold", lambda loops: False)
    res = pytester.runpytest("-p", "no:cacheprovider")
    res.assert_outcomes(passed=1, failed=1)
    assert asked == []
    assert "compiling" not in res.stdout.str()


def test_the_shipped_scenarios_run_as_tests(pytester):
    shipped = sorted((ROOT / "scenarios").rglob("*.toml"))
    res = pytester.runpytest(str(ROOT / "scenarios"), "-p", "no:cacheprovider")
    res.assert_outcomes(passed=len(shipped))
