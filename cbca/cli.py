"""The ``cbca`` command line: parses, calls into the library, prints.

This is the only module that imports typer. Heavy modules (numba core, rerun) are imported
inside the commands so that ``cbca --help`` stays fast.

Exit codes: 0 success; 1 a scenario did not meet its expectation (or a guaranteed sample
was violated); 2 invalid input (file, key and reason are printed); 3 a bug in cbca itself
(one line; the traceback with ``--debug``).
"""

from __future__ import annotations

from typing import Annotated

import typer

app = typer.Typer(
    name="cbca",
    help="Guaranteed collision avoidance with discrete observations and limited actuation.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Guaranteed collision avoidance with discrete observations and limited actuation."""


# -- cbca design ---------------------------------------------------------------------------

#: Python parameter name of cbca.design -> the option that sets it.
_DESIGN_FLAGS = {
    "mu": "--mu",
    "mu_y": "--mu-y",
    "eta_x": "--eta-x",
    "eta_y": "--eta-y",
    "R": "--R",
    "T0": "--T0",
    "rho": "--rho",
    "r": "--r",
    "theta": "--theta",
    "law": "--law",
    "period": "--period",
}


class _DesignUsage(Exception):
    """A bad ``cbca design`` option: printed as one line, exit code 2."""


def _design_float(flag: str, text: str | None, *, required: bool = False) -> float | None:
    if text is None:
        if required:
            raise _DesignUsage(f"{flag}: required")
        return None
    try:
        return float(text)
    except ValueError:
        raise _DesignUsage(f"{flag}: must be a number, got {text!r}") from None


_FloatOpt = "FLOAT"


@app.command()
def design(
    mu: Annotated[
        str | None,
        typer.Option(
            "--mu",
            metavar=_FloatOpt,
            help="Saturation level mu of agent x (input bound 2 mu), m/s^2.",
        ),
    ] = None,
    eta_x: Annotated[
        str | None,
        typer.Option("--eta-x", metavar=_FloatOpt, help="Speed bound eta_x of agent x, m/s."),
    ] = None,
    kappa: Annotated[
        str | None,
        typer.Option(
            "--kappa",
            metavar=_FloatOpt,
            help="Damping gain kappa of (4.3), 1/s, instead of --eta-x (eta_x = mu/kappa).",
        ),
    ] = None,
    eta_y: Annotated[
        str | None,
        typer.Option(
            "--eta-y", metavar=_FloatOpt, help="Speed bound eta_y of the other agent, m/s."
        ),
    ] = None,
    R: Annotated[
        str | None, typer.Option("--R", metavar=_FloatOpt, help="Detection radius R, m.")
    ] = None,
    T0: Annotated[
        str | None, typer.Option("--T0", metavar=_FloatOpt, help="Smallest sampling step T0, s.")
    ] = None,
    rho: Annotated[
        str | None,
        typer.Option("--rho", metavar=_FloatOpt, help="Sampling ratio rho of (4.9), in (0, 1)."),
    ] = None,
    cooperative: Annotated[
        bool,
        typer.Option("--cooperative", help="Both agents avoid (Theorem 4.3); needs --mu-y."),
    ] = False,
    mu_y: Annotated[
        str | None,
        typer.Option(
            "--mu-y",
            metavar=_FloatOpt,
            help="Saturation level mu_y of agent y (cooperative), m/s^2.",
        ),
    ] = None,
    r: Annotated[
        str | None,
        typer.Option(
            "--r",
            metavar=_FloatOpt,
            help="Check this radius r of Omega, m, instead of the optimum (4.23).",
        ),
    ] = None,
    theta: Annotated[
        str | None,
        typer.Option(
            "--theta",
            metavar=_FloatOpt,
            help="Check this design angle theta, rad (with --r); without it, the smallest feasible one.",
        ),
    ] = None,
    law: Annotated[
        str,
        typer.Option(
            "--law",
            help="Sampling law whose extra conditions are checked: chapter|corrected|fixed|continuous.",
        ),
    ] = "corrected",
    period: Annotated[
        str | None,
        typer.Option("--period", metavar=_FloatOpt, help="Period T of --law fixed, s."),
    ] = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print the report as JSON on stdout.")
    ] = False,
) -> None:
    """Design the controller (optimum of (4.23)) or check a design; report every condition.

    Exit 0 with the report even when conditions fail (they are listed).

    Exit 2 on invalid input or an infeasible design.
    """
    import json

    from cbca.design import DesignError, design_report

    try:
        mu_v = _design_float("--mu", mu, required=True)
        eta_y_v = _design_float("--eta-y", eta_y, required=True)
        R_v = _design_float("--R", R, required=True)
        T0_v = _design_float("--T0", T0, required=True)
        rho_v = _design_float("--rho", rho, required=True)
        eta_x_v = _design_float("--eta-x", eta_x)
        kappa_v = _design_float("--kappa", kappa)
        if eta_x_v is not None and kappa_v is not None:
            raise _DesignUsage("--kappa: give --eta-x or --kappa, not both")
        if kappa_v is not None:
            if not kappa_v > 0.0 or kappa_v == float("inf"):
                raise _DesignUsage(f"--kappa: must be > 0, got {kappa_v}")
            if not mu_v > 0.0:
                raise _DesignUsage(f"--mu: must be > 0, got {mu_v}")
            eta_x_v = mu_v / kappa_v  # (4.3): kappa = mu/eta_x
        if eta_x_v is None:
            raise _DesignUsage("--eta-x: required (or --kappa)")
        report = design_report(
            mu=mu_v,
            eta_x=eta_x_v,
            eta_y=eta_y_v,
            R=R_v,
            T0=T0_v,
            rho=rho_v,
            cooperative=cooperative,
            mu_y=_design_float("--mu-y", mu_y),
            r=_design_float("--r", r),
            theta=_design_float("--theta", theta),
            law=law,
            period=_design_float("--period", period),
        )
    except _DesignUsage as exc:
        typer.echo(f"cbca design: error: {exc}", err=True)
        raise typer.Exit(2) from None
    except DesignError as exc:
        where = (
            "" if exc.parameter is None else _DESIGN_FLAGS.get(exc.parameter, exc.parameter) + ": "
        )
        typer.echo(f"cbca design: error: {where}{exc.reason}", err=True)
        raise typer.Exit(2) from None

    if as_json:
        typer.echo(json.dumps(report.to_dict(), indent=2, allow_nan=False))
        if report.failing:
            typer.echo(f"cbca design: failing conditions: {', '.join(report.failing)}", err=True)
    else:
        typer.echo(report.format_text())


def main() -> None:
    app()
