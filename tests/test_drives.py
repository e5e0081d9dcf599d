"""The drive models' state equations (cable_robot/drives.py, docs/model.md sections 2-3)."""

import numpy as np
import pytest

import casadi as ca

from cable_robot.drives import build_drive_model, spd_solve
from cable_robot.errors import ParameterError


def _eval(f, *args):
    return [np.asarray(v).ravel() for v in (f(*args) if f.n_out() > 1 else [f(*args)])]


def test_rigid_model_rests_under_the_holding_torques(robot):
    """At rest, tau = r T_s gives zero acceleration, and the tension is the static one."""
    m = robot.drive_model("rigid")
    assert (m.kind, m.nx, m.n) == ("rigid", 12, 6)
    X = np.asarray(robot.task.x0)
    x = np.r_[X, np.zeros(6)]
    tau = robot.holding_torques(X, 13.0)
    _, _, params = robot.boundary_states("rigid", 13.0)
    args = (params["m_p"], params["K"], params["beta0"], params["q0"])
    xdot = np.asarray(m.ode(x, tau, *args)).ravel()
    np.testing.assert_allclose(xdot, 0.0, atol=1e-9)
    T = np.asarray(m.tension(x, tau, *args)).ravel()
    np.testing.assert_allclose(T, robot.static_tensions(X, 13.0), rtol=1e-9)


def test_flexible_model_rests_with_the_springs_at_equilibrium(robot):
    """x0 of the flexible `rest` problem is an equilibrium under the holding torques."""
    m = robot.drive_model("flexible")
    assert (m.nx, m.n) == (24, 6)
    x0, xf, params = robot.boundary_states("flexible", 13.0, 20.0)
    args = (params["m_p"], params["K"], params["beta0"], params["q0"])
    for x, X in ((x0, robot.task.x0), (xf, robot.task.xf)):
        tau = robot.holding_torques(X, 13.0)
        np.testing.assert_allclose(np.asarray(m.ode(x, tau, *args)).ravel(), 0.0, atol=1e-8)
        np.testing.assert_allclose(np.asarray(m.tension(x, tau, *args)).ravel(),
                                   robot.static_tensions(X, 13.0), rtol=1e-8)


@pytest.mark.parametrize("parametric", [False, True])
def test_spring_coordinates_invert_and_carry_the_same_state_equation(robot, parametric):
    """z = [X, Xd, sigma, nu] (docs/model.md §4.2): x -> z -> x is the identity, the spring torque
    at rest is the holding one, and dz/dt is the chain rule (dz/dx) dx/dt of the model's own
    state equation, with the same tensions and motor speeds (K = 10,000 N m/rad)."""
    m = robot.parametric_drive_model("flexible") if parametric else robot.drive_model("flexible")
    sc = m.spring
    assert robot.drive_model("rigid").spring is None
    f = sc.ode_tension  # written in z: the drum angle's reference (beta0, q0) drops out
    ins = f.sx_in()
    for name in ("beta0", "q0"):
        assert not any(ca.depends_on(o, ins[f.index_in(name)]) for o in f.call(ins)), name
    extra = [robot.theta()] if parametric else []
    K = np.full(robot.n, 1e4)
    x0, _, params = robot.boundary_states("flexible", 13.0, K)
    b0, q0 = params["beta0"], params["q0"]
    rng = np.random.default_rng(7)
    x = np.asarray(x0, float) + 1e-3 * rng.standard_normal(m.nx)
    tau = robot.holding_torques(robot.task.x0, 13.0) + 0.1 * rng.standard_normal(robot.n)
    z = np.asarray(sc.to_z(x, K, b0, q0, *extra)).ravel()
    np.testing.assert_allclose(np.asarray(sc.to_x(z, K, b0, q0, *extra)).ravel(), x, rtol=0, atol=1e-12)
    z_rest = np.asarray(sc.to_z(x0, K, b0, q0, *extra)).ravel()
    np.testing.assert_allclose(z_rest[12:18], robot.holding_torques(robot.task.x0, 13.0), rtol=1e-9)
    np.testing.assert_allclose(z_rest[18:], 0.0, atol=1e-12)
    xs = ca.SX.sym("x", m.nx)
    dz_dx = ca.Function("d", [xs], [ca.jacobian(sc.to_z(xs, K, b0, q0, *extra), xs)])
    xdot, T = (np.asarray(v).ravel() for v in m.ode_tension(x, tau, params["m_p"], K, b0, q0, *extra))
    zdot, Tz, w = (np.asarray(v).ravel() for v in sc.ode_tension(z, tau, params["m_p"], K, b0, q0, *extra))
    chain = np.asarray(dz_dx(x)) @ xdot
    np.testing.assert_allclose(zdot, chain, rtol=1e-7, atol=1e-7 * np.max(np.abs(chain)))
    np.testing.assert_allclose(Tz, T, rtol=1e-8)
    np.testing.assert_allclose(w, np.asarray(m.motor_speed(x, *extra)).ravel(), rtol=1e-12, atol=1e-12)
    upper, lower = (np.asarray(v).ravel() for v in m.bounds(x, 1.0, *extra))
    line = [np.asarray(v).ravel() for v in sc.motor_line(w, 1.0, *extra)]
    np.testing.assert_allclose(line[0], upper, atol=1e-12)
    np.testing.assert_allclose(line[1], lower, atol=1e-12)


def test_bounds_follow_the_motor_line(robot):
    """U+ = tau_s - (tau_s/omega_m) w, U- = -tau_s - ..., and pull-only clips U- at 0."""
    m = robot.drive_model("flexible")
    rng = np.random.default_rng(3)
    x = np.r_[robot.task.x0, rng.normal(size=6) * 0.1, rng.normal(size=6), rng.normal(size=6) * 50]
    w = np.asarray(m.motor_speed(x)).ravel()
    np.testing.assert_allclose(w, x[18:])  # flexible: the motor speed is beta'd
    tau_s, om = robot.drives.array("stall_torque"), robot.drives.array("no_load_speed")
    up, lo = (np.asarray(v).ravel() for v in m.bounds(x, 0.0))
    np.testing.assert_allclose(up, tau_s - tau_s / om * w)
    np.testing.assert_allclose(lo, -tau_s - tau_s / om * w)
    _, lo_pull = (np.asarray(v).ravel() for v in m.bounds(x, 1.0))
    np.testing.assert_allclose(lo_pull, np.maximum(lo, 0.0))


def test_rigid_motor_speed_is_the_drum_speed(robot):
    m = robot.drive_model("rigid")
    Xd = np.array([0.1, -0.2, 0.3, 0.05, -0.02, 0.01])
    x = np.r_[robot.task.x0, Xd]
    J = robot.jacobian(robot.task.x0)
    np.testing.assert_allclose(np.asarray(m.motor_speed(x)).ravel(),
                               -J @ Xd / robot.drives.array("pulley_radius"), rtol=1e-10)


def test_dropping_jdot_changes_only_the_velocity_terms(robot):
    full, paper = robot.drive_model("flexible"), robot.drive_model("flexible", include_jdot=False)
    assert paper.include_jdot is False and full.include_jdot is True
    x0, _, p = robot.boundary_states("flexible", 13.0, 20.0)
    args = (p["m_p"], p["K"], p["beta0"], p["q0"])
    tau = robot.holding_torques(robot.task.x0, 13.0)
    np.testing.assert_allclose(np.asarray(full.ode(x0, tau, *args)), np.asarray(paper.ode(x0, tau, *args)),
                               atol=1e-12)  # at rest Jd Xd = 0
    x = x0.copy()
    x[6:12] = [0.3, 0.2, -0.1, 0.2, 0.1, -0.3]
    assert np.max(np.abs(np.asarray(full.ode(x, tau, *args)) - np.asarray(paper.ode(x, tau, *args)))) > 1e-6


def test_unknown_kind_is_a_parameter_error(robot):
    with pytest.raises(ParameterError, match="'rigid', 'flexible'"):
        build_drive_model("elastic", robot.pin_function, robot.kinematics, robot.drives)
    with pytest.raises(ParameterError, match="kind"):
        robot.drive_model("stiff")


@pytest.mark.parametrize("n, k", [(1, 1), (6, 1), (6, 7)])
def test_spd_solve_matches_a_dense_solve(n, k):
    """The symbolic LDL^T solve of Xdd against NumPy, on ill-scaled SPD matrices like
    D + J^T diag J (platform and motor inertias differ by orders of magnitude)."""
    rng = np.random.default_rng(n * 10 + k)
    M = rng.normal(size=(n, n)) * np.logspace(0, 3, n)
    A = M @ M.T + 1e-2 * np.eye(n)
    b = rng.normal(size=(n, k))
    As, bs = ca.SX.sym("A", n, n), ca.SX.sym("b", n, k)
    x = np.asarray(ca.Function("f", [As, bs], [spd_solve(As, bs)])(A, b))
    ref = np.linalg.solve(A, b)
    # backward stable: the error is a small multiple of cond(A) times the rounding unit
    err = np.max(np.abs(x - ref)) / np.max(np.abs(ref))
    assert err < 100 * np.linalg.cond(A) * np.finfo(float).eps, (err, np.linalg.cond(A))
    np.testing.assert_allclose(A @ x, b, atol=1e-9 * np.max(np.abs(A)) * np.max(np.abs(x)))
    # only the lower triangle is read
    upper_junk = A + np.triu(rng.normal(size=(n, n)), 1)
    np.testing.assert_array_equal(np.asarray(ca.Function("g", [As, bs], [spd_solve(As, bs)])(upper_junk, b)), x)
