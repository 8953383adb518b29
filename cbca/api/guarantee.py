"""Which theorem covers each pair of a run, and whether its conditions truly hold.

``chapter_conditions_hold`` reports the chapter's claims as printed (Theorem 4.2 or 4.3,
the initial state, (4.5) and mu_g <= mu). ``guaranteed`` also needs the sampling
conditions that make them sufficient for the law in use (:func:`cbca.design.conditions.
sampling_conditions`; never true for (4.9)), only two agents (the theorems are about
pairs), and no broken runtime assumption (another agent faster than the eta_y assumed
for it, (4.5) broken along the way, a speed above eta_x).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from cbca.api.model import Agent
from cbca.api.trajectories import sup_feedforward
from cbca.design.conditions import (
    Condition,
    crowd_conditions,
    initial_conditions,
    tracking_conditions,
)
from cbca.design.conditions import chapter_conditions as _chapter_conditions
from cbca.design.sampling import sampling_conditions


@dataclass
class PairGuarantee:
    """The theorem that covers a pair and its conditions (before the run)."""

    a: int
    b: int
    theorem: str  # "4.2", "4.3" or "" (no agent of the pair runs the strategy)
    r: float
    r_bar: float
    observer: int  # the strategy agent whose design sets r (a for 4.3)
    chapter: list[Condition] = field(default_factory=list)
    extra: list[Condition] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    #: scan sampling, both agents combining by "guard": the crowd bound's K1, K2 with the
    #: pair's sampling, initial and tracking conditions (docs/multi-agent.md, 4b); else None
    crowd: list[Condition] | None = None
    #: scan sampling: the pair theorem covers the pair only while the run-time certificate
    #: holds (docs/multi-agent.md, 4a); decided after the run
    needs_certificate: bool = False

    @property
    def crowd_bound_holds(self) -> bool:
        return self.crowd is not None and all(c.holds for c in self.crowd) and not self.notes

    @property
    def chapter_conditions_hold(self) -> bool:
        return bool(self.theorem) and all(c.holds for c in self.chapter)

    @property
    def sufficient(self) -> bool:
        return self.chapter_conditions_hold and all(c.holds for c in self.extra) and not self.notes


@functools.lru_cache(maxsize=4096)
def _chapter_cached(**kw) -> list[Condition]:
    return _chapter_conditions(**kw)


def chapter_conditions(**kw) -> list[Condition]:
    return list(_chapter_cached(**kw))


def _same_design(s, t) -> bool:
    keys = ("R", "T0", "rho", "r", "theta")
    return all(
        abs(getattr(s, k) - getattr(t, k)) <= 1e-12 * max(1.0, abs(getattr(s, k))) for k in keys
    )


def _tracking(agent: Agent, duration: float, n: int) -> list[Condition]:
    return list(_tracking_of(agent.strategy, agent.desired, duration, n))


@functools.lru_cache(maxsize=4096)
def _tracking_of(s, desired, duration: float, n: int) -> list[Condition]:
    sup = sup_feedforward(desired, s.kappa, duration, n)
    return tracking_conditions(mu=s.mu, mu_g=s.mu_g, sup_xdd_plus_kappa_xd=sup)


def _sampling(agent: Agent, distance: float, cooperative: bool) -> list[Condition]:
    return list(_sampling_of(agent.strategy, distance, cooperative))


@functools.lru_cache(maxsize=65536)
def _sampling_of(s, distance: float, cooperative: bool) -> list[Condition]:
    return sampling_conditions(
        s.sampling,
        eta_x=s.eta_x,
        eta_y=s.eta_y,
        rho=s.rho,
        r=s.r,
        theta=s.theta,
        R=s.R,
        T0=s.T0,
        first_sample_delay=s.first_sample,
        initial_distance=distance,
        period=s.period,
        cooperative=cooperative,
        sense_beyond_R=s.beyond_R == "held",
    )


def pair_guarantees(
    agents: list[Agent], duration: float, pairs: list[tuple[int, int]] | None = None
) -> list[PairGuarantee]:
    """One :class:`PairGuarantee` per unordered pair (a < b), in pair order.

    ``pairs`` restricts the list to those pairs (crowds: only the pairs that met). The
    conditions are memoised by their inputs, so agents that share a design cost one
    evaluation, not one per pair.
    """
    n = len(agents[0].position)
    out = []
    N = len(agents)
    if pairs is None:
        pairs = [(a, b) for a in range(N) for b in range(a + 1, N)]
    for a, b in pairs:
        A, B = agents[a], agents[b]
        d0 = float(np.linalg.norm(np.subtract(A.position, B.position)))
        if not (A.runs_strategy or B.runs_strategy):
            out.append(PairGuarantee(a, b, "", 0.0, 0.0, -1))
            continue
        if A.runs_strategy and B.runs_strategy and _same_design(A.strategy, B.strategy):
            s, t = A.strategy, B.strategy
            g = PairGuarantee(a, b, "4.3", s.r, s.r_bar, a)
            g.chapter = chapter_conditions(
                mu=s.mu,
                eta_x=s.eta_x,
                eta_y=t.eta_x,
                R=s.R,
                T0=s.T0,
                rho=s.rho,
                r=s.r,
                theta=s.theta,
                cooperative=True,
                mu_y=t.mu,
            )
            g.chapter += _start_and_tracking(A, B, d0, duration, n)
            g.extra = _sampling(A, d0, True) + _sampling(B, d0, True)
            if s.eta_y + 1e-12 < t.eta_x or t.eta_y + 1e-12 < s.eta_x:
                g.notes.append(
                    f"agents assume eta_y = {s.eta_y:g} and {t.eta_y:g} for each other, "
                    f"below the other's eta_x ({t.eta_x:g}, {s.eta_x:g})"
                )
        else:
            # Theorem 4.2 from the point of view of the (first) strategy agent
            o, other = (a, B) if A.runs_strategy else (b, A)
            obs = agents[o]
            s = obs.strategy
            g = PairGuarantee(a, b, "4.2", s.r, s.r_bar, o)
            g.chapter = chapter_conditions(
                mu=s.mu,
                eta_x=s.eta_x,
                eta_y=s.eta_y,
                R=s.R,
                T0=s.T0,
                rho=s.rho,
                r=s.r,
                theta=s.theta,
            )
            g.chapter += initial_conditions(
                distance=d0, r_bar=s.r_bar, r=s.r, speed_x=obs.speed0, eta_x=s.eta_x
            )
            g.chapter += _tracking(obs, duration, n)
            g.extra = _sampling(obs, d0, False)
            bound = (
                other.behaviour.speed_bound() if not other.runs_strategy else other.strategy.eta_x
            )
            if bound is None:
                pass  # no declared bound: the speed measured in the run decides
            elif bound > s.eta_y * (1 + 1e-12):
                g.notes.append(
                    f"agent {other.name!r} may move at {bound:g} m/s > eta_y = {s.eta_y:g} "
                    f"assumed by {obs.name!r}"
                )
        scan = any(X.runs_strategy and X.strategy.observation == "scan" for X in (A, B))
        if N > 2 and scan:
            g.needs_certificate = True
            g.crowd = _crowd(A, B, d0, duration, n)
        elif N > 2:
            g.notes.append(
                f"{N} agents: Theorems 4.2 and 4.3 cover two agents; with more, ua is a "
                "scaled sum, which the chapter does not analyse"
            )
        out.append(g)
    return out


def _start_and_tracking(A: Agent, B: Agent, d0: float, duration: float, n: int) -> list:
    """The initial-state conditions of a pair of strategy agents of the same design, and
    (4.5) for both: shared by Theorem 4.3 and the crowd bound (K4, Lemma 4.1)."""
    s, t = A.strategy, B.strategy
    out = initial_conditions(
        distance=d0,
        r_bar=s.r_bar,
        r=s.r,
        speed_x=A.speed0,
        eta_x=s.eta_x,
        speed_y=B.speed0,
        eta_y=t.eta_x,
    )
    return out + _tracking(A, duration, n) + _tracking(B, duration, n)


def _crowd(A: Agent, B: Agent, d0: float, duration: float, n: int) -> list[Condition] | None:
    """The crowd bound's conditions for a pair of guard agents (docs/multi-agent.md, 4b):
    K1, K2, the sampling conditions of both (K3), the initial state (K4) and (4.5) for both
    (Lemma 4.1); None unless both run the strategy with combine = "guard"."""
    if not (A.runs_strategy and B.runs_strategy):
        return None
    s, t = A.strategy, B.strategy
    if s.combine != "guard" or t.combine != "guard" or not _same_design(s, t):
        return None
    out = crowd_conditions(
        kappa_x=s.kappa, kappa_y=t.kappa, r=s.r, r_bar=s.r_bar, eta_x=s.eta_x, eta_y=s.eta_y
    )
    out += _start_and_tracking(A, B, d0, duration, n)
    out += _sampling(A, d0, True) + _sampling(B, d0, True)
    return out
