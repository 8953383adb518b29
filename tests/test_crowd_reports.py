"""Reports that scale: a crowd's failures and warnings grouped (a count, the worst first, short
lines), every pair in the JSON report and the JUnit text, and a crowd's recording limited to
the pairs that came nearest."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cbca import output
from cbca.run import Outcome, evaluate, junit_xml
from cbca.run.checks import GROUP_CONDITIONS_ABOVE
from cbca.scenario import loads_document
from cbca.scenario.warning import MAX_NAME, WORST_SHOWN, make_warning

LINE = 200


def _ring(N: int, spacing: float, duration: float = 4.0, name: str = "a") -> dict:
    """N cooperative agents on a ring ``spacing`` m apart swapping to the antipodes, the
    design of cbca.api.examples.circle_swap (r = 3 m, r_bar = 3.41 m)."""
    from cbca.api.examples import circle_swap_strategy

    s = circle_swap_strategy()
    keys = ("mu", "eta_x", "R", "T0", "rho", "eta_y", "kappa_g", "mu_g", "sampling")
    strategy = {k: getattr(s, k) for k in keys} | {"design": "given", "r": s.r, "theta": s.theta}
    rad = N * spacing / (2 * math.pi)
    agents = []
    for k in range(N):
        a = 2 * math.pi * k / N
        p = [rad * math.cos(a), rad * math.sin(a)]
        agents.append(
            {
                "name": f"{name}{k}",
                "position": p,
                "behaviour": "cooperative",
                "desired": {"type": "set_point", "position": [-p[0], -p[1]]},
                "strategy": strategy,
            }
        )
    return {
        "schema": 1,
        "name": "ring",
        "description": "a ring of cooperative agents swapping to the antipodes",
        "duration": duration,
        "dt": 0.05,
        "dim": 2,
        "deadlock": {"enabled": True, "epsilon": 0.8, "sigma": 2.0},
        "agents": agents,
    }


@pytest.fixture(scope="module")
def crowd():
    """24 agents 3.27 m apart (inside W, outside Omega): every neighbour pair starts in W
    and enters Omega as the ring closes."""
    from cbca.api import simulate

    scn = loads_document(_ring(24, 3.27))
    res = simulate(scn.agents, scn.duration, scn.dt, record_every=10)
    checks, met, report = evaluate(scn, res)
    o = Outcome(file="ring.toml", status="ran", name=scn.name, expected=scn.expect)
    o.warnings, o.passed, o.report = list(scn.warnings), met, report
    return scn, res, o


def _depth(p: dict) -> float:
    return p["r"] - p["min_distance"]


def test_failed_omega_grouped_worst_first(crowd):
    _, res, o = crowd
    bad = [p for p in o.report["pairs"] if p["entered_omega"]]
    assert len(bad) > WORST_SHOWN
    lines = output.failed_checks(o.report)
    omega = [x for x in lines if x.startswith("omega: ")]
    assert omega[0].startswith(f"omega: {len(bad)} pairs entered Omega, the deepest")
    assert len(omega) == 1 + WORST_SHOWN
    worst = sorted(bad, key=_depth, reverse=True)[:WORST_SHOWN]
    for line, p in zip(omega[1:], worst, strict=True):
        assert line.startswith(f"omega: {p['a']}-{p['b']} came to ")
    assert all(len(x) <= LINE for x in output.explanation_text(o).splitlines())
    (check,) = [c for c in o.report["checks"] if c["name"] == "omega"]
    assert check["detail"].startswith(f"{len(bad)} pairs came inside r, the deepest ")
    assert len(check["detail"]) <= LINE + 50


def test_few_pairs_listed_each(crowd):
    _, _, o = crowd
    report = dict(o.report)
    pairs = [dict(p) for p in report["pairs"]]
    inside = [p for p in pairs if p["entered_omega"]]
    for p in inside[2:]:
        p["entered_omega"] = False
    report["pairs"] = pairs
    lines = [x for x in output.failed_checks(report) if x.startswith("omega: ")]
    assert len(lines) == 2  # no count line
    want = sorted(inside[:2], key=_depth, reverse=True)
    assert [x.split(" came")[0] for x in lines] == [f"omega: {p['a']}-{p['b']}" for p in want]


def test_junit_text_has_every_pair(crowd):
    _, _, o = crowd
    bad = [p for p in o.report["pairs"] if p["entered_omega"]]
    xml = junit_xml([o])
    import xml.etree.ElementTree as ET

    failure = ET.fromstring(xml).find("testcase/failure")
    assert len(failure.get("message")) <= LINE + 60
    text = failure.text.splitlines()
    assert text[0] == failure.get("message")
    assert sorted(x.split(" came")[0] for x in text[1:]) == sorted(
        f"omega: {p['a']}-{p['b']}" for p in bad
    )


def test_warning_details_hold_every_pair(crowd):
    scn, _, o = crowd
    details = {d["code"]: d for d in o.report["warning_details"]}
    w = details["initial-outside-w"]
    assert w["count"] == len(w["pairs"]) == 24  # every neighbour pair of the ring
    assert o.report["warnings"] == [str(x) for x in scn.warnings]
    for x in output.warning_lines(scn.warnings):
        assert len(x) <= LINE


def test_crowd_conditions_grouped(crowd):
    _, res, o = crowd
    assert len(res.pairs) > GROUP_CONDITIONS_ABOVE
    conds = o.report["conditions"]
    assert sum(c["pairs"] for c in conds) == sum(len(p.conditions) for p in res.pairs)
    keys = [tuple((k, v) for k, v in c.items() if k not in ("pair", "pairs")) for c in conds]
    assert len(keys) == len(set(keys))  # each distinct condition once


def test_long_names_shortened():
    names = ("x" * 300, "y" * 300, "z" * 300)
    P = np.array([[0, 1], [0, 2], [1, 2]], np.int64)
    w = make_warning("initial-outside-w", names=names, pair_index=P, value=1.0, limit=2.0)
    (line,) = output.warning_lines([w])
    assert len(line) <= LINE and line.endswith(" [cbca explain initial-outside-w]")
    assert w.pairs[0] == (names[0], names[1])  # the full names stay on the object
    assert output.MAX_NAME == MAX_NAME


def test_design_lines_of_a_crowd():
    from cbca.scenario import DesignNote

    notes = [
        DesignNote(f"agent{k}", "4.3", 2.0, 20.0, 3.0, 0.1377, 3.41, (3.0, 0.14))
        for k in range(500)
    ]
    (line,) = output.design_lines(notes)
    assert line.startswith("optimal: Theorem 4.3 for 500 agents (agent0, agent1, agent2, ...)")
    assert len(line) <= LINE
    few = output.design_lines(notes[:2])
    assert few == ["optimal: Theorem 4.3 for agent0, agent1 (r = 3 m, theta = 0.1377 rad)"]


def test_crowd_recording_shows_the_nearest_pairs(crowd):
    pytest.importorskip("rerun")
    from cbca.record import RunInfo
    from cbca.record.rerun.scene import MAX_PAIRS_SHOWN, Scene

    scn, res, o = crowd
    info = RunInfo(name=scn.name, stem="ring", dim=2, agents=scn.agents, summary=o.report)
    sc = Scene.build(info, res)
    assert sc.crowd and len(sc.shown) == MAX_PAIRS_SHOWN
    margin = sorted(p.min_distance - p.r for p in res.pairs)
    assert max(p.min_distance - p.r for p in sc.shown) <= margin[MAX_PAIRS_SHOWN - 1]
    shown = {(p.a, p.b) for p in sc.shown}
    for i, j, rows in sc.observed_pairs():
        a, b = sorted((i, j))
        assert (sc.names[a], sc.names[b]) in shown
        assert np.all(rows.observer == i) and np.all(rows.observed == j)
        assert np.all(np.diff(rows.t) >= 0)


def test_observed_pairs_as_before():
    """The grouping by sort gives what the masks per pair gave (small scenarios)."""
    pytest.importorskip("rerun")
    from cbca.api import simulate
    from cbca.record import RunInfo
    from cbca.record.rerun.scene import Scene

    scn = loads_document(_ring(4, 8.0, duration=2.0))
    res = simulate(scn.agents, scn.duration, scn.dt, record_every=5)
    sc = Scene.build(RunInfo(name="r", stem="r", dim=2, agents=scn.agents), res)
    assert not sc.crowd
    obs = res.observations
    keys = np.unique(np.stack([obs.observer, obs.observed], axis=1).astype(np.int64), axis=0)
    old = [(int(i), int(j), obs[(obs.observer == i) & (obs.observed == j)]) for i, j in keys]
    new = sc.observed_pairs()
    assert [(i, j) for i, j, _ in new] == [(i, j) for i, j, _ in old]
    for (_, _, a), (_, _, b) in zip(new, old, strict=True):
        assert np.array_equal(a, b)
