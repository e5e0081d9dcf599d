"""The direct method: Hermite-Simpson collocation solved by IPOPT (docs/model.md section 6).

The same model Functions as the indirect method (:mod:`cable_robot.drives`) are
transcribed on a grid of N intervals (uniform; for a stiff flexible drive graded towards
both ends, :func:`grid`) with states and torques at the nodes and midpoints (separated
Hermite-Simpson, 4th order; h is each interval's length):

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

The result is the same :class:`~cable_robot.solvers.result.TrajectoryResult` the indirect
method returns (``stats["method"] == "direct"``): node and midpoint torques (the one
torque interpolant of :mod:`.replay`), the Eq. 18 accuracy of their open-loop replay, and
costate estimates from the multipliers nu_k of the defect constraints. The NLP's
Lagrangian J + sum nu_k^T (x_{k+1} - x_k - h/6 (...)) is a quadrature of
J + integral nu^T (x' - f) dt, so psi(t_{k+1/2}) ~ -nu_k for the problem whose objective is
J (``minimum_effort``); they are averaged onto the nodes and extrapolated to the ends.
For ``max_payload`` the objective is -m_p + w J, and the estimates are those of that
objective, not of the TPBVP's.
"""

from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np

from ..errors import ParameterError, PoseError
from ..names import boundary as parse_boundary
from .direct_bisection import max_payload_bisected
from .drive_mode import drive_mode, graded_nodes
from .guesses import quintic_guess
from .replay import compiled_step, replay, terminal_error
from .spring_coordinates import spring_nlp
from .result import SolveStatus, TrajectoryResult

#: Eq. 18 threshold of a verified direct result: the TPBVP's epsilon (``TPBVPOptions.accuracy``), so
#: that both methods' paths pass the same open-loop test of reaching the goal.
ACCURACY_THRESHOLD = 1e-6

#: Tension constraints are divided by this [N], so that they are of the order of the other
#: constraints (torques of a few N m, states of order 1) for IPOPT. Unscaled, the K = 5
#: tension-constrained DLCC (N = 40) took IPOPT 349 iterations and 94 s; scaled, 43
#: iterations and 14 s, the same 23.521 kg.
TENSION_SCALE = 100.0

#: IPOPT return status -> our status (anything else is NLP_FAILED).
IPOPT_STATUS = {"Solve_Succeeded": SolveStatus.SUCCESS, "Solved_To_Acceptable_Level": SolveStatus.SUCCESS,
                "Maximum_Iterations_Exceeded": SolveStatus.WORK_LIMIT,
                "Maximum_CpuTime_Exceeded": SolveStatus.TIME_LIMIT,
                "Maximum_WallTime_Exceeded": SolveStatus.TIME_LIMIT,
                "Infeasible_Problem_Detected": SolveStatus.INFEASIBLE}


#: Margin [N] above T_min of the static tensions at the end poses in a design NLP, so that an
#: optimum within IPOPT's tolerance passes the robot's own check of its task poses.
DESIGN_MARGIN = 1e-3

#: Options of CasADi's nlpsol (not IPOPT's) that ``ipopt_options`` may carry as they are.
NLPSOL_OPTIONS = ("expand",)

#: IPOPT's iteration cap of the minimum-time NLP (the free duration makes it slower to converge).
MIN_TIME_ITERATIONS = 3000

#: Consecutive iterates within IPOPT's acceptable tolerances (acceptable_tol 1e-6, its default)
#: that end a solve which cannot meet tol = 1e-8 (IPOPT's default: 15). The `hold` NLPs cannot:
#: their optimum is the static capacity, where the holding-torque bound is degenerate, and the
#: K = 20 one spent 65 of its 89 iterations within 1e-6 kg of the payload it returned. With 3
#: it stops after 28, with the same payload to 1e-6 kg; the `rest` NLPs meet tol and are
#: unchanged.
ACCEPTABLE_ITER = 3

#: Payload step [kg] of the secant that makes the n > k end distribution affine in m_p (:func:`_static`).
DISTRIBUTION_STEP = 0.01
#: n > k: how far [N] the optimum's end distribution may be from the exact one before the NLP is
#: solved again on the optimum's piece, and how many solves that may take in all.
DISTRIBUTION_TOL, DISTRIBUTION_PASSES = 1e-6, 3


def _static(robot, X, m_p, m_ref: float = 0.0):
    """Static tensions T_s(X; m_p), symbolic in m_p (J is numeric at a fixed pose).

    For n = k, J^-T (-G). For n > k, the distribution of :meth:`cable_robot.Robot.static_tensions`
    is piecewise affine in m_p (its bounds switch on and off); this is the piece at ``m_ref``,
    the secant over [m_ref, m_ref + DISTRIBUTION_STEP], exact wherever no bound switches.
    """
    J = np.asarray(robot.jacobian(X), dtype=float)
    if J.shape[0] > J.shape[1]:
        Ta = robot.static_tensions(X, m_ref, check_sign=False)
        Tb = robot.static_tensions(X, m_ref + DISTRIBUTION_STEP, check_sign=False)
        return ca.DM(Ta) + (m_p - m_ref) * ca.DM((Tb - Ta) / DISTRIBUTION_STEP)
    G = robot.dynamics.G(np.asarray(X, dtype=float), m_p)
    # J^-T as a numeric matrix: no linear-solve node in the graph, so the NLP can be expanded to SX
    return ca.mtimes(ca.DM(np.linalg.solve(J.T, np.eye(J.shape[1]))), -G)


def _node_function(robot, kind: str, backend: str, progress=None) -> tuple[ca.Function, list]:
    """The node function ``(x, tau, m_p, K, beta0, q0[, theta]) -> (xdot, T)`` of the NLP and its
    extra inputs: compiled with its derivatives (``backend="c"``, the parametric model with
    this robot's ``theta``), or the model's own ``ode_tension`` (``"vm"``, or no compiler)."""
    model = robot.drive_model(kind)
    if backend == "c" and robot.parametric is not None:
        from ..codegen.node_c import compiled_node_function

        node = compiled_node_function(robot.parametric_drive_model(kind), progress=progress or (lambda m: None))
        if node is not None:
            return node, [ca.DM(robot.theta())]
    return model.ode_tension, []


def solve_direct(robot, kind: str, *, problem: str = "minimum_effort", payload: float | None = None,
                 stiffness=None, boundary: str = "rest", N: int = 40, require_tension: bool = False,
                 R=None, payload_bounds: tuple[float, float] = (0.0, 100.0), effort_weight: float = 1e-4,
                 ipopt_options: dict | None = None, guess=None, backend: str = "c",
                 progress=None, distribution_payload: float | None = None,
                 duration_bounds: tuple[float, float] = (0.05, 20.0), design=None, design_start=None,
                 coordinates: str = "auto", _passes: int = 1) -> TrajectoryResult:
    """Solve the direct collocation problem.

    Args:
        robot: The robot.
        kind: ``"rigid"`` or ``"flexible"``.
        problem: ``"minimum_effort"`` (needs ``payload``), ``"max_payload"``, or
            ``"minimum_time"`` (needs ``payload``): the duration is an unknown, started at the
            task's tf, the grid scaled with it, and the objective tf + ``effort_weight`` J.
        payload: m_p [kg] for ``minimum_effort``; initial guess for ``max_payload`` (default:
            ``guess``'s payload, else the task's).
        stiffness: K [N m/rad] (flexible).
        boundary: ``"rest"`` or ``"hold"``.
        N: Number of intervals (of a stiff flexible drive: of the middle's spacing tf / N,
            to which :func:`grid` adds the graded ends; ``stats["intervals"]`` counts them all).
        require_tension: Impose T_min <= T <= T_max (``[drives] min_tension``, ``max_tension``) at
            every node and midpoint.
        R: Torque weights (n,), default 1.
        payload_bounds: Bounds of m_p for ``max_payload`` [kg].
        effort_weight: Weight of the effort term in ``max_payload`` and ``minimum_time``
            (regularisation).
        ipopt_options: Options passed to IPOPT (``{"max_iter": ..., "tol": ...}``).
        guess: A :class:`~cable_robot.solvers.result.TrajectoryResult` to initialise from (optional).
        backend: ``"c"``: the state equation and tensions at the nodes, with their first and
            second derivatives, from generated C (:mod:`cable_robot.codegen.node_c`; about 4
            times faster, the same optimum); ``"vm"``: CasADi's AD and virtual machine. "c"
            falls back to "vm" (with a warning) without a compiler.
        progress: Message sink of a compile of that code (None: silent).
        distribution_payload: n > k cables: the payload [kg] whose piece of the end
            distribution the NLP uses (:func:`_static`; None: the first payload). A
            ``max_payload`` optimum where that piece does not hold just above it (off its
            piece, or at its end) is solved again from itself on the next piece, at most
            :data:`DISTRIBUTION_PASSES` solves in all, and the larger valid optimum is kept.
        duration_bounds: Bounds of tf for ``minimum_time`` [s].
        design: A :class:`cable_robot.design.DesignSpace` (``max_payload`` only): its
            parameters become decision variables beside the path and the payload, within
            their bounds and under its constraints (docs/design.md), with the task's end
            poses held in the static workspace at the task's payload (T_s >= T_min + the
            space's ``end_tension`` + :data:`DESIGN_MARGIN`). The model and its derivatives
            are then CasADi's (the compiled node function has no derivatives in the geometry). The result is the optimised robot's
            (``stats["design"]``: the parameters, by name).
        design_start: The design's first parameters (default: ``design.initial``).
        coordinates: The flexible NLP's states: ``"motor"`` (the model's, with the motor
            angle and speed), ``"spring"`` (the spring torque and its rate instead,
            :mod:`.spring_coordinates`: well scaled for a stiff spring), or ``"auto"``
            (spring coordinates for a stiff drive and for ``minimum_time``, motor
            coordinates otherwise, docs/model.md §4.2; ``stats["coordinates"]``
            says which).

    Returns:
        A :class:`~cable_robot.solvers.result.TrajectoryResult` on the N + 1 nodes;
        ``success`` is IPOPT's, ``stats`` has ``method`` ("direct"), ``problem``, ``N``,
        ``iterations``, ``ipopt_status``, ``backend`` and ``wall_time_s``.

    Raises:
        ParameterError: A bad ``problem``, ``boundary``, ``N`` or ``backend``, or
            ``minimum_effort`` without a payload (a ``ValueError``).
    """
    if problem not in ("minimum_effort", "max_payload", "minimum_time"):
        raise ParameterError(f"problem must be 'minimum_effort', 'max_payload' or 'minimum_time', got {problem!r}",
                             value=problem, name="problem")
    boundary = parse_boundary(boundary).value
    if not (isinstance(N, (int, np.integer)) and not isinstance(N, bool) and N >= 1):
        raise ParameterError(f"N must be a whole number of collocation intervals >= 1, got {N!r}", value=N, name="N")
    if problem in ("minimum_effort", "minimum_time") and payload is None:
        raise ParameterError(f"{problem} needs a payload [kg]; pass payload=", value=None, name="payload")
    if design is not None and (problem != "max_payload" or robot.n != robot.kinematics.nx):
        raise ParameterError(f"a design NLP solves max_payload for n = k cables, got problem={problem!r} and "
                             f"{robot.n} cables for {robot.kinematics.nx} coordinates; use the derivative-free "
                             "search (cable-robot design --optimiser cmaes)", value=problem, name="design")
    if coordinates not in ("auto", "motor", "spring"):
        raise ParameterError(f"coordinates must be 'auto', 'motor' or 'spring', got {coordinates!r}",
                             value=coordinates, name="coordinates")
    if backend not in ("c", "vm"):
        raise ParameterError(f"backend must be 'c' (generated C) or 'vm' (CasADi virtual machine), got {backend!r}",
                             value=backend, name="backend")
    t_start = time.perf_counter()
    model = robot.drive_model(kind)
    node, extra = _node_function(robot, kind, backend if design is None else "vm", progress)
    nx, n, m = model.nx, robot.n, robot.kinematics.nx
    tf = robot.task.tf
    X0, Xf = np.asarray(robot.task.x0, float), np.asarray(robot.task.xf, float)
    K = robot.drives.array("stiffness") if stiffness is None else np.broadcast_to(
        np.asarray(stiffness, float), (n,)).copy()
    tg = grid(robot, kind, K, N)
    N_grid = N
    N = tg.size - 1
    hv = np.diff(tg)
    H = ca.DM(hv).T  # (1, N): the interval lengths [s]
    r = robot.drives.array("pulley_radius")
    Rw = np.ones(n) if R is None else np.asarray(R, float)

    mode = drive_mode(kind, K, robot.drives.array("motor_inertia"), tf, None)
    spring = None  # the spring coordinates of a stiff drive's NLP (:mod:`.spring_coordinates`)
    # "auto": spring coordinates for a stiff drive, and for every minimum-time NLP (at K = 20 and
    # 13 kg 35 IPOPT iterations instead of 433, the same tf to 1e-4 s; benchmarks/bench_spring.py)
    if kind == "flexible" and design is None and (coordinates == "spring" or (
            coordinates == "auto" and (mode.stiff or problem == "minimum_time"))):
        spring = spring_nlp(robot, backend, progress)

    opti = ca.Opti()
    tfv = None
    if problem == "minimum_time":  # the duration is an unknown: the grid keeps its shape, scaled by tf / tf_0
        tfv = opti.variable()
        H = tfv * ca.DM(hv / tf).T
    mp = opti.variable() if problem == "max_payload" else ca.MX(float(payload))
    x = opti.variable(nx, N + 1)  # the NLP's states: the model's, or its spring coordinates
    xm = opti.variable(nx, N)
    zs, zm = x, xm
    u = opti.variable(n, N + 1)
    um = opti.variable(n, N)

    m_ref = (float(distribution_payload) if distribution_payload is not None else float(payload)
             if payload is not None else guess.payload if guess is not None else robot.task.payload)
    if design is not None:  # the geometry is a decision variable: theta, T_s and q0 are expressions in it
        dv = opti.variable(design.size)  # the parameters scaled to [0, 1]
        opti.subject_to(opti.bounded(0, dv, 1))
        start = design.initial if design_start is None else design.check(design_start)
        opti.set_initial(dv, design.to_unit(start))
        p_sym = design.from_unit(dv)
        base, plat = design.function(p_sym)
        geometry = ca.vertcat(ca.vec(base), ca.vec(plat), ca.DM(r))
        node = robot.parametric_drive_model(kind).ode_tension
        extra = [ca.vertcat(geometry, ca.DM(robot.theta()[geometry.numel():]))]
        g, _ = design.constraint_expressions(p_sym)
        if g:
            opti.subject_to(ca.vertcat(*g) >= 0)
        jac, lengths = robot.parametric.kinematics.jacobian, robot.parametric.kinematics.lengths
        g_sx, m_sx = ca.SX.sym("geometry", geometry.numel()), ca.SX.sym("m_p")
        statics = {}  # T_s(geometry, m_p) at each end pose: SX, so that the NLP can be expanded

        def static(X, mass):
            key = tuple(np.asarray(X, float))
            if key not in statics:
                statics[key] = ca.Function("static_tensions", [g_sx, m_sx],
                                           [ca.solve(jac(X, g_sx).T, -robot.dynamics.G(X, m_sx))])
            return statics[key](geometry, mass)

        Ts0, Tsf = static(X0, mp), static(Xf, mp)
        lo_T = ca.DM(robot.drives.array("min_tension"))
        for X in (X0, Xf):  # the end poses stay in the static workspace at the task's payload
            opti.subject_to((static(X, robot.task.payload) - lo_T - design.end_tension - DESIGN_MARGIN)
                            / TENSION_SCALE >= 0)
        q0 = lengths(X0, geometry)
    else:
        Ts0, Tsf = _static(robot, X0, mp, m_ref), _static(robot, Xf, mp, m_ref)
        q0 = robot.cable_lengths(X0)
    if kind == "flexible":
        beta0 = -r * Ts0 / K
        beta_f = beta0 - ((robot.cable_lengths(Xf) if design is None else lengths(Xf, geometry)) - q0) / r
        x0 = ca.vertcat(X0, np.zeros(m), np.zeros(n), np.zeros(n))
        xf = ca.vertcat(Xf, np.zeros(m), beta_f + r * Tsf / K, np.zeros(n))
    else:
        beta0 = ca.DM.zeros(n)
        x0 = ca.DM(np.r_[X0, np.zeros(m)])
        xf = ca.DM(np.r_[Xf, np.zeros(m)])
    params = [mp, ca.DM(K), beta0, q0 if design is not None else ca.DM(q0)]
    z0, zf = x0, xf
    if spring is not None:  # the model's states are expressions in the spring coordinates
        x = spring.to_x.map(N + 1)(zs, params[1], beta0, params[3])
        xm = spring.to_x.map(N)(zm, params[1], beta0, params[3])
        z0, zf = spring.to_z(x0, params[1], beta0, params[3]), spring.to_z(xf, params[1], beta0, params[3])
        node, extra = spring.node, spring.extra

    used = "vm" if node is model.ode_tension or node is getattr(model.spring, "ode_tension", None) \
        or design is not None else "c"  # the node function's back end
    # the state equation and the tensions of every node and midpoint, from one call each
    F, T_nodes, *W_nodes = node.map(N + 1)(zs, u, *params, *extra)
    Fm, T_mids, *W_mids = node.map(N)(zm, um, *params, *extra)
    Hx = ca.repmat(H, nx, 1)
    defects = ca.vec(zs[:, 1:] - zs[:, :-1] - Hx / 6 * (F[:, :-1] + 4 * Fm + F[:, 1:])) == 0
    opti.subject_to(defects)
    opti.subject_to(ca.vec(zm - 0.5 * (zs[:, :-1] + zs[:, 1:]) - Hx / 8 * (F[:, :-1] - F[:, 1:])) == 0)
    opti.subject_to(zs[:, 0] == z0)
    opti.subject_to(zs[:, -1] == zf)
    if boundary == "hold":
        opti.subject_to(u[:, 0] == r * Ts0)
        opti.subject_to(u[:, -1] == r * Tsf)
    for xs, us, W, cols in ((x, u, W_nodes, N + 1), (xm, um, W_mids, N)):
        if spring is not None:  # the motor line at the motor speeds the node function returns
            upper, lower = spring.motor_line.map(cols)(W[0], 1.0)
        else:
            upper, lower = model.bounds.map(cols)(xs, 1.0)
        opti.subject_to(ca.vec(us) <= ca.vec(upper))
        opti.subject_to(ca.vec(us) >= ca.vec(lower))
    if require_tension:  # T_min <= T (<= T_max where one is set) at every node and midpoint
        lo, hi = robot.drives.array("min_tension"), robot.drives.array("max_tension")
        for T, cols in ((T_nodes, N + 1), (T_mids, N)):
            opti.subject_to(ca.vec(T - ca.repmat(ca.DM(lo), 1, cols)) / TENSION_SCALE >= 0)
            capped = np.flatnonzero(np.isfinite(hi))
            if capped.size:
                opti.subject_to(ca.vec(T[capped.tolist(), :] - ca.repmat(ca.DM(hi[capped]), 1, cols))
                                / TENSION_SCALE <= 0)

    w = ca.DM(Rw)
    effort = ca.sum2(H / 6 * (ca.sum1(w * u[:, :-1] ** 2) + 4 * ca.sum1(w * um**2) + ca.sum1(w * u[:, 1:] ** 2))) / 2
    if problem == "max_payload":
        opti.subject_to(opti.bounded(payload_bounds[0], mp, payload_bounds[1]))
        opti.minimize(-mp + effort_weight * effort)
        first = payload if payload is not None else guess.payload if guess is not None else robot.task.payload
        opti.set_initial(mp, first)
    elif problem == "minimum_time":
        opti.subject_to(opti.bounded(duration_bounds[0], tfv, duration_bounds[1]))
        opti.minimize(tfv + effort_weight * effort)
        opti.set_initial(tfv, tf)
    else:
        opti.minimize(effort)

    # initial guess: the given trajectory, or a quintic path with holding torques
    tm = tg[:-1] + hv / 2
    if guess is not None:
        scale = tf / guess.t[-1] if problem == "minimum_time" else 1.0  # a guess of another duration: its shape

        def interp(tq, arr):
            return np.vstack([np.interp(tq, guess.t * scale, row) for row in arr])
        gx = guess.x[:nx]
        if spring is not None:  # the guess's spring torques and rates, at its own payload's drum angles
            b0 = -r * robot.static_tensions(X0, guess.payload, check_sign=False) / K
            gx = np.asarray(spring.to_z.map(gx.shape[1])(gx, K, b0, q0))
        opti.set_initial(zs, interp(tg, gx))
        opti.set_initial(zm, interp(tm, gx))
        torque = guess.torque()  # the one torque interpolant: node, midpoint, node
        opti.set_initial(u, torque.at(tg / scale))
        opti.set_initial(um, torque.at(tm / scale))
    else:
        hold = r * robot.static_tensions(X0, m_ref, check_sign=False)
        for tq, var, uvar in ((tg, zs, u), (tm, zm, um)):
            g = np.zeros((nx, tq.size))
            g[:2 * m] = quintic_guess(X0, Xf, m, tq, tf)
            if spring is not None:  # the springs at the holding torques (the motor states' guess is 0: at rest)
                g[2 * m:2 * m + n] = hold[:, None]
            opti.set_initial(var, g)
            opti.set_initial(uvar, np.tile(hold[:, None], (1, tq.size)))

    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 500,
            "ipopt.tol": 1e-8, "ipopt.acceptable_iter": ACCEPTABLE_ITER}
    if problem == "minimum_time":  # a free duration: the flexible NLP needs 700-1000 iterations (K = 20, 13 kg)
        opts.update({"ipopt.max_iter": MIN_TIME_ITERATIONS, "ipopt.mu_strategy": "adaptive"})
    opts.update({k if k.startswith("ipopt.") or k in NLPSOL_OPTIONS else f"ipopt.{k}": v
                 for k, v in (ipopt_options or {}).items()})
    opti.solver("ipopt", opts)
    iterates: list[float] = []
    if design is not None:  # the payload of every IPOPT iterate: the design's convergence history
        opti.callback(lambda i: iterates.append(float(opti.debug.value(mp))))
    try:
        sol = opti.solve()
        val, ok = sol.value, True
        stats = sol.stats()
    except RuntimeError as exc:
        try:
            stats = opti.stats()
        except RuntimeError:  # IPOPT never started: a bad option, not a failed solve
            said = " ".join(str(exc).split())[-300:]
            raise ParameterError(f"IPOPT did not start with the options {ipopt_options!r}: {said}",
                                 value=ipopt_options, name="ipopt_options") from exc
        val, ok = opti.debug.value, False
    status = str(stats.get("return_status", "unknown"))
    xv, uv, umv = np.asarray(val(x)), np.asarray(val(u)), np.asarray(val(um)).reshape(n, N)
    nu = np.asarray(val(opti.dual(defects))).reshape((nx, N), order="F")
    if spring is not None:  # the multipliers of the spring coordinates' defects, as the model states' costates
        nu = spring.costates(np.asarray(val(xm)).reshape(nx, N), nu, K, np.asarray(val(beta0)).ravel(), q0)
    mpv = float(val(mp)) if problem == "max_payload" else float(payload)
    tf_opt = float(val(tfv)) if tfv is not None else tf
    design_stats = None
    if design is not None:  # the rest is the optimised robot's
        p_opt = np.clip(design.from_unit(np.asarray(val(dv)).ravel()), design.lower, design.upper)
        design_stats = design.named(p_opt)
        try:
            robot = robot.with_geometry(*design.anchors(p_opt))
        except PoseError as exc:  # the last iterate leaves the static workspace: a failed solve, told as such
            ok = False
            status = f"{status}; the design's end poses are outside its static workspace ({exc})"
        model = robot.drive_model(kind)
        q0 = np.asarray(val(q0)).ravel()  # an expression in the geometry until now
    t_out = tg * (tf_opt / tf)  # the nodes [s] of the solved duration
    pv = {"m_p": mpv, "K": K, "beta0": np.asarray(val(beta0)).ravel() if kind == "flexible" else np.zeros(n),
          "q0": q0}
    x0v, xfv = np.asarray(val(x0)).ravel(), np.asarray(val(xf)).ravel()
    # the tensions at the midpoints too, where the NLP imposes its bounds as well: their
    # smallest slack says whether the bounds are inactive at an optimum solved without them
    pargs = [pv[k] for k in ("m_p", "K", "beta0", "q0")]
    T_nodes = np.asarray(model.tension.map(N + 1)(xv, uv, *pargs))
    T_mid = np.asarray(model.tension.map(N)(np.asarray(val(xm)).reshape(nx, N), umv, *pargs))
    lo_T, hi_T = robot.drives.array("min_tension")[:, None], robot.drives.array("max_tension")[:, None]
    slack = float(min(np.min(np.minimum(T - lo_T, hi_T - T)) for T in (T_nodes, T_mid)))
    inf_pr = stats.get("iterations", {}).get("inf_pr") if isinstance(stats.get("iterations"), dict) else None
    code = IPOPT_STATUS.get(status, SolveStatus.NLP_FAILED)
    ok = ok and bool(stats.get("success", ok)) and code is SolveStatus.SUCCESS
    if not ok and code is SolveStatus.SUCCESS:  # IPOPT's status and its success flag disagree
        code = SolveStatus.NLP_FAILED
    # n > k: how far the affine end distribution is from the exact one at the optimum's payload, and
    # just above it (the optimum may sit where a bound of the distribution switches: the end of its piece)
    dist_err = next_err = None
    if robot.n > m and (kind == "flexible" or boundary == "hold"):
        def off(mass):
            return max(float(np.max(np.abs(np.asarray(_static(robot, X, mass, m_ref)).ravel()
                                           - robot.static_tensions(X, mass, check_sign=False))))
                       for X in (X0, Xf))
        dist_err, next_err = off(mpv), off(mpv + DISTRIBUTION_STEP)
    if (problem == "max_payload" and next_err is not None and next_err > DISTRIBUTION_TOL
            and _passes < DISTRIBUTION_PASSES):  # solve again on the piece beyond the optimum's
        here = _trajectory(robot, model, kind, boundary, tg, xv, uv, umv, nu, pv, x0v, xfv, K, T_nodes, None,
                           cost=float(val(effort)), success=ok, status=code, message=f"IPOPT: {status}",
                           max_residual=float(inf_pr[-1]) if inf_pr else float("nan"),
                           stats={"method": "direct", "end_distribution_error_N": dist_err,
                                  "backend": used})
        nxt = solve_direct(robot, kind, problem=problem, payload=mpv + DISTRIBUTION_STEP, stiffness=stiffness,
                           boundary=boundary, N=N_grid, require_tension=require_tension, R=R,
                           payload_bounds=payload_bounds, effort_weight=effort_weight, ipopt_options=ipopt_options,
                           guess=here, backend=backend, progress=progress,
                           distribution_payload=mpv + DISTRIBUTION_STEP, coordinates=coordinates,
                           _passes=_passes + 1)
        nxt_ok = nxt.success and (nxt.stats.get("end_distribution_error_N") or 0.0) <= DISTRIBUTION_TOL
        if nxt_ok and (not (ok and dist_err <= DISTRIBUTION_TOL) or nxt.payload > mpv):
            return nxt
    return _trajectory(robot, model, kind, boundary, t_out, xv, uv, umv, nu, pv, x0v, xfv, K, T_nodes, progress,
                       cost=float(val(effort)), success=ok, status=code,
                       message=f"IPOPT: {status}",
                       max_residual=float(inf_pr[-1]) if inf_pr else float("nan"),
                       stats={"method": "direct", "problem": problem, "N": N_grid, "intervals": N,
                              "grid": "uniform" if N == N_grid else "graded",
                              "coordinates": "spring" if spring is not None else "motor",
                              "tension": {"required": bool(require_tension),
                                          "min_tension_N": robot.drives.min_tension,
                                          "max_tension_N": robot.drives.max_tension,
                                          "min_slack_N": slack if np.isfinite(slack) else None},
                              "iterations": int(stats.get("iter_count", -1)), "ipopt_status": status,
                              "backend": used,
                              "end_distribution_error_N": dist_err, "distribution_passes": _passes,
                              "tf_s": tf_opt, "design": design_stats,
                              "design_iterates_kg": iterates if design is not None else None,
                              "wall_time_s": time.perf_counter() - t_start})


def grid(robot, kind: str, K, N: int) -> np.ndarray:
    """The nodes [s] of the direct method's grid of N intervals on [0, tf].

    Uniform, except for a stiff flexible drive (docs/model.md §4.2): there the ends are
    graded down to 0.3/omega (:func:`cable_robot.solvers.drive_mode.graded_nodes`, the
    middle keeping the spacing tf / N), because the spring must go from its static twist to
    the moving load's within about 1/omega of each end. On N = 40 uniform intervals (25 ms
    at tf = 1 s) it cannot, and the NLP then carries the load as if it were held at the
    ends: 20.72 kg at K = 10,000 N m/rad against the rigid model's 23.855 kg.
    """
    tf = robot.task.tf
    mode = drive_mode(kind, K, robot.drives.array("motor_inertia"), tf, None)
    if not mode.stiff:
        return np.linspace(0.0, tf, N + 1)
    return graded_nodes(tf, N + 1, mode.fastest, max_phase=np.inf)


def _costates(nu: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Costate estimates at the N + 1 nodes ``t`` [s] from the defect multipliers at the N
    interval midpoints: linear in time between midpoints, extrapolated to the end nodes."""
    mid = -nu
    if mid.shape[1] == 1:
        return np.repeat(mid, 2, axis=1)
    tm = 0.5 * (t[:-1] + t[1:])
    out = np.empty((mid.shape[0], t.size))
    a = (t[1:-1] - tm[:-1]) / (tm[1:] - tm[:-1])
    out[:, 1:-1] = (1 - a) * mid[:, :-1] + a * mid[:, 1:]
    for end, (i, j) in ((0, (0, 1)), (-1, (-1, -2))):
        slope = (mid[:, j] - mid[:, i]) / (tm[j] - tm[i])
        out[:, end] = mid[:, i] + slope * (t[end] - tm[i])
    return out


def _trajectory(robot, model, kind, boundary, t, x, u, um, nu, params, x0, xf, K, tension, progress, *, cost,
                success, status, message, max_residual, stats) -> TrajectoryResult:
    """The :class:`TrajectoryResult` of a direct solve (``tension``: its cable tensions at the
    nodes [N]): bounds, lengths, speeds, Eq. 18."""
    N1 = t.size
    upper, lower = (np.asarray(v) for v in model.bounds.map(N1)(x, 1.0))
    finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(u)) and np.all(np.isfinite(um)))
    step = compiled_step(robot.parametric_drive_model(kind), robot.theta(), progress=progress or (lambda m: None)) if (
        stats.get("backend") == "c" and robot.parametric is not None) else None
    accuracy = terminal_error(replay(model, x0, params, t, u, um, step=step), xf) if finite else float("inf")
    threshold = float(stats.get("accuracy_threshold", ACCURACY_THRESHOLD))
    stats = dict(stats, accuracy_threshold=threshold, verified=bool(accuracy <= threshold))
    if not accuracy <= threshold:  # IPOPT's success must not hide a replay that misses the goal
        message = (f"{message}; NOT verified: its torques, replayed open loop, miss the goal (Eq. 18 accuracy "
                   f"{accuracy:.3g} > {threshold:g})")
    return TrajectoryResult(
        model=kind, payload=float(params["m_p"]), stiffness=None if kind == "rigid" else float(K[0]),
        boundary=boundary, t=t, x=x, psi=_costates(nu, t), tau=u, tau_mid=um, upper=upper, lower=lower,
        tension=tension,
        cable_lengths=np.asarray(robot.kinematics.lengths.map(N1)(x[:robot.kinematics.nx])),
        motor_speed=np.asarray(model.motor_speed.map(N1)(x)), success=success, status=status, message=message,
        accuracy=accuracy, max_residual=max_residual, cost=cost, stats=stats)


#: IPOPT options of the warm-started finer grids of :func:`max_payload_refined`.
REFINED_IPOPT = {"mu_strategy": "adaptive", "max_iter": 1500}


def max_payload_refined(robot, kind: str, *, stiffness=None, boundary: str = "rest", N: int = 40,
                        rel_tol: float = 1e-3, max_N: int = 320, payload: float | None = None,
                        require_tension: bool = False, guess=None, progress=None,
                        ipopt_options: dict | None = None, refined_by: str = "auto",
                        stop=None) -> TrajectoryResult:
    """The direct DLCC, refined: N, 2N, 4N, ... intervals, each warm-started from the last,
    until the payload changes by less than ``rel_tol`` (relative) *and*, for the rigid model,
    the finest grid's torques replay open loop to the goal (``verified``), or N would pass
    ``max_N``. A flexible optimum's replay is not verified at any N solvable here (the open
    loop carries the undamped drive mode; docs/model.md section 6), so its refinement ends
    when the value settles.

    N = 40 under-resolves the fast motor mode of the flexible drives (about 158 rad/s on
    the default robot: omega h = 4 at N = 40, tf = 1 s), so one grid is not enough to call
    a direct value converged.

    Args:
        robot, kind, stiffness, boundary, require_tension: As in :func:`solve_direct`.
        N: The first grid [intervals].
        rel_tol: Relative change of the DLCC between two grids that ends the refinement.
        max_N: The finest grid allowed [intervals].
        payload: Initial guess of m_p [kg] (default: ``guess``'s payload, else the task's).
        guess: A trajectory to initialise the first grid from.
        progress: Message sink, or None.
        ipopt_options: IPOPT options of every grid. Default: :func:`solve_direct`'s on the
            first grid, and on the refined ones solved by the max-payload NLP an adaptive
            barrier parameter and 1500 iterations (:data:`REFINED_IPOPT`; the warm start is
            the coarser grid's solution interpolated linearly, which IPOPT's default
            monotone strategy, capped at 500 iterations, did not finish from at N = 80 for
            K = 20).
        refined_by: How the grids after the first are solved: ``"nlp"`` (the max-payload
            NLP), ``"bisection"`` (minimum-effort NLPs bracketing the payload to
            ``rel_tol / 2``, :func:`cable_robot.solvers.direct_bisection.max_payload_bisected`),
            or ``"auto"``: bisection for a flexible drive, whose max-payload NLP crawls on
            the finer grids (at tf = 0.6 s, K = 20 N m/rad, 1,500 iterations at N = 80
            without converging), the NLP for the rigid model.
        stop: ``() -> bool``, polled after every NLP (None: never): True ends the refinement
            there, with the last grid solved before it and ``stats["interrupted"]`` True. IPOPT
            turns a Ctrl-C into a failed solve, which a bisection would otherwise count as an
            infeasible payload and go on from (a Ctrl-C 20 s into `dlcc --method direct
            --refine` took 247 s to end).

    Returns:
        The :class:`~cable_robot.solvers.result.TrajectoryResult` of the finest grid solved, with ``stats["refinement"]``
        (one entry per grid: N, payload, success, iterations, wall time, Eq. 18 accuracy, verified),
        ``stats["last_change"]`` (relative change of the last refinement, None after one
        grid) and ``stats["converged_in_N"]`` (the change fell below ``rel_tol``).
        ``success`` is that of the finest grid.

    Raises:
        ParameterError: ``rel_tol`` not > 0 or ``max_N < N``.
    """
    if not rel_tol > 0:
        raise ParameterError(f"rel_tol must be > 0, got {rel_tol!r}", value=rel_tol, name="rel_tol")
    if not (isinstance(N, int) and N >= 2 and max_N >= N):
        raise ParameterError(f"need an int N >= 2 and max_N >= N, got N={N!r}, max_N={max_N!r}", value=(N, max_N),
                             name="N")
    if refined_by not in ("auto", "nlp", "bisection"):
        raise ParameterError(f"refined_by must be 'auto', 'nlp' or 'bisection', got {refined_by!r}",
                             value=refined_by, name="refined_by")
    bisect = refined_by == "bisection" or (refined_by == "auto" and kind == "flexible")
    say = progress or (lambda msg: None)
    history, res, change, interrupted = [], None, None, False
    while N <= max_N:
        if res is not None and bisect:
            new = max_payload_bisected(robot, kind, start=res, N=N, stiffness=stiffness, boundary=boundary,
                                       require_tension=require_tension, resolution=rel_tol / 2,
                                       ipopt_options=ipopt_options, progress=progress, stop=stop)
        else:
            new = solve_direct(robot, kind, problem="max_payload", stiffness=stiffness, boundary=boundary, N=N,
                               payload=payload if res is None else res.payload, require_tension=require_tension,
                               guess=guess if res is None else res,
                               ipopt_options=ipopt_options if res is None else (ipopt_options or REFINED_IPOPT),
                               progress=progress)
        if stop is not None and stop():  # this grid is unfinished: the last one solved stands
            interrupted, res = True, res or new
            break
        history.append({"N": N, "payload_kg": new.payload, "success": new.success,
                        "iterations": new.stats["iterations"], "wall_time_s": new.stats["wall_time_s"],
                        "accuracy": new.accuracy, "verified": new.verified,
                        "method": new.stats.get("dlcc_method", "nlp"),
                        "bracket_kg": new.stats.get("dlcc_bracket_kg")})
        say(f"[direct {kind} {boundary}] N = {N}: {new.payload:.4f} kg ({new.message}, "
            f"{new.stats['wall_time_s']:.1f} s)")
        if not new.success:  # keep the last converged grid, if any
            res = res or new
            break
        if res is not None and res.success:
            change = abs(new.payload - res.payload) / max(abs(res.payload), 1e-12)
        res = new
        # a flexible optimum's replay is never verified (docs/model.md section 6: the undamped
        # drive mode), so its refinement ends once the value settles (K = 20, tf = 0.6 s: 7.0815,
        # 7.0793 kg at N = 80, 160; at N = 320 IPOPT's restoration failed at 7.0793 kg)
        if change is not None and change < rel_tol and (new.verified or kind == "flexible"):
            break
        N *= 2
    stats = dict(res.stats, refinement=history, last_change=change, interrupted=interrupted,
                 converged_in_N=change is not None and change < rel_tol)
    return dataclasses.replace(res, stats=stats)


def seeder(robot, kind: str, optimum: TrajectoryResult, *, stiffness=None, boundary: str = "rest",
           require_tension: bool = False, progress=None):
    """Warm starts for the indirect search from a direct max-payload solution.

    Args:
        robot, kind, stiffness, boundary, require_tension: As in :func:`solve_direct`.
        optimum: The direct ``max_payload`` result (its grid N is reused).
        progress: Message sink, or None.

    Returns:
        ``seed(payload [kg]) -> TrajectoryResult | None``: the direct minimum-effort path at
        that payload, warm-started from ``optimum``, with costates from its multipliers
        (None if IPOPT fails); :meth:`cable_robot.solvers.dlcc.PayloadSearch.run` takes it
        as ``hint_seed``.
    """
    say = progress or (lambda msg: None)

    def seed(payload: float) -> TrajectoryResult | None:
        s = solve_direct(robot, kind, payload=payload, stiffness=stiffness, boundary=boundary,
                         N=int(optimum.stats["N"]), guess=optimum, require_tension=require_tension, progress=progress)
        say(f"[direct {kind} {boundary}] seed at {payload:.4g} kg: {s.status.name} ({s.message}, "
            f"{s.stats['wall_time_s']:.1f} s)")
        return s if s.success else None

    return seed
