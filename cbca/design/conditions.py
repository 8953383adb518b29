"""The conditions of Theorems 4.2 and 4.3, of the initial state, of tracking, and of sampling.

Every check is a :class:`Condition` (value, limit, relation, holds, margin), so that a report can
show how far a design is from each bound, not only whether it passes.

The sampling conditions are cbca's own: the chapter's proof of Lemma 4.2 needs every held
sample to be at most ``rho r_bar/(eta_x+eta_y)`` old while the pair is inside W, which the
schedule (4.9) does not ensure. See :func:`cbca.design.sampling.sampling_conditions` and
``docs/corrected-sampling.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from cbca.design.math import f, r_bar
from cbca.errors import CbcaError

__all__ = [
    "RELATIONS",
    "Condition",
    "DesignError",
    "chapter_conditions",
    "initial_conditions",
    "tracking_conditions",
]

#: The relations a :class:`Condition` may state, ``value <relation> limit``.
RELATIONS = ("<=", ">=", "<", ">")


class DesignError(CbcaError):
    """A design input is invalid, or no design satisfies the conditions.

    Parameters
    ----------
    parameter : str or None
        The offending parameter, by its Python name (``"rho"``, ``"eta_x"``), or ``None`` when
        the error is about the design as a whole (infeasible).
    reason : str
        What is wrong, e.g. ``"must be in (0, 1), got 1.2"``.
    """

    def __init__(self, parameter: str | None, reason: str) -> None:
        self.parameter = parameter
        self.reason = reason
        super().__init__(reason if parameter is None else f"{parameter}: {reason}")


@dataclass(frozen=True)
class Condition:
    """One checked inequality ``value <relation> limit``.

    Build it with :meth:`check`, which computes ``holds`` and ``margin``.

    Attributes
    ----------
    name : str
        Short identifier, e.g. ``"r_lower_bound"``.
    equation : str
        Where it comes from and what it says, e.g. ``"Thm 4.2: r >= T0(eta_x+eta_y)/rho"``.
    value : float
        The left-hand side.
    limit : float
        The right-hand side.
    relation : str
        One of :data:`RELATIONS`.
    holds : bool
        Whether ``value <relation> limit``; ``False`` if either side is NaN.
    margin : float
        Signed distance to the limit, positive when the inequality holds strictly
        (``limit - value`` for ``<``, ``<=``; ``value - limit`` for ``>``, ``>=``); zero on the
        bound (which holds for ``<=``/``>=`` only).
    """

    name: str
    equation: str
    value: float
    limit: float
    relation: str
    holds: bool
    margin: float

    def __post_init__(self) -> None:
        if self.relation not in RELATIONS:
            raise ValueError(f"relation must be one of {RELATIONS}, got {self.relation!r}")

    @classmethod
    def check(
        cls, name: str, equation: str, value: float, limit: float, relation: str
    ) -> Condition:
        """Evaluate ``value <relation> limit`` and build the condition.

        Parameters
        ----------
        name, equation : str
            As in the class attributes.
        value, limit : float
            Both sides of the inequality.
        relation : str
            One of :data:`RELATIONS`.

        Returns
        -------
        Condition
        """
        value = float(value)
        limit = float(limit)
        if relation in ("<", "<="):
            margin = limit - value
        elif relation in (">", ">="):
            margin = value - limit
        else:
            raise ValueError(f"relation must be one of {RELATIONS}, got {relation!r}")
        if math.isnan(value) or math.isnan(limit):
            holds = False
        elif relation == "<":
            holds = value < limit
        elif relation == "<=":
            holds = value <= limit
        elif relation == ">":
            holds = value > limit
        else:
            holds = value >= limit
        return cls(name, equation, value, limit, relation, bool(holds), float(margin))

    def to_dict(self) -> dict[str, Any]:
        """The condition as a JSON-friendly dict (non-finite floats become ``None``).

        Returns
        -------
        dict
            Keys ``name, equation, value, limit, relation, holds, margin``.
        """
        return {
            "name": self.name,
            "equation": self.equation,
            "value": _finite_or_none(self.value),
            "limit": _finite_or_none(self.limit),
            "relation": self.relation,
            "holds": self.holds,
            "margin": _finite_or_none(self.margin),
        }


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _require_finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise DesignError(name, f"must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise DesignError(name, f"must be finite, got {value}")
    return value


def _require_positive(name: str, value: float) -> float:
    value = _require_finite(name, value)
    if value <= 0.0:
        raise DesignError(name, f"must be > 0, got {value}")
    return value


def _require_nonnegative(name: str, value: float) -> float:
    value = _require_finite(name, value)
    if value < 0.0:
        raise DesignError(name, f"must be >= 0, got {value}")
    return value


def _f_or_nan(mu: float, eta_x: float, eta_y: float, rho: float, r: float, theta: float) -> float:
    """f of (4.13), or NaN where it is undefined (rho outside [0, 1], eta_x = 0)."""
    try:
        return f(mu, eta_x, eta_y, rho, r, theta)
    except (ValueError, ZeroDivisionError, OverflowError):
        return math.nan


def chapter_conditions(
    *,
    mu: float,
    eta_x: float,
    eta_y: float,
    R: float,
    T0: float,
    rho: float,
    r: float,
    theta: float,
    cooperative: bool = False,
    mu_y: float | None = None,
) -> list[Condition]:
    """The design conditions of Theorem 4.2 (noncooperative) or Theorem 4.3 (cooperative).

    Noncooperative (Theorem 4.2): ``eta_x > eta_y``; ``rho in (0, 1)``;
    ``r >= T0 (eta_x+eta_y)/rho`` (the chapter's r = 3.75 m of 4.6.1 sits on this bound, so
    ``>=``, docs/chapter-notes.md); ``theta in (0, acos rho]``; (4.17) ``r_bar = (theta+1) r <
    R (1 - rho eta_y/(eta_x+eta_y))``; (4.18) ``f(mu, eta_x, eta_y, rho, r, theta) >= eta_y``.

    Cooperative (Theorem 4.3): ``eta_x > 0``, ``eta_y > 0`` (no ordering), the same bounds on
    rho, r, theta and (4.17), plus (4.17) with the roles swapped, ``r_bar <
    R (1 - rho eta_x/(eta_x+eta_y))``, which the other agent needs for its own ``h_y < R``
    (docs/chapter-notes.md); (4.21) ``f(mu, eta_x, eta_y, ...) >= 0`` and (4.22) ``f(mu_y, eta_y, eta_x, ...)
    >= 0``.

    The conditions of the theorem are reported, not enforced: a value of rho outside (0, 1)
    gives failing rho conditions (and NaN values of f). Inputs that make no physical sense
    raise :class:`DesignError`.

    Parameters
    ----------
    mu : float
        Saturation level of agent x's controls, m s^-2 (> 0); the input bound is ``2 mu``.
    eta_x : float
        Speed bound of agent x, m s^-1 (> 0); ``kappa = mu/eta_x``.
    eta_y : float
        Speed bound of the other agent, m s^-1 (>= 0).
    R : float
        Detection radius, m (> 0).
    T0 : float
        Smallest sampling step, s (> 0).
    rho : float
        Sampling ratio of (4.9).
    r : float
        Radius of the Avoidance Region Omega, m (> 0).
    theta : float
        Design angle, rad.
    cooperative : bool, optional
        Theorem 4.3 instead of Theorem 4.2.
    mu_y : float, optional
        Saturation level of agent y, m s^-2 (> 0); required when ``cooperative``.

    Returns
    -------
    list of Condition

    Raises
    ------
    DesignError
        If ``mu``, ``R``, ``T0``, ``r``, ``eta_x`` (or ``mu_y`` when cooperative) is not > 0,
        ``eta_y`` < 0, or any input is not finite.
    """
    mu = _require_positive("mu", mu)
    eta_x = _require_positive("eta_x", eta_x)
    eta_y = _require_nonnegative("eta_y", eta_y)
    R = _require_positive("R", R)
    T0 = _require_positive("T0", T0)
    rho = _require_finite("rho", rho)
    r = _require_positive("r", r)
    theta = _require_finite("theta", theta)
    if cooperative:
        if mu_y is None:
            raise DesignError("mu_y", "required in the cooperative case")
        mu_y = _require_positive("mu_y", mu_y)

    thm = "Thm 4.3" if cooperative else "Thm 4.2"
    out = _speed_order_conditions(thm, eta_x, eta_y, cooperative=cooperative)
    out += _region_conditions(thm, eta_x=eta_x, eta_y=eta_y, R=R, T0=T0, rho=rho, r=r, theta=theta)
    if cooperative:
        assert mu_y is not None
        out += _cooperative_conditions(
            mu=mu, mu_y=mu_y, eta_x=eta_x, eta_y=eta_y, R=R, rho=rho, r=r, theta=theta
        )
    else:
        out.append(
            _noncooperative_f_condition(mu=mu, eta_x=eta_x, eta_y=eta_y, rho=rho, r=r, theta=theta)
        )
    return out


def _speed_order_conditions(
    thm: str, eta_x: float, eta_y: float, *, cooperative: bool
) -> list[Condition]:
    """The speed bounds of Theorem 4.3 (``eta_x, eta_y > 0``) or Theorem 4.2 (``eta_x > eta_y``)."""
    if cooperative:
        return [
            Condition.check("eta_x_positive", f"{thm}: eta_x > 0", eta_x, 0.0, ">"),
            Condition.check("eta_y_positive", f"{thm}: eta_y > 0", eta_y, 0.0, ">"),
        ]
    return [Condition.check("eta_order", f"{thm}: eta_x > eta_y", eta_x, eta_y, ">")]


def _region_conditions(
    thm: str,
    *,
    eta_x: float,
    eta_y: float,
    R: float,
    T0: float,
    rho: float,
    r: float,
    theta: float,
) -> list[Condition]:
    """The bounds on rho, r and theta shared by Theorems 4.2 and 4.3, and (4.17)."""
    s = eta_x + eta_y
    rb = r_bar(r, theta)
    acos_rho = math.acos(rho) if -1.0 <= rho <= 1.0 else math.nan
    return [
        Condition.check("rho_positive", f"{thm}: rho in (0, 1)", rho, 0.0, ">"),
        Condition.check("rho_below_one", f"{thm}: rho in (0, 1)", rho, 1.0, "<"),
        Condition.check("r_lower_bound", f"{thm}: r >= T0(eta_x+eta_y)/rho", r, T0 * s / rho, ">="),
        Condition.check("theta_positive", f"{thm}: theta > 0", theta, 0.0, ">"),
        Condition.check("theta_upper_bound", f"{thm}: theta <= acos(rho)", theta, acos_rho, "<="),
        Condition.check(
            "r_bar_upper_bound",
            "(4.17): r_bar = (theta+1) r < R(1 - rho eta_y/(eta_x+eta_y))",
            rb,
            R * (1.0 - rho * eta_y / s),
            "<",
        ),
    ]


def _cooperative_conditions(
    *,
    mu: float,
    mu_y: float,
    eta_x: float,
    eta_y: float,
    R: float,
    rho: float,
    r: float,
    theta: float,
) -> list[Condition]:
    """Theorem 4.3's own conditions: (4.17) with the roles swapped, (4.21) and (4.22)."""
    s = eta_x + eta_y
    rb = r_bar(r, theta)
    return [
        Condition.check(
            "r_bar_upper_bound_y",
            "(4.17) for y (docs/chapter-notes.md): r_bar < R(1 - rho eta_x/(eta_x+eta_y))",
            rb,
            R * (1.0 - rho * eta_x / s),
            "<",
        ),
        Condition.check(
            "f_x_nonnegative",
            "(4.21): f(mu, eta_x, eta_y, rho, r, theta) >= 0",
            _f_or_nan(mu, eta_x, eta_y, rho, r, theta),
            0.0,
            ">=",
        ),
        Condition.check(
            "f_y_nonnegative",
            "(4.22): f(mu_y, eta_y, eta_x, rho, r, theta) >= 0",
            _f_or_nan(mu_y, eta_y, eta_x, rho, r, theta),
            0.0,
            ">=",
        ),
    ]


def _noncooperative_f_condition(
    *, mu: float, eta_x: float, eta_y: float, rho: float, r: float, theta: float
) -> Condition:
    """Theorem 4.2's (4.18): ``f(mu, eta_x, eta_y, rho, r, theta) >= eta_y``."""
    return Condition.check(
        "f_bound",
        "(4.18): f(mu, eta_x, eta_y, rho, r, theta) >= eta_y",
        _f_or_nan(mu, eta_x, eta_y, rho, r, theta),
        eta_y,
        ">=",
    )


def initial_conditions(
    *,
    distance: float,
    r_bar: float,
    r: float,
    speed_x: float,
    eta_x: float,
    speed_y: float | None = None,
    eta_y: float | None = None,
) -> list[Condition]:
    """The conditions of Theorems 4.2 and 4.3 on the initial state.

    The pair must start outside ``W ∪ Omega``, i.e. ``||x(0) - y(0)|| > r_bar`` (as
    ``r < r_bar``), with ``||xdot(0)|| <= eta_x`` (Lemma 4.1) and, in the cooperative case,
    ``||ydot(0)|| <= eta_y`` (Theorem 4.3 prints ``||xdot(0)|| <= eta_x`` twice; docs/chapter-notes.md).

    Parameters
    ----------
    distance : float
        ``||x(0) - y(0)||``, m.
    r_bar : float
        Outer radius of the Conflict Region W, m.
    r : float
        Radius of the Avoidance Region Omega, m.
    speed_x : float
        ``||xdot(0)||``, m s^-1.
    eta_x : float
        Speed bound of agent x, m s^-1.
    speed_y, eta_y : float, optional
        ``||ydot(0)||`` and the speed bound of agent y, m s^-1; give both to check the
        cooperative condition.

    Returns
    -------
    list of Condition
    """
    out = [
        Condition.check(
            "initial_outside_W",
            "Thm 4.2/4.3: [x(0), y(0)] not in W ∪ Omega: ||x(0) - y(0)|| > r_bar",
            distance,
            max(r_bar, r),
            ">",
        ),
        Condition.check(
            "initial_speed_x", "Lemma 4.1, Thm 4.2/4.3: ||xdot(0)|| <= eta_x", speed_x, eta_x, "<="
        ),
    ]
    if speed_y is not None:
        if eta_y is None:
            raise DesignError("eta_y", "required with speed_y")
        out.append(
            Condition.check(
                "initial_speed_y",
                "Thm 4.3 (docs/chapter-notes.md): ||ydot(0)|| <= eta_y",
                speed_y,
                eta_y,
                "<=",
            )
        )
    return out


def tracking_conditions(*, mu: float, mu_g: float, sup_xdd_plus_kappa_xd: float) -> list[Condition]:
    """The conditions of (4.4)-(4.5) on the tracking law and the desired trajectory.

    They make ``||ud|| <= mu``, which Lemma 4.1 needs. The caller computes the supremum of
    ``||xdd_d(t) + kappa xd_d(t)||`` over the desired trajectory (4.6.1: about 100.0002 for the
    20 m circle at 0.1 rad/s with kappa = 50, against mu - mu_g = 140).

    Parameters
    ----------
    mu : float
        Saturation level, m s^-2.
    mu_g : float
        Saturation level of the tracking term g of (4.4), m s^-2.
    sup_xdd_plus_kappa_xd : float
        ``sup_t ||xdd_d(t) + kappa xd_d(t)||``, m s^-2.

    Returns
    -------
    list of Condition
    """
    return [
        Condition.check("mu_g_positive", "(4.4): mu_g in (0, mu]", mu_g, 0.0, ">"),
        Condition.check("mu_g_le_mu", "(4.4): mu_g in (0, mu]", mu_g, mu, "<="),
        Condition.check(
            "desired_trajectory_bound",
            "(4.5): sup ||xdd_d + kappa xd_d|| <= mu - mu_g",
            sup_xdd_plus_kappa_xd,
            mu - mu_g,
            "<=",
        ),
    ]


def crowd_conditions(
    *, kappa_x: float, kappa_y: float, r: float, r_bar: float, eta_x: float, eta_y: float
) -> list[Condition]:
    """K1 and K2 of the crowd bound (docs/multi-agent.md, section 4b): a pair of agents that
    both combine their neighbours with the guard law, with scan sampling, stays out of
    Omega whatever their other neighbours do, when (with K3, K4: the sampling and initial
    conditions of the pair)

    - K1 both have the same damping kappa = mu/eta_x of (4.3);
    - K2 the margin r_bar - r covers what the pair can close while both brake:
      r_bar - r >= (eta_x + eta_y)/kappa.
    """
    return [
        Condition.check(
            "crowd_same_kappa",
            "crowd bound K1: the same kappa = mu/eta_x for both agents (docs/multi-agent.md 4b)",
            abs(kappa_x - kappa_y),
            1e-12 * max(kappa_x, kappa_y),
            "<=",
        ),
        Condition.check(
            "crowd_margin",
            "crowd bound K2: r_bar - r >= (eta_x + eta_y)/kappa (docs/multi-agent.md 4b)",
            r_bar - r,
            (eta_x + eta_y) / kappa_x,
            ">=",
        ),
    ]
