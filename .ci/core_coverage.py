"""Runs the numba core as plain Python (NUMBA_DISABLE_JIT=1) on short runs that reach each
of its phases, for a line coverage figure of cbca/core (see .ci/core-coverage)."""

from __future__ import annotations

import glob

import numpy as np

from cbca.api import simulate, simulate_batch
from cbca.api.examples import circle_swap, crowd_swap, example_461, example_462
from cbca.scenario import load


def main() -> None:
    # the shipped scenarios, shortened: 2D and 3D, every sampling law, behaviours,
    # regions W and Omega, pass 2 (samples inside steps)
    for f in sorted(glob.glob("scenarios/*.toml") + glob.glob("scenarios/sweeps/*.toml")):
        scn = load(f)
        steps = min(scn.n_steps, 2500)
        simulate(scn.agents, steps * scn.dt, scn.dt, record_every=7)
    simulate(example_461("chapter"), 20.0, 1e-2)  # the first encounter
    simulate(example_462("corrected"), 12.0, 1e-2)  # (4.24) switches
    simulate(circle_swap(70), 0.3, 1e-2)  # above CELL_MIN_AGENTS: the cell grid
    # scan sampling (cbca.core.scan): the guard's branches in a crowd with the neighbour
    # lists, on two threads, 3D, and the summed law
    simulate(crowd_swap(70), 3.0, 1e-2, threads=2)
    crowd = crowd_swap(8)
    for a in crowd:
        a.position = (*a.position, 0.0)
        a.velocity = (0.0, 0.0, 0.0)
        a.desired = type(a.desired)((*a.desired.position, 0.0))
    simulate(crowd, 12.0, 1e-2)
    simulate(crowd_swap(10, combine="sum"), 6.0, 1e-2)
    agents = example_461()
    pos = np.array([[[20.0, 0.0], [-10.0, 0.0]], [[20.0, 0.0], [-10.0, 3.0]]])
    simulate_batch(agents, pos, duration=1.0, dt=1e-2)


if __name__ == "__main__":
    main()
