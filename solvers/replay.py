"""The open-loop replay of a trajectory's torques (paper Eq. 18, docs/model.md section 4).

Both methods represent the optimal torque the same way: values at the mesh nodes and at
the interval midpoints. The direct method solves for exactly these (Hermite-Simpson
collocation, :mod:`.direct`); the indirect method evaluates its control law on the
collocation solution there (:mod:`.tpbvp`). One interpolant joins them: on every
interval the quadratic through the three values (node, midpoint, node), continuous at
the nodes and third-order accurate where the torque is smooth. It is what a motor
controller would be commanded, and it is the only torque the replay ever integrates.

:func:`replay` integrates x' = f(x, tau(t)) from the start state through the drive model's
full state equation; :func:`terminal_error` is the Eq. 18 measure 1/2 |x(tf) - xf|^2.
The TPBVP's accuracy test and the verification (:mod:`.verify`) both call it, so they
answer one question one way.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from .simulate import SimulationResult, simulate

#: Tolerances of the replay integrator (DOP853): far below the Eq. 18 threshold 1e-6.
RTOL = 1e-10
ATOL = 1e-10


class TorqueInterpolant:
    """Piecewise-quadratic torque through node and midpoint values.

    Args:
        t: Node times [s], (N,), increasing.
        tau: Torques at the nodes [N m], (n, N).
        tau_mid: Torques at the interval midpoints (t_k + t_{k+1}) / 2 [N m], (n, N - 1).

    Raises:
        ParameterError: Shapes that do not fit together, or times not increasing.
    """

    def __init__(self, t: np.ndarray, tau: np.ndarray, tau_mid: np.ndarray) -> None:
        t = np.asarray(t, dtype=float)
        tau = np.atleast_2d(np.asarray(tau, dtype=float))
        tau_mid = np.atleast_2d(np.asarray(tau_mid, dtype=float))
        if t.ndim != 1 or t.size < 2 or tau.shape[1] != t.size or tau_mid.shape != (tau.shape[0], t.size - 1):
            raise ParameterError(f"torque interpolant needs t (N,), tau (n, N) and tau_mid (n, N-1); got "
                                 f"{t.shape}, {tau.shape}, {tau_mid.shape}", value=(t.shape, tau.shape, tau_mid.shape),
                                 name="tau_mid")
        if not np.all(np.diff(t) > 0):
            raise ParameterError("torque interpolant: node times must increase strictly", value=None, name="t")
        self.t = t
        # coefficients of tau(s) = a + b u + c u^2 on each interval, u = (s - t_k) / h_k in [0, 1]
        left, mid, right = tau[:, :-1], tau_mid, tau[:, 1:]
        self._a = left
        self._b = 4 * mid - 3 * left - right
        self._c = 2 * (left + right) - 4 * mid

    def __call__(self, s: float) -> np.ndarray:
        """Torques at time ``s`` [s] (clamped to the mesh), shape (n,)."""
        t = self.t
        k = int(np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 2))
        u = min(max((s - t[k]) / (t[k + 1] - t[k]), 0.0), 1.0)
        return self._a[:, k] + u * (self._b[:, k] + u * self._c[:, k])

    def at(self, s: np.ndarray) -> np.ndarray:
        """Torques at many times [s], shape (n, len(s))."""
        return np.column_stack([self(float(v)) for v in np.atleast_1d(s)])


def midpoint_linear(tau: np.ndarray) -> np.ndarray:
    """Midpoint values of the linear interpolant, for results that stored none (n, N - 1)."""
    tau = np.asarray(tau, dtype=float)
    return 0.5 * (tau[:, :-1] + tau[:, 1:])


def replay(model, x0: np.ndarray, params: dict, t: np.ndarray, tau: np.ndarray, tau_mid: np.ndarray, *,
           rtol: float = RTOL, atol: float = ATOL) -> SimulationResult:
    """Integrate the torques open loop through the drive model from ``x0``.

    Args:
        model: The drive model (:class:`cable_robot.drives.DriveModel`).
        x0: Start state (the model's, nx).
        params: Runtime parameters ``m_p``, ``K``, ``beta0``, ``q0``.
        t, tau, tau_mid: The torque, as for :class:`TorqueInterpolant`.
        rtol, atol: Integrator tolerances (DOP853).

    Returns:
        The :class:`~cable_robot.solvers.simulate.SimulationResult` over [t[0], t[-1]].
    """
    torque = TorqueInterpolant(t, tau, tau_mid)
    return simulate(model, np.asarray(x0, dtype=float)[:model.nx], lambda s, x: torque(s), params,
                    (float(t[0]), float(t[-1])), method="DOP853", rtol=rtol, atol=atol)


def terminal_error(rep: SimulationResult, xf: np.ndarray) -> float:
    """Eq. 18: 1/2 |x(tf) - xf|^2 over the replayed model states; inf if the replay failed."""
    if not rep.success or rep.x.shape[1] == 0:
        return float("inf")
    e = rep.x[:, -1] - np.asarray(xf, dtype=float)[:rep.x.shape[0]]
    return float(0.5 * e @ e)
