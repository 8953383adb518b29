"""Runs the numba core as plain Python (NUMBA_DISABLE_JIT=1) on short runs that reach each
of its phases, for a line coverage figure of cbca/core (see .ci/core-coverage)."""

from __future__ import annotations

import glob

import numpy as np

from cbca.api import simulate, simulate_batch
from cbca.api.examples import circle_swap, crowd_swap, example_461, example_462
from cbca.scenario import load


def _packed(dim: int, combine: str = "guard") -> list:
    from cbca.api import Agent
    from cbca.api.trajectories import SetPoint, Waypoints
    from cbca.behaviours.builtin import Cooperative

    s = crowd_swap(2, combine)[0].strategy
    out = []
    for a in range(4):
        for b in range(4):
            p = (4.4 * a + 2.2 * (b % 2), 3.8 * b) + ((0.0,) if dim == 3 else ())
            goal = tuple(-c for c in p)
            out.append(
                Agent(f"p{a}{b}", p, desired=SetPoint(goal), strategy=s, behaviour=Cooperative())
            )
    far = (60.0, 0.0) + ((0.0,) if dim == 3 else ())
    way = Waypoints((far, (70.0, 10.0) + far[2:], (80.0, 0.0) + far[2:]), speed=1.0)
    out.append(Agent("w", far, desired=way, strategy=s, behaviour=Cooperative()))
    return out


def _law_cases() -> None:
    """The guard's branches called directly: the pair branch, max-suppression, the cone
    (2D, 3D), an empty cone (braking) and a coincidence."""
    from cbca.core import law
    from cbca.core.layout import N_SP, SP_ETA_Y, SP_H, SP_KAPPA_A, SP_MU, SP_R, SP_r

    st = crowd_swap(2)[0].strategy
    SP = np.zeros((1, N_SP))
    SP[0, SP_MU], SP[0, SP_R], SP[0, SP_r], SP[0, SP_H] = st.mu, st.R, st.r, st.h
    SP[0, SP_KAPPA_A], SP[0, SP_ETA_Y] = st.kappa_a, st.eta_y
    cases = (
        [(st.h - 0.5, 0.0, 0.0), (0.0, -(st.h + 0.5), 0.0)],
        [(5.5, 0.0, 0.0), (-5.5, 0.0, 0.0)],
        [(3.6, 0.0, 0.0), (0.0, 3.7, 0.0), (-2.0, 3.0, 0.0)],
        [(3.6, 0.0, 0.5), (0.0, 3.7, -0.5), (-2.0, 3.0, 0.2)],
        [(3.5, 0.0, 0.0), (-3.5, 0.0, 0.0)],
        [(0.0, 0.0, 0.0), (3.5, 0.0, 0.0)],
    )
    for ys in cases:
        Y = np.zeros((1, len(ys), 3))
        Y[0, :, :] = ys
        for n in (2, 3):
            law.guard(0, 0.3, 0.0, 0.0, 0.0, SP, np.array([len(ys)]), Y, n)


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
    # packed crowds (4.4 m apart, inside h of each other): the guard's cone and braking, 2D
    # and 3D, and a vehicle on waypoints (the Hermite spline of cbca.core.trajectory)
    for dim in (2, 3):
        simulate(_packed(dim), 1.5, 1e-2)
    # the summed law packed: the run-time certificate fails; a capacity of one held sample
    # per observer: the run is repeated with a larger one
    from cbca.api import simulation

    simulation._SCAN_K0 = 1
    simulate(_packed(2, "sum"), 1.5, 1e-2)
    _law_cases()
    agents = example_461()
    pos = np.array([[[20.0, 0.0], [-10.0, 0.0]], [[20.0, 0.0], [-10.0, 3.0]]])
    simulate_batch(agents, pos, duration=1.0, dt=1e-2)


if __name__ == "__main__":
    main()
