"""The run as a recording sees it: the records at the record rate, colours, bounds, the story.

:class:`Scene` holds what every part of a recording needs (the subsampled records, the
avoiding agents' strategies, the world bounds fitted to every agent and its regions, and
the story: the closest approach the viewer opens on); the helpers turn arrays into Rerun
columns.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.components import LineStrip2DBatch, LineStrip3DBatch
from rerun.encodings import Vec2DBatch, Vec3DBatch

from cbca.api.trajectories import SetPoint
from cbca.record import RunInfo

#: The prefix of every recording's application id (``cbca/<stem>``, application_id).
APPLICATION_ID = "cbca"
TIMELINE = "sim_time"

# Fixed namespace: the same stem always gives the same recording id.
_ID_NAMESPACE = uuid.UUID("5b0f3c1e-4a61-4d62-9c1a-0cbca0000461")

# Agent colours (tab10), by agent index.
PALETTE = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
    (214, 39, 40),
)
# Regions around an avoiding agent, drawn in the agent's colour: key, alpha, line width
# (ui points), what the document calls them. Omega is the boldest, D the faintest.
REGIONS = (
    ("omega", 255, 2.0, "Omega: d < r"),
    ("W", 200, 1.2, "W: r <= d <= r_bar"),
    ("h", 120, 0.8, "h (4.6)"),
    ("D", 70, 0.8, "D: detection radius R"),
)
REF_COLOURS = {"r": (220, 30, 30), "r_bar": (245, 150, 20), "R": (110, 110, 110)}
BOUND_COLOUR = (90, 90, 90)
MAX_PATH_POINTS = 4000  # points of a drawn desired trajectory

#: A run with more pairs than this (a crowd) is recorded pair by pair only for the pairs
#: that came nearest: this many, the smallest margin to r first (docs/architecture.md).
#: Their distances, observations and sampling steps are drawn, and the time series of
#: their agents; every pair's minimum stays in one series and in the events.
MAX_PAIRS_SHOWN = 20


def application_id(stem: str) -> str:
    """The application id of a stem's recordings: one per scenario, because a Rerun viewer
    keeps one active blueprint per application. With one id for all, a second recording
    opened in the same viewer (``cbca view``, ``rerun a.rrd b.rrd``, ``--spawn`` of several
    scenarios) was shown with the first one's layout: its series, its bounds."""
    return f"{APPLICATION_ID}/{stem}"


def recording_id(stem: str) -> str:
    """The recording id of a stem: deterministic, so a re-run replaces the same recording."""
    return str(uuid.uuid5(_ID_NAMESPACE, stem))


def colour(i: int, alpha: int = 255) -> tuple[int, int, int, int]:
    return (*PALETTE[i % len(PALETTE)], alpha)


def ns(t) -> np.ndarray:
    # rounded, not truncated as TimeColumn does with float seconds
    return np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def times(t) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=ns(t))


def ui(points: float) -> float:
    return float(rr.components.Radius.ui_points(points))


def vec(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def segments(seg: np.ndarray) -> pa.Array:
    """Many two-point line strips, ``seg`` (K, 2, n), as the Arrow array a LineStrips
    column takes: built in one go (rerun's converter loops over the strips in Python,
    ~0.2 ms per 1000)."""
    n = seg.shape[2]
    vec, batch = (Vec2DBatch, LineStrip2DBatch) if n == 2 else (Vec3DBatch, LineStrip3DBatch)
    inner = vec(np.ascontiguousarray(seg, dtype=np.float32).reshape(-1, n)).as_arrow_array()
    offsets = pa.array(np.arange(0, 2 * len(seg) + 1, 2, dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, inner, type=batch._ARROW_DATATYPE)


def strip(points: np.ndarray) -> pa.Array:
    """One line strip through ``points`` (K, n) as a LineStrips column of one row, built
    in one go like :func:`segments`."""
    n = points.shape[1]
    vec, batch = (Vec2DBatch, LineStrip2DBatch) if n == 2 else (Vec3DBatch, LineStrip3DBatch)
    inner = vec(np.ascontiguousarray(points, dtype=np.float32)).as_arrow_array()
    offsets = pa.array(np.array([0, len(points)], dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, inner, type=batch._ARROW_DATATYPE)


def desired_is_meaningful(agent) -> bool:
    """False for an agent without a desired trajectory of its own (the default set point)."""
    d = agent.desired
    if agent.runs_strategy or not isinstance(d, SetPoint):
        return True
    return tuple(d.position) != tuple(agent.position)


def _bounds(result, agents, strategies: dict[int, Any], n: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of every agent's path, widened by its largest region (D, radius R) for the
    avoiding agents, and of the set points the agents head for."""
    X = np.asarray(result.positions)
    lo = X.min(axis=0) if len(X) else np.zeros((len(agents), n))  # (N, n)
    hi = X.max(axis=0) if len(X) else np.zeros((len(agents), n))
    pad = np.array([float(strategies[i].R) if i in strategies else 0.0 for i in range(len(lo))])
    lo, hi = (lo - pad[:, None]).min(axis=0), (hi + pad[:, None]).max(axis=0)
    for a in agents:
        if isinstance(a.desired, SetPoint):
            p = np.asarray(a.desired.position, dtype=float)[:n]
            lo, hi = np.minimum(lo, p), np.maximum(hi, p)
    return lo, hi


def _shown_pairs(result) -> tuple:
    """Every pair, or in a crowd the :data:`MAX_PAIRS_SHOWN` of smallest margin (min
    distance - r; pairs without an avoiding agent by their distance), in pair order."""
    pairs = list(result.pairs)
    if len(pairs) <= MAX_PAIRS_SHOWN:
        return tuple(pairs)

    def margin(k: int) -> float:
        p = pairs[k]
        m = p.min_distance - p.r if p.r > 0 else p.min_distance
        return m if np.isfinite(m) else np.inf

    near = sorted(range(len(pairs)), key=margin)[:MAX_PAIRS_SHOWN]
    return tuple(pairs[k] for k in sorted(near))


@dataclass(frozen=True)
class Story:
    """The moment a recording opens on: the closest approach of the pair that came nearest
    to its avoidance radius, and the window from its first entry into W (or a few seconds
    before) to a little after it."""

    a: int  # agent indices of the pair
    b: int
    pair: Any  # its PairResult
    t: float  # time of the closest approach (s)
    start: float  # window shown as the time selection (s)
    end: float
    entered_W: float | None  # first entry into W before t, if any

    @classmethod
    def of(cls, result, strategies: dict[int, Any]) -> Story | None:
        if not result.pairs:
            return None
        p = result.closest_pair
        names = tuple(result.names)
        a, b = names.index(p.a), names.index(p.b)
        t = float(p.min_distance_time)
        ev = result.region_events
        m = (ev.a == a) & (ev.b == b) & (ev.code == 1) & (ev.t <= t)
        entered = float(ev.t[m][-1]) if m.any() else None
        duration = float(result.duration)
        lead = max(2.0, 0.05 * duration)
        start = max(0.0, min(entered - 1.0, t - lead) if entered is not None else t - lead)
        end = min(duration, t + lead)
        return cls(a, b, p, t, start, end, entered)

    def positions(self, result) -> np.ndarray:
        """Positions (2, n) of the pair at the closest approach, interpolated in time."""
        t = np.asarray(result.times, dtype=float)
        X = np.asarray(result.positions)
        return np.array(
            [
                [np.interp(self.t, t, X[:, i, k]) for k in range(X.shape[2])]
                for i in (self.a, self.b)
            ]
        )


@dataclass
class Scene:
    """The run, subsampled to the record rate, with what every part of the recording needs."""

    run: RunInfo
    result: Any
    names: tuple[str, ...]
    n: int
    t: np.ndarray  # (M,) record times (s)
    X: np.ndarray  # (M, N, n)
    V: np.ndarray
    U: np.ndarray
    ua: np.ndarray  # (M, N)
    err: np.ndarray  # (M, N)
    t_end: float
    strategies: dict[int, Any]  # agent index -> Strategy, for the avoiding agents
    disc: float  # radius of an agent's disc (m)
    u_scale: float  # m of arrow per m/s^2 of control
    lo: np.ndarray  # world bounds (n,): every agent and its regions
    hi: np.ndarray
    story: Story  # what the viewer opens on
    shown: tuple = ()  # the pairs drawn pair by pair (all but in a crowd: MAX_PAIRS_SHOWN)

    @classmethod
    def build(cls, run: RunInfo, result) -> Scene:
        t = np.asarray(result.times, dtype=float)
        idx = np.arange(len(t))
        if run.record_rate and len(t) > 1:
            spacing = float(np.median(np.diff(t)))
            stride = max(1, int(round(1.0 / (run.record_rate * spacing))))
            if stride > 1:
                idx = np.unique(np.append(idx[::stride], len(t) - 1))
        X = np.asarray(result.positions)[idx]
        n = int(result.dim)
        strategies = {i: a.strategy for i, a in enumerate(run.agents) if a.runs_strategy}
        lo, hi = _bounds(result, run.agents, strategies, n)
        span = max(float(np.max(hi - lo)) if len(lo) else 1.0, 1.0)
        R_max = max((s.R for s in strategies.values()), default=0.0)
        margin = 0.04 * span
        mu2 = max((2.0 * s.mu for s in strategies.values()), default=0.0)
        U = np.asarray(result.controls)[idx]
        if mu2 <= 0.0:
            mu2 = float(np.max(np.linalg.norm(U, axis=-1), initial=1.0)) or 1.0
        # the largest possible control draws as an arrow of half the detection radius
        u_scale = 0.5 * (R_max if R_max > 0 else 0.1 * span) / mu2
        return cls(
            run=run,
            result=result,
            names=tuple(result.names),
            n=n,
            t=t[idx],
            X=X,
            V=np.asarray(result.velocities)[idx],
            U=U,
            ua=np.asarray(result.ua_norm)[idx],
            err=np.asarray(result.tracking_error)[idx],
            t_end=float(t[-1]),
            strategies=strategies,
            disc=0.012 * span,
            u_scale=u_scale,
            lo=lo - margin,
            hi=hi + margin,
            story=Story.of(result, strategies),
            shown=_shown_pairs(result),
        )

    @property
    def crowd(self) -> bool:
        """More pairs than :data:`MAX_PAIRS_SHOWN`: only :attr:`shown` drawn pair by pair."""
        return len(self.result.pairs) > MAX_PAIRS_SHOWN

    @property
    def shown_agents(self) -> list[int]:
        """The agents whose own time series are drawn: all, or in a crowd those of the
        shown pairs (in index order)."""
        if not self.crowd:
            return list(range(len(self.names)))
        index = {n: i for i, n in enumerate(self.names)}
        return sorted({index[x] for p in self.shown for x in (p.a, p.b)})

    @property
    def points(self):
        return rr.Points2D if self.n == 2 else rr.Points3D

    @property
    def strips(self):
        return rr.LineStrips2D if self.n == 2 else rr.LineStrips3D

    @property
    def arrows(self):
        return rr.Arrows2D if self.n == 2 else rr.Arrows3D

    def pair_R(self, a: int, b: int) -> float:
        """Detection radius of the pair's observer (the first avoiding agent of the pair)."""
        for i in (a, b):
            if i in self.strategies:
                return float(self.strategies[i].R)
        return 0.0

    def observed_pairs(self) -> list[tuple[int, int, np.recarray]]:
        """(observer, observed, its rows of the observation table), in index order; in a
        crowd only the ordered pairs of the shown pairs."""
        obs = self.result.observations
        obs = obs[obs.observed >= 0]  # (scan sampling: a sweep that found nobody, no pair)
        out = []
        if len(obs) == 0:
            return out
        N = len(self.names)
        code = obs.observer.astype(np.int64) * N + obs.observed.astype(np.int64)
        order = np.argsort(code, kind="stable")  # each pair's rows keep their order
        keys, first = np.unique(code[order], return_index=True)
        ends = np.append(first[1:], len(order))
        want = None
        if self.crowd:
            index = {n: i for i, n in enumerate(self.names)}
            want = set()
            for p in self.shown:
                a, b = index[p.a], index[p.b]
                want |= {a * N + b, b * N + a}
        for k, lo, hi in zip(keys.tolist(), first.tolist(), ends.tolist(), strict=True):
            if want is not None and k not in want:
                continue
            out.append((k // N, k % N, obs[order[lo:hi]]))
        return out

    def held(self, i: int, rows: np.ndarray) -> np.ndarray:
        """Whether each sample of ``rows`` leaves a held y_k (within R, or beyond_R = held)."""
        s = self.strategies.get(i)
        keep_beyond = s is not None and s.beyond_R == "held"
        return (rows.seen > 0.5) | keep_beyond
