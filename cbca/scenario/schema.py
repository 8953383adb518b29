"""The scenario file format as data: one table of key specifications.

Every key of a scenario file is a :class:`Key` (type, unit, default, whether it is required,
its meaning, the chapter's symbol and its constraints) inside a :class:`Table`. The loader
(:mod:`cbca.scenario.load`) validates a parsed file against these tables with
:meth:`Key.check` and :func:`check_table`, and :func:`cbca.scenario.template.schema_markdown`
documents the format from the same tables, so that the documentation cannot drift from the
validation. Rules that relate several keys (`dt <= T0`, `r < R`, `h < R` ...) are
implemented in :mod:`cbca.scenario.load` and listed, for the documentation, in :data:`RULES`
and :data:`WARNINGS`.

Key paths use `a.b[0].c` with 0-based indices, in error messages and in
:func:`cbca.scenario.write.get_key`; documentation writes `agents[].strategy.mu`.
"""

from __future__ import annotations

import difflib
import json
import math
import re
from dataclasses import dataclass
from typing import Any

__all__ = [
    "AGENT",
    "CHECKS",
    "DEADLOCK",
    "DESIRED",
    "KINDS",
    "NO_DEFAULT",
    "ROOT",
    "RULES",
    "SCHEMA_VERSIONS",
    "STRATEGY",
    "TABLES",
    "WARNINGS",
    "Key",
    "Table",
    "Variant",
    "check_table",
    "join",
    "quote_key",
    "show",
    "suggest",
]

#: Schema versions this cbca reads.
SCHEMA_VERSIONS = (1,)

#: The value kinds a :class:`Key` may have.
KINDS = (
    "int",  # a TOML integer
    "float",  # a TOML integer or float, finite; stored as float
    "bool",
    "str",  # a non-empty string
    "choice",  # one of `choices`
    "vector",  # a list of `dim` finite numbers
    "vectors",  # a list of at least two vectors
    "table",  # a sub-table, specified by `table`
    "tables",  # an array of tables, each specified by `table`
    "params",  # a table checked by the agent's behaviour (its Param list)
)


class _NoDefault:
    """Marker of a key without a default value."""

    def __repr__(self) -> str:
        return "NO_DEFAULT"


#: The default of keys that have none (absent means absent).
NO_DEFAULT: Any = _NoDefault()


def show(value: Any) -> str:
    """A value as error messages show it: `str 'fast'`, `float nan`.

    Parameters
    ----------
    value : Any
        The offending value.

    Returns
    -------
    str
        Its type name and a short repr (cut at 60 characters).
    """
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def _num(v: float) -> str:
    """A number as messages show it: `1.2`, `-1`, `1e+300`."""
    return repr(v)


def suggest(word: str, allowed: list[str] | tuple[str, ...]) -> str:
    """A `"; did you mean 'x'?"` suffix naming the allowed word closest to `word`.

    Parameters
    ----------
    word : str
        The unknown word.
    allowed : sequence of str
        The words that would have been accepted.

    Returns
    -------
    str
        The suffix, or `""` when nothing is close (difflib ratio below 0.6).
    """
    for a in allowed:
        if a.lower() == word.lower():
            return f"; did you mean {a!r}?"
    close = difflib.get_close_matches(word, list(allowed), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


@dataclass(frozen=True)
class Key:
    """One key of a scenario table.

    Attributes
    ----------
    name : str
        The key as written in the file.
    kind : str
        One of :data:`KINDS`.
    doc : str
        What it means (one sentence; the documentation and the template comments use it).
    unit : str
        SI unit, `""` for none.
    symbol : str
        The chapter's symbol in ASCII (`"mu"`, `"eta_x"`), `""` for none.
    default : Any
        The value taken when the key is absent; :data:`NO_DEFAULT` for none.
    required : bool
        Whether the key must always be given. Keys required only in some cases
        (`period` with `sampling = "fixed"`) are not `required`; their `when` says so
        and the loader enforces it.
    gt, ge, lt, le : float or None
        Bounds on numbers: `> gt`, `>= ge`, `< lt`, `<= le`.
    choices : tuple
        The allowed values of a `"choice"` (strings) or an `"int"` (numbers).
    table : Table or None
        The specification of a `"table"` or of each element of `"tables"`.
    when : str
        When the key is required, allowed or used, if that depends on other keys.
    min_items : int
        Smallest length of a `"tables"` or `"vectors"` array.
    """

    name: str
    kind: str
    doc: str
    unit: str = ""
    symbol: str = ""
    default: Any = NO_DEFAULT
    required: bool = False
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple = ()
    table: Table | None = None
    when: str = ""
    min_items: int = 0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown kind {self.kind!r} of key {self.name!r}")

    @property
    def has_default(self) -> bool:
        """Whether the key has a default value."""
        return self.default is not NO_DEFAULT

    def bounds_text(self) -> str:
        """The numeric bounds as text: `"> 0"`, `"in (0, 1)"`, `"2 or 3"`; or `""`."""
        if self.choices and self.kind == "int":
            c = [str(v) for v in self.choices]
            return " or ".join(c) if len(c) <= 2 else "one of " + ", ".join(c)
        low = (self.gt, "(") if self.gt is not None else (self.ge, "[")
        high = (self.lt, ")") if self.lt is not None else (self.le, "]")
        if low[0] is not None and high[0] is not None:
            return f"in {low[1]}{low[0]:g}, {high[0]:g}{high[1]}"
        if low[0] is not None:
            return f"{'>' if low[1] == '(' else '>='} {low[0]:g}"
        if high[0] is not None:
            return f"{'<' if high[1] == ')' else '<='} {high[0]:g}"
        return ""

    def type_text(self) -> str:
        """The kind as the documentation shows it."""
        return {
            "int": "integer",
            "float": "number",
            "bool": "boolean",
            "str": "string",
            "choice": " | ".join(f'"{c}"' for c in self.choices),
            "vector": "vector (dim numbers)",
            "vectors": f"list of vectors (at least {self.min_items})",
            "table": "table",
            "tables": "array of tables",
            "params": "table",
        }[self.kind]

    def _number(self, value: Any, integer: bool) -> tuple[Any, str]:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return None, f"must be {'an integer' if integer else 'a number'}, got {show(value)}"
        if integer and not isinstance(value, int):
            return None, f"must be an integer, got {show(value)}"
        if not math.isfinite(value):
            return None, f"must be finite, got {_num(value)}"
        ok = (
            (self.gt is None or value > self.gt)
            and (self.ge is None or value >= self.ge)
            and (self.lt is None or value < self.lt)
            and (self.le is None or value <= self.le)
            and (not self.choices or value in self.choices)
        )
        if not ok:
            return None, f"must be {self.bounds_text()}, got {_num(value)}"
        return (int(value) if integer else float(value)), ""

    def _vector(self, value: Any, dim: int | None, path: str, errors: list) -> Any:
        if not isinstance(value, list):
            errors.append((path, f"must be a list of numbers, got {show(value)}"))
            return None
        if dim is not None and len(value) != dim:
            hint = (
                f"; set dim = {len(value)} for a {len(value)}D scenario"
                if len(value) in (2, 3)
                else ""
            )
            errors.append((path, f"must have {dim} numbers (dim = {dim}), got {len(value)}{hint}"))
            return None
        out = []
        for j, v in enumerate(value):
            x, msg = Key(self.name, "float", "")._number(v, False)
            if msg:
                errors.append((f"{path}[{j}]", msg))
                return None
            out.append(x)
        return tuple(out)

    def check(self, value: Any, path: str, dim: int | None, errors: list) -> Any:
        """Check and convert one value; append `(path, message)` pairs to `errors`.

        Parameters
        ----------
        value : Any
            The value parsed from TOML.
        path : str
            Its key path, e.g. `"agents[0].strategy.rho"`.
        dim : int or None
            The scenario's dimension (length of vectors); `None` when unknown.
        errors : list of (str, str)
            Where errors are appended.

        Returns
        -------
        Any
            The converted value (floats for numbers, tuples for vectors, dicts for tables),
            or `None` when it is invalid.
        """
        k = self.kind
        if k in ("int", "float"):
            x, msg = self._number(value, k == "int")
        elif k == "bool":
            x, msg = (value, "") if isinstance(value, bool) else (None, "")
            if not isinstance(value, bool):
                msg = f"must be true or false, got {show(value)}"
        elif k == "str":
            if not isinstance(value, str):
                x, msg = None, f"must be a string, got {show(value)}"
            elif not value.strip():
                x, msg = None, "must not be empty"
            else:
                x, msg = value, ""
        elif k == "choice":
            if not isinstance(value, str):
                x, msg = None, f"must be a string, got {show(value)}"
            elif value not in self.choices:
                x = None
                msg = (
                    f"must be one of {', '.join(self.choices)}; got {value!r}"
                    f"{suggest(value, self.choices)}"
                )
            else:
                x, msg = value, ""
        elif k == "vector":
            return self._vector(value, dim, path, errors)
        elif k == "vectors":
            if not isinstance(value, list) or len(value) < self.min_items:
                errors.append(
                    (
                        path,
                        f"must be a list of at least {self.min_items} vectors, got {show(value)}",
                    )
                )
                return None
            out = [self._vector(v, dim, f"{path}[{j}]", errors) for j, v in enumerate(value)]
            return None if any(v is None for v in out) else tuple(out)
        elif k in ("table", "params"):
            if not isinstance(value, dict):
                errors.append((path, f"must be a table, got {show(value)}"))
                return None
            if k == "params":
                return value
            assert self.table is not None
            return check_table(self.table, value, path, dim, errors)
        else:  # tables
            if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                errors.append((path, f"must be an array of tables ([[{path}]]), got {show(value)}"))
                return None
            if len(value) < self.min_items:
                errors.append(
                    (path, f"must have at least {self.min_items} entries, got {len(value)}")
                )
                return None
            assert self.table is not None
            return [
                check_table(self.table, v, f"{path}[{j}]", dim, errors) for j, v in enumerate(value)
            ]
        if msg:
            errors.append((path, msg))
            return None
        return x


@dataclass(frozen=True)
class Variant:
    """The keys a table takes for one value of its discriminator (`desired.type`)."""

    value: str
    doc: str
    keys: tuple[Key, ...]


@dataclass(frozen=True)
class Table:
    """A table of a scenario file.

    Attributes
    ----------
    path : str
        Its path in the documentation (`"agents[].strategy"`; `""` for the top level).
    doc : str
        What it is for.
    keys : tuple of Key
        The keys every instance of the table takes.
    discriminator : str
        The name of the key (among `keys`, a `"choice"`) that selects a :class:`Variant`.
    variants : tuple of Variant
        The keys added for each value of the discriminator.
    """

    path: str
    doc: str
    keys: tuple[Key, ...]
    discriminator: str = ""
    variants: tuple[Variant, ...] = ()

    def key(self, name: str) -> Key:
        """The key spec called `name` (in `keys` or any variant)."""
        for k in self.all_keys():
            if k.name == name:
                return k
        raise KeyError(name)

    def all_keys(self) -> list[Key]:
        """`keys` and then the keys of every variant (each name once)."""
        out = list(self.keys)
        seen = {k.name for k in out}
        for v in self.variants:
            for k in v.keys:
                if k.name not in seen:
                    out.append(k)
                    seen.add(k.name)
        return out

    def variant(self, value: str) -> Variant | None:
        """The variant for a discriminator value, or None."""
        for v in self.variants:
            if v.value == value:
                return v
        return None


_BARE = re.compile(r"[A-Za-z0-9_-]+")


def quote_key(name: str) -> str:
    """A key as a key path writes it: bare (`rho`) or quoted (`"two words"`).

    Parameters
    ----------
    name : str
        The key.

    Returns
    -------
    str
        `name` when it is a bare TOML key, else a double-quoted JSON string.
    """
    return name if _BARE.fullmatch(name) else json.dumps(name)


def join(path: str, name: str) -> str:
    """The key path of key `name` inside the table at `path`.

    Parameters
    ----------
    path : str
        The table's key path, `""` for the top level.
    name : str
        The key.

    Returns
    -------
    str
        `path.name` (`name` quoted when it is not a bare key).
    """
    q = quote_key(name)
    return f"{path}.{q}" if path else q


def check_table(
    table: Table, value: dict, path: str, dim: int | None, errors: list
) -> dict[str, Any]:
    """Check one table: unknown keys, required keys, and every value by its :class:`Key`.

    Parameters
    ----------
    table : Table
        Its specification.
    value : dict
        The parsed table.
    path : str
        Its key path (`""` for the top level, `"agents[0].strategy"`).
    dim : int or None
        The scenario's dimension, for vectors.
    errors : list of (str, str)
        Where `(key path, message)` pairs are appended.

    Returns
    -------
    dict
        The valid keys, converted, with defaults filled in. Invalid and missing keys are
        absent, so later checks that need them can be skipped.
    """
    keys = list(table.keys)
    variant = None
    if table.discriminator:
        d = value.get(table.discriminator, table.key(table.discriminator).default)
        variant = table.variant(d) if isinstance(d, str) else None
        if variant is not None:
            keys += list(variant.keys)
    by_name = {k.name: k for k in keys}
    out: dict[str, Any] = {}
    for name in value:
        if name in by_name:
            continue
        allowed = list(by_name)
        where = ""
        if variant is not None:
            where = f" of {table.discriminator} = {variant.value!r}"
        elif table.discriminator and name in {k.name for k in table.all_keys()}:
            continue  # belongs to some variant; the discriminator's own error says why
        errors.append(
            (
                join(path, name),
                f"unknown key{where} (allowed: {', '.join(allowed)}){suggest(name, allowed)}",
            )
        )
    for k in keys:
        p = join(path, k.name)
        if k.name in value:
            x = k.check(value[k.name], p, dim, errors)
            if x is not None:
                out[k.name] = x
        elif k.required:
            errors.append((p, f"missing (required: {k.doc})"))
        elif k.has_default:
            out[k.name] = k.default
    return out


# --- the format ------------------------------------------------------------------------------

_VEC_E = (
    Key(
        "e1",
        "vector",
        "first unit vector of the plane of the path (default the x axis)",
        when="optional; mostly for 3D",
    ),
    Key(
        "e2",
        "vector",
        "second unit vector of the plane, orthogonal to e1 (default the y axis)",
        when="optional; mostly for 3D",
    ),
)

#: `[agents.desired]`: the desired trajectory x_d(t) of an agent.
DESIRED = Table(
    "agents[].desired",
    "The desired trajectory x_d(t) of the agent (the objective of g in (4.4)); default: a set "
    "point at the initial position. Non-strategy behaviours may use it (`trajectory`) or "
    "ignore it.",
    (
        Key(
            "type",
            "choice",
            "the kind of trajectory",
            default="set_point",
            choices=("set_point", "line", "circle", "figure_eight", "waypoints"),
        ),
    ),
    discriminator="type",
    variants=(
        Variant(
            "set_point",
            "x_d(t) = position (4.6.2)",
            (
                Key(
                    "position",
                    "vector",
                    "the set point (default: the agent's initial position)",
                    "m",
                    "x_d",
                ),
            ),
        ),
        Variant(
            "line",
            "x_d(t) = start + velocity t",
            (
                Key("start", "vector", "position at t = 0", "m", required=True),
                Key("velocity", "vector", "constant velocity", "m/s", "xdot_d", required=True),
            ),
        ),
        Variant(
            "circle",
            "x_d(t) = center + radius (cos(omega t + phase) e1 + sin(omega t + phase) e2) (4.6.1)",
            (
                Key("center", "vector", "center of the circle", "m", required=True),
                Key("radius", "float", "radius of the circle", "m", "A", required=True, gt=0.0),
                Key(
                    "omega",
                    "float",
                    "angular rate, signed (negative turns clockwise)",
                    "rad/s",
                    "w",
                    required=True,
                ),
                Key("phase", "float", "angle at t = 0", "rad", default=0.0),
                *_VEC_E,
            ),
        ),
        Variant(
            "figure_eight",
            "x_d(t) = center + size sin(omega t) e1 + (size/2) sin(2 omega t) e2",
            (
                Key("center", "vector", "center of the figure", "m", required=True),
                Key("size", "float", "half-width along e1", "m", required=True, gt=0.0),
                Key("omega", "float", "angular rate, signed", "rad/s", required=True),
                *_VEC_E,
            ),
        ),
        Variant(
            "waypoints",
            "a smooth (C1 cubic Hermite) path through points at a nominal speed, at rest at "
            "both ends",
            (
                Key(
                    "points",
                    "vectors",
                    "the points, in order; consecutive points must differ",
                    "m",
                    required=True,
                    min_items=2,
                ),
                Key("speed", "float", "nominal speed along the path", "m/s", required=True, gt=0.0),
                Key("start_time", "float", "time of departure", "s", default=0.0, ge=0.0),
            ),
        ),
    ),
)

#: `[agents.strategy]`: the chapter's design of an avoiding agent.
STRATEGY = Table(
    "agents[].strategy",
    "The design of an agent that runs the chapter's strategy (4.3)-(4.9): required when its "
    "behaviour runs the strategy (`vehicle`, `cooperative`), not allowed otherwise.",
    (
        Key(
            "mu",
            "float",
            "saturation level of ||ua|| and ||ud||; the input bound is ||u|| <= 2 mu (unit mass)",
            "m/s^2",
            "mu",
            required=True,
            gt=0.0,
        ),
        Key(
            "eta_x",
            "float",
            "the agent's speed bound (Lemma 4.1), kappa = mu/eta_x (4.3)",
            "m/s",
            "eta_x",
            gt=0.0,
            when="exactly one of eta_x and kappa",
        ),
        Key(
            "kappa",
            "float",
            "damping gain of (4.3); gives eta_x = mu/kappa",
            "1/s",
            "kappa",
            gt=0.0,
            when="exactly one of eta_x and kappa",
        ),
        Key("R", "float", "detection radius", "m", "R", required=True, gt=0.0),
        Key("T0", "float", "smallest sampling step of (4.9)", "s", "T0", required=True, gt=0.0),
        Key(
            "rho",
            "float",
            "sampling ratio of (4.9) and design parameter",
            "",
            "rho",
            required=True,
            gt=0.0,
            lt=1.0,
        ),
        Key(
            "eta_y",
            "float",
            "the speed it assumes for every other agent",
            "m/s",
            "eta_y",
            required=True,
            ge=0.0,
        ),
        Key(
            "kappa_g",
            "float",
            "tracking gain of g in (4.4)",
            "1/s^2",
            "kappa_g",
            required=True,
            gt=0.0,
        ),
        Key(
            "mu_g",
            "float",
            "saturation level of g in (4.4); (4.4) wants mu_g <= mu (warned when not)",
            "m/s^2",
            "mu_g",
            required=True,
            gt=0.0,
        ),
        Key(
            "sampling",
            "choice",
            "observation schedule: chapter (4.9), corrected (cbca's, see "
            "corrected-sampling.md), fixed (every period), continuous (every step)",
            default="corrected",
            choices=("chapter", "corrected", "fixed", "continuous"),
            symbol="T_k",
        ),
        Key(
            "period",
            "float",
            "sampling period of the fixed schedule",
            "s",
            "T",
            gt=0.0,
            when='required with sampling = "fixed", not allowed otherwise',
        ),
        Key(
            "first_sample",
            "float",
            "time of the first observation (4.6.2 uses T0/2 for y)",
            "s",
            "t_1",
            default=0.0,
            ge=0.0,
        ),
        Key(
            "beyond_R",
            "choice",
            "what a sample of an agent beyond R gives: unobserved (nothing, ua = 0 until the "
            "next sample) or held (y(t_k) held as (4.8) reads literally)",
            default="unobserved",
            choices=("unobserved", "held"),
        ),
        Key(
            "design",
            "choice",
            "given: r and theta from this table; optimal: the unrounded optimum (4.23) of "
            "Theorem 4.3 when the scenario has exactly two strategy agents, else of Theorem 4.2",
            default="given",
            choices=("given", "optimal"),
        ),
        Key(
            "r",
            "float",
            "radius of the Avoidance Region Omega",
            "m",
            "r",
            gt=0.0,
            when='required with design = "given", not allowed with "optimal"; r < R',
        ),
        Key(
            "theta",
            "float",
            "design angle; r_bar = (theta + 1) r is the outer radius of the Conflict Region W",
            "rad",
            "theta",
            gt=0.0,
            when='required with design = "given", not allowed with "optimal"',
        ),
    ),
)

#: `[[agents]]`: one agent.
AGENT = Table(
    "agents[]",
    "One agent per `[[agents]]` table, at least two.",
    (
        Key("name", "str", "the agent's name, unique in the scenario", required=True),
        Key("position", "vector", "initial position", "m", "x(0)", required=True),
        Key(
            "velocity",
            "vector",
            "initial velocity (default zeros)",
            "m/s",
            "xdot(0)",
        ),
        Key(
            "behaviour",
            "str",
            "how it moves: the name of a registered behaviour (never a module or a path)",
            required=True,
        ),
        Key(
            "params",
            "params",
            "the behaviour's parameters (see the behaviour sections; unknown keys are rejected)",
            default={},
        ),
        Key("desired", "table", "its desired trajectory", table=DESIRED),
        Key(
            "strategy",
            "table",
            "the strategy's design",
            table=STRATEGY,
            when="required iff the behaviour runs the strategy",
        ),
    ),
)

#: `[deadlock]`: the deadlock-escaping perturbation (4.24).
DEADLOCK = Table(
    "deadlock",
    "The deadlock-escaping perturbation (4.24), for every strategy agent.",
    (
        Key("enabled", "bool", "use (4.24)", default=False),
        Key(
            "epsilon",
            "float",
            "threshold of (4.24)",
            "",
            "epsilon",
            gt=0.0,
            lt=1.0,
            when="required when enabled = true",
        ),
        Key(
            "sigma",
            "float",
            "size of the perturbation (unit mass)",
            "m/s^2",
            "sigma",
            gt=0.0,
            when="required when enabled = true",
        ),
    ),
)

#: `[checks]`: what a run must show to pass.
CHECKS = Table(
    "checks",
    "What the run is checked for (with `expect`).",
    (
        Key("omega", "bool", "every pair stays out of Omega (distance >= r)", default=True),
        Key(
            "final_tracking_error",
            "float",
            "every strategy agent ends within this distance of x_d",
            "m",
            "||x - x_d||",
            gt=0.0,
            when="optional",
        ),
        Key(
            "speed_bounds",
            "bool",
            "speeds stay within eta_x (Lemma 4.1), the other agents within the eta_y assumed",
            default=True,
        ),
        Key("control_bound", "bool", "||u|| <= 2 mu (4.2)", default=True),
        Key(
            "min_observations",
            "int",
            "at least this many observations in the run",
            ge=0,
            when="optional",
        ),
        Key(
            "max_observations",
            "int",
            "at most this many observations in the run",
            ge=0,
            when="optional; >= min_observations",
        ),
    ),
)

#: The top level of a scenario file.
ROOT = Table(
    "",
    "One file is one scenario.",
    (
        Key(
            "schema",
            "int",
            "version of this file format",
            required=True,
            choices=SCHEMA_VERSIONS,
        ),
        Key("name", "str", "the scenario's name", required=True),
        Key("description", "str", "what the scenario shows", required=True),
        Key("duration", "float", "simulated time", "s", "t_f", required=True, gt=0.0),
        Key(
            "dt",
            "float",
            "integration step (RK4); <= every strategy agent's T0; duration is a whole "
            "number of steps",
            "s",
            required=True,
            gt=0.0,
        ),
        Key("seed", "int", "random seed for behaviours and sweeps", default=0, ge=0),
        Key("dim", "int", "dimension of the space", default=2, choices=(2, 3), symbol="n"),
        Key(
            "record_rate",
            "float",
            "rate of recorded samples, in simulated time (at most every step)",
            "Hz",
            default=100.0,
            gt=0.0,
        ),
        Key(
            "expect",
            "choice",
            "the expected outcome: pass (every check holds) or violation (some check fails)",
            default="pass",
            choices=("pass", "violation"),
        ),
        Key("deadlock", "table", "the perturbation (4.24)", table=DEADLOCK, when="optional"),
        Key("checks", "table", "what the run is checked for", table=CHECKS, when="optional"),
        Key("agents", "tables", "the agents", required=True, table=AGENT, min_items=2),
    ),
)

#: The rules that relate several keys: a broken rule is an error (the run would be meaningless).
RULES: tuple[tuple[str, str], ...] = (
    ("dt", "dt <= T0 of every strategy agent, and duration a whole number of steps dt"),
    ("agents[].name", "agent names are unique"),
    ("agents[].position", "no agent starts inside another's Omega (distance < r of either)"),
    ("agents[].behaviour", "a registered behaviour name; unknown names list the installed ones"),
    ("agents[].params", "checked by the behaviour (its parameters below), also against the run"),
    ("agents[].params", "a scripted agent may not move faster than the smallest eta_y assumed"),
    ("agents[].strategy", "given iff the behaviour runs the strategy"),
    ("agents[].strategy", "exactly one of eta_x and kappa"),
    ("agents[].strategy", 'period required with sampling = "fixed", not allowed otherwise'),
    ("agents[].strategy", 'r and theta required with design = "given", not allowed otherwise'),
    ("agents[].strategy", 'design = "optimal" must be feasible'),
    ("agents[].strategy", "r < R"),
    ("agents[].strategy", "h = r_bar (1 + rho eta_y/(eta_x+eta_y)) < R, else (4.6) is undefined"),
    ("agents[].desired", "vectors have dim numbers; e1, e2 unit and orthogonal"),
    ("deadlock", "epsilon and sigma given when enabled"),
    ("checks", "min_observations <= max_observations"),
)

#: What is warned about (the run goes on, marked not guaranteed).
WARNINGS: tuple[str, ...] = (
    "every failing condition of Theorem 4.2 or 4.3 for a pair (eta_x > eta_y, r >= "
    "T0(eta_x+eta_y)/rho, theta <= acos(rho), (4.17), (4.18) or (4.21)-(4.22))",
    "the initial state: ||x(0) - y(0)|| > r_bar, ||xdot(0)|| <= eta_x",
    "(4.4)-(4.5): mu_g <= mu, sup ||xdd_d + kappa xd_d|| <= mu - mu_g",
    "cbca's sampling conditions for the law in use (docs/corrected-sampling.md)",
    "another agent that may move faster than the eta_y assumed for it; more than two agents",
)

#: Every table of the format, in documentation order.
TABLES: tuple[Table, ...] = (ROOT, DEADLOCK, CHECKS, AGENT, DESIRED, STRATEGY)
