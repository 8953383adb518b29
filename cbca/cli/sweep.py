"""``cbca sweep``: sweeps over grids and random ranges, and the worst-case search."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from cbca.cli import app, resume_gc
from cbca.cli.common import _err


def _progress_bar(enabled: bool):
    if not enabled:
        return None
    import time

    start = time.perf_counter()

    def show(k: int, n: int) -> None:
        width = 30
        frac = k / n if n else 1.0
        t = time.perf_counter() - start
        rate = k / t if t > 0 else 0.0
        eta = f"{(n - k) / rate:.0f} s left" if rate > 0 and k < n else ""
        bar = "#" * int(round(width * frac))
        sys.stderr.write(f"\r[{bar:<{width}}] {k}/{n} samples {rate:.1f}/s {eta:<14}")
        if k >= n:
            sys.stderr.write("\r" + " " * (width + 60) + "\r")
        sys.stderr.flush()

    return show


def _say_compiling(scenario: Path, enabled: bool) -> bool:
    """On a terminal, say that the first sample waits for the numba core to compile, when
    the step loop of the base is not compiled yet (as ``cbca run`` shows it); whether it
    did."""
    if not enabled:
        return False
    from cbca import run as runner

    loops = runner.loops_of([str(scenario)])
    if not loops or not runner.cache_cold(loops):
        return False
    from cbca.output import Progress

    sys.stderr.write(f"{Progress.COMPILING}\n")
    sys.stderr.flush()
    return True


@app.command()
def sweep(
    scenario: Annotated[Path, typer.Argument(help="The base scenario (TOML).", show_default=False)],
    grid: Annotated[
        list[str] | None,
        typer.Option(
            "--grid",
            help="KEY=START:STOP:COUNT (COUNT values, START and STOP included) or "
            "KEY=V1,V2,...; KEY is a key path such as agents[0].strategy.T0. Repeatable: "
            "the grid is the product.",
            metavar="KEY=START:STOP:COUNT",
            show_default=False,
        ),
    ] = None,
    random: Annotated[
        list[str] | None,
        typer.Option(
            "--random",
            help="KEY=LOW:HIGH, drawn uniformly per sample (per component for vectors such as "
            "agents[1].position). Repeatable.",
            metavar="KEY=LOW:HIGH",
            show_default=False,
        ),
    ] = None,
    samples: Annotated[
        int | None,
        typer.Option(
            "--samples",
            "-n",
            help="Random draws (default 100; the same draws at every grid point); with "
            "--falsify the budget per grid point (default 200).",
            show_default=False,
        ),
    ] = None,
    seed: Annotated[
        int, typer.Option("--seed", help="Seed of the draws (same seed, same numbers).")
    ] = 0,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Folder of the table, summary, worst sample and recording "
            "(default: sweeps/<scenario stem>).",
            metavar="DIR",
            show_default=False,
        ),
    ] = None,
    falsify: Annotated[
        bool,
        typer.Option(
            "--falsify",
            help="Search the --random box for the smallest margin (random restarts and a "
            "compass search) instead of sampling it blindly.",
        ),
    ] = False,
    stop_on_violation: Annotated[
        bool,
        typer.Option(
            "--stop-on-violation",
            help="With --falsify: stop at the first entry into Omega with the chapter's "
            "conditions holding.",
        ),
    ] = False,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            help="Draw min distance against the swept values, with r and the guaranteed "
            "region (needs the plot extra).",
            metavar="FILE.png",
            show_default=False,
        ),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="tcp://HOST:PORT of a running Dask scheduler, or 'local' for a new "
            "LocalCluster (needs the dask extra). Default: local processes.",
            metavar="ADDRESS",
            show_default=False,
        ),
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option(
            "--jobs",
            "-j",
            help="Local worker processes (also of --scheduler local); default: all cores.",
            min=1,
            show_default=False,
        ),
    ] = None,
    no_record: Annotated[
        bool, typer.Option("--no-record", help="Do not record the worst sample (.rrd).")
    ] = False,
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite", help="Replace the outputs of an earlier sweep in the --out folder."
        ),
    ] = False,
    wide: Annotated[
        bool,
        typer.Option(
            "--wide", help="Full key paths and messages in the table (wider than 100 columns)."
        ),
    ] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show tracebacks of internal errors.")
    ] = False,
) -> None:
    """Sweep scenario values over grids and random ranges, or search for the worst case.

    Writes the samples to DIR/samples.csv, the summary to DIR/summary.json, the worst sample
    to DIR/worst.toml (reproduce it with cbca run) and DIR/worst.rrd, all at once when the
    sweep is done (an interrupted or failed sweep leaves DIR as it was).

    Exit code: 0 done; 1 a guaranteed sample entered Omega (a violation of the guarantee);
    2 bad input (spec, scenario, scheduler, an output that cannot be written); 3 an internal
    error of cbca; 130 interrupted.
    """
    resume_gc()  # a sweep is long and makes garbage (cbca.cli.pause_gc)
    options = dict(
        grid=list(grid or []),
        random=list(random or []),
        samples=samples,
        seed=seed,
        out_dir=str(out) if out is not None else None,
        falsify=falsify,
        stop_on_violation=stop_on_violation,
        plot=str(plot) if plot is not None else None,
        scheduler=scheduler,
        jobs=jobs,
        record=not no_record,
        overwrite=overwrite,
        wide=wide,
    )
    res = _run(scenario, options, debug=debug)
    _finish(res)


def _run(scenario: Path, options: dict, *, debug: bool):
    """Run the sweep; bad input exits 2 and a bug 3, each in one line (interrupted: 130)."""
    from cbca.errors import CbcaError, ScenarioError

    try:
        from cbca.sweep import SweepOptions, run_sweep

        opts = SweepOptions(**options)
        if not scenario.is_file():
            _err(f"{scenario}: no such file")
            raise typer.Exit(2)
        tty = sys.stderr.isatty()
        _say_compiling(scenario, tty)
        return run_sweep(str(scenario), opts, progress=_progress_bar(tty))
    except typer.Exit:
        raise
    except KeyboardInterrupt:
        _err("cbca: interrupted")
        raise typer.Exit(130) from None
    except ScenarioError as e:
        _err(str(e))
        raise typer.Exit(2) from None
    except CbcaError as e:  # SpecError, SchedulerError, PlotError, OutputError: one line
        _err(f"cbca sweep: error: {e}")
        raise typer.Exit(2) from None
    except Exception as e:  # noqa: BLE001 - a bug in cbca: one line, traceback with --debug
        if debug:
            import traceback

            _err(traceback.format_exc())
        _err(
            f"cbca sweep: internal error: {type(e).__name__}: {e} (this is a bug in cbca; "
            "--debug shows the traceback)"
        )
        raise typer.Exit(3) from None


def _finish(res) -> None:
    """Print the sweep's text and what its exit code means; exit with it."""
    typer.echo(res.text)
    if res.exit_code == 1:
        n = res.summary["violations_guaranteed"]
        _err(f"cbca sweep: VIOLATION: {n} guaranteed sample(s) entered Omega (see above)")
    elif res.exit_code == 3:
        _err("cbca sweep: cbca failed on some samples (status 'error' in the table): a bug")
    elif res.exit_code == 2:
        _err("cbca sweep: every sample was invalid (see the errors above)")
    raise typer.Exit(res.exit_code)
