"""Agents and the parameters of the chapter's strategy, as plain dataclasses."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from cbca.api.trajectories import SetPoint, Trajectory
from cbca.behaviours.base import Behaviour
from cbca.behaviours.builtin import Vehicle
from cbca.core.sampling import LAWS as SAMPLING_LAWS  # name -> Law: the registry
from cbca.design import math as dmath

__all__ = ["BEYOND_R", "COMBINE", "OBSERVATION", "SAMPLING_LAWS", "Agent", "Strategy"]
BEYOND_R = ("unobserved", "held")
#: How an agent observes its neighbours: one schedule per neighbour (the chapter's (4.8),
#: (4.9)) or one sensor sweep of all of them (docs/multi-agent.md, section 5).
OBSERVATION = ("pair", "scan")
#: How an agent combines several held samples: the chapter's sum of (4.7), or "guard"
#: (docs/multi-agent.md, section 3); with one neighbour both are the chapter's law.
COMBINE = ("sum", "guard")


@dataclass(frozen=True)
class Strategy:
    """The design of an avoiding agent: (4.3)-(4.9), optionally (4.24).

    Parameters
    ----------
    mu : float
        Control bound: ||ua||, ||ud|| <= mu, ||u|| <= 2 mu (4.2) (m/s^2; unit mass).
    eta_x : float
        The agent's speed bound; kappa = mu/eta_x (4.3) (m/s).
    R : float
        Detection radius (m).
    T0 : float
        Smallest sampling step (s).
    rho : float
        Sampling/design parameter in (0, 1) of (4.9).
    eta_y : float
        The speed it assumes for every other agent (m/s).
    r, theta : float
        Avoidance radius (m) and design angle (rad); r_bar = (theta + 1) r.
    kappa_g, mu_g : float
        Tracking gain (1/s^2) and saturation (m/s^2) of g in (4.4).
    sampling : str
        "chapter" (4.9), "corrected" (cbca's schedule), "fixed" (``period``) or
        "continuous" (every step).
    first_sample : float
        Time of the first sample (s); 4.6.2 offsets y's samples by T0/2.
    beyond_R : str
        What a sample of an agent beyond R gives: "unobserved" (nothing: ua = 0 until the
        next sample, the physical reading) or "held" (y(t_k) is held, (4.8) literally).
    deadlock : bool
        Use (4.24) with ``epsilon`` and ``sigma`` (m/s^2).
    observation : str
        "pair" (one sampling schedule per neighbour, the chapter's) or "scan" (all
        neighbours at once, T_k from the nearest; docs/multi-agent.md, section 5).
    combine : str
        "sum" (the sum of (4.7) over the held samples, the chapter's reading) or "guard"
        (docs/multi-agent.md, section 3; needs ``observation = "scan"``).
    """

    mu: float
    eta_x: float
    R: float
    T0: float
    rho: float
    eta_y: float
    r: float
    theta: float
    kappa_g: float
    mu_g: float
    sampling: str = "corrected"
    period: float | None = None
    first_sample: float = 0.0
    beyond_R: str = "unobserved"
    deadlock: bool = False
    epsilon: float = 0.0
    sigma: float = 0.0
    observation: str = "pair"
    combine: str = "sum"

    @property
    def kappa(self) -> float:
        return self.mu / self.eta_x

    @property
    def r_bar(self) -> float:
        return (self.theta + 1.0) * self.r

    @property
    def h(self) -> float:
        return dmath.h(self.r_bar, self.rho, self.eta_x, self.eta_y)

    @property
    def Gamma(self) -> float:
        return dmath.Gamma(self.mu, self.h, self.r, self.R)

    @property
    def kappa_a(self) -> float:
        return dmath.kappa_a(self.mu, self.h, self.r, self.R)

    def with_(self, **changes) -> Strategy:
        return replace(self, **changes)


@dataclass
class Agent:
    """One agent: initial state, desired trajectory and how it moves.

    ``strategy`` is given for agents that run the chapter's law (behaviour ``vehicle`` or
    ``cooperative``); other agents move by their ``behaviour`` kernel.
    """

    name: str
    position: tuple[float, ...]
    velocity: tuple[float, ...] | None = None
    desired: Trajectory | None = None
    strategy: Strategy | None = None
    behaviour: Behaviour = field(default_factory=Vehicle)

    def __post_init__(self):
        self.position = tuple(float(v) for v in self.position)
        n = len(self.position)
        if self.velocity is None:
            self.velocity = (0.0,) * n
        self.velocity = tuple(float(v) for v in self.velocity)
        if self.desired is None:
            self.desired = SetPoint(self.position)

    @property
    def runs_strategy(self) -> bool:
        return self.behaviour.strategy

    @property
    def speed0(self) -> float:
        return float(np.linalg.norm(self.velocity))
