"""The numba core against the slow references of tests/naive.py, and its invariants.

Every kernel is compared with a reference written from the chapter's equations on fixed
and random (hypothesis) inputs, in 2D and 3D; every kernel is also called from inside
another ``numba.njit`` function (numba-stats' test_njit); the integrator is compared with
:func:`naive.naive_simulate` on the chapter's two examples (4.6.1, 4.6.2) and on a few
variants that exercise the other observation rules.
"""

from __future__ import annotations

import math

import naive
import numba
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cbca.api import Agent, Circle, FigureEight, Line, SetPoint, Strategy, Waypoints, simulate
from cbca.behaviours import kernels
from cbca.behaviours.builtin import Cooperative, Pursuing, Scripted, Trajectory
from cbca.core import avoidance as avoidance_mod
from cbca.core import geometry, law, layout, sampling, tracking, trajectory
from cbca.core import simulate as core
from cbca.core._jit import law_kernel, python_entry
from cbca.core.layout import columns
from cbca.design import math as dmath

# The core's helpers have no Python entry (cbca.core._jit.jit): the tests call them through
# compiled shims, which the njit adapters below call as they would the helpers.
avoidance_gain = python_entry(avoidance_mod.avoidance_gain)
closest_approach = python_entry(geometry.closest_approach)
avoidance = python_entry(law.avoidance)
perpendicular3 = python_entry(tracking.perpendicular3)
saturation_gain = python_entry(tracking.saturation_gain)
desired3 = python_entry(trajectory.desired3)
desired3_pair = python_entry(trajectory.desired3_pair)
harmonic_rotation = python_entry(trajectory.harmonic_rotation)

# The kernels below are the core's own scalar functions, read through small array adapters
# (the core calls them with scalars, inside its law: cbca.core.law).


@numba.njit
def _ua_of_one_sample(vk, mu, r, h, R, ka, out):
    """ua of (4.7) for one held sample y_k = x - vk, as the core's law sums it
    (cbca.core.law.avoidance); returns ||ua||, or -1.0 at x = y_k (the coincidence)."""
    SP = np.zeros((1, layout.N_SP))
    SP[0, layout.SP_MU] = mu
    SP[0, layout.SP_r] = r
    SP[0, layout.SP_H] = h
    SP[0, layout.SP_R] = R
    SP[0, layout.SP_KAPPA_A] = ka
    trk_y = np.zeros((1, 1, 3))
    n = vk.shape[0]
    x2 = vk[2] if n == 3 else 0.0
    ua0, ua1, ua2, nua, co = avoidance(0, vk[0], vk[1], x2, SP, np.ones(1, np.int64), trk_y)
    out[0] = ua0
    out[1] = ua1
    if n == 3:
        out[2] = ua2
    return -1.0 if co > 0 else nua


def avoidance_control(vk, mu, r, h, R, ka, out):
    return _ua_of_one_sample(vk, mu, r, h, R, ka, out)


@numba.njit
def saturated_g(e, kappa_g, mu_g, out):
    """g(e) of (4.4) into ``out`` as the core's law computes it; returns ||g||."""
    ne2 = 0.0
    for a in range(e.shape[0]):
        ne2 += e[a] * e[a]
    ne = math.sqrt(ne2)
    s = saturation_gain(ne, kappa_g, mu_g)
    for a in range(e.shape[0]):
        out[a] = s * e[a]
    return s * ne


@numba.njit
def perpendicular_unit(v, out):
    """v_perp of (4.24) (cbca.core.tracking.perpendicular3) into ``out``; False if v = 0."""
    n = v.shape[0]
    p0, p1, p2 = perpendicular3(v[0], v[1], v[2] if n == 3 else 0.0)
    out[0] = p0
    out[1] = p1
    if n == 3:
        out[2] = p2
    return not (p0 == 0.0 and p1 == 0.0 and p2 == 0.0)


@numba.njit
def eval_desired(row, t, n, out):
    """x_d, xdot_d, xddot_d (each n) of desired3 into ``out`` (3n,)."""
    q = desired3(row, t)
    for k in range(3):
        for c in range(n):
            out[k * n + c] = q[3 * k + c]


FAST = settings(deadline=None, max_examples=60)
SIMS = settings(deadline=None, max_examples=12)

# ---------------------------------------------------------------------------------------
# the chapter's examples
# ---------------------------------------------------------------------------------------

# 4.6.1: mu = 200 N, kappa = 50 (so eta_x = 4 m/s), R = 10 m, T0 = 0.5 s, rho = 0.8,
# eta_y = 2 m/s, r = 3.75 m, theta = 0.1 rad, kappa_g = 25, mu_g = 60 N.
S461 = Strategy(
    mu=200.0,
    eta_x=4.0,
    R=10.0,
    T0=0.5,
    rho=0.8,
    eta_y=2.0,
    r=3.75,
    theta=0.1,
    kappa_g=25.0,
    mu_g=60.0,
    sampling="chapter",
)


def agents_461():
    """4.6.1: x(0) = [10, 0], y(0) = [-10, 0] from rest; x_d = [A cos wt, A sin wt],
    y_d = [-A cos wt, A sin wt], A = 20 m, w = 0.1 1/s; the obstacle is the speed-saturated
    kinematic tracker of docs/chapter-notes.md at eta_y = 2 m/s."""
    x = Agent("x", (10.0, 0.0), desired=Circle((0.0, 0.0), 20.0, 0.1), strategy=S461)
    y = Agent(
        "y",
        (-10.0, 0.0),
        desired=Circle((0.0, 0.0), 20.0, -0.1, phase=math.pi),
        behaviour=Trajectory(speed=2.0, gain=1.0),
    )
    return [x, y]


def agents_462():
    """4.6.2: mu = mu_y = 100 N, R = 10 m, kappa = 25 (eta_x = 4), kappa_y = 100/3 (eta_y = 3),
    kappa_g = 12.5, kappa_gy = 100/6, mu_g = mu, rho = 0.95, T0 = 0.5 s, r = 3.7 m,
    theta = 0.12 rad, (4.24) with epsilon = 0.8, sigma = 10 N; y samples first at T0/2;
    x(0) = -y(0) = y_d = -x_d = [-20, -20] (docs/chapter-notes.md's reading)."""
    common = dict(R=10.0, T0=0.5, rho=0.95, r=3.7, theta=0.12, sampling="chapter")
    common.update(deadlock=True, epsilon=0.8, sigma=10.0)
    sx = Strategy(mu=100.0, eta_x=4.0, eta_y=3.0, kappa_g=12.5, mu_g=100.0, **common)
    sy = Strategy(
        mu=100.0, eta_x=3.0, eta_y=4.0, kappa_g=100.0 / 6.0, mu_g=100.0, first_sample=0.25, **common
    )
    x = Agent("x", (-20.0, -20.0), desired=SetPoint((20.0, 20.0)), strategy=sx)
    y = Agent(
        "y", (20.0, 20.0), desired=SetPoint((-20.0, -20.0)), strategy=sy, behaviour=Cooperative()
    )
    return [x, y]


# ---------------------------------------------------------------------------------------
# hypothesis strategies
# ---------------------------------------------------------------------------------------


@st.composite
def designs(draw):
    """(mu, r, h, R, kappa_a, Gamma, C) with 0 < r < h < R, from the chapter's formulas."""
    r = draw(st.floats(0.2, 8.0))
    h = r * (1.0 + draw(st.floats(0.01, 2.0)))
    R = h * (1.0 + draw(st.floats(0.01, 2.0)))
    mu = draw(st.floats(0.5, 500.0))
    return (
        mu,
        r,
        h,
        R,
        naive.naive_kappa_a(mu, h, r, R),
        naive.naive_Gamma(mu, h, r, R),
        naive.naive_C(mu, h, r, R),
    )


@st.composite
def unit_vectors(draw, n):
    v = draw(arrays(np.float64, n, elements=st.floats(-1.0, 1.0)))
    assume(np.linalg.norm(v) > 1e-3)
    return v / np.linalg.norm(v)


def vectors(n, bound=50.0):
    return arrays(np.float64, n, elements=st.floats(-bound, bound))


dims = st.sampled_from([2, 3])


def as_c(a):
    return np.ascontiguousarray(a, dtype=np.float64)


# ---------------------------------------------------------------------------------------
# design constants
# ---------------------------------------------------------------------------------------


def test_design_constants_of_461():
    # docs/chapter-notes.md, from the 4.6.1 design: h = 5.225, Gamma ~ 3.5535, C ~ 1152.17, kappa_a ~ 1221.50
    r_bar = naive.naive_r_bar(3.75, 0.1)
    h = naive.naive_h(r_bar, 0.8, 4.0, 2.0)
    assert h == pytest.approx(5.225, abs=1e-12)
    assert naive.naive_Gamma(200.0, h, 3.75, 10.0) == pytest.approx(3.5535, abs=1e-4)
    assert naive.naive_C(200.0, h, 3.75, 10.0) == pytest.approx(1152.17, abs=1e-2)
    assert naive.naive_kappa_a(200.0, h, 3.75, 10.0) == pytest.approx(1221.50, abs=1e-2)
    # the API's constants agree with the references
    assert S461.h == pytest.approx(h, rel=1e-15)
    assert S461.kappa_a == pytest.approx(naive.naive_kappa_a(200.0, h, 3.75, 10.0), rel=1e-14)
    assert S461.kappa == 50.0  # 4.6.1: kappa = 50 kg/s
    assert dmath.C(200.0, h, 3.75, 10.0) == pytest.approx(naive.naive_C(200.0, h, 3.75, 10.0))


# ---------------------------------------------------------------------------------------
# Va (4.6) and ua (4.7)
# ---------------------------------------------------------------------------------------

D461 = (200.0, 3.75, 5.225, 10.0)  # mu, r, h, R of 4.6.1


def _461_constants():
    mu, r, h, R = D461
    return (
        mu,
        r,
        h,
        R,
        naive.naive_kappa_a(mu, h, r, R),
        naive.naive_Gamma(mu, h, r, R),
        naive.naive_C(mu, h, r, R),
    )


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("d", [0.5, 3.0, 5.0, 5.225, 5.5, 8.0, 9.999, 10.0, 11.0])
def test_avoidance_control_fixed(n, d):
    mu, r, h, R, ka, G, C = _461_constants()
    direction = np.array([0.6, -0.8, 0.0][:n]) if n == 2 else np.array([2.0, -1.0, 2.0]) / 3.0
    x = np.array([1.0, 2.0, 3.0][:n])
    yk = x - d * direction
    want, flag = naive.naive_ua(x, yk, mu, r, h, R, ka)
    out = np.empty(n)
    norm = avoidance_control(as_c(x - yk), mu, r, h, R, ka, out)
    assert not flag
    np.testing.assert_allclose(out, want, rtol=1e-13, atol=1e-12)
    assert norm == pytest.approx(np.linalg.norm(want), rel=1e-13, abs=1e-12)
    # avoidance_gain is the scalar s of ua = s (x - y_k)
    s = avoidance_gain(d, mu, r, h, R, ka)
    np.testing.assert_allclose(s * (x - yk), want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3])
def test_avoidance_control_coincidence(n):
    # (4.7) is not defined at x = y_k: the core returns mu e_1 and flags it with -1
    mu, r, h, R, ka, G, C = _461_constants()
    out = np.full(n, np.nan)
    flag = avoidance_control(np.zeros(n), mu, r, h, R, ka, out)
    want, nflag = naive.naive_ua(np.zeros(n), np.zeros(n), mu, r, h, R, ka)
    assert flag == -1.0 and nflag
    np.testing.assert_array_equal(out, want)


@FAST
@given(designs(), dims, st.data())
def test_avoidance_control_random(design, n, data):
    mu, r, h, R, ka, G, C = design
    u = data.draw(unit_vectors(n))
    d = R * data.draw(st.floats(1e-6, 1.5))
    x = data.draw(vectors(n))
    yk = x - d * u
    want, _ = naive.naive_ua(x, yk, mu, r, h, R, ka)
    out = np.empty(n)
    norm = avoidance_control(as_c(x - yk), mu, r, h, R, ka, out)
    np.testing.assert_allclose(out, want, rtol=1e-9, atol=1e-9 * mu)
    # ||ua|| <= mu everywhere (4.7)
    assert norm <= mu * (1 + 1e-12)
    assert np.linalg.norm(out) <= mu * (1 + 1e-12)


@FAST
@given(designs(), dims, st.data())
def test_ua_is_minus_gradient_of_Va(design, n, data):
    # (4.6)-(4.7): ua = -dVa/dx, checked by central differences of the reference Va
    mu, r, h, R, ka, G, C = design
    u = data.draw(unit_vectors(n))
    f = data.draw(st.floats(0.05, 1.4))
    d = R * f
    assume(abs(d - R) > 1e-3 * R and abs(d - h) > 1e-3 * R)
    x = d * u
    out = np.empty(n)
    avoidance_control(as_c(x), mu, r, h, R, ka, out)
    step = 1e-6 * R
    num = naive.naive_ua_numeric(x, np.zeros(n), mu, r, h, R, G, C, step=step)
    np.testing.assert_allclose(out, num, rtol=1e-4, atol=1e-5 * mu)


@FAST
@given(designs())
def test_ua_norm_continuous_at_h_and_R(design):
    # docs/chapter-notes.md: ||ua|| equals mu at h (from both sides) and tends to 0 at R
    mu, r, h, R, ka, G, C = design
    at_h = avoidance_gain(h, mu, r, h, R, ka) * h
    below_h = avoidance_gain(h * (1 - 1e-12), mu, r, h, R, ka) * h * (1 - 1e-12)
    above_h = avoidance_gain(h * (1 + 1e-9), mu, r, h, R, ka) * h * (1 + 1e-9)
    assert at_h == pytest.approx(mu, rel=1e-10)
    assert below_h == pytest.approx(mu, rel=1e-12)
    assert above_h == pytest.approx(mu, rel=1e-6)
    assert above_h <= mu * (1 + 1e-12)
    near_R = R * (1 - 1e-9)
    assert avoidance_gain(near_R, mu, r, h, R, ka) * near_R <= 1e-6 * mu
    assert avoidance_gain(R, mu, r, h, R, ka) == 0.0
    assert avoidance_gain(2 * R, mu, r, h, R, ka) == 0.0


@FAST
@given(designs(), st.lists(st.floats(1e-3, 1 - 1e-3), min_size=2, max_size=30, unique=True))
def test_ua_norm_strictly_decreasing_between_h_and_R(design, fractions):
    mu, r, h, R, ka, G, C = design
    fr = np.sort(np.array(fractions))
    assume(np.all(np.diff(fr) > 1e-4))
    d = h + (R - h) * fr
    norms = np.array([avoidance_gain(float(di), mu, r, h, R, ka) * di for di in d])
    assert np.all(norms > 0.0)
    assert np.all(np.diff(norms) < 0.0)


# ---------------------------------------------------------------------------------------
# g of (4.4) and v_perp of (4.24)
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("scale", [0.0, 0.5, 2.4, 2.4 + 1e-12, 3.0, 100.0])
def test_saturated_g_fixed(n, scale):
    # 4.6.1 gains: kappa_g = 25, mu_g = 60, so the switch is at ||e|| = 2.4 m
    e = scale * (np.array([0.6, 0.8]) if n == 2 else np.array([2.0, 1.0, -2.0]) / 3.0)
    out = np.empty(n)
    norm = saturated_g(as_c(e), 25.0, 60.0, out)
    np.testing.assert_allclose(out, naive.naive_g(e, 25.0, 60.0), rtol=1e-13, atol=1e-13)
    assert norm == pytest.approx(np.linalg.norm(out), rel=1e-13, abs=1e-13)
    assert norm <= 60.0 * (1 + 1e-15)


@FAST
@given(dims, st.data(), st.floats(0.1, 200.0), st.floats(0.1, 300.0))
def test_saturated_g_random(n, data, kappa_g, mu_g):
    e = data.draw(vectors(n, 100.0))
    out = np.empty(n)
    norm = saturated_g(as_c(e), kappa_g, mu_g, out)
    np.testing.assert_allclose(out, naive.naive_g(e, kappa_g, mu_g), rtol=1e-12, atol=1e-12)
    assert np.linalg.norm(out) <= mu_g * (1 + 1e-12)  # ||g|| <= mu_g (4.4)
    assert norm == pytest.approx(np.linalg.norm(out), rel=1e-12, abs=1e-12)
    # continuous at the switch ||e|| = mu_g/kappa_g
    u = data.draw(unit_vectors(n))
    b = mu_g / kappa_g
    lo, hi = np.empty(n), np.empty(n)
    saturated_g(as_c(u * b * (1 - 1e-12)), kappa_g, mu_g, lo)
    saturated_g(as_c(u * b * (1 + 1e-12)), kappa_g, mu_g, hi)
    np.testing.assert_allclose(lo, hi, rtol=1e-9, atol=1e-9 * mu_g)


@pytest.mark.parametrize(
    "a",
    [[3.0, 4.0], [0.0, 2.0], [-2.0, 0.0], [1e-300, -1.0], [3.0, 4.0, 0.0], [1.0, -2.0, 5.0]]
    + [[0.0, 0.0, 2.0], [0.0, 0.0, -3.0], [1e-12, 0.0, 1.0]],
)
def test_perpendicular_unit_fixed(a):
    a = np.array(a)
    out = np.empty(a.shape[0])
    assert perpendicular_unit(as_c(a), out)
    np.testing.assert_allclose(out, naive.naive_vperp(a), rtol=1e-14, atol=1e-14)


def test_perpendicular_unit_conventions():
    out2, out3 = np.empty(2), np.empty(3)
    # 2D: the +90 degree rotation [-a2, a1]/||a|| (4.24 with i = 1)
    perpendicular_unit(as_c([3.0, 4.0]), out2)
    np.testing.assert_allclose(out2, [-0.8, 0.6])
    # 3D: e_z x a normalised; e_x x a for a vertical a
    perpendicular_unit(as_c([3.0, 4.0, 7.0]), out3)
    np.testing.assert_allclose(out3, [-0.8, 0.6, 0.0])
    perpendicular_unit(as_c([0.0, 0.0, 2.0]), out3)
    np.testing.assert_allclose(out3, [0.0, -1.0, 0.0])
    # a = 0: no direction, zeros and False
    for out in (out2, out3):
        assert not perpendicular_unit(np.zeros(out.shape[0]), out)
        np.testing.assert_array_equal(out, 0.0)


@FAST
@given(dims, st.data())
def test_perpendicular_unit_random(n, data):
    a = data.draw(vectors(n, 1e3))
    assume(np.linalg.norm(a) > 1e-6)
    out = np.empty(n)
    assert perpendicular_unit(as_c(a), out)
    np.testing.assert_allclose(out, naive.naive_vperp(a), rtol=1e-12, atol=1e-12)
    assert abs(np.linalg.norm(out) - 1.0) <= 1e-14  # unit length
    assert abs(np.dot(out, a)) <= 1e-13 * np.linalg.norm(a)  # perpendicular
    if n == 2:
        # always the left side: a x v_perp = +||a||
        assert a[0] * out[1] - a[1] * out[0] > 0.0


@FAST
@given(st.floats(-10.0, 10.0).filter(lambda c: abs(c) > 1e-3), st.sampled_from([0, 1]))
def test_perpendicular_unit_2d_side_does_not_flip(c, which):
    # sweep one component of a through zero (also -0.0 and subnormals): v_perp moves
    # continuously and stays on the same side (docs/chapter-notes.md, (4.24))
    s = np.concatenate([np.linspace(-1e-3, 1e-3, 201), [0.0, -0.0, 5e-324, -5e-324]])
    s = np.sort(s)
    prev = None
    for si in s:
        a = np.array([si, c]) if which == 0 else np.array([c, si])
        out = np.empty(2)
        perpendicular_unit(as_c(a), out)
        assert a[0] * out[1] - a[1] * out[0] > 0.0
        if prev is not None:
            assert np.linalg.norm(out - prev) <= 2e-5 / abs(c) + 1e-15
        prev = out.copy()


@FAST
@given(unit_vectors(3), st.integers(0, 1))
def test_perpendicular_unit_3d_continuous_off_vertical(u, k):
    # in 3D, away from the vertical, v_perp is the horizontal left turn e_z x a/||.|| and
    # moves continuously while a horizontal component of a sweeps through zero
    other = u[1 - k]
    assume(abs(other) > 0.1)
    prev = None
    for si in np.concatenate([np.linspace(-1e-4, 1e-4, 41), [0.0, -0.0]]):
        a = u.copy()
        a[k] = si
        out = np.empty(3)
        perpendicular_unit(as_c(a), out)
        assert out[2] == 0.0
        assert np.cross(a, out)[2] > 0.0  # left of a, seen from above
        np.testing.assert_allclose(out, naive.naive_vperp(a), atol=1e-15)
        if prev is not None and si != 0.0:
            assert np.linalg.norm(out - prev) <= 1e-4 / abs(other)
        prev = out.copy()


# ---------------------------------------------------------------------------------------
# desired trajectories
# ---------------------------------------------------------------------------------------


def _eval(row, t, n):
    out = np.empty(3 * n)
    eval_desired(as_c(row), float(t), n, out)
    return out[:n], out[n : 2 * n], out[2 * n :]


TRAJECTORIES = [
    SetPoint((20.0, 20.0, 1.0)),
    Line((1.0, -2.0, 0.5), (0.5, 0.25, -0.1)),
    Circle((0.0, 0.0, 0.0), 20.0, 0.1),
    Circle((1.0, 2.0, 3.0), 20.0, -0.1, phase=math.pi, e1=(1.0, 0.0, 0.0), e2=(0.0, 0.6, 0.8)),
    FigureEight((0.0, 1.0, 0.0), 15.0, 0.2),
    Waypoints(((0.0, 0.0, 0.0), (10.0, 0.0, 1.0), (10.0, 10.0, 2.0), (0.0, 5.0, 0.0)), 2.0, 1.0),
    Waypoints(((3.0, 3.0, 3.0),), 1.0),
]


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda t: type(t).__name__)
def test_eval_desired_fixed(traj, n):
    row = traj.row(n)
    ref = naive.naive_desired(row, n)
    for t in [-1.0, 0.0, 0.3, 1.0, 3.7, 5.0, 10.0, 12.5, 20.0, 31.4, 100.0]:
        got = _eval(row, t, n)
        want = ref(t)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-11)


def test_circles_of_461():
    # 4.6.1: x_d = [A cos wt, A sin wt], y_d = [-A cos wt, A sin wt], A = 20 m, w = 0.1 1/s
    A, w = 20.0, 0.1
    rx = Circle((0.0, 0.0), A, w).row(2)
    ry = Circle((0.0, 0.0), A, -w, phase=math.pi).row(2)
    for t in np.linspace(0.0, 130.0, 27):
        xd, vd, ad = _eval(rx, t, 2)
        yd, _, _ = _eval(ry, t, 2)
        c, s = math.cos(w * t), math.sin(w * t)
        np.testing.assert_allclose(xd, [A * c, A * s], atol=1e-12)
        np.testing.assert_allclose(vd, [-A * w * s, A * w * c], atol=1e-12)
        np.testing.assert_allclose(ad, [-A * w * w * c, -A * w * w * s], atol=1e-12)
        np.testing.assert_allclose(yd, [-A * c, A * s], atol=1e-12)
        # docs/chapter-notes.md, check of (4.5) in 4.6.1: ||xdd_d + kappa xd_d|| ~ 100.0002 <= 140
        assert np.linalg.norm(ad + 50.0 * vd) == pytest.approx(100.0002, abs=1e-4)


@st.composite
def harmonic_rows(draw):
    K = draw(st.integers(0, 3))
    c = draw(vectors(3, 30.0))
    v0 = draw(vectors(3, 2.0))
    terms = []
    for _ in range(K):
        w = draw(st.floats(-2.0, 2.0))
        terms.append((w, draw(vectors(3, 20.0)), draw(vectors(3, 20.0))))
    row = np.zeros(8 + 7 * K)
    row[1] = K
    row[2:5], row[5:8] = c, v0
    for k, (w, a, b) in enumerate(terms):
        row[8 + 7 * k] = w
        row[9 + 7 * k : 12 + 7 * k] = a
        row[12 + 7 * k : 15 + 7 * k] = b
    return row


@st.composite
def spline_rows(draw):
    M = draw(st.integers(2, 5))
    t0 = draw(st.floats(-2.0, 5.0))
    gaps = draw(st.lists(st.floats(0.5, 5.0), min_size=M - 1, max_size=M - 1))
    ts = t0 + np.concatenate([[0.0], np.cumsum(gaps)])
    row = np.zeros(2 + 7 * M)
    row[0], row[1] = 1, M
    for j in range(M):
        b = 2 + 7 * j
        row[b] = ts[j]
        row[b + 1 : b + 4] = draw(vectors(3, 20.0))
        row[b + 4 : b + 7] = draw(vectors(3, 5.0))
    return row


def _fd_check(row, t, n, step=1e-5):
    x0, v0, a0 = _eval(row, t, n)
    xp, vp, _ = _eval(row, t + step, n)
    xm, vm, _ = _eval(row, t - step, n)
    scale = 1.0 + np.max(np.abs(np.concatenate([x0, v0, a0])))
    np.testing.assert_allclose((xp - xm) / (2 * step), v0, atol=1e-6 * scale)
    np.testing.assert_allclose((vp - vm) / (2 * step), a0, atol=1e-6 * scale)


@FAST
@given(harmonic_rows(), dims, st.floats(0.0, 200.0))
def test_harmonic_rows_random(row, n, t):
    want = naive.naive_desired(row, n)(t)
    for g, w in zip(_eval(row, t, n), want, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-11, atol=1e-10)
    _fd_check(row, t, n)


@FAST
@given(spline_rows(), dims, st.floats(-5.0, 30.0))
def test_spline_rows_random(row, n, t):
    want = naive.naive_desired(row, n)(t)
    for g, w in zip(_eval(row, t, n), want, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-10, atol=1e-9)
    knots = row[2::7][: int(row[1])]
    assume(np.min(np.abs(knots - t)) > 1e-3)  # xdd_d jumps at the knots
    _fd_check(row, t, n)


def _pair_path(row, dt, n_steps, exact_every):
    """desired3_pair over n_steps steps of dt, as the core calls it, and desired3 itself."""
    K = int(row[1]) if row[0] == 0 else 0
    rot = np.zeros(4 * max(K, 1))
    trig = np.zeros(2 * max(K, 1))
    harmonic_rotation(as_c(row), dt, rot)
    out = np.zeros(20)
    worst = 0.0
    for s in range(n_steps):
        t_mid, t_end = s * dt + 0.5 * dt, (s + 1) * dt
        desired3_pair(as_c(row), t_mid, t_end, rot, trig, s % exact_every == 0, out)
        for got, t in ((out[0:9], t_mid), (out[10:19], t_end)):
            want = np.array(desired3(as_c(row), t))
            worst = max(worst, np.max(np.abs(got - want)) / (1.0 + np.max(np.abs(want))))
    return worst


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda t: type(t).__name__)
def test_desired_pair_matches_desired3(traj):
    # the core's midpoint-and-end evaluation (turned sines) against the direct one, over
    # 5000 steps with the core's re-anchoring interval: within 1e-13 (relative)
    assert _pair_path(traj.row(3), 1e-3, 5000, core.TRIG_EXACT_EVERY) <= 1e-13


@FAST
@given(harmonic_rows(), st.sampled_from([1e-3, 1e-2, 0.05]))
def test_desired_pair_random_rows(row, dt):
    assert _pair_path(row, dt, 300, core.TRIG_EXACT_EVERY) <= 1e-13


def test_desired_pair_without_reanchoring_drifts_only_slowly():
    # the turns alone (never re-anchored) stay within 1e-11 over 20,000 steps: the
    # re-anchoring every 64 steps is a margin, not what keeps the path right
    row = Circle((0.0, 0.0), 20.0, 0.1).row(2)
    assert _pair_path(row, 1e-3, 20_000, 10**9) <= 1e-11


@pytest.mark.parametrize("n", [2, 3])
def test_spline_position_and_velocity_continuous_at_knots(n):
    row = TRAJECTORIES[5].row(n)
    for tk in row[2::7][1 : int(row[1]) - 1]:
        lo = _eval(row, tk - 1e-10, n)
        hi = _eval(row, tk + 1e-10, n)
        np.testing.assert_allclose(lo[0], hi[0], atol=1e-8)
        np.testing.assert_allclose(lo[1], hi[1], atol=1e-8)


# ---------------------------------------------------------------------------------------
# sampling laws (4.9)
# ---------------------------------------------------------------------------------------


def law_row(T0, rho, eta_x, eta_y, r_bar, R, period=0.0, dt=1e-3):
    p = np.zeros(sampling.N_LP)
    p[sampling.LP_T0] = T0
    p[sampling.LP_RHO] = rho
    p[sampling.LP_ETA_SUM] = eta_x + eta_y
    p[sampling.LP_R_BAR] = r_bar
    p[sampling.LP_R] = R
    p[sampling.LP_PERIOD] = period
    p[sampling.LP_DT] = dt
    return p


def test_chapter_law_fixed():
    # 4.6.1: T0 = 0.5 s, rho = 0.8, eta_x + eta_y = 6 m/s, R = 10 m: T_max = 1.3333 s
    p = law_row(0.5, 0.8, 4.0, 2.0, 4.125, 10.0)
    assert sampling.chapter_law(10.0, True, p) == pytest.approx(4.0 / 3.0, rel=1e-15)
    assert sampling.chapter_law(10.0, False, p) == pytest.approx(4.0 / 3.0, rel=1e-15)
    assert sampling.chapter_law(3.0, True, p) == 0.5  # rho d/(eta_x+eta_y) = 0.4 < T0
    assert sampling.chapter_law(6.0, True, p) == pytest.approx(0.8)
    # 4.6.2: rho = 0.95, eta_x + eta_y = 7 m/s: T_max = 1.3571 s (docs/chapter-notes.md)
    p2 = law_row(0.5, 0.95, 4.0, 3.0, 4.144, 10.0)
    assert sampling.chapter_law(10.0, True, p2) == pytest.approx(1.3571, abs=1e-4)
    for d in np.linspace(0.0, 10.0, 41):
        want = naive.naive_chapter_T(d, 10.0, 0.5, 0.95, 4.0, 3.0)
        assert sampling.chapter_law(d, True, p2) == pytest.approx(want, rel=1e-15)
        want = naive.naive_corrected_T(d, 10.0, 0.5, 0.95, 4.0, 3.0, 4.144)
        assert sampling.corrected_law(d, True, p2) == pytest.approx(want, rel=1e-15)
    assert sampling.fixed_law(3.0, True, law_row(0.5, 0.8, 4.0, 2.0, 4.1, 10.0, 0.7)) == 0.7
    assert sampling.continuous_law(3.0, True, p) == 0.0


@FAST
@given(
    st.floats(0.01, 2.0),  # T0
    st.floats(0.01, 0.99),  # rho
    st.floats(0.1, 10.0),  # eta_x
    st.floats(0.0, 10.0),  # eta_y
    st.floats(0.1, 20.0),  # r_bar
    st.floats(1.0, 3.0),  # R / r_bar
    st.floats(0.0, 1.0),  # d / R (d is at most R at a sample)
)
def test_sampling_law_bounds(T0, rho, eta_x, eta_y, r_bar, Rf, df):
    R = Rf * r_bar
    d = df * R
    p = law_row(T0, rho, eta_x, eta_y, r_bar, R)
    Tc = sampling.chapter_law(d, True, p)
    Tk = sampling.corrected_law(d, True, p)
    assert Tc == pytest.approx(naive.naive_chapter_T(d, R, T0, rho, eta_x, eta_y), rel=1e-14)
    assert Tk == pytest.approx(
        naive.naive_corrected_T(d, R, T0, rho, eta_x, eta_y, r_bar), rel=1e-14
    )
    T_max = rho * R / (eta_x + eta_y)
    # (4.9): T0 <= T_k <= rho R/(eta_x+eta_y) (when T0 itself is below that bound)
    assert T0 <= Tc <= max(T0, T_max) * (1 + 1e-15)
    # the corrected law never samples less often than the chapter's
    assert T0 <= Tk <= Tc
    # and both grow with the distance
    d2 = min(R, d + 0.1 * R)
    assert sampling.chapter_law(d2, True, p) >= Tc
    assert sampling.corrected_law(d2, True, p) >= Tk


# ---------------------------------------------------------------------------------------
# closest approach within a step
# ---------------------------------------------------------------------------------------


def test_closest_approach_fixed():
    # a straight pass at constant relative velocity (2, 0) over H = 1: closest 0.5 at s = 0.5
    v = np.array([2.0, 0.0])
    d, s = closest_approach(as_c([-1.0, 0.5]), v, as_c([1.0, 0.5]), v, 1.0)
    assert d == pytest.approx(0.5, abs=1e-12)
    assert s == pytest.approx(0.5, abs=1e-9)
    # receding: the minimum is the start
    d, s = closest_approach(as_c([1.0, 0.5]), v, as_c([3.0, 0.5]), v, 1.0)
    assert (d, s) == (pytest.approx(math.hypot(1.0, 0.5)), 0.0)
    # 3D head-on through the origin
    v3 = np.array([0.0, 0.0, -4.0])
    d, s = closest_approach(as_c([0.0, 0.1, 1.0]), v3, as_c([0.0, 0.1, -3.0]), v3, 1.0)
    assert d == pytest.approx(0.1, abs=1e-12)
    assert s == pytest.approx(0.25, abs=1e-9)


def _norm(v):
    """||v|| summed in index order (as the kernels do), so that ends compare exactly."""
    return math.sqrt(sum(float(c) * float(c) for c in v))


def _check_ca(p0, q0, p1, q1, H, m=20001):
    """Kernel result (d) and the dense minimum (dense, resolution) of the same path.

    The true minimum lies in [dense - resolution, dense], resolution being the largest
    distance between neighbouring samples of the path.
    """
    d, s = closest_approach(as_c(p0), as_c(q0), as_c(p1), as_c(q1), H)
    assert d <= min(_norm(p0), _norm(p1))
    assert 0.0 <= s <= 1.0
    # the value is attained on the path at s, so it is never below the path's minimum
    at_s = np.linalg.norm(naive.naive_hermite(p0, q0, p1, q1, H, s))
    assert d == pytest.approx(float(at_s), rel=1e-12, abs=1e-12)
    dense, _ = naive.naive_closest_approach(p0, q0, p1, q1, H, m=m)
    P = naive.naive_hermite(p0, q0, p1, q1, H, np.linspace(0.0, 1.0, m))
    resolution = float(np.max(np.linalg.norm(np.diff(P, axis=0), axis=-1)))
    return d, dense, resolution


@FAST
@given(dims, st.data(), st.floats(1e-4, 2.0))
def test_closest_approach_physical_random(n, data, H):
    # relative motion with bounded acceleration over a step, as in the core (speeds up to
    # eta_x + eta_y ~ 10 m/s, accelerations up to 4 mu ~ 800 m/s^2 but |a| H^2 << |p|);
    # the Hermite path is then the exact quadratic path
    p0 = data.draw(vectors(n, 15.0))
    v = data.draw(vectors(n, 10.0))
    a = data.draw(vectors(n, 1.0)) * min(800.0, 0.05 * max(np.linalg.norm(p0), 1e-3) / H**2)
    p1 = p0 + v * H + 0.5 * a * H * H
    q1 = v + a * H
    d, dense, res = _check_ca(p0, v, p1, q1, H)
    assert dense - res - 1e-12 <= d <= dense + 1e-12


def test_closest_approach_narrow_dip_near_an_end():
    # found by hypothesis: a pair that starts 2.2e-10 m apart and at rest, accelerating
    # apart sideways; its minimum (1.59e-10 m at s ~ 2e-3) lies between the first two
    # points of the coarse scan, where Newton alone stalled at s = 0 (2.25e-10 m)
    p0 = np.array([0.0, -2.24744252e-10])
    v = np.zeros(2)
    a = np.array([1.0, 1.0]) * 0.05e-3
    H = 1.0
    d, dense, res = _check_ca(p0, v, p0 + v * H + 0.5 * a * H * H, v + a * H, H)
    assert dense - res - 1e-12 <= d <= dense + 1e-12
    assert d < 1.6e-10


@FAST
@given(dims, st.data(), st.floats(1e-3, 1.0))
def test_closest_approach_arbitrary_random(n, data, H):
    # any end states: never above either end, never below the path (checked in _check_ca)
    p0, q0, p1, q1 = (data.draw(vectors(n, 10.0)) for _ in range(4))
    _check_ca(p0, q0, p1, q1, H)


# ---------------------------------------------------------------------------------------
# behaviour kernels
# ---------------------------------------------------------------------------------------


def _beh(kernel, t, i, X, V, des, params):
    out = np.empty(2 * X.shape[1])
    kernel(float(t), i, as_c(X), as_c(V), as_c(des), as_c(params), out)
    n = X.shape[1]
    return out[:n], out[n:]


@FAST
@given(dims, st.data())
def test_behaviour_kernels_random(n, data):
    X = np.array([data.draw(vectors(n, 30.0)) for _ in range(3)])
    V = np.array([data.draw(vectors(n, 5.0)) for _ in range(3)])
    yd, vd, ad = (data.draw(vectors(n, b)) for b in (30.0, 3.0, 1.0))
    des = np.concatenate([yd, vd, ad])
    gain, speed = data.draw(st.floats(0.0, 5.0)), data.draw(st.floats(0.1, 5.0))
    kappa, kg, mug = (data.draw(st.floats(0.1, 100.0)) for _ in range(3))
    amax, k = data.draw(st.floats(0.1, 50.0)), data.draw(st.floats(0.1, 20.0))

    vel, acc = _beh(kernels.trajectory_kinematic, 0.0, 1, X, V, des, np.array([gain, speed]))
    np.testing.assert_allclose(vel, naive.naive_trajectory_kinematic(X[1], yd, vd, gain, speed))
    np.testing.assert_array_equal(acc, 0.0)
    assert np.linalg.norm(vel) <= speed * (1 + 1e-12)

    vel, acc = _beh(
        kernels.trajectory_double_integrator, 0.0, 1, X, V, des, np.array([kappa, kg, mug])
    )
    np.testing.assert_array_equal(vel, V[1])
    want = naive.naive_trajectory_double_integrator(X[1], V[1], yd, vd, ad, kappa, kg, mug)
    np.testing.assert_allclose(acc, want, rtol=1e-12, atol=1e-10)

    vel, acc = _beh(kernels.pursuing_kinematic, 0.0, 1, X, V, des, np.array([2.0, speed]))
    np.testing.assert_allclose(vel, naive.naive_pursuit(X[1], X[2], speed), atol=1e-14)
    np.testing.assert_array_equal(acc, 0.0)

    vel, acc = _beh(kernels.pursuing_accel, 0.0, 1, X, V, des, np.array([0.0, speed, amax, k]))
    np.testing.assert_array_equal(vel, V[1])
    want = naive.naive_pursuit_accel(X[1], V[1], X[0], speed, amax, k)
    np.testing.assert_allclose(acc, want, rtol=1e-12, atol=1e-12)
    assert np.linalg.norm(acc) <= amax * (1 + 1e-12)

    vel, acc = _beh(kernels.idle, 0.0, 1, X, V, des, np.zeros(1))
    np.testing.assert_array_equal(np.concatenate([vel, acc]), 0.0)


def test_scripted_kernel_fixed():
    wp = [[0.0, 0.0, 0.0], [2.0, 4.0, 0.0], [4.0, 4.0, 2.0]]
    params = np.array([3.0, 0, 0, 0, 0, 2, 4, 0, 0, 4, 4, 2, 0], dtype=float)
    X = np.zeros((2, 2))
    for t in [-1.0, 0.0, 1.0, 2.0, 3.5, 4.0, 9.0]:
        vel, acc = _beh(kernels.scripted, t, 0, X, X, np.zeros(6), params)
        np.testing.assert_allclose(vel, naive.naive_scripted(t, wp, 2))
        np.testing.assert_array_equal(acc, 0.0)


def test_pursuit_at_target_stops():
    X = np.zeros((2, 3))
    vel, _ = _beh(kernels.pursuing_kinematic, 0.0, 1, X, X, np.zeros(9), np.array([0.0, 2.0]))
    np.testing.assert_array_equal(vel, 0.0)


# ---------------------------------------------------------------------------------------
# every kernel from inside another njit function (numba-stats' test_njit)
# ---------------------------------------------------------------------------------------


@numba.njit
def _nj_avoidance(vk, mu, r, h, R, ka, G, C, out):
    d = math.sqrt(vk[0] ** 2 + vk[1] ** 2)
    return avoidance_gain(d, mu, r, h, R, ka), _ua_of_one_sample(vk, mu, r, h, R, ka, out)


@numba.njit
def _nj_tracking(e, kg, mug, g, vp):
    return saturated_g(e, kg, mug, g), perpendicular_unit(e, vp)


@numba.njit
def _nj_desired(row, t, n, out):
    eval_desired(row, t, n, out)
    return out


@numba.njit
def _nj_geometry(p0, q0, p1, q1, H):
    return closest_approach(p0, q0, p1, q1, H)


_chapter_k = law_kernel(sampling.chapter_law)
_corrected_k = law_kernel(sampling.corrected_law)
_fixed_k = law_kernel(sampling.fixed_law)
_continuous_k = law_kernel(sampling.continuous_law)


@numba.njit
def _nj_laws(d, p):
    # the compiled kernels the core runs, called from another njit function
    return (
        _chapter_k(d, True, p),
        _corrected_k(d, True, p),
        _fixed_k(d, True, p),
        _continuous_k(d, True, p),
    )


@numba.njit
def _nj_law_as_value(law, d, p):
    # a law passed in as a first-class function, as the integrator receives it
    return law(d, True, p)


@numba.njit
def _nj_behaviours(t, X, V, des, p_traj, p_di, p_pur, p_acc, p_scr, out):
    res = np.empty((6, out.shape[0]))
    kernels.idle(t, 1, X, V, des, p_traj, out)
    res[0] = out
    kernels.trajectory_kinematic(t, 1, X, V, des, p_traj, out)
    res[1] = out
    kernels.trajectory_double_integrator(t, 1, X, V, des, p_di, out)
    res[2] = out
    kernels.pursuing_kinematic(t, 1, X, V, des, p_pur, out)
    res[3] = out
    kernels.pursuing_accel(t, 1, X, V, des, p_acc, out)
    res[4] = out
    kernels.scripted(t, 1, X, V, des, p_scr, out)
    res[5] = out
    return res


@pytest.mark.parametrize("n", [2, 3])
def test_kernels_callable_from_njit(n):
    mu, r, h, R, ka, G, C = _461_constants()
    vk = as_c([4.0, 3.0, 0.0][:n])
    out = np.empty(n)
    got = _nj_avoidance(vk, mu, r, h, R, ka, G, C, out)
    out2 = np.empty(n)
    assert got == (
        avoidance_gain(5.0, mu, r, h, R, ka),
        avoidance_control(vk, mu, r, h, R, ka, out2),
    )
    np.testing.assert_array_equal(out, out2)

    g, vp = np.empty(n), np.empty(n)
    gn, ok = _nj_tracking(vk, 25.0, 60.0, g, vp)
    np.testing.assert_allclose(g, naive.naive_g(vk, 25.0, 60.0))
    np.testing.assert_allclose(vp, naive.naive_vperp(vk))
    assert ok and gn == pytest.approx(60.0)

    row = as_c(Circle((0.0,) * n, 20.0, 0.1).row(n))
    got = _nj_desired(row, 3.0, n, np.empty(3 * n))
    np.testing.assert_array_equal(got, np.concatenate(_eval(row, 3.0, n)))

    p0, q, p1 = as_c([-1.0, 0.5, 0.0][:n]), as_c([2.0, 0.0, 0.0][:n]), as_c([1.0, 0.5, 0.0][:n])
    assert _nj_geometry(p0, q, p1, q, 1.0) == closest_approach(p0, q, p1, q, 1.0)

    p = law_row(0.5, 0.8, 4.0, 2.0, 4.125, 10.0, 0.7)
    assert _nj_laws(6.0, p) == (
        sampling.chapter_law(6.0, True, p),
        sampling.corrected_law(6.0, True, p),
        0.7,
        0.0,
    )
    for lk in (law_kernel(e.kernel) for e in sampling.LAWS.values()):
        assert _nj_law_as_value(lk, 6.0, p) == lk(6.0, True, p)

    X = as_c(np.arange(2 * n, dtype=float).reshape(2, n))
    V = as_c(np.ones((2, n)))
    des = as_c(np.linspace(-1.0, 1.0, 3 * n))
    params = (
        as_c([1.0, 2.0]),
        as_c([50.0, 25.0, 60.0]),
        as_c([0.0, 2.0]),
        as_c([0.0, 2.0, 10.0, 10.0]),
        as_c([2.0, 0.0, 0, 0, 0, 2.0, 4, 0, 0]),
    )
    res = _nj_behaviours(0.5, X, V, des, *params, np.empty(2 * n))
    ks = (
        kernels.idle,
        kernels.trajectory_kinematic,
        kernels.trajectory_double_integrator,
        kernels.pursuing_kinematic,
        kernels.pursuing_accel,
        kernels.scripted,
    )
    for row_, k, pr in zip(res, ks, (params[0],) + params, strict=True):
        o = np.empty(2 * n)
        k(0.5, 1, X, V, des, pr, o)
        np.testing.assert_array_equal(row_, o)


def _packed(monkeypatch, agents, duration, dt):
    """The packed arguments cbca.api.simulate hands to the core for these agents."""
    seen = {}
    real = core.simulate

    def spy(*args):
        seen["args"] = args
        return real(*args)

    monkeypatch.setattr(core, "simulate", spy)
    simulate(agents, duration, dt)
    monkeypatch.setattr(core, "simulate", real)
    return seen["args"]


def _fresh(args):
    """The same arguments with fresh (zeroed) record buffers, event tables and control."""
    rec, tables, control = args[10:]
    return args[:10] + (
        type(rec)(*(np.zeros_like(a) for a in rec)),
        type(tables)(*(np.zeros_like(a) for a in tables)),
        np.zeros_like(control),
    )


def test_integrator_callable_from_njit(monkeypatch):
    # core.simulate runs as Python, each step loading its own compiled code; its compiled
    # twin (what cbca.core.batch's parallel loop calls) gives the same numbers
    @numba.njit
    def wrapped(behs, laws, ag, X0, V0, pair_r, pair_rbar, dt, n_steps, every, rec, tables, ctl):
        return core.simulate_nested(
            behs, laws, ag, X0, V0, pair_r, pair_rbar, dt, n_steps, every, rec, tables, ctl
        )

    args = _packed(monkeypatch, agents_462(), 10.0, 1e-2)
    a1, a2 = _fresh(args), _fresh(args)
    r1 = core.simulate(*a1)
    r2 = wrapped(*a2)
    for x, y in zip(r1, r2, strict=True):
        np.testing.assert_array_equal(x, y)
    for t1, t2 in zip(a1[10:12], a2[10:12], strict=True):  # records and event tables
        for x, y in zip(t1, t2, strict=True):
            np.testing.assert_array_equal(x, y)


def test_compiled_only_helpers_refuse_python_calls():
    # the core's helpers carry no CPython wrapper (cbca.core._jit.jit); called from Python
    # numba would jump to a null address: they raise instead, naming themselves
    from cbca.core import observe

    with pytest.raises(TypeError, match=r"cbca\.core\.simulate\.simulate_nested is compiled"):
        core.simulate_nested(*([None] * 13))
    with pytest.raises(TypeError, match="NUMBA_DISABLE_JIT=1"):
        observe.position_at(0.0, 0, np.zeros((2, 2)))


# ---------------------------------------------------------------------------------------
# the integrator: reproducibility, Lemma 4.1, and the naive reference
# ---------------------------------------------------------------------------------------

RESULT_ARRAYS = (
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


@pytest.mark.parametrize("make", [agents_461, agents_462], ids=["4.6.1", "4.6.2"])
def test_core_is_bit_for_bit_reproducible(make):
    r1 = simulate(make(), 20.0, 1e-3)
    r2 = simulate(make(), 20.0, 1e-3)
    for name in RESULT_ARRAYS:
        a, b = getattr(r1, name), getattr(r2, name)
        if a.dtype.names:  # a named table: its float64 columns
            a, b = columns(a), columns(b)
        assert a.shape == b.shape, name
        assert np.array_equal(a, b, equal_nan=True), name
        assert a.tobytes() == b.tobytes(), name


#: Lemma 4.1 integration tolerance: ||xdot|| <= eta_x (1 + LEMMA41_RTOL) on the RK4 path.
LEMMA41_RTOL = 1e-9


@SIMS
@given(st.data())
def test_lemma_4_1_velocity_bound(data):
    n = data.draw(dims)
    eta_x = data.draw(st.floats(1.0, 6.0))
    eta_y = data.draw(st.floats(0.5, 4.0))
    mu = data.draw(st.floats(20.0, 300.0))
    mu_g = mu * data.draw(st.floats(0.1, 1.0))
    s = Strategy(
        mu=mu,
        eta_x=eta_x,
        R=10.0,
        T0=0.5,
        rho=0.8,
        eta_y=eta_y,
        r=3.75,
        theta=0.1,
        kappa_g=data.draw(st.floats(1.0, 50.0)),
        mu_g=mu_g,
        sampling=data.draw(st.sampled_from(["chapter", "corrected", "continuous"])),
        beyond_R=data.draw(st.sampled_from(["unobserved", "held"])),
        deadlock=data.draw(st.booleans()),
        epsilon=0.8,
        sigma=10.0,
    )
    v0 = data.draw(unit_vectors(n)) * eta_x * data.draw(st.floats(0.0, 1.0))
    goal = data.draw(vectors(n, 15.0))
    agents = [Agent("x", (0.0,) * n, tuple(v0), desired=SetPoint(tuple(goal)), strategy=s)]
    for k in range(data.draw(st.integers(1, 3))):
        p = data.draw(vectors(n, 12.0))
        assume(np.linalg.norm(p) > 0.5)
        kind = data.draw(st.sampled_from(["pursuer", "crosser", "cooperative"]))
        if kind == "pursuer":
            b = Pursuing(target="x", speed=eta_y)
            agents.append(Agent(f"o{k}", tuple(p), behaviour=b))
        elif kind == "crosser":
            b = Trajectory(speed=eta_y, gain=1.0)
            agents.append(Agent(f"o{k}", tuple(p), desired=SetPoint(tuple(-p)), behaviour=b))
        else:
            so = s.with_(eta_x=eta_y, eta_y=eta_x, deadlock=False)
            agents.append(
                Agent(
                    f"o{k}",
                    tuple(p),
                    desired=SetPoint(tuple(-p)),
                    strategy=so,
                    behaviour=Cooperative(),
                )
            )
    res = simulate(agents, 4.0, 2e-3)
    for i in res.strategy_agents:
        eta = agents[i].strategy.eta_x
        assert res.agent_stats.max_speed[i] <= eta * (1 + LEMMA41_RTOL)
        assert np.max(res.speed(i)) <= eta * (1 + LEMMA41_RTOL)
        assert np.max(res.ua_norm[:, i]) <= agents[i].strategy.mu * (1 + 1e-12)


def _compare(res, nv):
    """Max differences between a core Result and a naive_simulate result; instants to 1e-12 s."""
    np.testing.assert_array_equal(res.times, nv.times)
    dx = float(np.max(np.abs(res.positions - nv.positions)))
    dv = float(np.max(np.abs(res.velocities - nv.velocities)))
    o = res.observations
    o1 = np.stack([o.t, o.observer, o.observed, o.T_k, o.distance, o.seen], axis=1)
    o2 = nv.observations  # the reference's plain columns, in that order
    assert o1.shape == o2.shape
    o1 = o1[np.lexsort((o1[:, 2], o1[:, 1], o1[:, 0]))]
    o2 = o2[np.lexsort((o2[:, 2], o2[:, 1], o2[:, 0]))]
    # Observers, observed agents and "seen" flags agree exactly. The reference follows the
    # core's two-pass scheme but computes (4.3)-(4.9) with its own formulas, so a sampled
    # distance -- and the instant t_k + T_k computed from it -- can differ in the last bits
    # (seen: 9e-16 s, positions 5e-15 m); 1e-12 s is the core's "same instant".
    np.testing.assert_array_equal(o1[:, [1, 2, 5]], o2[:, [1, 2, 5]])
    np.testing.assert_allclose(o1[:, 0], o2[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(o1[:, 3:5], o2[:, 3:5], rtol=1e-12, atol=1e-9)
    f1, f2 = res.far_ticks, nv.far_ticks
    assert len(f1) == len(f2)
    np.testing.assert_array_equal(f1.observer, f2[:, 1])
    np.testing.assert_array_equal(f1.T, f2[:, 2])
    np.testing.assert_allclose(f1.t, f2[:, 0], rtol=0, atol=1e-12)
    g1, g2 = res.gamma_switches, nv.gamma_switches
    assert len(g1) == len(g2)
    np.testing.assert_array_equal(g1.agent, g2[:, 1])
    np.testing.assert_array_equal(g1.gamma, g2[:, 3])
    np.testing.assert_allclose(g1.t, g2[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(g1.h_gamma, g2[:, 2], rtol=1e-9, atol=1e-9)
    return dx, dv


def test_naive_simulate_matches_core_461():
    # 4.6.1, the first 20 s (the first encounter, t ~ 16 s, included)
    agents = agents_461()
    res = simulate(agents, 20.0, 1e-3)
    nv = naive.naive_simulate(agents, 20.0, 1e-3)
    dx, dv = _compare(res, nv)
    assert dx <= 1e-9 and dv <= 1e-8
    assert len(res.observations) > 5  # the encounter is in the window: tracked samples
    assert res.min_distance < 5.0


def test_naive_simulate_matches_core_462():
    # 4.6.2, the first 15 s: both agents observe, (4.24) switches on (and chatters)
    agents = agents_462()
    res = simulate(agents, 15.0, 1e-3)
    nv = naive.naive_simulate(agents, 15.0, 1e-3)
    dx, dv = _compare(res, nv)
    assert dx <= 1e-9 and dv <= 1e-8
    assert len(res.gamma_switches) > 0
    assert {0.0, 1.0} <= set(res.observations.observer)


@pytest.mark.slow
def test_naive_simulate_matches_core_461_two_encounters():
    # 4.6.1 for 60 s: the encounters at t ~ 16 s and t ~ 48 s (4.6.1, Fig. 4.4/4.5)
    agents = agents_461()
    res = simulate(agents, 60.0, 1e-3)
    nv = naive.naive_simulate(agents, 60.0, 1e-3)
    dx, dv = _compare(res, nv)
    assert dx <= 1e-9 and dv <= 1e-8
    seen = res.observations.t[res.observations.seen == 1.0]
    assert seen.min() < 20.0 and seen.max() > 40.0


def _variant_3d_held():
    # three agents in 3D: a crosser that enters and leaves R (ends its tracked schedule),
    # a slow pursuer; the held reading of (4.8) and the corrected law
    s = S461.with_(sampling="corrected", beyond_R="held")
    x = Agent(
        "x",
        (0.0, 0.0, 0.0),
        desired=Waypoints(((0.0, 0.0, 0.0), (6.0, 2.0, 1.0), (8.0, 8.0, 0.0)), 1.0),
        strategy=s,
    )
    c = Agent(
        "c",
        (-14.0, 1.0, 0.5),
        desired=Line((-14.0, 1.0, 0.5), (2.0, 0.0, 0.0)),
        behaviour=Trajectory(speed=2.0, gain=1.0),
    )
    p = Agent("p", (10.0, -12.0, 3.0), behaviour=Pursuing(target="x", speed=1.0))
    return [x, c, p], 22.0, 1e-2


def _variant_2d_continuous():
    # continuous observation, a double-integrator obstacle crossing, and a second avoider
    s = S461.with_(sampling="continuous", deadlock=True, epsilon=0.5, sigma=20.0)
    x = Agent("x", (-12.0, 0.3), desired=Line((-12.0, 0.3), (1.0, 0.0)), strategy=s)
    y = Agent(
        "y",
        (12.0, 0.0),
        desired=Line((12.0, 0.0), (-1.5, 0.0)),
        behaviour=Trajectory(dynamics="double_integrator", kappa=50.0, kappa_g=25.0, mu_g=60.0),
    )
    z = Agent(
        "z",
        (0.0, 12.0),
        desired=SetPoint((0.0, -12.0)),
        strategy=S461.with_(sampling="chapter", first_sample=0.3),
        behaviour=Cooperative(),
    )
    return [x, y, z], 12.0, 1e-2


def _variant_fixed_scripted():
    # the fixed law, a scripted obstacle and a bounded-acceleration pursuer
    s = S461.with_(sampling="fixed", period=0.7, first_sample=0.2)
    x = Agent("x", (0.0, 0.0), desired=FigureEight((0.0, 0.0), 10.0, 0.1), strategy=s)
    w = Agent(
        "w",
        (8.0, 8.0),
        behaviour=Scripted(waypoints=[[0.0, 8.0, 8.0], [5.0, 0.0, 1.0], [9.0, -6.0, 1.0]]),
    )
    p = Agent("p", (-9.0, 3.0), behaviour=Pursuing(target="x", speed=1.5, max_accel=5.0))
    return [x, w, p], 12.0, 1e-2


def _variant_offgrid_observers():
    # three observers whose sample instants fall inside the steps (a period off the dt
    # grid), two of them in the same steps: pass 2 redoes them in index order, each reading
    # the one redone before it from its new path; (4.24) switches inside steps; a pursuer
    s = S461.with_(
        sampling="fixed", period=0.237, first_sample=0.0137, deadlock=True, epsilon=0.5, sigma=20.0
    )
    a = Agent("a", (-12.0, 0.0), desired=SetPoint((12.0, 0.0)), strategy=s)
    b = Agent(
        "b", (6.0, 10.4), desired=SetPoint((-6.0, -10.4)), strategy=s, behaviour=Cooperative()
    )
    c = Agent(
        "c",
        (6.0, -10.4),
        desired=SetPoint((-6.0, 10.4)),
        strategy=s.with_(first_sample=0.0911),
        behaviour=Cooperative(),
    )
    p = Agent("p", (0.0, 14.0), behaviour=Pursuing(target="a", speed=1.5))
    return [a, b, c, p], 10.0, 1e-2


@pytest.mark.parametrize(
    "make",
    [_variant_3d_held, _variant_2d_continuous, _variant_fixed_scripted, _variant_offgrid_observers],
    ids=[
        "3d-held-corrected",
        "2d-continuous-deadlock",
        "2d-fixed-scripted",
        "2d-offgrid-observers",
    ],
)
def test_naive_simulate_matches_core_variants(make):
    agents, duration, dt = make()
    res = simulate(agents, duration, dt)
    nv = naive.naive_simulate(agents, duration, dt)
    dx, dv = _compare(res, nv)
    assert dx <= 1e-9 and dv <= 1e-8
    assert len(res.observations) > 0


@pytest.mark.parametrize(
    "make, pair",
    [(_variant_fixed_scripted, (0, 1)), (_variant_3d_held, (0, 1))],
    ids=["unobserved", "held"],
)
def test_tracked_schedule_ends_out_of_range(make, pair):
    # an agent that leaves the range ends its tracked schedule: the last sample finds it
    # out of range and a far tick happens at that instant (cbca/core/simulate.py); with
    # beyond_R = "held" the range is R + eta_x T(R), and samples beyond R are held
    agents, duration, dt = make()
    res = simulate(agents, duration, dt)
    obs = res.observations
    rows = obs[(obs.observer == pair[0]) & (obs.observed == pair[1])]
    s = agents[pair[0]].strategy
    T_R = res.far_ticks.T[0]
    scan = s.R if s.beyond_R == "unobserved" else s.R + s.eta_x * max(T_R, dt)
    assert np.any(rows.seen == 1.0)
    assert rows.seen[-1] == 0.0 and rows.distance[-1] >= scan
    assert np.any(res.far_ticks.t == rows.t[-1])
    assert np.all(rows.distance[:-1] < scan)
    if s.beyond_R == "held":
        assert np.any((rows.seen[:-1] == 0.0) & (rows.distance[:-1] > s.R))
    # and the same in the reference
    nv = naive.naive_simulate(agents, duration, dt)
    o = nv.observations
    np.testing.assert_array_equal(o[(o[:, 1] == pair[0]) & (o[:, 2] == pair[1])][-1, 0], rows.t[-1])
