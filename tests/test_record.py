"""Recordings read back and checked against the run's Result.

The recordings are made here (never committed: they open only in adjacent rerun versions)
and read with ``rerun.chunk.RrdReader``. Example 4.6.1 (chapter Section 4.6.1) is shortened
to 30 s, 4.6.2 (Section 4.6.2) runs its full 100 s; both at dt = 1e-3 s recorded every 10
steps (the default 100 Hz). The violation is the head-on pursuit of tests/test_worst_cases.py
at D = 8.6 m under the chapter's sampling law (4.9), which enters Omega.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from cbca.api import Agent, Circle, Line, simulate
from cbca.api.examples import example_461, example_462, strategy_461
from cbca.behaviours.builtin import Pursuing, Trajectory
from cbca.record import NullRecorder, Recorder, RunInfo, make_recorder

rerun_chunk = pytest.importorskip("rerun.chunk")

DT = 1e-3
EVERY = 10  # 100 Hz of simulated time
V_LIMIT = (200.0 - 60.0) / 50.0  # (4.5) at its limit for the 4.6.1 design


# --------------------------------------------------------------------------------------
# reading recordings back


def _chunks(path: Path, entity: str, *, static: bool | None = False):
    reader = rerun_chunk.RrdReader(path)
    stream = reader.stream().filter(content=f"+ {entity}")
    return [c for c in stream if static is None or c.is_static == static]


def _column(path: Path, entity: str, component: str):
    """(times in ns, one list per row) of a temporal component of one entity."""
    times, rows = [], []
    for c in _chunks(path, entity):
        b = c.to_record_batch()
        if component not in b.schema.names:
            continue
        times.append(b.column("sim_time").cast(pa.int64()).to_numpy())
        rows += b.column(component).to_pylist()
    t = np.concatenate(times) if times else np.zeros(0, np.int64)
    order = np.argsort(t, kind="stable")
    return t[order], [rows[k] for k in order]


def _scalars(path: Path, entity: str):
    t, rows = _column(path, entity, "Scalars:scalars")
    return t, np.array([r[0] for r in rows])


def _texts(path: Path, entity: str):
    t, text = _column(path, entity, "TextLog:text")
    _, level = _column(path, entity, "TextLog:level")
    return t, [r[0] for r in text], [r[0] for r in level]


def _entity_paths(path: Path) -> set[str]:
    return {c.entity_path for c in rerun_chunk.RrdReader(path).stream()}


def _components(path: Path, entity: str) -> set[str]:
    out = set()
    for c in _chunks(path, entity, static=None):
        out |= set(c.to_record_batch().schema.names)
    return out


def _ns(t: float) -> int:
    return int(round(t * 1e9))


# --------------------------------------------------------------------------------------
# runs


def _record(out: Path, agents, duration: float, stem: str, **info):
    result = simulate(agents, duration, DT, record_every=EVERY)
    n = len(agents[0].position)
    run = RunInfo(info.pop("name", stem), stem, n, agents, **info)
    path = make_recorder(out).record(run, result)
    return result, path


def pursuit(D: float) -> list[Agent]:
    """The head-on pursuit of tests/test_worst_cases.py: x at the (4.5) limit along +x,
    y heading straight at it at eta_y = 2 m/s from distance D."""
    x = Agent(
        "x",
        (0.0, 0.0),
        velocity=(4.0, 0.0),
        desired=Line((0.0, 0.0), (V_LIMIT, 0.0)),
        strategy=strategy_461(sampling="chapter"),
    )
    y = Agent("y", (D, 0.0), behaviour=Pursuing(target="x", speed=2.0))
    return [x, y]


def example_461_3d() -> list[Agent]:
    """4.6.1 lifted into 3D: the same circles in the plane z = 0, y starting above it."""
    x = Agent(
        "x",
        (10.0, 0.0, 0.0),
        desired=Circle((0.0, 0.0, 0.0), 20.0, 0.1),
        strategy=strategy_461(sampling="corrected"),
    )
    y = Agent(
        "y",
        (-10.0, 0.0, 1.0),
        desired=Circle((0.0, 0.0, 0.0), 20.0, -0.1, phase=math.pi),
        behaviour=Trajectory(speed=2.0, gain=1.0),
    )
    return [x, y]


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("recordings")


@pytest.fixture(scope="module")
def rec_461(out):
    return _record(
        out,
        example_461("chapter"),
        30.0,
        "example_461",
        name="Example 4.6.1 (30 s)",
        description="The chapter's noncooperative example, shortened.",
        summary={"passed": True, "expected": "no entry into Omega", "warnings": []},
    )


@pytest.fixture(scope="module")
def rec_462(out):
    from cbca.api.examples import DURATION_462

    return _record(out, example_462(), DURATION_462, "example_462")


@pytest.fixture(scope="module")
def rec_violation(out):
    D = 8.6
    duration = round((D / 6.0 + 8.0) / DT) * DT
    return _record(out, pursuit(D), duration, "pursuit_head_on")


@pytest.fixture(scope="module")
def rec_3d(out):
    return _record(out, example_461_3d(), 20.0, "example_461_3d")


# --------------------------------------------------------------------------------------
# tests


def test_file_under_its_stem(rec_461, out):
    result, path = rec_461
    assert path == out / "example_461.rrd"
    assert path.is_file()
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "temporary file left"


def test_entity_paths(rec_461):
    result, path = rec_461
    paths = _entity_paths(path)
    expected = {
        "/scenario",
        "/world/agents/x",
        "/world/agents/y",
        "/world/agents/x/trail",
        "/world/agents/x/velocity",
        "/world/agents/x/control",
        "/world/desired/x",
        "/world/desired/x/now",
        "/world/desired/y",
        "/world/regions/x/omega",
        "/world/regions/x/W",
        "/world/regions/x/h",
        "/world/regions/x/D",
        "/world/observations/x/y",
        "/world/observations/x/y/line",
        "/metrics/distance/x-y",
        "/metrics/distance/x-y/r",
        "/metrics/distance/x-y/r_bar",
        "/metrics/distance/x-y/R",
        "/metrics/distance/x-y/min",
        "/metrics/Tk/x/y",
        "/metrics/Tk/x/y/samples",
        "/metrics/u/x",
        "/metrics/u/y",
        "/metrics/ua/x",
        "/metrics/u_bound/x",
        "/metrics/tracking_error/x",
        "/metrics/tracking_error/y",
        "/events/observations",
        "/events/min_distance",
        "/events/run",
    }
    assert expected <= paths, sorted(expected - paths)
    # y does not avoid: no regions, no ua; no gamma without (4.24)
    assert not any(
        p.startswith(("/world/regions/y", "/metrics/ua/y", "/metrics/gamma")) for p in paths
    )


def test_continuous_quantities_at_the_record_rate(rec_461):
    result, path = rec_461
    t, d = _scalars(path, "/metrics/distance/x-y")
    assert len(t) == len(result.times) == 3001
    assert np.all(np.diff(t) == _ns(DT * EVERY))
    np.testing.assert_allclose(d, result.distance(0, 1), rtol=0, atol=1e-12)
    tp, pos = _column(path, "/world/agents/x", "Points2D:positions")
    assert len(tp) == len(result.times)
    np.testing.assert_allclose(np.array([p[0] for p in pos]), result.positions[:, 0], atol=1e-5)
    # reference lines at r, r_bar and R of the observer's design (4.6.1: 3.75, 4.125, 10 m)
    for key, value in (("r", 3.75), ("r_bar", 4.125), ("R", 10.0)):
        _, v = _scalars(path, f"/metrics/distance/x-y/{key}")
        np.testing.assert_allclose(v, value, rtol=1e-12)
    _, bound = _scalars(path, "/metrics/u_bound/x")
    np.testing.assert_allclose(bound, 2 * 200.0)  # 2 mu, 4.6.1: mu = 200 N


@pytest.mark.parametrize("which", ["rec_461", "rec_462", "rec_violation"])
def test_minimum_distance(which, request):
    result, path = request.getfixturevalue(which)
    pair = result.pairs[0]
    # the exact minimum (continuous closest approach) as an event at its exact time
    t, v = _scalars(path, "/metrics/distance/x-y/min")
    assert v.tolist() == [pair.min_distance]
    assert t.tolist() == [_ns(pair.min_distance_time)]
    te, texts, levels = _texts(path, "/events/min_distance")
    assert te.tolist() == [_ns(pair.min_distance_time)]
    value = float(re.search(r"minimum distance ([0-9.e+-]+) m", texts[0]).group(1))
    assert value == pytest.approx(pair.min_distance, rel=1e-5)
    assert levels == (["ERROR"] if pair.entered_omega else ["INFO"])
    # the series on the records never goes below it and comes close to it
    _, d = _scalars(path, "/metrics/distance/x-y")
    assert d.min() >= pair.min_distance - 1e-9
    assert d.min() - pair.min_distance < 0.05  # m, at 100 Hz and <= 6 m/s closing speed


@pytest.mark.parametrize("which", ["rec_461", "rec_462", "rec_violation"])
def test_observation_events(which, request):
    result, path = request.getfixturevalue(which)
    obs = result.observations
    assert len(obs) > 0
    t, texts, levels = _texts(path, "/events/observations")
    assert len(t) == len(obs)
    assert set(levels) == {"DEBUG"}
    np.testing.assert_array_equal(t, np.sort([_ns(x) for x in obs.t]))
    for i, j in {(int(a), int(b)) for a, b in zip(obs.observer, obs.observed, strict=True)}:
        oi, oj = result.names[i], result.names[j]
        rows = obs[(obs.observer == i) & (obs.observed == j)]
        tk, Tk = _scalars(path, f"/metrics/Tk/{oi}/{oj}/samples")
        np.testing.assert_array_equal(Tk, rows.T_k)
        tw, pos = _column(path, f"/world/observations/{oi}/{oj}", "Points2D:positions")
        assert len(tw) == len(rows)
        # a sample within R is held where it was taken; one beyond R clears the marker
        for row, p in zip(rows, pos, strict=True):
            if row.seen > 0.5:
                np.testing.assert_allclose(p[0], row.y[:2], atol=1e-5)
            else:
                assert p == []


def test_gamma_switches(rec_462):
    result, path = rec_462
    g = result.gamma_switches
    assert len(g) > 0  # 4.6.2 runs (4.24)
    t, texts, levels = _texts(path, "/events/gamma")
    assert len(t) == len(g)
    np.testing.assert_array_equal(t, np.sort([_ns(x) for x in g.t]))
    on = sum("gamma on" in s for s in texts)
    assert on == int(np.sum(g.gamma != 0.0))
    assert len(texts) - on == int(np.sum(g.gamma == 0.0))
    for k, name in enumerate(result.names):
        rows = g[g.agent == k]
        tg, values = _scalars(path, f"/metrics/gamma/{name}")
        # steps: the initial value, one row per switch, the end of the run
        assert len(tg) == len(rows) + 2
        np.testing.assert_array_equal(values[1:-1], rows.gamma)


def test_violation_stands_out(rec_violation):
    result, path = rec_violation
    pair = result.pairs[0]
    assert pair.entered_omega and pair.min_distance < 3.75  # the finding of test_worst_cases
    entries = result.region_events[result.region_events.code == 2]
    assert len(entries) >= 1
    t, texts, levels = _texts(path, "/events/regions")
    assert len(t) == len(result.region_events)
    errors = [
        (tt, s) for tt, s, lv in zip(t, texts, levels, strict=True) if lv in ("ERROR", "CRITICAL")
    ]
    assert [tt for tt, _ in errors] == [_ns(x) for x in entries.t]
    assert all("OMEGA" in s for _, s in errors)
    # and the document says so
    doc = _document(path)
    assert "inside Omega" in doc


def test_no_violation_no_error(rec_461):
    result, path = rec_461
    assert not result.entered_omega
    for entity in ("/events/regions", "/events/min_distance", "/events/observations"):
        _, _, levels = _texts(path, entity)
        assert "ERROR" not in levels


def _document(path: Path) -> str:
    (c,) = _chunks(path, "/scenario", static=True)
    return c.to_record_batch().column("TextDocument:text").to_pylist()[0][0]


def test_scenario_document(rec_461):
    result, path = rec_461
    doc = _document(path)
    assert doc.startswith("# Example 4.6.1 (30 s)")
    assert "The chapter's noncooperative example" in doc
    # parameters, every design condition with its margin, the result
    assert "| mu | 200 |" in doc and "| r | 3.75 |" in doc
    for c in result.pairs[0].conditions:
        assert f"| {c.name} |" in doc
    assert "f_bound" in doc and "chapter_sampling_gap" in doc and "**NO**" in doc
    assert f"{result.pairs[0].min_distance:.6g}" in doc
    assert "expected: no entry into Omega" in doc


def test_default_blueprint(rec_461, rec_462):
    for (_, path), extra in ((rec_461, set()), (rec_462, {"gamma (4.24)"})):
        reader = rerun_chunk.RrdReader(path)
        (bp,) = reader.blueprints()
        kinds, names = set(), set()
        for c in reader.stream(store=bp):
            b = c.to_record_batch()
            if "ViewBlueprint:class_identifier" in b.schema.names:
                kinds.add(b.column("ViewBlueprint:class_identifier").to_pylist()[0][0])
                names.add(b.column("ViewBlueprint:display_name").to_pylist()[0][0])
        assert kinds == {"2D", "TimeSeries", "TextLog", "TextDocument"}
        assert {"Distance (m)", "Sampling step T_k (s)", "Events", "Scenario"} | extra <= names


def test_3d_run_gets_3d_archetypes(rec_3d):
    result, path = rec_3d
    assert "Points3D:positions" in _components(path, "/world/agents/x")
    assert "Ellipsoids3D:centers" in _components(path, "/world/regions/x/omega")
    assert "Arrows3D:vectors" in _components(path, "/world/agents/x/velocity")
    assert "LineStrips3D:strips" in _components(path, "/world/agents/x/trail")
    reader = rerun_chunk.RrdReader(path)
    kinds = set()
    for c in reader.stream(store=reader.blueprints()[0]):
        b = c.to_record_batch()
        if "ViewBlueprint:class_identifier" in b.schema.names:
            kinds.add(b.column("ViewBlueprint:class_identifier").to_pylist()[0][0])
    assert "3D" in kinds and "2D" not in kinds


def _rerun_cli(*args: str, tmp: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("rerun", path=os.path.dirname(sys.executable)) or shutil.which("rerun")
    if exe is None:
        pytest.skip("the rerun binary is not installed")
    # a private config folder: the CLI's first run writes an analytics config there
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp), RERUN_ANALYTICS="0")
    return subprocess.run([exe, *args], capture_output=True, text=True, env=env, timeout=120)


def test_rrd_verify(rec_461, rec_462, rec_violation, rec_3d, tmp_path):
    paths = [str(r[1]) for r in (rec_461, rec_462, rec_violation, rec_3d)]
    p = _rerun_cli("rrd", "verify", *paths, tmp=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr


def test_same_input_same_data(rec_violation, tmp_path):
    result, path = rec_violation
    again = make_recorder(tmp_path).record(
        RunInfo("pursuit_head_on", "pursuit_head_on", 2, pursuit(8.6)), result
    )
    p = _rerun_cli("rrd", "compare", str(path), str(again), tmp=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr


def test_record_rate_subsamples(tmp_path):
    agents = example_461("chapter")
    result = simulate(agents, 2.0, DT, record_every=1)
    path = make_recorder(tmp_path).record(RunInfo("s", "s", 2, agents, record_rate=100.0), result)
    t, _ = _scalars(path, "/metrics/distance/x-y")
    assert len(t) == 201 and np.all(np.diff(t) == _ns(0.01))


def test_interrupted_write_leaves_no_file(rec_violation, tmp_path, monkeypatch):
    import cbca.record.rerun.recorder as rec_mod

    result, good = rec_violation
    final = tmp_path / "pursuit_head_on.rrd"
    shutil.copy(good, final)
    before = final.read_bytes()

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(rec_mod, "log_events", boom)
    run = RunInfo("pursuit", "pursuit_head_on", 2, pursuit(8.6))
    with pytest.raises(KeyboardInterrupt):
        make_recorder(tmp_path).record(run, result)
    # the earlier recording is untouched and no partial file is left behind
    assert final.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pursuit_head_on.rrd"]

    fresh = tmp_path / "fresh"
    with pytest.raises(KeyboardInterrupt):
        make_recorder(fresh).record(RunInfo("pursuit", "new", 2, pursuit(8.6)), result)
    assert list(fresh.iterdir()) == []


def test_make_recorder_choices(tmp_path):
    assert isinstance(make_recorder(tmp_path, enabled=False), NullRecorder)
    assert isinstance(make_recorder(None), NullRecorder)
    r = make_recorder(tmp_path)
    assert isinstance(r, Recorder) and not isinstance(r, NullRecorder)
    assert NullRecorder().record(RunInfo("s", "s", 2, []), None) is None


def test_null_recorder_does_not_import_rerun(tmp_path):
    code = textwrap.dedent(
        f"""
        import sys
        from cbca.api import simulate
        from cbca.api.examples import example_461
        from cbca.record import RunInfo, make_recorder
        agents = example_461("chapter")
        result = simulate(agents, 0.5, 1e-3, record_every=10)
        rec = make_recorder({str(tmp_path)!r}, enabled=False)
        assert rec.record(RunInfo("s", "s", 2, agents), result) is None
        assert "rerun" not in sys.modules, "rerun imported"
        assert not any(m.startswith(("rerun", "cbca.record.rerun")) for m in sys.modules)
        for m in ("typer", "cbca.run", "cbca.cli", "cbca.scenario"):
            assert m not in sys.modules, m
        print("ok")
        """
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stdout + p.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_unreachable_viewer_still_writes_the_file(rec_violation, tmp_path):
    # nothing listens on this port: rerun gives up after its connection timeout (~10 s)
    result, _ = rec_violation
    rec = make_recorder(tmp_path, connect="rerun+http://127.0.0.1:9/proxy")
    path = rec.record(RunInfo("pursuit", "pursuit", 2, pursuit(8.6)), result)
    assert path == tmp_path / "pursuit.rrd"
    p = _rerun_cli("rrd", "verify", str(path), tmp=tmp_path / "cfg")
    assert p.returncode == 0, p.stdout + p.stderr


# --------------------------------------------------------------------------------------
# atomic recordings: failures are RecordingErrors, nothing under the final name


def _short_run():
    agents = example_461("chapter")
    return agents, simulate(agents, 1.0, DT, record_every=EVERY)


def _recorder_module():
    import cbca.record.rerun.recorder as rec_mod

    return rec_mod


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_disk_full_raises_and_leaves_nothing(tmp_path, monkeypatch):
    from cbca.errors import RecordingError

    rec_mod = _recorder_module()
    full = tmp_path / ".full"
    full.symlink_to("/dev/full")  # every write there fails with ENOSPC, as on a full disk
    monkeypatch.setattr(rec_mod, "temp_path", lambda final: full)
    agents, result = _short_run()
    with pytest.raises(RecordingError) as err:
        make_recorder(tmp_path).record(RunInfo("s", "full", 2, agents), result)
    assert err.value.path == str(tmp_path / "full.rrd")
    assert "No space left on device" in str(err.value) and str(tmp_path) in str(err.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nor the temporary file


def test_write_failing_midway_in_a_real_file(tmp_path):
    # a file size limit (RLIMIT_FSIZE) makes the write fail part way through a real file,
    # as a disk that fills up does; rerun's own error lines must not reach stderr
    out = tmp_path / "rec"
    code = textwrap.dedent(
        f"""
        import resource, signal
        from cbca.api import simulate
        from cbca.api.examples import example_461
        from cbca.errors import RecordingError
        from cbca.record import RunInfo, make_recorder
        agents = example_461("chapter")
        result = simulate(agents, 5.0, 1e-3, record_every=10)
        rec = make_recorder({str(out)!r})
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))
        try:
            rec.record(RunInfo("s", "s", 2, agents), result)
        except RecordingError as e:
            print("RecordingError:", e)
        """
    )
    env = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}
    p = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("RecordingError: "), p.stdout + p.stderr
    assert str(out / "s.rrd") in p.stdout and "File too large" in p.stdout
    assert "\x1b[" not in p.stderr and "ERROR" not in p.stderr, p.stderr
    assert list(out.iterdir()) == []


def test_not_a_folder(tmp_path):
    from cbca.errors import RecordingError

    agents, result = _short_run()
    a_file = tmp_path / "notes.txt"
    a_file.write_text("not a folder")
    for target in (a_file, a_file / "rec"):
        with pytest.raises(RecordingError, match="not a folder") as err:
            make_recorder(target).record(RunInfo("s", "s", 2, agents), result)
        assert err.value.path == str(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_unwritable_folder(tmp_path):
    # tests run as root, where chmod stops no write: /sys is a folder nobody may write in
    from cbca.errors import RecordingError

    probe = Path("/sys/.cbca-probe")
    try:
        probe.write_bytes(b"")
    except OSError:
        pass
    else:  # pragma: no cover - a writable /sys
        probe.unlink()
        pytest.skip("/sys is writable here")
    agents, result = _short_run()
    with pytest.raises(RecordingError) as err:
        make_recorder("/sys").record(RunInfo("s", "cbca-s", 2, agents), result)
    assert err.value.path == "/sys/cbca-s.rrd"
    assert err.value.cause  # the system's words, e.g. "Permission denied"
    assert not Path("/sys/cbca-s.rrd").exists()
    with pytest.raises(RecordingError, match="cannot create the folder"):
        make_recorder("/sys/cbca-rec").record(RunInfo("s", "s", 2, agents), result)


def test_leftovers_of_killed_runs_are_cleaned(tmp_path):
    # a run killed (SIGKILL) while its recording was under the temporary name
    code = textwrap.dedent(
        f"""
        import os, signal
        from pathlib import Path
        from cbca.record.rerun.recorder import temp_path
        tmp = temp_path(Path({str(tmp_path)!r}) / "old.rrd")
        tmp.write_bytes(b"RRF2" + bytes(1000))
        print(tmp.name, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    killed = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert killed.returncode == -9
    left = killed.stdout.strip()
    assert (tmp_path / left).is_file()
    leftovers = {
        left: False,  # its process is gone: removed
        f".mine.rrd.{os.getpid()}.partial": True,  # this process: a write in progress
        f".other.rrd.{os.getppid()}.partial": True,  # a live process: kept
        ".notes.partial": True,  # not cbca's pattern
        "old.rrd": True,
    }
    for name in leftovers:
        if not (tmp_path / name).exists():
            (tmp_path / name).write_bytes(b"x")
    agents, result = _short_run()
    path = make_recorder(tmp_path).record(RunInfo("s", "s", 2, agents), result)
    kept = {p.name for p in tmp_path.iterdir()}
    assert kept == {n for n, keep in leftovers.items() if keep} | {path.name}


def _children() -> set[int]:
    kids = set()
    for task in Path(f"/proc/{os.getpid()}/task").iterdir():
        kids |= {int(x) for x in (task / "children").read_text().split()}
    return kids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a display is Linux's")
def test_spawn_without_display_fails_at_once(monkeypatch):
    import socket

    from cbca.errors import RecordingError
    from cbca.record.rerun import RerunRecorder

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    before = _children()
    t0 = time.monotonic()
    with pytest.raises(RecordingError, match="no display: set DISPLAY") as err:
        RerunRecorder(None, spawn=True, port=port)
    assert time.monotonic() - t0 < 2.0
    assert f"127.0.0.1:{port}" in str(err.value) and "--out" in str(err.value)
    assert _children() == before  # no viewer started, no zombie


# --------------------------------------------------------------------------------------
# the viewer opens on the story


def _blueprint_components(path: Path) -> dict[str, list]:
    reader = rerun_chunk.RrdReader(path)
    out: dict[str, list] = {}
    for c in reader.stream(store=reader.blueprints()[0]):
        b = c.to_record_batch()
        for n in b.schema.names:
            if ":" in n:
                out.setdefault(n, []).extend(b.column(n).to_pylist())
    return out


def _static(path: Path, entity: str, component: str):
    (c,) = [c for c in _chunks(path, entity, static=True) if c.entity_path == entity]
    return c.to_record_batch().column(component).to_pylist()[0]


def test_opens_paused_on_the_closest_approach(rec_461):
    import rerun.blueprint as rrb

    result, path = rec_461
    pair = result.pairs[0]
    bp = _blueprint_components(path)
    paused = rrb.components.PlayState.Paused.value
    assert bp["TimePanelBlueprint:play_state"] == [[paused]]
    (sel,) = bp["TimePanelBlueprint:time_selection"]
    assert sel[0]["min"] < _ns(pair.min_distance_time) < sel[0]["max"]
    # the closest approach drawn whatever the cursor: both agents there and the gap
    X = np.array(_static(path, "/world/story", "Points2D:positions"))
    assert np.linalg.norm(X[0] - X[1]) == pytest.approx(pair.min_distance, abs=1e-2)
    (label,) = _static(path, "/world/story/label", "Points2D:labels")
    assert f"{pair.min_distance:.4g} m" in label and f"{pair.min_distance_time:.2f} s" in label
    # the story log shows INFO and above, not the per-sample DEBUG lines
    assert ["INFO", "WARN", "ERROR", "CRITICAL"] in bp["TextLogRows:filter_by_log_level"]


def test_regions_in_the_agents_colour_and_inside_the_bounds(tmp_path):
    from cbca.record.rerun.scene import colour

    agents = [
        Agent(
            name,
            pos,
            desired=Line(pos, (-pos[0] / 8.0, -pos[1] / 8.0)),
            strategy=strategy_461(sampling="corrected"),
        )
        for name, pos in (("a", (-6.0, -6.0)), ("b", (6.0, -6.0)), ("c", (6.0, 6.0)))
    ]
    result = simulate(agents, 4.0, DT, record_every=EVERY)
    path = make_recorder(tmp_path).record(RunInfo("three", "three", 2, agents), result)
    packed = {}
    for i, a in enumerate(agents):
        for key in ("omega", "W", "h", "D"):
            (c,) = _static(path, f"/world/regions/{a.name}/{key}", "Ellipses2D:colors")
            packed[(i, key)] = c
            assert c >> 8 == int.from_bytes(bytes(colour(i)[:3]), "big"), (a.name, key)
    # every agent's D circle (radius R) lies inside the world view's bounds
    (bounds,) = _blueprint_components(path)["VisualBounds2D:range"]
    x0, x1 = bounds[0]["x_range"]
    y0, y1 = sorted(-v for v in bounds[0]["y_range"])  # the world is mirrored (y up)
    R = agents[0].strategy.R
    X = result.positions
    assert x0 <= X[..., 0].min() - R and X[..., 0].max() + R <= x1
    assert y0 <= X[..., 1].min() - R and X[..., 1].max() + R <= y1
    # one T_k plot per observer (tabs), each with a legend of its observed agents only
    names = set()
    for col in ("ViewBlueprint:display_name",):
        names |= {v[0] for v in _blueprint_components(path)[col]}
    assert {"T_k of a (s)", "T_k of b (s)", "T_k of c (s)"} <= names


def test_notebook_show_builds_the_viewer_in_memory(tmp_path):
    pytest.importorskip("rerun_notebook")
    from rerun.notebook import Viewer

    from cbca.record import show
    from cbca.record.rerun import recording

    agents, result = _short_run()
    viewer = show(result, agents=agents, name="inline", height=600)
    assert isinstance(viewer, Viewer)
    rec, scene = recording(result, agents=agents, name="inline")
    assert scene.story is not None and scene.story.t == result.pairs[0].min_distance_time
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_notebook_example_of_the_readme(monkeypatch):
    # the README's notebook cell, run as written (the viewer is built, not displayed)
    pytest.importorskip("rerun_notebook")
    import cbca
    from cbca.scenario import load

    readme = (Path(__file__).parent.parent / "README.md").read_text()
    section = readme[readme.index("## Recordings") :]
    block = section[section.index("```python\n") + 10 :]
    block = block[: block.index("```")]
    assert "cbca.load_scenario" in block and "show(res, scn)" in block
    if not hasattr(cbca, "load_scenario"):  # the loader's top-level name lands elsewhere
        monkeypatch.setattr(cbca, "load_scenario", load, raising=False)
    monkeypatch.chdir(Path(__file__).parent.parent)
    code = block.replace("show(res, scn)", "viewer = show(res, scn)")
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    from rerun.notebook import Viewer

    assert isinstance(ns["viewer"], Viewer)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a display is Linux's")
def test_viewer_that_exits_is_reaped(monkeypatch):
    import socket

    from cbca.errors import RecordingError
    from cbca.record.rerun import recorder

    monkeypatch.setenv("DISPLAY", ":999")  # a display nobody serves
    monkeypatch.setattr(recorder, "_rerun_executable", lambda: shutil.which("false"))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    before = _children()
    with pytest.raises(RecordingError, match="the viewer exited with code 1"):
        recorder.start_viewer(port)
    assert _children() == before  # reaped: no zombie left


def test_story_time_is_in_the_recording(rec_462):
    from cbca.record.rerun import story_time

    result, path = rec_462
    assert story_time(path) == result.closest_pair.min_distance_time


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a display is Linux's")
def test_view_command_without_display(rec_461, monkeypatch, capsys):
    import socket

    from cbca.record.__main__ import main

    with socket.socket() as s:
        if s.connect_ex(("127.0.0.1", 9876)) == 0:
            pytest.skip("a viewer listens on the default port")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    _, path = rec_461
    before = _children()
    assert main([str(path)]) == 1
    assert "no display: set DISPLAY" in capsys.readouterr().err
    assert _children() == before
    assert main([]) == 2


def _headless_viewer():
    """A viewer without a window (``rerun --headless``, software rendering) on a free port;
    skips when this machine cannot run one."""
    import socket

    from cbca.record.rerun.recorder import _kill_session, _listening, _rerun_executable

    exe = _rerun_executable()
    if exe is None:
        pytest.skip("no rerun executable")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [exe, "--headless", "--port", str(port)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "RERUN_APP_ONLY": "true"},
        start_new_session=True,  # `rerun` may be a launcher: killed with its viewer
    )
    deadline = time.monotonic() + 60
    while not _listening(port):
        if proc.poll() is not None or time.monotonic() > deadline:
            _kill_session(proc)
            pytest.skip("rerun --headless does not start on this machine")
        time.sleep(0.2)
    return proc, port


def _cursor(client, deadline_s=30.0):
    """The loaded recording's timeline and time cursor (ns), once it has one."""
    deadline = time.monotonic() + deadline_s
    while True:
        recs = client.get_state().recordings
        if recs and recs[-1].current_time is not None and not client.get_state().loading:
            return recs[-1].current_timeline, recs[-1].current_time
        assert time.monotonic() < deadline, "the recording did not load"
        time.sleep(0.2)


def test_cbca_view_opens_paused_at_the_closest_approach(rec_461):
    """`cbca view FILE` puts the cursor on the closest approach; a plain open of the same
    file starts at t = 0 (Rerun 0.41's blueprint has no time cursor: the reason for the
    command, README "Recordings")."""
    from rerun.experimental import ViewerClient

    from cbca.record.rerun import TIMELINE
    from cbca.record.rerun.recorder import _kill_session

    result, path = rec_461
    proc, port = _headless_viewer()
    try:
        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
        client.open(str(path))
        assert _cursor(client) == (TIMELINE, 0)
        client.close("all")
        done = subprocess.run(
            [sys.executable, "-m", "cbca.cli", "view", str(path), "--port", str(port)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 0, done.stderr
        assert done.stdout == done.stderr == ""
        t_ns = _cursor(client)[1]
        assert t_ns == pytest.approx(result.closest_pair.min_distance_time * 1e9, abs=1.0)
    finally:
        _kill_session(proc)


def test_each_recording_keeps_its_own_layout_in_one_viewer(rec_461, tmp_path):
    """A viewer keeps one active blueprint per application: a four-agent recording opened
    after a two-agent one in the same viewer shows its own views (one T_k tab per observer),
    not the first one's."""
    from rerun.experimental import ViewerClient

    from cbca.record.rerun.recorder import _kill_session, view
    from cbca.scenario import load

    _, first = rec_461
    scn = load(Path(__file__).resolve().parent.parent / "scenarios" / "swap-four.toml")
    _, second = _record(tmp_path, scn.agents, 9.0, "swap-four")
    proc, port = _headless_viewer()
    try:
        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
        names = []
        for path in (first, second):
            view(path, port=port)
            _cursor(client)
            names.append({v.name for v in client.get_state().views})
        assert "Sampling step T_k (s)" in names[0]
        assert {f"T_k of {a} (s)" for a in "abcd"} <= names[1]
        assert "Sampling step T_k (s)" not in names[1]
    finally:
        _kill_session(proc)


def test_cbca_view_refuses_what_it_cannot_open(rec_461, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from cbca.cli import app

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    runner = CliRunner()
    res = runner.invoke(app, ["view", str(tmp_path / "none.rrd")])
    assert res.exit_code == 2 and "none.rrd: no such file" in res.stderr
    junk = tmp_path / "junk.rrd"
    junk.write_text("not a recording")
    res = runner.invoke(app, ["view", str(junk)])
    assert res.exit_code == 2 and "junk.rrd: not a readable recording" in res.stderr
    # something that is not a viewer listens on the port (it accepts, never answers): said
    # within the deadline, not a hang or a traceback
    import socket

    from cbca.record.rerun import recorder

    monkeypatch.setattr(recorder, "VIEWER_ANSWER_TIMEOUT", 2.0)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(16)
        port = s.getsockname()[1]
        res = runner.invoke(app, ["view", str(rec_461[1]), "--port", str(port)])
    assert res.exit_code == 2, res.output
    assert f"no Rerun {__import__('rerun').__version__} viewer answers on port {port}" in res.stderr


def test_writer_failure_falls_back_to_bytes_written_by_python(rec_violation, tmp_path, monkeypatch):
    # rerun's file writer fails (its reason stays in its log): the same recording is
    # encoded in memory and written by Python, complete
    rec_mod = _recorder_module()
    result, good = rec_violation

    def failing(scene, path):
        path.write_bytes(b"RRF2 truncated")
        raise RuntimeError("File-writer thread shut down prematurely")

    monkeypatch.setattr(rec_mod, "_encode_to_file", failing)
    run = RunInfo("pursuit_head_on", "pursuit_head_on", 2, pursuit(8.6))
    path = make_recorder(tmp_path).record(run, result)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pursuit_head_on.rrd"]
    p = _rerun_cli("rrd", "compare", str(good), str(path), tmp=tmp_path / "cfg")
    assert p.returncode == 0, p.stdout + p.stderr
