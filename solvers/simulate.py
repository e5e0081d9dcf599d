"""Forward simulation of the state equations with scipy's ``solve_ivp``.

Used for physics checks (energy conservation, flexible -> rigid as K grows; docs/model.md
section 2). The open-loop replay of optimal torques (Eq. 18 and the verification) has an
integrator of its own that steps along the torque's mesh (:mod:`.replay`); it returns the
same :class:`SimulationResult`.
The ODE Jacobian comes from CasADi algorithmic differentiation, so stiff flexible drives
(large K) integrate with implicit methods efficiently.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from ..drives import DriveModel


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """Outcome of :func:`simulate`, shaped like scipy's.

    Attributes:
        t: Time samples [s], shape (N,).
        x: States, shape (nx, N).
        tau: Torques applied at the samples [N m], shape (n, N).
        success: Whether the integrator reached the end of the interval.
        message: The integrator's message.
        nfev: Number of right-hand-side evaluations.
    """

    t: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    success: bool
    message: str
    nfev: int


def simulate(model: DriveModel, x0, torque: Callable[[float, np.ndarray], np.ndarray], params: dict,
             t_span: tuple[float, float], *, t_eval=None, method: str = "Radau", rtol: float = 1e-8,
             atol: float = 1e-10, max_step: float = np.inf) -> SimulationResult:
    """Integrate xdot = f(x, tau(t, x); params) from x0.

    Args:
        model: A drive model (rigid or flexible).
        x0: Initial state, shape (nx,).
        torque: tau(t, x) -> torques [N m], shape (n,).
        params: Runtime parameters ``m_p`` [kg], ``K`` [N m/rad], ``beta0`` [rad], ``q0`` [m]
            (see :meth:`cable_robot.Robot.flexible_parameters`).
        t_span: (t0, tf) [s].
        t_eval: Output times; the integrator's own steps when None.
        method: A ``solve_ivp`` method; implicit ones use the CasADi Jacobian.
        rtol: Relative tolerance.
        atol: Absolute tolerance.
        max_step: Largest step [s].
    """
    p = [np.asarray(params[k], dtype=float) for k in DriveModel.PARAMS]
    x_sym = ca.SX.sym("x", model.nx)
    tau_sym = ca.SX.sym("tau", model.n)
    f_sym = model.ode(x_sym, tau_sym, *p)
    f = ca.Function("ode_p", [x_sym, tau_sym], [f_sym], ["x", "tau"], ["xdot"])

    def rhs(t, x):
        return np.asarray(f(x, torque(t, x))).ravel()

    kw = {}
    if method in ("Radau", "BDF", "LSODA"):  # only implicit methods use the Jacobian
        jac = ca.Function("ode_jac_x", [x_sym, tau_sym], [ca.jacobian(f_sym, x_sym)], ["x", "tau"], ["df_dx"])
        kw["jac"] = lambda t, x: np.asarray(jac(x, torque(t, x)))
    sol = solve_ivp(rhs, t_span, np.asarray(x0, dtype=float), method=method, t_eval=t_eval, rtol=rtol,
                    atol=atol, max_step=max_step, **kw)
    tau = np.column_stack([torque(t, sol.y[:, k]) for k, t in enumerate(sol.t)]) if sol.t.size else \
        np.zeros((model.n, 0))
    return SimulationResult(t=sol.t, x=sol.y, tau=tau, success=bool(sol.success), message=str(sol.message),
                            nfev=int(sol.nfev))
