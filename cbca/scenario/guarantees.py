"""The scenario's warnings from the conditions of the guarantee, without visiting every pair.

The conditions of a pair (:func:`cbca.api.guarantee.pair_guarantees`) depend on the pair's
agents through their designs, except for three kinds:

* the agent's own: its initial speed and its desired trajectory ((4.4)-(4.5)), checked once
  per agent;
* the pair's distance: the start outside W and cbca's C2 (first sample in time), which can
  fail only for pairs closer than the largest threshold, found by a sort-and-sweep
  (:func:`near_pairs`);
* everything else, the same for every pair of two *classes* of agents (same strategy, same
  declared speed bound): evaluated once on one representative pair per ordered pair of
  classes.

So N agents of K designs cost O(N log N + K^2 + near pairs) instead of N^2/2 evaluations;
``tests/test_scenario.py`` checks that the result equals the pair-by-pair one. Failing
conditions are grouped per code into :class:`~cbca.scenario.warning.ScenarioWarning`.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from cbca.api import Agent
from cbca.api.guarantee import pair_guarantees
from cbca.api.trajectories import sup_feedforward
from cbca.design.conditions import initial_conditions, tracking_conditions
from cbca.scenario.warning import CODES, ScenarioWarning, _short, make_warning

__all__ = ["guarantee_warnings", "near_pairs"]

# condition names of cbca.design -> warning codes
_DIST = {"initial_outside_W": "initial-outside-w", "first_sample_in_time": "first-sample-in-time"}
_OWN = {"initial_speed_x", "initial_speed_y", "mu_g_positive", "mu_g_le_mu"}
_OWN |= {"desired_trajectory_bound"}
_NOTE_FAST = re.compile(r"agent .* may move at ")
_NOTE_COOP = re.compile(r"agents assume eta_y = ")
_NOTE_CROWD = re.compile(r"\d+ agents: Theorems 4\.2 and 4\.3 cover two agents")


def _code(name: str) -> str:
    return name.lower().replace("_", "-")


def near_pairs(positions: np.ndarray, radius: float) -> np.ndarray:
    """Every pair (a < b) of points at most ``radius`` apart: (P, 2) int64, sorted.

    A sort along the first axis and a sweep: O(N log N) plus the candidates in each
    point's slab, not N^2/2 distances.
    """
    X = np.asarray(positions, dtype=float)
    N = len(X)
    if N < 2 or not radius >= 0.0:
        return np.zeros((0, 2), np.int64)
    order = np.argsort(X[:, 0], kind="stable")
    xs = X[order, 0]
    hi = np.searchsorted(xs, xs + radius, side="right")
    out = []
    with np.errstate(all="ignore"):
        for k in range(N):
            if hi[k] <= k + 1:
                continue
            cand = order[k + 1 : hi[k]]
            d = np.sqrt(((X[cand] - X[order[k]]) ** 2).sum(axis=1))
            hit = cand[d <= radius]
            if len(hit):
                i = order[k]
                out.append(np.stack([np.minimum(i, hit), np.maximum(i, hit)], axis=1))
    if not out:
        return np.zeros((0, 2), np.int64)
    P = np.concatenate(out).astype(np.int64)
    return P[np.lexsort((P[:, 1], P[:, 0]))]


def _class_pairs(A: np.ndarray, B: np.ndarray, same: bool) -> np.ndarray:
    """Every (a, b) with a in A, b in B, a < b (A, B sorted index arrays)."""
    if same:
        i, j = np.triu_indices(len(A), k=1)
        return np.stack([A[i], A[j]], axis=1)
    a = np.repeat(A, len(B))
    b = np.tile(B, len(A))
    keep = a < b
    return np.stack([a[keep], b[keep]], axis=1)


class _Collector:
    """Failing conditions per code: (margin, value, limit, pairs or agents, detail)."""

    def __init__(self) -> None:
        self.by_code: dict[str, list] = {}

    def add(self, code: str, margin, value, limit, where, detail="", key=""):
        m = margin if isinstance(margin, float) and math.isfinite(margin) else -math.inf
        self.by_code.setdefault(code, []).append((m, value, limit, where, detail, key))


def _same_design(s, t) -> bool:
    # as cbca.api.guarantee decides Theorem 4.3: the same R, T0, rho, r and theta
    keys = ("R", "T0", "rho", "r", "theta")
    return all(
        abs(getattr(s, k) - getattr(t, k)) <= 1e-12 * max(1.0, abs(getattr(s, k))) for k in keys
    )


def _observed_agents(agents: list[Agent], strat: list[bool]) -> list[int]:
    """The strategy agents whose own conditions some pair checks (as observer or in 4.3).

    Agent i is the observer of every pair (i, j > i); the last agent only of pairs with an
    earlier non-strategy agent, or (Theorem 4.3) with an earlier agent of the same design.
    """
    N = len(agents)
    out = []
    seen_plain = False  # a non-strategy agent before i
    designs: list = []  # the distinct strategies before i
    for i in range(N):
        if strat[i]:
            s = agents[i].strategy
            if i < N - 1 or seen_plain or any(_same_design(t, s) for t in designs):
                out.append(i)
            if s not in designs:
                designs.append(s)
        else:
            seen_plain = True
    return out


def guarantee_warnings(
    agents: list[Agent], horizon: float, bounds: list[float | None]
) -> list[ScenarioWarning]:
    """The warnings of the conditions of every pair, grouped per code.

    Parameters
    ----------
    agents : list of Agent
        The validated agents.
    horizon : float
        How long the desired trajectories are scanned for (4.5), s.
    bounds : list of float or None
        Each agent's declared speed bound (``behaviour.speed_bound()``; None for strategy
        agents and behaviours without one).

    Returns
    -------
    list of ScenarioWarning
        In the order of :data:`~cbca.scenario.warning.CODES`.
    """
    names = tuple(a.name for a in agents)
    N = len(agents)
    strat = [a.runs_strategy for a in agents]
    if not any(strat):
        return [make_warning("no-strategy-agent", names=())]
    keys: dict[Any, int] = {}
    cls_of = []
    for i, a in enumerate(agents):
        key = (strat[i], a.strategy if strat[i] else None, None if strat[i] else bounds[i])
        cls_of.append(keys.setdefault(key, len(keys)))
    members = [
        np.array([i for i in range(N) if cls_of[i] == c], np.int64) for c in range(len(keys))
    ]
    col = _Collector()
    n = len(agents[0].position)

    # 1. one representative pair per ordered pair of classes
    for c1, A in enumerate(members):
        for c2, B in enumerate(members):
            if not (strat[A[0]] or strat[B[0]]):
                continue
            same = c1 == c2
            if (same and len(A) < 2) or (not same and A[0] > B[-1]):
                continue
            i, j = int(A[0]), int(B[-1])
            (g,) = pair_guarantees(agents, horizon, pairs=[(i, j)])
            if not g.theorem:
                continue
            where = _class_pairs(A, B, same)
            for c in g.chapter + g.extra:
                if c.holds or c.name in _DIST or c.name in _OWN:
                    continue
                code = _code(c.name)
                code = code if code in CODES else "pair-note"
                col.add(code, c.margin, c.value, c.limit, where, c.equation)
            for note in g.notes:
                if _NOTE_CROWD.match(note):
                    continue
                if _NOTE_FAST.match(note):
                    o = g.observer
                    other = j if o == i else i
                    v = bounds[other] if not strat[other] else agents[other].strategy.eta_x
                    lim = agents[o].strategy.eta_y
                    col.add("faster-than-assumed", lim - v, v, lim, where, note, (o, other))
                elif _NOTE_COOP.match(note):
                    s, t = agents[i].strategy, agents[j].strategy
                    v, lim = (s.eta_y, t.eta_x) if s.eta_y < t.eta_x else (t.eta_y, s.eta_x)
                    col.add("cooperative-speeds", v - lim, v, lim, where, note)
                else:
                    col.add("pair-note", 0.0, None, None, where, note, note)

    # 2. each checked agent's own conditions
    sup_cache: dict[tuple, float] = {}
    for i in _observed_agents(agents, strat):
        a, s = agents[i], agents[i].strategy
        conds = initial_conditions(
            distance=math.inf, r_bar=s.r_bar, r=s.r, speed_x=a.speed0, eta_x=s.eta_x
        )[1:]
        k = (s.kappa, a.desired)
        if k not in sup_cache:
            sup_cache[k] = sup_feedforward(a.desired, s.kappa, horizon, n)
        conds += tracking_conditions(mu=s.mu, mu_g=s.mu_g, sup_xdd_plus_kappa_xd=sup_cache[k])
        for c in conds:
            if not c.holds:
                code = "initial-speed" if c.name == "initial_speed_x" else _code(c.name)
                col.add(code, c.margin, c.value, c.limit, [i], c.equation)

    # 3. the pairs close enough to fail a condition of their distance
    thr = 0.0
    for a in agents:
        if a.runs_strategy:
            s = a.strategy
            t = max(s.r_bar, s.r)
            if s.sampling != "chapter":
                t = max(t, s.r_bar + (s.eta_x + s.eta_y) * s.first_sample)
            thr = max(thr, t)
    X = np.array([a.position for a in agents], dtype=float)
    near = near_pairs(X, thr * (1.0 + 1e-9))
    near = [(int(p), int(q)) for p, q in near.tolist() if strat[p] or strat[q]]
    if near:
        for g in pair_guarantees(agents, horizon, pairs=near):
            for c in g.chapter + g.extra:
                if not c.holds and c.name in _DIST:
                    where = np.array([[g.a, g.b]], np.int64)
                    col.add(_DIST[c.name], c.margin, c.value, c.limit, where, c.equation)
    out = _build(col, names, agents)
    scan = any(a.runs_strategy and a.strategy.observation == "scan" for a in agents)
    if N > 2:
        code = "crowd-certificate" if scan else "more-than-two-agents"
        out.insert(0, make_warning(code, names=names, value=N))
    return out


def _build(col: _Collector, names: tuple[str, ...], agents: list[Agent]) -> list[ScenarioWarning]:
    out = []
    for code in CODES:
        entries = col.by_code.get(code)
        if not entries:
            continue
        groups: dict[Any, list] = {}
        for e in entries:
            groups.setdefault(e[5] if code in ("pair-note",) else "", []).append(e)
        for key, es in groups.items():
            es.sort(key=lambda e: e[0])  # worst (smallest margin) first; stable
            _, value, limit, _, detail, fkey = es[0]
            unit = None
            if code == "unobserved-hold":
                unit = "s" if "T <=" in detail else "m"
            if isinstance(es[0][3], list):  # per agent
                idx = list(dict.fromkeys(i for e in es for i in e[3]))
                out.append(
                    make_warning(
                        code,
                        names=names,
                        agent_index=idx,
                        value=value,
                        limit=limit,
                        unit=unit,
                        detail=detail,
                    )
                )
                continue
            P = np.concatenate([e[3] for e in es])
            _, first = np.unique(P, axis=0, return_index=True)  # a 4.3 pair fails twice
            P = P[np.sort(first)]
            other = observer = ""
            if code == "faster-than-assumed":
                if len(P) == 1:
                    o, x = fkey
                    other, observer = repr(_short(names[x])), repr(_short(names[o]))
                else:
                    other, observer = "an agent", "a strategy agent"
            elif code == "pair-note":
                other = key
            out.append(
                make_warning(
                    code,
                    names=names,
                    pair_index=P,
                    value=value,
                    limit=limit,
                    unit=unit,
                    other=other,
                    observer=observer,
                    detail=detail,
                )
            )
    return out
