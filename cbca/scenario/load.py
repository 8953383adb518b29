"""Load and validate a scenario file: TOML -> :class:`Scenario` of :class:`cbca.api.Agent`.

Validation has three levels:

* **syntax**: a TOML error gives ``FILE:LINE:COL: TOML syntax error: ...``;
* **errors** (the run would be meaningless): unknown, missing and mistyped keys, values out of
  their domain (:mod:`cbca.scenario.schema`), and the rules that relate keys
  (:data:`cbca.scenario.schema.RULES`). All the errors of a file are collected into one
  :class:`~cbca.errors.ScenarioError` whose message has one ``FILE: KEY.PATH: what is wrong``
  line per error, and whose ``errors`` attribute is the list of ``(key path, message)``;
* **warnings** (the run goes on, marked not guaranteed): the failing conditions of
  Theorems 4.2/4.3 and cbca's sampling conditions, from
  :func:`cbca.api.guarantee.pair_guarantees`, as strings in :attr:`Scenario.warnings`.

Behaviours are looked up by name in a registry only; nothing a scenario says can make cbca
import code from a path.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from cbca.api import Agent, Circle, FigureEight, Line, SetPoint, Strategy, Waypoints
from cbca.api.checks import (
    duplicate_name,
    h_problem,
    observation_problem,
    period_problem,
    r_problem,
    steps_problem,
)
from cbca.behaviours.base import Behaviour, PackContext, ParamError
from cbca.behaviours.registry import plugin_fault, provider
from cbca.design import DesignError, optimum
from cbca.design.math import h as h_of
from cbca.errors import CbcaError
from cbca.scenario.guarantees import guarantee_warnings, near_pairs
from cbca.scenario.model import Checks, Deadlock, DesignNote, Scenario
from cbca.scenario.parse import MAX_ERRORS, error, parse
from cbca.scenario.schema import ROOT, ErrorList, check_table, join
from cbca.scenario.warning import ScenarioWarning, make_warning

__all__ = ["Checks", "Deadlock", "DesignNote", "Scenario", "load", "loads", "loads_document"]

#: Longest stretch of a desired trajectory scanned for (4.5), s. Periodic and finite paths
#: are scanned over one period or up to their end, which is shorter in any sensible scenario.
MAX_SCAN = 3600.0


# --- entry points ----------------------------------------------------------------------------


def load(path: str | Path, registry: Any = None) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    registry : object, optional
        Where behaviours are looked up by name (``get(name)``, ``names()``); default
        :func:`cbca.behaviours.registry.default_registry`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        When the file cannot be read, is not TOML, or is not a valid scenario. The message
        names the file and, per error, the line or the key path.
    """
    file = str(path)
    try:
        with open(path, "rb") as fp:
            data = fp.read()
    except OSError as e:
        raise error(file, [("", f"cannot read: {e.strerror or e}")]) from None
    return loads(data, file=file, registry=registry)


def loads(text: str | bytes, file: str = "<string>", registry: Any = None) -> Scenario:
    """Validate a scenario given as TOML text.

    Parameters
    ----------
    text : str or bytes
        The TOML document (bytes are decoded as UTF-8).
    file : str, optional
        The name messages use for it.
    registry : object, optional
        As in :func:`load`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        As in :func:`load`.
    """
    return loads_document(parse(text, file), file, registry)


def loads_document(doc: dict, file: str = "<document>", registry: Any = None) -> Scenario:
    """Validate a scenario given as an already-parsed table (what ``tomllib`` returns).

    Sweeps and other programs that build scenarios as dicts use it instead of a round-trip
    through TOML text; the checks and messages are those of :func:`load`.

    Parameters
    ----------
    doc : dict
        The document: tables are dicts, arrays lists, values str, int, float or bool.
    file : str, optional
        The name messages use for it.
    registry : object, optional
        As in :func:`load`.

    Returns
    -------
    Scenario
        Its ``raw`` is ``doc`` itself (not copied).

    Raises
    ------
    ScenarioError
        As in :func:`load`.
    """
    if not isinstance(doc, dict):
        raise error(file, [("", f"must be a table, got {type(doc).__name__}")])
    try:
        return _Builder(file, doc, registry).build()
    except RecursionError:  # a value nested hundreds of levels deep, built in Python
        raise error(file, [("", "values nested too deeply to check")]) from None


# --- the builder -----------------------------------------------------------------------------

_PATHLIKE = re.compile(r"[/\\:.]")
_PARAM_KEY = re.compile(r"[A-Za-z0-9_-]+(\[\d+\])*")


def _param_path(params_path: str, key: str) -> str:
    """The key path of a ParamError's key (``speed``, ``waypoints[0]``) below ``params``."""
    if not key:
        return params_path
    return f"{params_path}.{key}" if _PARAM_KEY.fullmatch(key) else join(params_path, key)


def _default_registry() -> Any:
    from cbca.behaviours.registry import default_registry

    return default_registry()


@dataclass
class _AgentDraft:
    """What is known about agent i while validating (fields None when invalid)."""

    index: int
    raw: dict
    doc: dict
    cls: type[Behaviour] | None = None
    behaviour: Behaviour | None = None
    desired: Any = None
    strategy: dict | None = None  # the valid strategy values, eta_x resolved
    strategy_ok: bool = False
    r_theta: tuple[float, float] | None = None
    final: Strategy | None = None

    @property
    def path(self) -> str:
        return f"agents[{self.index}]"

    @property
    def name(self) -> str | None:
        return self.doc.get("name")

    @property
    def position(self) -> tuple[float, ...] | None:
        return self.doc.get("position")

    @property
    def runs_strategy(self) -> bool:
        return self.cls is not None and bool(self.cls.strategy)


class _Builder:
    def __init__(self, file: str, raw: dict, registry: Any):
        self.file = file
        self.raw = raw
        self.registry = registry
        self.errors = ErrorList(MAX_ERRORS)
        self.notes: list[DesignNote] = []

    def err(self, path: str, msg: str) -> None:
        self.errors.append((path, msg))

    # --- the pipeline ---

    def build(self) -> Scenario:
        raw = self.raw
        d = raw.get("dim", ROOT.key("dim").default)
        dim = d if type(d) is int and d in ROOT.key("dim").choices else None
        doc = check_table(ROOT, raw, "", dim, self.errors)
        raw_agents = raw.get("agents")
        drafts = []
        if isinstance(doc.get("agents"), list) and isinstance(raw_agents, list):
            drafts = [_AgentDraft(i, raw_agents[i], a) for i, a in enumerate(doc["agents"])]
        if drafts and self.registry is None:
            self.registry = _default_registry()
        for a in drafts:
            self.behaviour(a)
            self.strategy(a)
            self.desired(a, dim)
        self.unique_names(drafts)
        self.designs(drafts)
        deadlock = self.deadlock(doc)
        for a in drafts:
            self.finish_strategy(a, deadlock)
        self.observation_models(drafts)
        seed = doc.get("seed")
        self.pack(drafts, dim, seed if isinstance(seed, int) else 0)
        self.start_outside_omega(drafts)
        self.scripted_speed(drafts)
        self.steps(doc, drafts)
        checks = self.checks(doc)
        if self.errors:
            raise error(self.file, self.errors, self.errors.dropped)

        for a in drafts:  # no error left means every agent is complete
            assert a.behaviour is not None and a.desired is not None, a.path
            assert a.final is not None or not a.runs_strategy, a.path
        agents = [
            Agent(
                name=a.doc["name"],
                position=a.doc["position"],
                velocity=a.doc.get("velocity"),
                desired=a.desired,
                strategy=a.final,
                behaviour=a.behaviour,
            )
            for a in drafts
        ]
        warnings = self.guarantee_warnings(agents, doc["duration"], doc["dt"])
        if self.errors:
            raise error(self.file, self.errors, self.errors.dropped)
        return Scenario(
            file=self.file,
            name=doc["name"],
            description=doc["description"],
            schema=doc["schema"],
            duration=doc["duration"],
            dt=doc["dt"],
            seed=doc["seed"],
            dim=doc["dim"],
            record_rate=doc["record_rate"],
            expect=doc["expect"],
            agents=agents,
            checks=checks,
            deadlock=deadlock,
            warnings=warnings,
            raw=raw,
            design_notes=self.notes,
        )

    # --- per agent ---

    def behaviour(self, a: _AgentDraft) -> None:
        name = a.doc.get("behaviour")
        if name is None:
            return
        p = f"{a.path}.behaviour"
        try:
            a.cls = self.registry.get(name)
        except CbcaError as e:
            if _PATHLIKE.search(name):
                self.err(
                    p,
                    f"must be the name of a registered behaviour, not a module or a path, got "
                    f"{name!r} (registered: {', '.join(self.registry.names())})",
                )
            else:
                self.err(p, str(e))
            return
        params = a.doc.get("params")
        if params is None:
            return
        pp = f"{a.path}.params"
        try:
            a.cls.validate(dict(params))  # first, so that no key can clash with __init__'s
            a.behaviour = a.cls(**params)
        except ParamError as e:
            for key, reason in e.errors:
                self.err(_param_path(pp, key), reason)
        except (CbcaError, TypeError, ValueError) as e:
            self.err(pp, f"rejected by behaviour {name!r}: {e}")
        except Exception as e:  # noqa: BLE001 - plugin code: its fault, named
            self.err(pp, plugin_fault(a.cls, a.name, "validate", e, self.registry))

    def strategy(self, a: _AgentDraft) -> None:
        p = f"{a.path}.strategy"
        given = "strategy" in a.raw
        if a.cls is not None:
            if a.cls.strategy and not given:
                self.err(
                    p,
                    f"missing: behaviour {a.cls.name!r} runs the strategy and needs an "
                    "[agents.strategy] table",
                )
            elif not a.cls.strategy and given:
                self.err(p, f"not allowed: behaviour {a.cls.name!r} does not run the strategy")
                return
        s = a.doc.get("strategy")
        if s is None:
            return
        ok = all(k in s for k in ("mu", "R", "T0", "rho", "eta_y", "kappa_g", "mu_g"))
        raw = a.raw["strategy"]
        # eta_x or kappa, exactly one (4.3)
        if "eta_x" in raw and "kappa" in raw:
            self.err(f"{p}.kappa", "give eta_x or kappa (eta_x = mu/kappa), not both")
            ok = False
        elif "eta_x" not in raw and "kappa" not in raw:
            self.err(f"{p}.eta_x", "missing (give eta_x, or kappa with eta_x = mu/kappa)")
            ok = False
        elif "kappa" in raw:
            if "kappa" in s and "mu" in s:
                s = {**s, "eta_x": s["mu"] / s["kappa"]}
            else:
                ok = False
        elif "eta_x" not in s:
            ok = False
        # period with the fixed law only
        law = s.get("sampling")
        if law == "fixed" and "period" not in raw:
            self.err(f"{p}.period", 'missing (required with sampling = "fixed")')
            ok = False
        elif law is not None and law != "fixed" and "period" in raw:
            self.err(f"{p}.period", f'only allowed with sampling = "fixed" (sampling is {law!r})')
        elif law == "fixed" and "period" not in s:
            ok = False
        ok = ok and law is not None and "beyond_R" in s and "first_sample" in s
        # r and theta given, or from the design calculator
        design = s.get("design")
        if design == "given":
            for k in ("r", "theta"):
                if k not in raw:
                    self.err(f"{p}.{k}", 'missing (required with design = "given")')
            if "r" in s and "theta" in s:
                a.r_theta = (s["r"], s["theta"])
        elif design == "optimal":
            for k in ("r", "theta"):
                if k in raw:
                    self.err(
                        f"{p}.{k}",
                        'not allowed with design = "optimal" (the design calculator sets r and '
                        "theta)",
                    )
        else:
            ok = False
        if "r" in s and "R" in s and r_problem(s["r"], s["R"]):
            self.err(f"{p}.r", r_problem(s["r"], s["R"]))
            a.r_theta = None
        a.strategy = s
        a.strategy_ok = ok and a.runs_strategy

    def desired(self, a: _AgentDraft, dim: int | None) -> None:
        p = f"{a.path}.desired"
        x0 = a.position
        if "desired" not in a.raw:
            a.desired = SetPoint(x0) if x0 is not None else None
            return
        d = a.doc.get("desired")
        if d is None or "type" not in d:
            return
        kind = d["type"]
        spec = ROOT.key("agents").table.key("desired").table.variant(kind)
        assert spec is not None
        if any(k.name not in d and (k.required or k.has_default) for k in spec.keys):
            return  # the missing or invalid key has its error
        if any(k.name in a.raw["desired"] and k.name not in d for k in spec.keys):
            return
        for e in ("e1", "e2"):
            if e in d:
                n = math.sqrt(sum(v * v for v in d[e]))
                if not abs(n - 1.0) <= 1e-6:
                    self.err(f"{p}.{e}", f"must be a unit vector, got norm {n!r}")
                    return
        if "e1" in d or "e2" in d:
            e1 = d.get("e1", (1.0, 0.0, 0.0)[: dim or 3])
            e2 = d.get("e2", (0.0, 1.0, 0.0)[: dim or 3])
            dot = sum(u * v for u, v in zip(e1, e2, strict=False))
            if not abs(dot) <= 1e-6:
                self.err(f"{p}.e2", f"must be orthogonal to e1, got e1 . e2 = {dot!r}")
                return
        if kind == "set_point":
            pos = d.get("position", x0)
            a.desired = SetPoint(pos) if pos is not None else None
        elif kind == "line":
            a.desired = Line(d["start"], d["velocity"])
        elif kind == "circle":
            a.desired = Circle(
                d["center"], d["radius"], d["omega"], d["phase"], d.get("e1"), d.get("e2")
            )
        elif kind == "figure_eight":
            a.desired = FigureEight(d["center"], d["size"], d["omega"], d.get("e1"), d.get("e2"))
        else:
            pts = d["points"]
            for j in range(1, len(pts)):
                if pts[j] == pts[j - 1]:
                    self.err(f"{p}.points[{j}]", "must differ from the previous point")
                    return
            a.desired = Waypoints(pts, d["speed"], d["start_time"])

    # --- across agents ---

    def unique_names(self, drafts: list[_AgentDraft]) -> None:
        first: dict[str, int] = {}
        for a in drafts:
            if a.name is None:
                continue
            if not a.name or not a.name.isprintable():
                # names appear in tables, logs and recordings: no control characters there
                self.err(f"{a.path}.name", f"must be non-empty printable text, got {a.name!r}")
                continue
            if a.name in first:
                self.err(f"{a.path}.name", duplicate_name(a.name, f"agents[{first[a.name]}].name"))
            else:
                first[a.name] = a.index

    def designs(self, drafts: list[_AgentDraft]) -> None:
        """r and theta of ``design = "optimal"`` agents, from (4.23)."""
        strat = [a for a in drafts if a.runs_strategy]
        for a in strat:
            s = a.strategy
            if not a.strategy_ok or s is None or s.get("design") != "optimal":
                continue
            p = f"{a.path}.strategy.design"
            kw = {k: s[k] for k in ("mu", "eta_x", "R", "T0", "rho")}
            if len(strat) == 2:
                (b,) = [x for x in strat if x is not a]
                if not b.strategy_ok:
                    continue  # the other's errors are reported
                thm, eta_y, mu_y = "4.3", b.strategy["eta_x"], b.strategy["mu"]
                kw.update(eta_y=eta_y, cooperative=True, mu_y=mu_y)
            else:
                thm, eta_y, mu_y = "4.2", s["eta_y"], None
                kw.update(eta_y=eta_y)
            try:
                o = _optimum(tuple(sorted(kw.items())))  # a crowd of one design: solved once
            except (DesignError, ArithmeticError, ValueError) as e:
                self.err(p, f'"optimal": the design calculator failed: {e}')
                continue
            if not o.feasible or o.r is None or o.theta is None:
                self.err(p, f'"optimal": no design satisfies Theorem {thm}: {o.reason}')
                continue
            a.r_theta = (o.r, o.theta)
            self.notes.append(
                DesignNote(
                    a.name or a.path,
                    thm,
                    eta_y,
                    mu_y,
                    o.r,
                    o.theta,
                    (1.0 + o.theta) * o.r,
                    o.rounded(),
                )
            )

    def deadlock(self, doc: dict) -> Deadlock:
        d = doc.get("deadlock")
        if d is None:
            return Deadlock()
        if d.get("enabled"):
            for k in ("epsilon", "sigma"):
                if k not in self.raw["deadlock"]:
                    self.err(f"deadlock.{k}", "missing (required when enabled = true)")
        return Deadlock(d.get("enabled", False), d.get("epsilon"), d.get("sigma"))

    def finish_strategy(self, a: _AgentDraft, deadlock: Deadlock) -> None:
        s = a.strategy
        if not a.strategy_ok or s is None or a.r_theta is None:
            return
        r, theta = a.r_theta
        h = h_of((theta + 1.0) * r, s["rho"], s["eta_x"], s["eta_y"])
        if h_problem(h, s["R"]):
            self.err(f"{a.path}.strategy", h_problem(h, s["R"]))
            return
        on = deadlock.enabled and deadlock.epsilon is not None and deadlock.sigma is not None
        a.final = Strategy(
            mu=s["mu"],
            eta_x=s["eta_x"],
            R=s["R"],
            T0=s["T0"],
            rho=s["rho"],
            eta_y=s["eta_y"],
            r=r,
            theta=theta,
            kappa_g=s["kappa_g"],
            mu_g=s["mu_g"],
            sampling=s["sampling"],
            period=s.get("period"),
            first_sample=s["first_sample"],
            beyond_R=s["beyond_R"],
            deadlock=on,
            epsilon=deadlock.epsilon if on else 0.0,
            sigma=deadlock.sigma if on else 0.0,
            observation=s.get("observation", "pair"),
            combine=s.get("combine", "sum"),
        )
        key, problem = observation_problem(a.final, 0.0)  # (dt <= T0: checked by steps)
        if problem:
            self.err(f"{a.path}.strategy.{key}", problem)
            a.final = None

    def observation_models(self, drafts: list[_AgentDraft]) -> None:
        """Every strategy agent of a run observes the same way (one step loop per model)."""
        seen: dict[str, str] = {}
        for a in drafts:
            if a.final is not None and a.final.observation not in seen:
                seen[a.final.observation] = a.path
        if len(seen) > 1:
            (m0, p0), (m1, p1) = list(seen.items())[:2]
            self.err(
                f"{p1}.strategy.observation",
                f"every strategy agent must observe the same way: {m1!r} here, {m0!r} in {p0}",
            )

    def pack(self, drafts: list[_AgentDraft], dim: int | None, seed: int) -> None:
        """``Behaviour.check`` and ``pack`` against the run, as :func:`simulate` calls them."""
        names = [a.name for a in drafts]
        if dim is None or None in names or len(set(names)) != len(names):
            return
        for a in drafts:
            if a.behaviour is None or a.runs_strategy or a.position is None:
                continue
            a.behaviour.seed = seed  # what check and pack see as ctx.seed, in every run
            ctx = PackContext(tuple(names), dim, a.name, seed)
            call = "check"
            try:
                with np.errstate(all="ignore"):
                    a.behaviour.check(ctx, np.array(a.position, dtype=float))
                    call = "pack"
                    row = np.asarray(a.behaviour.pack(ctx), dtype=float)
                if row.ndim != 1 or bool(np.isnan(row).any()):
                    self.err(
                        f"{a.path}.behaviour",
                        f"behaviour {a.cls.name!r} of agent {a.name!r} (from "
                        f"{provider(a.cls, self.registry)}): its pack() must return a 1-D row of numbers "
                        f"without NaN, got shape {row.shape}",
                    )
                    a.behaviour = None
            except ParamError as e:
                for key, reason in e.errors:
                    self.err(_param_path(f"{a.path}.params", key), reason)
                a.behaviour = None
            except Exception as e:  # noqa: BLE001 - plugin code: its fault, named
                self.err(
                    f"{a.path}.behaviour", plugin_fault(a.behaviour, a.name, call, e, self.registry)
                )
                a.behaviour = None

    def start_outside_omega(self, drafts: list[_AgentDraft]) -> None:
        r_max = max((a.final.r for a in drafts if a.final is not None), default=0.0)
        placed = [a for a in drafts if a.position is not None]
        if not r_max > 0.0 or len({len(a.position) for a in placed}) != 1:
            return
        X = np.array([a.position for a in placed], dtype=float)
        for p, q in near_pairs(X, r_max).tolist():  # O(N log N), not every pair
            a, b = placed[p], placed[q]
            d = math.dist(a.position, b.position)
            for o in (a, b):
                if o.final is not None and d < o.final.r:
                    self.err(
                        f"{b.path}.position",
                        f"starts {d:.6g} m from {a.name!r}, inside the Omega of "
                        f"{o.name!r} (r = {o.final.r:.6g} m)",
                    )
                    break

    def scripted_speed(self, drafts: list[_AgentDraft]) -> None:
        assumed = [(a.final.eta_y, a) for a in drafts if a.final is not None]
        if not assumed:
            return
        eta_y, obs = min(assumed, key=lambda t: t[0])
        for a in drafts:
            if a.behaviour is None or a.cls is None or a.cls.name != "scripted":
                continue
            with np.errstate(all="ignore"):
                v = a.behaviour.speed_bound()
            if v is not None and v > eta_y * (1.0 + 1e-12):
                self.err(
                    f"{a.path}.params.waypoints",
                    f"moves at up to {v:.6g} m/s, faster than eta_y = {eta_y:g} m/s assumed by "
                    f"{obs.name!r} ({obs.path}.strategy.eta_y): a scripted agent must respect "
                    "the speed the strategy agents assume",
                )

    def steps(self, doc: dict, drafts: list[_AgentDraft]) -> None:
        dt, duration = doc.get("dt"), doc.get("duration")
        if dt is None:
            return
        for a in drafts:
            s = a.strategy
            if a.runs_strategy and s is not None and "T0" in s and not dt <= s["T0"]:
                self.err(
                    "dt",
                    f"must be <= T0 of every strategy agent, got {dt!r} > "
                    f"{a.path}.strategy.T0 = {s['T0']!r}",
                )
        if duration is not None:
            msg = steps_problem(duration, dt)
            if msg:
                self.err("duration", msg)
                return
            for a in drafts:
                s = a.strategy
                if a.runs_strategy and s and s.get("sampling") == "fixed" and "period" in s:
                    msg = period_problem(s["period"], duration, dt)
                    if msg:
                        self.err(f"{a.path}.strategy.period", msg)

    def checks(self, doc: dict) -> Checks:
        c = doc.get("checks")
        if c is None:
            return Checks()
        lo, hi = c.get("min_observations"), c.get("max_observations")
        if lo is not None and hi is not None and lo > hi:
            self.err("checks.max_observations", f"must be >= min_observations = {lo}, got {hi}")
        return Checks(**c)

    # --- warnings ---

    def guarantee_warnings(
        self, agents: list[Agent], duration: float, dt: float
    ) -> list[ScenarioWarning]:
        out: list[ScenarioWarning] = []
        names = tuple(a.name for a in agents)
        fast = [
            i
            for i, a in enumerate(agents)
            if a.runs_strategy and a.strategy.sampling == "fixed" and a.strategy.period < dt
        ]
        if fast:
            period = min(agents[i].strategy.period for i in fast)
            out.append(
                make_warning(
                    "many-observations",
                    names=names,
                    agent_index=fast,
                    value=period,
                    limit=dt,
                    other=f"{duration / period * (len(agents) - 1):.3g}",
                )
            )
        horizon = min(duration, max(_scan_horizon(a.desired) for a in agents))
        if horizon < duration and horizon >= MAX_SCAN:
            out.append(make_warning("scan-horizon", value=MAX_SCAN))
        bounds = []
        for i, a in enumerate(agents):
            bounds.append(None if a.runs_strategy else self.speed_bound(i, a))
        if self.errors:
            return out
        try:
            # extreme values make some sides of the conditions inf or nan, which then fail
            with np.errstate(all="ignore"):
                out += guarantee_warnings(agents, horizon, bounds)
        except (CbcaError, ArithmeticError, ValueError) as e:
            self.err("agents", f"the conditions of the guarantee cannot be evaluated: {e}")
        return out

    def speed_bound(self, i: int, a: Agent) -> float | None:
        try:
            with np.errstate(all="ignore"):
                v = a.behaviour.speed_bound()
            return None if v is None else float(v)
        except Exception as e:  # noqa: BLE001 - plugin code: its fault, named
            self.err(
                f"agents[{i}].behaviour",
                plugin_fault(a.behaviour, a.name, "speed_bound", e, self.registry),
            )
            return None


@lru_cache(maxsize=256)
def _optimum(kw: tuple) -> Any:
    return optimum(**dict(kw))


def _scan_horizon(traj: Any) -> float:
    """How long a desired trajectory must be scanned for sup ||xdd_d + kappa xd_d|| (4.5)."""
    if isinstance(traj, FigureEight) and traj.omega != 0.0:
        return min(MAX_SCAN, 2.0 * math.pi / abs(traj.omega))
    if isinstance(traj, Waypoints):
        length = sum(math.dist(p, q) for p, q in zip(traj.points, traj.points[1:], strict=False))
        end = traj.start_time + length / traj.speed
        return min(MAX_SCAN, end + 1.0) if math.isfinite(end) else MAX_SCAN
    return 1.0  # set points and lines are exact; a circle's norm is constant
