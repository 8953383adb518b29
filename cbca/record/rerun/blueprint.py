"""The layout a recording opens with (its default blueprint).

Top: the world (left) beside the time series; bottom, across the whole width: the event
log of the story (INFO and above), the log with every sample (DEBUG too) and the scenario
document, as tabs. The time panel starts paused with the story's window (first entry into
W, or a few seconds before, to a little after the closest approach) selected.

Rerun 0.41's blueprint has no field for the time cursor (only the play state, the loop
mode and a time selection), so a file opened as ``rerun FILE.rrd`` shows t = 0 with the
closest approach drawn statically (see :mod:`cbca.record.rerun.world`); the viewers cbca
drives itself are moved to the closest approach: ``--spawn`` and ``cbca view FILE``
(:func:`cbca.record.rerun.recorder.view`) through Rerun's viewer client, the
notebook viewer (:func:`cbca.record.show`) through its time control.
"""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb

from cbca.record.rerun.scene import TIMELINE, Scene

# levels of the story log: everything but the per-sample DEBUG lines
STORY_LEVELS = ("INFO", "WARN", "ERROR", "CRITICAL")


def _world_view(sc: Scene):
    trail = rrb.VisibleTimeRanges(
        timeline=TIMELINE,
        start=rrb.TimeRangeBoundary.infinite(),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
    overrides = {f"world/agents/{name}/trail": trail for name in sc.names}
    if sc.n == 2:
        # the view fills its height with the y range: make the bounds as wide as the panel
        # is (about 1.15:1), so that both ranges show whole
        (x0, y0), (x1, y1) = sc.lo, sc.hi
        aspect = 1.15
        w = max(x1 - x0, aspect * (y1 - y0))
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        x_range = [float(cx - 0.5 * w), float(cx + 0.5 * w)]
        half = 0.5 * w / aspect
        y_range = [-float(cy + half), -float(cy - half)]  # the world is mirrored: y up
        return rrb.Spatial2DView(
            name="World (y up)",
            origin="/",
            contents="+ /world/**",
            visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range),
            overrides=overrides,
        )
    # looking at the middle of the paths, from far enough to see every region
    pts = sc.X.reshape(-1, 3)
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    extent = float(np.max(sc.hi - sc.lo))
    return rrb.Spatial3DView(
        name="World",
        origin="world",
        overrides=overrides,
        # from the -y side, above the scene, z up
        eye_controls=rrb.EyeControls3D(
            kind="Orbital",
            look_target=centre.tolist(),
            position=(centre + extent * np.array([0.15, -0.9, 0.55])).tolist(),
            eye_up=[0.0, 0.0, 1.0],
        ),
    )


def _series_views(sc: Scene) -> rrb.Vertical:
    # the whole run, and the time axes of all plots zoom together
    axis_x = rrb.TimeAxis(
        view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
            end=rrb.TimeRangeBoundary.absolute(seconds=sc.t_end),
        ),
    )

    def plot(name: str, origin: str, contents=None) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(
            name=name,
            origin=origin,
            contents=contents or "$origin/**",
            plot_legend=rrb.PlotLegend(corner="RightTop"),
            axis_x=axis_x,
        )

    observers = sorted({i for i, _, _ in sc.observed_pairs()})
    if len(sc.names) > 2 and len(observers) > 1:
        # one T_k plot per observer, as tabs: a legend of its observed agents only
        tk = rrb.Tabs(
            *(plot(f"T_k of {sc.names[i]} (s)", f"metrics/Tk/{sc.names[i]}") for i in observers),
            name="Sampling step T_k",
        )
    else:
        tk = plot("Sampling step T_k (s)", "metrics/Tk")
    control = plot(
        "Control: ||u||, ||ua||, 2 mu (m/s^2)",
        "metrics",
        ["+ $origin/u/**", "+ $origin/ua/**", "+ $origin/u_bound/**"],
    )
    if len(sc.names) > 2:
        # one legend per tab, each short enough to show whole
        control = [
            plot(
                "Avoidance ||ua||, 2 mu (m/s^2)",
                "metrics",
                ["+ $origin/ua/**", "+ $origin/u_bound/**"],
            ),
            plot("Control ||u|| (m/s^2)", "metrics/u"),
        ]
    else:
        control = [control]
    lower = [*control, plot("Tracking error ||x - x_d|| (m)", "metrics/tracking_error")]
    if any(s.deadlock for s in sc.strategies.values()):
        lower.append(plot("gamma (4.24)", "metrics/gamma"))
    series = [plot("Distance (m)", "metrics/distance"), tk, rrb.Tabs(*lower, active_tab=0)]
    shares = [3.3, 1.9, 2.2]
    return rrb.Vertical(*series, row_shares=shares)


def _event_logs() -> list[rrb.TextLogView]:
    columns = rrb.archetypes.TextLogColumns(
        timeline_columns=[rrb.encodings.TimelineColumn(TIMELINE)],
        text_log_columns=[
            rrb.encodings.TextLogColumn("LogLevel"),
            rrb.encodings.TextLogColumn("Body"),
            rrb.encodings.TextLogColumn("EntityPath", visible=False),
        ],
    )
    story_columns = rrb.archetypes.TextLogColumns(
        # the time leads each line of the story (its column would be cut)
        timeline_columns=[rrb.encodings.TimelineColumn(TIMELINE, visible=False)],
        text_log_columns=[
            rrb.encodings.TextLogColumn("LogLevel"),
            rrb.encodings.TextLogColumn("Body"),
            rrb.encodings.TextLogColumn("EntityPath", visible=False),
        ],
    )
    return [
        rrb.TextLogView(
            name="Events",
            origin="events",
            columns=story_columns,
            rows=rrb.archetypes.TextLogRows(filter_by_log_level=list(STORY_LEVELS)),
        ),
        rrb.TextLogView(name="Every sample", origin="events", columns=columns),
    ]


def blueprint(sc: Scene) -> rrb.Blueprint:
    """The default blueprint of a recording of ``sc``."""
    bottom = rrb.Tabs(
        *_event_logs(),
        rrb.TextDocumentView(name="Scenario", origin="scenario"),
        active_tab=0,
    )
    layout = rrb.Vertical(
        rrb.Horizontal(_world_view(sc), _series_views(sc), column_shares=[1.15, 1.0]),
        bottom,
        row_shares=[3.4, 1.1],
    )
    panel = {"state": "collapsed", "timeline": TIMELINE, "play_state": "paused"}
    if sc.story is not None:
        panel["time_selection"] = rrb.components.AbsoluteTimeRange(
            int(round(sc.story.start * 1e9)), int(round(sc.story.end * 1e9))
        )
    return rrb.Blueprint(
        layout,
        rrb.TimePanel(**panel),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
    )
