"""Pair minima: the core's settled steps (bounds, steps skipped in advance) change nothing.

The core looks at most steps of a pair only through bounds (and skips a settled pair for
as many steps as its largest speeds allow); the minimum it reports must be the one a full
closest-approach look at every step gives: the same number and the same instant, bit for
bit. The full look is recomputed here from a run recorded at every step (the state at each
step's start and k1's velocities, which are what the core's Hermite paths use).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_core_kernels import S461, agents_461, agents_462

from cbca.api import Agent, Circle, SetPoint, simulate
from cbca.behaviours.builtin import Pursuing, Scripted, Trajectory
from cbca.core import geometry
from cbca.core._jit import python_entry

closest_approach = python_entry(geometry.closest_approach)  # (no Python entry of its own)


def _every_step_minimum(res, a, b):
    X, V, dt = res.positions, res.velocities, res.dt
    d = np.linalg.norm(X[0, a] - X[0, b])
    best, t_best = d, 0.0
    for s in range(1, len(res.times)):
        p0 = np.ascontiguousarray(X[s - 1, a] - X[s - 1, b])
        q0 = np.ascontiguousarray(V[s - 1, a] - V[s - 1, b])
        p1 = np.ascontiguousarray(X[s, a] - X[s, b])
        q1 = np.ascontiguousarray(V[s, a] - V[s, b])
        dm, sm = closest_approach(p0, q0, p1, q1, dt)
        if dm < best:
            best, t_best = dm, res.times[s - 1] + sm * dt
    return best, t_best


def _sprinter():
    # the obstacle waits on its set point, far off, then a pursuer sets off: the largest
    # speeds grow during the run, so steps skipped in advance must be re-derived
    x = Agent("x", (0.0, 0.0), desired=Circle((0.0, 0.0), 6.0, 0.3), strategy=S461)
    y = Agent("y", (30.0, 5.0), behaviour=Pursuing(target="x", speed=2.0, max_accel=0.5))
    z = Agent(
        "z",
        (-25.0, 0.0),
        desired=SetPoint((-25.0, 0.0)),
        behaviour=Trajectory(speed=1.0, gain=1.0),
    )
    return [x, y, z]


def _out_and_back():
    # a scripted agent passes at 12 m (outside R: the vehicle stays put), runs 30 m out
    # and comes straight back to 11 m at 2 m/s: the skips after the first pass are long
    # and end just before it returns (the bound's speeds are the runner's own)
    x = Agent("x", (0.0, 0.0), desired=SetPoint((0.0, 0.0)), strategy=S461)
    way = [[0.0, 12.0, -6.0], [3.0, 12.0, 0.0], [18.0, 42.0, 0.0], [33.5, 11.0, 0.0]]
    y = Agent("y", (12.0, -6.0), behaviour=Scripted(waypoints=way))
    return [x, y]


@pytest.mark.parametrize(
    "make, duration",
    [(agents_461, 40.0), (agents_462, 12.0), (_sprinter, 30.0), (_out_and_back, 34.0)],
    ids=["4.6.1", "4.6.2", "sprinter", "out-and-back"],
)
def test_pair_minima_equal_a_closest_approach_at_every_step(make, duration):
    agents = make()
    res = simulate(agents, duration, 1e-3)
    assert len(res.pairs) == len(agents) * (len(agents) - 1) // 2
    for pr in res.pairs:
        a, b = res.index(pr.a), res.index(pr.b)
        d, t = _every_step_minimum(res, a, b)
        assert pr.min_distance == d, (pr.a, pr.b)
        assert pr.min_distance_time == pytest.approx(t, abs=1e-12)
    assert np.max(res.speed(1)) > 1.0  # the obstacles did move
