"""Crowds: scan sampling, the guard combination, the run-time certificate and the crowd
bound (docs/multi-agent.md)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from cbca.api import simulate
from cbca.api import simulation as api_simulation
from cbca.api.examples import circle_swap, crowd_swap, example_461
from cbca.api.model import Agent
from cbca.api.trajectories import SetPoint
from cbca.behaviours.builtin import Cooperative
from cbca.core import law
from cbca.core._jit import python_entry
from cbca.core.layout import N_SP, SP_ETA_Y, SP_H, SP_KAPPA_A, SP_MU, SP_R, SP_r

# (the core's helpers have no Python entry: called through compiled shims)
guard = python_entry(law.guard)
avoidance_range = python_entry(law.avoidance_range)
summed_avoidance = python_entry(law.avoidance)
staleness_sin = python_entry(law.staleness_sin)

_FIELDS = ("observations", "gamma_switches", "region_events", "agent_stats")


def _same(a, b) -> None:
    for k in ("positions", "velocities", "controls", "final_positions", "final_velocities"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    for k in _FIELDS:
        assert np.array_equal(np.asarray(getattr(a, k)), np.asarray(getattr(b, k))), k
    assert [(p.a, p.b, p.min_distance, p.min_distance_time) for p in a.pairs] == [
        (p.a, p.b, p.min_distance, p.min_distance_time) for p in b.pairs
    ]


def _scan(agents, combine="guard"):
    for a in agents:
        if a.runs_strategy:
            a.strategy = a.strategy.with_(observation="scan", combine=combine)
    return agents


# ---- the law ----


def _SP():
    s = crowd_swap(2)[0].strategy
    SP = np.zeros((1, N_SP))
    SP[0, SP_MU], SP[0, SP_R], SP[0, SP_r], SP[0, SP_H] = s.mu, s.R, s.r, s.h
    SP[0, SP_KAPPA_A], SP[0, SP_ETA_Y] = s.kappa_a, s.eta_y
    return SP, s


def _held(*ys):
    Y = np.zeros((1, max(len(ys), 1), 3))
    for k, y in enumerate(ys):
        Y[0, k, : len(y)] = y
    return np.array([len(ys)], np.int64), Y


def test_guard_with_one_sample_in_h_is_the_chapter_law_with_it_alone():
    SP, s = _SP()
    # one sample within h (the pair branch), one between h and R
    ntrk, Y = _held((s.h - 0.5, 0.0), (0.0, -(s.h + 0.5)))
    ua0, ua1, ua2, nua, co, m, nS, br = guard(0, 0.1, 0.0, 0.0, 0.0, SP, ntrk, Y, 2)
    one = avoidance_range(0, 0.0, 0.0, 0.0, SP, Y, 0, 1)
    assert (ua0, ua1, ua2, nua, co) == one and nS == 1 and br == 0
    assert m == nua == pytest.approx(s.mu)  # w = 1 - m/mu = 0: tracking off


def test_opposing_neighbours_do_not_cancel_into_full_tracking():
    SP, s = _SP()
    d = 0.5 * (s.h + s.R)  # both between h and R, on opposite sides
    ntrk, Y = _held((d, 0.0), (-d, 0.0))
    summed = summed_avoidance(0, 0.0, 0.0, 0.0, SP, ntrk, Y)
    assert summed[3] == pytest.approx(0.0, abs=1e-9)  # the sum cancels: w = 1 (full tracking)
    ua0, ua1, _, nua, _, m, nS, _ = guard(0, 0.0, 0.0, 0.0, 0.0, SP, ntrk, Y, 2)
    single = avoidance_range(0, 0.0, 0.0, 0.0, SP, Y, 0, 1)[3]
    assert nS == 0 and m == pytest.approx(single) and m > 0
    assert 1.0 - m / s.mu < 1.0 - 0.99 * single / s.mu + 1e-12  # no stronger than one alone


@pytest.mark.parametrize("n", [2, 3])
def test_the_cone_points_away_from_every_neighbour_within_h(n):
    SP, s = _SP()
    age = 0.2
    ys = [(3.6, 0.0, 0.0), (0.0, 3.7, 0.0), (-2.0, 3.0, 0.0)]
    ntrk, Y = _held(*ys)
    ua0, ua1, ua2, nua, co, m, nS, br = guard(0, age, 0.0, 0.0, 0.0, SP, ntrk, Y, n)
    assert nS == 3 and br == 0 and nua == pytest.approx(s.mu) and m == s.mu
    c = np.array([ua0, ua1, ua2]) / s.mu
    for y in ys:
        e = -np.array(y) / np.linalg.norm(y)
        d = float(np.linalg.norm(y))
        assert c @ e >= staleness_sin(d, age, s.eta_y, s.r) - 1e-12


def test_the_cone_brakes_when_the_neighbours_surround_the_agent():
    SP, s = _SP()
    ntrk, Y = _held((3.5, 0.0), (-3.5, 0.0))  # opposite sides, both within h, stale
    ua0, ua1, ua2, nua, _, m, nS, br = guard(0, 0.3, 0.0, 0.0, 0.0, SP, ntrk, Y, 2)
    assert (ua0, ua1, ua2, nua) == (0.0, 0.0, 0.0, 0.0) and br == 1 and m == s.mu


# ---- runs ----


def test_two_agents_guard_and_sum_are_the_same_run():
    # with one neighbour an agent never holds two samples: "guard" is the chapter's law
    a = simulate(_scan(example_461("corrected"), "sum"), 40.0, 1e-2, record_every=50)
    b = simulate(_scan(example_461("corrected"), "guard"), 40.0, 1e-2, record_every=50)
    _same(a, b)


def test_a_crowd_is_bit_identical_for_any_thread_count():
    agents = crowd_swap(80)  # above the cell grid's threshold
    a = simulate(agents, 40.0, 1e-2, record_every=25, threads=1)
    b = simulate(agents, 40.0, 1e-2, record_every=25, threads=2)
    _same(a, b)
    assert len(a.observations) > 80 and len(a.region_events) >= 0


def test_a_larger_sample_capacity_gives_the_same_run(monkeypatch):
    agents = crowd_swap(24)
    a = simulate(agents, 60.0, 1e-2, record_every=100)
    monkeypatch.setattr(api_simulation, "_SCAN_K0", 1)  # overflows at once, grows, reruns
    b = simulate(agents, 60.0, 1e-2, record_every=100)
    _same(a, b)


def test_the_guard_crowd_swap_completes_without_omega_and_is_guaranteed_by_the_crowd_bound():
    agents = crowd_swap(20)
    goals = np.array([a.desired.position for a in agents])
    res = simulate(agents, 200.0, 1e-2, record_every=100)
    assert not res.entered_omega
    assert np.linalg.norm(res.final_positions - goals, axis=1).max() < 1.5
    assert res.pairs and all(p.guaranteed for p in res.pairs)
    assert {p.reason for p in res.pairs} == {"crowd bound (docs/multi-agent.md 4b)"}
    assert res.guaranteed


def test_the_summed_law_fails_the_certificate_where_neighbours_act_together():
    # the chapter's sum with scan sampling: no crowd bound; pairs are covered by Theorem 4.3
    # only while the certificate holds, and the circle swap lets several act together
    res = simulate(crowd_swap(20, combine="sum"), 120.0, 1e-2, record_every=100)
    failed = [p for p in res.pairs if p.certificate_failure is not None]
    assert failed, "the crowd never had two neighbours acting on one agent"
    for p in failed:
        t, obs, other = p.certificate_failure
        assert not p.guaranteed and p.reason.startswith(f"not guaranteed: at t = {t:.4g} s")
        assert obs in (p.a, p.b) and other not in (p.a, p.b)
    # the falsification property on this run: no pair that entered Omega is guaranteed
    assert all(not p.guaranteed for p in res.pairs if p.entered_omega)
    assert any(p.entered_omega for p in res.pairs)  # the sum cancels: the known failure


def test_a_pair_alone_in_a_scan_crowd_is_covered_by_its_theorem_with_the_certificate():
    # three agents: a pair that meets, and one far away (never observed): the pair's laws
    # are the two-agent law throughout, so Theorem 4.3 covers it with the certificate
    s = crowd_swap(2, combine="sum")[0].strategy
    agents = [
        Agent(
            "a", (-10.0, 0.0), desired=SetPoint((10.0, 0.0)), strategy=s, behaviour=Cooperative()
        ),
        Agent(
            "b", (10.0, 0.1), desired=SetPoint((-10.0, 0.1)), strategy=s, behaviour=Cooperative()
        ),
        Agent("c", (0.0, 80.0), strategy=s, behaviour=Cooperative()),
    ]
    res = simulate(agents, 40.0, 1e-2, record_every=100)
    ab = next(p for p in res.pairs if (p.a, p.b) == ("a", "b"))
    assert ab.min_distance < 6.0  # they did meet
    assert ab.certificate_failure is None and ab.guaranteed
    assert ab.reason == "Theorem 4.3, one neighbour acting whenever in W"


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"combine": "guard"}, "combine"),
        ({"observation": "scan", "beyond_R": "held"}, "beyond_R"),
        ({"observation": "sweep"}, "observation"),
        ({"combine": "max"}, "combine"),
    ],
)
def test_bad_observation_settings_are_refused_with_the_key(changes, key):
    agents = circle_swap(3)
    agents[1].strategy = agents[1].strategy.with_(**changes)
    with pytest.raises(ValueError, match=rf"agent 'a1': strategy\.{key}"):
        simulate(agents, 1.0, 1e-2)


def test_one_observation_model_per_run():
    agents = circle_swap(3)
    agents[0].strategy = agents[0].strategy.with_(observation="scan")
    with pytest.raises(ValueError, match="strategy.observation: every strategy agent"):
        simulate(agents, 1.0, 1e-2)


def test_scan_refuses_a_step_longer_than_T0():
    agents = _scan(crowd_swap(3))
    with pytest.raises(ValueError, match=r"strategy\.observation: .*dt <= T0"):
        simulate(agents, 3.0, 0.5)


def test_the_scan_core_runs_without_the_jit_and_gives_the_same_numbers(tmp_path):
    code = textwrap.dedent(
        """
        import sys, numpy as np
        from cbca.api import simulate
        from cbca.api.examples import crowd_swap
        r = simulate(crowd_swap(6), 6.0, 1e-2, record_every=10)
        np.savez(sys.argv[1], x=r.positions, u=r.controls, m=[p.min_distance for p in r.pairs])
        """
    )
    outs = []
    for mode, env in (("nojit", {"NUMBA_DISABLE_JIT": "1"}), ("jit", {})):
        out = tmp_path / f"{mode}.npz"
        p = subprocess.run(
            [sys.executable, "-c", code, str(out)],
            env={**os.environ, **env},
            capture_output=True,
            text=True,
        )
        assert p.returncode == 0, p.stderr
        outs.append(np.load(out))
    for k in ("x", "u", "m"):
        np.testing.assert_allclose(outs[0][k], outs[1][k], rtol=0, atol=1e-12, err_msg=k)


def test_hold_steps_never_lengthen_the_law():
    from cbca.core import scan

    hold_steps = python_entry(scan.hold_steps)

    for T, dt in ((0.25, 0.01), (0.6826, 0.01), (0.25, 0.1), (0.3, 0.1), (1e-3, 0.01), (0.0, 0.1)):
        k = hold_steps(T, dt)
        assert k >= 1 and (k * dt <= T + 1e-9 or k == 1)
        assert math.isclose(k, max(1, math.floor(T / dt + 1e-9)))


# ---- scenario files ----

_RING = os.path.join(os.path.dirname(__file__), "..", "scenarios", "sweeps", "crowd-ring.toml")


@pytest.mark.parametrize(
    "edit, message",
    [
        (('combine = "guard"', 'combine = "gaurd"'), r"agents\[0\]\.strategy\.combine: .*'guard'"),
        (
            ('observation = "scan", combine = "guard"', 'observation = "pair", combine = "sum"'),
            r"agents\[1\]\.strategy\.observation: every strategy agent must observe the same way",
        ),
        (
            ('sampling = "corrected",', 'sampling = "corrected", beyond_R = "held",'),
            r"agents\[0\]\.strategy\.beyond_R: observation = \"scan\" holds nothing beyond R",
        ),
    ],
)
def test_the_loader_names_the_key_of_a_bad_crowd_setting(edit, message):
    from cbca.scenario import ScenarioError, loads

    text = open(_RING, encoding="utf-8").read().replace(*edit, 1)
    with pytest.raises(ScenarioError, match=message):
        loads(text)


def test_the_shipped_crowd_files_load_as_scan_and_guard():
    from cbca.scenario import load

    root = os.path.join(os.path.dirname(__file__), "..", "scenarios")
    for f in ("mixed-crowd.toml", os.path.join("sweeps", "crowd-ring.toml")):
        scn = load(os.path.join(root, f))
        s = [a.strategy for a in scn.agents if a.runs_strategy]
        assert {x.observation for x in s} == {"scan"} and {x.combine for x in s} == {"guard"}
        assert "crowd-certificate" in {w.code for w in scn.warnings}
