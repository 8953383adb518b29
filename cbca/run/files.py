"""Output files: atomic writes, leftovers of killed runs, the JSON report and JUnit XML.

Every file is written under a temporary name in its target folder,
``.<name>.<pid>.partial``, flushed to disk (fsync) and renamed onto its final name only
when complete; a failed write removes the temporary and raises
:class:`cbca.errors.OutputError` naming the path and the cause. :func:`clean_leftovers`
removes the temporaries that killed runs left in a folder (cbca's own patterns only, of
processes that no longer run, older than the current run).
"""

from __future__ import annotations

import errno
import os
import re
import time
from collections.abc import Sequence
from pathlib import Path

from cbca.errors import OutputError
from cbca.run.checks import _fmt, _shown
from cbca.run.outcome import Outcome, exit_code

#: Temporaries of cbca: ``.<name>.<pid>.partial`` (outputs, recordings) and the older
#: ``.<name>.tmp-<pid>``.
LEFTOVER = re.compile(r"^\..+\.(\d+)\.partial$|^\..+\.tmp-(\d+)$")


def _cause(e: OSError) -> str:
    if e.errno is not None and e.strerror:
        return e.strerror
    if e.errno is not None:
        return os.strerror(e.errno)
    return str(e) or type(e).__name__


def temporary_name(path: str | Path) -> Path:
    """The temporary a write of ``path`` goes through (in the same folder)."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}.partial")


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write ``data`` (text is UTF-8) to ``path`` via a temporary: never a truncated file.

    Missing folders are created. Raises :class:`OutputError` (path and cause) when the file
    cannot be written: a folder in its place, no permission, no space left, ...
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(path, "is a directory")
    buf = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(path, f"cannot create its folder: {_cause(e)}") from None
    tmp = temporary_name(path)
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    except OSError as e:
        raise OutputError(path, _cause(e)) from None
    try:
        try:
            view = memoryview(buf)
            while view:
                n = os.write(fd, view)
                if n <= 0:
                    raise OSError(errno.EIO, os.strerror(errno.EIO))
                view = view[n:]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OutputError(path, _cause(e)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _sync_folder(path.parent)


def _sync_folder(folder: Path) -> None:
    """Make the rename durable (best effort: not every system can open a folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # someone else's process: leave its files alone
    return True


def clean_leftovers(folder: str | Path, before: float | None = None) -> list[Path]:
    """Remove cbca's temporaries of dead processes in ``folder`` older than ``before``.

    ``before`` is a time (``time.time()``, default now). Returns the files removed; a folder
    that does not exist or cannot be listed removes nothing.
    """
    before = time.time() if before is None else before
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for ent in entries:
        m = LEFTOVER.match(ent.name)
        if m is None:
            continue
        try:
            if not ent.is_file(follow_symlinks=False) or ent.stat().st_mtime >= before:
                continue
            if _alive(int(m.group(1) or m.group(2))):
                continue
            os.unlink(ent.path)
            removed.append(Path(ent.path))
        except OSError:
            continue
    return removed


def remove_partials_of(folder: str | Path, pids: Sequence[int]) -> None:
    """Remove the temporaries of these (killed) processes from ``folder``."""
    want = {str(p) for p in pids}
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for ent in entries:
        m = LEFTOVER.match(ent.name)
        if m and (m.group(1) or m.group(2)) in want:
            try:
                os.unlink(ent.path)
            except OSError:
                pass


# -- the JSON report ----------------------------------------------------------------------


def _entry(o: Outcome) -> dict:
    if o.report is not None:
        if o.recording_error:
            return {**o.report, "recording": None, "recording_error": o.recording_error}
        return o.report
    d = {
        "name": o.name or Path(o.file).stem,
        "file": o.file,
        "passed": False,
        "status": o.status,
        "error": o.message,
    }
    if o.plugins:
        d["plugins"] = [p.to_dict() for p in o.plugins]
    if o.time is not None:
        d["time"] = o.time
    return d


def report_json(outcomes: Sequence[Outcome], *, interrupted: int = 0) -> dict:
    """The JSON report: one entry per file, in input order (``interrupted``: the signal)."""
    out = {
        "cbca_report": 1,
        "exit_code": exit_code(outcomes, interrupted=interrupted),
        "scenarios": [_entry(o) for o in outcomes],
    }
    if interrupted:
        out["interrupted"] = True
    return out


# -- JUnit XML ------------------------------------------------------------------------------

# XML 1.0 cannot carry most control characters (a scenario name may hold any): \xNN instead.
# Kept as a pattern, compiled (and cached by re) on the first use: compiling it takes ~6 ms,
# which every `cbca run` paid at import, with or without --junit.
_NOT_XML = "[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]"


def _xml_safe(text: str) -> str:
    def sub(m: re.Match) -> str:
        c = ord(m.group())
        return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"

    return re.sub(_NOT_XML, sub, str(text))


def _failure_message(o: Outcome) -> str:
    r = o.report
    if r["expected"] == "violation":
        if r["r"] is None and not r["pairs"]:
            return "expected a violation, but no pair came within detection range"
        return (
            f"expected a violation, but every pair stayed out of Omega: closest "
            f"{_fmt(r['min_distance'], '.6g')} m to r = {_fmt(r['r'], 'g')} m at t = "
            f"{_fmt(r['min_distance_time'], '.4f')} s"
        )
    return "; ".join(f"{c['name']}: {c['detail']}" for c in r["checks"] if not c["passed"])


def _depth(p: dict) -> float:
    d, r = p["min_distance"], p["r"]
    return -(r - d) if d is not None and r is not None else float("inf")


def _failure_text(o: Outcome, message: str) -> str:
    """The failure's text: its message and, where a check names only the worst few pairs
    or agents (a crowd), every one of them, a line each."""
    r = o.report
    if r["expected"] == "violation":
        return message
    WORST_SHOWN = _shown()
    failed = {c["name"] for c in r["checks"] if not c["passed"]}
    lines = []
    bad = [p for p in r["pairs"] if p.get("entered_omega")] if "omega" in failed else []
    bad.sort(key=_depth)  # the deepest first, as the message
    if len(bad) > WORST_SHOWN:
        lines += [
            f"omega: {p['a']}-{p['b']} came to {_fmt(p['min_distance'], '.6g')} m < r = "
            f"{_fmt(p['r'], 'g')} m at t = {_fmt(p['min_distance_time'], '.4f')} s"
            for p in bad
        ]
    sb = [b for b in r.get("broken_assumptions", []) if b["kind"] in ("speed", "lemma_4_1")]
    if "speed_bounds" in failed and len(sb) > WORST_SHOWN:
        lines += [f"speed_bounds: {b['message']}" for b in sb]
    return os.linesep.join([message, *lines]) if lines else message


def _sub(parent, tag: str, text: str | None = None, **attrs: str):
    import xml.etree.ElementTree as ET

    el = ET.SubElement(parent, tag, {k: _xml_safe(v) for k, v in attrs.items()})
    if text is not None:
        el.text = _xml_safe(text)
    return el


def junit_xml(outcomes: Sequence[Outcome]) -> str:
    """JUnit XML, one test case per scenario; failures say which pair came how close.

    A failure's ``message`` is its checks' one-line details (a crowd's: the count and the
    worst few); its text adds every pair in Omega and every agent over its speed bound.

    A file that did not run is an ``error`` (its type is the status), except the files an
    interrupt left unrun, which are ``skipped``; ``time`` is the wall time in seconds.
    """
    import xml.etree.ElementTree as ET  # here: only the JUnit output needs it

    skipped = sum(1 for o in outcomes if o.status == "not_run")
    fails = sum(1 for o in outcomes if o.status == "ran" and not o.passed)
    errors = sum(1 for o in outcomes if o.status not in ("ran", "not_run"))
    suite = ET.Element(
        "testsuite",
        {
            "name": "cbca",
            "tests": str(len(outcomes)),
            "failures": str(fails),
            "errors": str(errors),
            "skipped": str(skipped),
            "time": f"{sum(o.seconds for o in outcomes):.3f}",
        },
    )
    for o in outcomes:
        case = _sub(
            suite,
            "testcase",
            classname="cbca." + Path(o.file).stem,
            name=o.name or Path(o.file).stem,
            file=o.file,
            time=f"{o.seconds:.3f}",
        )
        if o.status == "not_run":
            _sub(case, "skipped", message=o.message)
        elif o.status != "ran":
            _sub(case, "error", o.message, type=o.status, message=o.message)
        elif not o.passed:
            msg = _failure_message(o)
            _sub(case, "failure", _failure_text(o, msg), message=msg)
        notes = [str(w) for w in o.warnings]
        if o.recording_error:
            notes.append(o.recording_error)
        if notes:
            _sub(case, "system-out", os.linesep.join(notes))
    ET.indent(suite)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suite, "unicode") + "\n"


def write_reports(
    outcomes: Sequence[Outcome],
    *,
    report: str | Path | None = None,
    junit: str | Path | None = None,
    interrupted: int = 0,
    started: float | None = None,
) -> list[str]:
    """Write the JSON report and the JUnit XML asked for; the errors, one line each."""
    import json

    errors = []
    for path, make in (
        (
            report,
            lambda: json.dumps(report_json(outcomes, interrupted=interrupted), indent=2) + "\n",
        ),
        (junit, lambda: junit_xml(outcomes)),
    ):
        if path is None:
            continue
        clean_leftovers(Path(path).parent, started)
        try:
            write_atomic(path, make())
        except OutputError as e:
            errors.append(str(e))
    return errors
