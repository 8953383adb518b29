"""The recorder: one ``.rrd`` file per run, written atomically, and the viewers it feeds.

A recording is written by rerun's file writer under a temporary name in its folder
(``.<stem>.rrd.<pid>.partial``), closed, read back (its footer and manifest must be
there) and only then renamed to ``<stem>.rrd``. Where rerun's writer fails (it
keeps the reason to its own log), the same bytes are encoded in memory and written by
Python, which completes the file or gives the system's reason. Any failure on the way (a full
disk, a read-only folder, a path that is not a folder) raises
:class:`cbca.errors.RecordingError` naming the path and the cause, with nothing left under
the final name and the temporary file removed. Temporary files of runs that were killed
(their process is gone) are removed by the next run into the same folder.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import rerun as rr

from cbca.errors import RecordingError
from cbca.record import DEFAULT_PORT, RunInfo
from cbca.record.rerun.blueprint import blueprint
from cbca.record.rerun.document import document
from cbca.record.rerun.events import log_events
from cbca.record.rerun.scene import TIMELINE, Scene, application_id, recording_id
from cbca.record.rerun.series import log_controls, log_distances, log_sampling_steps
from cbca.record.rerun.world import (
    log_agents,
    log_desired,
    log_observations,
    log_regions,
    log_story,
)

VIEWER_START_TIMEOUT = 20.0  # s for a spawned viewer to listen (software rendering is slow)

# the temporary name of a recording being written: .<stem>.rrd.<pid>.partial
_TEMP = re.compile(r"^\..+\.rrd\.(?P<pid>[0-9]+)\.partial$")
_STALE_WITHOUT_PID = 24 * 3600.0  # s: where a process cannot be asked for (Windows)


def log_run(rec: rr.RecordingStream, scene: Scene) -> None:
    """Everything a recording holds, sent through ``rec``."""
    rec.send_recording_name(scene.run.name)
    if scene.story is not None:
        # read back by view(): the time a viewer is moved to
        st = scene.story
        rec.send_property(
            "story",
            rr.AnyValues(time=st.t, pair=f"{st.pair.a}-{st.pair.b}", start=st.start, end=st.end),
        )
    rec.log(
        "scenario", rr.TextDocument(document(scene), media_type=rr.MediaType.MARKDOWN), static=True
    )
    if scene.n == 3:
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    else:
        # Rerun's 2D views point y down (image convention, rerun issue 1387); the world is
        # mirrored once into the root so that the view shows y up, as in the chapter's figures
        rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    log_agents(rec, scene)
    log_desired(rec, scene)
    log_regions(rec, scene)
    log_observations(rec, scene)
    log_story(rec, scene)
    log_distances(rec, scene)
    log_sampling_steps(rec, scene)
    log_controls(rec, scene)
    log_events(rec, scene)


def _stream_for(scene: Scene) -> rr.RecordingStream:
    return rr.RecordingStream(
        application_id(scene.run.stem),
        recording_id=recording_id(scene.run.stem),
        send_properties=False,
    )


def _send_all(rec: rr.RecordingStream, scene: Scene) -> None:
    # active as well as default: each recording opens with its own bounds and story
    rec.send_blueprint(blueprint(scene), make_active=True, make_default=True)
    log_run(rec, scene)


def encode(scene: Scene) -> bytes:
    """The whole recording of ``scene`` as the bytes of an ``.rrd`` file (footer included)."""
    rec = _stream_for(scene)
    stream = rec.binary_stream()
    try:
        _send_all(rec, scene)
    finally:
        rec.disconnect()  # ends the stream with its footer
    return stream.read(flush=False) or b""


def _encode_to_file(scene: Scene, path: Path) -> None:
    """Write the recording to ``path`` with rerun's file writer (it encodes while the run
    is logged); RuntimeError when the writer fails, whose reason rerun keeps to its log."""
    rec = _stream_for(scene)
    try:
        rec.set_sinks(rr.FileSink(path))  # writes the header: fails at once on a full disk
        _send_all(rec, scene)
        rec.flush(timeout_sec=600.0)  # raises when the file writer has failed
    finally:
        rec.disconnect()  # the footer


# --------------------------------------------------------------------------------------
# files


def temp_path(final: Path) -> Path:
    """Where ``final`` is written before it is complete (same folder, hidden, this process)."""
    return final.with_name(f".{final.name}.{os.getpid()}.partial")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, owned by someone else
        return True
    return True


def clean_leftovers(folder: Path) -> list[Path]:
    """Remove the temporary files of killed runs from ``folder``; returns what was removed.

    A file is a leftover when the process named in it is gone (it cannot be a write in
    progress); where processes cannot be asked for (Windows), when it is a day old.
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for e in entries:
        m = _TEMP.match(e.name)
        if m is None or not e.is_file(follow_symlinks=False):
            continue
        pid = int(m.group("pid"))
        if pid == os.getpid():
            continue
        if os.name == "nt":
            try:
                stale = now - e.stat().st_mtime > _STALE_WITHOUT_PID
            except OSError:
                continue
        else:
            stale = not _alive(pid)
        if stale:
            try:
                os.unlink(e.path)
                removed.append(Path(e.path))
            except OSError:
                pass
    return removed


def _cause(e: BaseException) -> str:
    if isinstance(e, OSError) and e.strerror:
        return e.strerror
    return str(e) or type(e).__name__


def prepare_folder(folder: Path) -> None:
    """Create ``folder`` if needed; RecordingError when it cannot be a folder of recordings."""
    if folder.exists() and not folder.is_dir():
        raise RecordingError(folder, "not a folder (a file has that name)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except NotADirectoryError:
        raise RecordingError(folder, "not a folder (a part of the path is a file)") from None
    except FileExistsError:
        raise RecordingError(folder, "not a folder (a file has that name)") from None
    except OSError as e:
        raise RecordingError(folder, f"cannot create the folder ({_cause(e)})") from None


def _verify(path: Path, size: int | None = None) -> None:
    """The file at ``path`` has all its bytes and reads back as a closed recording."""
    from rerun.chunk import RrdReader

    if size is not None and path.stat().st_size != size:
        raise OSError(f"{path.stat().st_size} of {size} bytes on the disk")
    with warnings.catch_warnings():
        # rerun warns (and reads on) where the footer and its manifest are missing
        warnings.simplefilter("error")
        try:
            RrdReader(path).recordings()
        except Exception as e:  # noqa: BLE001 - any reason it does not read back
            raise OSError(f"the written file does not read back: {e}") from None


def _write_bytes(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def write_recording(final: Path, scene: Scene) -> Path:
    """Write the recording of ``scene`` to ``final`` through a temporary file in the same
    folder: encoded, flushed to the disk, read back, then renamed. RecordingError (path
    and the system's reason) when it cannot, with the temporary file removed."""
    tmp = temp_path(final)
    try:
        try:
            _encode_to_file(scene, tmp)  # closed: the rename below cannot expose a part
            _verify(tmp)
        except (RuntimeError, OSError):
            # rerun's writer failed and keeps its reason to its log (which is off): write
            # the same bytes ourselves, which either completes the file or gives the reason
            data = encode(scene)
            _write_bytes(tmp, data)
            _verify(tmp, len(data))
        os.replace(tmp, final)
    except BaseException as e:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        if isinstance(e, OSError) and not isinstance(e, RecordingError):
            raise RecordingError(final, _cause(e)) from None
        raise
    return final


# --------------------------------------------------------------------------------------
# viewers


def _has_display() -> bool:
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True  # macOS and Windows always have one


def _listening(port: int, timeout: float = 0.3) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=timeout):
            return True
    except OSError:
        return False


def _rerun_executable() -> str | None:
    # the one installed beside this Python (the wheel's) when the venv is not on PATH
    return shutil.which("rerun", path=os.path.dirname(sys.executable)) or shutil.which("rerun")


#: What to do without a display, by what asked for a viewer.
_NO_DISPLAY = {
    "--spawn": "use --out to write recordings and open them later, or --connect to a viewer "
    "that runs elsewhere (--spawn found no display and no viewer listening on that port)",
    "view": "open the file on a machine with one (cbca view found no display and no viewer "
    "listening on that port; --port names another)",
}


def start_viewer(port: int, purpose: str = "--spawn") -> subprocess.Popen | None:
    """Start a viewer listening on ``port`` unless one already does; RecordingError at once
    when none can be started (no display, no executable, it exits or never listens). A
    viewer that fails is reaped: no process is left behind. ``purpose`` ("--spawn" or
    "view") words the error."""
    where = f"rerun+http://127.0.0.1:{port}/proxy"
    if _listening(port):
        return None
    if not _has_display():
        raise RecordingError(
            where, f"no display: set DISPLAY (or WAYLAND_DISPLAY), or {_NO_DISPLAY[purpose]}"
        )
    exe = _rerun_executable()
    if exe is None:
        raise RecordingError(where, f"cannot start a viewer ({purpose}): no 'rerun' executable")
    log = tempfile.TemporaryFile()
    env = dict(os.environ, RERUN_APP_ONLY="true")
    proc = subprocess.Popen(
        [exe, "--port", str(port)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=log,
        env=env,
        start_new_session=True,  # the viewer outlives the run
    )
    deadline = time.monotonic() + VIEWER_START_TIMEOUT
    while time.monotonic() < deadline:
        if _listening(port):
            log.close()
            return proc
        if proc.poll() is not None:  # exited (and reaped)
            break
        time.sleep(0.1)
    if proc.poll() is None:
        # the whole session: `rerun` may be a Python launcher whose child is the viewer
        _kill_session(proc)
        why = f"the viewer did not listen within {VIEWER_START_TIMEOUT:g} s"
    else:
        log.seek(0)
        tail = log.read().decode(errors="replace").strip().splitlines()[-1:]
        why = f"the viewer exited with code {proc.returncode}" + (f": {tail[0]}" if tail else "")
    log.close()
    raise RecordingError(where, f"cannot start a viewer ({purpose}): {why}")


def _kill_session(proc: subprocess.Popen) -> None:
    """Kill a process started with ``start_new_session=True`` and everything it started,
    and reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        proc.kill()
    proc.wait()


#: How long a call to a viewer's control API may take (s): its client sets no deadline, so a
#: port whose listener accepts but never answers would otherwise hang the command.
VIEWER_ANSWER_TIMEOUT = 20.0


def _within(seconds: float, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` in a daemon thread; TimeoutError when it has not returned
    within ``seconds`` (the thread is left to the process's exit), its exception if any."""
    out: dict = {}

    def call() -> None:
        try:
            out["value"] = fn(*args, **kwargs)
        except BaseException as e:  # noqa: BLE001 - handed to the caller
            out["error"] = e

    worker = threading.Thread(target=call, name="cbca-viewer-call", daemon=True)
    worker.start()
    worker.join(seconds)
    if worker.is_alive():
        raise TimeoutError(f"no answer within {seconds:g} s")
    if "error" in out:
        raise out["error"]
    return out.get("value")


def _open_on_story(url: str, scene: Scene) -> None:
    """Move a viewer's time cursor to the closest approach, paused (best effort: Rerun's
    viewer client is experimental)."""
    if scene.story is None:
        return
    where = urlsplit(url.replace("rerun+", "", 1))
    if where.hostname not in ("127.0.0.1", "localhost") or not _listening(where.port or 0):
        return  # only a local viewer that answers; never a wait on one that does not
    try:
        from rerun.experimental import ViewerClient

        def place() -> None:
            client = ViewerClient.connect(url)
            client.set_time(TIMELINE, duration=scene.story.t, play_state="paused")

        _within(VIEWER_ANSWER_TIMEOUT, place)
    except Exception:  # noqa: BLE001, S110 - the recording is sent either way
        pass


class RerunRecorder:
    """Writes ``<out_dir>/<stem>.rrd`` per run and optionally streams it to a viewer.

    Parameters
    ----------
    out_dir : path or None
        Folder of the recordings; ``None`` writes no file (viewer only).
    spawn : bool
        Start a viewer on ``port`` now (unless one listens there) and stream every run to
        it. Raises :class:`~cbca.errors.RecordingError` at once when no viewer can start.
    connect : str or None
        gRPC URL of a running viewer to stream to.
    port : int
        Port of the spawned viewer.
    """

    def __init__(
        self,
        out_dir: str | Path | None,
        *,
        spawn: bool = False,
        connect: str | None = None,
        port: int = DEFAULT_PORT,
    ) -> None:
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.spawn = spawn
        self.connect = connect
        self.port = port
        self._cleaned = False
        self.viewer = start_viewer(port) if spawn else None

    def _viewer_urls(self) -> list[str]:
        urls = [f"rerun+http://127.0.0.1:{self.port}/proxy"] if self.spawn else []
        if self.connect and self.connect not in urls:
            urls.append(self.connect)
        return urls

    def record(self, run: RunInfo, result) -> Path | None:
        scene = Scene.build(run, result)
        final = None
        if self.out_dir is not None:
            prepare_folder(self.out_dir)
            if not self._cleaned:
                clean_leftovers(self.out_dir)
                self._cleaned = True
            final = write_recording(self.out_dir / f"{run.stem}.rrd", scene)
        for url in self._viewer_urls():
            self._stream(url, scene)
        return final

    def _stream(self, url: str, scene: Scene) -> None:
        rec = rr.RecordingStream(
            application_id(scene.run.stem),
            recording_id=recording_id(scene.run.stem),
            send_properties=False,
        )
        # a viewer that cannot be reached costs rerun's connection timeout, never the file
        sinks: list[Any] = [rr.GrpcSink(url)]
        try:
            rec.set_sinks(*sinks)
            rec.send_blueprint(blueprint(scene), make_active=True, make_default=True)
            log_run(rec, scene)
        finally:
            rec.disconnect()
        _open_on_story(url, scene)


def story_time(path: str | Path) -> float | None:
    """The time (s) of the closest approach a recording was made to open on, if any."""
    from rerun.chunk import RrdReader

    for c in RrdReader(path).stream().filter(content="+ /__properties/story"):
        b = c.to_record_batch()
        for name in b.schema.names:
            if name == "time" or name.endswith(":time"):
                return float(b.column(name).to_pylist()[0][0])
    return None


def view(path: str | Path, *, port: int = DEFAULT_PORT) -> None:
    """Open a recording in a viewer (started if none listens on ``port``), paused at its
    closest approach: what ``rerun FILE`` cannot do, since a blueprint cannot place the
    time cursor. RecordingError when no viewer can start (no display, for instance) or the
    file is not a recording."""
    path = Path(path).resolve()
    try:
        t = story_time(path)
    except Exception as e:  # noqa: BLE001 - any reason it does not read
        raise RecordingError(path, f"not a readable recording ({e})") from None
    start_viewer(port, "view")
    from rerun.experimental import ViewerClient

    url = f"rerun+http://127.0.0.1:{port}/proxy"

    def connect_and_open():
        client = ViewerClient.connect(url)
        client.open(str(path))
        return client

    try:
        client = _within(VIEWER_ANSWER_TIMEOUT, connect_and_open)
    except Exception as e:  # noqa: BLE001 - whatever listens there is not a viewer we can drive
        raise RecordingError(
            path,
            f"no Rerun {rr.__version__} viewer answers on port {port} ({type(e).__name__}: "
            f"{e}); close what listens there or name another with --port",
        ) from None
    if t is not None:
        deadline = time.monotonic() + 10.0
        while True:  # the cursor is placed once the recording has loaded
            try:
                _within(
                    VIEWER_ANSWER_TIMEOUT,
                    client.set_time,
                    TIMELINE,
                    duration=t,
                    play_state="paused",
                )
                return
            except Exception as e:  # noqa: BLE001 - not loaded yet
                if time.monotonic() > deadline:
                    raise RecordingError(
                        path, f"opened, but the viewer did not take the time cursor: {e}"
                    ) from None
                time.sleep(0.2)
