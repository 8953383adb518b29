"""Sampling laws: when an observer takes its next sample of another agent.

A law is a jitted function of the fixed signature ``LAW_SIG`` (``cbca.core._jit``):
``law(d, observed, params) -> T_k`` where ``d = min(||x(t_k) - y(t_k)||, R)`` (R when the
other agent lay beyond R and so was not observed) and ``params`` is the observer's law row
(columns below). The integrator takes laws as first-class functions, so a new law is one
more function here and no change to the integrator.
"""

from __future__ import annotations

from cbca.core._jit import LAW_SIG, jit, jit_sig

# Columns of a law parameter row.
LP_T0 = 0  # smallest sampling step T0 (s)
LP_RHO = 1  # rho
LP_ETA_SUM = 2  # eta_x + eta_y (m/s)
LP_R_BAR = 3  # r_bar (m)
LP_R = 4  # detection radius R (m)
LP_PERIOD = 5  # fixed period (s), law "fixed"
LP_DT = 6  # integration step (s)
N_LP = 8


@jit_sig(LAW_SIG)
def chapter_law(d, observed, p):
    """(4.9): T_k = max{T0, rho/(eta_x+eta_y) * min{||x(t_k) - y(t_k)||, R}}."""
    return max(p[LP_T0], p[LP_RHO] * d / p[LP_ETA_SUM])


@jit_sig(LAW_SIG)
def corrected_law(d, observed, p):
    """cbca's corrected closed-loop schedule (docs/corrected-sampling.md).

    T_k = max{T0, min{rho d/(eta_x+eta_y), max{rho r_bar/(eta_x+eta_y),
    (d - r_bar)/(eta_x+eta_y)}}}: every sample is either at most rho r_bar/(eta_x+eta_y)
    old when the next one comes, or the pair cannot close from d to r_bar before it does;
    so whenever the pair can be inside W its held sample is fresh enough for Lemma 4.2.
    """
    s = p[LP_ETA_SUM]
    fresh = p[LP_RHO] * p[LP_R_BAR] / s
    reach = (d - p[LP_R_BAR]) / s
    return max(p[LP_T0], min(p[LP_RHO] * d / s, max(fresh, reach)))


@jit_sig(LAW_SIG)
def fixed_law(d, observed, p):
    """A fixed sampling period (open loop)."""
    return p[LP_PERIOD]


@jit_sig(LAW_SIG)
def continuous_law(d, observed, p):
    """Continuous observation, for comparison: a new sample at every integration step."""
    return 0.0


#: name -> (kernel, description); the names a scenario may use.
LAWS = {
    "chapter": (chapter_law, "(4.9), as printed in the chapter"),
    "corrected": (corrected_law, "cbca's corrected closed-loop schedule"),
    "fixed": (fixed_law, "fixed period"),
    "continuous": (continuous_law, "every integration step"),
}


@jit
def _unused(d, observed, p):
    return 0.0
