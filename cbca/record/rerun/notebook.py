"""A run shown inline in a Jupyter notebook, with Rerun's notebook viewer.

Needs the ``notebook`` extra (``pip install "cbca[notebook]"``: rerun-notebook of the
same version as rerun-sdk). One cell::

    import cbca
    from cbca.api import simulate
    from cbca.record import show

    scn = cbca.load_scenario("scenarios/paper-4.6.1-noncooperative.toml")
    res = simulate(scn.agents, scn.duration, scn.dt, record_every=10)
    show(res, scn)

The recording is built in memory (no file), with the same entities and layout as a
``.rrd`` file, and the viewer opens paused at the closest approach.
"""

from __future__ import annotations

from typing import Any

import rerun as rr

from cbca.record import DEFAULT_RECORD_RATE, RunInfo
from cbca.record.rerun.blueprint import blueprint
from cbca.record.rerun.recorder import log_run
from cbca.record.rerun.scene import TIMELINE, Scene, application_id, recording_id


def run_info(result, scenario: Any = None, *, agents=None, name: str | None = None) -> RunInfo:
    """The :class:`~cbca.record.RunInfo` of a run from its scenario (or its agents)."""
    agents = list(agents if agents is not None else scenario.agents)
    title = name or getattr(scenario, "name", None) or "cbca run"
    return RunInfo(
        name=title,
        stem=title,
        dim=int(result.dim),
        agents=agents,
        description=getattr(scenario, "description", "") or "",
        record_rate=DEFAULT_RECORD_RATE,
    )


def recording(result, scenario: Any = None, *, agents=None, name: str | None = None):
    """``(RecordingStream, Scene)``: the whole recording of a run, logged into a stream
    that buffers it in memory until a viewer (or sink) takes it."""
    scene = Scene.build(run_info(result, scenario, agents=agents, name=name), result)
    rec = rr.RecordingStream(
        application_id(scene.run.stem),
        recording_id=recording_id(scene.run.stem),
        send_properties=False,
    )
    log_run(rec, scene)
    return rec, scene


def show(
    result,
    scenario: Any = None,
    *,
    agents=None,
    name: str | None = None,
    width: int | str | None = "auto",
    height: int | None = 800,
):
    """The notebook viewer of a run (display it by making it a cell's last value).

    Parameters
    ----------
    result : cbca.api.Result
        What :func:`cbca.api.simulate` returned.
    scenario : cbca.scenario.Scenario, optional
        The scenario simulated (its agents, name and description); or give ``agents``.
    agents : list of cbca.api.Agent, optional
        The agents simulated, when there is no scenario.
    name : str, optional
        Title of the recording (the scenario's name by default).
    width, height : int or "auto"
        Size of the viewer in the notebook, in pixels.

    Raises
    ------
    ImportError
        When the notebook viewer is not installed (``pip install "cbca[notebook]"``).
    """
    try:
        from rerun.notebook import Viewer
    except ImportError as e:  # rerun raises its own error when rerun-notebook is missing
        raise ImportError(
            'the notebook viewer needs the notebook extra: pip install "cbca[notebook]"'
        ) from e
    rec, scene = recording(result, scenario, agents=agents, name=name)
    viewer = Viewer(width=width, height=height, recording=rec, blueprint=blueprint(scene))
    if scene.story is not None:
        viewer.set_time_ctrl(timeline=TIMELINE, duration=scene.story.t, play=False)
    return viewer
