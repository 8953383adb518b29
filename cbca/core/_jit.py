"""Every jit option of the core in one place (the numba-stats habit).

No kernel hard-codes flags: they all take ``jit``, ``jit_sig`` or ``compiled_only`` from
here. ``cache=True`` writes compiled code next to the sources (or under
``NUMBA_CACHE_DIR``); ``fastmath`` stays off so that runs are bit-for-bit reproducible;
``error_model="numpy"`` lets a division by zero give inf/nan (which the core detects and
reports) instead of raising inside a kernel.
"""

from __future__ import annotations

import functools
import os
import sys
import types as pytypes
import warnings

import numba
from numba import types
from numba.core import cgutils
from numba.core.errors import NumbaExperimentalFeatureWarning
from numba.core.registry import CPUDispatcher as Dispatcher
from numba.extending import intrinsic, typeof_impl

# First-class function types are how behaviour kernels and sampling laws reach the core
# without recompiling it (docs/architecture.md): the feature is stable in practice, so its
# "experimental" warning is silenced here, once.
warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)

OPTIONS = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True}

#: Set (to anything but "" or "0") to load cbca's cached code the way numba ships it.
FULL_REFRESH_ENV = "CBCA_NUMBA_FULL_REFRESH"

#: The numba modules that register C symbols for compiled code (``llvmlite``'s
#: ``add_symbol``) and when each runs. A cached overload is machine code: it links only if
#: every symbol it calls is registered. tests/test_startup.py fails when an installed numba
#: registers symbols anywhere else, which would make the light loads below unsafe.
SYMBOL_MODULES = {
    "core/base.py": "numba's C helpers and Python's exceptions: on import of numba",
    "core/externals.py": "C maths: when the target context is made",
    "core/runtime/nrt.py": "the NRT: initialised by the light load (_light_nrt)",
    "cpython/hashing.py": "the hash secret: imported by the light load",
    "np/ufunc/parallel.py": "the threading layer: by a parallel overload's reload_init",
}


#: The overloads this process loaded the light way (their functions' reprs), for tests.
LIGHT_LOADS: list[str] = []


def _light_loads():
    """Load cbca's cached overloads without numba's refresh of every registry.

    Before each cached load numba refreshes the target context: it imports and installs
    every implementation module it has (``numba.np.*``, ``numba.cpython.*``, the typed
    containers, ...), and ``numba.np.arraymath`` imports ``scipy.linalg`` for its BLAS
    check: about 0.3 s of a warm ``cbca run`` whose simulation takes 0.03 s
    (benchmarks/README.md, start-up). Machine code needs none of that, only its symbols
    (SYMBOL_MODULES): the light load initialises the NRT and imports the hash secret, as the
    refresh would, and leaves the rest to the first compile, which refreshes the contexts
    itself (numba's CompilerBase). Each library is rebuilt without parsing its linking
    bitcode (:func:`_unserialize_light`), and the environments of numba's own functions
    inlined into it without importing their modules (:func:`_light_env`).

    Only functions of cbca's own modules and the entries cbca makes for behaviour kernels
    (``light_load``) load this way; any other function, and any overload the light load
    does not find or cannot rebuild, goes through numba's own load.
    """
    from numba.core import caching, environment

    if os.environ.get(FULL_REFRESH_ENV, "") not in ("", "0"):
        return
    numba_load = caching.Cache.load_overload
    if getattr(numba_load, "_cbca", False):
        return
    numba_rebuild_env = environment._rebuild_env
    ready = []

    def _rebuild_env_light(modname, consts, env_name):
        # numba/core/environment.py _rebuild_env, but for a module of numba's own that is
        # not imported yet (see _light_env)
        env = environment.lookup_environment(env_name)
        if env is None and modname not in sys.modules and modname.startswith("numba."):
            return _light_env(environment.Environment, modname, consts, env_name)
        return numba_rebuild_env(modname, consts, env_name)

    def load_overload(self, sig, target_context):
        py = getattr(self, "_py_func", None)
        module = str(getattr(py, "__module__", ""))
        mine = getattr(py, "_cbca_light", False) or module.startswith("cbca.")
        if mine:
            if not ready:
                _light_nrt(target_context)
                import numba.cpython.hashing  # noqa: F401 (the _numba_hashsecret_ symbols)

                ready.append(True)
            codegen = target_context.codegen()
            codegen.unserialize_library = _unserialize_light.__get__(codegen)
            environment._rebuild_env = _rebuild_env_light
            try:
                with self._guard_against_spurious_io_errors():
                    data = self._load_overload(sig, target_context)
            except Exception:  # not rebuilt this way: numba's own load decides
                data = None
            finally:
                del codegen.unserialize_library
                environment._rebuild_env = numba_rebuild_env
            if data is not None:
                LIGHT_LOADS.append(self._name)
                return data
        return numba_load(self, sig, target_context)

    load_overload._cbca = True
    caching.Cache.load_overload = load_overload


def _light_env(cls, modname, consts, env_name):
    """The environment of an implementation of numba's own, rebuilt without importing its
    module (numba/core/environment.py ``_rebuild_env`` imports it to hand its ``__dict__``
    over as the environment's globals).

    The core's cached code carries the environments of the numba functions inlined into it
    (``np.empty``, ``np.zeros``, ``carray``: ``numba.np.arrayobj``, whose import pulls in
    numba's strings, random numbers and sorts: ~20-30 ms of a warm ``cbca run``;
    benchmarks/README.md, start-up). Compiled nopython code reads an environment's
    constants only; its globals are read by object-mode code alone (numba/core/pylowering.py),
    which numba's implementation modules do not have, and by numba's own Python, for
    ``__name__`` only (``Environment.can_cache``, ``__reduce__``): so the globals here hold
    ``__name__``. A later compile that makes the same environment gets this one from numba's
    memo, as it would have got the imported one."""
    env = cls({"__name__": modname})
    env.consts[:] = consts
    env.env_name = env_name
    cls._memo[env_name] = env
    return env


def _unserialize_light(codegen, serialized):
    """numba's ``unserialize_library`` for a cached library of machine code (its ``'object'``
    kind, numba/core/codegen.py ``_unserialize``) but for its *linking module*, the LLVM
    bitcode of the whole library kept beside the machine code for linking it into a later
    compile: numba parses it on every load and walks its functions and globals to learn the
    names the library defines. For the core's step loop that is ~370 kB of bitcode, and
    ~90 ms of a warm 4.6.1 ``cbca run`` over the four libraries it loads
    (benchmarks/README.md, start-up). Here the names come from the machine code's own symbol table
    (:func:`object_symbols`), and the bitcode is parsed only if a compile links the library
    (:class:`_LightLibrary`). Anything but an ELF object of the JIT's own library class goes
    numba's way."""
    from numba.core.codegen import JITCodeLibrary

    name, kind, data = serialized
    symbols = None
    if kind == "object" and codegen._library_class is JITCodeLibrary:
        symbols = object_symbols(data[0])
    if symbols is None:
        return type(codegen).unserialize_library(codegen, serialized)
    object_code, linking_bitcode = data
    library = codegen.create_library(name)
    library.enable_object_caching()
    library._set_compiled_object(object_code)
    library.__class__ = _light_library_class()
    library._cbca_bitcode = linking_bitcode
    library._finalize_final_module()
    codegen._engine._defined_symbols |= symbols
    return library


@functools.cache
def _light_library_class():
    """numba's JIT library class, with its linking module parsed on first use (made on the
    first light load: numba's codegen is imported by then)."""
    from llvmlite import binding as ll
    from numba.core.codegen import JITCodeLibrary

    class _LightLibrary(JITCodeLibrary):
        """A library loaded by :func:`_unserialize_light`: numba's linking module is parsed
        from the kept bitcode when a compile first asks for it."""

        def _get_module_for_linking(self):
            bitcode = self.__dict__.pop("_cbca_bitcode", None)
            if bitcode is not None:
                self._shared_module = ll.parse_bitcode(bitcode)
            return super()._get_module_for_linking()

    return _LightLibrary


def object_symbols(obj: bytes) -> set[str] | None:
    """The names an ELF64 little-endian object (what numba's JIT caches on Linux) defines:
    every named function, object or untyped symbol of its symbol table that is not undefined,
    whatever its binding. None for any other format (numba's own load then decides).

    These are the names numba's ``JitEngine._load_defined_symbols`` takes from the linking
    module, but for LLVM's private globals (string constants and the like), which no symbol
    table holds and which numba never looks up: a private name is visible in its own module
    only. tests/test_startup.py checks that on the core's cached libraries."""
    import struct

    if len(obj) < 64 or obj[:6] != b"\x7fELF\x02\x01":
        return None
    shoff = int.from_bytes(obj[0x28:0x30], "little")
    shentsize = int.from_bytes(obj[0x3A:0x3C], "little")
    shnum = int.from_bytes(obj[0x3C:0x3E], "little")
    if shnum == 0 or shentsize < 64 or shoff + shnum * shentsize > len(obj):
        return None
    # (sh_name, sh_type, sh_flags, sh_addr, sh_offset, sh_size, sh_link, ...)
    headers = [struct.unpack_from("<IIQQQQII", obj, shoff + k * shentsize) for k in range(shnum)]
    names: set[str] = set()
    found = False
    for _, sh_type, _, _, offset, size, link, _ in headers:
        if sh_type != 2 or link >= shnum:  # SHT_SYMTAB
            continue
        found = True
        strings = headers[link][4]
        for st_name, st_info, _, st_shndx, _, _ in struct.iter_unpack(
            "<IBBHQQ", obj[offset : offset + size - size % 24]
        ):
            # defined (not SHN_UNDEF), named, of type NOTYPE, OBJECT, FUNC, COMMON or TLS
            if st_shndx == 0 or st_name == 0 or (st_info & 0xF) not in (0, 1, 2, 5, 6):
                continue
            start = strings + st_name
            names.add(obj[start : obj.index(b"\0", start)].decode("utf-8", "replace"))
    return names if found else None


class _OnFirstUse:
    """A stand-in that makes the object it stands for (:meth:`_make`) when one of its
    attributes is first asked for, and forwards to it from then on."""

    __slots__ = ("_real",)

    def __init__(self):
        self._real = None

    def _make(self):
        raise NotImplementedError

    def __getattr__(self, name):
        if self._real is None:
            self._real = self._make()
        return getattr(self._real, name)


class _NRTLibrary(_OnFirstUse):
    """The NRT's own compiled functions (numba/core/runtime/nrtdynmod.py: ``NRT_incref``,
    ``NRT_decref``, the atomics), compiled when something first asks for them.

    numba compiles them with LLVM in every process that initialises the NRT: ~30 ms of a
    warm ``cbca run`` (benchmarks/README.md, start-up). Only a compile needs them (each
    compiled library links a copy in, numba's ``post_lowering``) and, rarely, a library
    with an unresolved symbol (numba's RuntimeLinker); code loaded from the cache carries
    its own copy. So the light load hands this stand-in to numba as ``rtsys.library``; any
    use of it compiles the real library, as numba's initialisation would have, and
    forwards to it."""

    __slots__ = ("_context",)

    def __init__(self, target_context):
        super().__init__()
        self._context = target_context

    def _make(self):
        from numba.core.compiler_lock import global_compiler_lock
        from numba.core.runtime import nrtdynmod

        with global_compiler_lock:
            if self._real is None:
                return nrtdynmod.compile_nrt_functions(self._context)
            return self._real


def _light_nrt(target_context) -> None:
    """numba's ``rtsys.initialize(ctx)`` (numba/core/runtime/nrt.py) but for the compile of
    the NRT's functions, which :class:`_NRTLibrary` defers: the C helpers' symbols
    registered, statistics switched on if configured. tests/test_startup.py fails when
    numba's initialisation does anything else."""
    from llvmlite import binding as ll
    from numba.core import config
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.runtime import _nrt_python as _nrt
    from numba.core.runtime import nrt

    rt = nrt.rtsys
    with global_compiler_lock:
        if rt._init:
            return
        if config.NRT_STATS:
            _nrt.memsys_enable_stats()
        for py_name, address in _nrt.c_helpers.items():
            ll.add_symbol(py_name if py_name.startswith("_") else "NRT_" + py_name, address)
        rt._library = _NRTLibrary(target_context)
        rt._init = True


def light_load(fn):
    """Mark a Python function, before it is jitted, to load from the cache the light way
    (cbca.behaviours.entry marks the entries it makes for behaviour kernels)."""
    fn._cbca_light = True
    return fn


_light_loads()


#: What a compiled function carries besides its body, and why most of the core's carry
#: nothing: numba gives every function a CPython wrapper (unboxing its arguments from Python
#: objects) and a C wrapper (for taking its address), and compiles and optimises both even
#: when only other compiled code calls it. For the core's ~70 functions that is about 2.5 s
#: of a cold first run (benchmarks/README.md, start-up). Only the functions Python calls keep
#: the CPython wrapper (``python=True``: the driver's steps); only laws and behaviour
#: entries, which the core calls by address (FunctionRef), keep the C wrapper.
_NO_C_WRAPPER = {"no_cfunc_wrapper": True}


class LazyCache(_OnFirstUse):
    """numba's ``FunctionCache`` of a function, made when the dispatcher first uses it.

    Making one finds the function's cache folder and checks it is writable by creating a
    file in it: ~0.2 ms, for each of the core's ~80 functions on import, of which a warm
    run uses none: their code is inside the cached callers that Python calls
    (benchmarks/README.md, start-up). The dispatcher uses its cache only
    through attributes (``load_overload``, ``save_overload``, ``flush``, ``cache_path``),
    which this forwards. A function that numba cannot cache fails on its first compile
    instead of on import."""

    __slots__ = ("_py_func",)

    def __init__(self, py_func):
        super().__init__()
        self._py_func = py_func

    def _make(self):
        from numba.core.caching import FunctionCache

        return FunctionCache(self._py_func)


class CompiledOnly(Dispatcher):
    """A dispatcher without a CPython wrapper: callable from compiled code only.

    numba would call the missing wrapper's null address (a crash); this says so instead.
    """

    def __call__(self, *args, **kwargs):
        py = self.py_func
        raise TypeError(
            f"{py.__module__}.{py.__qualname__} is compiled for cbca's compiled code only "
            "(it has no Python entry): call it from a numba function, through "
            "cbca.core._jit.python_entry(fn), or run with NUMBA_DISABLE_JIT=1"
        )


def compiled_only(fn, signature=None, **options):
    """``numba.njit(signature, **options)(fn)`` as a :class:`CompiledOnly` (the plain
    function when the JIT is disabled): what numba.njit does, with this dispatcher class."""
    if numba.config.DISABLE_JIT:
        return fn
    opts = dict(options)
    cache = opts.pop("cache", False)
    opts.update(nopython=True, no_cpython_wrapper=True)
    opts.setdefault("boundscheck", None)
    disp = CompiledOnly(py_func=fn, locals={}, targetoptions=opts)
    if cache:
        disp._cache = LazyCache(fn)  # what disp.enable_caching() does, on first use
    if signature is not None:
        from numba.core import typeinfer

        with typeinfer.register_dispatcher(disp):
            disp.compile(signature)
        disp.disable_compile()
    return disp


def python_entry(fn):
    """A Python entry for a compiled-only function of the core (for tests and notebooks): a
    compiled shim that calls it, compiled on its first call and not cached. The function
    itself when the JIT is disabled."""
    if numba.config.DISABLE_JIT:
        return fn
    import inspect

    # the shim spells out the arguments: numba inlines no call with *args
    args = ", ".join(inspect.signature(fn.py_func).parameters)
    scope = {"fn": fn}
    exec(f"def {fn.__name__}({args}):\n    return fn({args})\n", scope)  # noqa: S102
    return numba.njit(**{**OPTIONS, "cache": False})(scope[fn.__name__])


def renamed(fn, name):
    """A copy of the Python function ``fn`` under another name: numba files a compiled
    function's cache, and a CompiledOnly its errors, under the function's own name."""
    twin = pytypes.FunctionType(
        fn.__code__.replace(co_name=name), fn.__globals__, name, fn.__defaults__, fn.__closure__
    )
    twin.__qualname__ = name
    twin.__module__ = fn.__module__
    twin.__doc__ = fn.__doc__
    return twin


def jit(fn=None, *, python=False, **overrides):
    """``numba.njit`` with the core's options (lazy compilation).

    ``python=False`` (the default): only compiled code calls it (see ``_NO_C_WRAPPER``; tests
    reach such a function through :func:`python_entry`); ``python=True``: Python calls it
    too (the steps of cbca.core.simulate's driver).
    """
    opts = {**OPTIONS, **_NO_C_WRAPPER, **overrides}

    def make(f):
        return numba.njit(**opts)(f) if python else compiled_only(f, **opts)

    return make if fn is None else make(fn)


def jit_sig(signature, **overrides):
    """``numba.njit`` with an explicit signature: compiled (or loaded) eagerly, for Python
    to call (cbca.core.batch's entry)."""
    opts = {**OPTIONS, **_NO_C_WRAPPER, **overrides}
    return numba.njit(signature, **opts)


f8 = types.float64
i8 = types.int64
b1 = types.boolean
f8_1d = types.float64[::1]
f8_2d = types.float64[:, ::1]
f8_3d = types.float64[:, :, ::1]
i8_1d = types.int64[::1]

#: Behaviour kernel, as authors write it: ``kernel(t, i, X, V, desired, params, out)``.
#: ``X``, ``V`` (N, n) are every agent's positions and velocities at the stage state,
#: ``desired`` (3n,) is agent i's desired position, velocity and acceleration at t,
#: ``params`` is agent i's packed float64 parameter row, and the kernel writes agent i's
#: state derivative into ``out`` (2n,): velocity then acceleration.
BEHAVIOUR_SIG = types.void(f8, i8, f8_2d, f8_2d, f8_1d, f8_1d, f8_1d)
#: (The core does not call it through this type but through its ENTRY_SIG entry, below.)
BEHAVIOUR_T = types.FunctionType(BEHAVIOUR_SIG)

#: Sampling law: ``law(d, observed, params) -> T_k``; ``d`` is min(||x - y||, R) at the
#: sample (R when the other agent was not observed), ``params`` the observer's law row.
#: A returned T_k <= 0 means "sample at every integration step" (continuous observation).
LAW_SIG = f8(f8, b1, f8_1d)
LAW_T = types.FunctionType(LAW_SIG)

#: How many distinct behaviour kernels and sampling laws one run can use (slots of a tuple
#: of first-class functions, filled in order of first use; unused slots hold a no-op). Not
#: the number of laws or kernels there are: cbca.core.sampling.LAWS may grow freely.
N_BEHAVIOUR_SLOTS = 8
N_LAW_SLOTS = 8

#: How the core calls a behaviour: ``entry(t, i, N, n, n_params, xv, io) -> status`` with
#: raw pointers (cbca.behaviours.entry makes one per kernel): ``xv`` holds the stage
#: positions (N, n) then velocities (N, n); ``io`` the kernel's ``desired`` (3n), ``out``
#: (2n) and ``params`` (n_params), in that order. The status is 0, or 1 when the kernel
#: raised. With NUMBA_DISABLE_JIT=1 ``xv`` and ``io`` are the arrays themselves.
ENTRY_SIG = i8(f8, i8, i8, i8, i8, types.CPointer(f8), types.CPointer(f8))
ENTRY_T = types.FunctionType(ENTRY_SIG)

#: True when numba compiles nothing (NUMBA_DISABLE_JIT=1): the core runs as Python.
DISABLE_JIT = bool(numba.config.DISABLE_JIT)

if DISABLE_JIT:

    def address(a):
        """The array itself: without the JIT, entries take arrays (see ENTRY_SIG)."""
        return a

else:

    @numba.njit(**{**OPTIONS, "inline": "always"})
    def address(a):
        """The data pointer of a C-contiguous array, as a behaviour entry takes it."""
        return a.ctypes


@intrinsic
def ptr_at(typingctx, ptr, k):
    """``ptr + k`` for a numba CPointer (a view into a block without slicing it)."""
    if not isinstance(ptr, types.CPointer) or not isinstance(k, types.Integer):
        return None

    def codegen(context, builder, sig, args):
        return builder.gep(args[0], [args[1]])

    return ptr(ptr, k), codegen


if DISABLE_JIT:

    def likely(cond):
        """``cond`` itself (without the JIT there is no branch to hint)."""
        return cond

else:

    @intrinsic
    def likely(typingctx, cond):
        """``cond``, marked as usually true (``llvm.expect``) for the compiler: a branch on it
        then stays a branch. Without the hint LLVM may turn ``a if cond else b / c`` into a
        select that always divides, which puts the division on the chain of dependent
        operations even when it is not needed (see tracking.saturation_gain)."""
        if not isinstance(cond, types.Boolean):
            return None

        def codegen(context, builder, sig, args):
            i1 = context.get_value_type(types.boolean)
            # (the LLVM function type i1(i1, i1), made without importing llvmlite itself)
            fnty = type(builder.function.function_type)(i1, [i1, i1])
            fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.expect.i1")
            return builder.call(fn, [args[0], context.get_constant(types.boolean, True)])

        return types.boolean(cond), codegen


class FunctionRef(numba.types.WrapperAddressProtocol):
    """A jitted function handed to the core as a first-class function, resolved once.

    Passing the dispatcher itself makes numba type it (``inspect.signature``) and look up
    its address again on every call of the core: ~0.5 ms per run for the core's twelve
    slots, more than a whole short run. A FunctionRef keeps the dispatcher alive, knows its
    signature and its C wrapper's address, and pickles as the dispatcher (an address is
    only good in its own process).
    """

    def __init__(self, dispatcher, signature):
        from numba.experimental.function_type import _get_wrapper_address

        self.dispatcher = dispatcher
        self._sig = signature
        self._type = types.FunctionType(signature)
        self._addr = _get_wrapper_address(dispatcher, signature)

    def __wrapper_address__(self):
        return self._addr

    def signature(self):
        return self._sig

    def __reduce__(self):
        return (FunctionRef, (self.dispatcher, self._sig))

    def __repr__(self):
        return f"FunctionRef({getattr(self.dispatcher, '__name__', self.dispatcher)!r})"


class FunctionSlots(tuple):
    """The core's tuple of FunctionRefs (one signature), typed once instead of per call."""

    def __new__(cls, refs):
        self = super().__new__(cls, refs)
        self._type = None if DISABLE_JIT else types.UniTuple(refs[0]._type, len(refs))
        return self

    def __reduce__(self):
        return (FunctionSlots, (tuple(self),))


@typeof_impl.register(FunctionRef)
def _typeof_function_ref(val, c):
    return val._type


@typeof_impl.register(FunctionSlots)
def _typeof_function_slots(val, c):
    return val._type


_LAW_KERNELS: dict = {}


def law_kernel(fn):
    """The compiled ``LAW_SIG`` kernel of a sampling law of cbca.core.sampling (made once;
    the function itself when the JIT is disabled)."""
    if DISABLE_JIT:
        return fn
    k = _LAW_KERNELS.get(fn)
    if k is None:
        k = _LAW_KERNELS[fn] = numba.njit(LAW_SIG, **{**OPTIONS, "_nrt": False})(fn)
    return k
