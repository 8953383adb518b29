"""The core's pointer entries for behaviour kernels (cbca.behaviours.entry)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numba
import numpy as np
import pytest

from cbca.api import Agent, simulate
from cbca.api.examples import example_461
from cbca.behaviours import kernels
from cbca.behaviours.builtin import Trajectory
from cbca.behaviours.entry import entry_of
from cbca.core import BEHAVIOUR_SIG


@numba.njit
def _through_entry(e, t, i, X, V, desired, params, out):
    # lay the arrays out as the core does: one (2, N, n) block, one io row
    N, n = X.shape
    xv = np.empty((2, N, n))
    xv[0] = X
    xv[1] = V
    io = np.empty(5 * n + params.shape[0])
    io[: 3 * n] = desired
    io[5 * n :] = params
    e(t, i, N, n, params.shape[0], xv.ctypes, io.ctypes)
    out[:] = io[3 * n : 5 * n]


_CASES = [
    (kernels.trajectory_kinematic, np.array([1.3, 2.0])),
    (kernels.trajectory_double_integrator, np.array([2.0, 3.0, 4.0])),
    (kernels.pursuing_kinematic, np.array([0.0, 1.5])),
    (kernels.pursuing_accel, np.array([0.0, 1.5, 2.0, 0.7])),
    (kernels.scripted, np.array([2.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 2.0, 3.0])),
    (kernels.idle, np.zeros(1)),
]


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("case", range(len(_CASES)))
def test_entry_gives_the_kernels_own_numbers(case, n):
    kern, params = _CASES[case]
    rng = np.random.default_rng(case * 10 + n)
    X = rng.normal(size=(3, n)) * 5.0
    V = rng.normal(size=(3, n))
    desired = rng.normal(size=3 * n)
    want = np.full(2 * n, np.nan)
    kern(0.7, 1, X, V, desired, params, want)
    got = np.full(2 * n, np.nan)
    _through_entry(entry_of(kern), 0.7, 1, X, V, desired, params, got)
    assert np.all(np.isfinite(want))
    np.testing.assert_array_equal(got, want)


def test_entry_is_made_once_per_kernel():
    assert entry_of(kernels.scripted) is entry_of(kernels.scripted)
    assert entry_of(kernels.scripted) is not entry_of(kernels.idle)


def test_entry_of_a_lazy_kernel_compiles_it_to_the_signature():
    @numba.njit
    def lazy(t, i, X, V, desired, params, out):
        for a in range(out.shape[0]):
            out[a] = params[0] * t + X[i, 0]

    X = np.array([[0.0, 0.0], [2.0, 1.0]])
    out = np.zeros(4)
    _through_entry(entry_of(lazy), 0.5, 1, X, X, np.zeros(6), np.array([4.0]), out)
    np.testing.assert_array_equal(out, [4.0, 4.0, 4.0, 4.0])
    assert BEHAVIOUR_SIG.args in [tuple(s) for s in lazy.signatures]


_KERNEL_SRC = """
import numba
from cbca.core import BEHAVIOUR_SIG

@numba.njit(BEHAVIOUR_SIG, cache=True)
def push(t, i, X, V, desired, params, out):
    for a in range(out.shape[0]):
        out[a] = {value}
"""

_DRIVER = """
import json, sys
import numpy as np
sys.path.insert(0, {here!r})
sys.path.insert(0, {tests!r})
import pushmod
from test_entry import _through_entry
from cbca.behaviours.entry import entry_of
e = entry_of(pushmod.push)
out = np.zeros(4)
X = np.zeros((2, 2))
_through_entry(e, 0.0, 1, X, X, np.zeros(6), np.zeros(1), out)
st = e.dispatcher.stats
print(json.dumps({{"out": out[0], "hits": sum(st.cache_hits.values()),
                   "misses": sum(st.cache_misses.values())}}))
"""


def test_entry_is_cached_with_its_kernel_and_follows_edits(tmp_path):
    """A second process loads the entry from numba's cache; editing the kernel's file
    recompiles it (the entry is filed under the kernel's source, not under cbca's)."""
    mod = tmp_path / "pushmod.py"
    driver = tmp_path / "driver.py"
    driver.write_text(
        _DRIVER.format(here=str(tmp_path), tests=os.path.dirname(os.path.abspath(__file__)))
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}

    def run():
        proc = subprocess.run(
            [sys.executable, str(driver)], capture_output=True, text=True, env=env, timeout=300
        )
        assert proc.returncode == 0, proc.stderr
        return json.loads(proc.stdout.strip().splitlines()[-1])

    mod.write_text(textwrap.dedent(_KERNEL_SRC.format(value="1.5")))
    first = run()
    second = run()
    assert first == {"out": 1.5, "hits": 0, "misses": 1}
    assert second == {"out": 1.5, "hits": 1, "misses": 0}
    mod.write_text(textwrap.dedent(_KERNEL_SRC.format(value="-2.5")))
    os.utime(mod, (os.stat(mod).st_atime, os.stat(mod).st_mtime + 10))
    third = run()
    assert third == {"out": -2.5, "hits": 0, "misses": 1}


class _BadKernel(Trajectory):
    name = "badkernel"
    summary = "a kernel that is not one"

    def __init__(self, kernel, **values):
        super().__init__(**values)
        self._k = kernel

    def kernel(self):
        return self._k


@numba.njit
def _wrong_arity(t, i, X):
    X[i, 0] = t


def _plain(t, i, X, V, desired, params, out):
    out[:] = 0.0


@pytest.mark.parametrize(
    "kernel, says",
    [
        (_plain, "expected a numba.njit function"),
        (_wrong_arity, r"it does not compile as kernel\(t, i, X, V, desired, params, out\)"),
    ],
)
def test_a_kernel_that_is_not_one_is_named_in_the_error(kernel, says):
    x, y = example_461()
    y = Agent(y.name, y.position, desired=y.desired, behaviour=_BadKernel(kernel, speed=2.0))
    with pytest.raises(
        ValueError, match=rf"agent 'y': the kernel of behaviour 'badkernel': {says}"
    ):
        simulate([x, y], 1.0, 1e-3)


def test_function_refs_pickle_as_their_dispatchers():
    """A FunctionRef's address is only good in its process: it pickles as its dispatcher
    and resolves the address again when loaded."""
    import pickle

    from cbca.api.simulation import _law_ref
    from cbca.core import sampling

    for ref in (entry_of(kernels.trajectory_kinematic), _law_ref(sampling.continuous_law)):
        back = pickle.loads(pickle.dumps(ref))
        assert back.signature() == ref.signature()
        assert back.__wrapper_address__() == ref.__wrapper_address__()


def test_function_slots_type_as_the_plain_tuple_does():
    """FunctionRefs and their tuple carry their numba type (typed once, not per call): it
    must be the type numba itself would give them."""
    import pickle

    from numba.core.types import WrapperAddressProtocol

    from cbca.core._jit import ENTRY_T, FunctionSlots

    refs = [entry_of(kernels.trajectory_kinematic), entry_of(kernels.idle)]
    slots = FunctionSlots(refs)
    assert isinstance(refs[0], WrapperAddressProtocol)
    assert numba.typeof(refs[0]) == ENTRY_T
    assert numba.typeof(slots) == numba.typeof(tuple(refs))
    back = pickle.loads(pickle.dumps(slots))
    assert type(back) is FunctionSlots and numba.typeof(back) == numba.typeof(slots)
