"""The worst cases of the guarantee, under the chapter's (4.9) and under cbca's corrected law.

Under (4.9) a sample taken while the other agent is far is held for up to
rho R/(eta_x+eta_y) = 1.33 s (4.6.1 design) while the pair may close by 8 m: the avoidance
control acts on a stale sample in the very window the proof of Lemma 4.2 relies on, and
head-on runs of the chapter's own design enter Omega. These tests keep that finding: they
expect entries under (4.9), and none under the corrected law (docs/corrected-sampling.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cbca.api import Agent, Line, SetPoint, simulate
from cbca.api.examples import strategies_462, strategy_461
from cbca.behaviours.builtin import Cooperative, Pursuing

DT = 1e-3
R_461 = 3.75
R_BAR_461 = 4.125
V_LIMIT = (200.0 - 60.0) / 50.0  # (4.5) at its limit: kappa ||xd_dot|| = mu - mu_g


def pursuit(D, sampling, angle=0.0):
    """Vehicle at (0, 0) moving at eta_x = 4 m/s along +x, its x_d a line at the (4.5) limit
    towards a pursuer that starts at distance D and heads straight at it at eta_y = 2 m/s."""
    x = Agent(
        "x",
        (0.0, 0.0),
        velocity=(4.0, 0.0),
        desired=Line((0.0, 0.0), (V_LIMIT, 0.0)),
        strategy=strategy_461(sampling=sampling),
    )
    y = Agent(
        "y", (D * math.cos(angle), D * math.sin(angle)), behaviour=Pursuing(target="x", speed=2.0)
    )
    duration = round((D / 6.0 + 8.0) / DT) * DT
    return simulate([x, y], duration, DT, record_every=1000)


DISTANCES = np.round(np.arange(R_BAR_461 + 0.075, 30.0, 0.2), 3)  # just beyond r_bar to 3R


@pytest.fixture(scope="module", params=["chapter", "corrected"])
def head_on(request):
    return request.param, [pursuit(float(D), request.param) for D in DISTANCES]


def test_head_on_pursuit(head_on):
    sampling, runs = head_on
    dmin = np.array([r.pairs[0].min_distance for r in runs])
    assert all(r.pairs[0].chapter_conditions_hold for r in runs)
    if sampling == "chapter":
        # the finding: the chapter's own design enters Omega under its own sampling law
        assert np.sum(dmin < R_461) >= 10, dmin.min()
        assert not any(r.pairs[0].guaranteed for r in runs)
    else:
        assert dmin.min() >= R_461, (DISTANCES[dmin.argmin()], dmin.min())
        assert all(r.pairs[0].guaranteed for r in runs)


@pytest.mark.parametrize("sampling", ["chapter", "corrected"])
def test_random_approach_angles(sampling):
    rng = np.random.default_rng(461)
    dmin = []
    for _ in range(40):
        D = float(rng.uniform(R_BAR_461 + 0.1, 20.0))
        ang = float(rng.uniform(-math.pi, math.pi))
        r = pursuit(D, sampling, ang)
        dmin.append(r.pairs[0].min_distance)
    dmin = np.array(dmin)
    if sampling == "corrected":
        assert dmin.min() >= R_461
    else:
        assert np.any(dmin < R_461), dmin.min()


def cooperative_head_on(D, sampling):
    """The 4.6.2 pair head-on at distance D, both at full speed towards each other."""
    sx, sy = strategies_462(sampling=sampling)
    x = Agent(
        "x", (-D / 2, 0.0), velocity=(4.0, 0.0), desired=SetPoint((D / 2 + 20.0, 0.0)), strategy=sx
    )
    y = Agent(
        "y",
        (D / 2, 0.0),
        velocity=(-3.0, 0.0),
        desired=SetPoint((-D / 2 - 20.0, 0.0)),
        strategy=sy,
        behaviour=Cooperative(),
    )
    duration = round((D / 7.0 + 10.0) / DT) * DT
    return simulate([x, y], duration, DT, record_every=1000)


@pytest.mark.parametrize("sampling", ["chapter", "corrected"])
def test_cooperative_head_on(sampling):
    Ds = np.arange(4.3, 30.0, 0.5)
    runs = [cooperative_head_on(float(D), sampling) for D in Ds]
    dmin = np.array([r.pairs[0].min_distance for r in runs])
    assert all(r.pairs[0].theorem == "4.3" and r.pairs[0].chapter_conditions_hold for r in runs)
    if sampling == "corrected":
        guaranteed = np.array([r.pairs[0].guaranteed for r in runs])
        # y's first sample comes at T0/2: the pair must start at least
        # r_bar + (eta_x+eta_y) T0/2 = 4.144 + 1.75 m apart (condition C2)
        assert np.array_equal(guaranteed, Ds >= 1.12 * 3.7 + 7 * 0.25)
        assert dmin[guaranteed].min() >= 3.7
    else:
        assert np.any(dmin < 3.7), dmin.min()
