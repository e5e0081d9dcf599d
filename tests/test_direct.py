"""The direct method (Hermite-Simpson + IPOPT) against the indirect one (docs/model.md section 6)."""

import numpy as np
import pytest

from cable_robot.errors import ParameterError
from cable_robot.solvers.direct import solve_direct
from cable_robot.solvers.result import SolveStatus, TrajectoryResult, load_result
from cable_robot.solvers.dlcc import dlcc
from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver


@pytest.fixture(scope="module")
def indirect_13(robot):
    return TPBVPSolver(robot, "rigid").solve(13.0)


@pytest.fixture(scope="module")
def rigid_rest_cap(robot, indirect_13):
    """The rigid `rest` max-payload NLP at N = 30 (shared by two tests)."""
    return solve_direct(robot, "rigid", problem="max_payload", payload=20.0, N=30, guess=indirect_13)


def test_minimum_effort_reproduces_indirect(robot, indirect_13):
    d = solve_direct(robot, "rigid", payload=13.0, N=40)
    assert d.success, d.message
    assert abs(d.cost - indirect_13.cost) < 1e-4 * indirect_13.cost
    X = np.vstack([np.interp(d.t, indirect_13.t, row) for row in indirect_13.x[:6]])
    assert np.max(np.abs(X - d.x[:6])) < 2e-3
    tau = np.vstack([np.interp(d.t, indirect_13.t, row) for row in indirect_13.tau])
    assert np.max(np.abs(tau - d.tau)) < 2e-2


@pytest.mark.slow
def test_rigid_dlcc_indirect_and_direct_agree(robot, indirect_13):
    """The 1 % agreement at N = 40 and tol 0.1 kg (about 40 s; ``pytest -m slow``). The default
    suite checks the same code on the small study's coarser case
    (tests/test_study.py::test_indirect_and_direct_agree_to_the_bisection_tolerance)."""
    d = solve_direct(robot, "rigid", problem="max_payload", payload=20.0, N=40, guess=indirect_13)
    assert d.success, d.message
    # the direct value only places the first bracket; both ends are solved TPBVPs
    ind = dlcc(robot, "rigid", method="bisect", m0=13.0, tol=0.1, start=indirect_13, hint=d.payload,
               options=TPBVPOptions(max_nodes=3000, max_evaluations=500_000), adaptive_limit=8.0,
               min_evaluations=150_000)
    assert ind.success, ind.message
    assert abs(d.payload - ind.dlcc) <= 0.01 * ind.dlcc
    # the optimum saturates a motor somewhere
    upper, _ = robot.drive_model("rigid").bounds.map(d.t.size)(d.x, 1.0)
    assert np.max(d.tau / np.asarray(upper)) > 0.999


def test_hold_capacity_below_rest_and_static(robot, indirect_13, rigid_rest_cap):
    rest = rigid_rest_cap
    hold = solve_direct(robot, "rigid", problem="max_payload", payload=15.0, N=30, boundary="hold",
                        guess=indirect_13)
    assert rest.success and hold.success, (rest.message, hold.message)
    assert hold.payload <= rest.payload
    assert hold.payload <= robot.static_capacity() + 1e-6
    np.testing.assert_allclose(hold.tau[:, 0], robot.holding_torques(robot.task.x0, hold.payload), atol=1e-6)


def test_ipopt_failure_is_reported_not_raised(robot):
    d = solve_direct(robot, "rigid", payload=13.0, N=10, ipopt_options={"max_iter": 1})
    assert not d.success and d.status is SolveStatus.WORK_LIMIT and "Maximum_Iterations" in d.message


def test_flexibility_lowers_the_direct_capacity(robot, rigid_rest_cap):
    """The order found on the default robot (docs/model.md 6): rigid >= K = 20 >= K = 5 (rest).

    The differences are small (tenths of a kilogram), far below the paper's 22.9 / 19 /
    17.7 kg; this tests the order, not the paper's magnitudes. N = 30 (measured: 23.856,
    23.827, 23.674 kg; at N = 40: 23.855, 23.817, 23.653 kg).
    """
    caps = [rigid_rest_cap]
    for K in (20.0, 5.0):
        caps.append(solve_direct(robot, "flexible", problem="max_payload", payload=13.0, stiffness=K, N=30))
    assert all(c.success for c in caps), [c.message for c in caps]
    m = [c.payload for c in caps]
    assert m[0] >= m[1] >= m[2], m
    assert m[0] - m[2] < 0.05 * m[0]


def test_refinement_doubles_the_grid_until_the_payload_settles(robot):
    from cable_robot.solvers.direct import max_payload_refined

    d = max_payload_refined(robot, "rigid", N=8, rel_tol=2e-3, max_N=32)
    hist = d.stats["refinement"]
    assert [h["N"] for h in hist] == [8, 16, 32][:len(hist)] and len(hist) >= 2
    assert d.stats["N"] == hist[-1]["N"] and d.payload == hist[-1]["payload_kg"]
    change = abs(hist[-1]["payload_kg"] - hist[-2]["payload_kg"]) / hist[-2]["payload_kg"]
    assert d.stats["last_change"] == pytest.approx(change)
    assert d.stats["converged_in_N"] == (change < 2e-3)
    assert d.stats["converged_in_N"] or hist[-1]["N"] == 32


@pytest.mark.parametrize("kwargs", [{"rel_tol": 0.0}, {"N": 40, "max_N": 20}])
def test_refinement_rejects_bad_arguments(robot, kwargs):
    from cable_robot.errors import ParameterError
    from cable_robot.solvers.direct import max_payload_refined

    with pytest.raises(ParameterError):
        max_payload_refined(robot, "rigid", **kwargs)


def test_direct_returns_the_indirect_result_type(robot, tmp_path):
    """One result type: bounds, tensions, midpoint torques, Eq. 18 accuracy, save/load."""
    d = solve_direct(robot, "rigid", payload=13.0, N=20)
    assert isinstance(d, TrajectoryResult) and d.method == "direct" and d.status is SolveStatus.SUCCESS
    assert d.tau_mid.shape == (robot.n, 20) and d.upper.shape == d.tau.shape == d.tension.shape
    assert d.psi.shape == d.x.shape and np.all(np.isfinite(d.psi))
    assert 0 < d.peak_torque_ratio <= 1 + 1e-6
    assert d.accuracy < 1e-6  # its own torques, replayed open loop, reach the goal
    s = d.summary()
    assert s["method"] == "direct" and s["status"] == "SUCCESS" and s["stats"]["N"] == 20
    back = load_result(d.save(tmp_path))
    assert back.method == "direct" and np.array_equal(back.tau_mid, d.tau_mid)


def test_multiplier_costates_match_the_tpbvp_and_seed_it(robot, indirect_13):
    """psi ~ -nu of the defect constraints: close to the TPBVP's costates, and a seed that
    converges in fewer Newton iterations than the TPBVP's own cold start."""
    ind = indirect_13
    d = solve_direct(robot, "rigid", payload=13.0, N=40)
    psi = np.vstack([np.interp(d.t, ind.t, row) for row in ind.psi])
    scale = np.max(np.abs(ind.psi), axis=1)
    assert np.max(np.abs(d.psi - psi).max(axis=1) / scale) < 0.1
    assert np.median(np.abs(d.psi - psi).max(axis=1) / scale) < 0.01
    seeded = TPBVPSolver(robot, "rigid").solve(13.0, guess=d)
    assert seeded.success
    assert seeded.stats["newton_iterations"] < ind.stats["newton_iterations"]
    assert seeded.stats["node_evaluations"] < ind.stats["node_evaluations"]
    assert abs(seeded.cost - ind.cost) < 1e-6 * ind.cost


@pytest.mark.parametrize("kind, problem, tension", [("rigid", "max_payload", True), ("flexible", "minimum_effort", False)])
def test_generated_c_node_function_gives_the_virtual_machine_optimum(robot, kind, problem, tension):
    """The compiled node function with its compiled derivatives (codegen/node_c.py) against
    CasADi's AD in its virtual machine: the same NLP, so the same optimum."""
    kw = dict(problem=problem, payload=13.0, stiffness=20.0, N=12, require_tension=tension)
    c, vm = solve_direct(robot, kind, backend="c", **kw), solve_direct(robot, kind, backend="vm", **kw)
    assert c.stats["backend"] == "c" and vm.stats["backend"] == "vm"
    assert c.success and vm.success, (c.message, vm.message)
    assert c.payload == pytest.approx(vm.payload, rel=1e-7)
    assert c.cost == pytest.approx(vm.cost, rel=1e-6)
    assert np.max(np.abs(c.tau - vm.tau)) < 1e-4 * np.max(np.abs(vm.tau))
    assert c.accuracy == pytest.approx(vm.accuracy, rel=1e-6, abs=1e-12)


def test_spring_coordinates_give_the_motor_coordinates_capacity(robot):
    """The NLP in spring coordinates (solvers/spring_coordinates.py) is the same problem in other
    states: at a soft drive both give one DLCC (the discretisations differ by O(h^4)), and the
    result is in the model's states."""
    kw = dict(problem="max_payload", stiffness=20.0, N=10, require_tension=True)
    motor = solve_direct(robot, "flexible", coordinates="auto", **kw)
    spring = solve_direct(robot, "flexible", coordinates="spring", backend="vm", **kw)  # no 33 s compile in the suite
    assert motor.stats["coordinates"] == "motor" and spring.stats["coordinates"] == "spring"
    assert motor.success and spring.success, (motor.message, spring.message)
    assert spring.payload == pytest.approx(motor.payload, rel=1e-3)
    assert spring.x.shape == motor.x.shape and np.min(spring.tension) > -1e-4
    with pytest.raises(ParameterError, match="coordinates must be"):
        solve_direct(robot, "flexible", coordinates="motors", **kw)


def test_a_minimum_time_nlp_runs_in_spring_coordinates_and_finds_the_motor_coordinates_time(robot):
    """"auto" takes the spring coordinates for every minimum-time NLP (at K = 20, 13 kg and
    N = 40: 35 IPOPT iterations instead of 433, benchmarks/bench_spring.py): the same problem,
    so the same minimum time up to the discretisation's difference."""
    kw = dict(problem="minimum_time", payload=13.0, stiffness=20.0, N=10, require_tension=True)
    motor = solve_direct(robot, "flexible", coordinates="motor", **kw)
    auto = solve_direct(robot, "flexible", coordinates="auto", backend="vm", **kw)  # no 33 s compile in the suite
    assert motor.stats["coordinates"] == "motor" and auto.stats["coordinates"] == "spring"
    assert motor.success and auto.success, (motor.message, auto.message)
    assert auto.stats["tf_s"] == pytest.approx(motor.stats["tf_s"], rel=2e-3)
    assert auto.t[-1] == pytest.approx(auto.stats["tf_s"]) and np.min(auto.tension) > -1e-4


@pytest.mark.slow
def test_a_very_stiff_drive_converges_in_spring_coordinates_to_the_rigid_capacity(robot):
    """K = 10,000 N m/rad: in the motor coordinates IPOPT needed 1,459 iterations; in the spring
    coordinates (chosen for a stiff drive) a few dozen, to within 0.5 % of the rigid DLCC,
    the model's K -> infinity limit (docs/model.md §4.2)."""
    rigid = solve_direct(robot, "rigid", problem="max_payload", require_tension=True)
    stiff = solve_direct(robot, "flexible", problem="max_payload", stiffness=1e4, require_tension=True)
    assert stiff.success and stiff.stats["coordinates"] == "spring", stiff.message
    assert stiff.stats["iterations"] < 100
    assert abs(stiff.payload - rigid.payload) < 0.005 * rigid.payload
    assert np.min(stiff.tension) > -1e-4


def test_an_unknown_backend_is_refused(robot):
    from cable_robot.errors import ParameterError

    with pytest.raises(ParameterError, match="backend must be 'c'"):
        solve_direct(robot, "rigid", payload=13.0, N=4, backend="gpu")


def test_the_grid_is_uniform_for_a_soft_drive_and_graded_at_the_ends_for_a_stiff_one(robot):
    """docs/model.md §4.2: a stiff drive's spring must reach the moving load's twist within about
    1/omega of each end, which 25 ms intervals cannot show."""
    from cable_robot.solvers.direct import grid

    np.testing.assert_allclose(grid(robot, "flexible", np.full(6, 20.0), 40), np.linspace(0.0, 1.0, 41))
    np.testing.assert_allclose(grid(robot, "rigid", None, 40), np.linspace(0.0, 1.0, 41))
    t = grid(robot, "flexible", np.full(6, 1e4), 40)
    h = np.diff(t)
    omega = np.sqrt(1e4 / 8e-4)
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.0) and np.all(h > 0)
    assert h[0] == pytest.approx(0.3 / omega) and h[-1] == pytest.approx(0.3 / omega)
    assert h.max() == pytest.approx(1.0 / 40, rel=0.05) and 40 < h.size < 80  # the middle keeps tf / N


def test_costates_are_interpolated_in_time_on_a_graded_grid():
    from cable_robot.solvers.direct import _costates

    t = np.array([0.0, 0.01, 0.03, 0.07, 0.5, 0.93, 0.97, 0.99, 1.0])
    tm = 0.5 * (t[:-1] + t[1:])
    nu = -np.vstack([2.0 * tm + 1.0, -tm])  # multipliers linear in time: the node values are exact
    np.testing.assert_allclose(_costates(nu, t), np.vstack([2.0 * t + 1.0, -t]), atol=1e-12)
    uniform = -np.vstack([np.arange(4.0) ** 2])  # the uniform rule: averages inside, linear at the ends
    np.testing.assert_allclose(_costates(uniform, np.arange(5.0)), [[1.5 * 0 - 0.5 * 1, 0.5, 2.5, 6.5, 1.5 * 9 - 0.5 * 4]])


def test_an_option_ipopt_does_not_know_is_a_parameter_error(robot):
    """A misspelt IPOPT option stops IPOPT before it starts: one ParameterError naming it, not
    CasADi's RuntimeError from the stats of a solve that never ran."""
    from cable_robot.errors import ParameterError
    from cable_robot.solvers.direct import solve_direct

    with pytest.raises(ParameterError, match="max_iterations"):
        solve_direct(robot, "rigid", payload=5.0, N=8, ipopt_options={"max_iterations": 10})
