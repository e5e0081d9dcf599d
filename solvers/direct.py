"""The direct method: Hermite-Simpson collocation solved by IPOPT (docs/model.md section 6).

The same model Functions as the indirect method (:mod:`cable_robot.drives`) are
transcribed on a uniform grid of N intervals with states and torques at the nodes and
midpoints (separated Hermite-Simpson, 4th order):

.. math::
    x_{k+1} = x_k + \\tfrac{h}{6} (f_k + 4 f_{k+1/2} + f_{k+1}), \\quad
    x_{k+1/2} = \\tfrac12 (x_k + x_{k+1}) + \\tfrac{h}{8} (f_k - f_{k+1})

with the speed-dependent motor line lower(x) <= tau <= upper(x) at every node and
midpoint, the boundary conditions of section 5 (``rest``, or ``hold`` with the holding
torques at both ends), and optionally T >= 0 along the path. Two problems:

- ``minimum_effort``: min of 1/2 integral tau^T R tau for a given payload; it reproduces the
  indirect solution's cost and path up to discretisation error;
- ``max_payload``: the payload is a decision variable and is maximized (with a tiny effort
  regularisation), which gives the DLCC directly.

For the flexible model the boundary states depend on the payload through the static
tensions, T_s = J^-T (-G(X; m_p)); they are built symbolically in m_p.
IPOPT's options are passed through; its failures come back in the result, not as
exceptions.
"""

from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np

from ..errors import ParameterError
from ..names import boundary as parse_boundary
from .guesses import quintic_guess


@dataclasses.dataclass(frozen=True)
class DirectResult:
    """Outcome of a direct solve.

    Attributes:
        problem: ``"minimum_effort"`` or ``"max_payload"``.
        model, stiffness, boundary: As in :class:`cable_robot.solvers.result.TrajectoryResult`.
        payload: m_p [kg] (the optimum for ``max_payload``).
        t: Node times [s], (N+1,).
        x: States at the nodes, (nx, N+1).
        tau: Torques at the nodes [N m], (n, N+1).
        tension: Tensions at the nodes [N], (n, N+1).
        cost: 1/2 integral tau^T R tau (Simpson) [N^2 m^2 s].
        success: IPOPT reported success.
        status: IPOPT's return status string.
        message: Human-readable outcome.
        stats: iterations, wall time, N.
    """

    problem: str
    model: str
    stiffness: float | None
    boundary: str
    payload: float
    t: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    tension: np.ndarray
    cost: float
    success: bool
    status: str
    message: str
    stats: dict


def _static(robot, X, m_p):
    """Static tensions T_s(X; m_p), symbolic in m_p (J is numeric at a fixed pose)."""
    J = robot.jacobian(X)
    G = robot.dynamics.G(np.asarray(X, dtype=float), m_p)
    return ca.solve(ca.DM(J).T, -G)


def solve_direct(robot, kind: str, *, problem: str = "minimum_effort", payload: float | None = None,
                 stiffness=None, boundary: str = "rest", N: int = 40, require_tension: bool = False,
                 R=None, payload_bounds: tuple[float, float] = (0.0, 100.0), effort_weight: float = 1e-4,
                 ipopt_options: dict | None = None, guess=None) -> DirectResult:
    """Solve the direct collocation problem.

    Args:
        robot: The robot.
        kind: ``"rigid"`` or ``"flexible"``.
        problem: ``"minimum_effort"`` (needs ``payload``) or ``"max_payload"``.
        payload: m_p [kg] for ``minimum_effort``; initial guess for ``max_payload``.
        stiffness: K [N m/rad] (flexible).
        boundary: ``"rest"`` or ``"hold"``.
        N: Number of intervals.
        require_tension: Impose T >= 0 at every node and midpoint.
        R: Torque weights (n,), default 1.
        payload_bounds: Bounds of m_p for ``max_payload`` [kg].
        effort_weight: Weight of the effort term in ``max_payload`` (regularisation).
        ipopt_options: Options passed to IPOPT (``{"max_iter": ..., "tol": ...}``).
        guess: A :class:`~cable_robot.solvers.result.TrajectoryResult` to initialise from (optional).

    Raises:
        ValueError: Bad ``problem``, ``boundary`` or missing payload.
    """
    if problem not in ("minimum_effort", "max_payload"):
        raise ParameterError(f"problem must be 'minimum_effort' or 'max_payload', got {problem!r}", value=problem,
                             name="problem")
    boundary = parse_boundary(boundary).value
    if problem == "minimum_effort" and payload is None:
        raise ParameterError("minimum_effort needs a payload [kg]; pass payload=", value=None, name="payload")
    t_start = time.perf_counter()
    model = robot.drive_model(kind)
    nx, n, m = model.nx, robot.n, robot.kinematics.nx
    tf = robot.task.tf
    h = tf / N
    X0, Xf = np.asarray(robot.task.x0, float), np.asarray(robot.task.xf, float)
    K = robot.drives.array("stiffness") if stiffness is None else np.broadcast_to(
        np.asarray(stiffness, float), (n,)).copy()
    r = robot.drives.array("pulley_radius")
    Rw = np.ones(n) if R is None else np.asarray(R, float)

    opti = ca.Opti()
    mp = opti.variable() if problem == "max_payload" else ca.MX(float(payload))
    x = opti.variable(nx, N + 1)
    xm = opti.variable(nx, N)
    u = opti.variable(n, N + 1)
    um = opti.variable(n, N)

    Ts0, Tsf = _static(robot, X0, mp), _static(robot, Xf, mp)
    q0 = robot.cable_lengths(X0)
    if kind == "flexible":
        beta0 = -r * Ts0 / K
        beta_f = beta0 - (robot.cable_lengths(Xf) - q0) / r
        x0 = ca.vertcat(X0, np.zeros(m), np.zeros(n), np.zeros(n))
        xf = ca.vertcat(Xf, np.zeros(m), beta_f + r * Tsf / K, np.zeros(n))
    else:
        beta0 = ca.DM.zeros(n)
        x0 = ca.DM(np.r_[X0, np.zeros(m)])
        xf = ca.DM(np.r_[Xf, np.zeros(m)])
    params = [mp, ca.DM(K), beta0, ca.DM(q0)]

    fN = model.ode.map(N + 1)
    fM = model.ode.map(N)
    F = fN(x, u, *params)
    Fm = fM(xm, um, *params)
    opti.subject_to(ca.vec(x[:, 1:] - x[:, :-1] - h / 6 * (F[:, :-1] + 4 * Fm + F[:, 1:])) == 0)
    opti.subject_to(ca.vec(xm - 0.5 * (x[:, :-1] + x[:, 1:]) - h / 8 * (F[:, :-1] - F[:, 1:])) == 0)
    opti.subject_to(x[:, 0] == x0)
    opti.subject_to(x[:, -1] == xf)
    if boundary == "hold":
        opti.subject_to(u[:, 0] == r * Ts0)
        opti.subject_to(u[:, -1] == r * Tsf)
    bN, bM = model.bounds.map(N + 1), model.bounds.map(N)
    for xs, us, b in ((x, u, bN), (xm, um, bM)):
        upper, lower = b(xs, 1.0)
        opti.subject_to(ca.vec(us) <= ca.vec(upper))
        opti.subject_to(ca.vec(us) >= ca.vec(lower))
    if require_tension:
        opti.subject_to(ca.vec(model.tension.map(N + 1)(x, u, *params)) >= 0)
        opti.subject_to(ca.vec(model.tension.map(N)(xm, um, *params)) >= 0)

    w = ca.DM(Rw)
    effort = h / 6 * ca.sum2(ca.sum1(w * u[:, :-1] ** 2) + 4 * ca.sum1(w * um**2) + ca.sum1(w * u[:, 1:] ** 2)) / 2
    if problem == "max_payload":
        opti.subject_to(opti.bounded(payload_bounds[0], mp, payload_bounds[1]))
        opti.minimize(-mp + effort_weight * effort)
        opti.set_initial(mp, robot.task.payload if payload is None else payload)
    else:
        opti.minimize(effort)

    # initial guess: the given trajectory, or a quintic path with holding torques
    tg = np.linspace(0.0, tf, N + 1)
    tm = tg[:-1] + h / 2
    if guess is not None:
        def interp(tq, arr):
            return np.vstack([np.interp(tq, guess.t, row) for row in arr])
        gx = guess.x[:nx]
        opti.set_initial(x, interp(tg, gx))
        opti.set_initial(xm, interp(tm, gx))
        opti.set_initial(u, interp(tg, guess.tau))
        opti.set_initial(um, interp(tm, guess.tau))
    else:
        hold = robot.holding_torques(X0, robot.task.payload if payload is None else payload)
        for tq, var, uvar in ((tg, x, u), (tm, xm, um)):
            g = np.zeros((nx, tq.size))
            g[:2 * m] = quintic_guess(X0, Xf, m, tq, tf)
            opti.set_initial(var, g)
            opti.set_initial(uvar, np.tile(hold[:, None], (1, tq.size)))

    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 500,
            "ipopt.tol": 1e-8}
    opts.update({f"ipopt.{k}" if not k.startswith("ipopt.") else k: v for k, v in (ipopt_options or {}).items()})
    opti.solver("ipopt", opts)
    try:
        sol = opti.solve()
        val, ok = sol.value, True
        stats = sol.stats()
    except RuntimeError:
        val, ok = opti.debug.value, False
        stats = opti.stats()
    status = str(stats.get("return_status", "unknown"))
    xv, uv = np.asarray(val(x)), np.asarray(val(u))
    mpv = float(val(mp)) if problem == "max_payload" else float(payload)
    pv = [mpv, K, np.asarray(val(beta0)).ravel() if kind == "flexible" else np.zeros(n), q0]
    tension = np.asarray(model.tension.map(N + 1)(xv, uv, *pv))
    cost = float(val(effort))
    return DirectResult(problem=problem, model=kind, stiffness=None if kind == "rigid" else float(K[0]),
                        boundary=boundary, payload=mpv, t=tg, x=xv, tau=uv, tension=tension, cost=cost,
                        success=ok and bool(stats.get("success", ok)), status=status,
                        message=f"IPOPT: {status}",
                        stats={"iterations": int(stats.get("iter_count", -1)), "N": N,
                               "wall_time_s": time.perf_counter() - t_start})
