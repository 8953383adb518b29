"""What the command modules share: the FILES argument, --quiet, printing to stderr."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

FilesArg = Annotated[
    list[Path],
    typer.Argument(
        help="Scenario files (TOML) or folders (their `*.toml`, sorted); shell globs such as "
        "`scenarios/*.toml` work.",
        metavar="FILES",
        show_default=False,
        readable=False,  # an unreadable file is reported with the others, not refused here
    ),
]
QuietOpt = Annotated[
    bool,
    typer.Option("--quiet", "-q", help="Print only errors and what failed: no table, no progress."),
]


def _err(msg: str) -> None:
    typer.echo(msg, err=True)


def _err_safe(msg: str) -> None:
    """A message that may quote a user's file: control characters escaped, line by line
    (lines end at "\n" only: str.splitlines would also end one at a NEL, \x85, or a
    \u2028 inside a quoted name, and print it as a line break)."""
    from cbca.output import safe

    _err("\n".join(safe(line) for line in str(msg).split("\n")))
