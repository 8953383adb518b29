"""The Python API above the core: trajectories in NumPy, batches."""

from __future__ import annotations

import copy
import math

import numba
import numpy as np
import pytest

from cbca.api import Circle, FigureEight, Line, SetPoint, Waypoints, simulate, simulate_batch
from cbca.api.examples import example_461
from cbca.api.trajectories import evaluate, sup_feedforward
from cbca.core import trajectory
from cbca.core._jit import python_entry

desired3 = python_entry(trajectory.desired3)  # (no Python entry of its own)

TRAJECTORIES = [
    Circle((0.0, 0.0), 20.0, 0.1),
    Circle((0.0, 0.0), 20.0, -0.1, phase=math.pi),
    FigureEight((1.0, 2.0), 5.0, 0.3),
    SetPoint((1.0, 2.0)),
    Line((0.0, 0.0), (1.0, 2.0)),
    Waypoints(((0.0, 0.0), (3.0, 4.0), (6.0, 0.0), (10.0, 10.0)), 2.0, 1.0),
]


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda t: type(t).__name__)
def test_numpy_evaluation_equals_the_core(traj):
    t = np.linspace(-1.0, 20.0, 301)
    a = evaluate(traj, t, 2)
    for k, tk in enumerate(t):
        q = np.array(desired3(traj.row(2), float(tk))).reshape(3, 3)[:, :2]  # x_d, xd_d, xdd_d
        np.testing.assert_allclose(a[k], q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(evaluate(traj, t, 2, positions_only=True), a[:, 0], atol=1e-12)


def test_sup_feedforward_of_the_461_circle():
    # 4.6.1: ||xdd_d + kappa xd_d|| = A w sqrt(w^2 + kappa^2) = 100.0002 (docs/chapter-notes.md)
    v = sup_feedforward(Circle((0.0, 0.0), 20.0, 0.1), 50.0, 150.0, 2)
    assert v == pytest.approx(20 * 0.1 * math.sqrt(0.01 + 2500.0), rel=1e-9)


def _positions(runs):
    rng = np.random.default_rng(7)
    pos = np.zeros((runs, 2, 2))
    pos[:, 0] = (10.0, 0.0)
    pos[:, 1] = np.array([-10.0, 0.0]) + rng.uniform(-4.0, 4.0, size=(runs, 2))
    return pos


def test_batch_equals_single_runs():
    agents = example_461("chapter")
    pos = _positions(4)
    res = simulate_batch(agents, pos, duration=20.0, dt=1e-3)
    for b in range(4):
        ag = copy.deepcopy(agents)
        ag[1].position = tuple(pos[b, 1])
        one = simulate(ag, 20.0, 1e-3, record_every=1000)
        # the batch kernel is a separate (parallel) compilation of the same code: LLVM may
        # order a few operations differently, so agreement is to rounding, not bit for bit
        assert res.min_distance[b, 0] == pytest.approx(one.pairs[0].min_distance, abs=1e-12)
        assert res.min_distance_time[b, 0] == pytest.approx(
            one.pairs[0].min_distance_time, abs=1e-12
        )
        assert res.observations[b] == len(one.observations)
        np.testing.assert_allclose(res.final_positions[b], one.final_positions, atol=1e-9)


def test_batch_does_not_depend_on_the_thread_count():
    agents = example_461("corrected")
    pos = _positions(6)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = simulate_batch(agents, pos, duration=10.0, dt=1e-3)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        b = simulate_batch(agents, pos, duration=10.0, dt=1e-3)
    finally:
        numba.set_num_threads(old)
    np.testing.assert_array_equal(a.min_distance, b.min_distance)
    np.testing.assert_array_equal(a.observations, b.observations)


def test_batch_rejects_bad_shapes_and_values():
    agents = example_461("chapter")
    with pytest.raises(ValueError, match="shape"):
        simulate_batch(agents, np.zeros((3, 3, 2)), duration=1.0, dt=1e-3)
    pos = _positions(2)
    pos[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        simulate_batch(agents, pos, duration=1.0, dt=1e-3)


# ---------------------------------------------------------------------------------------
# faults, interrupts, progress and estimates
# ---------------------------------------------------------------------------------------

import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402

from cbca.api import Agent, estimate  # noqa: E402
from cbca.behaviours.base import Behaviour  # noqa: E402
from cbca.core import BEHAVIOUR_SIG  # noqa: E402
from cbca.errors import BehaviourError, SimulationError  # noqa: E402


@numba.njit(BEHAVIOUR_SIG)
def _float_div(t, i, X, V, desired, params, out):
    for a in range(out.shape[0]):
        out[a] = 0.0
    if t >= 1.0:
        out[0] = 1.0 / params[0]  # params[0] = 0: ZeroDivisionError


@numba.njit(BEHAVIOUR_SIG)
def _int_div(t, i, X, V, desired, params, out):
    for a in range(out.shape[0]):
        out[a] = 0.0
    if t >= 1.0:
        out[0] = 7 // int(params[0])


@numba.njit(BEHAVIOUR_SIG)
def _raises(t, i, X, V, desired, params, out):
    for a in range(out.shape[0]):
        out[a] = 0.0
    if t >= 1.0:
        raise ValueError("a plugin's own error")


@numba.njit(BEHAVIOUR_SIG)
def _nan(t, i, X, V, desired, params, out):
    for a in range(out.shape[0]):
        out[a] = 0.0
    if t >= 1.0:
        out[0] = np.nan


class _Faulty(Behaviour):
    """A kinematic behaviour whose kernel is given: an isolated test behaviour (it is in
    no registry)."""

    name = "faulty"

    def __init__(self, kernel):
        super().__init__()
        self._k = kernel

    @property
    def kinematic(self):
        return True

    def kernel(self):
        return self._k

    def pack(self, ctx):
        return np.zeros(1)


@pytest.mark.parametrize("kernel", [_float_div, _int_div, _raises, _nan])
def test_a_faulty_kernel_ends_the_run_with_a_behaviour_error(kernel, capfd):
    agents = example_461()[:1] + [Agent("y", (10.0, 0.0), behaviour=_Faulty(kernel))]
    with pytest.raises(BehaviourError) as info:
        simulate(agents, 3.0, 1e-3)
    e = info.value
    assert isinstance(e, SimulationError)
    assert (e.behaviour, e.agent) == ("faulty", "y")
    assert 1.0 <= e.time <= 1.0 + 2e-3
    assert "faulty" in str(e) and "'y'" in str(e)
    err = capfd.readouterr().err
    assert "Exception ignored" not in err and "Traceback" not in err


def test_progress_is_reported_and_ends_at_one():
    seen = []
    simulate(example_461(), 600.0, 1e-3, record_every=600_000, progress=seen.append)
    assert seen and seen[-1] == 1.0
    assert all(0.0 <= f <= 1.0 for f in seen)
    assert seen == sorted(seen)


def test_ctrl_c_stops_the_core_and_raises_keyboard_interrupt(tmp_path):
    code = textwrap.dedent(
        """
        import sys, time
        from cbca.api import simulate
        from cbca.api.examples import example_461
        simulate(example_461(), 1.0, 1e-3)  # compiled, or loaded from the cache
        print("ready", flush=True)
        t = time.monotonic()
        try:
            simulate(example_461(), 1e5, 1e-3, record_every=10**8)
        except KeyboardInterrupt:
            print("interrupted after", time.monotonic() - t, flush=True)
            sys.exit(7)
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout.readline().strip() == "ready"
    import time

    time.sleep(1.0)
    t = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 7, out + err
    assert time.monotonic() - t < 5.0  # within ~1 s on an idle machine
    assert "SystemError" not in err and "interrupted after" in out


def test_estimate_counts_steps_samples_and_memory():
    agents = example_461()
    e = estimate(agents, 150.0, 1e-3, record_every=10)
    assert e.steps == 150_000 and e.records == 15_001
    assert e.bytes >= e.records * 8 * (3 * 2 * 2 + 3 * 2)
    res = simulate(agents, 150.0, 1e-3, record_every=10)
    assert len(res.observations) + len(res.far_ticks) <= e.samples
    # a fixed period far below dt: the samples, not the steps, say what the run costs
    import dataclasses

    fixed = agents[0].strategy.with_(sampling="fixed", period=1e-9)
    tiny = [dataclasses.replace(agents[0], strategy=fixed), agents[1]]
    assert estimate(tiny, 1.0, 1e-3).samples > 1e9
    big = estimate(agents, 1e6, 1e-3, record_every=1)
    assert big.steps == 10**9 and big.bytes > 10**11


_NO_JIT_RUNS = textwrap.dedent(
    """
    import sys
    import numpy as np
    from cbca.api import simulate
    from cbca.api.examples import example_461, example_462
    from cbca.core.layout import columns
    out = {}
    for name, ex, T in (("461", example_461, 18.0), ("462", example_462, 12.0)):
        r = simulate(ex("corrected"), T, 1e-2)
        for k in ("positions", "velocities", "controls", "ua_norm", "gamma", "tracking_error"):
            out[f"{name}.{k}"] = getattr(r, k)
        for k in ("observations", "far_ticks", "gamma_switches", "region_events", "agent_stats"):
            out[f"{name}.{k}"] = columns(getattr(r, k))
        out[f"{name}.min"] = np.array([(p.min_distance, p.min_distance_time) for p in r.pairs])
    np.savez(sys.argv[1], **out)
    """
)


def test_the_core_runs_without_the_jit_and_gives_the_same_numbers(tmp_path):
    # NUMBA_DISABLE_JIT=1: the core runs as plain Python (debugger, coverage); a short
    # 4.6.1 (its first encounter) and 4.6.2 ((4.24) switching) agree with the JIT to 1e-12
    import os

    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    for mode, extra in (("nojit", env), ("jit", dict(os.environ))):
        out = tmp_path / f"{mode}.npz"
        p = subprocess.run(
            [sys.executable, "-c", _NO_JIT_RUNS, str(out)],
            env=extra,
            capture_output=True,
            text=True,
        )
        assert p.returncode == 0, p.stderr
    a, b = np.load(tmp_path / "nojit.npz"), np.load(tmp_path / "jit.npz")
    assert a.files == b.files
    assert len(a["461.observations"]) > 5 and len(a["462.gamma_switches"]) > 0
    for k in a.files:
        assert a[k].shape == b[k].shape, k
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-12, err_msg=k)
