"""The Rerun recorder: one ``.rrd`` file per run, readable without the code.

This package is the only part of cbca that imports :mod:`rerun`. Every quantity that is a
column (positions, regions, distances, norms, events) goes out in one ``send_columns`` call
per entity over the whole run; styling is logged once as static. Continuous quantities are
on the records of the :class:`~cbca.api.Result` (the runner records at the record rate);
events (observations, gamma switches, region crossings, the minimum distance of each pair)
are at their exact times.

Modules: :mod:`.scene` (the run as the recording sees it), :mod:`.world` (the world
view's entities), :mod:`.series` (time series), :mod:`.events` (the event log),
:mod:`.document` (the scenario document), :mod:`.blueprint` (the layout),
:mod:`.recorder` (atomic files and viewers), :mod:`.notebook` (a run shown inline).

Entity tree: ``scenario`` (the document), ``world/...`` (see :mod:`.world`),
``metrics/...`` (see :mod:`.series`), ``events/...`` (see :mod:`.events`).

Rerun's own log lines (its Rust logger, coloured, on stderr) are switched off unless the
user set ``RUST_LOG``: cbca reports a failed write as a
:class:`~cbca.errors.RecordingError` instead. The variable must be set before rerun is
first imported, hence here.
"""

from __future__ import annotations

import os

os.environ.setdefault("RUST_LOG", "off")

from cbca.record.rerun.notebook import recording, show  # noqa: E402
from cbca.record.rerun.recorder import (  # noqa: E402
    DEFAULT_PORT,
    RerunRecorder,
    clean_leftovers,
    encode,
    log_run,
    story_time,
    temp_path,
    view,
)
from cbca.record.rerun.scene import (  # noqa: E402
    APPLICATION_ID,
    TIMELINE,
    Scene,
    application_id,
    recording_id,
)

__all__ = [
    "APPLICATION_ID",
    "application_id",
    "DEFAULT_PORT",
    "TIMELINE",
    "RerunRecorder",
    "Scene",
    "clean_leftovers",
    "encode",
    "log_run",
    "recording_id",
    "recording",
    "show",
    "story_time",
    "temp_path",
    "view",
]
