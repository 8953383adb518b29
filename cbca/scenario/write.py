"""Write scenarios back to TOML (tomli-w), and read or change keys by key path.

Key paths are the ones error messages use: ``agents[0].strategy.T0``, ``checks.omega``,
``agents[1].params.waypoints[2][0]``; keys that are not bare TOML keys are double-quoted
(``agents[0].params."odd key"``). A sweep takes a loaded scenario's ``raw``, copies it, sets
keys with :func:`set_key` and validates the result with :func:`cbca.scenario.loads` of
:func:`dumps`.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from cbca.errors import ScenarioError
from cbca.scenario.schema import join

__all__ = ["KeyPathError", "delete_key", "dump", "dumps", "get_key", "parse_key", "set_key"]


class KeyPathError(ScenarioError, KeyError):
    """A key path is malformed or names nothing (also a :class:`KeyError`)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


# --- writing ---------------------------------------------------------------------------------


def _plain(value: Any, path: str) -> Any:
    """``value`` as plain Python that tomli-w accepts; None values of tables are dropped."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"{path or 'scenario'}: table keys must be strings, got {k!r}")
            if v is not None:
                out[k] = _plain(v, join(path, k))
        return out
    if isinstance(value, list | tuple):
        out_list = []
        for j, v in enumerate(value):
            if v is None:
                raise TypeError(f"{path}[{j}]: TOML has no null (None) array elements")
            out_list.append(_plain(v, f"{path}[{j}]"))
        return out_list
    if isinstance(value, bool):
        return bool(value)
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value)
    return value


def dumps(raw: dict) -> str:
    """A scenario table as TOML text.

    numpy scalars and arrays become Python numbers and lists, tuples become arrays, and keys
    whose value is ``None`` are left out (TOML has no null).

    Parameters
    ----------
    raw : dict
        The scenario as parsed TOML (e.g. :attr:`cbca.scenario.Scenario.raw`).

    Returns
    -------
    str
        The TOML document.

    Raises
    ------
    TypeError
        For a value TOML cannot hold (the message names its key path).
    """
    return tomli_w.dumps(_plain(raw, ""))


def dump(raw: dict, path: str | Path) -> None:
    """Write a scenario table to a TOML file, atomically.

    The text is written to a temporary file in the same directory, flushed to disk and moved
    over ``path`` with :func:`os.replace`, so a reader never sees a half-written file and a
    failure leaves the old file as it was.

    Parameters
    ----------
    raw : dict
        The scenario as parsed TOML.
    path : str or Path
        The file to write.

    Raises
    ------
    TypeError
        As in :func:`dumps` (nothing is written then).
    OSError
        When the file cannot be written.
    """
    data = dumps(raw).encode("utf-8")
    target = Path(path)
    directory = target.parent
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fp:
            fp.write(data)
            fp.flush()
            os.fsync(fp.fileno())
        try:
            mode = target.stat().st_mode & 0o7777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


# --- key paths -------------------------------------------------------------------------------

_TOKEN = re.compile(
    r"""
    (?P<bare>[A-Za-z0-9_-]+)
  | "(?P<quoted>(?:[^"\\]|\\.)*)"
  | \[(?P<index>\d+)\]
  | (?P<dot>\.)
    """,
    re.VERBOSE,
)


def parse_key(path: str) -> list[str | int]:
    """Split a key path into keys (str) and 0-based indices (int).

    Parameters
    ----------
    path : str
        E.g. ``'agents[0].strategy.T0'`` or ``'agents[1].params."odd key"'``.

    Returns
    -------
    list of str or int
        ``['agents', 0, 'strategy', 'T0']``.

    Raises
    ------
    KeyPathError
        When the path is malformed.
    """
    out: list[str | int] = []
    pos = 0
    expect_key = True  # at the start and after a dot
    while pos < len(path):
        m = _TOKEN.match(path, pos)
        if m is None:
            raise KeyPathError(f"malformed key path {path!r} at character {pos + 1}")
        if m.group("dot") is not None:
            if expect_key:
                raise KeyPathError(f"malformed key path {path!r}: empty key at {pos + 1}")
            expect_key = True
        elif m.group("index") is not None:
            if expect_key:
                raise KeyPathError(f"malformed key path {path!r}: index without a key")
            out.append(int(m.group("index")))
        else:
            if not expect_key:
                raise KeyPathError(f"malformed key path {path!r}: missing '.' at {pos + 1}")
            if m.group("bare") is not None:
                out.append(m.group("bare"))
            else:
                out.append(json.loads(f'"{m.group("quoted")}"'))
            expect_key = False
        pos = m.end()
    if expect_key:
        raise KeyPathError(f"malformed key path {path!r}: it must end with a key or an index")
    return out


def _show(parts: list[str | int]) -> str:
    s = ""
    for p in parts:
        s = f"{s}[{p}]" if isinstance(p, int) else join(s, p)
    return s


def _step(node: Any, part: str | int, done: list[str | int], path: str) -> Any:
    if isinstance(part, int):
        if not isinstance(node, list):
            raise KeyPathError(f"{path}: {_show(done) or 'the scenario'} is not an array")
        if part >= len(node):
            raise KeyPathError(f"{path}: {_show(done)} has {len(node)} entries, no index {part}")
        return node[part]
    if not isinstance(node, dict):
        raise KeyPathError(f"{path}: {_show(done)} is not a table")
    if part not in node:
        raise KeyPathError(f"{path}: no key {_show([*done, part])}")
    return node[part]


def get_key(raw: dict, path: str) -> Any:
    """The value at a key path.

    Parameters
    ----------
    raw : dict
        The scenario as parsed TOML.
    path : str
        E.g. ``"agents[0].strategy.T0"``.

    Returns
    -------
    Any
        The value (not a copy).

    Raises
    ------
    KeyPathError
        When the path is malformed or names nothing.
    """
    parts = parse_key(path)
    node: Any = raw
    for i, part in enumerate(parts):
        node = _step(node, part, parts[:i], path)
    return node


def set_key(raw: dict, path: str, value: Any) -> None:
    """Set the value at a key path, in place.

    Missing tables on the way are created; an index may name an existing array entry or,
    one past the end, a new one (appended).

    Parameters
    ----------
    raw : dict
        The scenario as parsed TOML (changed in place).
    path : str
        E.g. ``"agents[0].strategy.T0"``.
    value : Any
        The new value (numpy values are converted by :func:`dumps`).

    Raises
    ------
    KeyPathError
        When the path is malformed, or goes through something that is not a table or an
        array, or indexes past the end of an array.
    """
    parts = parse_key(path)
    node: Any = raw
    for i, part in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(part, str) and isinstance(node, dict) and part not in node:
            node[part] = [] if isinstance(nxt, int) else {}
        node = _step(node, part, parts[:i], path)
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list):
            raise KeyPathError(f"{path}: {_show(parts[:-1])} is not an array")
        if last == len(node):
            node.append(value)
        elif last < len(node):
            node[last] = value
        else:
            raise KeyPathError(f"{path}: {_show(parts[:-1])} has {len(node)} entries")
    else:
        if not isinstance(node, dict):
            raise KeyPathError(f"{path}: {_show(parts[:-1]) or 'the scenario'} is not a table")
        node[last] = value


def delete_key(raw: dict, path: str) -> Any:
    """Remove the key (or array entry) at a key path and return its value.

    Parameters
    ----------
    raw : dict
        The scenario as parsed TOML (changed in place).
    path : str
        E.g. ``"agents[0].strategy.T0"``.

    Returns
    -------
    Any
        The removed value.

    Raises
    ------
    KeyPathError
        When the path is malformed or names nothing.
    """
    parts = parse_key(path)
    parent = get_key(raw, _show(parts[:-1])) if len(parts) > 1 else raw
    _step(parent, parts[-1], parts[:-1], path)
    return parent.pop(parts[-1])
