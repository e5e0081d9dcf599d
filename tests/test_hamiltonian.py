"""Costate machinery of the indirect method (docs/model.md section 4, paper Eqs. 10-17).

Three independent checks of :mod:`cable_robot.solvers.hamiltonian`:

1. A toy drive model with a closed-form optimum: a point mass m hanging on one vertical
   cable over a pulley of radius r (z up), z'' = tau / (r m) - g. With W = 0, R = 1 and
   rest-to-rest boundary conditions z(0) = 0, z(T) = d, Pontryagin gives

       H = tau^2 / 2 + psi1 v + psi2 (tau / (r m) - g),   tau = -psi2 / (r m),
       psi1' = -dH/dz = 0,   psi2' = -dH/dv = -psi1,

   so tau is linear in t and z is the cubic rest-to-rest path:

       z = d (3 s^2 - 2 s^3), s = t / T,   tau = r m (g + 6 d / T^2 (1 - 2 s)),
       psi2 = -r m tau,   psi1 = -12 d r^2 m^2 / T^3,
       J0 = (r m)^2 / 2 (g^2 T + 12 d^2 / T^3).

   The Hamiltonian system built by AD, solved with scipy's solve_bvp through
   :class:`cable_robot.solvers.evaluator.MeshEvaluator`, must reproduce all of it. The solution is a
   cubic (states) and a line (costates), which solve_bvp's cubic collocation represents
   exactly, so the only error is roundoff: the tolerance is 1e-9 (scaled). With a constant
   upper torque bound U below the unconstrained peak, the costates stay linear
   (the bound does not depend on the state), so the optimum is tau = min(U, a - b t) with
   a, b fixed by v(T) = 0 and z(T) = d; this is solved to machine precision with fsolve
   and compared too.

2. The default robot: the ``"minimized"`` (dH*/dx) and ``"paper"`` (dH/dx at fixed tau)
   costates agree where no bound is active, and where the speed-dependent upper bound
   U+(x) is active they differ by exactly the multiplier term -R (U - tau_u) dU/dx
   (envelope argument: dH*/dx = dH/dx + dH/dtau dtau*/dx, dH/dtau = R (tau* - tau_u)),
   with dU/dx by finite differences of the bound function.

3. The control law tau = -R^-1 (df/dtau)^T psi (bounds off) against df/dtau from the NumPy
   reference model (f is affine in tau, so df/dtau[:, i] = f(x, e_i) - f(x, 0) exactly);
   for the flexible model df/dtau = [0; 0; 0; I / j'].
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_bvp
from scipy.optimize import fsolve

from cable_robot.drives import DriveModel
from cable_robot.solvers.evaluator import MeshEvaluator
from cable_robot.solvers.hamiltonian import ParamLayout, build_hamiltonian, build_hold_hamiltonian

# ---- toy model: a point mass on one vertical cable -------------------------------------
G0 = 9.81  # [m/s^2]
RADIUS = 0.05  # [m]
MASS = 2.0  # [kg]
DIST = 0.3  # [m]
TF = 1.0  # [s]


def toy_model(upper: float = 1e6) -> DriveModel:
    """DriveModel of z'' = tau / (r m) - g (z up), x = [z, v], with m = m_p.

    Bounds: a constant upper bound ``upper`` and lower bound 0 (pull-only) or -upper.
    """
    x = ca.SX.sym("x", 2)
    tau = ca.SX.sym("tau", 1)
    m_p = ca.SX.sym("m_p")
    K, beta0, q0 = ca.SX.sym("K", 1), ca.SX.sym("beta0", 1), ca.SX.sym("q0", 1)
    pull_only = ca.SX.sym("pull_only")
    args = [x, tau, m_p, K, beta0, q0]
    xdot = ca.vertcat(x[1], tau / (RADIUS * m_p) - G0)
    up = ca.DM([upper])
    lo = (1 - pull_only) * (-up)
    return DriveModel(
        kind="toy", nx=2, n=1,
        ode=ca.Function("toy_ode", args, [xdot]),
        ode_tension=ca.Function("toy_ode_tension", args, [xdot, tau / RADIUS]),
        tension=ca.Function("toy_tension", args, [tau / RADIUS]),
        motor_speed=ca.Function("toy_motor_speed", [x], [x[1] / RADIUS]),
        bounds=ca.Function("toy_bounds", [x, pull_only], [up, lo]),
        energy=ca.Function("toy_energy", [x, m_p, K, beta0, q0], [0.5 * m_p * x[1] ** 2]),
        gravity=True, include_jdot=False,
    )


def toy_closed_form(t):
    """States, torque and costates of the unconstrained optimum (module docstring)."""
    s = t / TF
    rm = RADIUS * MASS
    z = DIST * (3 * s**2 - 2 * s**3)
    v = 6 * DIST / TF * (s - s**2)
    tau = rm * (G0 + 6 * DIST / TF**2 * (1 - 2 * s))
    psi2 = -rm * tau
    psi1 = np.full_like(t, -12 * DIST * rm**2 / TF**3)
    return np.vstack([z, v, psi1, psi2]), tau


TOY_COST = (RADIUS * MASS) ** 2 / 2 * (G0**2 * TF + 12 * DIST**2 / TF**3)


def _scaled_err(actual, expected):
    return np.max(np.abs(actual - expected) / np.maximum(1.0, np.abs(expected)))


def _solve_toy(system, *, bounds_on: float, smoothing: float = 0.0, nodes: int = 11,
               max_nodes: int = 20000):
    ev = MeshEvaluator(system, "vm").at(system.layout.pack(m_p=MASS, K=1.0, beta0=0.0, q0=0.0,
                                                           bounds_on=bounds_on, smoothing=smoothing))

    def bc(ya, yb):
        return np.array([ya[0], ya[1], yb[0] - DIST, yb[1]])

    t = np.linspace(0.0, TF, nodes)
    # unconstrained: from zero (the problem is linear); constrained: warm start from the
    # unconstrained optimum (at psi = 0 every torque is clipped to 0 and Newton is singular)
    y0 = np.zeros((4, nodes)) if not bounds_on else toy_closed_form(t)[0]
    sol = solve_bvp(ev.fun, bc, t, y0, fun_jac=ev.fun_jac, tol=1e-8, bc_tol=1e-10,
                    max_nodes=max_nodes)
    return ev, sol, bc


def _cost(ev, sol, n: int = 20001):
    """J0 = integral of tau^2 / 2 by composite Simpson on a fine grid (W = 0, R = 1)."""
    t = np.linspace(0.0, TF, n)
    tau = ev.control(sol.sol(t))["tau"][0]
    f = 0.5 * tau**2
    h = t[1] - t[0]
    return h / 3 * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum())


@pytest.mark.parametrize("costate", ["minimized", "paper"])
def test_toy_unconstrained_matches_closed_form(costate):
    system = build_hamiltonian(toy_model(), costate=costate)
    ev, sol, bc = _solve_toy(system, bounds_on=0.0)
    assert sol.status == 0, sol.message
    t = np.linspace(0.0, TF, 101)
    y = sol.sol(t)
    y_ref, tau_ref = toy_closed_form(t)
    assert _scaled_err(y, y_ref) < 1e-9, np.abs(y - y_ref).max(axis=1)
    # costates are O(0.1): compare them relative to their own scale too
    psi_scale = np.abs(y_ref[2:]).max(axis=1, keepdims=True)
    assert np.max(np.abs(y[2:] - y_ref[2:]) / psi_scale) < 1e-8
    tau = ev.control(y)["tau"][0]
    assert np.max(np.abs(tau - tau_ref)) / tau_ref.max() < 1e-9
    # also at the collocation nodes themselves
    y_ref_nodes, _ = toy_closed_form(sol.x)
    assert _scaled_err(sol.y, y_ref_nodes) < 1e-9
    assert np.max(np.abs(bc(sol.y[:, 0], sol.y[:, -1]))) < 1e-10
    assert _cost(ev, sol) == pytest.approx(TOY_COST, rel=1e-9)
    # Hamiltonian is constant along an autonomous optimum
    H = np.asarray(system.hamiltonian.map(y.shape[1])(y, ev.p)[0]).ravel()
    assert np.ptp(H) < 1e-9 * max(1.0, np.abs(H).max())


def _constrained_reference(U):
    """(a, b) of tau = min(U, a - b t) meeting v(T) = 0 and z(T) = d (module docstring)."""
    rm, T = RADIUS * MASS, TF

    def eqs(ab):
        a, b = ab
        t1 = np.clip((a - U) / b, 0.0, T)
        i1 = U * t1 + a * (T - t1) - b * (T**2 - t1**2) / 2  # integral of tau
        i2 = (U * (T * t1 - t1**2 / 2) + a * T * (T - t1) - (a + b * T) * (T**2 - t1**2) / 2
              + b * (T**3 - t1**3) / 3)  # integral of (T - t) tau
        return [i1 - rm * G0 * T, i2 - rm * (DIST + G0 * T**2 / 2)]

    a0, b0 = rm * (G0 + 6 * DIST / T**2), rm * 12 * DIST / T**3
    ab, info, ier, msg = fsolve(eqs, [a0, b0], xtol=1e-12, full_output=True)
    assert ier == 1, msg
    assert np.max(np.abs(eqs(ab))) < 1e-13
    return ab


@pytest.mark.parametrize("costate", ["minimized", "paper"])
def test_toy_with_active_upper_bound(costate):
    _, tau_free = toy_closed_form(np.linspace(0.0, TF, 201))
    peak = tau_free.max()
    U = RADIUS * MASS * (G0 + 1.0)  # below the unconstrained peak r m (g + 1.8)
    assert U < 0.95 * peak
    system = build_hamiltonian(toy_model(upper=U), costate=costate)
    ev, sol, bc = _solve_toy(system, bounds_on=1.0, smoothing=0.0)
    assert sol.status == 0, sol.message
    assert np.max(np.abs(bc(sol.y[:, 0], sol.y[:, -1]))) < 1e-10

    t = np.linspace(0.0, TF, 2001)
    y = sol.sol(t)
    ctrl = ev.control(y)
    tau = ctrl["tau"][0]
    assert np.all(ctrl["upper"] == U)
    assert tau.max() <= U  # the exact clip (smoothing 0) never exceeds the bound
    assert np.mean(tau == U) > 0.05  # ... and the bound really is active on an arc
    assert np.all(tau >= 0.0)

    # semi-closed-form constrained optimum: costates still linear, tau = min(U, a - b t)
    a, b = _constrained_reference(U)
    tau_ref = np.minimum(U, a - b * t)
    assert np.max(np.abs(tau - tau_ref)) / U < 1e-7
    rm = RADIUS * MASS
    psi_ref = np.vstack([np.full_like(t, -rm * b), -rm * (a - b * t)])
    assert np.max(np.abs(y[2:] - psi_ref)) / np.abs(psi_ref).max() < 1e-7

    cost = _cost(ev, sol)
    assert cost > TOY_COST * (1 + 1e-4)
    T = TF
    t1 = (a - U) / b
    cost_ref = 0.5 * (U**2 * t1 + ((a - b * t1) ** 3 - (a - b * T) ** 3) / (3 * b))
    assert cost == pytest.approx(cost_ref, rel=1e-8)


# ---- default robot ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def systems(robot):
    """Both costate variants of both drive models (VM only, cheap to build)."""
    return {(kind, c): build_hamiltonian(robot.drive_model(kind), costate=c)
            for kind in ("rigid", "flexible") for c in ("minimized", "paper")}


@pytest.fixture(scope="module")
def reference(robot):
    from cable_robot.reference import NumericReference

    return NumericReference(robot)


PAYLOAD, STIFFNESS = 8.0, 20.0


def _params(robot, kind):
    """(x0, xf, params) of the task with PAYLOAD and STIFFNESS."""
    return robot.boundary_states(kind, PAYLOAD, np.full(robot.n, STIFFNESS))


def _random_state(robot, kind, x0, xf, rng):
    """A state between the task's end states, with velocities in [-0.5, 0.5]."""
    s = rng.uniform(0.0, 1.0)
    x = (1 - s) * x0 + s * xf
    m = robot.kinematics.nx
    x[m:2 * m] = rng.uniform(-0.5, 0.5, m)
    if kind == "flexible":
        n = robot.n
        x[2 * m:2 * m + n] += rng.normal(0.0, 0.01, n)
        x[2 * m + n:] = rng.uniform(-20.0, 20.0, n)  # motor speeds [rad/s]
    return x


def _control_matrix(ref, kind, x, params):
    """B = df/dtau from the NumPy reference (exact: f is affine in tau)."""
    n = ref.n
    if kind == "rigid":
        f = lambda tau: ref.rigid_ode(x, tau, float(params["m_p"]))  # noqa: E731
    else:
        f = lambda tau: ref.flexible_ode(x, tau, float(params["m_p"]), params["K"],  # noqa: E731
                                         params["beta0"], params["q0"])
    f0 = f(np.zeros(n))
    return np.column_stack([f(np.eye(n)[i]) - f0 for i in range(n)])


def _psi_for_torque(B, R, tau_target):
    """A costate with -R^-1 B^T psi = tau_target (least-norm; B has full column rank)."""
    return np.linalg.lstsq(B.T, -R * tau_target, rcond=None)[0]


def _eval(system, y, p):
    ydot = np.asarray(system.rhs(y, p)).ravel()
    tau, up, lo, tau_u = (np.asarray(v).ravel() for v in system.control(y, p))
    return ydot, tau, up, lo, tau_u


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_costates_agree_without_active_bounds(robot, systems, reference, kind):
    x0, xf, params = _params(robot, kind)
    layout = systems[(kind, "minimized")].layout
    rng = np.random.default_rng(11)
    nx = layout.nx
    for bounds_on in (0.0, 1.0):
        p = layout.pack(**params, W=rng.uniform(0.0, 2.0, nx), R=rng.uniform(0.5, 2.0, layout.n),
                        bounds_on=bounds_on)
        for _ in range(5):
            x = _random_state(robot, kind, x0, xf, rng)
            psi = rng.normal(0.0, 1.0, nx) if bounds_on == 0 else None
            if psi is None:  # interior point of [lower, upper]: tau_u in (0.1, 0.9) U+
                up = np.asarray(systems[(kind, "minimized")].control(np.r_[x, np.zeros(nx)], p)[1]).ravel()
                B = _control_matrix(reference, kind, x, params)
                Rv = layout.unpack(p)["R"]
                psi = _psi_for_torque(B, Rv, rng.uniform(0.1, 0.9, layout.n) * up)
            y = np.r_[x, psi]
            a, tau_a, up, lo, _ = _eval(systems[(kind, "minimized")], y, p)
            b, tau_b, _, _, _ = _eval(systems[(kind, "paper")], y, p)
            if bounds_on:
                assert np.all((tau_a > lo) & (tau_a < up))
            np.testing.assert_array_equal(tau_a, tau_b)
            scale = np.maximum(1.0, np.abs(b))
            assert np.max(np.abs(a - b) / scale) < 1e-10, np.abs(a - b).max()


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_costates_differ_by_multiplier_term_on_active_upper_bound(robot, systems, reference, kind):
    x0, xf, params = _params(robot, kind)
    sys_min, sys_pap = systems[(kind, "minimized")], systems[(kind, "paper")]
    layout = sys_min.layout
    nx, n = layout.nx, layout.n
    rng = np.random.default_rng(5)
    Rv = rng.uniform(0.5, 2.0, n)
    p = layout.pack(**params, W=rng.uniform(0.0, 1.0, nx), R=Rv, bounds_on=1.0, smoothing=0.0)
    pull_only = float(layout.unpack(p)["pull_only"][0])
    x = _random_state(robot, kind, x0, xf, rng)
    up = np.asarray(sys_min.control(np.r_[x, np.zeros(nx)], p)[1]).ravel()
    assert np.all(up > 0.5)
    # cables 0, 2, 4 far above U+ (large psi), cables 1, 3, 5 strictly inside
    target = np.where(np.arange(n) % 2 == 0, 3.0 * up, 0.5 * up)
    B = _control_matrix(reference, kind, x, params)
    psi = _psi_for_torque(B, Rv, target)
    y = np.r_[x, psi]
    a, tau, up_a, lo, tau_u = _eval(sys_min, y, p)
    b, tau_b, _, _, _ = _eval(sys_pap, y, p)
    np.testing.assert_allclose(tau_u, target, rtol=1e-9)
    active = tau_u > up_a
    assert active.tolist() == [True, False] * (n // 2)
    np.testing.assert_array_equal(tau[active], up_a[active])
    np.testing.assert_array_equal(tau, tau_b)
    # state equations are identical, costate equations are not
    np.testing.assert_array_equal(a[:nx], b[:nx])
    diff = a[nx:] - b[nx:]
    assert np.max(np.abs(diff)) > 1e-3

    # expected difference: -sum_i R_i (U_i - tau_u_i) dU_i/dx over the active cables,
    # dU/dx by central differences of the bound function (U is affine in the motor speed;
    # for the rigid model it depends on X through J(X), smoothly)
    h = 1e-6
    dU = np.empty((n, nx))
    for j in range(nx):
        e = np.zeros(nx)
        e[j] = h
        up_p = np.asarray(sys_min.model.bounds(x + e, pull_only)[0]).ravel()
        up_m = np.asarray(sys_min.model.bounds(x - e, pull_only)[0]).ravel()
        dU[:, j] = (up_p - up_m) / (2 * h)
    expected = -((Rv * (up_a - tau_u))[active] @ dU[active])
    scale = np.max(np.abs(expected))
    # FD error of dU: h^2 |U'''| / 6 + eps |U| / h ~ 1e-10 (|U| ~ 3 N m); times
    # R (tau_u - U) ~ 20 -> ~1e-8 absolute, against differences of order |expected| ~ 0.1
    np.testing.assert_allclose(diff, expected, rtol=0, atol=1e-6 * max(1.0, scale))
    if kind == "flexible":
        # U+ = tau_s - tau_s / omega_m * beta'd: only the beta'd costates differ
        m = robot.kinematics.nx
        assert np.all(diff[:2 * m + n] == 0.0)
        tau_s = robot.drives.array("stall_torque")
        w_m = robot.drives.array("no_load_speed")
        exact = np.where(active, Rv * (up_a - tau_u) * tau_s / w_m, 0.0)
        np.testing.assert_allclose(diff[2 * m + n:], exact, rtol=1e-9, atol=1e-13)


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_control_law_without_bounds(robot, systems, reference, kind):
    x0, xf, params = _params(robot, kind)
    system = systems[(kind, "minimized")]
    layout = system.layout
    nx, n = layout.nx, layout.n
    rng = np.random.default_rng(3)
    for _ in range(4):
        Rv = rng.uniform(0.2, 5.0, n)
        p = layout.pack(**params, R=Rv, bounds_on=0.0)
        x = _random_state(robot, kind, x0, xf, rng)
        psi = rng.normal(0.0, 1.0, nx) * 10 ** rng.uniform(-2, 2, nx)
        y = np.r_[x, psi]
        _, tau, _, _, tau_u = _eval(system, y, p)
        B = _control_matrix(reference, kind, x, params)
        if kind == "flexible":
            m = robot.kinematics.nx
            B_exact = np.zeros((nx, n))
            B_exact[2 * m + n:] = np.diag(1.0 / robot.drives.array("motor_inertia"))
            np.testing.assert_allclose(B, B_exact, rtol=1e-9, atol=1e-9)
            B = B_exact
        expected = -(B.T @ psi) / Rv
        np.testing.assert_allclose(tau, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
        np.testing.assert_array_equal(tau, tau_u)  # bounds off: no clip


# ---- parameter layout -----------------------------------------------------------------------
def test_param_layout_round_trip():
    layout = ParamLayout(nx=24, n=6)
    # m_p, K/beta0/q0, W, R, 3 switches, R_rate, T_min/T_max/T_max_on, barrier/relax/cap, twist damping,
    # the torque barrier's lever arm
    assert layout.size == 1 + 6 * 3 + 24 + 6 + 3 + 6 + 6 * 3 + 3 + 6 + 1
    sl = layout.slices()
    assert sl["m_p"] == slice(0, 1) and sl["twist_damping"] == slice(layout.size - 7, layout.size - 1)
    assert sl["torque_barrier"] == slice(layout.size - 1, layout.size)
    rng = np.random.default_rng(0)
    vals = {"m_p": 12.5, "K": rng.uniform(1, 30, 6), "beta0": rng.normal(size=6),
            "q0": rng.uniform(1, 2, 6), "W": rng.uniform(0, 1, 24), "R": rng.uniform(0.1, 3, 6),
            "pull_only": 0.0, "bounds_on": 1.0, "smoothing": 0.25, "R_rate": rng.uniform(1e-4, 1e-2, 6),
            "T_min": rng.uniform(0, 5, 6), "T_max": rng.uniform(100, 200, 6), "T_max_on": np.ones(6),
            "barrier": 0.01, "barrier_relax": 0.1, "barrier_cap": 10.0, "twist_damping": rng.uniform(0, 1, 6),
            "torque_barrier": 0.05}
    p = layout.pack(**vals)
    assert p.shape == (layout.size,)
    out = layout.unpack(p)
    assert set(out) == set(vals) | {"theta"} and out["theta"].size == 0  # a specialised system has none
    with_theta = ParamLayout(nx=24, n=6, n_theta=79)
    th = rng.normal(size=79)
    assert np.array_equal(with_theta.unpack(with_theta.pack(**vals, theta=th))["theta"], th)
    with pytest.raises(ValueError, match="theta must have 79 entries"):
        with_theta.pack(**vals)
    for k, v in vals.items():
        np.testing.assert_array_equal(out[k], np.atleast_1d(v), err_msg=k)
    # defaults: W = 0, R = 1, pull-only, bounds on, exact clip; scalars broadcast
    d = layout.unpack(layout.pack(m_p=1.0, K=5.0, beta0=0.0, q0=1.0))
    np.testing.assert_array_equal(d["W"], np.zeros(24))
    np.testing.assert_array_equal(d["R"], np.ones(6))
    np.testing.assert_array_equal(d["K"], np.full(6, 5.0))
    assert (d["pull_only"][0], d["bounds_on"][0], d["smoothing"][0]) == (1.0, 1.0, 0.0)
    np.testing.assert_array_equal(d["R_rate"], np.full(6, 1e-3))
    np.testing.assert_array_equal(d["twist_damping"], np.zeros(6))  # the paper's cost: no drive-mode damping


@pytest.mark.parametrize("w", [-1.0, np.nan, [1, 1, 1, np.inf, 1, 1]])
def test_param_layout_rejects_a_negative_or_infinite_drive_damping(w):
    with pytest.raises(ValueError, match="drive-mode damping weights must be finite and >= 0"):
        ParamLayout(nx=24, n=6).pack(m_p=1.0, K=5.0, beta0=0.0, q0=1.0, twist_damping=w)


@pytest.mark.parametrize("boundary", ["rest", "hold"])
def test_the_drive_mode_damping_adds_its_weighted_twist_rate_to_the_running_cost(robot, systems, reference, boundary):
    """L(w) - L(0) = 1/2 sum w_i (beta'd_i - betad_i)^2 with betad = -J Xd / r from the NumPy reference
    (docs/model.md §4.2); the rigid model has no spring and its cost does not change."""
    x0, xf, params = _params(robot, "flexible")
    system = systems[("flexible", "minimized")] if boundary == "rest" else build_hold_hamiltonian(
        robot.drive_model("flexible"))
    layout, n, m = system.layout, robot.n, robot.kinematics.nx
    rng = np.random.default_rng(3)
    w = rng.uniform(0.1, 2.0, n)
    r = robot.drives.array("pulley_radius")
    for _ in range(3):
        x = _random_state(robot, "flexible", x0, xf, rng)
        xa = x if boundary == "rest" else np.r_[x, rng.uniform(0.5, 1.5, n)]  # hold: commanded torques too
        y = np.r_[xa, rng.normal(0.0, 0.1, xa.size)]
        L = [float(system.hamiltonian(y, layout.pack(**params, twist_damping=v, barrier=0.0))[1])
             for v in (w, 0.0)]
        betad = -reference.jacobian(x[:m]) @ x[m:2 * m] / r
        twist = x[2 * m + n:] - betad
        assert L[0] - L[1] == pytest.approx(0.5 * np.sum(w * twist**2), rel=1e-9)
    rigid = systems[("rigid", "minimized")]
    xr, _, pr = _params(robot, "rigid")
    yr = np.r_[xr, rng.normal(0.0, 0.1, xr.size)]
    assert float(rigid.hamiltonian(yr, rigid.layout.pack(**pr, twist_damping=w))[1]) == \
        float(rigid.hamiltonian(yr, rigid.layout.pack(**pr))[1])


@pytest.mark.parametrize("R", [0.0, -1.0, [1, 1, 1, 0, 1, 1], [1, 1, 1, 1, 1, -0.1]])
def test_param_layout_rejects_nonpositive_R(R):
    layout = ParamLayout(nx=12, n=6)
    with pytest.raises(ValueError, match="R must be > 0"):
        layout.pack(m_p=1.0, K=5.0, beta0=0.0, q0=1.0, R=R)


def test_param_layout_rejects_wrong_length():
    layout = ParamLayout(nx=12, n=6)
    with pytest.raises(ValueError):
        layout.pack(m_p=1.0, K=np.ones(5), beta0=0.0, q0=1.0)


def test_unknown_costate_rejected():
    with pytest.raises(ValueError, match="costate"):
        build_hamiltonian(toy_model(), costate="adjoint")


def test_smoothed_clip_stays_inside_the_motor_line():
    """smooth_clip is admissible for every eps > 0 (so a smoothed solution is a carried payload),
    tends to the exact clip as eps -> 0, and is the exact clip at eps = 0."""
    import casadi as ca

    from cable_robot.solvers.hamiltonian import smooth_clip

    a, lo, up, e = (ca.SX.sym(n) for n in ("a", "lo", "up", "e"))
    f = ca.Function("clip", [a, lo, up, e], [smooth_clip(a, lo, up, e)])
    rng = np.random.default_rng(0)
    A = rng.uniform(-6, 6, 2000)
    L = rng.uniform(-3, 0.5, 2000)
    U = L + rng.uniform(0.1, 4, 2000)
    exact = np.clip(A, L, U)
    for eps in (0.1, 0.01, 1e-3):
        v = np.asarray(f(A, L, U, eps)).ravel()
        assert np.all(v <= U) and np.all(v >= L)
        assert np.max(np.abs(v - exact)) <= eps
    assert np.array_equal(np.asarray(f(A, L, U, 0.0)).ravel(), exact)


def test_inverse_smoothed_clip_gives_back_the_torque():
    """The hold end conditions command a torque whose smoothed clip is exactly the holding torque."""
    import casadi as ca

    from cable_robot.errors import ParameterError
    from cable_robot.solvers.hamiltonian import inverse_smooth_clip, smooth_clip

    a, lo, up, e = (ca.SX.sym(n) for n in ("a", "lo", "up", "e"))
    f = ca.Function("clip", [a, lo, up, e], [smooth_clip(a, lo, up, e)])
    rng = np.random.default_rng(1)
    L = rng.uniform(-1, 0, 500)
    U = L + rng.uniform(0.5, 3, 500)
    for eps in (0.2, 0.05, 1e-3):
        V = L + 0.5 * eps + (U - L - 0.5 * eps) * rng.uniform(0.001, 0.999, 500)
        A = inverse_smooth_clip(V, L, U, eps)
        assert np.allclose(np.asarray(f(A, L, U, eps)).ravel(), V, atol=1e-9)
    assert np.array_equal(inverse_smooth_clip(V, L, U, 0.0), V)
    with pytest.raises(ParameterError):
        inverse_smooth_clip(U + 0.1, L, U, 0.05)  # above the line: nothing commands it
