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
import pytest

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
arraymath = "numba.np.arraymath" in sys.modules
arrayobj = "numba.np.arrayobj" in sys.modules
import numba, numpy as np
from cbca.core import simulate as core, sampling
libs = [c.library for d in (core._run, core._setup) for c in d.overloads.values()]
unparsed = [type(lib).__name__ == "_LightLibrary" and "_cbca_bitcode" in lib.__dict__
            for lib in libs]
from numba.core.runtime import nrt
lib = nrt.rtsys._library
deferred = isinstance(lib, _jit._NRTLibrary) and lib._real is None
fresh = numba.njit(lambda n: np.ones(n).sum())(3)  # a compile after a light load
# a compile that links a light-loaded library (its bitcode parsed only now)
law = _jit.law_kernel(sampling.chapter_law)
law_lib = law.overloads[law.signatures[0]].library
law_pending = "_cbca_bitcode" in law_lib.__dict__
p = np.zeros(sampling.N_LP)
p[sampling.LP_T0], p[sampling.LP_RHO], p[sampling.LP_ETA_SUM] = 0.5, 0.8, 4.0
linked = numba.njit(lambda d, p: law(d, True, p) + 0.0)(30.0, p)
print(json.dumps({{"light": sorted(n.split(" at ")[0][10:] for n in _jit.LIGHT_LOADS),
                   "arraymath": arraymath, "arrayobj": arrayobj,
                   "d": res.closest_pair.min_distance, "unparsed": unparsed,
                   "nrt_deferred": deferred, "fresh": fresh,
                   "law_pending": law_pending, "linked": linked,
                   "law_parsed_after": "_cbca_bitcode" not in law_lib.__dict__,
                   "nrt_after": type(getattr(lib, "_real", lib)).__name__}}))
"""


def _run(code: str, env: dict | None = None, cwd=ROOT):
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
    # the step loop, its set-up, the law and the obstacle's entry; no kernel: the entry's
    # code holds it (cbca.behaviours.kernels)
    assert warm["light"] == ["_run", "_setup", "chapter_law", "trajectory_kinematic__cbca_entry_v2"]
    assert not warm["arraymath"] and not warm["arrayobj"]  # _jit._light_env
    # no library's linking bitcode was parsed for the run (_jit._unserialize_light); a
    # compile that links one parses it then, and its code gives what the law gives
    assert warm["unparsed"] and all(warm["unparsed"])
    assert warm["law_pending"] and warm["law_parsed_after"]
    assert warm["linked"] == max(0.5, 0.8 * 30.0 / 4.0)
    # the NRT's functions were not compiled for the run (_jit._NRTLibrary), and a compile
    # afterwards, which needs them, compiled them and ran
    assert warm["nrt_deferred"] and warm["fresh"] == 3.0
    assert warm["nrt_after"] == full_library_class()
    full = _run(code, {_jit.FULL_REFRESH_ENV: "1"})
    assert full["light"] == [] and full["arraymath"]  # numba's own load, for comparison
    assert not any(full["unparsed"])
    assert not full["nrt_deferred"] and full["fresh"] == 3.0 and full["linked"] == 6.0
    assert first["d"] == warm["d"] == full["d"]


_SYMBOLS = """
import json
from llvmlite import binding as ll
from cbca.scenario import load
from cbca.api import simulate
from cbca.core import _jit
loaded = []
light = _jit._unserialize_light
def spy(codegen, serialized):  # keeps each light library with its machine code
    lib = light(codegen, serialized)
    loaded.append((serialized[2][0], lib))
    return lib
_jit._unserialize_light = spy
scn = load({scenario!r})
simulate(scn.agents, scn.duration, scn.dt, record_every=10)
report = []
for obj, lib in loaded:
    engine = lib._codegen._engine
    mod = ll.parse_bitcode(lib._cbca_bitcode)  # what numba's load parses
    defined = [g for gs in (mod.functions, mod.global_variables) for g in gs
               if not g.is_declaration]
    numba_names = {{g.name for g in defined}}
    private = {{g.name for g in defined if g.linkage == ll.Linkage.private}}
    mine = _jit.object_symbols(obj)
    report.append({{"n": len(numba_names), "extra": sorted(mine - numba_names),
                    "missing": sorted(numba_names - mine - private),
                    "known": all(engine.is_symbol_defined(x) for x in numba_names - private)}})
print(json.dumps(report))
"""


def test_the_light_load_knows_the_names_numbas_load_would():
    """_jit.object_symbols reads from a cached library's machine code the names numba's
    load takes from its linking bitcode: the same, but for LLVM's private globals (which no
    symbol table holds and no other module can name). Checked on every library a warm run
    of 4.6.1 loads; a toolchain that emits symbols otherwise fails here."""
    code = _SYMBOLS.format(scenario=str(ROOT / "scenarios/paper-4.6.1-noncooperative.toml"))
    _run(code)  # compiles the core into the cache if this checkout has not yet
    report = _run(code)
    assert len(report) == 4  # the step loop, its set-up, the law, the obstacle's entry
    for lib in report:
        assert lib["n"] > 0 and lib["extra"] == [] and lib["missing"] == []
        assert lib["known"]
    assert max(lib["n"] for lib in report) > 50


_IR = r"""
@.const.private = private unnamed_addr constant [4 x i8] c"abc\00"
@visible = global i64 7
@shared = linkonce_odr global i64 1
declare i64 @elsewhere(i64)
define internal i64 @helper(i64 %x) noinline {
  %y = call i64 @elsewhere(i64 %x)
  ret i64 %y
}
define i64 @entry(i64 %x) {
  %a = call i64 @helper(i64 %x)
  %p = load i8, ptr @.const.private
  %b = load i64, ptr @visible
  %c = add i64 %a, %b
  ret i64 %c
}
"""


def test_object_symbols_names_what_an_object_defines():
    """On an object LLVM emits here: the external, internal (local) and linkonce (weak)
    definitions, not the declaration nor the private constant."""
    import llvmlite.binding as ll

    ll.initialize_native_target()
    ll.initialize_native_asmprinter()
    mod = ll.parse_assembly(_IR)
    machine = ll.Target.from_default_triple().create_target_machine()
    obj = machine.emit_object(mod)
    if obj[:4] != b"\x7fELF":
        pytest.skip("not an ELF platform: the light load goes numba's way there")
    assert _jit.object_symbols(obj) == {"entry", "helper", "visible", "shared"}


def test_object_symbols_reads_only_elf64_objects():
    assert _jit.object_symbols(b"") is None
    assert _jit.object_symbols(b"\xcf\xfa\xed\xfe" + bytes(60)) is None  # Mach-O
    assert _jit.object_symbols(b"\x7fELF\x01\x01" + bytes(58)) is None  # 32-bit
    assert _jit.object_symbols(b"\x7fELF\x02\x01" + bytes(58)) is None  # no sections


def full_library_class() -> str:
    from numba.core.codegen import JITCodeLibrary

    return JITCodeLibrary.__name__


def test_numbas_nrt_initialisation_is_what_the_light_load_does():
    """_jit._light_nrt does what numba's rtsys.initialize does but for compiling the NRT's
    functions, which it defers: a numba whose initialisation does more fails here (its
    calls and the attributes it sets, read from its source)."""
    import ast
    import inspect

    from numba.core.runtime import nrt

    tree = ast.parse(textwrap.dedent(inspect.getsource(type(nrt.rtsys).initialize)))
    calls = {
        getattr(n.func, "attr", getattr(n.func, "id", None))
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
    }
    assert calls == {"memsys_enable_stats", "startswith", "add_symbol", "compile_nrt_functions"}
    sets = {
        t.attr
        for n in ast.walk(tree)
        if isinstance(n, ast.Assign)
        for t in n.targets
        if isinstance(t, ast.Attribute)
    }
    assert sets == {"_library", "_init"}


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


# -- the cbca command imports numba without what numba only looks at -------------------------

_LEAN = """
import json, sys
{before}
from cbca.cli import NUMBA_OPTIONALS, lean_numba_import
lean_numba_import()
import numba
from numba.core import config
from numba.misc import coverage_support
seen = {{"coverage": coverage_support.coverage_available, "yaml": config._HAVE_YAML,
         "scipy": "scipy" in sys.modules}}
left = [m for m in NUMBA_OPTIONALS if m in sys.modules and sys.modules[m] is None]
import coverage, scipy, yaml  # importable again, as if nothing had happened
print(json.dumps({{"seen": seen, "left": left,
                   "hooks": [type(f).__name__ for f in sys.meta_path]}}))
"""


def test_the_cbca_command_imports_numba_without_coverage_scipy_and_yaml(tmp_path):
    out = _run(_LEAN.format(before=""), cwd=tmp_path)
    assert out["seen"] == {"coverage": False, "yaml": False, "scipy": False}
    assert out["left"] == [] and "_LeanNumba" not in out["hooks"]  # one shot, then gone
    plain = _run("import json, numba, sys\nprint(json.dumps('scipy' in sys.modules))")
    assert plain is True  # without the hook numba does import scipy: the hook is what hid it


def test_the_lean_import_keeps_what_is_already_imported_or_configured(tmp_path):
    """Coverage imported before numba (``coverage run``, pytest-cov) keeps numba's coverage
    hooks; a ./.numba_config.yaml keeps numba's reading of it."""
    out = _run(_LEAN.format(before="import coverage, scipy"), cwd=tmp_path)
    assert out["seen"] == {"coverage": True, "yaml": False, "scipy": True}
    (tmp_path / ".numba_config.yaml").write_text("# nothing set\n")
    out = _run(_LEAN.format(before=""), cwd=tmp_path)
    assert out["seen"] == {"coverage": False, "yaml": True, "scipy": False}


def test_only_the_cbca_command_imports_numba_lean(monkeypatch):
    """main() installs the hook when it owns the process (the cbca command), not when a
    program calls it."""
    import cbca.cli as cli

    def leave(code):
        raise SystemExit(code)

    calls = []
    monkeypatch.setattr(cli, "lean_numba_import", lambda: calls.append("lean"))
    monkeypatch.setattr(cli, "only_the_command_named", lambda argv: calls.append("only"))
    monkeypatch.setattr(cli, "pause_gc", lambda: None)
    monkeypatch.setattr(cli, "app", lambda: None)
    monkeypatch.setattr(cli, "_exit", leave)
    for owner in (False, True):
        monkeypatch.setattr(cli, "_owns_process", lambda owner=owner: owner)
        with pytest.raises(SystemExit):
            cli.main()
        assert calls == (["lean", "only"] if owner else [])


def test_the_cbca_command_builds_only_the_command_it_runs(monkeypatch):
    import typer.main

    import cbca.cli as cli

    everything = list(cli.app.registered_commands)

    def names():
        return [
            c.name or typer.main.get_command_name(c.callback.__name__)
            for c in cli.app.registered_commands
        ]

    full = names()
    assert {"run", "validate", "new-behaviour", "sweep"} <= set(full)
    for argv, kept in (
        (["cbca", "run", "a.toml"], ["run"]),
        (["cbca", "new-behaviour", "x"], ["new-behaviour"]),
        (["cbca"], None),
        (["cbca", "--version"], None),
        (["cbca", "rn", "a.toml"], None),  # the group's did-you-mean needs them all
    ):
        monkeypatch.setattr(cli.app, "registered_commands", list(everything))
        cli.only_the_command_named(argv)
        assert names() == (kept or full)


def test_a_command_built_alone_parses_and_helps_as_in_the_whole_app():
    """The command that `cbca run` builds alone gives the help and the errors it gives
    built with the others (only the program's name in the usage line differs)."""
    env = {**os.environ, "COLUMNS": "100", "NO_COLOR": "1", "TERM": "dumb"}
    alone = [sys.executable, "-m", "cbca.cli"]
    whole = [
        sys.executable,
        "-c",
        "import sys; from cbca.cli import app; sys.argv[0] = 'cbca'; app()",
    ]
    for args in (["run", "--help"], ["run", "--bogus"], ["validate"]):
        outs = []
        for cmd in (alone, whole):
            proc = subprocess.run(cmd + args, capture_output=True, text=True, cwd=ROOT, env=env)
            text = (proc.stdout + proc.stderr).replace("python -m cbca.cli", "cbca")
            text = re.sub(r"Usage: \S+", "Usage: cbca", text)
            outs.append((proc.returncode, [line.rstrip() for line in text.splitlines()]))
        assert outs[0] == outs[1], args
        assert any(outs[0][1])


_LAZY_MOD = """
from cbca.core._jit import jit

@jit
def inner(x):
    return x + 1.0

@jit(python=True)
def outer(x):
    return inner(x) * 2.0
"""

_LAZY = """
import json, sys
sys.path.insert(0, {here!r})
import lazymod
made = lazymod.inner._cache._real is not None
r = lazymod.outer(1.0)
print(json.dumps({{"made_on_import": made, "made": lazymod.inner._cache._real is not None,
                   "r": r, "kind": type(lazymod.inner._cache).__name__}}))
"""


def test_a_compiled_only_function_makes_its_cache_on_first_use(tmp_path):
    """Importing makes no numba cache object for the core's compiled-only functions (each
    finds its folder and writes a test file in it: _jit.LazyCache): the first compile makes
    it and saves into it; a warm process, whose callers load from the cache with the
    callee's code inside, never makes it."""
    (tmp_path / "lazymod.py").write_text(_LAZY_MOD)
    code = _LAZY.format(here=str(tmp_path))
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    cold = _run(code, env, cwd=tmp_path)
    assert cold == {"made_on_import": False, "made": True, "r": 4.0, "kind": "LazyCache"}
    assert any("inner" in p.name for p in (tmp_path / "cache").rglob("*.nbi"))
    warm = _run(code, env, cwd=tmp_path)
    assert warm == {"made_on_import": False, "made": False, "r": 4.0, "kind": "LazyCache"}


def test_collection_resumes_with_the_start_up_frozen():
    """cbca.cli.resume_gc turns the collector back on and freezes what existed before (a
    collection never examines it again); called again, it freezes nothing more."""
    import gc

    import cbca.cli as cli

    was = gc.isenabled()
    gc.disable()
    try:
        before = gc.get_freeze_count()
        cli.resume_gc()
        assert gc.isenabled() and gc.get_freeze_count() > before
        frozen = gc.get_freeze_count()
        cli.resume_gc()
        assert gc.get_freeze_count() == frozen
    finally:
        gc.unfreeze()
        (gc.enable if was else gc.disable)()
