"""The native collocation solver against closed forms and against scipy's solve_bvp."""

import numpy as np
import pytest
from scipy.integrate import solve_bvp

from cable_robot.errors import ParameterError
from cable_robot.solvers.bvp.budget import Meter
from cable_robot.solvers.bvp.collocation import (MAX_NODES, SUCCESS, TIME_LIMIT, WORK_LIMIT, CollocationOptions,
                                             solve_collocation)


def _linear(A):
    A = np.asarray(A, dtype=float)
    return (lambda t, y: A @ y), (lambda t, y: np.repeat(A[:, :, None], y.shape[1], axis=2))


def _fix(values, n):
    """Conditions y[:k] = values on one end, for a state of size n."""
    values = np.asarray(values, dtype=float)
    E = np.eye(n)[:values.size]
    return lambda y: (y[:values.size] - values, E)


def test_minimum_energy_double_integrator_is_exact():
    """min 1/2 int u^2, x'' = u, rest to rest over a unit distance in 1 s: u = 6 - 12 t.

    The optimality system is linear with a cubic solution, which the 4th-order
    collocation reproduces to rounding on any mesh.
    """
    # y = [x, v, px, pv]: x' = v, v' = u = -pv, px' = 0, pv' = -px
    fun, jac = _linear([[0, 1, 0, 0], [0, 0, 0, -1], [0, 0, 0, 0], [0, 0, -1, 0]])
    t = np.linspace(0.0, 1.0, 4)
    res = solve_collocation(fun, jac, _fix([0, 0], 4), _fix([1, 0], 4), t, np.zeros((4, 4)))
    assert res.success and res.status == SUCCESS
    tt = np.linspace(0.0, 1.0, 11)
    assert np.allclose(res.sol(tt)[0], 3 * tt**2 - 2 * tt**3, atol=1e-12)
    assert np.allclose(-res.sol(tt)[3], 6 - 12 * tt, atol=1e-11)  # u = -pv
    assert res.max_bc_residual < 1e-12


def test_boundary_layer_meets_the_closed_form_like_solve_bvp():
    """y'' = k^2 y, y(0) = 0, y(1) = 1: y = sinh(kt) / sinh(k), a boundary layer of width 1/k."""
    k = 30.0
    fun, jac = _linear([[0, 1], [k * k, 0]])
    t = np.linspace(0.0, 1.0, 5)
    res = solve_collocation(fun, jac, _fix([0], 2), _fix([1], 2), t, np.zeros((2, 5)), CollocationOptions(tol=1e-6))
    ref = solve_bvp(fun, lambda a, b: np.r_[a[0], b[0] - 1], t, np.zeros((2, 5)), tol=1e-6)
    tt = np.linspace(0.0, 1.0, 201)
    exact = np.sinh(k * tt) / np.sinh(k)
    assert res.success and ref.status == 0
    assert np.max(np.abs(res.sol(tt)[0] - exact)) < 1e-7
    assert np.max(np.abs(res.sol(tt)[0] - ref.sol(tt)[0])) < 1e-7
    assert np.max(res.rms_residuals) <= 1e-6
    assert 0.8 * ref.x.size <= res.x.size <= 1.3 * ref.x.size  # same error control, a similar mesh
    assert np.mean(np.diff(res.x)[-10:]) < np.mean(np.diff(res.x)[:10])


def test_nonlinear_bratu_problem_agrees_with_solve_bvp():
    """y'' + e^y = 0, y(0) = y(1) = 0 (the lower of its two solutions)."""
    fun = lambda t, y: np.vstack([y[1], -np.exp(y[0])])  # noqa: E731

    def jac(t, y):
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1] = 1.0
        J[1, 0] = -np.exp(y[0])
        return J

    t = np.linspace(0.0, 1.0, 6)
    y0 = np.zeros((2, 6))
    res = solve_collocation(fun, jac, _fix([0], 2), _fix([0], 2), t, y0, CollocationOptions(tol=1e-8))
    ref = solve_bvp(fun, lambda a, b: np.r_[a[0], b[0]], t, y0, tol=1e-8, fun_jac=jac)
    tt = np.linspace(0.0, 1.0, 51)
    assert res.success and ref.status == 0
    assert np.max(np.abs(res.sol(tt) - ref.sol(tt))) < 1e-8
    # the lower branch has y(1/2) = 0.1405 (about 0.140539)
    assert res.sol(0.5)[0] == pytest.approx(0.140539, abs=1e-4)


def test_a_warm_start_on_an_overfine_mesh_sheds_nodes():
    fun, jac = _linear([[0, 1, 0, 0], [0, 0, 0, -1], [0, 0, 0, 0], [0, 0, -1, 0]])
    t = np.linspace(0.0, 1.0, 400)
    y = np.zeros((4, t.size))
    res = solve_collocation(fun, jac, _fix([0, 0], 4), _fix([1, 0], 4), t, y)
    assert res.success and res.nodes_removed > 0 and res.x.size < 300


def test_the_node_cap_stops_refinement():
    k = 60.0
    fun, jac = _linear([[0, 1], [k * k, 0]])
    t = np.linspace(0.0, 1.0, 5)
    res = solve_collocation(fun, jac, _fix([0], 2), _fix([1], 2), t, np.zeros((2, 5)),
                            CollocationOptions(tol=1e-8, max_nodes=40))
    assert res.status == MAX_NODES and not res.success and res.x.size <= 40


@pytest.mark.parametrize("cap", ["work", "time"])
def test_a_cap_returns_the_last_iterate_with_a_status(cap):
    k = 30.0
    f, j = _linear([[0, 1], [k * k, 0]])
    meter = Meter(max_evaluations=300 if cap == "work" else None, time_limit=None)
    calls = {"n": 0}

    def fun(t, y):
        calls["n"] += 1
        if cap == "time" and calls["n"] > 12:
            from cable_robot.solvers.bvp.budget import TimeLimitReached
            raise TimeLimitReached("test clock")
        meter.charge(y.shape[1])
        return f(t, y)

    t = np.linspace(0.0, 1.0, 5)
    res = solve_collocation(fun, j, _fix([0], 2), _fix([1], 2), t, np.zeros((2, 5)), CollocationOptions(tol=1e-8))
    assert res.status == (WORK_LIMIT if cap == "work" else TIME_LIMIT) and not res.success
    assert res.passes >= 2 and res.x.size > 5  # progress made before the cap is kept
    assert res.y.shape == (2, res.x.size) and np.all(np.isfinite(res.y))
    assert res.rms_residuals.shape == (res.x.size - 1,)


@pytest.mark.parametrize("kwargs", [{"tol": 0}, {"max_nodes": 0}, {"remove_ratio": 1.0}, {"jacobians": 1.5}])
def test_bad_options_are_parameter_errors(kwargs):
    with pytest.raises(ParameterError):
        CollocationOptions(**kwargs)


def test_bad_mesh_is_a_parameter_error():
    fun, jac = _linear([[0, 1], [1, 0]])
    with pytest.raises(ParameterError, match="strictly increasing"):
        solve_collocation(fun, jac, _fix([0], 2), _fix([1], 2), np.array([0.0, 0.5, 0.5, 1.0]), np.zeros((2, 4)))


def _bratu(lam: float):
    """y'' = -lam exp(y), y(0) = y(1) = 0: solutions exist only for lam < 3.51."""
    count = {"n": 0}

    def fun(t, y):
        count["n"] += t.size
        return np.vstack([y[1], -lam * np.exp(np.minimum(y[0], 700.0))])

    def jac(t, y):
        count["n"] += t.size
        J = np.zeros((2, 2, t.size))
        J[0, 1], J[1, 0] = 1.0, -lam * np.exp(np.minimum(y[0], 700.0))
        return J

    def bc(y_end):
        return np.array([y_end[0]]), np.array([[1.0, 0.0]])

    return fun, jac, bc, count


def _bratu_trace(lam: float = 20.0):
    """The mesh passes of Bratu's problem solved without the divergence and stall rules:
    (converged, largest residual, step lengths) per pass, and the work it took."""
    import re

    t, y = np.linspace(0.0, 1.0, 11), np.zeros((2, 11))
    fun, jac, bc, count = _bratu(lam)
    lines = []
    with np.errstate(all="ignore"):
        res = solve_collocation(fun, jac, bc, bc, t, y, CollocationOptions(diverge_ratio=None, stall_passes=None,
                                                                           max_nodes=20_000), progress=lines.append)
    trace = [("(not converged" not in x, float(re.search(r"max rms residual (\S+)$", x).group(1)),
              [float(a) for a in re.search(r"steps ([^;]*);", x).group(1).split()]) for x in lines]
    return res, trace, count["n"]


def _bratu_with(**options):
    t, y = np.linspace(0.0, 1.0, 11), np.zeros((2, 11))
    fun, jac, bc, count = _bratu(20.0)
    with np.errstate(all="ignore"):
        res = solve_collocation(fun, jac, bc, bc, t, y, CollocationOptions(max_nodes=20_000, **options))
    return res, count["n"]


def test_a_diverging_newton_stops_early_and_a_solvable_problem_is_untouched():
    """Bratu without a solution (lam = 20): the divergence rule ends the solve at the first
    failed pass whose largest residual exceeds the smallest of the failed passes before it
    (since the last converged one) more than ``diverge_ratio``-fold, read off the mesh-pass
    lines of the run without the rules (they only read residuals and steps, so the iterates
    are the same until one fires), with less work; with lam = 3 every way converges alike.
    (How much work it saves depends on rounding in the diverging iteration, so that is not
    what is asserted.)"""
    plain, trace, work = _bratu_trace()
    assert not plain.success
    passes = {}
    for ratio in (10.0, 100.0):
        res, w = _bratu_with(diverge_ratio=ratio, stall_passes=None)
        assert res.status == 3 and "diverging" in res.message and w < work
        lowest, first = None, None
        for k, (ok, worst, _) in enumerate(trace):
            if not ok and lowest is not None and worst > ratio * lowest:
                first = k + 1
                break
            lowest = None if ok else (worst if lowest is None else min(lowest, worst))
        assert res.passes == first, (ratio, trace)
        passes[ratio] = res.passes
    assert passes[10.0] <= passes[100.0] < plain.passes
    t, y = np.linspace(0.0, 1.0, 11), np.zeros((2, 11))
    sols = []
    for opts in ({}, {"diverge_ratio": None, "stall_passes": None}):
        fun, jac, bc, _ = _bratu(3.0)
        sols.append(solve_collocation(fun, jac, bc, bc, t, y, CollocationOptions(**opts)))
    assert all(s.success for s in sols) and np.array_equal(sols[0].y, sols[1].y)
    with pytest.raises(ParameterError):
        CollocationOptions(diverge_ratio=1.0)


def test_a_stalled_newton_stops_at_its_second_stalled_pass():
    """Bratu without a solution: with the stall rule alone, the solve ends at the second
    failed pass (of one run of them) whose every step was damped to STALL_STEP or less, as
    read off the passes of the run without the rules."""
    from cable_robot.solvers.bvp.collocation import STALL_STEP

    plain, trace, work = _bratu_trace()
    stalls, first = 0, None
    for k, (ok, _, steps) in enumerate(trace):
        stalls = 0 if ok else stalls + int(bool(steps) and max(steps) <= STALL_STEP)
        if stalls >= 2:
            first = k + 1
            break
    assert first is not None and first < plain.passes, trace
    res, w = _bratu_with(diverge_ratio=None, stall_passes=2)
    assert res.status == 3 and "stalled" in res.message and res.passes == first and w < work
    for bad in (0, 1.5, True):
        with pytest.raises(ParameterError, match="stall_passes"):
            CollocationOptions(stall_passes=bad)


def test_newton_stalled_on_a_mesh_that_needs_nothing_starts_again():
    """A Newton run that ends on a damped step, on a mesh whose residuals need no node,
    starts again from its iterate with a fresh Jacobian (``newton_restarts``) instead of
    giving up. The stall is forced: the first Jacobian is half the true one, so the full
    step overshoots and the line search halves it, and ``jacobians=1`` ends the run there.
    The problem is linear with a cubic solution (the double integrator), so any mesh is
    fine enough and one fresh Jacobian solves it."""
    A = np.array([[0, 1, 0, 0], [0, 0, 0, -1], [0, 0, 0, 0], [0, 0, -1, 0]], dtype=float)
    t = np.linspace(0.0, 1.0, 11)
    exact = np.vstack([3 * t**2 - 2 * t**3, 6 * t - 6 * t**2, np.full(t.size, -12.0), 12 * t - 6])
    guess = exact + 1e-5 * np.sin(7 * t)

    def run(restarts):
        calls = []

        def jac(tt, y):
            calls.append(tt.size)
            scale = 0.4 if len(calls) <= 2 else 1.0  # nodes and midpoints of the first factorisation
            return np.repeat(scale * A[:, :, None], y.shape[1], axis=2)

        lines = []
        res = solve_collocation(lambda tt, y: A @ y, jac, _fix([0, 0], 4), _fix([1, 0], 4), t, guess,
                                CollocationOptions(jacobians=1, newton_restarts=restarts), progress=lines.append)
        return res, lines

    stalled, lines = run(0)
    assert stalled.status == 3 and "need no refinement" in stalled.message
    assert "steps 0.0625;" in lines[0] and "not converged" in lines[0]  # a damped step ended the run
    res, lines = run(3)
    assert res.success, lines
    assert "11 nodes" in lines[1] and "(converged" in lines[1]  # the same mesh, again
    assert np.max(np.abs(res.sol(t) - exact)) < 1e-9
