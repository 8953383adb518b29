"""``cbca run``, ``cbca validate``, ``cbca view`` and ``cbca explain``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from cbca.cli import app, resume_gc
from cbca.cli.common import FilesArg, QuietOpt, _err, _err_safe
from cbca.record import DEFAULT_PORT


@app.command()
def run(
    files: FilesArg,
    report: Annotated[
        Path | None, typer.Option("--report", help="Write a JSON report here.", metavar="FILE.json")
    ] = None,
    junit: Annotated[
        Path | None,
        typer.Option(
            "--junit", help="Write JUnit XML here (one test case per scenario).", metavar="FILE.xml"
        ),
    ] = None,
    out: Annotated[
        Path, typer.Option("--out", help="Folder of the recordings.", metavar="DIR")
    ] = Path("recordings"),
    no_record: Annotated[
        bool, typer.Option("--no-record", help="Do not write recordings.")
    ] = False,
    record_rate: Annotated[
        float | None,
        typer.Option(
            "--record-rate",
            help="Recorded samples per simulated second, > 0 (default: the scenario's "
            "record_rate, 100 Hz).",
            metavar="HZ",
            min=1e-6,
        ),
    ] = None,
    spawn: Annotated[
        bool, typer.Option("--spawn", help="Start a Rerun viewer and stream to it.")
    ] = False,
    connect: Annotated[
        str | None,
        typer.Option(
            "--connect", help="Stream to a running Rerun viewer at this URL.", metavar="URL"
        ),
    ] = None,
    jobs: Annotated[
        int,
        typer.Option(
            "--jobs",
            "-j",
            help="Scenarios run in N >= 1 parallel processes (results identical to --jobs 1).",
            metavar="N",
            min=1,
        ),
    ] = 1,
    quiet: QuietOpt = False,
    wide: Annotated[
        bool, typer.Option("--wide", help="Every column of the table, as wide as it needs.")
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show tracebacks of internal errors.")
    ] = False,
) -> None:
    """Validate and run scenarios, print a summary and why each failure failed; gate on the checks.

    Exit code: 0 every scenario met its expectation; 1 some did not (or crashed, or a
    behaviour failed); 2 some file was invalid, missing or too large for memory (the valid
    ones still ran), an output could not be written, or `--spawn` has no display; 3 an
    internal error of cbca; 130 interrupted (Ctrl-C), 143 terminated (SIGTERM), with the
    report of what finished.
    """
    from cbca import cli_support, output

    if spawn and (problem := cli_support.spawn_problem()):
        _err(f"cbca run: error: {problem}")
        raise typer.Exit(2)
    found, problems = cli_support.expand(files, keep_missing=True)
    for m in problems:
        _err_safe(m)
    from cbca import run as runner

    paths = [str(f) for f in found]
    opts = runner.RunOptions(
        record=not no_record,
        out_dir=str(out),
        record_rate=record_rate,
        spawn=spawn,
        connect=connect,
    )
    show_progress = not quiet and output._isatty(sys.stderr)
    from cbca.errors import CbcaError

    try:
        with output.Progress(enabled=show_progress, total=len(paths)) as show:

            def on_event(ev) -> None:
                if ev.kind not in ("warning", "compiling", "start"):
                    resume_gc()  # start-up is over (cbca.cli.pause_gc)
                if ev.kind == "warning":
                    _err_safe(f"warning: {ev.file}: {ev.message}")
                else:
                    show.event(ev)

            if jobs > 1:
                resume_gc()
            loops = runner.cold_loops(paths)  # the files read only when a loop is cold
            if loops:
                resume_gc()  # compiling makes much cyclic garbage
                show.compiling()
                runner.warm_up(loops)
            result = runner.run_files(paths, opts, jobs=jobs, on_event=on_event)
    except CbcaError as e:  # refused before any scenario ran (a viewer that cannot start)
        _err_safe(f"cbca run: error: {e}")
        raise typer.Exit(runner.EXIT_INVALID) from None
    outcomes = result.outcomes
    _print_outcomes(outcomes, quiet=quiet, wide=wide, debug=debug)
    result.output_errors = runner.write_reports(
        outcomes, report=report, junit=junit, interrupted=result.interrupted
    )
    for e in result.output_errors:
        _err_safe(f"error: {e}")
    if result.interrupted:
        _err("cbca: interrupted")
    code = result.exit_code
    if problems and code in (runner.EXIT_OK, runner.EXIT_EXPECTATION):
        code = runner.EXIT_INVALID
    raise typer.Exit(code)


def _print_outcomes(outcomes, *, quiet: bool, wide: bool, debug: bool) -> None:
    """Each failure's message on stderr, then the table, the explanations, the recordings."""
    from cbca import output

    for o in outcomes:
        if o.status == "bug":
            _err_safe(
                f"cbca: internal error: {o.message} (this is a bug in cbca; --debug shows "
                "the traceback)"
            )
            if debug and o.traceback:
                _err_safe(o.traceback)
        elif o.status != "ran":
            _err_safe(o.message if o.status == "invalid" else f"error: {o.message}")
        if o.recording_error:
            _err_safe(f"error: {o.recording_error}")
    con = output.console(wide=wide)
    if outcomes and not quiet:
        output.emit(con, output.table(output.summary_rows(outcomes, wide=wide)))
    output.print_explanations(con, outcomes, quiet=quiet)
    if not quiet:
        recorded = [o.recording for o in outcomes if o.recording]
        for r in recorded:
            con.print(f"recording: {output.safe(r)}", soft_wrap=True)
        if recorded:
            # `rerun FILE` opens at t = 0 (a blueprint cannot place the time cursor)
            which = output.safe(recorded[0]) if len(recorded) == 1 else "FILE.rrd"
            con.print(f"open paused at the closest approach: cbca view {which}", soft_wrap=True)


@app.command()
def validate(files: FilesArg, quiet: QuietOpt = False) -> None:
    """Check scenario files without running them (exit 2 if any is invalid).

    A folder stands for its *.toml files. Every file is checked, whatever the others give.
    """
    from cbca import cli_support
    from cbca.errors import ScenarioError
    from cbca.output import safe, warning_lines
    from cbca.scenario import load

    found, problems = cli_support.expand(files)
    code = 2 if problems else 0
    for m in problems:
        _err_safe(m)
    for f in found:
        try:
            scn = load(f)
        except ScenarioError as e:
            _err_safe(str(e))
            code = max(code, 2)
            continue
        except Exception as e:  # noqa: BLE001 - a bug: one line, and the next file goes on
            _err_safe(f"{f}: internal error: {type(e).__name__}: {e} (this is a bug in cbca)")
            code = 3
            continue
        if not quiet:
            for w in warning_lines(scn.warnings):
                _err(f"warning: {safe(f)}: {w} -> not guaranteed")
            typer.echo(
                f"{safe(f)}: ok ({safe(scn.name)}, {len(scn.agents)} agents, {scn.duration:g} s)"
            )
    raise typer.Exit(code)


@app.command()
def view(
    file: Annotated[
        Path,
        typer.Argument(
            help="A recording written by cbca run.", metavar="FILE.rrd", show_default=False
        ),
    ],
    port: Annotated[
        int,
        typer.Option(
            "--port",
            help="The viewer's port: one listening there is used, else one is started.",
            min=1,
            max=65535,
            metavar="PORT",
        ),
    ] = DEFAULT_PORT,
) -> None:
    """Open a recording in the Rerun viewer, paused at its closest approach.

    A plain `rerun FILE.rrd` opens the same layout at t = 0: Rerun 0.41's blueprints cannot
    place the time cursor, so this command places it through the viewer's API. Exit 2 when
    the file is not a recording or no viewer can start (no display, for instance).
    """
    from cbca.errors import RecordingError
    from cbca.output import safe

    if not file.is_file():
        why = "is a folder" if file.is_dir() else "no such file"
        _err(f"cbca view: error: {safe(file)}: {why}")
        raise typer.Exit(2)
    from cbca.record.rerun import view as open_in_viewer

    try:
        open_in_viewer(file, port=port)
    except RecordingError as e:
        _err(f"cbca view: error: {safe(file)}: {safe(e.cause)}")
        raise typer.Exit(2) from None


@app.command()
def explain(
    condition: Annotated[
        str,
        typer.Argument(
            help="A condition's name as warnings show it, e.g. chapter_sampling_gap.",
            metavar="CONDITION",
            show_default=False,
        ),
    ],
) -> None:
    """Explain a condition of the guarantee: what it says, where it comes from, what to change."""
    from cbca.output import explain_condition, known_conditions

    text = explain_condition(condition)
    if text is None:
        _err(
            f"cbca explain: error: unknown condition {condition!r}; known: "
            + ", ".join(known_conditions())
        )
        raise typer.Exit(2)
    typer.echo(text)
