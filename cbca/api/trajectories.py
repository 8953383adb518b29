"""Desired trajectories x_d(t): set point, straight line, circle, figure-eight, waypoints.

Each packs itself into the core's row format (:mod:`cbca.core.trajectory`). All are smooth
with bounded derivatives, as (4.5) needs; :func:`sup_feedforward` measures
``sup_t ||xdd_d + kappa xd_d||`` for the (4.5) check.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from cbca.core.rows import (
    HARMONIC_HEAD,
    HARMONIC_TERM,
    KIND_HARMONIC,
    KIND_SPLINE,
    SPLINE_HEAD,
    SPLINE_KNOT,
)


def _vec3(v, n: int) -> np.ndarray:
    a = np.zeros(3)
    v = np.asarray(v, dtype=float)
    a[: v.shape[0]] = v
    return a


def _harmonic_row(c, v0, terms) -> np.ndarray:
    row = np.zeros(HARMONIC_HEAD + HARMONIC_TERM * len(terms))
    row[0] = KIND_HARMONIC
    row[1] = len(terms)
    row[2:5] = c
    row[5:8] = v0
    for k, (w, a, b) in enumerate(terms):
        base = HARMONIC_HEAD + HARMONIC_TERM * k
        row[base] = w
        row[base + 1 : base + 4] = a
        row[base + 4 : base + 7] = b
    return row


def _axes(n: int, e1, e2):
    if e1 is None:
        e1 = [1.0, 0.0, 0.0][:n]
    if e2 is None:
        e2 = [0.0, 1.0, 0.0][:n]
    return _vec3(e1, n), _vec3(e2, n)


@dataclass(frozen=True)
class SetPoint:
    """x_d(t) = position (a constant set point, as in 4.6.2)."""

    position: tuple[float, ...]

    def row(self, n: int) -> np.ndarray:
        return _harmonic_row(_vec3(self.position, n), np.zeros(3), [])


@dataclass(frozen=True)
class Line:
    """x_d(t) = start + velocity t: straight motion at constant velocity (m, m/s)."""

    start: tuple[float, ...]
    velocity: tuple[float, ...]

    def row(self, n: int) -> np.ndarray:
        return _harmonic_row(_vec3(self.start, n), _vec3(self.velocity, n), [])


@dataclass(frozen=True)
class Circle:
    """x_d(t) = center + radius (cos(omega t + phase) e1 + sin(omega t + phase) e2).

    4.6.1: the vehicle's x_d = [A cos wt, A sin wt] is Circle((0, 0), 20, 0.1); the
    obstacle's y_d = [-A cos wt, A sin wt] is Circle((0, 0), 20, -0.1, phase=pi).
    """

    center: tuple[float, ...]
    radius: float
    omega: float
    phase: float = 0.0
    e1: tuple[float, ...] | None = None
    e2: tuple[float, ...] | None = None

    def row(self, n: int) -> np.ndarray:
        e1, e2 = _axes(n, self.e1, self.e2)
        A, p = self.radius, self.phase
        a = A * (math.cos(p) * e1 + math.sin(p) * e2)
        b = A * (-math.sin(p) * e1 + math.cos(p) * e2)
        return _harmonic_row(_vec3(self.center, n), np.zeros(3), [(self.omega, a, b)])


@dataclass(frozen=True)
class FigureEight:
    """x_d(t) = center + size sin(omega t) e1 + (size/2) sin(2 omega t) e2 (Gerono)."""

    center: tuple[float, ...]
    size: float
    omega: float
    e1: tuple[float, ...] | None = None
    e2: tuple[float, ...] | None = None

    def row(self, n: int) -> np.ndarray:
        e1, e2 = _axes(n, self.e1, self.e2)
        z = np.zeros(3)
        return _harmonic_row(
            _vec3(self.center, n),
            z,
            [(self.omega, z, self.size * e1), (2 * self.omega, z, 0.5 * self.size * e2)],
        )


@dataclass(frozen=True)
class Waypoints:
    """A smooth (C1, cubic Hermite) path through waypoints at a nominal speed.

    Knot times follow the chord lengths at ``speed``; tangents are Catmull-Rom's, zero at
    both ends, so the path starts and ends at rest; ``start_time`` delays the departure.
    """

    points: tuple[tuple[float, ...], ...]
    speed: float
    start_time: float = 0.0

    def row(self, n: int) -> np.ndarray:
        P = np.array([_vec3(p, n) for p in self.points])
        M = len(P)
        t = np.zeros(M)
        for j in range(1, M):
            t[j] = t[j - 1] + np.linalg.norm(P[j] - P[j - 1]) / self.speed
        t += self.start_time
        Q = np.zeros_like(P)
        for j in range(1, M - 1):
            Q[j] = (P[j + 1] - P[j - 1]) / (t[j + 1] - t[j - 1])
        row = np.zeros(SPLINE_HEAD + SPLINE_KNOT * M)
        row[0] = KIND_SPLINE
        row[1] = M
        for j in range(M):
            b = SPLINE_HEAD + SPLINE_KNOT * j
            row[b] = t[j]
            row[b + 1 : b + 4] = P[j]
            row[b + 4 : b + 7] = Q[j]
        return row


Trajectory = SetPoint | Line | Circle | FigureEight | Waypoints


def evaluate(traj: Trajectory, t: np.ndarray, n: int, positions_only: bool = False) -> np.ndarray:
    """x_d, xd_d, xdd_d at times t: array (len(t), 3, n); x_d alone, (len(t), n), with
    ``positions_only``.

    Vectorised NumPy on the same packed row the core reads (no numba needed, so loading
    and validating a scenario stays fast); ``tests/test_core_kernels.py`` checks it against
    the core's own evaluation.
    """
    row = traj.row(n)
    t = np.asarray(t, dtype=float)
    out = np.zeros((len(t), 3, 3))
    if int(row[0]) == KIND_HARMONIC and positions_only:
        p = row[2:5] + np.outer(t, row[5:8])
        for k in range(int(row[1])):
            base = HARMONIC_HEAD + HARMONIC_TERM * k
            w = row[base]
            p += np.outer(np.cos(w * t), row[base + 1 : base + 4])
            p += np.outer(np.sin(w * t), row[base + 4 : base + 7])
        return p[:, :n]
    if int(row[0]) == KIND_HARMONIC:
        out[:, 0] = row[2:5] + np.outer(t, row[5:8])
        out[:, 1] = row[5:8]
        for k in range(int(row[1])):
            base = HARMONIC_HEAD + HARMONIC_TERM * k
            w = row[base]
            a = row[base + 1 : base + 4]
            b = row[base + 4 : base + 7]
            cw = np.cos(w * t)[:, None]
            sw = np.sin(w * t)[:, None]
            out[:, 0] += a * cw + b * sw
            out[:, 1] += w * (-a * sw + b * cw)
            out[:, 2] += -w * w * (a * cw + b * sw)
        return out[:, :, :n]
    M = int(row[1])
    knots = row[SPLINE_HEAD:].reshape(-1, SPLINE_KNOT)[:M]
    tk = knots[:, 0]
    if M == 1:
        out[:, 0] = knots[0, 1:4]
        return out[:, 0, :n] if positions_only else out[:, :, :n]
    j = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, M - 2)
    k0, k1 = knots[j], knots[j + 1]
    h = (k1[:, 0] - k0[:, 0])[:, None]
    s = (t[:, None] - k0[:, 0:1]) / h
    p0, q0, p1, q1 = k0[:, 1:4], k0[:, 4:7] * h, k1[:, 1:4], k1[:, 4:7] * h
    out[:, 0] = (
        (2 * s**3 - 3 * s**2 + 1) * p0
        + (s**3 - 2 * s**2 + s) * q0
        + (-2 * s**3 + 3 * s**2) * p1
        + (s**3 - s**2) * q1
    )
    out[:, 1] = (
        (6 * s**2 - 6 * s) * p0
        + (3 * s**2 - 4 * s + 1) * q0
        + (-6 * s**2 + 6 * s) * p1
        + (3 * s**2 - 2 * s) * q1
    ) / h
    out[:, 2] = ((12 * s - 6) * p0 + (6 * s - 4) * q0 + (-12 * s + 6) * p1 + (6 * s - 2) * q1) / (
        h * h
    )
    # outside [t_0, t_last] the first and last knots are held
    before = t <= tk[0]
    after = t >= tk[-1]
    out[before, 0] = knots[0, 1:4]
    out[after, 0] = knots[-1, 1:4]
    out[before | after, 1:] = 0.0
    if positions_only:
        return out[:, 0, :n]
    return out[:, :, :n]


@functools.lru_cache(maxsize=256)
def sup_feedforward(traj: Trajectory, kappa: float, duration: float, n: int) -> float:
    """sup over [0, duration] of ||xdd_d + kappa xd_d||, the left side of (4.5).

    Exact for set points and lines; for the others the maximum over a grid of at most
    0.01 s spacing (at least 20001 points), whose error is far below any margin that
    matters (the functions are smooth with bounded derivatives).
    """
    if isinstance(traj, SetPoint):
        return 0.0
    if isinstance(traj, Line):
        return kappa * float(np.linalg.norm(traj.velocity))
    m = max(20001, int(duration / 0.01) + 1)
    if m > 20001 and isinstance(traj, Circle | FigureEight) and traj.omega != 0.0:
        # both are periodic with period 2 pi/|omega| (FigureEight's second term has half
        # of it): one period holds the supremum, so a long run costs no more than a short one
        period = 2.0 * math.pi / abs(traj.omega)
        if period < duration:
            duration = period
            m = max(20001, int(duration / 0.01) + 1)
    t = np.linspace(0.0, duration, m)
    if isinstance(traj, Waypoints):
        # add the knot times, where xdd_d jumps
        row = traj.row(n)
        knots = row[SPLINE_HEAD::SPLINE_KNOT][: int(row[1])]
        eps = 1e-9
        t = np.unique(
            np.concatenate(
                [t, knots[(knots >= 0) & (knots <= duration)], np.clip(knots - eps, 0, duration)]
            )
        )
    d = evaluate(traj, t, n)
    return float(np.max(np.linalg.norm(d[:, 2] + kappa * d[:, 1], axis=1)))
