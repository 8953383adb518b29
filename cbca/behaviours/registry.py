"""Finding behaviours: installed entry points of the group ``cbca.behaviours``, nothing else.

Behaviours, the built-in ones included, are found only through the entry points of
installed distributions (the built-ins are listed in cbca's own ``pyproject.toml``, so they
prove the plugin interface); nothing is ever imported from a path. Discovery follows
flake8's plugin finder, in four phases run once, on first use:

find
    Read the entry points of every installed distribution (:mod:`importlib.metadata`),
    importing nothing. A distribution found twice on ``sys.path`` counts once: the first
    copy, the one ``import`` would also use.
validate
    Check the names, still without importing: a name must match ``[A-Za-z][A-Za-z0-9_-]*``,
    and a name provided by two or more packages is a failure of *every* provider. No
    provider wins, so the behaviour a scenario gets never depends on the order of
    ``sys.path`` or of installation; the listing and the error of :meth:`Registry.get`
    say which packages clash. Doing this before loading keeps rejected plugins unimported.
load
    Import each remaining entry point. Any failure (an ``ImportError``, a missing attribute,
    an exception raised while importing, an object that is not a
    :class:`~cbca.behaviours.base.Behaviour` subclass, a class whose ``name`` is not the
    entry point's name, a malformed ``params`` schema) is recorded as a failed
    :class:`BehaviourInfo` naming the package, its version, the entry point and the cause;
    the other behaviours still load.
sort
    Order everything by name (then package), so listings and errors are deterministic.

Setting the environment variable ``CBCA_NO_PLUGINS=1`` switches entry-point discovery off:
a :class:`Registry` then only has the behaviours registered on it explicitly
(:meth:`Registry.register`). :func:`default_registry` registers cbca's own built-ins on it
in that case, so that the command line still works without any third-party code.
Tests use :func:`isolated_registry`, which never discovers anything (npe2's habit).
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata as metadata
import os
import re
import threading
import traceback
from dataclasses import dataclass
from functools import cache
from typing import Any

from cbca.behaviours.base import PARAM_KINDS, Behaviour, Param
from cbca.errors import BehaviourLoadError, CbcaError

#: The entry-point group that behaviours are registered under.
ENTRY_POINT_GROUP = "cbca.behaviours"

#: Environment variable; "1" (or "true", "yes") switches entry-point discovery off.
NO_PLUGINS_ENV = "CBCA_NO_PLUGINS"

#: Package name recorded for behaviours registered explicitly without a package.
LOCAL = "<local>"

_IMPORTLIB_DIR = os.path.dirname(importlib.__file__) + os.sep
_NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_\-]*\Z")


class UnknownBehaviourError(CbcaError):
    """No usable behaviour has the requested name.

    Attributes
    ----------
    name : str
        The name asked for.
    available : tuple of str
        The names that are usable, sorted.
    failures : tuple of BehaviourInfo
        The failed plugins of that name (empty when none has it): they explain why a
        behaviour that is installed cannot be used.
    """

    def __init__(
        self,
        name: str,
        available: tuple[str, ...],
        failures: tuple[BehaviourInfo, ...] = (),
    ):
        self.name = name
        self.available = tuple(available)
        self.failures = tuple(failures)
        installed = ", ".join(self.available) or "none"
        msg = f"unknown behaviour {name!r} (installed: {installed})"
        if self.failures:
            why = "; ".join(f"{f.package_version}: {f.error}" for f in self.failures)
            n = "a plugin" if len(self.failures) == 1 else "plugins"
            msg += f"; {n} of that name failed to load: {why}"
        else:
            close = difflib.get_close_matches(name, self.available, n=1)
            if close:
                msg += f"; did you mean {close[0]!r}?"
        super().__init__(msg)


@dataclass
class BehaviourInfo:
    """One behaviour entry point, loaded or failed.

    Parameters
    ----------
    name : str
        The entry point's name: the name scenarios use.
    package : str
        The distribution that provides it (as its metadata spells it), or ``"<local>"``.
    version : str
        The distribution's version ("" when unknown).
    value : str
        The entry point's value, ``"module:Class"``.
    cls : type of Behaviour or None
        The loaded class; None when loading failed.
    error : str or None
        Why it failed (it names the entry point value and the cause); None when loaded.
    """

    name: str
    package: str
    version: str
    value: str
    cls: type[Behaviour] | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        """True when the behaviour loaded and can be used."""
        return self.cls is not None and self.error is None

    @property
    def package_version(self) -> str:
        """``package==version`` (just the package when the version is unknown)."""
        return f"{self.package}=={self.version}" if self.version else self.package

    @property
    def message(self) -> str:
        """A one-line sentence for a failure (empty for a loaded behaviour)."""
        if self.error is None:
            return ""
        return f"behaviour {self.name!r} from {self.package_version} failed to load: {self.error}"

    def _key(self) -> tuple[str, str, str]:
        return (self.name, _normalise(self.package), self.value)


def _normalise(dist_name: str) -> str:
    # PEP 503 normalisation: "Cbca_Orbit" and "cbca-orbit" are one distribution.
    return re.sub(r"[-_.]+", "-", dist_name).lower()


def _plugins_disabled() -> bool:
    return os.environ.get(NO_PLUGINS_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def _cause(exc: BaseException) -> str:
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _where(exc: BaseException) -> str:
    # the innermost frame outside the import machinery: where in the plugin it failed
    frames = [
        f
        for f in traceback.extract_tb(exc.__traceback__)
        if not f.filename.startswith(("<", _IMPORTLIB_DIR)) and f.filename != __file__
    ]
    if not frames:
        return ""
    f = frames[-1]
    return f" (at {os.path.basename(f.filename)}:{f.lineno})"


def _describe_object(obj: Any) -> str:
    if isinstance(obj, type):
        return f"class {obj.__module__}.{obj.__qualname__}"
    return f"a {type(obj).__name__}"


def _check_class(obj: Any, name: str, value: str) -> str | None:
    """Why ``obj`` cannot be the behaviour ``name`` (None when it can)."""
    if not (isinstance(obj, type) and issubclass(obj, Behaviour)) or obj is Behaviour:
        return (
            f"{value!r} is {_describe_object(obj)}, "
            "not a subclass of cbca.behaviours.base.Behaviour"
        )
    if obj.name != name:
        return f"{value!r} has name {obj.name!r}, not the entry point's name {name!r}"
    params = obj.params
    if not isinstance(params, tuple) or not all(isinstance(p, Param) for p in params):
        return f"{value!r}: params must be a tuple of cbca.behaviours.base.Param"
    seen: set[str] = set()
    for p in params:
        if p.kind not in PARAM_KINDS:
            return f"{value!r}: parameter {p.name!r} has unknown kind {p.kind!r}"
        if p.name in seen:
            return f"{value!r}: parameter {p.name!r} is declared twice"
        seen.add(p.name)
    return None


@dataclass
class _Found:
    """An entry point read in the find phase (nothing imported yet)."""

    entry_point: metadata.EntryPoint | None
    info: BehaviourInfo


def _find() -> list[_Found]:
    """Phase 1: the group's entry points of every installed distribution, unimported."""
    found: list[_Found] = []
    seen: set[str] = set()
    for dist in metadata.distributions():
        # Cheap first: the name from the dist-info folder's name (what the standard
        # library's entry_points() deduplicates by) and entry_points.txt as text. Parsing
        # every distribution's METADATA for its name and version cost ~0.1 s per command
        # (benchmarks/README.md, start-up); only a distribution naming the group needs it.
        fast_key = _normalise(getattr(dist, "_normalized_name", None) or "")
        if fast_key:
            if fast_key in seen:
                continue
            try:
                text = dist.read_text("entry_points.txt") or ""
            except Exception:  # unreadable: the full path below reports it
                text = ENTRY_POINT_GROUP
            if ENTRY_POINT_GROUP not in text:
                seen.add(fast_key)
                continue
        try:
            dist_name = dist.metadata["Name"] or ""
            version = dist.version or ""
        except Exception:  # a broken dist-info folder of some unrelated package
            continue
        key = _normalise(dist_name)
        if not dist_name or key in seen:
            continue
        seen.add(key)
        try:
            eps = [ep for ep in dist.entry_points if ep.group == ENTRY_POINT_GROUP]
        except Exception as exc:
            text = dist.read_text("entry_points.txt") or ""
            if ENTRY_POINT_GROUP in text:
                found.append(
                    _Found(
                        None,
                        BehaviourInfo(
                            "<unreadable>",
                            dist_name,
                            version,
                            "entry_points.txt",
                            error=f"cannot read entry_points.txt: {_cause(exc)}",
                        ),
                    )
                )
            continue
        for ep in eps:
            found.append(_Found(ep, BehaviourInfo(ep.name, dist_name, version, ep.value)))
    return found


def _validate(items: list[_Found]) -> list[_Found]:
    """Phase 2: bad names and names given by several packages become failures.

    Returns the items without exact repeats (one package listing one entry point twice).
    """
    out: list[_Found] = []
    keys: set[tuple[str, str, str]] = set()
    by_name: dict[str, list[_Found]] = {}
    for item in items:
        info = item.info
        if info._key() in keys:
            continue
        keys.add(info._key())
        out.append(item)
        if info.error is not None:
            continue
        if not _NAME_RE.match(info.name):
            info.error = (
                f"entry point {info.name!r} = {info.value!r}: a behaviour name must match "
                "[A-Za-z][A-Za-z0-9_-]*"
            )
            continue
        by_name.setdefault(info.name, []).append(item)
    for name, providers in by_name.items():
        if len(providers) < 2:
            continue
        providers.sort(key=lambda f: f.info._key())
        for item in providers:
            others = ", ".join(
                f"{o.info.package_version} ({o.info.value!r})" for o in providers if o is not item
            )
            item.info.error = (
                f"{item.info.value!r}: the name {name!r} is also provided by {others}; "
                "none of them is used until all but one are uninstalled"
            )
    return out


def _load(item: _Found) -> None:
    """Phase 3: import one entry point; any failure is recorded, never raised."""
    info = item.info
    if info.error is not None or item.entry_point is None:
        return
    try:
        obj = item.entry_point.load()
    except (Exception, SystemExit) as exc:  # a plugin's import may fail in any way
        info.error = f"importing {info.value!r} raised {_cause(exc)}{_where(exc)}"
        return
    try:
        problem = _check_class(obj, info.name, info.value)
    except Exception as exc:  # e.g. a metaclass whose attribute access raises
        problem = f"{info.value!r} could not be inspected: {_cause(exc)}"
    if problem is not None:
        info.error = problem
        return
    info.cls = obj


class Registry:
    """The behaviours available to a run, by name.

    Parameters
    ----------
    discover : bool
        Read the installed entry points of group ``cbca.behaviours`` (unless the
        environment variable ``CBCA_NO_PLUGINS=1`` is set when loading happens). With
        False, only behaviours given to :meth:`register` are known.

    Notes
    -----
    Discovery is lazy: it runs on the first call that needs it, once. Failures never raise
    there; they are in :meth:`failures` and in the message of :meth:`get`.
    """

    def __init__(self, discover: bool = True):
        self._discover = discover
        self._loaded = False
        self._lock = threading.RLock()
        self._infos: list[BehaviourInfo] = []
        self._by_name: dict[str, BehaviourInfo] = {}

    # -- phases -----------------------------------------------------------------------

    def discover(self) -> None:
        """Run discovery now instead of on first use (a no-op when it already ran).

        Raises
        ------
        RuntimeError
            On a registry made with ``discover=False`` (such as :func:`isolated_registry`).
        """
        if not self._discover:
            raise RuntimeError(
                "this registry is isolated and refuses discovery; register behaviours on it"
            )
        self._ensure_loaded()

    def _ensure_loaded(self) -> None:
        if self._loaded:
            return
        with self._lock:
            if self._loaded:
                return
            items = _find() if self._discover and not _plugins_disabled() else []
            items = _validate(items)
            for item in items:
                _load(item)
            self._infos.extend(item.info for item in items)
            self._rebuild()
            self._loaded = True

    def _rebuild(self) -> None:
        self._infos.sort(key=BehaviourInfo._key)
        self._by_name = {i.name: i for i in self._infos if i.ok}

    # -- registration -----------------------------------------------------------------

    def register(self, cls: type[Behaviour], package: str = LOCAL) -> type[Behaviour]:
        """Add a behaviour class explicitly (for tests and embedding applications).

        Parameters
        ----------
        cls : type of Behaviour
            The class; it is registered under ``cls.name``.
        package : str
            The package recorded for it in listings.

        Returns
        -------
        type of Behaviour
            ``cls``, so that ``register`` can be used as a class decorator.

        Raises
        ------
        BehaviourLoadError
            When ``cls`` is not a Behaviour subclass with a valid name and parameter
            schema, or another behaviour of that name is already known (a failed plugin of
            that name counts). Registering the same class twice is a no-op.
        """
        value = f"{cls.__module__}:{cls.__qualname__}" if isinstance(cls, type) else repr(cls)
        name = getattr(cls, "name", "")
        if not (isinstance(cls, type) and issubclass(cls, Behaviour)) or cls is Behaviour:
            raise BehaviourLoadError(f"cannot register {_check_class(cls, name, value)}")
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise BehaviourLoadError(
                f"cannot register {value!r}: a behaviour name must match "
                f"[A-Za-z][A-Za-z0-9_-]*, got {name!r}"
            )
        problem = _check_class(cls, name, value)
        if problem is not None:
            raise BehaviourLoadError(f"cannot register {problem}")
        with self._lock:
            self._ensure_loaded()
            for info in self._infos:
                if info.name != name:
                    continue
                if info.cls is cls and info.ok:
                    return cls
                raise BehaviourLoadError(
                    f"cannot register {value!r} as {name!r}: that name is already provided "
                    f"by {info.package_version} ({info.value!r})"
                )
            self._infos.append(BehaviourInfo(name, package, _version_of(package), value, cls))
            self._rebuild()
        return cls

    # -- queries ----------------------------------------------------------------------

    def get(self, name: str) -> type[Behaviour]:
        """The behaviour class of that name.

        Raises
        ------
        UnknownBehaviourError
            When no usable behaviour has that name; the message lists the installed names
            and, when a plugin of that name failed to load, says which one and why.
        """
        self._ensure_loaded()
        info = self._by_name.get(name)
        if info is not None:
            return info.cls  # type: ignore[return-value]
        failed = tuple(i for i in self._infos if i.name == name and not i.ok)
        raise UnknownBehaviourError(name, tuple(self._by_name), failed)

    def __contains__(self, name: object) -> bool:
        self._ensure_loaded()
        return name in self._by_name

    def names(self) -> list[str]:
        """The usable behaviour names, sorted."""
        self._ensure_loaded()
        return list(self._by_name)

    def infos(self) -> list[BehaviourInfo]:
        """Every behaviour entry, loaded and failed, sorted by name then package."""
        self._ensure_loaded()
        return list(self._infos)

    def failures(self) -> list[BehaviourInfo]:
        """The entries that failed to load or validate, sorted by name then package."""
        return [i for i in self.infos() if not i.ok]


def provider(cls: type, registry: Registry | None = None) -> str:
    """The distribution that provides a behaviour class, ``"cbca-orbit==0.1.0"``.

    Looked up among the default registry's entries, then by the class's top-level module;
    ``"<local>"`` when neither knows it (a class registered by hand or defined in a test).
    """
    for reg in (registry, default_registry()):
        try:
            for info in reg.infos() if reg is not None else ():
                if info.cls is cls:
                    return info.package_version
        except Exception:  # noqa: BLE001 - naming the culprit must not fail in turn
            pass
    top = getattr(cls, "__module__", "").split(".")[0]
    try:
        dists = metadata.packages_distributions().get(top, [])
    except Exception:  # noqa: BLE001
        dists = []
    if dists:
        v = _version_of(dists[0])
        return f"{dists[0]}=={v}" if v else dists[0]
    return LOCAL


def plugin_fault(
    behaviour: Any,
    agent: str | None,
    call: str,
    exc: BaseException,
    registry: Registry | None = None,
) -> str:
    """One sentence for an exception raised by a behaviour's own code (a plugin's fault).

    Parameters
    ----------
    behaviour : Behaviour instance or class
        The behaviour whose method raised.
    agent : str or None
        The agent's name.
    call : str
        The method that raised (``"pack"``, ``"check"``, ``"speed_bound"``, ...).
    exc : BaseException
        What it raised.
    registry : Registry, optional
        Where the behaviour was found (to name its distribution).

    Returns
    -------
    str
        ``behaviour 'orbit' of agent 'buoy' (from cbca-orbit==0.1.0): its pack() raised
        ZeroDivisionError: division by zero (at __init__.py:12); this is a fault of that
        plugin, not of the scenario``.
    """
    cls = behaviour if isinstance(behaviour, type) else type(behaviour)
    name = getattr(cls, "name", "") or cls.__name__
    who = f" of agent {agent!r}" if agent else ""
    return (
        f"behaviour {name!r}{who} (from {provider(cls, registry)}): its {call}() raised "
        f"{_cause(exc)}{_where(exc)}; this is a fault of that plugin, not of the scenario"
    )


def _version_of(package: str) -> str:
    if package == LOCAL:
        return ""
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return ""


@cache
def default_registry() -> Registry:
    """The process-wide registry used by scenarios and the command line.

    With ``CBCA_NO_PLUGINS=1`` it discovers nothing and has only cbca's built-ins,
    registered explicitly (``default_registry.cache_clear()`` forgets the instance).
    """
    if _plugins_disabled():
        from cbca.behaviours.builtin import BUILTINS

        reg = Registry()  # finds nothing while the variable is set
        for cls in BUILTINS:
            reg.register(cls, package="cbca")
        return reg
    return Registry()


def isolated_registry() -> Registry:
    """A registry that refuses discovery, for tests: register throwaway behaviours on it."""
    return Registry(discover=False)


# -- description and listing ------------------------------------------------------------


def _defaults_instance(cls: type[Behaviour]) -> Behaviour:
    # kinematic is a property of an instance and may depend on the values: evaluate it
    # with the defaults, bypassing validation (required parameters have no default).
    inst = cls.__new__(cls)
    inst.values = {p.name: p.default for p in cls.params}
    return inst


def _mode(cls: type[Behaviour]) -> tuple[bool | None, bool]:
    if cls.strategy:
        return False, True
    try:
        return bool(_defaults_instance(cls).kinematic), False
    except Exception:
        return None, False


def describe(info: BehaviourInfo) -> dict[str, Any]:
    """A plain description of a behaviour entry, for listings.

    Parameters
    ----------
    info : BehaviourInfo
        An entry of :meth:`Registry.infos`.

    Returns
    -------
    dict
        ``name``, ``package``, ``version``, ``value``, ``summary``, ``kinematic`` (with the
        default parameters; None when that cannot be told), ``strategy``, ``error`` (None
        when loaded) and ``params``: a list of dicts with ``name``, ``kind``, ``unit``,
        ``default``, ``required``, ``doc``, ``choices``, ``minimum``, ``bounds`` (as text,
        ``"> 0"``), ``symbol``.
    """
    out: dict[str, Any] = {
        "name": info.name,
        "package": info.package,
        "version": info.version,
        "value": info.value,
        "summary": "",
        "kinematic": None,
        "strategy": None,
        "error": info.error,
        "params": [],
    }
    cls = info.cls
    if cls is None or not info.ok:
        return out
    kinematic, strategy = _mode(cls)
    out["summary"] = cls.summary or (cls.__doc__ or "").strip().split("\n")[0]
    out["kinematic"] = kinematic
    out["strategy"] = strategy
    out["params"] = [
        {
            "name": p.name,
            "kind": p.kind,
            "unit": p.unit,
            "default": p.default,
            "required": p.required,
            "doc": p.doc,
            "choices": list(p.choices),
            "minimum": p.gt if p.gt is not None else p.ge,
            "bounds": p.bounds_text(),
            "symbol": p.symbol,
        }
        for p in cls.params
    ]
    return out


def _mode_word(d: dict[str, Any]) -> str:
    if d["strategy"]:
        return "strategy"
    if d["kinematic"] is None:
        return "?"
    return "kinematic" if d["kinematic"] else "dynamic"


def _param_line(p: dict[str, Any]) -> str:
    kind = p["kind"]
    if p["choices"]:
        kind += " " + "|".join(p["choices"])
    bits = [kind]
    if p["unit"]:
        bits.append(f"[{p['unit']}]")
    if p["required"]:
        bits.append("required")
    elif p["default"] is not None:
        bits.append(f"default {p['default']!r}")
    else:
        bits.append("optional")
    return f"    {p['name']} ({', '.join(bits)}): {p['doc']}"


def format_listing(registry: Registry) -> str:
    """The plain-text table printed by ``cbca behaviours``.

    One row per usable behaviour (name, package, version, kinematic/dynamic/strategy,
    summary), followed by its parameters with kind, unit and default; then one line per
    failure: ``FAILED  name  package==version: cause``.

    Parameters
    ----------
    registry : Registry
        The registry to list (discovery runs if it has not yet).

    Returns
    -------
    str
        The listing, ending with a newline.
    """
    infos = registry.infos()
    rows = [describe(i) for i in infos if i.ok]
    lines: list[str] = []
    if rows:
        head = ("NAME", "PACKAGE", "VERSION", "TYPE", "SUMMARY")
        cells = [(d["name"], d["package"], d["version"], _mode_word(d), d["summary"]) for d in rows]
        widths = [max(len(c[k]) for c in [head, *cells]) for k in range(4)]

        def fmt(c: tuple[str, ...]) -> str:
            return "  ".join(c[k].ljust(widths[k]) for k in range(4)) + "  " + c[4]

        lines.append(fmt(head).rstrip())
        for d, c in zip(rows, cells, strict=True):
            lines.append(fmt(c).rstrip())
            lines.extend(_param_line(p) for p in d["params"])
    else:
        lines.append("no behaviours installed")
    failed = [i for i in infos if not i.ok]
    if failed:
        lines.append("")
        for i in failed:
            lines.append(f"FAILED  {i.name}  {i.package_version}: {i.error}")
    return "\n".join(lines) + "\n"


__all__ = [
    "ENTRY_POINT_GROUP",
    "LOCAL",
    "NO_PLUGINS_ENV",
    "BehaviourInfo",
    "Registry",
    "UnknownBehaviourError",
    "default_registry",
    "describe",
    "format_listing",
    "isolated_registry",
    "plugin_fault",
    "provider",
]
