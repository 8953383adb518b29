"""The checks of a run's inputs, written once for Python callers and for scenario files.

:func:`check_agents` checks what :func:`cbca.api.simulate` is given; the scenario loader
(:mod:`cbca.scenario.load`) checks a file with the same ranges (its keys take their bounds
from :data:`STRATEGY_RANGES`, :data:`DEADLOCK_RANGES` and :data:`RUN_RANGES`) and the same
rule functions below, so each message is written once. The functions return what is wrong
as text (``""`` when nothing); the loader puts a key path in front
(``agents[0].strategy.rho: must be in (0, 1), got 1.2``), :func:`check_agents` the agent's
name (``agent 'x': strategy.rho: must be in (0, 1), got 1.2``) and raises ``ValueError``.
"""

from __future__ import annotations

import math
from typing import Any

from cbca.behaviours.keys import number_problem

__all__ = [
    "DEADLOCK_RANGES",
    "MAX_STEPS",
    "RUN_RANGES",
    "STRATEGY_RANGES",
    "check_agents",
    "duplicate_name",
    "h_problem",
    "period_problem",
    "r_problem",
    "steps_problem",
]

_POS = {"gt": 0.0}
_NONNEG = {"ge": 0.0}

#: Bounds of the fields of :class:`cbca.api.Strategy` (and of the keys of
#: ``[agents.strategy]``), as keyword arguments of
#: :func:`cbca.behaviours.keys.number_problem`.
STRATEGY_RANGES: dict[str, dict[str, float]] = {
    "mu": _POS,
    "eta_x": _POS,
    "kappa": _POS,
    "R": _POS,
    "T0": _POS,
    "rho": {"gt": 0.0, "lt": 1.0},
    "eta_y": _NONNEG,
    "kappa_g": _POS,
    "mu_g": _POS,
    "period": _POS,
    "first_sample": _NONNEG,
    "r": _POS,
    "theta": _POS,
}

#: Bounds of (4.24)'s epsilon and sigma.
DEADLOCK_RANGES: dict[str, dict[str, float]] = {"epsilon": {"gt": 0.0, "lt": 1.0}, "sigma": _POS}

#: Bounds of a run's duration and step.
RUN_RANGES: dict[str, dict[str, float]] = {"duration": _POS, "dt": _POS}

#: Most integration steps one run may take (10^9 steps is hours of a two-agent run).
MAX_STEPS = 1e9

#: Most sampling instants a fixed period may ask of one agent in one run.
MAX_SAMPLES = 1e8


def r_problem(r: float, R: float) -> str:
    """``r < R``: the Avoidance Region inside the detection radius."""
    return "" if r < R else f"must be < R = {R!r}, got {r!r}"


def h_problem(h: float, R: float) -> str:
    """``h < R``, else the avoidance function (4.6) is undefined."""
    if h < R:
        return ""
    return (
        f"h = r_bar (1 + rho eta_y/(eta_x+eta_y)) = {h:.6g} m must be < R = {R:g} m, else "
        "the avoidance function (4.6) is undefined; lower r or theta, or raise R"
    )


def steps_problem(duration: float, dt: float, sizes: bool = True) -> str:
    """``duration`` a whole number of steps ``dt``, at most :data:`MAX_STEPS` of them (that
    limit only with ``sizes``)."""
    n = duration / dt
    if not math.isfinite(n) or n < 1 or abs(round(n) * dt - duration) > 1e-9 * max(1.0, duration):
        return f"must be a whole number of steps dt = {dt!r}, got {duration!r} ({n:.6g} steps)"
    if sizes and n > MAX_STEPS:
        return (
            f"duration/dt = {n:.6g} steps, more than the {MAX_STEPS:.0e} one run may take; "
            "shorten duration or enlarge dt"
        )
    return ""


def period_problem(period: float, duration: float, dt: float) -> str:
    """A fixed sampling period that asks for more instants than a run can take."""
    n = duration / period
    if not n > MAX_SAMPLES:
        return ""
    return (
        f"a period of {period:.3g} s asks for {n:.3g} observations in the {duration:g} s run "
        f"({dt / period:.3g} per step of dt = {dt:g} s), more than the {MAX_SAMPLES:.0e} "
        'one run may take; use a period >= dt, or sampling = "continuous"'
    )


def duplicate_name(name: str, first: str) -> str:
    """An agent name used twice; ``first`` says where it was first used."""
    return f"duplicate agent name {name!r} (also {first})"


def _strategy_problems(
    s: Any, dt: float, duration: float, sizes: bool = True
) -> list[tuple[str, str]]:
    from cbca.api.model import SAMPLING_LAWS

    periodic = SAMPLING_LAWS[s.sampling].needs_period
    out = []
    for k, rng in STRATEGY_RANGES.items():
        if k == "kappa" or (k == "period" and not periodic):
            continue
        msg = number_problem(getattr(s, k), **rng)
        if msg:
            out.append((k, msg))
    if out:
        return out
    for k, rng in DEADLOCK_RANGES.items():
        msg = number_problem(getattr(s, k), **rng) if s.deadlock else ""
        if msg:
            out.append((k, msg + " (with the deadlock perturbation (4.24) on)"))
    rules = (
        ("r", r_problem(s.r, s.R)),
        ("", h_problem(s.h, s.R)),
        ("period", period_problem(s.period, duration, dt) if periodic and sizes else ""),
    )
    out += [(k, m) for k, m in rules if m]
    return out


def check_agents(agents: list, duration: float, dt: float, sizes: bool = True) -> int:
    """Check the arguments of :func:`cbca.api.simulate`; return the dimension.

    With ``sizes`` false the limits on a run's size (steps, sample instants) are not
    applied: :func:`cbca.api.estimate` reports the size of a run instead of refusing it.

    Raises
    ------
    ValueError
        On the first problem, worded as the scenario loader words it, after the agent's
        name (``agent 'x': strategy.rho: must be in (0, 1), got 1.2``).
    """
    from cbca.api.model import BEYOND_R, COMBINE, OBSERVATION, SAMPLING_LAWS

    if len(agents) < 2:
        raise ValueError("agents: must have at least 2 entries, got " + str(len(agents)))
    first: dict[str, int] = {}
    for i, a in enumerate(agents):
        if a.name in first:
            raise ValueError(
                f"agents[{i}].name: {duplicate_name(a.name, f'agents[{first[a.name]}]')}"
            )
        first[a.name] = i
    n = len(agents[0].position)
    if n not in (2, 3):
        raise ValueError(f"dim: must be 2 or 3, got {n}")
    for k, v in (("duration", duration), ("dt", dt)):
        msg = number_problem(v, **RUN_RANGES[k])
        if msg:
            raise ValueError(f"{k}: {msg}")
    msg = steps_problem(duration, dt, sizes)
    if msg:
        raise ValueError(f"duration: {msg}")
    for a in agents:
        if len(a.position) != n or len(a.velocity) != n:
            raise ValueError(f"agent {a.name!r}: position and velocity need {n} components")
        if not all(math.isfinite(v) for v in a.position + a.velocity):
            raise ValueError(f"agent {a.name!r}: position and velocity must be finite")
        if not a.runs_strategy:
            continue
        s = a.strategy
        if s is None:
            raise ValueError(f"agent {a.name!r} runs the strategy but has no Strategy")
        if s.sampling not in SAMPLING_LAWS:
            raise ValueError(
                f"agent {a.name!r}: strategy.sampling: must be one of {', '.join(SAMPLING_LAWS)}; "
                f"got {s.sampling!r}"
            )
        if s.beyond_R not in BEYOND_R:
            raise ValueError(
                f"agent {a.name!r}: strategy.beyond_R: must be one of {', '.join(BEYOND_R)}; "
                f"got {s.beyond_R!r}"
            )
        if SAMPLING_LAWS[s.sampling].needs_period and s.period is None:
            raise ValueError(
                f"agent {a.name!r}: strategy.period: missing (required with sampling = "
                f'"{s.sampling}")'
            )
        for key, allowed in (("observation", OBSERVATION), ("combine", COMBINE)):
            if getattr(s, key) not in allowed:
                raise ValueError(
                    f"agent {a.name!r}: strategy.{key}: must be one of {', '.join(allowed)}; "
                    f"got {getattr(s, key)!r}"
                )
        k, m = observation_problem(s, dt)
        if m:
            raise ValueError(f"agent {a.name!r}: strategy.{k}: {m}")
        problems = _strategy_problems(s, dt, duration, sizes)
        if problems:
            k, m = problems[0]
            raise ValueError(f"agent {a.name!r}: strategy{'.' + k if k else ''}: {m}")
    models = {a.strategy.observation for a in agents if a.runs_strategy}
    if len(models) > 1:
        raise ValueError(
            "strategy.observation: every strategy agent of a run must use the same one; got "
            + " and ".join(sorted(models))
        )
    return n


def observation_problem(s: Any, dt: float) -> tuple[str, str]:
    """(key, problem) of a strategy's observation model and combination, or ("", "")."""
    if s.combine == "guard" and s.observation != "scan":
        return "combine", 'combine = "guard" needs observation = "scan" (one age per sweep)'
    if s.observation != "scan":
        return "", ""
    if s.beyond_R != "unobserved":
        return "beyond_R", 'observation = "scan" holds nothing beyond R: use "unobserved"'
    shortest = s.period if s.sampling == "fixed" else s.T0
    if shortest is not None and s.sampling != "continuous" and dt > shortest * (1 + 1e-12):
        what = "period" if s.sampling == "fixed" else "T0"
        return (
            "observation",
            f'observation = "scan" puts sweeps on the integration grid, which needs dt <= '
            f"{what} ({dt:g} s > {shortest:g} s): a one-step hold would be longer than the law "
            "allows",
        )
    return "", ""
