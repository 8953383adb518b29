"""The scenario document: scenario, parameters, design conditions with margins, result,
and how to read the recording (markdown, logged once as static)."""

from __future__ import annotations

from typing import Any

import numpy as np

from cbca.record.rerun.scene import PALETTE, Scene, desired_is_meaningful, vec


def _fmt(v) -> str:
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, float | np.floating):
        return f"{float(v):.6g}"
    if v is None:
        return "-"
    return str(v)


def _get(c, key: str):
    return c.get(key) if isinstance(c, dict) else getattr(c, key, None)


def _md_escape(s: str) -> str:
    return str(s).replace("|", "\\|")


def _traj_text(traj) -> str:
    fields = getattr(traj, "__dataclass_fields__", {})
    args = ", ".join(f"{k}={getattr(traj, k)!r}" for k in fields if getattr(traj, k) is not None)
    return f"{type(traj).__name__}({args})"


_DESIGN = (
    ("mu", "mu", "N", "control bound: ||ua||, ||ud|| <= mu, ||u|| <= 2 mu (4.2)"),
    ("eta_x", "eta_x", "m/s", "its speed bound"),
    ("kappa", "kappa", "1/s", "mu/eta_x (4.3)"),
    ("R", "R", "m", "detection radius (region D)"),
    ("T0", "T0", "s", "smallest sampling step"),
    ("rho", "rho", "", "sampling/design parameter of (4.9)"),
    ("eta_y", "eta_y", "m/s", "speed assumed for every other agent"),
    ("r", "r", "m", "avoidance radius (region Omega)"),
    ("theta", "theta", "rad", "design angle"),
    ("r_bar", "r_bar", "m", "(theta + 1) r, outer radius of W"),
    ("h", "h", "m", "(4.6)"),
    ("kappa_g", "kappa_g", "1/s^2", "tracking gain of g (4.4)"),
    ("mu_g", "mu_g", "N", "saturation of g (4.4)"),
    ("sampling", "sampling law", "", "chapter (4.9), corrected, fixed or continuous"),
    ("beyond_R", "beyond R", "", "what a sample beyond R gives"),
    ("first_sample", "first sample", "s", "time of the first sample"),
)


def _design_table(name: str, s) -> list[str]:
    out = [
        f"### Design of {name}",
        "",
        "| parameter | value | unit | meaning |",
        "|---|---|---|---|",
    ]
    for attr, label, unit, meaning in _DESIGN:
        out.append(f"| {label} | {_fmt(getattr(s, attr))} | {unit} | {_md_escape(meaning)} |")
    if s.period:
        out.append(f"| period | {_fmt(s.period)} | s | fixed sampling period |")
    if s.deadlock:
        out.append(f"| epsilon | {_fmt(s.epsilon)} | | gamma when switched on (4.24) |")
        out.append(f"| sigma | {_fmt(s.sigma)} | N | switch threshold on h_gamma (4.24) |")
    return out + [""]


# keys of the runner's report that the document shows elsewhere
_SHOWN_ELSEWHERE = ("name", "description", "conditions", "pairs", "broken_assumptions")


def _summary_lines(summary: dict[str, Any]) -> list[str]:
    """The runner's report entry: its checks as a table, the rest as a list."""
    L: list[str] = []
    checks = summary.get("checks") or []
    if checks:
        L += ["### Checks of the scenario", "", "| check | passed | detail |", "|---|---|---|"]
        for c in checks:
            ok = _get(c, "passed")
            L.append(
                f"| {_md_escape(_get(c, 'name'))} | {'yes' if ok else '**NO**'} | "
                f"{_md_escape(_get(c, 'detail'))} |"
            )
        L.append("")
    rest = {k: v for k, v in summary.items() if k not in _SHOWN_ELSEWHERE and k != "checks"}
    if rest:
        L += ["### Runner's report", ""]
        for k, v in rest.items():
            if isinstance(v, dict):
                inner = ", ".join(f"{a} = {_fmt(b)}" for a, b in v.items())
                L.append(f"- {k}: {_md_escape(inner) or 'none'}")
            elif isinstance(v, list | tuple):
                if not v:
                    L.append(f"- {k}: none")
                else:
                    L.append(f"- {k}:")
                    L += [f"  - {_md_escape(_fmt(x))}" for x in v]
            else:
                L.append(f"- {k}: {_md_escape(_fmt(v))}")
        L.append("")
    return L


def document(sc: Scene) -> str:
    """The static markdown: scenario, parameters, design conditions with margins, result."""
    run, res = sc.run, sc.result
    L = [f"# {run.name}", ""]
    if run.description:
        L += [run.description.strip(), ""]
    cp = res.closest_pair
    verdict = (
        f"**Result:** closest approach {cp.a}-{cp.b} = {cp.min_distance:.4g} m at "
        f"t = {cp.min_distance_time:.4f} s"
    )
    if cp.r > 0:
        verdict += (
            f", **inside Omega** (r = {cp.r:g} m): the separation was lost."
            if cp.min_distance < cp.r
            else f", outside Omega (r = {cp.r:g} m, margin {cp.min_distance - cp.r:.4g} m)."
        )
    L += [verdict, "", f"Guaranteed by the theory: **{_fmt(res.guaranteed)}**."]
    if "passed" in run.summary:
        L[-1] += f" Expectation of the scenario met: **{_fmt(run.summary['passed'])}**."
    L += [
        "",
        "## Run",
        "",
        "| | |",
        "|---|---|",
        f"| dimension | {sc.n}D |",
        f"| duration | {_fmt(res.duration)} s |",
        f"| step dt | {_fmt(res.dt)} s |",
    ]
    if len(sc.t) > 1:
        L.append(
            f"| recorded at | {1.0 / float(np.median(np.diff(sc.t))):.4g} Hz of simulated time |"
        )
    if res.sampling:
        L.append(f"| sampling laws | {', '.join(res.sampling)} |")
    L += [
        "",
        "## Agents",
        "",
        "| agent | colour | moves by | x(0) (m) | v(0) (m/s) | desired x_d(t) |",
    ]
    L.append("|---|---|---|---|---|---|")
    for i, a in enumerate(run.agents):
        rgb = "#{:02x}{:02x}{:02x}".format(*PALETTE[i % len(PALETTE)])
        how = a.behaviour.name or type(a.behaviour).__name__
        if a.behaviour.values:
            how += " " + ", ".join(
                f"{k}={v}" for k, v in a.behaviour.values.items() if v is not None
            )
        desired = _traj_text(a.desired) if desired_is_meaningful(a) else "-"
        L.append(
            f"| **{a.name}** | {rgb} | {_md_escape(how)} | {vec(a.position)} | {vec(a.velocity)} | "
            f"`{_md_escape(desired)}` |"
        )
    L.append("")
    if run.parameters_markdown:
        L += ["## Parameters", "", run.parameters_markdown.strip(), ""]
    else:
        if not sc.crowd:
            for i, s in sorted(sc.strategies.items()):
                L += _design_table(sc.names[i], s)
        else:  # a crowd: one table per distinct design, with the count of its agents
            designs: dict = {}
            for i, s in sorted(sc.strategies.items()):
                designs.setdefault(s, []).append(sc.names[i])
            for s, names in designs.items():
                who = names[0] if len(names) == 1 else f"{len(names)} agents ({names[0]}, ...)"
                L += _design_table(who, s)

    L += ["## Design conditions", ""]
    more = len(res.pairs) - len(sc.shown)
    if more:
        L += [
            f"{len(res.pairs)} pairs; the {len(sc.shown)} that came nearest (smallest margin "
            "to r) are shown here, every pair's conditions are in the JSON report "
            "(`cbca run --report`).",
            "",
        ]
    for p in sc.shown:
        if not p.theorem:
            L += [f"### {p.a}-{p.b}: no agent of the pair avoids; no theorem applies", ""]
            continue
        L += [
            f"### {p.a}-{p.b}: Theorem {p.theorem} (r = {p.r:g} m, r_bar = {p.r_bar:g} m)",
            "",
            f"The chapter's conditions hold: **{_fmt(p.chapter_conditions_hold)}**; "
            f"guaranteed: **{_fmt(p.guaranteed)}**.",
            "",
            "| condition | equation | value | | limit | margin | holds |",
            "|---|---|---|---|---|---|---|",
        ]
        for c in p.conditions:
            holds = _get(c, "holds")
            L.append(
                f"| {_md_escape(_get(c, 'name'))} | {_md_escape(_get(c, 'equation'))} | "
                f"{_fmt(_get(c, 'value'))} | {_md_escape(_get(c, 'relation'))} | "
                f"{_fmt(_get(c, 'limit'))} | {_fmt(_get(c, 'margin'))} | "
                f"{'yes' if holds else '**NO**'} |"
            )
        L.append("")
        for note in p.notes:
            L.append(f"- note: {note}")
        if p.notes:
            L.append("")

    L += [
        "## Result",
        "",
        "| pair | theorem | min distance (m) | at t (s) | r (m) | entered Omega | guaranteed |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in sc.shown:
        L.append(
            f"| {p.a}-{p.b} | {p.theorem or '-'} | {p.min_distance:.6g} | {p.min_distance_time:.4f} | "
            f"{p.r:g} | {'**yes**' if p.entered_omega else 'no'} | {_fmt(p.guaranteed)} |"
        )
    L.append("")
    if more:
        entered = sum(1 for p in res.pairs if p.entered_omega)
        L += [
            f"The {len(sc.shown)} nearest of {len(res.pairs)} pairs; {entered} pairs entered "
            "Omega in all (every pair: `cbca run --report`).",
            "",
        ]
    L.append(
        f"{len(res.observations)} observations, {len(res.gamma_switches)} gamma switches, "
        f"{int(np.sum(res.region_events.code == 2))} "
        "entries into Omega."
    )
    L.append("")
    if res.broken:
        L += ["Broken assumptions (the run is not guaranteed):", ""]
        L += [f"- {b.message}" for b in res.broken]
        L.append("")
    L += _summary_lines(run.summary)
    L += _how_to_read(sc)
    return "\n".join(L)


def _how_to_read(sc: Scene) -> list[str]:
    return [
        "## How to read this recording",
        "",
        "- The recording opens paused. **World** (left): each agent is a disc (2D) or sphere "
        "(3D) in its colour, with its trail up to the time cursor and its whole path faint; its "
        "desired trajectory x_d is the faint line, and the faint dot is x_d(t) now. The 2D view "
        "shows y up (as the chapter's figures).",
        "- The **closest approach** is drawn whatever the time: both agents where they were "
        "then, joined by a labelled line (red when inside Omega), with the observer's Omega "
        "circle there; the time panel selects the window around it.",
        "- Around each avoiding agent, in its colour: Omega (radius r, boldest: the other agent "
        "must never be inside), W (r_bar), h (4.6) and D (detection radius R, faintest).",
        "- A faint dot in another agent's colour is the held observation y_k, where the observer "
        "last saw it; a thin line joins the observer to it while it is within R (then ua acts).",
        "- Arrows: velocity (length = 1 s of motion) and control u "
        f"(1 m of arrow per {1.0 / sc.u_scale:.4g} m/s^2; 2 mu is half of R).",
        "- **Time series**: distance of each pair with r (red), r_bar (orange) and R (grey) and a "
        "cross at the exact minimum; T_k of each observer/observed pair (steps, a point per "
        "sample with two agents; one tab per observer with more); ||u||, ||ua|| and the bound "
        "2 mu; the tracking error ||x - x_d||; gamma of (4.24).",
        "- **Events** (bottom): the story (INFO and above: start and end, entries into W, each "
        "pair's minimum, gamma switches, entries into Omega as ERROR); **Every sample**: the same "
        "with one DEBUG line per sample.",
        "",
    ]
