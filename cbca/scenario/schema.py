"""The scenario file format as data: one table of key specifications per scenario table.

Every key of a scenario file is a :class:`~cbca.behaviours.keys.Key` (type, unit, default,
whether it is required, its meaning, the chapter's symbol and its bounds) inside a
:class:`~cbca.behaviours.keys.Table`; a behaviour's parameters are Keys of the same system
(``Param`` is ``Key``), so the tables here and the installed behaviours are one schema. It
drives

* validation: the loader (:mod:`cbca.scenario.load`) checks a parsed file with
  :func:`check_table`, and ``Behaviour.validate`` its parameters;
* documentation: :func:`cbca.scenario.template.schema_markdown` writes
  ``docs/scenario-format.md``;
* the JSON Schema of ``cbca schema --json-schema`` (:func:`json_schema`), including each
  installed behaviour's parameters.

The bounds of the strategy's numbers come from :mod:`cbca.api.checks`, which also checks
the arguments of :func:`cbca.api.simulate`, so that a range and its message are written
once. Rules that relate several keys (``dt <= T0``, ``r < R``, ``h < R`` ...) are
implemented in :mod:`cbca.scenario.load` and listed, for the documentation, in
:data:`RULES` and :data:`WARNINGS`.

Key paths use ``a.b[0].c`` with 0-based indices, in error messages and in
:func:`cbca.scenario.write.get_key`; documentation writes ``agents[].strategy.mu``.
"""

from __future__ import annotations

from typing import Any

from cbca.api.checks import DEADLOCK_RANGES, RUN_RANGES, STRATEGY_RANGES
from cbca.api.model import SAMPLING_LAWS
from cbca.behaviours.keys import (
    KINDS,
    NO_DEFAULT,
    ErrorList,
    Key,
    Table,
    Variant,
    check_table,
    join,
    quote_key,
    show,
    suggest,
)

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
    "ErrorList",
    "Key",
    "Table",
    "Variant",
    "check_table",
    "join",
    "json_schema",
    "quote_key",
    "show",
    "suggest",
]

#: Schema versions this cbca reads.
SCHEMA_VERSIONS = (1,)

_S = STRATEGY_RANGES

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
                    symbol="x_d",
                ),
            ),
        ),
        Variant(
            "line",
            "x_d(t) = start + velocity t",
            (
                Key("start", "vector", "position at t = 0", "m", required=True),
                Key(
                    "velocity", "vector", "constant velocity", "m/s", symbol="xdot_d", required=True
                ),
            ),
        ),
        Variant(
            "circle",
            "x_d(t) = center + radius (cos(omega t + phase) e1 + sin(omega t + phase) e2) (4.6.1)",
            (
                Key("center", "vector", "center of the circle", "m", required=True),
                Key(
                    "radius",
                    "float",
                    "radius of the circle",
                    "m",
                    symbol="A",
                    required=True,
                    gt=0.0,
                ),
                Key(
                    "omega",
                    "float",
                    "angular rate, signed (negative turns clockwise)",
                    "rad/s",
                    symbol="w",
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
            symbol="mu",
            required=True,
            **_S["mu"],
        ),
        Key(
            "eta_x",
            "float",
            "the agent's speed bound (Lemma 4.1), kappa = mu/eta_x (4.3)",
            "m/s",
            symbol="eta_x",
            when="exactly one of eta_x and kappa",
            **_S["eta_x"],
        ),
        Key(
            "kappa",
            "float",
            "damping gain of (4.3); gives eta_x = mu/kappa",
            "1/s",
            symbol="kappa",
            when="exactly one of eta_x and kappa",
            **_S["kappa"],
        ),
        Key("R", "float", "detection radius", "m", symbol="R", required=True, **_S["R"]),
        Key(
            "T0",
            "float",
            "smallest sampling step of (4.9)",
            "s",
            symbol="T0",
            required=True,
            **_S["T0"],
        ),
        Key(
            "rho",
            "float",
            "sampling ratio of (4.9) and design parameter",
            "",
            symbol="rho",
            required=True,
            **_S["rho"],
        ),
        Key(
            "eta_y",
            "float",
            "the speed it assumes for every other agent",
            "m/s",
            symbol="eta_y",
            required=True,
            **_S["eta_y"],
        ),
        Key(
            "kappa_g",
            "float",
            "tracking gain of g in (4.4)",
            "1/s^2",
            symbol="kappa_g",
            required=True,
            **_S["kappa_g"],
        ),
        Key(
            "mu_g",
            "float",
            "saturation level of g in (4.4); (4.4) wants mu_g <= mu (warned when not)",
            "m/s^2",
            symbol="mu_g",
            required=True,
            **_S["mu_g"],
        ),
        Key(
            "sampling",
            "choice",
            "observation schedule: "
            + ", ".join(f"{name} ({law.description})" for name, law in SAMPLING_LAWS.items()),
            default="corrected",
            choices=tuple(SAMPLING_LAWS),
            symbol="T_k",
        ),
        Key(
            "period",
            "float",
            "sampling period of the fixed schedule",
            "s",
            symbol="T",
            when='required with sampling = "fixed", not allowed otherwise',
            **_S["period"],
        ),
        Key(
            "first_sample",
            "float",
            "time of the first observation (4.6.2 uses T0/2 for y)",
            "s",
            symbol="t_1",
            default=0.0,
            **_S["first_sample"],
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
            "observation",
            "choice",
            "pair: one sampling schedule per observed agent (the chapter's (4.8)-(4.9)); scan: "
            "all agents within R at once, T_k from the nearest (crowds; docs/multi-agent.md)",
            default="pair",
            choices=("pair", "scan"),
        ),
        Key(
            "combine",
            "choice",
            "how several observed agents combine: sum (the sum of (4.7), scaled to mu) or guard "
            '(no cancelling into tracking; needs observation = "scan"; docs/multi-agent.md)',
            default="sum",
            choices=("sum", "guard"),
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
            symbol="r",
            when='required with design = "given", not allowed with "optimal"; r < R',
            **_S["r"],
        ),
        Key(
            "theta",
            "float",
            "design angle; r_bar = (theta + 1) r is the outer radius of the Conflict Region W",
            "rad",
            symbol="theta",
            when='required with design = "given", not allowed with "optimal"',
            **_S["theta"],
        ),
    ),
)

#: `[[agents]]`: one agent.
AGENT = Table(
    "agents[]",
    "One agent per `[[agents]]` table, at least two.",
    (
        Key(
            "name", "str", "the agent's name, unique in the scenario", required=True, max_length=200
        ),
        Key("position", "vector", "initial position", "m", symbol="x(0)", required=True),
        Key(
            "velocity",
            "vector",
            "initial velocity (default zeros)",
            "m/s",
            symbol="xdot(0)",
        ),
        Key(
            "behaviour",
            "str",
            "how it moves: the name of a registered behaviour (never a module or a path)",
            required=True,
            max_length=200,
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
            symbol="epsilon",
            when="required when enabled = true",
            **DEADLOCK_RANGES["epsilon"],
        ),
        Key(
            "sigma",
            "float",
            "size of the perturbation (unit mass)",
            "m/s^2",
            symbol="sigma",
            when="required when enabled = true",
            **DEADLOCK_RANGES["sigma"],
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
            symbol="||x - x_d||",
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
        Key("name", "str", "the scenario's name", required=True, max_length=200),
        Key("description", "str", "what the scenario shows", required=True),
        Key(
            "duration",
            "float",
            "simulated time",
            "s",
            symbol="t_f",
            required=True,
            **RUN_RANGES["duration"],
        ),
        Key(
            "dt",
            "float",
            "integration step (RK4); <= every strategy agent's T0; duration is a whole "
            "number of steps",
            "s",
            required=True,
            **RUN_RANGES["dt"],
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
    ("agents[].strategy", 'combine = "guard" only with observation = "scan"'),
    ("agents[].strategy", 'observation = "scan" only with beyond_R = "unobserved"'),
    ("agents[].strategy.observation", "every strategy agent of a scenario observes the same way"),
    ("agents[].desired", "vectors have dim numbers; e1, e2 unit and orthogonal"),
    ("deadlock", "epsilon and sigma given when enabled"),
    ("checks", "min_observations <= max_observations"),
    ("agents[].strategy.period", "a fixed period asks for at most 1e8 observations in the run"),
    ("", "a file is at most 16 MiB, nested at most a few hundred levels; at most 50 errors listed"),
)

#: What is warned about (the run goes on, marked not guaranteed).
WARNINGS: tuple[str, ...] = (
    "every failing condition of Theorem 4.2 or 4.3 for a pair (eta_x > eta_y, r >= "
    "T0(eta_x+eta_y)/rho, theta <= acos(rho), (4.17), (4.18) or (4.21)-(4.22))",
    "the initial state: ||x(0) - y(0)|| > r_bar, ||xdot(0)|| <= eta_x",
    "(4.4)-(4.5): mu_g <= mu, sup ||xdd_d + kappa xd_d|| <= mu - mu_g",
    "cbca's sampling conditions for the law in use (docs/corrected-sampling.md)",
    "another agent that may move faster than the eta_y assumed for it; more than two agents "
    "(with scan sampling: which pairs the crowd bound or the run-time certificate covers, "
    "docs/multi-agent.md)",
)

#: Every table of the format, in documentation order.
TABLES: tuple[Table, ...] = (ROOT, DEADLOCK, CHECKS, AGENT, DESIRED, STRATEGY)

for _t in TABLES:
    for _k in _t.all_keys():
        if _k.kind not in KINDS:
            raise ValueError(f"unknown kind {_k.kind!r} of key {_t.path}.{_k.name}")


# --- JSON Schema -----------------------------------------------------------------------------

#: The ``$schema`` of :func:`json_schema`.
JSON_SCHEMA_DRAFT = "https://json-schema.org/draft/2020-12/schema"


def _behaviour_classes(registry: Any, builtin_only: bool) -> list:
    if registry is None:
        from cbca.behaviours.registry import default_registry

        registry = default_registry()
    out = []
    for n in sorted(registry.names()):
        cls = registry.get(n)
        if builtin_only and not cls.__module__.startswith("cbca."):
            continue
        out.append(cls)
    return out


def _params_schema(cls: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "type": "object",
        "description": f"parameters of behaviour {cls.name!r}",
        "properties": {p.name: p.json_schema() for p in cls.params},
        "additionalProperties": False,
    }
    required = [p.name for p in cls.params if p.required]
    if required:
        out["required"] = required
    return out


def json_schema(registry: Any = None, *, builtin_only: bool = False) -> dict[str, Any]:
    """The scenario format as a JSON Schema (draft 2020-12), for editors and other tools.

    Built from the same :class:`Key` tables that validate a file, with each behaviour's
    parameters (as ``if behaviour = NAME then params = ...``) and the rules between keys that
    JSON Schema can state (exactly one of eta_x and kappa; period with the fixed law only;
    r and theta with ``design = "given"`` only; epsilon and sigma when (4.24) is enabled;
    ``[agents.strategy]`` given iff the behaviour runs the strategy). cbca's own validation
    checks more (non-finite numbers, vector lengths against ``dim``, the rules of
    :data:`RULES`) and words its errors better; a file this schema accepts may still be
    refused by ``cbca validate``, but a file it rejects is never valid.

    Parameters
    ----------
    registry : object, optional
        Where behaviours are listed (``names()``, ``get(name)``); default
        :func:`cbca.behaviours.registry.default_registry` (the installed behaviours).
    builtin_only : bool, optional
        Only the behaviours that ship with cbca.

    Returns
    -------
    dict
        The schema, ready for ``json.dumps``.
    """
    out = ROOT.json_schema()
    out = {"$schema": JSON_SCHEMA_DRAFT, "title": "cbca scenario", **out}
    agent = out["properties"]["agents"]["items"]
    classes = _behaviour_classes(registry, builtin_only)
    agent["properties"]["behaviour"]["enum"] = [c.name for c in classes]
    branches = []
    for cls in classes:
        then: dict[str, Any] = {"properties": {"params": _params_schema(cls)}}
        if cls.strategy:  # RULES: [agents.strategy] given iff the behaviour runs the strategy
            then["required"] = ["strategy"]
        else:
            then["not"] = {"required": ["strategy"]}
        when = {"properties": {"behaviour": {"const": cls.name}}, "required": ["behaviour"]}
        branches.append({"if": when, "then": then})
    agent["allOf"] = branches
    strategy = agent["properties"]["strategy"]

    def is_(key: str, value: Any) -> dict[str, Any]:
        return {"properties": {key: {"const": value}}, "required": [key]}

    def needs(*keys: str) -> dict[str, Any]:
        return {"required": list(keys)}

    def forbids(*keys: str) -> dict[str, Any]:
        return {"not": {"anyOf": [needs(k) for k in keys]}}

    # the rules of RULES that JSON Schema can state
    strategy["oneOf"] = [needs("eta_x"), needs("kappa")]
    strategy["allOf"] = [
        {"if": is_("sampling", "fixed"), "then": needs("period"), "else": forbids("period")},
        {
            "if": is_("design", "optimal"),
            "then": forbids("r", "theta"),
            "else": needs("r", "theta"),
        },
    ]
    deadlock = out["properties"]["deadlock"]
    deadlock["if"] = is_("enabled", True)
    deadlock["then"] = needs("epsilon", "sigma")
    return out
