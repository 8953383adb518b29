"""The event log: what happened and when, as text at the exact times.

INFO and above are the story (start and end of the run, entries into W and Omega, each
pair's minimum, gamma switches, broken assumptions); every sample is a DEBUG line, so the
viewer's first log shows the story alone and a second one every sample.

Entity tree::

    events/run             start and end of the run
    events/observations    one entry per sample (DEBUG)
    events/gamma           each switch of gamma (INFO)
    events/regions         entries into and exits from W and Omega
    events/min_distance    each pair's minimum distance
    events/warnings        broken assumptions, coincidences (WARN)
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr

from cbca.record.rerun.scene import Scene, times, vec


def _text_log(rec: rr.RecordingStream, path: str, rows: list[tuple[float, str, str]]) -> None:
    """Lines at their times; each body leads with its time (``t = 12.345 s:``), which the
    story log shows in place of a time column too narrow for it."""
    if not rows:
        return
    rows = sorted(rows, key=lambda r: r[0])  # stable: same-time events keep their order
    rec.send_columns(
        path,
        indexes=[times([r[0] for r in rows])],
        columns=rr.TextLog.columns(
            text=[f"t = {r[0]:.3f} s: {r[1]}" for r in rows], level=[r[2] for r in rows]
        ),
    )


def observation_text(sc: Scene, row: np.record) -> str:
    i, j = int(row.observer), int(row.observed)
    s = sc.strategies.get(i)
    R = s.R if s is not None else math.inf
    d, T = row.distance, row.T_k
    if j < 0:  # scan sampling: a sweep that found nobody within R
        return f"{sc.names[i]} sweeps: nobody within R = {R:g} m; next sweep in {T:.4g} s"
    ni, nj = sc.names[i], sc.names[j]
    if s is not None and s.observation == "scan" and row.seen > 0.5:
        return (
            f"{ni} sweeps: the nearest within R = {R:g} m is {nj} at d = {d:.4g} m; next sweep "
            f"in T_k = {T:.4g} s"
        )
    if row.seen > 0.5:
        return (
            f"{ni} observes {nj} at d = {d:.4g} m (R = {R:g} m): y_k = {vec(row.y[: sc.n])}; "
            f"next sample in T_k = {T:.4g} s"
        )
    if s is not None and s.beyond_R == "held":
        return (
            f"{ni} samples {nj} beyond R at d = {d:.4g} m > {R:g} m: y_k = {vec(row.y[: sc.n])} "
            f"held (beyond_R = held); next sample in {T:.4g} s"
        )
    return (
        f"{ni} samples {nj} beyond R at d = {d:.4g} m > {R:g} m: nothing held, no avoidance "
        f"from {nj}; scans again every {T:.4g} s"
    )


def log_events(rec: rr.RecordingStream, sc: Scene) -> None:
    res, names = sc.result, sc.names
    run_rows = [(0.0, _start_text(sc), "INFO")]
    verdict, level = _end_text(sc)
    run_rows.append((sc.t_end, verdict, level))
    _text_log(rec, "events/run", run_rows)

    obs = res.observations
    _text_log(rec, "events/observations", [(r.t, observation_text(sc, r), "DEBUG") for r in obs])

    rows = []
    for e in res.gamma_switches:
        t, i, hg, g = e.t, int(e.agent), e.h_gamma, e.gamma
        s = sc.strategies.get(i)
        sigma = s.sigma if s is not None else float("nan")
        if g != 0.0:
            why = f"h_gamma = {hg:.4g} N <= sigma = {sigma:g} N with ua != 0"
            rows.append(
                (t, f"{names[i]}: gamma on, gamma = epsilon = {g:g} ({why}) (4.24)", "INFO")
            )
        else:
            why = f"h_gamma = {hg:.4g} N > sigma = {sigma:g} N" if hg > sigma else "ua = 0"
            rows.append((t, f"{names[i]}: gamma off ({why}) (4.24)", "INFO"))
    _text_log(rec, "events/gamma", rows)

    pair_of = {(sc.names.index(p.a), sc.names.index(p.b)): p for p in res.pairs}
    rows = []
    for e in res.region_events:
        t, code, d = e.t, int(e.code), e.d
        p = pair_of[(int(e.a), int(e.b))]
        ab = f"{p.a}-{p.b}"
        if code == 1:
            rows.append(
                (
                    t,
                    f"{ab} enters W: d < r_bar = {p.r_bar:g} m (closest in this step {d:.4g} m)",
                    "INFO",
                )
            )
        elif code == -1:
            rows.append((t, f"{ab} leaves W: d > r_bar = {p.r_bar:g} m", "INFO"))
        elif code == 2:
            rows.append(
                (
                    t,
                    f"{ab} ENTERS OMEGA: d < r = {p.r:g} m (closest in this step {d:.4g} m): "
                    "the separation the theorem promises is lost",
                    "ERROR",
                )
            )
        else:
            rows.append((t, f"{ab} leaves Omega: d > r = {p.r:g} m", "WARN"))
    _text_log(rec, "events/regions", rows)

    rows = []
    for p in res.pairs:
        inside = p.r > 0 and p.min_distance < p.r
        margin = f", {p.min_distance - p.r:+.4g} m from r = {p.r:g} m" if p.r > 0 else ""
        where = " INSIDE OMEGA" if inside else ""
        rows.append(
            (
                p.min_distance_time,
                f"{p.a}-{p.b} minimum distance {p.min_distance:.6g} m at t = {p.min_distance_time:.4f} s"
                f"{margin}{where}",
                "ERROR" if inside else "INFO",
            )
        )
    _text_log(rec, "events/min_distance", rows)

    rows = [(b.time, f"assumption broken ({b.kind}): {b.message}", "WARN") for b in res.broken]
    for e in res.coincidences:
        i, j = int(e.observer), int(e.observed)
        rows.append(
            (
                e.t,
                f"{names[i]} is exactly at its held sample of {names[j]}: ua has no direction",
                "WARN",
            )
        )
    _text_log(rec, "events/warnings", rows)


def _start_text(sc: Scene) -> str:
    avoid = ", ".join(sc.names[i] for i in sorted(sc.strategies)) or "none"
    return (
        f"start: {sc.run.name}: {len(sc.names)} agents in {sc.n}D ({', '.join(sc.names)}), "
        f"avoiding: {avoid}; {sc.result.duration:g} s at dt = {sc.result.dt:g} s"
    )


def _end_text(sc: Scene) -> tuple[str, str]:
    res, summ = sc.result, sc.run.summary
    cp = res.closest_pair
    parts = [
        f"end: closest pair {cp.a}-{cp.b} at {cp.min_distance:.4g} m (t = {cp.min_distance_time:.4f} s)"
    ]
    parts.append("entered Omega" if res.entered_omega else "never entered Omega")
    parts.append("guaranteed" if res.guaranteed else "not guaranteed")
    level = "ERROR" if res.entered_omega else "INFO"
    if "passed" in summ:
        parts.append("PASSED" if summ["passed"] else "FAILED")
        if not summ["passed"]:
            level = "ERROR"
    if "expected" in summ:
        parts.append(f"expected: {summ['expected']}")
    return "; ".join(parts), level
