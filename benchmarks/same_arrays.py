"""Every result array of every shipped scenario, bit for bit against a saved snapshot.

usage:
    python benchmarks/same_arrays.py save DIR [files...]     write DIR/<stem>.npz
    python benchmarks/same_arrays.py compare DIR [files...]  compare with DIR/<stem>.npz

A refactor of the core must leave every array identical (``np.array_equal``, NaN == NaN):
run ``save`` on the old tree, ``compare`` on the new one. The event tables and the agent
statistics are compared as their float64 columns (record arrays and plain (M, k) tables
alike), so a snapshot of a tree from before the named tables still compares.
"""

from __future__ import annotations

import glob
import pathlib
import sys

import numpy as np

from cbca.api import simulate
from cbca.scenario import load

ARRAYS = (
    "times",
    "positions",
    "velocities",
    "controls",
    "ua_norm",
    "gamma",
    "tracking_error",
    "observations",
    "far_ticks",
    "gamma_switches",
    "region_events",
    "coincidences",
    "agent_stats",
    "final_positions",
    "final_velocities",
)


def _plain(a) -> np.ndarray:
    a = np.asarray(a)
    if a.dtype.names:  # a record array over float64 rows: its columns
        return a.view(np.float64).reshape(a.shape[0], a.dtype.itemsize // 8)
    return a


def arrays(path: str) -> dict[str, np.ndarray]:
    """The run's arrays, as the shipped scenario's ``cbca run`` makes them."""
    scn = load(path)
    record_every = max(1, int(round(min(1.0 / (scn.record_rate * scn.dt), scn.n_steps))))
    res = simulate(scn.agents, scn.duration, scn.dt, record_every=record_every)
    d = {k: _plain(getattr(res, k)) for k in ARRAYS}
    for i, p in enumerate(res.pairs):
        d[f"pair{i}.min_distance"] = np.asarray(p.min_distance)
        d[f"pair{i}.min_distance_time"] = np.asarray(p.min_distance_time)
        d[f"pair{i}.guaranteed"] = np.asarray(p.guaranteed)
    return d


def main(argv: list[str]) -> int:
    mode, out = argv[0], pathlib.Path(argv[1])
    files = argv[2:] or sorted(glob.glob("scenarios/*.toml") + glob.glob("scenarios/sweeps/*.toml"))
    compared = differ = 0
    for f in files:
        target = out / (pathlib.Path(f).stem + ".npz")
        if mode == "compare" and not target.exists():
            print(f"{f}: no saved arrays (a file newer than {out}), not compared")
            continue
        d = arrays(f)
        if mode == "save":
            out.mkdir(parents=True, exist_ok=True)
            np.savez(target, **d)
            print(f"{f}: {len(d)} arrays saved")
            continue
        with np.load(target) as old:
            keys = set(old.files) | set(d)
            bad = []
            for k in sorted(keys):
                if k not in old.files or k not in d:
                    bad.append(f"{k} (missing)")
                    continue
                a, b = _plain(old[k]), d[k]
                if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True):
                    bad.append(k)
            compared += len(keys)
            differ += len(bad)
            print(f"{f}: {len(keys)} arrays, {len(bad)} differ" + (f": {bad}" if bad else ""))
    if mode == "compare":
        print(f"{compared} arrays compared, {differ} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
