"""The open-loop replay (solvers/replay.py): closed forms, an independent integrator, failure."""

import types

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cable_robot.errors import ParameterError
from cable_robot.solvers.replay import TorqueInterpolant, replay, terminal_error

PARAMS = {"m_p": 0.0, "K": np.zeros(1), "beta0": np.zeros(1), "q0": np.zeros(1)}


def _model(rhs, nx=2):
    """A stand-in drive model: x' = rhs(x, tau) with the drive models' six inputs."""
    x, tau = ca.SX.sym("x", nx), ca.SX.sym("tau", 1)
    p = [ca.SX.sym(n) for n in ("m_p", "K", "beta0", "q0")]
    return types.SimpleNamespace(nx=nx, n=1, ode=ca.Function("ode", [x, tau, *p], [rhs(x, tau)]))


def _sampled(fun, t):
    """Node and midpoint values of a torque function."""
    return fun(t)[None, :], fun(0.5 * (t[:-1] + t[1:]))[None, :]


def test_a_quadratic_torque_on_a_point_mass_is_integrated_exactly():
    """q'' = tau(t) = 1 + 2 t - 3 t^2: q is a quartic, which the 5th-order step integrates exactly."""
    t = np.linspace(0.0, 1.0, 7)
    tau, tau_mid = _sampled(lambda s: 1 + 2 * s - 3 * s**2, t)
    rep = replay(_model(lambda x, u: ca.vertcat(x[1], u)), np.array([0.5, -1.0]), PARAMS, t, tau, tau_mid)
    q = 0.5 - rep.t + rep.t**2 / 2 + rep.t**3 / 3 - rep.t**4 / 4
    assert rep.success and rep.t.size == t.size  # one substep per interval suffices
    np.testing.assert_allclose(rep.x[0], q, rtol=0, atol=1e-13)
    np.testing.assert_allclose(rep.tau[0], 1 + 2 * rep.t - 3 * rep.t**2, atol=1e-13)


def test_a_fast_oscillator_on_a_coarse_mesh_is_refined_to_the_closed_form():
    """q'' = -w^2 q with w h = 5: the error control splits the intervals until q = cos(w t)."""
    w = 50.0
    t = np.linspace(0.0, 1.0, 11)
    zero = np.zeros((1, t.size)), np.zeros((1, t.size - 1))
    rep = replay(_model(lambda x, u: ca.vertcat(x[1], -w**2 * x[0] + u)), np.array([1.0, 0.0]), PARAMS, t, *zero)
    assert rep.success and rep.t.size > 20 * t.size, rep.message
    np.testing.assert_allclose(rep.x[0], np.cos(w * rep.t), rtol=0, atol=1e-5)
    assert abs(rep.x[0, -1] - np.cos(w)) < 1e-5


def test_chunks_and_resumed_passes_integrate_as_one_accumulation_from_the_start(monkeypatch):
    """The refinement passes resume at the first refined interval and run in chunks of the
    lengths CHUNKS: bit for bit what one mapaccum over every substep from x0 gives."""
    from cable_robot.solvers import replay as rp

    w = 80.0
    t = np.linspace(0.0, 1.0, 9)
    tau, tau_mid = _sampled(lambda s: np.sin(3 * s), t)
    model = _model(lambda x, u: ca.vertcat(x[1], -w**2 * x[0] + u))
    x0 = np.array([1.0, 0.0])
    monkeypatch.setattr(rp, "CHUNKS", (5, 2, 1))  # many chunks of each length
    rep = replay(model, x0, PARAMS, t, tau, tau_mid)
    assert rep.success and rep.t.size > 10 * t.size
    step = rp._step_function(model)
    dt = np.diff(rep.t)
    subs = np.round(np.diff(t) / np.array([dt[np.searchsorted(rep.t, ti, side="right") - 1] for ti in t[:-1]]))
    k = np.repeat(np.arange(t.size - 1), subs.astype(int))
    j = np.arange(k.size) - np.repeat(np.cumsum(subs.astype(int)) - subs.astype(int), subs.astype(int))
    torque = rp.TorqueInterpolant(t, tau, tau_mid)
    taus = np.concatenate([torque.on_intervals(k, (j + c) / subs[k]) for c in rp._C])
    p = [np.asarray(PARAMS[name], dtype=float) for name in ("m_p", "K", "beta0", "q0")]
    X, _ = step.mapaccum(k.size)(x0, taus, (np.diff(t)[k] / subs[k])[None, :], *p)
    np.testing.assert_array_equal(rep.x[:, 1:], np.asarray(X))


def test_the_replay_of_a_solved_path_matches_an_independent_integrator(robot):
    """The 13 kg rigid path, replayed, against solve_ivp's DOP853 at 1e-12 run interval by
    interval (so that it never steps across a node either)."""
    from cable_robot.solvers.tpbvp import TPBVPSolver

    res = TPBVPSolver(robot, "rigid").solve(13.0)
    model = robot.drive_model("rigid")
    x0, xf, params = robot.boundary_states("rigid", 13.0, robot.drives.array("stiffness"))
    rep = replay(model, x0, params, res.t, res.tau, res.tau_mid)
    torque = TorqueInterpolant(res.t, res.tau, res.tau_mid)
    p = [np.asarray(params[k], float) for k in ("m_p", "K", "beta0", "q0")]
    x = np.asarray(x0, float)[:model.nx]
    for a, b in zip(res.t[:-1], res.t[1:]):
        sol = solve_ivp(lambda s, y: np.asarray(model.ode(y, torque(min(s, b - 1e-15)), *p)).ravel(), (a, b), x,
                        method="DOP853", rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
    assert rep.success
    assert np.max(np.abs(rep.x[:, -1] - x)) < 1e-7
    assert terminal_error(rep, xf) == pytest.approx(res.accuracy, rel=1e-6)


def test_a_state_that_escapes_ends_the_replay_unsuccessful_with_finite_states():
    """q' = q^2 from q = 1 leaves to infinity at t = 1: no substep count can follow it."""
    t = np.linspace(0.0, 2.0, 9)
    zero = np.zeros((1, t.size)), np.zeros((1, t.size - 1))
    rep = replay(_model(lambda x, u: x**2 + u, nx=1), np.array([1.0]), PARAMS, t, *zero, max_substeps=64)
    assert not rep.success and "more than 64 substeps" in rep.message
    assert np.all(np.isfinite(rep.x)) and rep.t.size == rep.x.shape[1] and rep.t[-1] < 2.0
    assert terminal_error(rep, np.array([0.0])) == float("inf")


def test_tolerances_must_be_positive():
    t = np.linspace(0.0, 1.0, 3)
    with pytest.raises(ParameterError, match="tolerances must be > 0"):
        replay(_model(lambda x, u: ca.vertcat(x[1], u)), np.zeros(2), PARAMS, t, np.zeros((1, 3)), np.zeros((1, 2)),
               rtol=0.0)


def test_the_generated_c_step_replays_as_the_virtual_machine_does(robot):
    """replay's compiled Dormand-Prince step (the parametric model, theta as an input) against
    the robot's own model.ode in CasADi's virtual machine, on the 13 kg K = 20 path."""
    from cable_robot.solvers.replay import compiled_step
    from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver

    res = TPBVPSolver(robot, "flexible", TPBVPOptions(tension=False)).solve(13.0, 20.0)
    model = robot.drive_model("flexible")
    x0, xf, params = robot.boundary_states("flexible", 13.0, np.full(robot.n, 20.0))
    step = compiled_step(robot.parametric_drive_model("flexible"), robot.theta())
    assert step is not None and step[0].is_a("External")
    vm = replay(model, x0, params, res.t, res.tau, res.tau_mid)
    c = replay(model, x0, params, res.t, res.tau, res.tau_mid, step=step)
    assert vm.success and c.success and c.t.size == vm.t.size
    assert np.max(np.abs(c.x - vm.x)) < 1e-10 * max(1.0, np.max(np.abs(vm.x)))
    assert terminal_error(c, xf) == pytest.approx(res.accuracy, rel=1e-6)
    assert compiled_step(robot.drive_model("flexible"), robot.theta()) is None  # no theta: no shared code
