"""Scenario files: schema, loading with errors and warnings, writing, template and docs."""

from __future__ import annotations

import copy
import math
import os
import re
import stat
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cbca.api import Circle, SetPoint, Strategy
from cbca.behaviours.builtin import BUILTINS, Pursuing, Vehicle
from cbca.behaviours.keys import join
from cbca.behaviours.registry import isolated_registry
from cbca.design import optimum
from cbca.scenario import (
    Scenario,
    ScenarioError,
    dump,
    dumps,
    get_key,
    load,
    loads,
    loads_document,
    schema_markdown,
    set_key,
    template,
)
from cbca.scenario.schema import TABLES
from cbca.scenario.warning import CODES, ScenarioWarning, UnknownCodeError, explain
from cbca.scenario.write import KeyPathError, delete_key, parse_key

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "scenarios").glob("*.toml"))
FILE = "scenarios/x.toml"


def _registry():
    reg = isolated_registry()
    for cls in BUILTINS:
        reg.register(cls, package="cbca")
    return reg


REG = _registry()


def base() -> dict:
    """The template as parsed TOML: a valid scenario to break."""
    return tomllib.loads(template("t"))


def given_design(raw: dict, r: float = 3.75, theta: float = 0.1) -> dict:
    s = raw["agents"][0]["strategy"]
    s["design"] = "given"
    s["r"] = r
    s["theta"] = theta
    return raw


def errors_of(raw: dict | str) -> list[tuple[str, str]]:
    text = raw if isinstance(raw, str) else dumps(raw)
    with pytest.raises(ScenarioError) as info:
        loads(text, file=FILE, registry=REG)
    err = info.value
    # the message lists every error, one per line, each naming the file and the key path
    assert str(err).split("\n") == [f"{FILE}: {p}: {m}" for p, m in err.errors]
    return err.errors


def one_error(raw: dict) -> tuple[str, str]:
    errs = errors_of(raw)
    assert len(errs) == 1, errs
    return errs[0]


def ok(raw: dict) -> Scenario:
    return loads(dumps(raw), file=FILE, registry=REG)


# --- the template and the documentation ------------------------------------------------------


def test_template_loads_without_warnings_and_runs():
    from cbca.api import simulate

    sc = loads(template("demo"), registry=REG)
    assert sc.name == "demo" and sc.schema == 1 and sc.dim == 2
    assert sc.warnings == []
    assert [a.name for a in sc.agents] == ["x", "y"]
    x, y = sc.agents
    assert x.strategy.sampling == "corrected"
    assert isinstance(x.desired, Circle) and isinstance(y.behaviour, Pursuing)
    res = simulate(sc.agents, sc.duration, sc.dt, record_every=sc.record_every)
    assert res.guaranteed and not res.entered_omega


def test_template_has_a_comment_on_every_key():
    lines = template("demo").splitlines()
    for i, line in enumerate(lines):
        if re.match(r"^[A-Za-z_0-9]+ = ", line):
            assert lines[i - 1].startswith("# "), line
    # units and symbols are in the comments
    assert any("m/s^2; chapter: mu; > 0" in line for line in lines)
    assert any("chapter: rho; in (0, 1)" in line for line in lines)


def test_template_escapes_the_name():
    sc = loads(template('a "quoted" \\ name'), registry=REG)
    assert sc.name == 'a "quoted" \\ name'


def test_docs_page_is_up_to_date():
    page = (ROOT / "docs" / "scenario-format.md").read_text(encoding="utf-8")
    assert page == schema_markdown(REG, builtin_only=True), (
        "docs/scenario-format.md is stale: regenerate it with "
        "cbca.scenario.schema_markdown(builtin_only=True)"
    )


def test_docs_cover_every_key_and_behaviour_parameter():
    md = schema_markdown(REG)
    for table in TABLES:
        for k in table.all_keys():
            path = f"{table.path}.{k.name}" if table.path else k.name
            assert f"`{path}`" in md, path
    for cls in BUILTINS:
        assert f"### `{cls.name}`" in md
        for p in cls.params:
            assert f"`params.{p.name}`" in md


# --- syntax errors ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('schema = 1\nname = "a"\nx = = 1\n', f"{FILE}:3:5: TOML syntax error: Invalid value"),
        (
            "[a]\nb = 1\n[a]\n",
            f"{FILE}:3:3: TOML syntax error: Cannot declare ('a',) twice",
        ),
        (
            "name = [1,",
            f"{FILE}:1:11: TOML syntax error: Invalid value (at end of document)",
        ),
        (b"name = '\xff'", f"{FILE}:1:9: TOML syntax error: not UTF-8 text (invalid start byte)"),
    ],
)
def test_syntax_errors_name_line_and_column(text, message):
    with pytest.raises(ScenarioError) as info:
        loads(text, file=FILE, registry=REG)
    assert str(info.value) == message
    assert info.value.line == int(message.split(":")[1])


def test_load_reads_a_file_and_reports_a_missing_one(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(template("file"), encoding="utf-8")
    assert load(p, registry=REG).file == str(p)
    with pytest.raises(ScenarioError, match=r"missing\.toml: cannot read: No such file"):
        load(tmp_path / "missing.toml", registry=REG)


# --- errors: keys and types ------------------------------------------------------------------


def test_wrong_type_of_a_behaviour_parameter():
    raw = base()
    raw["agents"][1]["params"]["speed"] = "fast"
    assert one_error(raw) == ("agents[1].params.speed", "must be a number, got str 'fast'")


def test_rho_out_of_its_interval():
    raw = base()
    raw["agents"][0]["strategy"]["rho"] = 1.2
    assert one_error(raw) == ("agents[0].strategy.rho", "must be in (0, 1), got 1.2")


def test_unknown_key_lists_the_allowed_ones_and_suggests_the_closest():
    raw = base()
    raw["agents"][0]["strategy"]["t0"] = 0.5
    raw["durration"] = 1.0
    errs = dict(errors_of(raw))
    assert errs["durration"] == (
        "unknown key (allowed: schema, name, description, duration, dt, seed, dim, "
        "record_rate, expect, deadlock, checks, agents); did you mean 'duration'?"
    )
    assert errs["agents[0].strategy.t0"].endswith("did you mean 'T0'?")


def test_unknown_key_of_a_trajectory_type():
    raw = base()
    raw["agents"][0]["desired"]["size"] = 3.0
    path, msg = one_error(raw)
    assert path == "agents[0].desired.size"
    assert msg.startswith("unknown key of type = 'circle' (allowed: type, center, radius, omega")


def test_missing_required_key():
    raw = base()
    del raw["description"]
    assert one_error(raw) == ("description", "missing (required: what the scenario shows)")


def test_every_error_of_a_file_is_reported():
    raw = base()
    raw["dt"] = -0.001
    raw["agents"][0]["strategy"]["rho"] = 1.2
    raw["agents"][0]["strategy"]["T0"] = 0
    raw["agents"][1]["params"]["speed"] = "fast"
    raw["agents"][1]["position"] = [1.0, 2.0, 3.0]
    assert errors_of(raw) == [
        ("dt", "must be > 0, got -0.001"),
        (
            "agents[0].strategy.T0",
            "must be > 0, got 0",
        ),
        ("agents[0].strategy.rho", "must be in (0, 1), got 1.2"),
        (
            "agents[1].position",
            "must have 2 numbers (dim = 2), got 3; set dim = 3 for a 3D scenario",
        ),
        ("agents[1].params.speed", "must be a number, got str 'fast'"),
    ]


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_rejected(value):
    raw = base()
    raw["duration"] = value
    raw["agents"][0]["position"] = [value, 0.0]
    assert errors_of(raw) == [
        ("duration", f"must be finite, got {value!r}"),
        ("agents[0].position[0]", f"must be finite, got {value!r}"),
    ]


def test_schema_version():
    raw = base()
    raw["schema"] = 2
    assert one_error(raw) == ("schema", "must be 1, got 2")


# --- errors: meaningless runs ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("r", 0.0, "must be > 0, got 0.0"),
        ("r", -1.0, "must be > 0, got -1.0"),
        ("r", 10.0, "must be < R = 10.0, got 10.0"),
        ("T0", 0.0, "must be > 0, got 0.0"),
        ("rho", 0.0, "must be in (0, 1), got 0.0"),
        ("theta", 0.0, "must be > 0, got 0.0"),
        ("eta_y", -1.0, "must be >= 0, got -1.0"),
        (
            "sampling",
            "corected",
            "must be one of chapter, corrected, fixed, continuous; got 'corected'; "
            "did you mean 'corrected'?",
        ),
    ],
)
def test_strategy_values_outside_their_domain(key, value, message):
    raw = given_design(base())
    raw["agents"][0]["strategy"][key] = value
    assert one_error(raw) == (f"agents[0].strategy.{key}", message)


def test_h_at_or_beyond_R():
    raw = given_design(base(), r=7.0, theta=0.2)  # r_bar 8.4, h = 8.4 (1 + 0.8 * 2/6) > 10
    assert one_error(raw) == (
        "agents[0].strategy",
        "h = r_bar (1 + rho eta_y/(eta_x+eta_y)) = 10.64 m must be < R = 10 m, else the "
        "avoidance function (4.6) is undefined; lower r or theta, or raise R",
    )


def test_dt_above_T0_and_duration_not_a_whole_number_of_steps():
    raw = base()
    raw["dt"] = 0.7
    raw["duration"] = 60.0
    assert errors_of(raw) == [
        ("dt", "must be <= T0 of every strategy agent, got 0.7 > agents[0].strategy.T0 = 0.5"),
        ("duration", "must be a whole number of steps dt = 0.7, got 60.0 (85.7143 steps)"),
    ]


def test_unknown_behaviour_and_module_paths_are_refused():
    raw = base()
    raw["agents"][1]["behaviour"] = "pursuit"
    raw["agents"][0]["behaviour"] = "cbca.behaviours.builtin:Vehicle"
    names = ", ".join(sorted(c.name for c in BUILTINS))
    assert errors_of(raw) == [
        (
            "agents[0].behaviour",
            "must be the name of a registered behaviour, not a module or a path, got "
            f"'cbca.behaviours.builtin:Vehicle' (registered: {names})",
        ),
        (
            "agents[1].behaviour",
            f"unknown behaviour 'pursuit' (installed: {names}); did you mean 'pursuing'?",
        ),
    ]


def test_strategy_required_iff_the_behaviour_runs_it():
    raw = base()
    strategy = raw["agents"][0].pop("strategy")
    raw["agents"][1]["strategy"] = strategy
    assert errors_of(raw) == [
        (
            "agents[0].strategy",
            "missing: behaviour 'vehicle' runs the strategy and needs an [agents.strategy] table",
        ),
        ("agents[1].strategy", "not allowed: behaviour 'pursuing' does not run the strategy"),
    ]


def test_agent_starting_inside_omega():
    raw = base()
    raw["agents"][1]["position"] = [18.0, 0.0]
    assert one_error(raw) == (
        "agents[1].position",
        "starts 2 m from 'x', inside the Omega of 'x' (r = 3.75 m)",
    )


def test_position_of_the_wrong_length_and_3d():
    raw = base()
    raw["agents"][0]["velocity"] = [0.0]
    assert one_error(raw) == ("agents[0].velocity", "must have 2 numbers (dim = 2), got 1")
    raw = base()
    raw["dim"] = 3
    assert (
        "agents[0].position",
        "must have 3 numbers (dim = 3), got 2; set dim = 2 for a 2D scenario",
    ) in errors_of(raw)


def test_duplicate_agent_names():
    raw = base()
    raw["agents"][1]["name"] = "x"
    raw["agents"][1]["params"]["target"] = "x"
    errs = errors_of(raw)
    assert errs == [("agents[1].name", "duplicate agent name 'x' (also agents[0].name)")]


def test_pursuing_a_target_that_does_not_exist():
    raw = base()
    raw["agents"][1]["params"]["target"] = "z"
    assert one_error(raw) == ("agents[1].params.target", "no agent named 'z' (agents: x, y)")
    raw["agents"][1]["params"]["target"] = "y"
    assert one_error(raw) == ("agents[1].params.target", "an agent cannot target itself")


def test_scripted_agent_faster_than_eta_y_is_refused():
    raw = base()
    raw["agents"][1] = {
        "name": "y",
        "position": [-20.0, 0.0],
        "behaviour": "scripted",
        "params": {"waypoints": [[0.0, -20.0, 0.0], [10.0, 10.0, 0.0]]},  # 3 m/s
    }
    assert one_error(raw) == (
        "agents[1].params.waypoints",
        "moves at up to 3 m/s, faster than eta_y = 2 m/s assumed by 'x' "
        "(agents[0].strategy.eta_y): a scripted agent must respect the speed the strategy "
        "agents assume",
    )
    raw["agents"][1]["params"]["waypoints"][1][0] = 20.0  # 1.5 m/s
    assert ok(raw).warnings == []
    raw["agents"][1]["params"]["waypoints"][0][1] = -19.0  # not at its initial position
    path, msg = one_error(raw)
    assert path == "agents[1].params.waypoints[0]"
    assert msg.startswith("must start at the agent's position")


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (
            {"kappa": 50.0},
            ("agents[0].strategy.kappa", "give eta_x or kappa (eta_x = mu/kappa), not both"),
        ),
        (
            {"eta_x": None},
            ("agents[0].strategy.eta_x", "missing (give eta_x, or kappa with eta_x = mu/kappa)"),
        ),
        (
            {"sampling": "fixed"},
            ("agents[0].strategy.period", 'missing (required with sampling = "fixed")'),
        ),
        (
            {"period": 0.5},
            (
                "agents[0].strategy.period",
                "only allowed with sampling = \"fixed\" (sampling is 'corrected')",
            ),
        ),
        (
            {"r": 3.75},
            (
                "agents[0].strategy.r",
                'not allowed with design = "optimal" (the design calculator sets r and theta)',
            ),
        ),
        (
            {"design": "given", "theta": 0.1},
            ("agents[0].strategy.r", 'missing (required with design = "given")'),
        ),
    ],
)
def test_strategy_key_combinations(change, expected):
    raw = base()
    s = raw["agents"][0]["strategy"]
    for k, v in change.items():
        if v is None:
            del s[k]
        else:
            s[k] = v
    assert one_error(raw) == expected


def test_infeasible_optimal_design():
    raw = base()
    raw["agents"][0]["strategy"]["eta_y"] = 4.0
    raw["agents"][1]["params"]["speed"] = 4.0
    assert one_error(raw) == (
        "agents[0].strategy.design",
        '"optimal": no design satisfies Theorem 4.2: Thm 4.2 needs eta_x > eta_y, got '
        "eta_x = 4.0, eta_y = 4.0",
    )


def test_deadlock_and_checks_rules():
    raw = base()
    raw["deadlock"] = {"enabled": True, "epsilon": 0.8}
    raw["checks"]["min_observations"] = 5
    raw["checks"]["max_observations"] = 4
    assert errors_of(raw) == [
        ("deadlock.sigma", "missing (required when enabled = true)"),
        ("checks.max_observations", "must be >= min_observations = 5, got 4"),
    ]


def test_desired_trajectory_rules():
    raw = base()
    raw["agents"][0]["desired"] = {"type": "waypoints", "points": [[0.0, 0.0]], "speed": 1.0}
    assert one_error(raw) == (
        "agents[0].desired.points",
        "must be a list of at least 2 vectors, got list [[0.0, 0.0]]",
    )
    raw["agents"][0]["desired"]["points"] = [[0.0, 0.0], [0.0, 0.0]]
    assert one_error(raw) == (
        "agents[0].desired.points[1]",
        "must differ from the previous point",
    )
    raw["agents"][0]["desired"] = {
        "type": "circle",
        "center": [0.0, 0.0],
        "radius": 20.0,
        "omega": 0.1,
        "e1": [1.0, 1.0],
    }
    assert one_error(raw) == (
        "agents[0].desired.e1",
        "must be a unit vector, got norm 1.4142135623730951",
    )


@pytest.mark.parametrize(
    ("desired", "cls"),
    [
        ({"type": "set_point"}, "SetPoint"),
        ({"type": "line", "start": [20.0, 0.0], "velocity": [0.0, 1.0]}, "Line"),
        (
            {"type": "figure_eight", "center": [0.0, 0.0], "size": 20.0, "omega": 0.05},
            "FigureEight",
        ),
        (
            {"type": "waypoints", "points": [[20.0, 0.0], [20.0, 10.0], [0.0, 10.0]], "speed": 1.0},
            "Waypoints",
        ),
    ],
)
def test_every_trajectory_type(desired, cls):
    raw = base()
    raw["agents"][0]["desired"] = desired
    sc = ok(raw)
    assert type(sc.agents[0].desired).__name__ == cls
    if cls == "SetPoint":
        assert sc.agents[0].desired == SetPoint((20.0, 0.0))  # the initial position


def test_a_3d_scenario_with_a_tilted_circle():
    raw = base()
    raw["dim"] = 3
    raw["agents"][0]["position"] = [20.0, 0.0, 0.0]
    raw["agents"][0]["velocity"] = [0.0, 0.0, 0.0]
    raw["agents"][0]["desired"].update(
        center=[0.0, 0.0, 0.0], e1=[1.0, 0.0, 0.0], e2=[0.0, 0.0, 1.0]
    )
    raw["agents"][1]["position"] = [-20.0, 0.0, 0.0]
    sc = ok(raw)
    assert sc.dim == 3 and sc.agents[0].desired.e2 == (0.0, 0.0, 1.0)
    raw["agents"][0]["desired"]["e2"] = [0.6, 0.8, 0.0]
    assert one_error(raw) == ("agents[0].desired.e2", "must be orthogonal to e1, got e1 . e2 = 0.6")


# --- warnings ---------------------------------------------------------------------------------


def _warned(raw: dict, code: str):
    sc = ok(raw)
    hits = [w for w in sc.warnings if w.code == code]
    assert len(hits) == 1, sc.warnings
    return hits[0]


def test_warning_eta_x_not_above_eta_y():
    raw = given_design(base())
    raw["agents"][0]["strategy"]["eta_y"] = 4.0
    raw["agents"][1]["params"]["speed"] = 4.0
    w = _warned(raw, "eta-order")
    assert w.agents == ("x", "y") and w.count == 1
    assert (w.value, w.limit, w.unit) == (4.0, 4.0, "m/s")
    assert str(w) == (
        "x/y: its speed bound 4 m/s is not above the 4 m/s it assumes for the other (Theorem 4.2)"
    )
    assert "Thm 4.2: eta_x > eta_y" in w.explain


def test_warning_45_broken():
    raw = base()
    raw["agents"][0]["strategy"]["mu_g"] = 150.0  # mu - mu_g = 50 < 100.0002 (4.6.1)
    w = _warned(raw, "desired-trajectory-bound")
    assert "(4.5): sup ||xdd_d + kappa xd_d|| <= mu - mu_g" in w.explain
    assert w.agents == ("x",)
    assert w.value == pytest.approx(100.0, abs=1e-3) and w.limit == 50.0
    assert str(w).startswith("x: its desired trajectory needs up to 100 m/s^2, more than")


def test_warning_initial_speed_above_eta_x():
    raw = base()
    raw["agents"][0]["velocity"] = [0.0, 5.0]
    w = _warned(raw, "initial-speed")
    assert (w.value, w.limit) == (5.0, 4.0)
    assert str(w) == "x: it starts at 5 m/s, faster than its speed bound 4 m/s"


def test_warning_chapter_sampling_and_fast_obstacle():
    raw = base()
    raw["agents"][0]["strategy"]["sampling"] = "chapter"
    raw["agents"][1]["params"]["speed"] = 2.5
    sc = ok(raw)
    assert [w.code for w in sc.warnings] == ["chapter-sampling-gap", "faster-than-assumed"]
    fast = sc.warnings[1]
    assert str(fast) == "x/y: 'y' may move at 2.5 m/s, faster than the 2 m/s assumed by 'x'"
    assert (fast.value, fast.limit, fast.agents) == (2.5, 2.0, ("x", "y"))


def test_warnings_name_no_internal_identifier_and_explain_their_code():
    for f in SHIPPED:
        for w in load(f).warnings:
            assert isinstance(w, ScenarioWarning) and isinstance(w, str)
            assert "_" not in str(w).replace("eta_x", "").replace("eta_y", "")
            # one line each: 120 characters, 200 for a group that names its worst pairs
            # (issue #13: crowds' warnings grouped, "no line longer than ~200 characters")
            limit = 200 if w.count > 1 else 120
            assert "cbca C" not in str(w) and len(str(w)) <= limit, str(w)
            assert w.code in CODES and explain(w.code) in w.explain
    assert explain("chapter_sampling_gap") == explain("chapter-sampling-gap")
    with pytest.raises(UnknownCodeError, match="did you mean 'r-lower-bound'"):
        explain("r-lower-bund")


def test_warnings_do_not_block_the_run():
    raw = base()
    raw["agents"][0]["velocity"] = [0.0, 5.0]
    sc = ok(raw)
    assert sc.warnings and len(sc.agents) == 2


# --- design = "optimal", kappa ------------------------------------------------------------------


def test_optimal_design_noncooperative_uses_theorem_42_unrounded():
    sc = loads(template("t"), registry=REG)
    o = optimum(mu=200.0, eta_x=4.0, eta_y=2.0, R=10.0, T0=0.5, rho=0.8)
    s = sc.agents[0].strategy
    assert (s.r, s.theta) == (o.r, o.theta)
    assert s.r == pytest.approx(3.75) and s.theta == pytest.approx(0.0962147, abs=1e-7)  # 4.6.1
    (note,) = sc.design_notes
    assert (note.agent, note.theorem, note.eta_y, note.mu_y) == ("x", "4.2", 2.0, None)
    assert note.rounded == (3.75, 0.1)  # the chapter's 4.6.1 design
    assert str(note).startswith("x: design = optimal, Theorem 4.2 (eta_y = 2): r = 3.75 m")


def _cooperative_raw() -> dict:
    # 4.6.2 (docs/chapter-notes.md): x(0) = y_d = (-20, -20), y(0) = x_d = (20, 20); mu = 100 for both,
    # eta_x = 4 and eta_y = 3 (kappa_y = 100/3), R = 10, T0 = 0.5, rho = 0.95
    strat = {
        "mu": 100.0,
        "R": 10.0,
        "T0": 0.5,
        "rho": 0.95,
        "kappa_g": 5.0,
        "mu_g": 100.0,
        "design": "optimal",
    }
    raw = base()
    raw["agents"] = [
        {
            "name": "x",
            "position": [-20.0, -20.0],
            "behaviour": "cooperative",
            "desired": {"type": "set_point", "position": [20.0, 20.0]},
            "strategy": dict(strat, eta_x=4.0, eta_y=3.0),
        },
        {
            "name": "y",
            "position": [20.0, 20.0],
            "behaviour": "cooperative",
            "desired": {"type": "set_point", "position": [-20.0, -20.0]},
            "strategy": dict(strat, kappa=100.0 / 3.0, eta_y=4.0, first_sample=0.25),
        },
    ]
    return raw


def test_optimal_design_cooperative_uses_theorem_43():
    sc = ok(_cooperative_raw())
    o = optimum(
        mu=100.0, eta_x=4.0, eta_y=3.0, R=10.0, T0=0.5, rho=0.95, cooperative=True, mu_y=100.0
    )
    for a in sc.agents:
        assert (a.strategy.r, a.strategy.theta) == pytest.approx((o.r, o.theta), rel=1e-12)
    x = sc.agents[0].strategy
    assert x.r == pytest.approx(3.6842105, abs=1e-6)  # 4.6.2, unrounded (docs/chapter-notes.md)
    assert x.theta == pytest.approx(0.1177202, abs=1e-6)
    assert [(n.agent, n.theorem, n.eta_y, n.mu_y) for n in sc.design_notes] == [
        ("x", "4.3", 3.0, 100.0),
        ("y", "4.3", 4.0, 100.0),
    ]
    assert [n.rounded for n in sc.design_notes] == [(3.7, 0.12)] * 2  # the chapter's 4.6.2
    assert isinstance(sc.agents[0].desired, SetPoint)
    assert sc.warnings == []


def test_optimal_design_with_three_strategy_agents_is_noncooperative():
    raw = base()
    vehicle = raw["agents"][0]
    raw["agents"][1] = dict(copy.deepcopy(vehicle), name="y", position=[-20.0, 0.0])
    raw["agents"][1].pop("desired")
    raw["agents"].append(dict(copy.deepcopy(raw["agents"][1]), name="z", position=[0.0, -20.0]))
    sc = ok(raw)
    assert [(n.agent, n.theorem) for n in sc.design_notes] == [
        ("x", "4.2"),
        ("y", "4.2"),
        ("z", "4.2"),
    ]
    (crowd,) = [w for w in sc.warnings if w.code == "more-than-two-agents"]
    assert str(crowd).startswith("3 agents: the theorems cover pairs")
    assert crowd.agents == ("x", "y", "z") and crowd.value == 3


def test_kappa_instead_of_eta_x():
    raw = base()
    s = raw["agents"][0]["strategy"]
    del s["eta_x"]
    s["kappa"] = 50.0
    by_kappa = ok(raw).agents[0].strategy
    by_eta = loads(template("t"), registry=REG).agents[0].strategy
    assert by_kappa == by_eta
    assert by_kappa.eta_x == 4.0 and by_kappa.kappa == 50.0


def test_deadlock_table_reaches_every_strategy_agent():
    raw = _cooperative_raw()
    raw["deadlock"] = {"enabled": True, "epsilon": 0.5, "sigma": 10.0}
    for a in ok(raw).agents:
        s = a.strategy
        assert (s.deadlock, s.epsilon, s.sigma) == (True, 0.5, 10.0)
    raw["deadlock"]["enabled"] = False
    for a in ok(raw).agents:
        assert a.strategy.deadlock is False and a.strategy.epsilon == 0.0


def test_explicit_values_reach_the_api_objects():
    raw = given_design(base())
    raw["agents"][0]["strategy"].update(sampling="fixed", period=0.25, beyond_R="held")
    raw["checks"]["final_tracking_error"] = 0.01
    sc = ok(raw)
    assert sc.agents[0].strategy == Strategy(
        mu=200.0,
        eta_x=4.0,
        R=10.0,
        T0=0.5,
        rho=0.8,
        eta_y=2.0,
        r=3.75,
        theta=0.1,
        kappa_g=25.0,
        mu_g=60.0,
        sampling="fixed",
        period=0.25,
        beyond_R="held",
    )
    assert isinstance(sc.agents[0].behaviour, Vehicle)
    assert sc.checks.final_tracking_error == 0.01 and sc.checks.omega is True
    assert sc.n_steps == 60000 and sc.record_every == 10


# --- writing and key paths -------------------------------------------------------------------


def test_round_trip_dumps_loads():
    sc = loads(template("t"), registry=REG)
    again = loads(dumps(sc.raw), registry=REG)
    assert again.raw == sc.raw
    assert again.agents == sc.agents


def test_dumps_converts_numpy_and_drops_none():
    raw = base()
    set_key(raw, "agents[0].strategy.T0", np.float64(0.25))
    set_key(raw, "agents[0].position", np.array([20.0, 0.0]))
    set_key(raw, "seed", np.int64(3))
    set_key(raw, "checks.omega", np.bool_(True))
    set_key(raw, "checks.final_tracking_error", None)
    sc = ok(raw)
    assert sc.agents[0].strategy.T0 == 0.25 and sc.seed == 3
    assert "final_tracking_error" not in dumps(raw)
    with pytest.raises(TypeError, match=r"agents\[0\]\.position\[1\]: TOML has no null"):
        set_key(raw, "agents[0].position", [1.0, None])
        dumps(raw)


def test_get_set_delete_key():
    raw = base()
    assert get_key(raw, "agents[0].strategy.T0") == 0.5
    set_key(raw, "agents[0].strategy.T0", 0.25)
    assert raw["agents"][0]["strategy"]["T0"] == 0.25
    set_key(raw, "agents[1].desired.type", "set_point")  # creates the table
    assert raw["agents"][1]["desired"] == {"type": "set_point"}
    set_key(raw, "agents[0].position[1]", 1.0)
    assert raw["agents"][0]["position"] == [20.0, 1.0]
    set_key(raw, 'agents[1].params."odd key"', 1)
    assert get_key(raw, 'agents[1].params."odd key"') == 1
    assert delete_key(raw, 'agents[1].params."odd key"') == 1
    assert parse_key('a[0][2]."b.c".d') == ["a", 0, 2, "b.c", "d"]
    with pytest.raises(KeyPathError, match=r"no key agents\[0\]\.strategy\.T1"):
        get_key(raw, "agents[0].strategy.T1")
    with pytest.raises(KeyError):
        get_key(raw, "agents[5].name")
    for bad in ("", "a..b", "a.", "[0]", "a b", "a[x]"):
        with pytest.raises(KeyPathError, match="malformed key path"):
            parse_key(bad)


def test_error_paths_are_key_paths():
    raw = base()
    raw["agents"][1]["params"]["speed"] = "fast"
    raw["agents"][0]["strategy"]["rho"] = 1.2
    for path, _ in errors_of(raw):
        get_key(raw, path)  # every reported path names the offending key


def test_dump_is_atomic_and_keeps_the_mode(tmp_path):
    p = tmp_path / "s.toml"
    raw = base()
    dump(raw, p)
    assert tomllib.loads(p.read_text(encoding="utf-8")) == raw
    os.chmod(p, 0o640)
    raw["seed"] = 7
    dump(raw, p)
    assert stat.S_IMODE(p.stat().st_mode) == 0o640
    assert tomllib.loads(p.read_text(encoding="utf-8"))["seed"] == 7
    raw["seed"] = object()
    with pytest.raises(TypeError):
        dump(raw, p)
    assert tomllib.loads(p.read_text(encoding="utf-8"))["seed"] == 7  # untouched
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.toml"]  # no temporary left


# --- shipped scenarios -----------------------------------------------------------------------


@pytest.mark.parametrize("path", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_scenarios_load(path):
    sc = load(path)
    assert sc.agents and sc.file == str(path)


# --- fuzzing: load either succeeds or raises a ScenarioError naming a line or a key path -------

_LINE = re.compile(r"^fuzz\.toml:\d+:\d+: TOML syntax error: \S")


def _check(text: str | bytes, registry=REG) -> None:
    try:
        sc = loads(text, file="fuzz.toml", registry=registry)
    except ScenarioError as e:
        msg = str(e)
        if _LINE.match(msg):
            assert "\n" not in msg
            return
        assert e.errors
        for path, why in e.errors:
            assert path and why and "\n" not in path + why, (path, why)
        assert msg.split("\n") == [f"fuzz.toml: {p}: {m}" for p, m in e.errors]
    else:
        assert isinstance(sc, Scenario)


_KEYS = sorted({k.name for t in TABLES for k in t.all_keys()} | {"type", "target", "speed"})
_scalars = (
    st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**63 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
    | st.sampled_from(["vehicle", "pursuing", "circle", "corrected", "optimal", "x", "y"])
)
_values = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.sampled_from(_KEYS) | st.text(max_size=6), inner, max_size=5)
    ),
    max_leaves=20,
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(_KEYS) | st.text(max_size=8), _values, max_size=12))
def test_fuzz_random_documents(doc):
    try:
        text = tomli_w.dumps(doc)
    except (TypeError, ValueError):
        return
    _check(text)


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=200) | st.binary(max_size=200))
def test_fuzz_random_text(text):
    _check(text)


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
    "",
    "x",
    "vehicle",
    "scripted",
    "fixed",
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


def _paths(node, prefix=""):
    if isinstance(node, dict):
        for k, v in node.items():
            p = join(prefix, k)  # (quoted when not a bare key: the fuzzer adds odd keys)
            yield p
            yield from _paths(v, p)
    elif isinstance(node, list):
        for j, v in enumerate(node):
            p = f"{prefix}[{j}]"
            yield p
            yield from _paths(v, p)


def _bases() -> list[dict]:
    out = [base(), given_design(base()), _cooperative_raw()]
    for p in SHIPPED:
        try:
            out.append(tomllib.loads(p.read_text(encoding="utf-8")))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError):
            pass
    return out


_BASES = _bases()


@st.composite
def _mutated(draw):
    raw = copy.deepcopy(draw(st.sampled_from(_BASES)))
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(raw))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["delete", "set", "scale", "unknown"]))
        if op == "delete":
            delete_key(raw, path)
        elif op == "set":
            # a copy: a later mutation must not change _WEIRD itself (hypothesis replays
            # a test case and needs the same data)
            set_key(raw, path, copy.deepcopy(draw(st.sampled_from(_WEIRD) | _scalars)))
        elif op == "scale":
            v = get_key(raw, path)
            if isinstance(v, int | float) and not isinstance(v, bool):
                f = draw(st.sampled_from([-1.0, 0.0, 1e-9, 0.5, 1.5, 1e9, math.inf]))
                set_key(raw, path, v * f)
        else:
            v = get_key(raw, path)
            if isinstance(v, dict):
                v[draw(st.sampled_from(_KEYS) | st.text(min_size=1, max_size=6))] = draw(_scalars)
    return raw


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_mutated())
def test_fuzz_mutated_scenarios(raw):
    try:
        text = dumps(raw)
    except (TypeError, ValueError):
        return
    _check(text)


def test_agent_names_must_be_printable():
    # names go into tables, logs and recordings: an escape sequence would garble a terminal
    raw = base()
    raw["agents"][1]["name"] = "y\x1b[31m"
    errs = errors_of(raw)
    assert ("agents[1].name", "must be non-empty printable text, got 'y\\x1b[31m'") in errs


# --- warnings of crowds: grouped, and without visiting every pair ------------------------------


def _crowd(n: int, *, spacing: float = 30.0, mixed: bool = False, seed: int = 0) -> dict:
    """n agents on a grid; with ``mixed``, designs, behaviours and velocities vary."""
    rng = np.random.default_rng(seed)
    raw = base()
    vehicle, obstacle = raw["agents"]
    agents = []
    side = int(math.ceil(math.sqrt(n)))
    for k in range(n):
        pos = [spacing * (k % side), spacing * (k // side)]
        if mixed:  # 4 m apart on a line: inside r_bar = 4.125 m of the next, outside r
            pos = [4.0 * k, 0.0]
        if mixed and k % 3 == 2:
            a = copy.deepcopy(obstacle)
            a["params"] = {"target": "a0", "speed": float(rng.choice([1.0, 2.0, 2.5]))}
        else:
            a = copy.deepcopy(vehicle)
            a.pop("desired")
            if mixed:
                st = a["strategy"]
                st.update(design="given", r=3.75, theta=float(rng.choice([0.1, 0.3])))
                st["sampling"] = str(rng.choice(["chapter", "corrected", "fixed"]))
                if st["sampling"] == "fixed":
                    st["period"] = float(rng.choice([0.05, 0.5]))
                st["eta_y"] = float(rng.choice([2.0, 3.0]))
                st["first_sample"] = float(rng.choice([0.0, 2.0]))
                a["velocity"] = [float(rng.choice([0.0, 5.0])), 0.0]
                a["behaviour"] = str(rng.choice(["vehicle", "cooperative"]))
        a["name"] = f"a{k}"
        a["position"] = pos
        agents.append(a)
    raw["agents"] = agents
    return raw


def _brute_force(sc) -> dict[str, set]:
    """Every failing (code, pair) by visiting every pair, and the agent-level codes."""
    from cbca.api.guarantee import pair_guarantees

    names = [a.name for a in sc.agents]
    out: dict[str, set] = {}
    for g in pair_guarantees(sc.agents, sc.duration):
        if not g.theorem:
            continue
        for c in g.chapter + g.extra:
            if not c.holds:
                code = {"initial_speed_x": "initial-speed", "initial_speed_y": "initial-speed"}
                code = code.get(c.name, c.name.lower().replace("_", "-"))
                out.setdefault(code, set()).add((names[g.a], names[g.b]))
        for note in g.notes:
            if "may move at" in note:
                out.setdefault("faster-than-assumed", set()).add((names[g.a], names[g.b]))
            elif note.startswith("agents assume eta_y"):
                out.setdefault("cooperative-speeds", set()).add((names[g.a], names[g.b]))
    return out


_AGENT_CODES = {"initial-speed", "mu-g-positive", "mu-g-le-mu", "desired-trajectory-bound"}


@pytest.mark.parametrize("seed", range(4))
def test_grouped_warnings_equal_the_pair_by_pair_conditions(seed):
    sc = loads(dumps(_crowd(9, mixed=True, seed=seed)), registry=REG)
    brute = _brute_force(sc)
    got = {w.code: w for w in sc.warnings if w.code != "more-than-two-agents"}
    assert set(got) == set(brute), (set(got), set(brute))
    for code, pairs in brute.items():
        if code in _AGENT_CODES:  # per agent: every agent named is in some failing pair
            assert set(got[code].agents) <= {x for p in pairs for x in p}
        else:
            assert set(got[code].pairs) == pairs, code
            assert got[code].count == len(pairs)


def test_500_agents_give_a_few_grouped_lines_with_every_pair_kept():
    raw = _crowd(500)
    for a in raw["agents"]:
        a["strategy"]["sampling"] = "chapter"
    sc = loads(dumps(raw), registry=REG)
    codes = [w.code for w in sc.warnings]
    assert codes[0] == "more-than-two-agents" and len(codes) == len(set(codes)) <= 6, codes
    (gap,) = [w for w in sc.warnings if w.code == "chapter-sampling-gap"]
    assert gap.count == 500 * 499 // 2 == len(gap.pairs)
    assert str(gap).startswith("124750 pairs (worst a0/a1, a0/a2, a0/a3, ...): the chapter's")
    assert len(str(gap)) < 160 and "\n" not in str(gap)
    assert sum(len(str(w)) for w in sc.warnings) < 1000  # was 22.8 MB


def test_2000_agents_validate_in_seconds():
    import time

    text = dumps(_crowd(2000))
    t = time.perf_counter()
    sc = loads(text, registry=REG)
    elapsed = time.perf_counter() - t
    assert len(sc.agents) == 2000
    codes = [w.code for w in sc.warnings]
    assert codes[0] == "more-than-two-agents" and len(codes) <= 4, codes
    assert elapsed < 20.0, elapsed  # pair by pair this took more than 300 s


def test_near_pairs_equal_every_pair_within_the_radius():
    from cbca.scenario.guarantees import near_pairs

    rng = np.random.default_rng(1)
    X = rng.uniform(-10, 10, (300, 2))
    X[5] = X[7]  # a coincident pair
    got = {tuple(p) for p in near_pairs(X, 1.5).tolist()}
    want = {
        (i, j)
        for i in range(300)
        for j in range(i + 1, 300)
        if np.sqrt(((X[i] - X[j]) ** 2).sum()) <= 1.5
    }
    assert got == want and (5, 7) in got


def test_warnings_pickle_and_serialise_with_their_fields():
    import json
    import pickle

    raw = base()
    raw["agents"][0]["strategy"]["sampling"] = "chapter"
    (w,) = ok(raw).warnings
    back = pickle.loads(pickle.dumps(w))
    assert back == w and back.code == w.code and back.pairs == (("x", "y"),)
    assert json.loads(json.dumps([w])) == [str(w)]
    d = w.to_dict()
    assert d["code"] == "chapter-sampling-gap" and d["unit"] == "s" and d["pairs"] == [["x", "y"]]


def test_load_scenario_at_top_level_and_loads_document():
    import subprocess
    import sys

    import cbca

    path = ROOT / "scenarios" / "paper-4.6.1-noncooperative.toml"
    sc = cbca.load_scenario(path)
    assert sc.name and sc.agents and sc.file == str(path)
    doc = tomllib.loads(path.read_text())
    same = loads_document(doc, file="doc")
    assert same.agents == sc.agents and same.file == "doc" and same.raw is doc
    # importing cbca stays light: no numpy, numba or scenario module
    code = "import cbca, sys; print(sorted(m for m in ('numpy', 'numba', 'cbca.scenario') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    with pytest.raises(ScenarioError, match="doc: agents: must have at least 2 entries"):
        loads_document({**doc, "agents": doc["agents"][:1]}, file="doc")


# --- the JSON Schema: one source with validation -----------------------------------------------


def _validator():
    import jsonschema  # a test dependency: an independent validator of the schema

    from cbca.scenario.schema import json_schema

    schema = json_schema()  # the installed behaviours, cbca-orbit's included
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_json_schema_accepts_every_shipped_scenario():
    v = _validator()
    files = SHIPPED + sorted((ROOT / "scenarios" / "sweeps").glob("*.toml"))
    for f in files:
        doc = tomllib.loads(f.read_text())
        assert [e.message for e in v.iter_errors(doc)] == [], f


def _break(path, value):
    def change(raw):
        *head, last = path
        t = raw
        for k in head:
            t = t[k]
        if value is _DELETE:
            del t[last]
        else:
            t[last] = value

    return change


_DELETE = object()
_S0 = ("agents", 0, "strategy")
BROKEN = {
    "unknown top key": _break(("durration",), 1.0),
    "missing name": _break(("name",), _DELETE),
    "wrong type": _break(("dt",), "fast"),
    "out of range": _break((*_S0, "rho"), 1.5),
    "unknown strategy key": _break((*_S0, "muu"), 1.0),
    "both eta_x and kappa": _break((*_S0, "kappa"), 50.0),
    "period without the fixed law": _break((*_S0, "period"), 0.1),
    "r with design optimal": _break((*_S0, "r"), 3.0),
    "unknown behaviour": _break(("agents", 1, "behaviour"), "pursuer"),
    "unknown param": _break(("agents", 1, "params", "speeed"), 2.0),
    "param of the wrong type": _break(("agents", 1, "params", "speed"), "fast"),
    "missing required param": _break(("agents", 1, "params", "target"), _DELETE),
    "strategy on a pursuer": _break(("agents", 1, "strategy"), {"mu": 1.0}),
    "no strategy on a vehicle": _break(_S0, _DELETE),
    "a single agent": lambda raw: raw["agents"].pop(),
    "bad desired type": _break(("agents", 0, "desired", "type"), "spiral"),
    "key of another desired type": _break(("agents", 0, "desired", "points"), [[0, 0], [1, 1]]),
    "deadlock without sigma": lambda raw: raw.update(deadlock={"enabled": True, "epsilon": 0.5}),
}


@pytest.mark.parametrize("case", list(BROKEN), ids=list(BROKEN))
def test_json_schema_rejects_what_the_loader_rejects(case):
    raw = base()
    BROKEN[case](raw)
    assert list(_validator().iter_errors(raw)), case
    with pytest.raises(ScenarioError):
        loads(dumps(raw), registry=REG)


def test_json_schema_has_each_behaviours_params_from_its_keys():
    from cbca.scenario.schema import json_schema

    s = json_schema(REG)
    agent = s["properties"]["agents"]["items"]
    assert agent["properties"]["behaviour"]["enum"] == sorted(c.name for c in BUILTINS)
    (pursuing,) = [
        b for b in agent["allOf"] if b["if"]["properties"]["behaviour"]["const"] == "pursuing"
    ]
    params = pursuing["then"]["properties"]["params"]
    assert params["required"] == ["target", "speed"] and params["additionalProperties"] is False
    assert params["properties"]["speed"] == Pursuing.params[1].json_schema()
    assert params["properties"]["speed"]["minimum"] == 0.0
    assert "[m/s]" in params["properties"]["speed"]["description"]


def test_cli_schema_json_schema_writes_the_schema(tmp_path):
    import json

    from typer.testing import CliRunner

    from cbca.cli import app
    from cbca.scenario.schema import json_schema

    out = tmp_path / "scenario.schema.json"
    res = CliRunner().invoke(app, ["schema", "--json-schema", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert json.loads(out.read_text()) == json_schema()


# --- one validation path: the API's checks and the loader say the same ------------------------


@pytest.mark.parametrize(
    ("key", "value"),
    [("rho", 1.5), ("mu", -1.0), ("eta_y", -2.0), ("T0", 0.0), ("first_sample", -1.0)],
)
def test_api_checks_and_loader_word_a_range_once(key, value):
    from dataclasses import replace

    from cbca.api import simulate

    raw = given_design(base())
    raw["agents"][0]["strategy"][key] = value
    (path, msg) = one_error(raw) if key != "T0" else errors_of(raw)[0]
    assert path == f"agents[0].strategy.{key}"
    sc = ok(base())
    agents = list(sc.agents)
    agents[0] = replace(agents[0], strategy=replace(agents[0].strategy, **{key: value}))
    with pytest.raises(ValueError) as info:
        simulate(agents, 1.0, 1e-3)
    assert str(info.value) == f"agent 'x': strategy.{key}: {msg}"


def test_api_checks_r_and_h_as_the_loader_does():
    from dataclasses import replace

    from cbca.api.checks import check_agents, h_problem, r_problem

    sc = ok(base())
    x = sc.agents[0]
    bad = replace(x, strategy=replace(x.strategy, r=20.0))
    with pytest.raises(ValueError, match=re.escape(f"strategy.r: {r_problem(20.0, 10.0)}")):
        check_agents([bad, sc.agents[1]], 1.0, 1e-3)
    raw = given_design(base(), r=9.0, theta=0.05)
    (path, msg) = one_error(raw)
    s = Strategy(**{**x.strategy.__dict__, "r": 9.0, "theta": 0.05})
    assert (path, msg) == ("agents[0].strategy", h_problem(s.h, 10.0))


def test_a_fixed_period_far_below_dt_is_refused_with_the_estimate():
    raw = base()
    s = raw["agents"][0]["strategy"]
    s["sampling"] = "fixed"
    s["period"] = 1e-9
    (path, msg) = one_error(raw)
    assert path == "agents[0].strategy.period"
    assert msg.startswith("a period of 1e-09 s asks for 6e+10 observations in the 60 s run")
    assert "(1e+06 per step of dt = 0.001 s)" in msg
    s["period"] = 1e-4  # below dt, but affordable: warned with the estimate
    sc = loads(dumps(raw), registry=REG)
    (w,) = [w for w in sc.warnings if w.code == "many-observations"]
    assert str(w) == (
        "x: sampling every 0.0001 s, far below the step dt = 0.001 s: about 6e+05 observations"
    )


def test_control_characters_refused_in_agent_names_escaped_in_names_and_descriptions():
    from cbca.scenario import printable

    raw = base()
    raw["agents"][0]["name"] = "\x1b[2Jx"
    assert ("agents[0].name", "must be non-empty printable text, got '\\x1b[2Jx'") in errors_of(raw)
    raw = base()
    raw["name"] = "\x1b[2Jgone"  # kept (reports carry it), printed escaped
    assert printable(ok(raw).name) == "\\x1b[2Jgone"
    raw = base()
    raw["description"] = "clears \x1b[2J the screen\nand rings \x07"
    sc = ok(raw)
    assert printable(sc.description) == "clears \\x1b[2J the screen\\nand rings \\x07"
    assert printable(sc.description, keep_newlines=True).count("\n") == 1
    assert printable("x" * 100, limit=10) == "xxxxxxx..."
    assert printable("a\u200bb") == "a\\u200bb"


def test_more_than_64_agents_that_never_meet_load_with_grouped_warnings():
    sc = loads(dumps(_crowd(70, spacing=1000.0)), registry=REG)
    assert len(sc.agents) == 70
    codes = [w.code for w in sc.warnings]
    assert codes[0] == "more-than-two-agents" and len(codes) == len(set(codes))
    assert not any(w.code in ("initial-outside-w", "first-sample-in-time") for w in sc.warnings)


def test_cli_validate_takes_folders_and_new_refuses_unwritable_paths(tmp_path):
    from typer.testing import CliRunner

    from cbca.cli import app

    run = CliRunner()
    (tmp_path / "a.toml").write_text(template("a"))
    (tmp_path / "b.toml").write_text("schema = [")
    res = run.invoke(app, ["validate", str(tmp_path)])
    assert res.exit_code == 2
    assert f"{tmp_path / 'a.toml'}: ok (a, 2 agents, 60 s)" in res.stdout
    assert f"{tmp_path / 'b.toml'}:1:11: TOML syntax error" in res.stderr
    long = run.invoke(app, ["new", "n" * 300], catch_exceptions=False)
    assert long.exit_code == 2 and "cannot write: File name too long" in long.stderr
    under_a_file = run.invoke(app, ["new", "x", "-o", str(tmp_path / "a.toml" / "x.toml")])
    assert under_a_file.exit_code == 2 and "cannot write" in under_a_file.stderr
    spaced = run.invoke(app, ["new", "my scenario", "-o", str(tmp_path / "my scenario.toml")])
    assert spaced.exit_code == 0
    assert spaced.stdout.strip().endswith(f"cbca run '{tmp_path / 'my scenario.toml'}'")
