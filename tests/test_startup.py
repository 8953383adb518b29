"""Start-up: cbca's cached overloads load without numba's refresh of every registry
(cbca.core._jit._light_loads), and stay correct when they do."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numba

from cbca.core import _jit

ROOT = Path(__file__).resolve().parent.parent
NUMBA = Path(numba.__file__).parent


def test_symbols_are_registered_only_where_the_light_load_expects():
    """A cached overload links only if every C symbol it calls is registered. The light
    load skips the import of numba's implementation modules, so the modules that register
    symbols must be the ones _jit.SYMBOL_MODULES lists (each is handled there). A numba
    that registers symbols elsewhere fails here, before any cached kernel could fail to
    link."""
    found = set()
    for path in NUMBA.rglob("*.py"):
        rel = path.relative_to(NUMBA).as_posix()
        if rel.startswith(("tests/", "cuda/", "testing")) or "/tests/" in rel:
            continue
        if re.search(r"\badd_symbol\(", path.read_text(encoding="utf-8", errors="replace")):
            found.add(rel)
    assert found, "no add_symbol call found: the scan itself is broken"
    assert found <= set(_jit.SYMBOL_MODULES), sorted(found - set(_jit.SYMBOL_MODULES))


_WARM = """
import json, sys
from cbca.scenario import load
from cbca.api import simulate
from cbca.core import _jit
scn = load({scenario!r})
res = simulate(scn.agents, scn.duration, scn.dt, record_every=10)
print(json.dumps({{"light": len(_jit.LIGHT_LOADS),
                   "arraymath": "numba.np.arraymath" in sys.modules,
                   "d": res.closest_pair.min_distance}}))
"""


def _run(code: str, env: dict | None = None, cwd=ROOT) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, **(env or {})},
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_warm_run_loads_the_core_without_numbas_registries():
    code = _WARM.format(scenario=str(ROOT / "scenarios/paper-4.6.1-noncooperative.toml"))
    first = _run(code)  # compiles the core into the cache if this checkout has not yet
    warm = _run(code)
    assert warm["light"] >= 5  # the core, its kernels, their entries and the laws
    assert not warm["arraymath"]
    full = _run(code, {_jit.FULL_REFRESH_ENV: "1"})
    assert full["light"] == 0 and full["arraymath"]  # numba's own load, for comparison
    assert first["d"] == warm["d"] == full["d"]


_KERNEL = """
import numba
import numpy as np
from numba import typed, types
from cbca.core import BEHAVIOUR_SIG

@numba.njit(BEHAVIOUR_SIG, cache=True)
def busy(t, i, X, V, desired, params, out):
    # calls into numba's C helpers: the random state, the string hash (the hash secret),
    # a typed dict (NRT allocations)
    np.random.seed(7)
    d = typed.Dict.empty(types.unicode_type, types.float64)
    d["cbca"] = np.random.random()
    out[0] = d["cbca"]
    out[1] = float(hash("cbca") % 1000)
    out[2] = float(len(d))
    out[3] = 0.0
"""

_DRIVER = """
import json, sys
import numpy as np
sys.path.insert(0, {here!r})
sys.path.insert(0, {tests!r})
import busymod
from test_entry import _through_entry
from cbca.behaviours.entry import entry_of
from cbca.core import _jit
e = entry_of(busymod.busy)
out = np.zeros(4)
X = np.zeros((2, 2))
_through_entry(e, 0.0, 1, X, X, np.zeros(6), np.zeros(1), out)
np.random.seed(7)
print(json.dumps({{"out": out.tolist(), "expect": [np.random.random(), hash("cbca") % 1000, 1, 0],
                   "entry_light": any("busy__cbca_entry" in n for n in _jit.LIGHT_LOADS),
                   "hits": sum(e.dispatcher.stats.cache_hits.values())}}))
"""


def test_a_plugin_kernel_using_numbas_c_helpers_loads_light_and_runs(tmp_path):
    """A behaviour kernel that calls numba's random state, string hash and typed dict,
    loaded from the cache in a fresh process through its light-loaded entry, gives what
    Python gives."""
    (tmp_path / "busymod.py").write_text(textwrap.dedent(_KERNEL))
    code = _DRIVER.format(here=str(tmp_path), tests=str(ROOT / "tests"))
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONHASHSEED": "0"}
    cold = _run(code, env, cwd=tmp_path)
    warm = _run(code, env, cwd=tmp_path)
    assert cold["hits"] == 0 and warm["hits"] == 1 and warm["entry_light"]
    for r in (cold, warm):
        assert r["out"] == [float(v) for v in r["expect"]]


# -- layering: the scan loop stands on its own -----------------------------------------------


def test_the_scan_loop_imports_no_per_pair_loop():
    """cbca.core.scan imports the run state it shares with the per-pair loop from
    cbca.core.motion, not from cbca.core.simulate: importing (compiling) it compiles no
    per-pair loop."""
    code = (
        "import json, sys\nimport cbca.core.scan\n"
        "print(json.dumps({'pair': 'cbca.core.simulate' in sys.modules}))"
    )
    assert _run(code) == {"pair": False}
