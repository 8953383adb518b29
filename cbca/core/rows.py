"""The packed row format of desired trajectories (plain constants, no numba).

:mod:`cbca.core.trajectory` evaluates the rows in the core; :mod:`cbca.api.trajectories`
packs them and evaluates them with NumPy. The constants live here so that building and
validating a scenario does not import numba (benchmarks/README.md, start-up).

* harmonic (kind 0): row ``[0, K, c(3), v0(3), (w, a(3), b(3)) * K]``;
* Hermite spline (kind 1): row ``[1, M, (t, p(3), q(3)) * M]``.
"""

KIND_HARMONIC = 0
KIND_SPLINE = 1
HARMONIC_HEAD = 8  # kind, K, c(3), v0(3)
HARMONIC_TERM = 7  # w, a(3), b(3)
SPLINE_HEAD = 2
SPLINE_KNOT = 7  # t, p(3), q(3)
