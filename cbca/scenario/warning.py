"""Structured warnings of a scenario: what does not hold, in words and units, grouped.

A :class:`ScenarioWarning` is one condition of the guarantee that fails (or one fact that
makes the run not guaranteed), for one agent, one pair or many of them at once: agents that
fail the same condition are grouped into one warning with a count and the worst few, and the
full list of pairs stays on the object (:attr:`ScenarioWarning.pairs`) for reports.

Every warning has a stable ``code`` (``"chapter-sampling-gap"``); :func:`explain` gives its
long form and :data:`CODES` lists them all. The short line, ``str(w)``, names no internal
identifier.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cbca.errors import CbcaError

__all__ = ["CODES", "TITLES", "ScenarioWarning", "UnknownCodeError", "explain", "make_warning"]

#: How many pairs or agents a grouped warning names in its short line (and the run's
#: reports name of the pairs in Omega and the agents over their bounds, :mod:`cbca.output`).
WORST_SHOWN = 3

#: The longest agent name a short line holds whole (longer ones end in "...").
MAX_NAME = 24


def _short(name: str) -> str:
    return name if len(name) <= MAX_NAME else name[: MAX_NAME - 3] + "..."


@dataclass(frozen=True)
class _Entry:
    title: str  # short, in words
    unit: str  # of value and limit
    short: str  # the short line's body: {value}, {limit}, {unit}, {other}, {observer}
    explain: str  # the long form
    per: str = "pair"  # "pair", "agent" or "scenario": what is counted


_C3 = (
    "cbca's condition C3 (docs/corrected-sampling.md): a sample that finds the other agent "
    "beyond R gives no observation, and ua = 0 until the next sample, so that step must end "
    "before the pair can reach the Conflict Region W."
)

_CATALOGUE: dict[str, _Entry] = {
    "eta-order": _Entry(
        "speed bound not above the other's",
        "m/s",
        "its speed bound {value} m/s is not above the {limit} m/s it assumes for the other "
        "(Theorem 4.2)",
        "Theorem 4.2 needs eta_x > eta_y: the avoiding agent must be faster than the speed it "
        "assumes for the other agent. Raise eta_x (or lower mu/kappa's ratio) or lower eta_y.",
    ),
    "eta-x-positive": _Entry(
        "speed bound not positive",
        "m/s",
        "its speed bound {value} m/s is not > 0 (Theorem 4.3)",
        "Theorem 4.3 needs both cooperative agents' speed bounds eta_x, eta_y > 0.",
    ),
    "eta-y-positive": _Entry(
        "the other's speed bound not positive",
        "m/s",
        "the other's speed bound {value} m/s is not > 0 (Theorem 4.3)",
        "Theorem 4.3 needs both cooperative agents' speed bounds eta_x, eta_y > 0.",
    ),
    "rho-positive": _Entry(
        "sampling ratio not positive",
        "",
        "the sampling ratio rho = {value} is not in (0, 1)",
        "Theorems 4.2 and 4.3 need the sampling ratio rho of (4.9) in (0, 1).",
    ),
    "rho-below-one": _Entry(
        "sampling ratio not below 1",
        "",
        "the sampling ratio rho = {value} is not in (0, 1)",
        "Theorems 4.2 and 4.3 need the sampling ratio rho of (4.9) in (0, 1).",
    ),
    "r-lower-bound": _Entry(
        "avoidance radius too small for the sampling step",
        "m",
        "the avoidance radius {value} m is below the {limit} m the smallest sampling step needs",
        "Theorems 4.2 and 4.3 need r >= T0 (eta_x + eta_y)/rho: within one smallest sampling "
        "step T0 the pair may close by T0 (eta_x + eta_y), which must fit in rho r. Lower T0, "
        "raise r (or rho), or lower the speeds.",
    ),
    "theta-positive": _Entry(
        "design angle not positive",
        "rad",
        "the design angle {value} rad is not > 0",
        "Theorems 4.2 and 4.3 need theta in (0, acos(rho)].",
    ),
    "theta-upper-bound": _Entry(
        "design angle too large",
        "rad",
        "the design angle {value} rad is above acos(rho) = {limit} rad",
        "Theorems 4.2 and 4.3 need theta <= acos(rho), so that the avoidance turns the agent "
        "away from a stale observation. Lower theta or rho.",
    ),
    "r-bar-upper-bound": _Entry(
        "conflict region too large for the detection radius",
        "m",
        "the conflict radius {value} m is not below the {limit} m that (4.17) allows",
        "(4.17): r_bar = (theta + 1) r < R (1 - rho eta_y/(eta_x + eta_y)), so that the "
        "avoidance function (4.6) is defined wherever it acts. Lower r or theta, or raise R.",
    ),
    "r-bar-upper-bound-y": _Entry(
        "conflict region too large for the other agent's detection radius",
        "m",
        "the conflict radius {value} m is not below the {limit} m that (4.17) allows the "
        "other agent",
        "(4.17) with the roles swapped, r_bar < R (1 - rho eta_x/(eta_x + eta_y)), which the "
        "other cooperative agent needs for its own h < R (docs/chapter-notes.md).",
    ),
    "f-bound": _Entry(
        "avoidance too weak for the other's speed",
        "m/s",
        "the avoidance can hold off {value} m/s, less than the {limit} m/s assumed for the "
        "other (4.18)",
        "(4.18): f(mu, eta_x, eta_y, rho, r, theta) >= eta_y: the speed at which the strategy "
        "can move away inside W must beat the other's speed. Raise mu, r or theta, or lower "
        "eta_y.",
    ),
    "f-x-nonnegative": _Entry(
        "avoidance too weak (cooperative)",
        "m/s",
        "the avoidance term f = {value} m/s is negative (4.21)",
        "(4.21): f(mu, eta_x, eta_y, rho, r, theta) >= 0 for the first cooperative agent.",
    ),
    "f-y-nonnegative": _Entry(
        "the other's avoidance too weak (cooperative)",
        "m/s",
        "the other's avoidance term f = {value} m/s is negative (4.22)",
        "(4.22): f(mu_y, eta_y, eta_x, rho, r, theta) >= 0 for the second cooperative agent.",
    ),
    "initial-outside-w": _Entry(
        "start inside the conflict region",
        "m",
        "they start {value} m apart, within the {limit} m conflict radius",
        "Theorems 4.2 and 4.3 need the pair to start outside W and Omega: ||x(0) - y(0)|| > "
        "r_bar. Move the agents apart.",
    ),
    "initial-speed": _Entry(
        "starts faster than its speed bound",
        "m/s",
        "it starts at {value} m/s, faster than its speed bound {limit} m/s",
        "Lemma 4.1 and Theorems 4.2/4.3 need ||xdot(0)|| <= eta_x (and, for Theorem 4.3, "
        "||ydot(0)|| <= eta_y of the other). Lower the initial velocity.",
        per="agent",
    ),
    "mu-g-positive": _Entry(
        "tracking saturation not positive",
        "m/s^2",
        "the tracking saturation {value} m/s^2 is not > 0 (4.4)",
        "(4.4) needs mu_g in (0, mu].",
        per="agent",
    ),
    "mu-g-le-mu": _Entry(
        "tracking saturation above the control bound",
        "m/s^2",
        "the tracking saturation {value} m/s^2 is above its control bound {limit} m/s^2 (4.4)",
        "(4.4) needs mu_g in (0, mu], so that ||ud|| <= mu as Lemma 4.1 needs.",
        per="agent",
    ),
    "desired-trajectory-bound": _Entry(
        "desired trajectory too demanding",
        "m/s^2",
        "its desired trajectory needs up to {value} m/s^2, more than the {limit} m/s^2 left "
        "by the tracking saturation (4.5)",
        "(4.5): sup ||xdd_d + kappa xd_d|| <= mu - mu_g, so that ||ud|| <= mu. Slow the "
        "desired trajectory, lower mu_g or raise mu.",
        per="agent",
    ),
    "chapter-sampling-gap": _Entry(
        "observations held too long for the proof",
        "s",
        "the chapter's sampling (4.9) may hold an observation {value} s; inside W the proof "
        "allows {limit} s",
        "cbca's reading of Lemma 4.2 (docs/corrected-sampling.md): the proof needs every "
        "sample held while the pair is inside W to be at most rho r_bar/(eta_x + eta_y) old, "
        "but (4.9) may hold one taken outside W for up to rho R/(eta_x + eta_y). No choice of "
        "parameters closes the gap, so a run with (4.9) is never called guaranteed; use "
        'sampling = "corrected".',
    ),
    "fixed-period": _Entry(
        "fixed sampling period too long",
        "s",
        "the fixed sampling period {value} s is longer than the {limit} s the proof allows "
        "inside W",
        "cbca's condition for the fixed law (docs/corrected-sampling.md): T <= rho r_bar/"
        "(eta_x + eta_y), the staleness Lemma 4.2 tolerates inside W. Shorten the period.",
    ),
    "staleness-angle": _Entry(
        "stale observations may turn the avoidance too far",
        "m^2/s",
        "eta_y r_bar = {value} m^2/s exceeds (eta_x + eta_y) r = {limit} m^2/s",
        "cbca's condition C1 (docs/corrected-sampling.md): eta_y r_bar <= (eta_x + eta_y) r, "
        "so that the angle between the true and the observed relative position stays within "
        "asin(rho), as the proof assumes. Lower theta or eta_y, or raise eta_x.",
    ),
    "staleness-angle-y": _Entry(
        "stale observations may turn the other's avoidance too far",
        "m^2/s",
        "eta_x r_bar = {value} m^2/s exceeds (eta_x + eta_y) r = {limit} m^2/s",
        "cbca's condition C1 for the second cooperative agent: eta_x r_bar <= (eta_x + eta_y) "
        "r (docs/corrected-sampling.md).",
    ),
    "unobserved-hold": _Entry(
        "an agent beyond R may reach W before the next observation",
        "",
        "an agent beyond R may reach W before the next observation ({value} {unit} > "
        "{limit} {unit})",
        _C3 + " For the fixed law: T <= (R - r_bar)/(eta_x + eta_y); for the corrected law: "
        "(1 + rho) r_bar <= R. Raise R, or lower r, theta or the period.",
    ),
    "unobserved-hold-t0": _Entry(
        "smallest sampling step too long for an agent beyond R",
        "m",
        "an agent beyond R may close {value} m in one smallest step, more than the {limit} m "
        "from R to W",
        _C3 + " For the corrected law's floor: T0 (eta_x + eta_y) <= R - r_bar. Lower T0 or "
        "raise R.",
    ),
    "first-sample-in-time": _Entry(
        "first observation too late",
        "m",
        "they start {value} m apart; the first observation comes in time only from {limit} m",
        "cbca's condition C2 (docs/corrected-sampling.md): ||x(0) - y(0)|| >= r_bar + "
        "(eta_x + eta_y) t_first, so that the pair cannot reach W before the observer's first "
        "sample. Move the agents apart or sample earlier.",
    ),
    "faster-than-assumed": _Entry(
        "another agent may be faster than assumed",
        "m/s",
        "{other} may move at {value} m/s, faster than the {limit} m/s assumed by {observer}",
        "The theorems assume that the other agent never moves faster than eta_y. An agent "
        "whose declared speed bound is above the eta_y of a strategy agent breaks that "
        "assumption; raise eta_y or slow the other agent.",
    ),
    "cooperative-speeds": _Entry(
        "cooperative agents assume too little of each other",
        "m/s",
        "the cooperative agents assume {value} m/s of each other, below the other's speed "
        "bound {limit} m/s",
        "Theorem 4.3 takes each cooperative agent's eta_y to be the other's eta_x; here one "
        "assumes less than the other may do.",
    ),
    "more-than-two-agents": _Entry(
        "more than two agents",
        "",
        "{value} agents: the theorems cover pairs; with more, the avoidance is a scaled sum "
        "the chapter does not analyse",
        "Theorems 4.2 and 4.3 are about two agents. With more, ua is a scaled sum over the "
        "observed agents, which the chapter does not analyse: the run is not guaranteed, "
        "though each pair's conditions are still checked and reported.",
        per="scenario",
    ),
    "crowd-certificate": _Entry(
        "crowd guarantees decided during the run",
        "",
        "{value} agents: each pair is covered by the crowd bound or, during the run, by its "
        "theorem's certificate",
        "With scan sampling a crowd's pairs are covered two ways (docs/multi-agent.md, section "
        "4). The crowd bound (two agents that both combine by guard, with the same kappa and "
        "r_bar - r >= (eta_x + eta_y)/kappa, plus the pair's sampling and initial conditions) "
        "is checked before the run. Otherwise the pair's Theorem 4.2 or 4.3 covers it only "
        "while neither agent's law mixes in another neighbour when the pair may be in W; the "
        "core checks that at every step and the summary gives, per pair, the reason or the "
        "first instant and agents where it stopped holding.",
        per="scenario",
    ),
    "no-strategy-agent": _Entry(
        "no agent runs the strategy",
        "",
        "no agent runs the strategy: nothing is guaranteed",
        "Only agents with behaviour vehicle or cooperative run the chapter's strategy; with "
        "none, there is nothing to guarantee.",
        per="scenario",
    ),
    "scan-horizon": _Entry(
        "(4.5) checked over part of the run only",
        "s",
        "(4.5) is checked over the first {value} s of the desired trajectories only",
        "The supremum of (4.5) is found by scanning each desired trajectory over one period "
        "or up to its end, at most 3600 s; a slower periodic or longer waypoint path is "
        "checked over that stretch only.",
        per="scenario",
    ),
    "many-observations": _Entry(
        "sampling far more often than the step",
        "s",
        "sampling every {value} s, far below the step dt = {limit} s: about {other} observations",
        "A fixed sampling period below the integration step dt still observes at most once "
        "per step, so the run behaves as continuous sampling while the report counts the "
        'observations it asked for. Use a period >= dt or sampling = "continuous".',
        per="agent",
    ),
    "pair-note": _Entry(
        "the pair is not covered",
        "",
        "{other}",
        "A reason, given by the guarantee's checks, why a pair is not covered by Theorem 4.2 "
        "or 4.3.",
    ),
}

#: Every warning code, in the order warnings are listed.
CODES: tuple[str, ...] = tuple(_CATALOGUE)

#: The short title of each code.
TITLES: dict[str, str] = {c: e.title for c, e in _CATALOGUE.items()}


class UnknownCodeError(CbcaError, LookupError):
    """:func:`explain` was given a code that is not in :data:`CODES`."""


def _code(code: str) -> str:
    c = code.strip().lower().replace("_", "-")
    if c not in _CATALOGUE:
        close = difflib.get_close_matches(c, CODES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise UnknownCodeError(f"unknown warning code {code!r}{hint} (codes: {', '.join(CODES)})")
    return c


def explain(code: str) -> str:
    """The long form of a warning code: what it checks, where it comes from, what to change.

    Parameters
    ----------
    code : str
        A code of :data:`CODES`; the condition names of :mod:`cbca.design`
        (``chapter_sampling_gap``) are accepted too.

    Returns
    -------
    str
        A title line and a paragraph.

    Raises
    ------
    UnknownCodeError
        For an unknown code (the message suggests the closest one).
    """
    c = _code(code)
    e = _CATALOGUE[c]
    return f"{c}: {e.title}\n\n{e.explain}"


def _num(v: Any) -> str:
    if isinstance(v, float) and math.isfinite(v):
        return f"{v:.3g}"
    return str(v)


class ScenarioWarning(str):
    """One warning of a scenario: a ``str`` (its short line) with structured fields.

    Being a ``str``, a warning prints, compares and serialises as its short line, so code
    written for plain-string warnings keeps working; :meth:`to_dict` gives every field.

    Attributes
    ----------
    code : str
        Stable identifier, one of :data:`CODES`.
    title : str
        Short, in words.
    agents : tuple of str
        The agents concerned: the pair, the agent, or every agent of a grouped warning
        (in the order they appear in the scenario).
    value, limit : float or None
        The worst case's sides of the failing inequality (``value`` is the count of agents
        for ``more-than-two-agents``).
    unit : str
        The unit of ``value`` and ``limit``.
    message : str
        The short line, ``str(w)``.
    explain : str
        The long form, with this warning's numbers.
    count : int
        How many pairs (or agents) fail; 1 for a single one.
    """

    code: str
    title: str
    agents: tuple[str, ...]
    value: float | None
    limit: float | None
    unit: str
    message: str
    explain: str
    count: int

    def __new__(cls, message: str, **fields: Any) -> ScenarioWarning:
        self = super().__new__(cls, message)
        self.message = str(message)
        self.code = fields.get("code", "pair-note")
        self.title = fields.get("title", "")
        self.agents = tuple(fields.get("agents", ()))
        self.value = fields.get("value")
        self.limit = fields.get("limit")
        self.unit = fields.get("unit", "")
        self.explain = fields.get("explain", "")
        self.count = int(fields.get("count", 1))
        self._pairs = fields.get("pair_index")  # (P, 2) indices into _names, worst first
        self._names = tuple(fields.get("names", ()))
        return self

    def __reduce__(self):
        return (_rebuild, (self.message, self.__dict__))

    def __repr__(self) -> str:
        return f"ScenarioWarning({self.code!r}, {self.message!r})"

    def __str__(self) -> str:
        return self.message

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        """Every pair concerned, as names, worst first (empty for per-agent warnings)."""
        if self._pairs is None:
            return ()
        n = self._names
        return tuple((n[a], n[b]) for a, b in self._pairs.tolist())

    def to_dict(self, full: bool = True) -> dict[str, Any]:
        """The warning as a JSON-friendly dict (``pairs`` only with ``full``)."""
        out = {
            "code": self.code,
            "title": self.title,
            "message": self.message,
            "agents": list(self.agents),
            "value": _finite(self.value),
            "limit": _finite(self.limit),
            "unit": self.unit,
            "count": self.count,
        }
        if full:
            out["pairs"] = [list(p) for p in self.pairs]
        return out


def _rebuild(message: str, state: dict) -> ScenarioWarning:
    w = ScenarioWarning(message)
    w.__dict__.update(state)
    return w


def _finite(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def make_warning(
    code: str,
    *,
    names: tuple[str, ...] = (),
    pair_index: np.ndarray | None = None,
    agent_index: list[int] | None = None,
    value: Any = None,
    limit: Any = None,
    unit: str | None = None,
    other: str = "",
    observer: str = "",
    detail: str = "",
) -> ScenarioWarning:
    """Build a warning of ``code`` for some pairs or agents, worst first.

    Parameters
    ----------
    code : str
        One of :data:`CODES`.
    names : tuple of str
        The scenario's agent names (indices below refer to them).
    pair_index : (P, 2) int array, optional
        The pairs concerned, worst first.
    agent_index : list of int, optional
        The agents concerned (per-agent codes), worst first.
    value, limit : float, optional
        The worst case's sides of the inequality.
    unit : str, optional
        Overrides the code's unit.
    other, observer : str
        Fill the code's short line (``faster-than-assumed``, ``pair-note``).
    detail : str
        Extra text for the long form (the equation as checked).

    Returns
    -------
    ScenarioWarning
    """
    e = _CATALOGUE[code]
    unit = e.unit if unit is None else unit
    body = e.short.format(
        value=_num(value), limit=_num(limit), unit=unit, other=other, observer=observer
    )
    if pair_index is not None and len(pair_index):
        shown = [
            f"{_short(names[a])}/{_short(names[b])}" for a, b in pair_index[:WORST_SHOWN].tolist()
        ]
        count = len(pair_index)
        seen = dict.fromkeys(int(i) for i in pair_index.ravel().tolist())
        agents = tuple(names[i] for i in sorted(seen))
        unit_word = "pairs"
    elif agent_index:
        shown = [_short(names[i]) for i in agent_index[:WORST_SHOWN]]
        count = len(agent_index)
        agents = tuple(names[i] for i in agent_index)
        unit_word = "agents"
    else:
        shown, count, agents, unit_word = [], 1, tuple(names), ""
    if count == 1 and shown:
        who = f"{shown[0]}: "
    elif shown:
        worst = "worst " if value is not None else ""
        more = ", ..." if count > len(shown) else ""
        who = f"{count} {unit_word} ({worst}{', '.join(shown)}{more}): "
    else:
        who = ""
    message = who + body
    where = ", ".join(shown) + (f" and {count - len(shown)} more" if count > len(shown) else "")
    long = explain(code)
    if where:
        long += f"\n\nConcerns: {where}."
    if (
        value is not None
        and limit is not None
        and code not in ("more-than-two-agents", "crowd-certificate")
    ):
        long += f"\nWorst case: value {value!r} {unit}, limit {limit!r} {unit}."
    if detail:
        long += f"\nChecked: {detail}"
    return ScenarioWarning(
        message,
        code=code,
        title=e.title,
        agents=agents,
        value=value,
        limit=limit,
        unit=unit,
        explain=long,
        count=count,
        pair_index=pair_index if pair_index is not None and len(pair_index) else None,
        names=names,
    )
