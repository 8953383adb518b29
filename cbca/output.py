"""Everything ``cbca`` prints to a terminal: the summary table, why a run failed or is not
guaranteed, grouped warnings, progress.

Rendering goes through rich (installed with typer). Colour follows the terminal: none when the
stream is not a terminal or ``NO_COLOR`` is set. Tables fit 100 columns unless ``wide``. Every
string that comes from a user's file (names, descriptions, messages that quote them) is
printed with its control characters escaped (:func:`safe`), so that a scenario cannot drive
the terminal (``name = "\\u001b[2J"`` prints as ``\\x1b[2J``).

The functions that build text (:func:`summary_rows`, :func:`explain_outcome`,
:func:`warning_lines`) return plain strings, so the pytest plugin and the tests use them too.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

#: The width of tables and wrapped explanations unless ``--wide``.
WIDTH = 100

# C0 and C1 control characters, DEL, and the bidirectional overrides that reorder text
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def safe(text: Any) -> str:
    """``text`` with every control character written as an escape (``\\x1b``), tabs and
    newlines kept as they are only where they are layout, i.e. never in a one-line field."""
    s = str(text)

    def sub(m: re.Match) -> str:
        c = ord(m.group())
        return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"

    return _CONTROL.sub(sub, s.replace("\n", "\\n").replace("\t", " "))


#: The longest line of the explanations and warnings, in characters (names that would
#: make one longer are shortened; a crowd's pairs are counted, not listed).
MAX_LINE = 200

#: The longest agent name written whole in a grouped line.
MAX_NAME = 24


def short(name: Any) -> str:
    """An agent name as a grouped line shows it: escaped, and cut to :data:`MAX_NAME`."""
    s = safe(name)
    return s if len(s) <= MAX_NAME else s[: MAX_NAME - 3] + "..."


def clip(line: str, width: int = MAX_LINE) -> str:
    """A line cut to ``width`` characters ("..." at the end when cut)."""
    return line if len(line) <= width else line[: width - 3] + "..."


# -- consoles ----------------------------------------------------------------------------------


def console(*, stderr: bool = False, wide: bool = False):
    """A rich console on the current ``sys.stdout``/``sys.stderr`` (so that test runners that
    swap them see the output), colour only on a terminal without ``NO_COLOR``."""
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    tty = _isatty(stream)
    width = WIDTH
    if tty:
        import shutil

        cols = shutil.get_terminal_size((WIDTH, 24)).columns
        width = max(cols, 40) if wide else min(cols, WIDTH)
    elif wide:
        width = 1000
    return Console(
        file=stream,
        width=width,
        force_terminal=tty,
        no_color=bool(os.environ.get("NO_COLOR")) or not tty,
        highlight=False,
        markup=False,
        emoji=False,
        soft_wrap=False,
    )


def emit(con, renderable) -> None:
    """Print a renderable; off a terminal without the padding rich leaves at line ends."""
    if con.is_terminal:
        con.print(renderable)
        return
    with con.capture() as cap:
        con.print(renderable)
    lines = cap.get().splitlines()
    con.file.write("".join(line.rstrip() + "\n" for line in lines))
    con.file.flush()


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


# -- the summary table -------------------------------------------------------------------------

#: (header, key, shown by default). ``--wide`` shows every column.
COLUMNS = (
    ("scenario", "scenario", True),
    ("pairs", "pairs", False),
    ("min (m)", "min_distance", True),
    ("at (s)", "at", True),
    ("r (m)", "r", True),
    ("margin", "margin", True),
    ("obs", "obs", True),
    ("T_k range (s)", "tk", False),
    ("gamma ev", "gamma", False),
    ("guaranteed", "guaranteed", True),
    ("chapter cond", "chapter", False),
    ("expected", "expected", True),
    ("result", "result", True),
)


def result_word(o) -> str:
    if o.status == "invalid":
        return "INVALID"
    if o.status == "crashed":
        return "ERROR"
    if o.status == "bug":
        return "BUG"
    if getattr(o, "status", "") == "interrupted":
        return "STOPPED"
    return "ok" if o.passed else "FAILED"


def _name(o) -> str:
    return safe(o.name or Path(o.file).stem)


def summary_rows(outcomes: Sequence[Any], *, wide: bool = True) -> list[list[str]]:
    """The table as rows of text, the header first (every column with ``wide``)."""
    cols = [c for c in COLUMNS if wide or c[2]]
    rows = [[c[0] for c in cols]]
    for o in outcomes:
        r = o.report
        if r is None:
            cells = {"scenario": _name(o), "expected": o.expected or "-", "result": result_word(o)}
        else:

            def f(v, fmt):
                return "-" if v is None else format(v, fmt)

            tk = "-" if r["Tk_min"] is None else f"{r['Tk_min']:.3f}-{r['Tk_max']:.3f}"
            cells = {
                "scenario": safe(r["name"]),
                "pairs": str(len(r["pairs"])),
                "min_distance": f(r["min_distance"], ".4f"),
                "at": f(r["min_distance_time"], ".2f"),
                "r": f(r["r"], ".4g"),
                "margin": f(r["margin"], "+.4f"),
                "obs": str(r["observations"]),
                "tk": tk,
                "gamma": str(r["gamma_events"]),
                "guaranteed": "yes" if r["guaranteed"] else "no",
                "chapter": "hold" if r["chapter_conditions_hold"] else "fail",
                "expected": r["expected"],
                "result": result_word(o),
            }
        rows.append([cells.get(c[1], "-") for c in cols])
    return rows


_STYLE = {"ok": "green", "FAILED": "bold red", "ERROR": "bold red", "BUG": "bold magenta"}
_STYLE |= {"INVALID": "bold yellow", "STOPPED": "yellow", "no": "yellow", "yes": "green"}


def table(rows: list[list[str]]):
    """The rich renderable of :func:`summary_rows`: a dashed line under the header (ASCII, so
    that logs read the same as terminals), numbers right-aligned, results coloured."""
    from rich import box
    from rich.table import Table
    from rich.text import Text

    dashes = box.Box("    \n    \n -  \n    \n    \n    \n    \n    \n", ascii=True)
    t = Table(
        box=dashes,
        show_edge=False,
        pad_edge=False,
        collapse_padding=True,
        header_style="bold",
        expand=False,
    )
    for k, head in enumerate(rows[0]):
        numeric = head.endswith(("(m)", "(s)")) or head in ("margin", "obs", "pairs", "gamma ev")
        t.add_column(
            head,
            justify="right" if numeric else "left",
            overflow="fold",
            no_wrap=k != 0,
            min_width=len(head) if k else 8,
        )
    for r in rows[1:]:
        t.add_row(*(Text(v, style=_STYLE.get(v, "")) for v in r))
    return t


# -- warnings -------------------------------------------------------------------------------


def warning_lines(warnings: Iterable[Any]) -> list[str]:
    """One short line per warning, with the command that gives its long form.

    The scenario layer has already grouped warnings per condition (a count and the worst
    pairs, :class:`cbca.scenario.ScenarioWarning`), so each is one line here, of at most
    :data:`MAX_LINE` characters before the command; the JSON report's
    ``warning_details`` has every pair.
    """
    out = []
    for w in warnings:
        code = getattr(w, "code", None)
        tail = f" [cbca explain {code}]" if code and code != "pair-note" else ""
        out.append(clip(safe(str(w)), MAX_LINE - len(tail)) + tail)
    return out


# -- why a run failed -------------------------------------------------------------------------


def _num_text(v: float | None, spec: str = ".4g") -> str:
    return "non-finite" if v is None else format(v, spec)


def _speed_line(b: dict, report: dict) -> str:
    agent = short(b["agent"])
    top = (report.get("max_speed") or {}).get(b["agent"])
    m = re.search(r"than (?:the )?(eta_[xy] = [-+0-9.eE]+)", b.get("message", ""))
    bound = m.group(1) if m else None
    if bound is None and top is not None and b.get("excess") is not None:
        bound = f"its bound {top - b['excess']:.4g}"
    text = f"'{agent}' moved faster than {bound or 'its bound'} m/s"
    if top is not None:
        text += f": up to {_num_text(top)} m/s"
        if b.get("excess") is not None:
            text += f" ({_num_text(b['excess'])} m/s over)"
    if b.get("time") is not None:
        text += f", first at t = {_num_text(b['time'])} s"
    return text


def _shown() -> int:
    # here, not at the top: importing cbca.scenario loads the core (numba), which the text
    # of a report read back does not need
    from cbca.scenario.warning import WORST_SHOWN

    return WORST_SHOWN


def _depth(p: dict) -> float:
    """How deep a pair of a report came into Omega (r - min distance); unknown: last."""
    d, r = p["min_distance"], p["r"]
    return r - d if d is not None and r is not None else -float("inf")


def _excess(b: dict) -> float:
    return b["excess"] if b.get("excess") is not None else -float("inf")


def _omega_lines(report: dict) -> list[str]:
    """The pairs that entered Omega, the deepest first: every one, or (more than
    :data:`~cbca.scenario.warning.WORST_SHOWN`) their count and the deepest few."""
    shown = _shown()
    bad = sorted((p for p in report["pairs"] if p.get("entered_omega")), key=_depth, reverse=True)
    out = []
    if len(bad) > shown:
        out.append(
            f"omega: {len(bad)} pairs entered Omega, the deepest {shown} below (every pair: "
            "--report)"
        )
    for p in bad[:shown]:
        d, r = p["min_distance"], p["r"]
        depth = "" if d is None or r is None else f" ({r - d:.4g} m inside)"
        out.append(
            f"omega: {short(p['a'])}-{short(p['b'])} came to {_num_text(d)} m < r = "
            f"{_num_text(r)} m{depth} at t = {_num_text(p['min_distance_time'])} s"
        )
    return out


def _speed_lines(report: dict, prefix: str) -> list[str]:
    """The agents over their speed bounds, the worst first (grouped as :func:`_omega_lines`)."""
    shown = _shown()
    broken = [
        b for b in report.get("broken_assumptions", []) if b["kind"] in ("speed", "lemma_4_1")
    ]
    broken.sort(key=_excess, reverse=True)
    out = []
    if len(broken) > shown:
        out.append(
            f"{prefix}{len(broken)} agents moved faster than their bounds, the worst {shown} "
            "below (every agent: --report)"
        )
    return out + [f"{prefix}{_speed_line(b, report)}" for b in broken[:shown]]


def _other_lines(report: dict) -> list[str]:
    """Broken assumptions other than speeds, per kind: every one, or the count and the
    worst few."""
    shown = _shown()
    kinds: dict[str, list[dict]] = {}
    for b in report.get("broken_assumptions", []):
        if b["kind"] not in ("speed", "lemma_4_1"):
            kinds.setdefault(b["kind"], []).append(b)
    out = []
    for kind, bs in kinds.items():
        if len(bs) > shown:
            bs = sorted(bs, key=_excess, reverse=True)
            out.append(
                f"{len(bs)} agents broke an assumption ({kind}), the worst {shown} below "
                "(every agent: --report)"
            )
        out += [clip(safe(b["message"])) for b in bs[:shown]]
    return out


def failed_checks(report: dict) -> list[str]:
    """Each failed check of a report in words, with its numbers (pair, time, value, limit).

    Pairs in Omega and agents over their speed bounds are listed the worst first; more than
    :data:`~cbca.scenario.warning.WORST_SHOWN` of them are said as a count and the worst
    few (the JSON report has every one). No line is longer than about :data:`MAX_LINE`.
    """
    out = []
    if report["expected"] == "violation" and not report["passed"]:
        out.append(
            "expected a violation, but every pair stayed out of Omega: closest "
            f"{_num_text(report['min_distance'])} m to r = {_num_text(report['r'])} m at t = "
            f"{_num_text(report['min_distance_time'])} s"
        )
        return out
    for c in report["checks"]:
        if c["passed"]:
            continue
        name = c["name"]
        if name == "omega":
            out += _omega_lines(report)
            continue
        if name == "speed_bounds":
            lines = _speed_lines(report, "speed_bounds: ")
            if lines:
                out += lines
                continue
        out.append(clip(f"{name}: {safe(c['detail'])}"))
    return out


_DESIGN = re.compile(
    r"^(?P<agent>.+?): design = optimal, Theorem (?P<thm>[\d.]+) \((?P<eta>[^)]*)\): "
    r"r = (?P<r>\S+) m, theta = (?P<theta>\S+) rad"
)


def design_lines(notes: Iterable[Any]) -> list[str]:
    """The design choices of ``design = "optimal"`` agents, each choice once with its agents."""
    groups: dict[tuple, list[str]] = {}
    other = []
    for n in notes:
        agent = getattr(n, "agent", None)
        if agent is not None:
            key = (n.theorem, f"{n.r:.4g}", f"{n.theta:.4g}")
            groups.setdefault(key, []).append(safe(agent))
            continue
        m = _DESIGN.match(str(n))
        if not m:
            other.append(safe(n))
            continue
        key = (m["thm"], f"{float(m['r']):.4g}", f"{float(m['theta']):.4g}")
        groups.setdefault(key, []).append(safe(m["agent"]))
    out = []
    for (thm, r, theta), agents in groups.items():
        line = f"optimal: Theorem {thm} for {', '.join(agents)} (r = {r} m, theta = {theta} rad)"
        if len(line) > MAX_LINE:  # a crowd: the count and the first few
            first = ", ".join(short(a) for a in agents[: _shown()])
            line = (
                f"optimal: Theorem {thm} for {len(agents)} agents ({first}, ...) (r = {r} m, "
                f"theta = {theta} rad)"
            )
        out.append(line)
    return out + other


def explain_outcome(o) -> list[tuple[str, str]]:
    """What the user must know about one outcome, as (label, text) lines: failed checks,
    broken assumptions, design choices, the conditions of the guarantee that fail."""
    lines: list[tuple[str, str]] = []
    r = o.report
    if o.status != "ran" or r is None:
        if o.message:
            lines.append(("error", safe(o.message)))
        return lines
    covered = False  # speeds already said by a failed speed_bounds check
    if not o.passed:
        lines += [("failed", t) for t in failed_checks(r)]
        covered = r["expected"] != "violation" and any(
            c["name"] == "speed_bounds" and not c["passed"] for c in r["checks"]
        )
    if not covered:
        lines += [("broken", t) for t in _speed_lines(r, "")]
    lines += [("broken", t) for t in _other_lines(r)]
    lines += [("design", t) for t in design_lines(r.get("design_notes", []))]
    lines += crowd_lines(r)
    if not r["guaranteed"]:
        lines += [("warning", t) for t in warning_lines(o.warnings)]
    return lines


def crowd_lines(report: dict) -> list[tuple[str, str]]:
    """Scan-sampling crowds: how many pairs each reason covers, and where the run-time
    certificate first failed (docs/multi-agent.md, section 4)."""
    c = report.get("crowd")
    if not c:
        return []
    words = {
        "crowd bound": "guaranteed by the crowd bound",
        "pair theorem": "guaranteed by their theorem (certificate held)",
        "certificate failed": "not guaranteed (certificate failed)",
    }
    parts = [f"{n} {words.get(k, k)}" for k, n in c["pairs_by_reason"].items()]
    out = [("pairs", safe("; ".join(parts)))]
    f = c.get("first_certificate_failure")
    if f:
        out.append(
            (
                "certif.",
                safe(
                    f"first failed at t = {f['time']:.4g} s: {f['observer']} held samples of "
                    f"{f['peer']} and {f['with']} acting together while that pair could be in W"
                ),
            )
        )
    return out


def needs_explaining(o) -> bool:
    r = o.report
    return (
        o.status != "ran"
        or r is None
        or not o.passed
        or not r["guaranteed"]
        or bool(r.get("design_notes"))
    )


def explanation_text(o, *, quiet: bool = False) -> str:
    """The explanation of one outcome as plain text (the pytest plugin prints this)."""
    head = f"{_name(o)}: {result_word(o)}"
    if o.report is not None and not o.report["guaranteed"]:
        head += ", not guaranteed"
    body = [f"  {label:<8} {text}" for label, text in explain_outcome(o)]
    return "\n".join([head, *body])


def print_explanations(con, outcomes: Sequence[Any], *, quiet: bool = False) -> None:
    """Under the table: each outcome that failed, is not guaranteed or made a design choice."""
    from rich.table import Table
    from rich.text import Text

    for o in outcomes:
        if o.status != "ran" or o.report is None:
            continue  # its error is printed on stderr already
        if quiet and o.passed:
            continue
        if not needs_explaining(o):
            continue
        word = result_word(o)
        head = Text(_name(o) + ": ", style="bold")
        head.append(word, style=_STYLE.get(word, ""))
        if o.report is not None and not o.report["guaranteed"]:
            head.append(", not guaranteed", style="yellow")
        emit(con, head)
        grid = Table.grid(padding=(0, 1))
        grid.add_column(width=1)
        grid.add_column(no_wrap=True)
        grid.add_column(overflow="fold")
        for label, text in explain_outcome(o):
            if quiet and label in ("design", "warning"):
                continue
            grid.add_row("", Text(label, style=_LABEL.get(label, "")), Text(text))
        emit(con, grid)


_LABEL = {"failed": "bold red", "error": "bold red", "broken": "red", "warning": "yellow"}


# -- progress ---------------------------------------------------------------------------------


class Progress:
    """Renders the runner's events on stderr: a "compiling" step, a bar for long runs and a
    count of files. Draws nothing unless stderr is a terminal and not ``quiet``."""

    COMPILING = "compiling the numba core (first run only, ~15-30 s)"

    def __init__(self, *, enabled: bool, total: int):
        self.enabled = enabled
        self.total = total
        self.done = 0
        self._progress = None
        self._task = None
        self._status = None

    def __enter__(self) -> Progress:
        if self.enabled:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._progress = Progress(
                TextColumn("{task.description}"),
                BarColumn(bar_width=30),
                TextColumn("{task.percentage:>3.0f}%"),
                TimeElapsedColumn(),
                console=console(stderr=True),
                transient=True,
            )
            self._progress.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
            self._progress = None

    def _describe(self, text: str, fraction: float | None = None, *, pulse=False) -> None:
        if self._progress is None:
            return
        if self._task is None:
            self._task = self._progress.add_task(text, total=None if pulse else 1.0)
        self._progress.update(
            self._task,
            description=text,
            total=None if pulse else 1.0,  # no total: the bar pulses (a step of unknown length)
            completed=fraction if fraction is not None else 0.0,
        )

    def compiling(self) -> None:
        self._describe(self.COMPILING, pulse=True)
        if self._progress is not None:
            self._progress.refresh()  # shown before the compilation blocks this thread

    def event(self, kind: Any = None, *args: Any, **info: Any) -> None:
        """An ``on_event`` callback: ``kind`` is a word ("compiling", "start", "progress",
        "done") or an object with a ``kind`` attribute; details by keyword or attribute."""
        fields = ("name", "file", "fraction", "outcome", "index", "total")
        if not isinstance(kind, str):
            obj = kind
            kind = getattr(obj, "kind", None) or getattr(obj, "type", None) or ""
            info = {**{k: getattr(obj, k) for k in fields if hasattr(obj, k)}, **info}
        if args and isinstance(args[0], dict):  # on_event("progress", {"fraction": ...})
            info = {**args[0], **info}
            args = args[1:]
        if info.get("total"):
            self.total = int(info["total"])
        name = info.get("name") or Path(str(info.get("file", ""))).stem
        count = f"[{self.done + 1}/{self.total}] " if self.total > 1 else ""
        if kind == "compiling":
            self.compiling()
        elif kind == "start":
            self._describe(f"{count}{safe(name)[:50]}", 0.0)
        elif kind == "progress":
            frac = info.get("fraction", args[0] if args else None)
            self._describe(f"{count}{safe(name)[:50]}", frac)
        elif kind == "done":
            self.done += 1
            self._describe(f"[{self.done}/{self.total}] done", self.done / max(self.total, 1))

    def file_done(self, k: int, n: int, outcome: Any) -> None:
        """The older per-file callback ``progress(k, n, outcome)``."""
        self.done = k
        self._describe(f"[{k}/{n}] {_name(outcome)[:50]}", k / max(n, 1))


# -- cbca explain -----------------------------------------------------------------------------


def known_conditions() -> list[str]:
    from cbca.scenario import CODES

    return sorted(CODES)


def explain_condition(code: str) -> str | None:
    """The long form of a condition (``chapter-sampling-gap``; ``chapter_sampling_gap`` is
    read the same), from :func:`cbca.scenario.explain`, wrapped to the terminal; None if
    unknown."""
    import textwrap

    from cbca.scenario import CODES, explain

    name = code.strip().lower().replace("_", "-")
    if name not in CODES:
        return None
    head, _, body = explain(name).partition("\n\n")
    paras = [
        textwrap.fill(b, WIDTH, initial_indent="  ", subsequent_indent="  ")
        for b in body.split("\n\n")
        if b
    ]
    return "\n\n".join([head, *paras])
