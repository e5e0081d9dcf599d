"""The indirect method on the default robot: 13 kg for rigid, K = 20 and K = 5 (`rest`)."""

import numpy as np
import pytest

from cable_robot.solvers.result import SolveStatus
from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver


@pytest.fixture(scope="module")
def solutions(robot):
    """The torque-only 13 kg optima (``tension=False``): these tests are about the solver and the
    physics of the minimum-effort problem; tests/test_tension.py has the tension-feasible ones."""
    rigid = TPBVPSolver(robot, "rigid", TPBVPOptions(tension=False)).solve(13.0)
    flex = TPBVPSolver(robot, "flexible", TPBVPOptions(tension=False))
    return {"rigid": rigid, 20.0: flex.solve(13.0, 20.0, guess=rigid), 5.0: flex.solve(13.0, 5.0, guess=rigid)}


@pytest.mark.parametrize("key", ["rigid", 20.0, 5.0])
def test_13kg_converges_within_bounds(solutions, robot, key):
    res = solutions[key]
    assert res.success, res.message
    assert res.status is SolveStatus.SUCCESS
    assert res.accuracy <= 1e-6
    assert res.max_residual <= TPBVPOptions().tol
    # torques within the speed-dependent motor line and pull-only at every node
    assert np.all(res.tau <= res.upper + 1e-6)
    assert np.all(res.tau >= res.lower - 1e-6)
    assert np.all(res.lower >= 0)
    # boundary conditions
    x0, xf, _ = robot.boundary_states(res.model, 13.0, res.stiffness)
    np.testing.assert_allclose(res.x[:, 0], x0, atol=1e-8)
    np.testing.assert_allclose(res.x[:, -1], xf, atol=1e-8)
    # tensions, lengths and speeds are reported on every node
    n, N = robot.n, res.t.size
    for arr in (res.tension, res.cable_lengths, res.motor_speed, res.upper, res.lower):
        assert arr.shape == (n, N) and np.all(np.isfinite(arr))
    np.testing.assert_allclose(res.cable_lengths[:, 0], robot.cable_lengths(robot.task.x0), atol=1e-9)
    if res.model == "flexible":
        # the springs start in static equilibrium, so Xdd(0) = 0 and T(0) = T_s (docs/model.md 5)
        np.testing.assert_allclose(res.tension[:, 0], robot.static_tensions(robot.task.x0, 13.0),
                                   rtol=1e-6)
    else:
        # `rest` fixes only positions and velocities: the rigid optimum starts with torques
        # other than the holding ones (docs/model.md 5), so T(0) differs from T_s
        assert np.max(np.abs(res.tension[:, 0] - robot.static_tensions(robot.task.x0, 13.0))) > 1.0


def test_flexible_approaches_rigid_as_stiffness_grows(solutions):
    rigid = solutions["rigid"]

    def gap(res):
        tau_r = np.vstack([np.interp(res.t, rigid.t, row) for row in rigid.tau])
        X_r = np.vstack([np.interp(res.t, rigid.t, row) for row in rigid.x[:6]])
        return np.max(np.abs(res.tau - tau_r)), np.max(np.abs(res.x[:6] - X_r))

    tau5, x5 = gap(solutions[5.0])
    tau20, x20 = gap(solutions[20.0])
    assert tau20 < tau5
    assert x20 < x5
    # costs: softer drives need more effort for the same motion (7.71332 < 7.71376 < 7.71451
    # on the bundled robot: gaps of 6e-5 and 1e-4 relative, far above the cost's quadrature error)
    assert solutions["rigid"].cost < solutions[20.0].cost < solutions[5.0].cost


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_hold_gives_zero_acceleration_at_both_ends(robot, solutions, kind):
    """`hold`: the motors hold the load at t = 0 and tf (docs/model.md section 5)."""
    rest = solutions["rigid" if kind == "rigid" else 20.0]
    solver = TPBVPSolver(robot, kind)
    res = solver.solve(13.0, 20.0, boundary="hold", guess=rest)
    assert res.success, res.message
    assert res.boundary == "hold" and res.accuracy <= 1e-6
    model = robot.drive_model(kind)
    x0, _, p = robot.boundary_states(kind, 13.0, 20.0)
    args = [p[k] for k in ("m_p", "K", "beta0", "q0")]
    m = robot.kinematics.nx
    acc_rows = list(range(m, 2 * m)) + ([] if kind == "rigid" else list(range(2 * m + robot.n, model.nx)))
    for k in (0, -1):
        xdot = np.asarray(model.ode(res.x[:model.nx, k], res.tau[:, k], *args)).ravel()
        assert np.max(np.abs(xdot[acc_rows])) < 1e-8
    for k, X in ((0, robot.task.x0), (-1, robot.task.xf)):
        np.testing.assert_allclose(res.tau[:, k], robot.holding_torques(X, 13.0), atol=1e-8)
    # in `rest` the rigid optimum does not hold the load at t = 0
    if kind == "rigid":
        xdot = np.asarray(model.ode(rest.x[:, 0], rest.tau[:, 0], *args)).ravel()
        assert np.max(np.abs(xdot[acc_rows])) > 1e-2
    # holding is an extra requirement: it cannot make the optimum cheaper
    assert res.cost >= rest.cost - 1e-9
    assert np.all(res.tau <= res.upper + 1e-6) and np.all(res.tau >= res.lower - 1e-6)


def test_hold_above_static_capacity_fails(robot):
    """A payload the motors cannot hold statically has no `hold` solution."""
    tau = robot.holding_torques(robot.task.x0, 40.0)
    assert np.max(tau) > robot.drives.array("stall_torque")[0]  # 40 kg exceeds the static capacity
    res = TPBVPSolver(robot, "rigid", TPBVPOptions(smoothing=(0.0,))).solve(40.0, boundary="hold")
    assert not res.success


def test_result_round_trip(solutions, tmp_path):
    from cable_robot.solvers.result import load_result

    res = solutions["rigid"]
    res.save(tmp_path)
    back = load_result(tmp_path / "result.json")
    np.testing.assert_array_equal(back.tau, res.tau)
    assert back.status is res.status and back.accuracy == res.accuracy


def _fake_solver(robot, solutions, max_jump):
    """A rigid solver whose solve() only converges for payload jumps up to max_jump [kg]."""
    import dataclasses

    solver = TPBVPSolver(robot, "rigid")
    template = solutions["rigid"]

    def fake_solve(payload, stiffness=None, boundary="rest", guess=None, **caps):
        ok = guess is not None and abs(payload - guess.payload) <= max_jump
        return dataclasses.replace(template, payload=float(payload), success=ok,
                                   status=SolveStatus.SUCCESS if ok else SolveStatus.MAX_NODES,
                                   message="ok" if ok else "too far", stats={"newton_iterations": 1})

    solver.solve = fake_solve
    return solver


def test_continuation_walks_to_target_when_direct_jump_fails(robot, solutions):
    solver = _fake_solver(robot, solutions, max_jump=3.0)
    res = solver.solve_continued(25.0, guess=solutions["rigid"])  # a 12 kg jump fails directly
    assert res.success and res.payload == 25.0
    path = res.stats["continuation_path"]
    assert path[-1] == (25.0, 20.0, True)
    accepted = [13.0] + [m for m, _, ok in path if ok]
    assert all(b - a <= 3.0 + 1e-9 for a, b in zip(accepted, accepted[1:]))  # steps it could take
    assert any(not ok for _, _, ok in path)  # it had to shrink the step at least once


def test_continuation_reports_where_it_stalls(robot, solutions):
    solver = _fake_solver(robot, solutions, max_jump=0.0)  # nothing converges
    res = solver.solve_continued(25.0, guess=solutions["rigid"], max_solves=5)
    assert not res.success and res.payload == 25.0
    assert "stalled at m_p=13 kg" in res.message and res.stats["continuation_solves"] == 5


def test_time_limit_stops_the_homotopy(robot):
    """A tiny time limit abandons the first solve_bvp run from inside and says so."""
    opts = TPBVPOptions(time_limit=1e-9, smoothing=(1.0, 0.0))
    res = TPBVPSolver(robot, "rigid", opts).solve(21.0)
    assert len(res.stats["stages"]) == 1 and res.stats["stages"][0]["status"] == 6
    assert not res.success and res.status is SolveStatus.TIME_LIMIT and "time limit" in res.message
    # the result is on the starting mesh, and nothing is claimed about it
    assert res.t.size == opts.initial_nodes and res.accuracy == float("inf")


def test_work_cap_stops_the_solve_the_same_way_every_time(robot):
    """The work cap counts node evaluations: the same solve stops at the same point."""
    opts = TPBVPOptions(max_evaluations=3000, smoothing=(1.0, 0.0))
    solver = TPBVPSolver(robot, "rigid", opts)
    a, b = solver.solve(21.0), solver.solve(21.0)
    for res in (a, b):
        assert not res.success and res.status is SolveStatus.WORK_LIMIT and "max_evaluations" in res.message
        assert res.stats["stages"][-1]["status"] == 8 and res.accuracy == float("inf")
        assert 3000 < res.stats["node_evaluations"] <= 3000 + 2 * opts.max_nodes
    assert a.stats["node_evaluations"] == b.stats["node_evaluations"]
    assert a.stats["stages"] == b.stats["stages"]
    # the evaluator calls are this solve's, not the solver's since it was built (a study
    # worker's path stats depended on which jobs it had run before)
    assert (a.stats["n_rhs_calls"], a.stats["n_jac_calls"]) == (b.stats["n_rhs_calls"], b.stats["n_jac_calls"])
    assert a.stats["n_rhs_calls"] > 0 and a.stats["n_jac_calls"] > 0
    # a cap passed to solve() overrides the options' for that solve only
    assert solver.solve(13.0, max_evaluations=10**7).success and solver.options.max_evaluations == 3000


def test_an_empty_platform_solves_from_its_admissible_unconstrained_path(robot):
    """At 0 kg the torques lie near the pull-only bound 0, in the widest smoothing band, and
    the first smoothing stage diverges; the unconstrained path is inside the bounds, so the
    schedule goes on from it to the exact clip. The same path as a continuation from 2 kg.
    (A node cap of 1500 stops the failing stage at 801 nodes; at the default cap it runs to
    3201 nodes and 548k node evaluations first, ten times the work, to the same path.)"""
    solver = TPBVPSolver(robot, "rigid", TPBVPOptions(max_nodes=1500))
    res = solver.solve(0.0)
    stages = res.stats["stages"]
    assert res.success and res.status is SolveStatus.SUCCESS
    assert stages[0]["bounds_on"] == 0.0 and stages[0]["status"] == 0
    assert stages[1]["smoothing"] == 1.0 and stages[1]["status"] != 0  # the stage that fails
    assert stages[-1]["smoothing"] == 0.0 and stages[-1]["status"] == 0
    assert np.all(res.tau > 0) and np.min(res.tension) > 0
    continued = solver.solve_continued(0.0, None, "rest", solver.solve(2.0))
    assert continued.success
    assert abs(np.min(continued.tension) - np.min(res.tension)) < 1e-3
    assert abs(np.max(continued.tau) - np.max(res.tau)) < 1e-3 * np.max(res.tau)


def test_work_is_counted_and_reproducible(robot, solutions):
    res = TPBVPSolver(robot, "rigid").solve(13.0)
    assert res.success and res.stats["node_evaluations"] == solutions["rigid"].stats["node_evaluations"] > 0
    # every evaluation is of the mesh (nodes and midpoints), so the work is at least the final mesh
    assert res.stats["node_evaluations"] >= res.t.size


def test_continuation_stops_at_the_time_limit(robot, solutions):
    """A step that reaches the safety-net time limit ends the continuation; no step-halving after it."""
    import dataclasses

    solver = TPBVPSolver(robot, "rigid")
    template = solutions["rigid"]
    calls = []

    def timed_out(payload, stiffness=None, boundary="rest", guess=None, **caps):
        calls.append(payload)
        return dataclasses.replace(template, payload=float(payload), success=False, status=SolveStatus.TIME_LIMIT,
                                   message="time limit", stats={"node_evaluations": 10})

    solver.solve = timed_out
    res = solver.solve_continued(25.0, guess=template)
    assert len(calls) == 1 and res.status is SolveStatus.TIME_LIMIT and not res.success


@pytest.mark.parametrize("kwargs, match", [({"max_evaluations": 0}, "max_evaluations"),
                                           ({"max_evaluations": 1.5}, "max_evaluations"),
                                           ({"time_limit": -1.0}, "time_limit"),
                                           ({"warm_nodes": 1}, "warm_nodes"),
                                           ({"warm_nodes": 100.0}, "warm_nodes")])
def test_bad_caps_are_parameter_errors(kwargs, match):
    from cable_robot.errors import ParameterError

    with pytest.raises(ParameterError, match=match):
        TPBVPOptions(**kwargs)


def test_out_of_memory_in_solve_bvp_is_a_failed_result(robot, monkeypatch):
    """SuperLU raises MemoryError on huge meshes; the solve reports it instead of raising."""
    import cable_robot.solvers.bvp.scipy_backend as backend

    def exhausted(*args, **kwargs):
        raise MemoryError("Not enough memory to perform factorization.")

    monkeypatch.setattr(backend, "solve_bvp", exhausted)
    res = TPBVPSolver(robot, "rigid", TPBVPOptions(bvp="scipy", smoothing=(0.0,))).solve(13.0)
    assert not res.success and res.status is SolveStatus.OUT_OF_MEMORY
    assert "out of memory" in res.message and "max_nodes" in res.message


def test_native_solver_is_out_of_memory_safe(robot, monkeypatch):
    """Factors that do not fit in memory end the native solve with OUT_OF_MEMORY, not an exception."""
    import cable_robot.solvers.bvp.collocation_system as native

    class Exhausted:
        def __init__(self, *args, **kwargs):
            raise MemoryError("no room for the factors")

        @classmethod
        def from_jacobians(cls, *args, **kwargs):
            return cls()

    monkeypatch.setattr(native, "BlockLU", Exhausted)
    res = TPBVPSolver(robot, "rigid", TPBVPOptions(smoothing=(0.0,))).solve(13.0)
    assert not res.success and res.status is SolveStatus.OUT_OF_MEMORY and "max_nodes" in res.message


@pytest.fixture(scope="module")
def reference_solutions(robot, solutions):
    """The 13 kg rigid and K = 20 solutions of scipy's solve_bvp (the reference back end)."""
    opts = TPBVPOptions(bvp="scipy", tension=False)
    rigid = TPBVPSolver(robot, "rigid", opts).solve(13.0)
    return {"rigid": rigid, 20.0: TPBVPSolver(robot, "flexible", opts).solve(13.0, 20.0, guess=rigid)}


@pytest.mark.parametrize("key", ["rigid", 20.0])
def test_native_solver_matches_solve_bvp_at_13kg(solutions, reference_solutions, key):
    """Same collocation, same error control: the two back ends find the same solution."""
    nat, ref = solutions[key], reference_solutions[key]
    assert nat.success and ref.success, (nat.message, ref.message)
    assert nat.cost == pytest.approx(ref.cost, rel=1e-6)
    from scipy.interpolate import CubicSpline

    # the reference's cubic spline at the native nodes: states to 1e-4 of their range (tol = 1e-4), torques
    # to 1e-3 of the largest torque (costates are less accurate than states)
    for a, b, rel in ((nat.x, ref.x, 1e-4), (nat.tau, ref.tau, 1e-3)):
        err = np.abs(CubicSpline(ref.t, b, axis=1)(nat.t) - a)
        scale = np.maximum(np.max(np.abs(b), axis=1, keepdims=True), 1e-3 if a is nat.x else np.max(np.abs(b)))
        assert np.max(err / scale) < rel
    assert 0.8 * ref.t.size <= nat.t.size <= 1.25 * ref.t.size
    assert nat.accuracy <= 1e-6 and ref.accuracy <= 1e-6


def test_a_same_model_warm_start_is_thinned_to_the_warm_nodes(robot, monkeypatch):
    """A warm start from a converged mesh of the same model starts from every other node while
    it has more than ``warm_nodes`` (dense where it was dense), and converges to the same path
    as from the whole mesh."""
    import cable_robot.solvers.tpbvp as tp

    guess = TPBVPSolver(robot, "rigid", TPBVPOptions(smoothing=(0.0,))).solve(13.0)
    assert guess.success and guess.t.size > 40
    starts = []
    real = tp.TPBVPSolver._homotopy

    def spy(self, t, y, *args, **kwargs):
        starts.append(np.array(t))
        return real(self, t, y, *args, **kwargs)

    monkeypatch.setattr(tp.TPBVPSolver, "_homotopy", spy)
    thinned = TPBVPSolver(robot, "rigid", TPBVPOptions(smoothing=(0.0,), warm_nodes=20)).solve(13.5, guess=guess)
    whole = TPBVPSolver(robot, "rigid", TPBVPOptions(smoothing=(0.0,), warm_nodes=None)).solve(13.5, guess=guess)
    assert 10 < starts[0].size <= 20 and set(starts[0]) <= set(guess.t)  # every other node, repeatedly
    assert np.array_equal(starts[1], guess.t)
    assert thinned.success and whole.success
    tt = np.linspace(0.0, robot.task.tf, 50)
    for k in range(robot.n):
        assert np.max(np.abs(np.interp(tt, thinned.t, thinned.tau[k]) - np.interp(tt, whole.t, whole.tau[k]))) < 1e-3


def test_a_stiff_drive_converges_on_a_graded_mesh_and_tends_to_the_rigid_model(robot):
    """docs/model.md §4.2: K = 200 and 1,000 N m/rad (drive modes of 500 and 1,118 rad/s) at 13 kg.

    Without the drive-mode damping the K = 200 optimum swings at 500 rad/s through the whole
    move (7,640 nodes, 172k node evaluations; at 100k it stops with WORK_LIMIT on 6,262
    nodes). With it, both converge on about a thousand nodes, keep every cable taut, and their
    costs approach the rigid model's from above as K grows."""
    rigid = TPBVPSolver(robot, "rigid").solve(13.0)
    solver = TPBVPSolver(robot, "flexible", TPBVPOptions(max_evaluations=200_000))
    costs = []
    for K in (200.0, 1000.0):
        res = solver.solve(13.0, np.full(robot.n, K), "rest", rigid)
        mode = res.stats["drive_mode"]
        assert res.success, res.message
        assert mode["stiff"] and mode["damping_ratio"] == 1.0 and mode["omega_rad_s"] == pytest.approx(np.sqrt(K / 8e-4))
        assert res.t.size < 1500 and res.stats["node_evaluations"] < 100_000
        assert np.min(np.diff(res.t)) < 0.3 / mode["omega_rad_s"] * 1.01  # the graded ends resolve the mode
        assert res.stats["epsilon"] == 0.01 and res.stats["tension"]["min_slack_replay_N"] > 0
        assert 0 < mode["damping_cost"] < 2e-3 * res.cost  # the damping barely changes the path's cost
        costs.append(res.cost)
    assert rigid.cost < costs[1] < costs[0] < 1.005 * rigid.cost


def test_a_stiff_drives_warm_start_is_thinned_only_where_its_mode_stays_resolved(robot):
    """docs/model.md §4.2: thinned everywhere, a stiff drive's warm start loses the resolution of
    its mode (the K = 10,000 13 -> 14 kg step took 608k node evaluations, 15 kg failed on 492
    nodes); a soft drive's is thinned to warm_nodes."""
    solver = TPBVPSolver(robot, "flexible")
    t = np.r_[np.linspace(0.0, 0.1, 2001)[:-1], np.linspace(0.1, 1.0, 1001)]  # dense at the start
    y = np.vstack([t] * 48)
    soft = robot.boundary_states("flexible", 13.0, np.full(robot.n, 20.0))[2]
    stiff = robot.boundary_states("flexible", 13.0, np.full(robot.n, 200.0))[2]
    assert solver._warm(t, y, soft)[0].size <= TPBVPOptions().warm_nodes
    ts, ys = solver._warm(t, y, stiff)
    h_max = 2.0 / np.sqrt(200.0 / 8e-4)  # omega h <= 2
    assert np.max(np.diff(ts)) <= h_max and ts.size < t.size and ts[0] == 0.0 and ts[-1] == 1.0
    np.testing.assert_array_equal(ys[0], ts)  # the values of the nodes kept


@pytest.mark.parametrize("boundary", ["rest", "hold"])
def test_a_drive_too_stiff_for_the_node_cap_is_not_solved_and_says_rigid(robot, boundary):
    """K = 1e9 N m/rad needs a first mesh of 559,026 nodes to resolve its mode (omega h <= 2):
    the solve allocated them and was killed for memory; K = 1e7 (55,910) ran 4 minutes to its
    work cap. Now it ends at once with MAX_NODES, no work, and the way on named."""
    solver = TPBVPSolver(robot, "flexible")
    res = solver.solve(13.0, 1e9, boundary)
    assert res.status is SolveStatus.MAX_NODES and not res.success and res.boundary == boundary
    assert res.stats["node_evaluations"] == 0 and res.stats["first_mesh_nodes"] == 559_026
    assert "559,026 nodes" in res.message and "rigid" in res.message and "max_nodes" in res.message
    assert res.summary()["min_tension_N"] is None  # no numbers of a path that was never solved
    big = TPBVPSolver(robot, "flexible", TPBVPOptions(max_nodes=600_000))
    assert big._unresolvable(13.0, 1e9, boundary, big.options.meter(None, None)) is None  # a cap that fits: solved
    assert solver._unresolvable(13.0, 200.0, boundary, solver.options.meter(None, None)) is None  # stiff, resolvable


def test_a_failed_warm_start_ends_there_without_the_fallback(solutions, robot):
    """A warm start far from its payload (13 kg -> 30 kg, beyond the rigid capacity of about
    24 kg) fails its one stage. By default the solver then runs the whole smoothing schedule
    from the same start; with ``fallback=False`` (what the payload search's tries pass) the
    solve ends after that stage, with the same failure and less work."""
    solver = TPBVPSolver(robot, "rigid", TPBVPOptions(tension=False))
    cap = 150_000
    plain = solver.solve(30.0, guess=solutions["rigid"], max_evaluations=cap, fallback=False)
    full = solver.solve(30.0, guess=solutions["rigid"], max_evaluations=cap)
    assert not plain.success and not full.success
    assert len(plain.stats["stages"]) == 1 and len(full.stats["stages"]) > 1
    assert plain.stats["node_evaluations"] < full.stats["node_evaluations"]
