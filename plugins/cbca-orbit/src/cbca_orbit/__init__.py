"""cbca-orbit: two sample obstacle behaviours for cbca, found through entry points.

``orbit`` circles a centre point at a constant speed; ``zigzag`` travels along a heading
with a sideways triangle wave. Both are kinematic (velocity commands) and bound their speed
by their ``speed`` parameter, which is what :meth:`speed_bound` reports to cbca's checks.

The kernels are imported inside :meth:`kernel`, so that listing the installed behaviours
(``cbca behaviours``) does not compile them.
"""

from __future__ import annotations

import math

import numpy as np

from cbca.behaviours.base import Behaviour, Param, ParamError

__version__ = "0.1.0"


def _unit(v, key: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(a))
    if not n > 0.0:
        raise ParamError(key, "must not be the zero vector")
    return a / n


def _vec3(a) -> np.ndarray:
    out = np.zeros(3)
    out[: len(a)] = a
    return out


def _check_dim(ctx, key: str, value) -> None:
    if value is not None and len(value) != ctx.dim:
        raise ParamError(key, f"must have {ctx.dim} numbers in a {ctx.dim}D scenario")


class Orbit(Behaviour):
    """A kinematic obstacle that circles a centre point at a constant speed.

    Its velocity is ``speed * unit(tangent + gain (radius - d)/radius * radial)``: tangent
    on the circle, steering onto it from anywhere else, never faster than ``speed``.
    """

    name = "orbit"
    summary = "circles a centre point at a constant speed (kinematic; its speed bound is speed)"
    params = (
        Param("center", "vector", "centre of the circle, [x, y] or [x, y, z]", "m", required=True),
        Param(
            "radius",
            "float",
            "radius of the circle",
            "m",
            required=True,
            minimum=0.0,
            exclusive_minimum=True,
        ),
        Param(
            "speed",
            "float",
            "its constant speed (and speed bound)",
            "m/s",
            required=True,
            minimum=0.0,
            symbol="eta_y",
        ),
        Param(
            "direction",
            "choice",
            "sense of rotation about the axis (seen from above in 2D)",
            default="ccw",
            choices=("ccw", "cw"),
        ),
        Param(
            "gain",
            "float",
            "radial correction per radius of distance error (0: pure tangent)",
            default=1.0,
            minimum=0.0,
        ),
        Param(
            "axis",
            "vector",
            "3D only: normal of the orbit's plane (default [0, 0, 1])",
            "m/m",
            default=None,
        ),
    )

    @property
    def kinematic(self) -> bool:
        return True

    def kernel(self):
        from cbca_orbit import kernels

        return kernels.orbit

    def check(self, ctx, x0) -> None:
        _check_dim(ctx, "center", self.values["center"])
        axis = self.values["axis"]
        if axis is not None:
            if ctx.dim != 3:
                raise ParamError("axis", "only applies in a 3D scenario")
            _check_dim(ctx, "axis", axis)
            _unit(axis, "axis")

    def pack(self, ctx) -> np.ndarray:
        from cbca_orbit import kernels

        v = self.values
        row = np.zeros(kernels.ORBIT_LEN)
        row[kernels.ORBIT_CENTER : kernels.ORBIT_CENTER + 3] = _vec3(v["center"])
        axis = v["axis"] if v["axis"] is not None else [0.0, 0.0, 1.0]
        row[kernels.ORBIT_AXIS : kernels.ORBIT_AXIS + 3] = _unit(axis, "axis")
        row[kernels.ORBIT_RADIUS] = v["radius"]
        row[kernels.ORBIT_SPEED] = v["speed"]
        row[kernels.ORBIT_DIRECTION] = 1.0 if v["direction"] == "ccw" else -1.0
        row[kernels.ORBIT_GAIN] = v["gain"]
        return row

    def speed_bound(self) -> float:
        return self.values["speed"]


class Zigzag(Behaviour):
    """A kinematic obstacle moving along a heading with a sideways triangle wave.

    The sideways offset is a triangle wave of ``amplitude`` and ``period`` (starting at 0,
    first to the left of the heading); the forward speed is what is left of ``speed``, so
    the speed is exactly ``speed``. That needs ``4 amplitude / period <= speed``.
    """

    name = "zigzag"
    summary = "moves along a heading, zigzagging sideways (kinematic; its speed bound is speed)"
    params = (
        Param(
            "speed",
            "float",
            "its constant speed (and speed bound)",
            "m/s",
            required=True,
            minimum=0.0,
            symbol="eta_y",
        ),
        Param(
            "heading",
            "vector",
            "direction of travel, [x, y] or [x, y, z] (default along x)",
            "m/m",
            default=None,
        ),
        Param(
            "amplitude",
            "float",
            "sideways amplitude of the triangle wave",
            "m",
            default=1.0,
            minimum=0.0,
        ),
        Param(
            "period",
            "float",
            "period of the triangle wave",
            "s",
            default=4.0,
            minimum=0.0,
            exclusive_minimum=True,
        ),
    )

    @classmethod
    def validate(cls, values):
        out = super().validate(values)
        lateral = 4.0 * out["amplitude"] / out["period"]
        if lateral > out["speed"]:
            raise ParamError(
                "amplitude",
                f"too large: the sideways speed 4 amplitude / period = {lateral:g} m/s "
                f"must be <= speed = {out['speed']:g} m/s",
            )
        if out["heading"] is not None:
            _unit(out["heading"], "heading")
        return out

    @property
    def kinematic(self) -> bool:
        return True

    def kernel(self):
        from cbca_orbit import kernels

        return kernels.zigzag

    def check(self, ctx, x0) -> None:
        _check_dim(ctx, "heading", self.values["heading"])

    def pack(self, ctx) -> np.ndarray:
        from cbca_orbit import kernels

        v = self.values
        heading = v["heading"] if v["heading"] is not None else [1.0, 0.0, 0.0][: ctx.dim]
        u = _vec3(_unit(heading, "heading"))
        # sideways: z x u (horizontal, to the left of the heading); for a vertical heading x
        side = np.cross([0.0, 0.0, 1.0], u)
        if np.linalg.norm(side) < 1e-9:
            side = np.array([1.0, 0.0, 0.0])
        side /= np.linalg.norm(side)
        lateral = 4.0 * v["amplitude"] / v["period"]
        row = np.zeros(kernels.ZIGZAG_LEN)
        row[kernels.ZIGZAG_HEADING : kernels.ZIGZAG_HEADING + 3] = u
        row[kernels.ZIGZAG_SIDE : kernels.ZIGZAG_SIDE + 3] = side
        row[kernels.ZIGZAG_FORWARD] = math.sqrt(max(v["speed"] ** 2 - lateral**2, 0.0))
        row[kernels.ZIGZAG_LATERAL] = lateral
        row[kernels.ZIGZAG_PERIOD] = v["period"]
        return row

    def speed_bound(self) -> float:
        return self.values["speed"]


__all__ = ["Orbit", "Zigzag"]
