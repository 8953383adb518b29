"""What the command line needs besides typer: option values converted without pydantic,
folder arguments, whether ``--spawn`` can open a viewer.

Nothing here imports typer (:mod:`cbca.cli` does) or numba: the checks are cheap enough to run
before every command.
"""

from __future__ import annotations

import os
import sys
import types
import typing
from pathlib import Path


def _boolean(value) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "y", "on", "t"):
        return True
    if text in ("0", "false", "no", "n", "off", "f"):
        return False
    raise ValueError(value)


_PLAIN = {str: str, int: int, float: float, Path: Path, bool: _boolean}
_WORDS = {int: "an integer", float: "a number", bool: "true or false", Path: "a path"}


def plain_kind(annotation) -> tuple[type | None, bool]:
    """``(kind, many)`` of an option's annotation when :func:`convert` handles it (``kind``
    None otherwise): str, int, float, bool, Path, ``X | None`` and ``list[X]`` of those."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        annotation = args[0] if len(args) == 1 else None
    many = typing.get_origin(annotation) is list
    if many:
        (annotation,) = typing.get_args(annotation)
    return (annotation if annotation in _PLAIN else None), many


def convert(kind: type, value, lo=None, hi=None):
    """``value`` (text from the command line, or a default) as ``kind``, within [lo, hi];
    ValueError with the reason in words otherwise."""
    if kind is str and isinstance(value, str):
        return value
    try:
        v = _PLAIN[kind](value)
        if kind is float and v != v:
            raise ValueError(value)  # NaN is not a number an option can mean
    except (TypeError, ValueError):
        raise ValueError(f"must be {_WORDS.get(kind, kind.__name__)}, got {value!r}") from None
    if lo is not None and v < lo:
        raise ValueError(f"must be >= {lo:g}, got {value}")
    if hi is not None and v > hi:
        raise ValueError(f"must be <= {hi:g}, got {value}")
    return v


def expand(files: list[Path], keep_missing: bool = False) -> tuple[list[Path], list[str]]:
    """Files as given, folders replaced by their ``*.toml`` (sorted); and the problems.

    With ``keep_missing`` a path that is not a file, or a folder without ``*.toml`` files,
    stays in the list: the runner reports it as an invalid file, in the JSON and JUnit
    reports too.
    """
    paths: list[Path] = []
    problems: list[str] = []
    for f in files:
        if f.is_dir():
            found = sorted(p for p in f.glob("*.toml") if p.is_file())
            if not found and keep_missing:
                paths.append(f)  # reported by the runner, in the reports too
            elif not found:
                problems.append(f"{f}: no *.toml files in this folder")
            paths += found
        elif f.is_file() or keep_missing:
            paths.append(f)
        else:
            problems.append(f"{f}: no such file")
    return paths, problems


def spawn_problem() -> str | None:
    """Why ``--spawn`` cannot open a viewer here (no display on Linux), or None."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return (
            "--spawn: no display to open the Rerun viewer on (DISPLAY and WAYLAND_DISPLAY "
            "are not set); record to a file (the default, --out DIR) and open it with "
            "`rerun FILE.rrd` where there is a display, or stream with --connect URL"
        )
    return None
