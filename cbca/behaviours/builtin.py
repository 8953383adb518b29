"""The built-in behaviours. They are registered through the same entry-point group,
``cbca.behaviours``, as third-party ones (see pyproject.toml)."""

from __future__ import annotations

import numpy as np

from cbca.behaviours.base import Behaviour, Param, ParamError


class Vehicle(Behaviour):
    """The vehicle's own controller: the chapter's strategy (4.3)-(4.9), run in the core."""

    name = "vehicle"
    summary = "the chapter's avoidance strategy (4.3)-(4.9)/(4.24); needs [agents.strategy]"
    strategy = True


class Cooperative(Behaviour):
    """Another vehicle running the same strategy (Theorem 4.3's cooperative agent)."""

    name = "cooperative"
    summary = (
        "runs the same avoidance strategy as the vehicle (Theorem 4.3); needs [agents.strategy]"
    )
    strategy = True


class Trajectory(Behaviour):
    """Follows its own desired trajectory without avoiding anyone."""

    name = "trajectory"
    summary = "follows its desired trajectory, no avoidance; speed-saturated by default"
    params = (
        Param(
            "dynamics",
            "choice",
            "kinematic: ydot = sat_speed(ydot_d + gain (y_d - y)); "
            "double_integrator: (4.3)-(4.4) with ua = 0 (may overshoot its speed)",
            default="kinematic",
            choices=("kinematic", "double_integrator"),
        ),
        Param(
            "speed",
            "float",
            "speed bound of the kinematic tracker (its eta_y)",
            "m/s",
            default=None,
            minimum=0.0,
            exclusive_minimum=True,
            symbol="eta_y",
        ),
        Param(
            "gain",
            "float",
            "position gain of the kinematic tracker",
            "1/s",
            default=1.0,
            minimum=0.0,
        ),
        Param(
            "kappa",
            "float",
            "damping of the double integrator",
            "1/s",
            default=None,
            minimum=0.0,
            exclusive_minimum=True,
            symbol="kappa",
        ),
        Param(
            "kappa_g",
            "float",
            "tracking gain of the double integrator",
            "1/s^2",
            default=None,
            minimum=0.0,
            exclusive_minimum=True,
            symbol="kappa_g",
        ),
        Param(
            "mu_g",
            "float",
            "tracking saturation of the double integrator",
            "m/s^2",
            default=None,
            minimum=0.0,
            exclusive_minimum=True,
            symbol="mu_g",
        ),
    )

    @classmethod
    def validate(cls, values):
        out = super().validate(values)
        if out["dynamics"] == "kinematic" and out["speed"] is None:
            raise ParamError("speed", 'missing (required with dynamics = "kinematic")')
        if out["dynamics"] == "double_integrator":
            for k in ("kappa", "kappa_g", "mu_g"):
                if out[k] is None:
                    raise ParamError(k, 'missing (required with dynamics = "double_integrator")')
        return out

    @property
    def kinematic(self):
        return self.values["dynamics"] == "kinematic"

    def kernel(self):
        from cbca.behaviours import kernels

        if self.kinematic:
            return kernels.trajectory_kinematic
        return kernels.trajectory_double_integrator

    def pack(self, ctx):
        v = self.values
        if self.kinematic:
            return np.array([v["gain"], v["speed"]])
        return np.array([v["kappa"], v["kappa_g"], v["mu_g"]])

    def speed_bound(self):
        return self.values["speed"] if self.kinematic else None


class Pursuing(Behaviour):
    """Heads at a target agent: the chapter's antagonistic obstacle."""

    name = "pursuing"
    summary = "heads straight at a target agent at a given speed (the worst case)"
    params = (
        Param("target", "agent", "name of the agent it chases", required=True),
        Param("speed", "float", "its speed", "m/s", required=True, minimum=0.0, symbol="eta_y"),
        Param(
            "max_accel",
            "float",
            "bounded-acceleration variant when given (else kinematic)",
            "m/s^2",
            default=None,
            minimum=0.0,
            exclusive_minimum=True,
        ),
        Param(
            "gain",
            "float",
            "velocity gain of the bounded-acceleration variant",
            "1/s",
            default=10.0,
            minimum=0.0,
            exclusive_minimum=True,
        ),
    )

    @property
    def kinematic(self):
        return self.values["max_accel"] is None

    def kernel(self):
        from cbca.behaviours import kernels

        return kernels.pursuing_kinematic if self.kinematic else kernels.pursuing_accel

    def pack(self, ctx):
        v = self.values
        j = ctx.index("target", v["target"])
        if self.kinematic:
            return np.array([float(j), v["speed"]])
        return np.array([float(j), v["speed"], v["max_accel"], v["gain"]])

    def speed_bound(self):
        return self.values["speed"]


class Scripted(Behaviour):
    """Moves through time-stamped waypoints, piecewise linearly."""

    name = "scripted"
    summary = "moves through time-stamped waypoints [t, x, y(, z)] at constant segment speeds"
    params = (
        Param(
            "waypoints",
            "waypoints",
            "rows [t, x, y] (2D) or [t, x, y, z] (3D), times "
            "increasing; the first row's position must be the agent's initial position",
            "s, m",
            required=True,
        ),
    )

    @property
    def kinematic(self):
        return True

    def kernel(self):
        from cbca.behaviours import kernels

        return kernels.scripted

    def pack(self, ctx):
        rows = self.values["waypoints"]
        out = [float(len(rows))]
        for row in rows:
            out += [row[0], *row[1:], *([0.0] * (4 - len(row)))]
        return np.array(out)

    def speed_bound(self):
        rows = np.array(self.values["waypoints"])
        dp = np.diff(rows[:, 1:], axis=0)
        dt = np.diff(rows[:, 0])
        return float(np.max(np.linalg.norm(dp, axis=1) / dt))

    def check(self, ctx, x0):
        rows = self.values["waypoints"]
        if len(rows[0]) - 1 != ctx.dim:
            raise ParamError(
                "waypoints", f"rows must have {ctx.dim + 1} numbers in a {ctx.dim}D scenario"
            )
        p0 = np.array(rows[0][1:])
        if np.linalg.norm(p0 - x0) > 1e-9:
            raise ParamError(
                "waypoints[0]", f"must start at the agent's position {np.asarray(x0).tolist()}"
            )


BUILTINS = (Vehicle, Cooperative, Trajectory, Pursuing, Scripted)
