"""``python -m cbca.record FILE.rrd``: ``cbca view FILE.rrd`` under its older name (open a
recording in the Rerun viewer, paused at its closest approach; a plain ``rerun FILE.rrd``
opens at t = 0)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or args[0].startswith("-"):
        print("usage: python -m cbca.record FILE.rrd", file=sys.stderr)
        return 2
    from cbca.errors import RecordingError
    from cbca.record.rerun import view

    try:
        view(args[0])
    except RecordingError as e:
        print(f"cbca: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
