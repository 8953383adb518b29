"""Recording a run: the :class:`Recorder` protocol and the recorder that does nothing.

The runner hands every finished run to a recorder. :func:`make_recorder` returns a
:class:`NullRecorder` when nothing is to be recorded, so a run without recording pays
nothing: :mod:`rerun` is imported only by :mod:`cbca.record.rerun`, and only when a
recording is made. This module imports neither rerun nor the rest of cbca at import time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from cbca.api import Agent, Result

__all__ = [
    "DEFAULT_PORT",
    "DEFAULT_RECORD_RATE",
    "NullRecorder",
    "Recorder",
    "RunInfo",
    "make_recorder",
    "show",
]

#: Rate of the continuous quantities in a recording, in samples per simulated second (Hz).
DEFAULT_RECORD_RATE = 100.0

#: The port of the Rerun viewer that --spawn starts and cbca view uses.
DEFAULT_PORT = 9876


@dataclass
class RunInfo:
    """What a recording says about a run besides its :class:`~cbca.api.Result`.

    Parameters
    ----------
    name : str
        The scenario's name, shown as the recording's title.
    stem : str
        File stem of the recording: ``<out>/<stem>.rrd``. Also seeds the recording id.
    dim : int
        2 or 3: the world is drawn in a 2D or a 3D view.
    agents : list of cbca.api.Agent
        The agents as simulated (desired trajectories, strategies, behaviours).
    description : str
        The scenario's description (markdown allowed).
    summary : dict
        The runner's report entry for the run (passed, expected, guaranteed,
        min_distance, conditions, warnings, ...), shown in the scenario document.
    parameters_markdown : str
        Optional markdown describing the parameters; replaces the generated agent tables.
    record_rate : float or None
        Rate of the continuous quantities (Hz of simulated time). ``None`` keeps every
        record of the result (the runner records at the rate already).
    """

    name: str
    stem: str
    dim: int
    agents: list[Agent]
    description: str = ""
    summary: dict[str, Any] = field(default_factory=dict)
    parameters_markdown: str = ""
    record_rate: float | None = None


@runtime_checkable
class Recorder(Protocol):
    """Turns a finished run into a recording."""

    def record(self, run: RunInfo, result: Result) -> Path | None:
        """Record one run; returns the path of the file written, or ``None``."""
        ...


class NullRecorder:
    """A recorder that records nothing (``--no-record``)."""

    def record(self, run: RunInfo, result: Result) -> Path | None:
        return None


def make_recorder(
    out_dir: str | Path | None,
    *,
    spawn: bool = False,
    connect: str | None = None,
    enabled: bool = True,
) -> Recorder:
    """The recorder for a runner's options.

    Parameters
    ----------
    out_dir : path or None
        Folder of the ``.rrd`` files (created when needed). ``None`` writes no file.
    spawn : bool
        Also start a viewer now (unless one listens on the port already) and stream every
        run to it; :class:`cbca.errors.RecordingError` at once when none can start (no
        display, for instance).
    connect : str or None
        Also stream to the viewer already running at this gRPC URL
        (``rerun+http://127.0.0.1:9876/proxy``).
    enabled : bool
        ``False`` writes no file (``--no-record``); a viewer asked for still gets the runs.

    Returns
    -------
    Recorder
        A :class:`NullRecorder` when there is nothing to write or stream to, otherwise a
        :class:`cbca.record.rerun.RerunRecorder` (rerun is imported here, not before),
        which writes each file atomically and raises :class:`cbca.errors.RecordingError`
        naming the path and the cause when it cannot.
    """
    file_dir = Path(out_dir) if (enabled and out_dir is not None) else None
    if file_dir is None and not spawn and connect is None:
        return NullRecorder()
    from cbca.record.rerun import RerunRecorder

    return RerunRecorder(file_dir, spawn=spawn, connect=connect)


def show(result: Result, scenario: Any = None, **options: Any) -> Any:
    """A run shown inline in a Jupyter notebook: Rerun's notebook viewer, opened paused at
    the closest approach (needs ``pip install "cbca[notebook]"``). ``options``: ``agents``
    (instead of a scenario), ``name``, ``width``, ``height``; see
    :func:`cbca.record.rerun.notebook.show`."""
    from cbca.record.rerun.notebook import show as _show

    return _show(result, scenario, **options)
