"""The commands that write or list files: ``behaviours``, ``new``, ``schema``,
``new-behaviour``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cbca.cli import app
from cbca.cli.common import _err


@app.command()
def behaviours() -> None:
    """List the installed behaviours, the package each comes from, and their parameters."""
    from cbca.behaviours.registry import default_registry, format_listing
    from cbca.output import safe

    reg = default_registry()
    text = format_listing(reg)  # the listing ends with its newline
    typer.echo("\n".join(safe(line) for line in text.rstrip("\n").split("\n")))


@app.command()
def new(
    name: Annotated[
        str,
        typer.Argument(help="Scenario name; writes NAME.toml (or the path given with --output)."),
    ],
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Where to write.", metavar="FILE.toml")
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Write a commented starting scenario that runs as it is."""
    import shlex

    from cbca.errors import OutputError
    from cbca.output import safe
    from cbca.run import write_atomic
    from cbca.scenario import template

    path = output or Path(name if name.endswith(".toml") else f"{name}.toml")
    try:
        if path.exists() and not force:
            _err(f"{safe(path)}: exists already (use --force to overwrite)")
            raise typer.Exit(2)
        write_atomic(path, template(Path(name).stem))
    except OutputError as e:  # read-only, not a folder, a name too long for the file system
        _err(safe(str(e)))
        raise typer.Exit(2) from None
    except OSError as e:
        _err(f"{safe(path)}: cannot write: {e.strerror or e}")
        raise typer.Exit(2) from None
    typer.echo(f"wrote {safe(path)}; run it with: cbca run {safe(shlex.quote(str(path)))}")


@app.command()
def schema(
    output: Annotated[
        Path | None,
        typer.Option(
            "--output", "-o", help="Write the page here instead of printing it.", metavar="FILE"
        ),
    ] = None,
    json_schema: Annotated[
        bool,
        typer.Option(
            "--json-schema",
            help="Write a JSON Schema of the format (with the installed behaviours' "
            "parameters) for editors: see docs/editors.md.",
        ),
    ] = False,
) -> None:
    """Print the scenario file format (every key: meaning, unit, default, chapter symbol)."""
    if json_schema:
        import json

        from cbca.scenario.schema import json_schema as make

        text = json.dumps(make(), indent=2) + "\n"
    else:
        from cbca.scenario import schema_markdown

        text = schema_markdown()
    if output is None:
        typer.echo(text, nl=False)
    else:
        from cbca.errors import OutputError
        from cbca.run import write_atomic

        try:
            write_atomic(output, text)
        except OutputError as e:
            _err(str(e))
            raise typer.Exit(2) from None
        except OSError as e:
            _err(f"{output}: cannot write: {e.strerror or e}")
            raise typer.Exit(2) from None
        typer.echo(f"wrote {output}")


@app.command("new-behaviour")
def new_behaviour(
    name: Annotated[
        str,
        typer.Argument(help="Behaviour name (letters, digits, _); the package is cbca-NAME."),
    ],
    output: Annotated[
        Path | None,
        typer.Option(
            "--output", "-o", help="Folder to create (default: ./cbca-NAME).", metavar="DIR"
        ),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Write into an existing folder, replacing its files.")
    ] = False,
) -> None:
    """Write a behaviour plugin package (entry point, kernel, class, test) that works as it is."""
    from cbca.behaviours.scaffold import ScaffoldError, scaffold
    from cbca.errors import OutputError
    from cbca.run import write_atomic

    try:
        files = scaffold(name)
    except ScaffoldError as e:
        _err(f"cbca new-behaviour: error: {e}")
        raise typer.Exit(2) from None
    root = output or Path(f"cbca-{name.lower().replace('_', '-')}")
    if root.exists() and not force:
        _err(f"{root}: exists already (use --force to write into it)")
        raise typer.Exit(2)
    try:
        for rel, text in files.items():
            path = root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, text)
    except OutputError as e:
        _err(str(e))
        raise typer.Exit(2) from None
    except OSError as e:
        _err(f"{e.filename or root}: cannot write: {e.strerror or e}")
        raise typer.Exit(2) from None
    typer.echo(
        f"wrote {root}/ ({len(files)} files); next: pip install -e {root} && "
        f"python -m pytest {root}/tests"
    )
