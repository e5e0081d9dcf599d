"""Cable tension bounds: the relaxed barrier, its use in the TPBVP, and the certificate.

docs/model.md section 3: a cable only pulls. With the tension bounds required (the
default) a result is carried only if every tension stays within [T_min, T_max] on the
mesh and on the replayed path; where the tension is a state function (flexible drives)
the TPBVP keeps it there through a relaxed, truncated log barrier.
"""

import dataclasses

import numpy as np
import pytest

from cable_robot.errors import ParameterError
from cable_robot.solvers.hamiltonian import ParamLayout
from cable_robot.solvers.result import SolveStatus
from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver


# ---------------------------------------------------------------- the parameters
def test_the_layout_packs_the_tension_bounds_and_refuses_bad_barriers():
    lay = ParamLayout(nx=24, n=6)
    p = lay.pack(m_p=1.0, K=20.0, beta0=0.0, q0=1.0, T_min=2.0, T_max=[np.inf, 100, np.inf, 100, 100, 100],
                 barrier=0.01, barrier_relax=0.1)
    u = lay.unpack(p)
    assert np.all(u["T_min"] == 2.0) and u["barrier"][0] == 0.01 and u["barrier_relax"][0] == 0.1
    np.testing.assert_array_equal(u["T_max_on"], [0, 1, 0, 1, 1, 1])
    assert np.all(np.isfinite(p))  # an absent upper bound is a flag, not an inf in the generated code
    with pytest.raises(ParameterError, match="barrier weight"):
        lay.pack(m_p=1.0, K=20.0, beta0=0.0, q0=1.0, barrier=-1.0)
    with pytest.raises(ParameterError, match="relaxation width"):
        lay.pack(m_p=1.0, K=20.0, beta0=0.0, q0=1.0, barrier=0.01, barrier_relax=0.0)


@pytest.mark.parametrize("kwargs, match", [({"barrier": ()}, "barrier must be"),
                                           ({"barrier": (0.1, 1.0), "barrier_relax": (1.0, 0.1)}, "barrier must be"),
                                           ({"barrier": (1.0, 0.1), "barrier_relax": (0.1,)}, "one entry per stage"),
                                           ({"barrier_cap": 0.5}, "barrier_cap"),
                                           ({"tension_tol": -1.0}, "tension_tol")])
def test_bad_barrier_options_are_parameter_errors(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        TPBVPOptions(**kwargs)


def test_the_hamiltonians_carry_the_barrier_only_where_the_tension_is_a_state(robot):
    from cable_robot.solvers.hamiltonian import build_hamiltonian, build_hold_hamiltonian

    rigid, flex = robot.drive_model("rigid"), robot.drive_model("flexible")
    assert rigid.tension_depends_on_tau and not flex.tension_depends_on_tau
    assert not build_hamiltonian(rigid).tension_barrier  # a mixed constraint: checked on the result
    assert build_hamiltonian(flex).tension_barrier
    assert build_hold_hamiltonian(rigid).tension_barrier and build_hold_hamiltonian(flex).tension_barrier


# ---------------------------------------------------------------- the TPBVP
def _with_tension_bounds(robot, lo=None, hi=None):
    drives = robot.drives.with_tension_bounds(lo, hi)
    return dataclasses.replace(robot, config=dataclasses.replace(robot.config, drives=drives),
                               _models=robot._models)


def test_a_rigid_path_below_min_tension_is_solved_again_with_the_torque_as_a_state(robot):
    """The rigid tension depends on the torque, so the closed-form minimiser cannot carry its
    bound; the torque-state system (free end torques, the barrier in L) can."""
    # the rigid 13 kg optimum keeps every cable above 15 N; asking for 20 N makes it slack
    strict = _with_tension_bounds(robot, lo=20.0)
    free = TPBVPSolver(strict, "rigid", TPBVPOptions(tension=False)).solve(13.0)
    assert free.success and free.min_tension < 20.0 and free.torque_state is None
    assert free.stats["tension"]["required"] is False
    req = TPBVPSolver(strict, "rigid", TPBVPOptions(tension=True)).solve(13.0)
    assert req.success, req.message
    assert req.torque_state is not None and req.torque_state.shape == (2 * robot.n, req.t.size)
    assert req.x.shape == free.x.shape[:1] + req.t.shape  # the model's states, as any rest result
    assert req.stats["torque_state"]["seed_min_slack_N"] < 0
    assert req.min_tension >= 20.0 and req.stats["tension"]["min_slack_replay_N"] >= 0.0
    assert req.cost > free.cost  # the bound costs effort
    # and its next solve warm-starts the torque-state system from it
    again = TPBVPSolver(strict, "rigid", TPBVPOptions(tension=True)).solve(13.5, guess=req)
    assert again.success and again.stats["torque_state"]["warm_start_payload_kg"] == 13.0


def test_where_the_tension_bounds_do_not_bind_the_torque_state_gives_the_plain_path(robot, monkeypatch):
    """Forced where no bound binds, the torque-state path is the plain one up to its small
    torque-rate penalty: the new solve against the one it replaces."""
    import cable_robot.solvers.tension_stages as stages

    plain = TPBVPSolver(robot, "rigid").solve(13.0)
    assert plain.success and plain.torque_state is None  # 15 N of slack: the plain path is the optimum
    monkeypatch.setattr(stages, "TORQUE_STATE_TRIGGER", 1e3)
    forced = TPBVPSolver(robot, "rigid").solve(13.0)
    assert forced.success and forced.torque_state is not None
    assert forced.cost == pytest.approx(plain.cost, rel=3e-3)
    tau = np.array([np.interp(plain.t, forced.t, f) for f in forced.tau])
    assert np.max(np.abs(tau - plain.tau)) < 0.1 * np.max(np.abs(plain.tau))
    assert forced.min_tension == pytest.approx(plain.min_tension, rel=0.1)  # the rate penalty smooths the torque


def test_a_max_tension_is_checked_too(robot):
    res = TPBVPSolver(robot, "rigid", TPBVPOptions(tension=False)).solve(13.0)
    cap = float(np.max(res.tension)) - 1.0  # just below the path's highest tension
    capped = _with_tension_bounds(robot, hi=cap)
    req = TPBVPSolver(capped, "rigid").solve(13.0)
    assert req.stats["tension"]["max_tension_N"] == (cap,) * robot.n
    assert req.success and float(np.max(req.tension)) <= cap  # carried by the torque-state system
    # below the tension that holds the load at the start no path exists: refused
    hold = float(np.max(robot.static_tensions(robot.task.x0, 13.0)))
    low = _with_tension_bounds(robot, hi=0.5 * hold)
    refused = TPBVPSolver(low, "rigid").solve(13.0)
    assert not refused.success
    assert refused.status is not SolveStatus.SUCCESS and "tension" in refused.message + refused.status.name.lower() \
        or refused.status in (SolveStatus.TOLERANCE_NOT_MET, SolveStatus.SINGULAR_JACOBIAN, SolveStatus.WORK_LIMIT)


@pytest.fixture(scope="module")
def flexible_13kg(robot):
    rigid = TPBVPSolver(robot, "rigid").solve(13.0)
    free = TPBVPSolver(robot, "flexible", TPBVPOptions(tension=False)).solve(13.0, 20.0, guess=rigid)
    req = TPBVPSolver(robot, "flexible").solve(13.0, 20.0, guess=rigid)
    return free, req


def test_the_flexible_13kg_path_keeps_its_cables_taut(flexible_13kg):
    free, req = flexible_13kg
    # the minimum-effort path without the bounds rings the springs and pushes on a cable
    assert free.success and free.min_tension < -5.0
    assert req.success, req.message
    ten = req.stats["tension"]
    assert ten["barrier_mu"] > 0 and ten["required"]
    assert ten["min_slack_mesh_N"] >= 0 and ten["min_slack_replay_N"] >= 0  # on the mesh and on the replay
    assert req.min_tension >= 0 and req.accuracy <= 1e-6
    # it is feasible for the constrained problem, so it costs at least the unconstrained
    # optimum, and the barrier moves the effort by little more than its gap bound
    assert req.cost >= free.cost - 1e-6
    assert req.cost - free.cost <= 0.01 * free.cost + ten["gap_bound"]


def test_a_warm_start_keeps_the_barrier_of_its_neighbour(robot, flexible_13kg):
    _, req = flexible_13kg
    nxt = TPBVPSolver(robot, "flexible").solve(14.0, 20.0, guess=req)
    assert nxt.success, nxt.message
    assert nxt.stats["tension"]["barrier_mu"] == req.stats["tension"]["barrier_mu"]
    assert nxt.min_tension >= 0
    assert all(s["barrier_mu"] > 0 for s in nxt.stats["stages"])  # no unconstrained stage first


def test_the_barrier_path_reaches_the_tension_constrained_direct_optimum(robot, flexible_13kg):
    """Independent check: the direct NLP with T >= 0 as a path constraint (N = 80, no barrier)
    finds the same minimum effort as the barrier TPBVP, to well inside the barrier's gap bound
    (measured: 7.71499 against 7.71500; torque-only 7.71392 against 7.71383)."""
    from cable_robot.solvers.direct import solve_direct

    free, req = flexible_13kg
    d = solve_direct(robot, "flexible", payload=13.0, stiffness=20.0, N=80, require_tension=True, guess=req)
    assert d.success, d.message
    assert d.min_tension >= -1e-6 and d.stats["tension"]["required"]
    assert abs(d.cost - req.cost) <= 2e-4 * req.cost
    assert abs(d.cost - req.cost) < req.stats["tension"]["gap_bound"]
    assert d.cost > free.cost  # the bound is active: taut cables cost effort, in both methods


def test_a_short_rigid_move_whose_torques_all_saturate_keeps_its_cables_taut(robot):
    """tf = 0.6 s at 6.8 kg (the direct DLCC is 7.0 kg): at t = 0 every torque of the
    torque-state path sat on the motor line, where the clip's slope is 0, so the tension
    barrier had no lever and cable 3 stayed 3.2 N below its bound whatever its width
    (TENSION_VIOLATED; the rigid DLCC stopped at 5.42 kg). The torque barrier keeps the
    commanded torques inside the line, and the halving tightening reaches a taut path."""
    from cable_robot.solvers.method import DirectSolver

    short = robot.with_duration(0.6)
    seed = DirectSolver(short, "rigid").solve(6.8)
    assert seed.success
    res = TPBVPSolver(short, "rigid", TPBVPOptions()).solve(6.8, guess=seed)
    assert res.success and res.verified, res.message
    assert res.torque_state is not None and res.stats["torque_state"]["torque_barrier_m"] == pytest.approx(0.05)
    assert res.min_tension >= 0.0 and res.stats["tension"]["min_slack_replay_N"] >= 0.0
    assert np.all(res.tau <= res.upper + 1e-9) and np.all(res.tau >= res.lower - 1e-9)


def test_a_torque_past_the_line_is_tightened_and_the_next_try_starts_at_its_barrier(robot):
    """tf = 0.8 s at 19.26 kg (the direct DLCC is 19.66 kg), from the direct path: the relaxed
    torque barrier first lets torques past the motor line (BOUNDS_VIOLATED when only the
    tensions were tightened; the rigid search stopped at 15.94 kg), and the tightening now
    takes them back. The next payload's try starts at this one's barrier, not at 1 N again."""
    from cable_robot.solvers.method import DirectSolver

    short = robot.with_duration(0.8)
    solver = TPBVPSolver(short, "rigid", TPBVPOptions())
    res = solver.solve(19.26, guess=DirectSolver(short, "rigid").solve(19.26))
    assert res.success and res.verified, res.message
    assert np.all(res.tau <= res.upper + 1e-9) and np.all(res.tau >= res.lower - 1e-9)
    delta = res.stats["tension"]["barrier_delta"]
    assert delta < 1.0  # tightened
    nxt = solver.solve(19.36, guess=res)
    assert nxt.success and nxt.stats["torque_state"]["warm_start_payload_kg"] == 19.26
    assert nxt.stats["tension"]["barrier_delta"] <= delta
    assert nxt.stats["node_evaluations"] < res.stats["node_evaluations"]


def test_a_failed_start_from_a_direct_path_is_tried_once_more_with_a_wider_barrier(robot, monkeypatch):
    """A flexible `rest` try from a direct path whose start with the final barrier fails is
    run once more from the same path with DIRECT_SEED_BARRIER, then tightened by halves (at
    K = 20 N m/rad, tf = 0.6 s and 6.5 kg: TOLERANCE_NOT_MET before, SUCCESS after, in 19 s;
    here the first run's failure is staged at 13 kg, tf = 1 s, which converges at once)."""
    import types

    from cable_robot.solvers.bvp.outcome import BVPStatus
    from cable_robot.solvers.method import DirectSolver
    from cable_robot.solvers.tension_stages import DIRECT_SEED_BARRIER, HALVING_TIGHTEN

    seed = DirectSolver(robot, "flexible").solve(13.0, 20.0)
    solver = TPBVPSolver(robot, "flexible", TPBVPOptions())
    real, calls, schedules = solver._homotopy, [], []

    def homotopy(*args, barrier, tried_full, **kw):
        calls.append((barrier, tried_full))
        if len(calls) == 1:  # the start with the final barrier "fails"
            sol = types.SimpleNamespace(status=BVPStatus.TOLERANCE_NOT_MET, x=args[0], y=args[1], niter=0)
            return sol, False
        return real(*args, barrier=barrier, tried_full=tried_full, **kw)

    stages = solver._tension_stages

    def tension_stages(*args, schedule=None, **kw):
        schedules.append(schedule)
        return stages(*args, schedule=schedule, **kw)

    monkeypatch.setattr(solver, "_homotopy", homotopy)
    monkeypatch.setattr(solver, "_tension_stages", tension_stages)
    res = solver.solve(13.0, 20.0, guess=seed)
    # no smoothing schedule after the first start (it diverged from direct paths): the retry instead
    assert calls == [(TPBVPOptions().barrier_final, True), (DIRECT_SEED_BARRIER, True)]
    assert schedules == [HALVING_TIGHTEN] and res.stats["direct_seed_retry"] is True
    assert res.success, res.message


@pytest.mark.slow
def test_a_short_flexible_move_from_its_direct_path_reaches_a_taut_path(robot):
    """The case of the retry above, in full (about 20 s): K = 20 N m/rad, tf = 0.6 s, 6.5 kg
    (the direct DLCC is 7.1 kg)."""
    from cable_robot.solvers.method import DirectSolver

    short = robot.with_duration(0.6)
    seed = DirectSolver(short, "flexible").solve(6.5, 20.0)
    res = TPBVPSolver(short, "flexible", TPBVPOptions()).solve(6.5, 20.0, guess=seed)
    assert res.success and res.verified and res.stats["direct_seed_retry"], res.message
    assert res.min_tension >= 0.0 and res.stats["tension"]["min_slack_replay_N"] >= 0.0
