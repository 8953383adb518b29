"""A scenario's checks on a result, and its entry in the JSON report (two separate steps).

:func:`run_checks` decides (each :class:`Check` and whether the expectation is met);
:func:`report_entry` only describes the result. :func:`evaluate` does both, as before.

A check's ``detail`` is one line: where more than
:data:`~cbca.scenario.warning.WORST_SHOWN` pairs or agents fail it (a crowd), it gives their
count and the worst of them, and the report's ``pairs``, ``max_control`` or
``broken_assumptions`` hold every one.
"""

from __future__ import annotations

import math
from typing import Any

from cbca.run.outcome import Check

TOL_BOUND = 1e-6  # relative tolerance of the exact bounds (Lemma 4.1, (4.2)) for RK4 error


def _num(v: Any) -> Any:
    """JSON-safe number: non-finite values become None (never a silent NaN in a report)."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _fmt(v: Any, spec: str) -> str:
    """A number of a report as text; None stands for a non-finite value (see _num)."""
    return "non-finite" if v is None else format(v, spec)


def _field(table, name: str, column: int):
    """A named field of a result table, or its column in the older positional layout."""
    named = getattr(table, name, None)
    if named is None and name in (getattr(getattr(table, "dtype", None), "names", None) or ()):
        named = table[name]  # a structured array
    return named if named is not None else table[:, column]


def _final_errors(res) -> dict[str, float]:
    return {res.names[i]: float(res.tracking_error[-1, i]) for i in res.strategy_agents}


def _shown() -> int:
    # here, not at the top: importing cbca.scenario loads the core (numba); a run has
    # loaded it already
    from cbca.scenario.warning import WORST_SHOWN

    return WORST_SHOWN


def _depth(p) -> float:
    """How deep a pair came into Omega (r - min distance), for worst-first order; a
    non-finite minimum sorts last."""
    d = p.r - p.min_distance
    return d if math.isfinite(d) else -math.inf


def _omega_check(res) -> Check:
    WORST_SHOWN = _shown()
    bad = sorted((p for p in res.pairs if p.entered_omega), key=_depth, reverse=True)
    if len(bad) > WORST_SHOWN:
        # a crowd: the count and the deepest few; every pair is under the report's "pairs"
        worst = ", ".join(
            f"{p.a}-{p.b} ({p.min_distance:.4g} m < r = {p.r:g} m at t = "
            f"{p.min_distance_time:.4g} s)"
            for p in bad[:WORST_SHOWN]
        )
        detail = f'{len(bad)} pairs came inside r, the deepest {worst}; every pair under "pairs"'
    elif bad:
        detail = "; ".join(
            f"{p.a}-{p.b} came to {p.min_distance:.6g} m < r = {p.r:g} m at t = "
            f"{p.min_distance_time:.4f} s"
            for p in bad
        )
    else:
        detail = "every pair stayed out of Omega"
    return Check("omega", not bad, detail)


def _tracking_check(bound: float, final_err: dict[str, float]) -> Check:
    worst = max(final_err.items(), key=lambda kv: kv[1]) if final_err else ("", 0.0)
    return Check(
        "final_tracking_error",
        worst[1] <= bound,
        f"largest final ||x - x_d|| = {worst[1]:.3g} m ({worst[0]}), bound {bound:g} m",
    )


def _control_check(scn, res) -> Check:
    WORST_SHOWN = _shown()
    over = []
    max_u = _field(res.agent_stats, "max_u", 3)
    for i in res.strategy_agents:
        mu = scn.agents[i].strategy.mu
        if max_u[i] > 2 * mu * (1 + TOL_BOUND):  # (4.2): ||u|| <= 2 mu
            over.append(
                (max_u[i] / (2 * mu), f"{res.names[i]}: ||u|| = {max_u[i]:.6g} > 2 mu = {2 * mu:g}")
            )
    if len(over) > WORST_SHOWN:
        over.sort(key=lambda e: -e[0])  # the largest ratio to the bound first; stable
        worst = "; ".join(t for _, t in over[:WORST_SHOWN])
        detail = f'{len(over)} agents above the bound, the worst {worst}; every agent under "max_control"'
        return Check("control_bound", False, detail)
    return Check("control_bound", not over, "; ".join(t for _, t in over) or "||u|| <= 2 mu")


def _speed_check(res) -> Check:
    WORST_SHOWN = _shown()
    sb = [b for b in res.broken if b.kind in ("speed", "lemma_4_1")]
    if len(sb) > WORST_SHOWN:
        sb = sorted(sb, key=lambda b: -b.excess if math.isfinite(b.excess) else math.inf)
        worst = ", ".join(
            f"{b.agent!r} ({b.excess:.4g} m/s over, first at t = {b.time:.4g} s)"
            for b in sb[:WORST_SHOWN]
        )
        detail = (
            f"{len(sb)} agents moved faster than their bounds, the worst {worst}; every agent "
            'under "broken_assumptions"'
        )
        return Check("speed_bounds", False, detail)
    detail = "; ".join(b.message for b in sb) or "every speed within its bound"
    return Check("speed_bounds", not sb, detail)


def run_checks(scn, res) -> tuple[list[Check], bool]:
    """The checks the scenario asks for, and whether it met its expectation."""
    checks: list[Check] = []
    c = scn.checks
    if c.omega:
        checks.append(_omega_check(res))
    if c.final_tracking_error is not None:
        checks.append(_tracking_check(c.final_tracking_error, _final_errors(res)))
    if c.speed_bounds:
        checks.append(_speed_check(res))
    if c.control_bound:
        checks.append(_control_check(scn, res))
    n_obs = int(len(res.observations))
    if c.min_observations is not None:
        checks.append(
            Check(
                "min_observations",
                n_obs >= c.min_observations,
                f"{n_obs} observations, at least {c.min_observations} expected",
            )
        )
    if c.max_observations is not None:
        checks.append(
            Check(
                "max_observations",
                n_obs <= c.max_observations,
                f"{n_obs} observations, at most {c.max_observations} expected",
            )
        )
    met = res.entered_omega if scn.expect == "violation" else all(k.passed for k in checks)
    return checks, bool(met)


def _closest(res):
    """The pair closest to its Omega (None when no pair was evaluated: a crowd apart)."""
    ps = [p for p in res.pairs if p.r > 0] or res.pairs
    return min(ps, key=lambda p: p.min_distance - p.r) if ps else None


def _pair_entry(p) -> dict:
    return {
        "a": p.a,
        "b": p.b,
        "min_distance": _num(p.min_distance),
        "min_distance_time": _num(p.min_distance_time),
        "r": _num(p.r),
        "r_bar": _num(p.r_bar),
        "theorem": p.theorem,
        "chapter_conditions_hold": p.chapter_conditions_hold,
        "guaranteed": p.guaranteed,
        "entered_omega": p.entered_omega,
        "notes": p.notes,
        **({"reason": p.reason} if p.reason else {}),
    }


def crowd_summary(res) -> dict | None:
    """Scan-sampling crowds: how many pairs each reason covers, and the first failure of
    the run-time certificate (None for other runs; docs/multi-agent.md, section 4)."""
    ps = [p for p in res.pairs if p.reason]
    if not ps:
        return None
    counts: dict[str, int] = {}
    for p in ps:
        if p.guaranteed:
            key = "pair theorem" if p.reason.startswith("Theorem") else "crowd bound"
        elif p.reason.startswith("not guaranteed: at t ="):
            key = "certificate failed"
        else:
            key = "not guaranteed: " + p.reason.removeprefix("not guaranteed: ").split(" (")[0]
        counts[key] = counts.get(key, 0) + 1
    failed = sorted(
        (p for p in ps if p.certificate_failure), key=lambda p: p.certificate_failure[0]
    )
    first = None
    if failed:
        p = failed[0]
        t, obs, other = p.certificate_failure
        peer = p.b if obs == p.a else p.a
        first = {"time": _num(t), "pair": f"{p.a}-{p.b}", "observer": obs, "peer": peer,
                 "with": other, "pair_reason": p.reason}  # fmt: skip
    return {"pairs_by_reason": counts, "first_certificate_failure": first}


#: Above this many pairs (a crowd), the report lists each distinct condition once, with the
#: number of pairs it stands for; up to it, every pair's conditions (the format of two agents).
GROUP_CONDITIONS_ABOVE = 64


def _items(cond) -> tuple:
    return tuple((k, _num(v) if isinstance(v, float) else v) for k, v in cond.to_dict().items())


def _conditions(res) -> list[dict]:
    if len(res.pairs) > GROUP_CONDITIONS_ABOVE:
        return _grouped_conditions(res)
    out = []
    for p in res.pairs:
        for cond in p.conditions:
            d = dict(_items(cond))
            d["pair"] = f"{p.a}-{p.b}"
            out.append(d)
    return out


def _grouped_conditions(res) -> list[dict]:
    """Each distinct condition once, in the order of its first pair, with ``pair`` (that
    first pair) and ``pairs`` (how many pairs have it)."""
    out = []
    by_content: dict[tuple, dict] = {}
    by_id: dict[int, dict] = {}  # pairs of one design share their Condition objects
    for p in res.pairs:
        for cond in p.conditions:
            e = by_id.get(id(cond))
            if e is None:
                key = _items(cond)
                e = by_content.get(key)
                if e is None:
                    e = by_content[key] = dict(key)
                    e["pair"] = f"{p.a}-{p.b}"
                    e["pairs"] = 0
                    out.append(e)
                by_id[id(cond)] = e
            e["pairs"] += 1
    return out


def _shortened(w) -> bool:
    """Whether a warning's line names fewer pairs or agents than it concerns."""
    from cbca.scenario.warning import WORST_SHOWN

    return int(getattr(w, "count", 1) or 1) > WORST_SHOWN


def _warning_detail(w) -> dict:
    if hasattr(w, "to_dict"):
        return w.to_dict(full=True)
    return {"code": None, "message": str(w)}


def report_entry(scn, res, checks: list[Check], met: bool) -> dict:
    """The scenario's entry in the JSON report (keys and order are part of the format)."""
    names = res.names
    max_speed = _field(res.agent_stats, "max_speed", 0)
    max_u = _field(res.agent_stats, "max_u", 3)
    n_obs = int(len(res.observations))
    closest = _closest(res)
    Tk = _field(res.observations, "T_k", 3) if n_obs else None
    return {
        "name": scn.name,
        "file": scn.file,
        "description": scn.description,
        "passed": bool(met),
        "expected": scn.expect,
        "guaranteed": bool(res.guaranteed),
        "chapter_conditions_hold": bool(res.chapter_conditions_hold),
        "min_distance": _num(closest.min_distance) if closest else None,
        "min_distance_time": _num(closest.min_distance_time) if closest else None,
        "r": _num(closest.r) if closest else None,
        "margin": _num(closest.min_distance - closest.r) if closest and closest.r > 0 else None,
        "pairs": [_pair_entry(p) for p in res.pairs],
        **({"crowd": c} if (c := crowd_summary(res)) else {}),
        "sampling": list(res.sampling),
        "observations": n_obs,
        "Tk_min": _num(Tk.min()) if Tk is not None else None,
        "Tk_max": _num(Tk.max()) if Tk is not None else None,
        "gamma_events": int(len(res.gamma_switches)),
        "max_speed": {names[i]: _num(max_speed[i]) for i in range(len(names))},
        "max_control": {names[i]: _num(max_u[i]) for i in range(len(names))},
        "final_tracking_error": {k: _num(v) for k, v in _final_errors(res).items()},
        "conditions": _conditions(res),
        "checks": [k.to_dict() for k in checks],
        "broken_assumptions": [
            {
                "kind": b.kind,
                "agent": b.agent,
                "time": _num(b.time),
                "excess": _num(b.excess),
                "message": b.message,
            }
            for b in res.broken
        ],
        "warnings": [str(w) for w in scn.warnings],
        # each warning's fields and every pair or agent it concerns, when the lines above
        # name the worst few only (a crowd); absent when they are complete
        **(
            {"warning_details": [_warning_detail(w) for w in scn.warnings]}
            if any(_shortened(w) for w in scn.warnings)
            else {}
        ),
        "design_notes": [str(d) for d in scn.design_notes],
        "duration": scn.duration,
        "dt": scn.dt,
        "seed": scn.seed,
    }


def evaluate(scn, res) -> tuple[list[Check], bool, dict]:
    """The scenario's checks on a result, whether it met its expectation, the report entry."""
    checks, met = run_checks(scn, res)
    return checks, met, report_entry(scn, res, checks, met)
