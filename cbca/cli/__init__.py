"""The ``cbca`` command line: parses, calls into the library, prints.

This is the only package that imports typer; what is printed is built in :mod:`cbca.output`.
Heavy modules (numba core, rerun) are imported inside the commands so that ``cbca --help``
stays fast. The commands live in the modules of this package (:mod:`cbca.cli.design`,
:mod:`cbca.cli.run`, :mod:`cbca.cli.files`, :mod:`cbca.cli.sweep`), each registering its
commands on :data:`app`; the order in which they are imported here is the order of
``cbca --help``.

Exit codes: 0 success; 1 a scenario did not meet its expectation (or a guaranteed sample
was violated); 2 invalid input (file, key and reason are printed); 3 a bug in cbca itself
(one line; the traceback with ``--debug``); 130 interrupted.
"""

from __future__ import annotations

import sys
from typing import Annotated

import typer
import typer.core

from cbca import __version__
from cbca.cli.common import _err

app = typer.Typer(
    name="cbca",
    help="Guaranteed collision avoidance with discrete observations and limited actuation.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # paragraphs of help texts are reflowed to the terminal, not broken where the source is
    rich_markup_mode="markdown",
)


def _type_label(self, ctx) -> str | None:
    """The value column of ``--help``: the metavar, nothing for a flag, else the type in
    capitals (``FLOAT``), never typer's ``<list[Path]>`` or ``<int range>``."""
    if self.metavar is not None:
        # an argument's metavar is its name, shown in the column before
        return None if isinstance(self, typer.core.TyperArgument) else (self.metavar or None)
    if getattr(self, "is_flag", False):
        return None
    label = self.display_type(ctx).strip("<>")
    for word in ("list[", "]", " range"):
        label = label.replace(word, "")
    return label.upper()


typer.core.TyperArgument.display_type_rich = _type_label
typer.core.TyperOption.display_type_rich = _type_label
# ranges are said in words in the help texts ("N >= 1"), not as typer's "[x>=1e-06]"
typer.core.TyperOption._get_number_range_help_str = lambda self: None


def _light_coercion() -> None:
    """Convert cbca's plain option types (str, int, float, bool, Path, their lists and
    optionals, with min/max) without pydantic: typer >= 0.2x builds a pydantic TypeAdapter per
    parameter, and importing pydantic is a large share of a command's start-up. Anything else
    (and a typer without this layer) keeps typer's own coercion."""
    from cbca import cli_support

    try:
        from typer._coercion import RuntimeParam
    except ImportError:
        return
    param_cls = getattr(typer.core, "_TyperParameter", None)
    original = getattr(param_cls, "get_runtime_param", None)
    if original is None:
        return

    class Plain(RuntimeParam):
        def _coerce_value(self, value, param, ctx):
            kind, many = cli_support.plain_kind(self.annotation)
            info = self.parameter_info
            lo, hi = getattr(info, "min", None), getattr(info, "max", None)
            try:
                if many:
                    return [cli_support.convert(kind, v, lo, hi) for v in value]
                return cli_support.convert(kind, value, lo, hi)
            except ValueError as e:
                raise typer.BadParameter(str(e), ctx=ctx, param=param) from None

    def get_runtime_param(self):
        if self._runtime_param is None:
            desc = self.type_descriptor
            info = desc.parameter_info
            exotic = any(
                getattr(info, k, None) not in (None, False)
                for k in ("parser", "click_type", "clamp", "min_open", "max_open")
            )
            kind, _ = cli_support.plain_kind(desc.annotation)
            if kind is not None and not exotic and desc.file_annotation is None:
                self._runtime_param = Plain(parameter_info=info, annotation=desc.annotation)
        return original(self)

    param_cls.get_runtime_param = get_runtime_param


_light_coercion()


def _version(value: bool) -> None:
    if value:
        typer.echo(f"cbca {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Guaranteed collision avoidance with discrete observations and limited actuation.

    Start with `cbca run scenarios/`; `cbca COMMAND --help` for each command.
    """


def main() -> None:
    """Console entry point: a bug in cbca exits 3 with one line (traceback with --debug).

    Run as the ``cbca`` command (or ``python -m cbca``), it owns the process: no garbage
    collection during start-up, numba imported without the modules it only looks at, and
    no interpreter teardown at the end (:func:`pause_gc`, :func:`lean_numba_import`,
    :func:`_exit`). Called from Python code it ends, as before, with SystemExit.
    """
    owner = _owns_process()
    if owner:
        pause_gc()
        lean_numba_import()
        only_the_command_named(sys.argv)
    try:
        app()
    except SystemExit as e:
        code = e.code
    except KeyboardInterrupt:
        _err("cbca: interrupted")
        code = 130
    except Exception as e:  # noqa: BLE001 - anything typer did not handle is a bug of cbca
        if "--debug" in sys.argv:
            import traceback

            traceback.print_exc()
        _err(
            f"cbca: internal error: {type(e).__name__}: {e} (this is a bug in cbca; run with "
            "--debug for the traceback)"
        )
        code = 3
    else:
        code = 0
    if owner:
        _exit(code)
    sys.exit(code)


def only_the_command_named(argv: list[str]) -> None:
    """Keep on :data:`app` only the command that ``argv`` names first (``cbca run ...``):
    typer builds every registered command's click command, from its signature and type
    hints, before it parses anything; for the nine a run does not use that is ~10-20 ms of
    a warm start-up (benchmarks/README.md, start-up). Anything else (no command, an option
    first, a name that is no command) keeps them all, for the group's help and its
    did-you-mean. Only :func:`main` calls it, when it owns the process: the app is changed
    for good."""
    import typer.main

    name = argv[1] if len(argv) > 1 else ""
    chosen = [
        c
        for c in app.registered_commands
        if (c.name or typer.main.get_command_name(c.callback.__name__)) == name
    ]
    if chosen:
        app.registered_commands[:] = chosen


def _owns_process() -> bool:
    """Whether this process is the ``cbca`` command: its __main__ is the console script,
    ``cbca.__main__`` or ``cbca.cli.__main__``."""
    import os

    top = sys.modules.get("__main__")
    spec = getattr(top, "__spec__", None)
    if spec is not None and spec.name in ("cbca.__main__", "cbca.cli.__main__"):
        return True
    name = os.path.basename(str(getattr(top, "__file__", "") or ""))
    return os.path.splitext(name)[0] in ("cbca", "cbca-script")


def pause_gc() -> None:
    """No cyclic garbage collection while the command starts: importing numba and loading
    the core allocate ~10^5 long-lived objects, and the collector's passes over them were
    ~10 % of a warm ``cbca run`` (benchmarks/README.md, start-up). :func:`resume_gc` turns
    it back on once the work starts (the first scenario done, a sweep, a compile); forked
    worker processes start with it on."""
    import gc
    import os

    if gc.isenabled():
        gc.disable()
        if hasattr(os, "register_at_fork"):
            os.register_at_fork(after_in_child=gc.enable)


def resume_gc() -> None:
    """Cyclic garbage collection on again (after :func:`pause_gc`), with what the start-up
    made frozen first (``gc.freeze``: never examined by a collection). Those ~10^5 objects
    are modules, numba's types and the loaded core: the first collection over them, which
    found ~10^3 objects of garbage (~0.1 MB), took ~40 ms of a warm ``cbca run``
    (benchmarks/README.md, start-up); frozen, that garbage stays until the process ends."""
    import gc

    if not gc.isenabled():
        gc.freeze()
        gc.enable()


#: What ``import numba`` imports only to look at (numba/__init__.py, numba/core/config.py,
#: numba/misc/coverage_support.py), each hidden from it unless already imported:
NUMBA_OPTIONALS = (
    # numba's line-coverage hooks for compiled code: they only matter if coverage runs,
    # and then it was imported before numba (``coverage run``, pytest-cov), so it is kept
    "coverage",
    # the version check of an installed scipy (>= 1.0): scipy is imported again, normally,
    # by whatever needs it later (numba's first compile of linear algebra, a test)
    "scipy",
    # numba reads ./.numba_config.yaml with it: kept too when that file exists
    "yaml",
)


class _LeanNumba:
    """A one-shot import hook: while numba's own module runs, the modules of
    :data:`NUMBA_OPTIONALS` look absent to it (``sys.modules[name] = None``, which makes
    ``import name`` raise ImportError, which numba catches); right after, they are
    importable again. In the dev install (``pip install -e ".[test]"``) they were ~70 ms of
    a warm ``cbca run`` of ~0.7 s (benchmarks/README.md, start-up); they cost nothing where
    they are not installed."""

    def find_spec(self, name, path=None, target=None):
        if name != "numba":
            return None
        import importlib.machinery

        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(name)
        if spec is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run_module = spec.loader.exec_module

        def exec_module(module):
            hidden = [m for m in NUMBA_OPTIONALS if m not in sys.modules]
            if "yaml" in hidden and _numba_config_here():
                hidden.remove("yaml")
            for m in hidden:
                sys.modules[m] = None
            try:
                run_module(module)
            finally:
                for m in hidden:
                    if m in sys.modules and sys.modules[m] is None:
                        del sys.modules[m]

        spec.loader.exec_module = exec_module
        return spec


def _numba_config_here() -> bool:
    import os

    return os.path.isfile(os.path.join(os.getcwd(), ".numba_config.yaml"))


def lean_numba_import() -> None:
    """Make the process's first ``import numba`` skip :data:`NUMBA_OPTIONALS` (see
    :class:`_LeanNumba`). Only the ``cbca`` command does this (:func:`main`): a program
    that imports cbca as a library gets numba exactly as numba ships."""
    if "numba" not in sys.modules and not any(isinstance(f, _LeanNumba) for f in sys.meta_path):
        sys.meta_path.insert(0, _LeanNumba())


def _exit(code) -> None:
    """Leave as ``sys.exit(code)`` would, without tearing the interpreter down.

    Non-daemon threads are joined and the atexit handlers run (streams, recordings, process
    pools are flushed and closed as usual); only the interpreter's own finalisation is
    skipped: freeing every module and numba's LLVM objects one by one took 0.3 s of a warm
    ``cbca run`` (benchmarks/README.md, start-up).
    """
    import atexit
    import os
    import threading

    if code is None:
        code = 0
    elif not isinstance(code, int):
        _err(str(code))
        code = 1
    try:
        shutdown = getattr(threading, "_shutdown", None)
        if shutdown is not None:
            shutdown()
        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
    except BaseException:  # noqa: BLE001 - then the ordinary way out
        sys.exit(code)
    os._exit(code)


# the commands register themselves on ``app`` when imported, in this order
from cbca.cli import design, run, files, sweep  # noqa: E402, F401, I001
