"""The relaxed, truncated logarithmic barrier on the cable tension slack (docs/model.md section 4.1).

The indirect method keeps every tension within [T_min, T_max] by a term of the running cost,
mu sum_i b(T_i - T_min,i) (+ the T_max term), where T is a function of the state. b is a log
barrier truncated to 0 above a cap sigma (so it leaves tensions far from their bound alone)
and continued below delta by its Taylor polynomial (so it is C2 and finite on infeasible
iterates). The same functions serve CasADi (the generated Hamiltonian) and NumPy (checks,
multiplier estimates).
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def _phi(z, sigma, log, fmin):
    """The truncated barrier: -log(z/sigma) + (z/sigma - 1) - (z/sigma - 1)^2 / 2 for z < sigma,
    0 above (C2 at sigma); its first and second derivatives."""
    w = fmin(z / sigma, 1.0)
    value = -log(w) + (w - 1) - 0.5 * (w - 1) ** 2
    d1 = (-1.0 / w + 1 - (w - 1)) / sigma
    d2 = (1.0 / w**2 - 1) / sigma**2
    return value, d1, d2


def relaxed_log_barrier(s, delta, sigma):
    """The relaxed, truncated logarithmic barrier b(s) of a slack s [N].

    For delta <= s: phi(s) = -log(s/sigma) + (s/sigma - 1) - (s/sigma - 1)^2 / 2 below the
    cap sigma [N] and 0 above it, so that the barrier acts only on tensions near their
    bound (a plain -log s would pull every tension of the path up); phi has the
    singularity of -log s at 0, and value, slope and curvature 0 at sigma. Below delta
    [N] (0 < delta < sigma) it is continued by its second-order Taylor polynomial at
    delta (Hauser and Saccon's relaxed barrier), so it is finite for every s and an
    infeasible iterate has a finite cost Newton can return from. C2 everywhere. Works on
    CasADi SX and on NumPy arrays.
    """
    if isinstance(s, (ca.SX, ca.MX, ca.DM)):
        log, fmax, fmin = ca.log, ca.fmax, ca.fmin
    else:
        s = np.asarray(s, dtype=float)
        log, fmax, fmin = np.log, np.maximum, np.minimum
    v, _, _ = _phi(fmax(s, delta), sigma, log, fmin)
    v0, d1, d2 = _phi(delta + 0 * s, sigma, log, fmin)
    e = s - delta
    return v + (s < delta) * (d1 * e + 0.5 * d2 * e**2)


def barrier_multiplier(s, delta, sigma, mu):
    """-mu b'(s): the multiplier estimate of a tension bound whose slack is s [N] (NumPy)."""
    s = np.asarray(s, dtype=float)
    _, d1, _ = _phi(np.maximum(s, delta), sigma, np.log, np.minimum)
    _, d1d, d2d = _phi(np.full_like(s, delta), sigma, np.log, np.minimum)
    return -mu * np.where(s >= delta, d1, d1d + d2d * (s - delta))


def tension_barrier(T, P):
    """mu sum_i b(T_i - T_min,i) + mu sum_i on_i b(T_max,i - T_i): the barrier term of L."""
    d, cap = P["barrier_relax"], P["barrier_cap"]
    lower = ca.sum1(relaxed_log_barrier(T - P["T_min"], d, cap))
    upper = ca.sum1(P["T_max_on"] * relaxed_log_barrier(P["T_max"] - T, d, cap))
    return P["barrier"] * (lower + upper)


#: The least lever arm [m] the torque barrier's expressions are built with: with the barrier
#: off (lever 0) its terms stay finite, and are multiplied by 0.
_LEVER_FLOOR = 1e-3


def torque_barrier(c, lower, upper, P):
    """mu sum_i [b(c_i - lower_i - s) + b(upper_i - s - c_i)]: the motor line kept by the
    relaxed barrier on the commanded torque c [N m] of the ``hold`` system (docs/model.md §4.1).

    The widths are the tension barrier's times the lever arm l = ``P["torque_barrier"]`` [m]
    (about the pulley radius, so that delta N of tension and l delta N m of torque weigh
    alike): delta_t = l delta, sigma_t = l sigma. The bounds are taken in by s = delta_t, so the
    relaxed part of the barrier (slacks below delta_t, which an optimum may enter) stays
    inside the line. Unlike the clip, whose slope is 0 beyond the line, the barrier leaves
    the tension barrier a lever on every torque (a rigid `rest` path at tf = 0.6 s kept all
    six clipped at t = 0 and a cable 3.2 N below its bound, whatever the tension barrier's
    width).
    """
    lever = ca.fmax(P["torque_barrier"], _LEVER_FLOOR)
    d, cap = lever * P["barrier_relax"], lever * P["barrier_cap"]
    inside = ca.sum1(relaxed_log_barrier(c - lower - d, d, cap) + relaxed_log_barrier(upper - d - c, d, cap))
    return P["barrier"] * inside
