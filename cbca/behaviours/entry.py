"""How the core calls a behaviour kernel: a pointer-argument entry made for each kernel.

Authors write kernels of ``BEHAVIOUR_SIG`` (arrays in, arrays out). Called through a
first-class function type, every array argument is a struct passed by value in memory,
and the C wrapper numba puts around the kernel reloads those structs in wider pieces than
they were stored in: ~6 ns per call, a quarter of a two-agent step (benchmarks/README.md).
So the core calls instead an *entry* of ``ENTRY_SIG``, whose arguments all fit in
registers: the entry rebuilds the kernel's arrays from raw pointers (``numba.carray``, no
copy) and calls the kernel directly, which LLVM inlines.

The entry is compiled from one template (:func:`_entry`) but filed, for numba's cache,
under the kernel's own module, name and source file: it is cached exactly when the kernel
is, and recompiled whenever the kernel's file changes (a closure over the kernel would be
recompiled, and its cache grown, on every run).
"""

from __future__ import annotations

import types as _pytypes

import numba
from numba import carray
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher as Dispatcher

from cbca.core._jit import (
    DISABLE_JIT,
    ENTRY_SIG,
    OPTIONS,
    FunctionRef,
    compiled_only,
    light_load,
    ptr_at,
)

#: bumped when the template changes (the index key also holds the template's bytecode)
_VERSION = 2

_entries: dict[int, tuple[object, object]] = {}


def _entry(t, i, N, n, n_params, xv, io):
    # xv: stage positions (N, n) then velocities (N, n); io: desired (3n), out (2n), params
    # A kernel that raises returns 1 (the core ends the run with a behaviour error): the
    # exception never leaves the entry, where numba would print it on every call.
    try:
        _kernel(  # noqa: F821 (bound per kernel in entry_of)
            t,
            i,
            carray(xv, (N, n)),
            carray(ptr_at(xv, N * n), (N, n)),
            carray(io, (3 * n,)),
            carray(ptr_at(io, 5 * n), (n_params,)),
            carray(ptr_at(io, 3 * n), (2 * n,)),
        )
    except Exception:  # noqa: BLE001 (any fault of a plugin's kernel)
        return 1
    return 0


def _python_entry(kernel):
    """Without the JIT (NUMBA_DISABLE_JIT=1) the core hands the arrays themselves."""

    def entry(t, i, N, n, n_params, xv, io):
        try:
            kernel(t, i, xv[0], xv[1], io[: 3 * n], io[5 * n : 5 * n + n_params], io[3 * n : 5 * n])
        except Exception:  # noqa: BLE001 (any fault of a plugin's kernel)
            return 1
        return 0

    return entry


def entry_of(kernel) -> FunctionRef:
    """The core's entry for ``kernel`` (a numba dispatcher of BEHAVIOUR_SIG), made once;
    with NUMBA_DISABLE_JIT=1 a plain Python function calling the plain kernel."""
    hit = _entries.get(id(kernel))
    if hit is not None and hit[0] is kernel:
        return hit[1]
    if DISABLE_JIT:
        if not callable(kernel):
            raise TypeError(
                f"expected a function kernel(t, i, X, V, desired, params, out), got {kernel!r}"
            )
        entry = _python_entry(kernel)
        _entries[id(kernel)] = (kernel, entry)
        return entry
    py = getattr(kernel, "py_func", None)
    if not isinstance(kernel, Dispatcher) or py is None:
        raise TypeError(
            f"expected a numba.njit function of cbca.core.BEHAVIOUR_SIG, got {kernel!r}"
        )
    code = py.__code__
    name = f"{py.__name__}__cbca_entry_v{_VERSION}"
    fn = _pytypes.FunctionType(
        _entry.__code__.replace(
            co_filename=code.co_filename, co_name=name, co_firstlineno=code.co_firstlineno
        ),
        {"_kernel": kernel, "carray": carray, "ptr_at": ptr_at},
        name,
    )
    fn.__qualname__ = f"{py.__qualname__}__cbca_entry_v{_VERSION}"
    fn.__module__ = py.__module__
    light_load(fn)
    cache = OPTIONS["cache"] and not isinstance(getattr(kernel, "_cache", None), NullCache)
    opts = {**OPTIONS, "cache": cache}
    try:
        entry = compiled_only(fn, ENTRY_SIG, **opts)
    except numba.core.errors.TypingError as exc:
        first = str(exc).strip().splitlines()
        raise TypeError(
            "it does not compile as kernel(t, i, X, V, desired, params, out) of "
            f"cbca.core.BEHAVIOUR_SIG ({first[1] if len(first) > 1 else exc})"
        ) from None
    ref = FunctionRef(entry, ENTRY_SIG)
    _entries[id(kernel)] = (kernel, ref)
    return ref
