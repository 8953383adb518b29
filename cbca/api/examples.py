"""The chapter's two examples (Section 4.6) as ready-made agent lists.

4.6.1 (noncooperative): A = 20 m, w = 0.1 1/s, kappa_g = 25, mu_g = 60 N, eta_y = 2 m/s,
R = 10 m, T0 = 0.5 s, mu = 200 N, kappa = 50 (so eta_x = 4 m/s), rho = 0.8, r = 3.75 m,
theta = 0.1 rad; x(0) = (10, 0), y(0) = (-10, 0) from rest; 150 s. The obstacle's dynamics
are not given in the chapter: it follows y_d with the speed-saturated kinematic tracker
``ydot = sat_2(ydot_d + (y_d - y))`` (docs/chapter-notes.md: a double-integrator tracker would
overshoot eta_y).

4.6.2 (cooperative): mu = mu_y = 100 N, R = 10 m, kappa = 25 (eta_x = 4), kappa_y = 100/3
(eta_y = 3; the chapter rounds it to 33.3), kappa_g = 12.5, kappa_gy = 50/3 (16.7 in the
chapter: kappa_g eta_x/eta_y keeps the same ratio), mu_g = mu, rho = 0.95, T0 = 0.5 s,
r = 3.7 m, theta = 0.12 rad, (4.24) with epsilon = 0.8 and sigma = 10 N; x from
(-20, -20) to x_d = (20, 20), y from (20, 20) to y_d = (-20, -20) (docs/chapter-notes.md's reading of the
printed "x_d = y_d = [20, 20]"); x samples at 0, y's first sample at T0/2; 100 s.
"""

from __future__ import annotations

import math

from cbca.api.model import Agent, Strategy
from cbca.api.trajectories import Circle, SetPoint
from cbca.behaviours.builtin import Cooperative, Trajectory

DURATION_461 = 150.0
DURATION_462 = 100.0


def strategy_461(**changes) -> Strategy:
    """The vehicle's design of 4.6.1 (changes override fields, e.g. sampling="chapter")."""
    s = Strategy(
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
    )
    return s.with_(**changes)


def example_461(sampling: str = "chapter", **changes) -> list[Agent]:
    """4.6.1: the vehicle x and the obstacle y on opposite circles."""
    x = Agent(
        "x",
        (10.0, 0.0),
        desired=Circle((0.0, 0.0), 20.0, 0.1),
        strategy=strategy_461(sampling=sampling, **changes),
    )
    y = Agent(
        "y",
        (-10.0, 0.0),
        desired=Circle((0.0, 0.0), 20.0, -0.1, phase=math.pi),
        behaviour=Trajectory(speed=2.0, gain=1.0),
    )
    return [x, y]


def strategies_462(**changes) -> tuple[Strategy, Strategy]:
    common = dict(
        R=10.0, T0=0.5, rho=0.95, r=3.7, theta=0.12, deadlock=True, epsilon=0.8, sigma=10.0
    )
    common.update(changes)
    sx = Strategy(mu=100.0, eta_x=4.0, eta_y=3.0, kappa_g=12.5, mu_g=100.0, **common)
    sy = Strategy(
        mu=100.0, eta_x=3.0, eta_y=4.0, kappa_g=50.0 / 3.0, mu_g=100.0, first_sample=0.25, **common
    )
    return sx, sy


def example_462(sampling: str = "chapter", **changes) -> list[Agent]:
    """4.6.2: two cooperative vehicles swapping places (a deadlock without (4.24))."""
    sx, sy = strategies_462(sampling=sampling, **changes)
    x = Agent("x", (-20.0, -20.0), desired=SetPoint((20.0, 20.0)), strategy=sx)
    y = Agent(
        "y", (20.0, 20.0), desired=SetPoint((-20.0, -20.0)), strategy=sy, behaviour=Cooperative()
    )
    return [x, y]


# -- the antipodal circle swap (RVO2's "Circle" example), for crowds -------------------------

#: RVO2's Circle example: 250 agents on a circle of radius 200 m swap to the antipodes;
#: agent radius 1.5 m, max speed 2 m/s, neighbour distance 15 m (its time step 0.25 s; the
#: benchmark runs both at dt = 0.01 s). cbca keeps the ring spacing of that example
#: (2 pi 200/250 = 5.03 m) for every N, so the circle grows with N, and avoids with the
#: chapter's law: eta_x = eta_y = 2 m/s, R = 15 m, r = 3 m (two 1.5 m discs touching).
CIRCLE_SPACING = 2 * math.pi * 200.0 / 250
CIRCLE_SPEED = 2.0
CIRCLE_R = 15.0
CIRCLE_r = 3.0


#: The crowd design (docs/multi-agent.md): the circle swap's vehicle with R = 6.5 m on a
#: ring of 7 m spacing, so that at the goals nobody is within anybody's R and a goal is
#: reachable (with R = 15 m on the 5.03 m ring, neighbours keep pushing at the goals).
CROWD_R = 6.5
CROWD_SPACING = 7.0


def circle_swap_strategy(
    sampling: str = "corrected",
    *,
    R: float = CIRCLE_R,
    observation: str = "pair",
    combine: str = "sum",
) -> Strategy:
    """The cooperative design every agent of the circle swap uses (theta from (4.21))."""
    from cbca.design.optimum import min_theta

    mu, eta, T0, rho = 20.0, CIRCLE_SPEED, 0.25, 0.8
    theta = min_theta(CIRCLE_r, mu=mu, eta_x=eta, eta_y=eta, rho=rho, cooperative=True, mu_y=mu)
    theta = math.ceil(theta * 1e4) / 1e4  # just above the bound of (4.21)
    return Strategy(
        mu=mu,
        eta_x=eta,
        R=R,
        T0=T0,
        rho=rho,
        eta_y=eta,
        r=CIRCLE_r,
        theta=theta,
        kappa_g=mu / 10.0,
        mu_g=mu,
        sampling=sampling,
        deadlock=True,
        epsilon=0.8,
        sigma=2.0,
        observation=observation,
        combine=combine,
    )


def circle_radius(N: int, spacing: float = CIRCLE_SPACING) -> float:
    return N * spacing / (2 * math.pi)


def circle_swap(
    N: int,
    sampling: str = "corrected",
    *,
    R: float = CIRCLE_R,
    spacing: float = CIRCLE_SPACING,
    observation: str = "pair",
    combine: str = "sum",
) -> list[Agent]:
    """N cooperative agents evenly on a circle of arc spacing ``spacing``, each with x_d the
    antipodal point. ``crowd_swap`` is the same with the crowd design."""
    s = circle_swap_strategy(sampling, R=R, observation=observation, combine=combine)
    rad = circle_radius(N, spacing)
    agents = []
    for k in range(N):
        a = 2 * math.pi * k / N
        p = (rad * math.cos(a), rad * math.sin(a))
        agents.append(
            Agent(f"a{k}", p, desired=SetPoint((-p[0], -p[1])), strategy=s, behaviour=Cooperative())
        )
    return agents


def crowd_swap(N: int, combine: str = "guard") -> list[Agent]:
    """The circle swap with the crowd design: R = CROWD_R, ring spacing CROWD_SPACING, scan
    sampling, and the guard combination (or ``combine = "sum"``, the chapter's sum)."""
    return circle_swap(N, R=CROWD_R, spacing=CROWD_SPACING, observation="scan", combine=combine)
