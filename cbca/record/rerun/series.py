"""The time series: distances with their reference radii, sampling steps, controls, gamma.

Entity tree (``<a>``, ``<b>``, ``<i>``, ``<j>`` are agent names)::

    metrics/distance/<a>-<b>                ||x_a - x_b||
    metrics/distance/<a>-<b>/{r,r_bar,R}    reference lines (once per distinct design)
    metrics/distance/<a>-<b>/min            the exact minimum (continuous closest approach)
    metrics/Tk/<i>/<j>                      the sampling step T_k (steps)
    metrics/Tk/<i>/<j>/samples              a point at each sample (two agents)
    metrics/u/<a>, ua/<a>, u_bound/<a>      ||u||, ||ua||, 2 mu
    metrics/tracking_error/<a>              ||x - x_d||
    metrics/gamma/<a>                       gamma of (4.24) (steps, at the switch times)

In a crowd (more pairs than ``scene.MAX_PAIRS_SHOWN``) the series of a pair are logged for
the pairs that came nearest only (``Scene.shown``), and the series of an agent for their
agents; ``metrics/distance/minima`` has every pair's minimum.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from cbca.record.rerun.scene import (
    BOUND_COLOUR,
    REF_COLOURS,
    Scene,
    colour,
    desired_is_meaningful,
    times,
)


def _constant(rec: rr.RecordingStream, path: str, value: float, t0: float, t1: float) -> None:
    rec.send_columns(
        path, indexes=[times([t0, t1])], columns=rr.Scalars.columns(scalars=[value, value])
    )


def log_distances(rec: rr.RecordingStream, sc: Scene) -> None:
    tc = times(sc.t)
    many = len(sc.result.pairs) > 1
    refs_drawn: set[tuple[float, float, float]] = set()
    index = {n: i for i, n in enumerate(sc.names)}
    for p, pr in enumerate(sc.shown):  # every pair, or a crowd's nearest (Scene.shown)
        a, b = index[pr.a], index[pr.b]
        base = f"metrics/distance/{pr.a}-{pr.b}"
        rec.log(
            base,
            # by pair: with two agents the pair has the first agent's colour
            rr.SeriesLines(colors=[colour(p)], names=[f"{pr.a}-{pr.b}"], widths=[1.5]),
            static=True,
        )
        d = np.linalg.norm(sc.X[:, a] - sc.X[:, b], axis=1)
        rec.send_columns(base, indexes=[tc], columns=rr.Scalars.columns(scalars=d))
        key3 = (float(pr.r), float(pr.r_bar), sc.pair_R(a, b))
        if pr.r > 0 and key3 not in refs_drawn:
            # one set of reference lines per distinct design, not one per pair
            refs_drawn.add(key3)
            refs = (
                ("r", pr.r, "r (Omega)"),
                ("r_bar", pr.r_bar, "r_bar (W)"),
                ("R", sc.pair_R(a, b), "R"),
            )
            for key, value, what in refs:
                if many and key == "R":
                    continue  # with many pairs the legend keeps the two radii of the theorem
                rec.log(
                    f"{base}/{key}",
                    rr.SeriesLines(
                        colors=[REF_COLOURS[key]], names=[f"{what} = {value:.4g} m"], widths=[1.0]
                    ),
                    static=True,
                )
                _constant(rec, f"{base}/{key}", float(value), 0.0, sc.t_end)
        if not many:
            _log_minima(rec, f"{base}/min", [pr], f"minimum {pr.min_distance:.4g} m")
    if many:
        # one series for all pairs: a legend of one line, a cross at each pair's minimum
        _log_minima(rec, "metrics/distance/minima", sc.result.pairs, "pair minima")


def _log_minima(rec: rr.RecordingStream, path: str, pairs, name: str) -> None:
    pairs = sorted(pairs, key=lambda p: p.min_distance_time)
    rec.log(
        path,
        rr.SeriesPoints(
            colors=[(220, 30, 30) if any(p.entered_omega for p in pairs) else (235, 235, 235)],
            names=[name],
            markers=["Cross"],
            marker_sizes=[6.0],
        ),
        static=True,
    )
    rec.send_columns(
        path,
        indexes=[times([p.min_distance_time for p in pairs])],
        columns=rr.Scalars.columns(scalars=[p.min_distance for p in pairs]),
    )


def log_sampling_steps(rec: rr.RecordingStream, sc: Scene) -> None:
    for i, j, rows in sc.observed_pairs():
        ni, nj = sc.names[i], sc.names[j]
        base = f"metrics/Tk/{ni}/{nj}"
        # the observer's colour with two agents; one colour per ordered pair with more
        # the observer's colour with two agents; with more, one view per observer and
        # the observed agent's colour
        c = colour(i) if len(sc.names) == 2 else colour(j)
        rec.log(
            base,
            rr.SeriesLines(
                colors=[c],
                names=[f"T_k: {ni} samples {nj}" if len(sc.names) == 2 else f"{ni} samples {nj}"],
                widths=[1.2],
                interpolation_mode="StepAfter",
            ),
            static=True,
        )
        t, T = rows.t, rows.T_k
        if sc.t_end > t[-1]:
            t, T = np.append(t, sc.t_end), np.append(T, T[-1])
        rec.send_columns(base, indexes=[times(t)], columns=rr.Scalars.columns(scalars=T))
        if len(sc.names) > 2:
            continue  # the steps show each sample; points would double the legend
        rec.log(
            f"{base}/samples",
            rr.SeriesPoints(colors=[c], names=[f"samples of {nj}"], marker_sizes=[2.5]),
            static=True,
        )
        rec.send_columns(
            f"{base}/samples",
            indexes=[times(rows.t)],
            columns=rr.Scalars.columns(scalars=rows.T_k),
        )


def log_controls(rec: rr.RecordingStream, sc: Scene) -> None:
    tc = times(sc.t)
    unorm = np.linalg.norm(sc.U, axis=-1)
    gsw = sc.result.gamma_switches
    bounds_drawn: set[float] = set()
    for i in sc.shown_agents:  # every agent, or a crowd's of the nearest pairs
        agent = sc.run.agents[i]
        name = agent.name
        rec.log(
            f"metrics/u/{name}",
            rr.SeriesLines(colors=[colour(i)], names=[f"||u|| {name}"], widths=[1.2]),
            static=True,
        )
        rec.send_columns(
            f"metrics/u/{name}", indexes=[tc], columns=rr.Scalars.columns(scalars=unorm[:, i])
        )
        if desired_is_meaningful(agent):
            rec.log(
                f"metrics/tracking_error/{name}",
                rr.SeriesLines(colors=[colour(i)], names=[f"||x - x_d|| {name}"], widths=[1.2]),
                static=True,
            )
            rec.send_columns(
                f"metrics/tracking_error/{name}",
                indexes=[tc],
                columns=rr.Scalars.columns(scalars=sc.err[:, i]),
            )
        s = sc.strategies.get(i)
        if s is None:
            continue
        rec.log(
            f"metrics/ua/{name}",
            rr.SeriesLines(colors=[colour(i, 160)], names=[f"||ua|| {name}"], widths=[1.0]),
            static=True,
        )
        rec.send_columns(
            f"metrics/ua/{name}", indexes=[tc], columns=rr.Scalars.columns(scalars=sc.ua[:, i])
        )
        if 2.0 * s.mu not in bounds_drawn:  # one line per distinct bound
            bounds_drawn.add(2.0 * s.mu)
            rec.log(
                f"metrics/u_bound/{name}",
                rr.SeriesLines(colors=[BOUND_COLOUR], names=[f"2 mu = {2 * s.mu:g}"], widths=[1.0]),
                static=True,
            )
            _constant(rec, f"metrics/u_bound/{name}", 2.0 * s.mu, 0.0, sc.t_end)
        if s.deadlock:
            rows = gsw[gsw.agent == i]
            t = np.concatenate([[0.0], rows.t, [sc.t_end]])
            g0 = [float(sc.result.gamma[0, i])] if len(sc.result.gamma) else [0.0]
            g = np.concatenate([g0, rows.gamma, [rows.gamma[-1] if len(rows) else g0[0]]])
            rec.log(
                f"metrics/gamma/{name}",
                rr.SeriesLines(
                    colors=[colour(i)],
                    names=[f"gamma {name}"],
                    widths=[1.2],
                    interpolation_mode="StepAfter",
                ),
                static=True,
            )
            rec.send_columns(
                f"metrics/gamma/{name}", indexes=[times(t)], columns=rr.Scalars.columns(scalars=g)
            )
