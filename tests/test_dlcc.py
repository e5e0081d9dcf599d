"""Payload searches (MODEL.md section 6) on small, coarse cases."""

import dataclasses

import pytest

from solvers.dlcc import dlcc
from solvers.tpbvp import TPBVPOptions, TPBVPSolver

FAST = TPBVPOptions(max_nodes=1500, smoothing=(0.0,))


@pytest.fixture(scope="module")
def rigid_bisect(robot):
    return dlcc(robot, "rigid", method="bisect", m0=18.0, step=3.0, tol=0.5, options=FAST)


def test_bisect_brackets_the_limit(rigid_bisect):
    res = rigid_bisect
    assert res.success, res.message
    assert res.upper - res.dlcc <= 0.5
    assert res.best is not None and res.best.success and res.best.payload == res.dlcc
    feasible = [t.payload for t in res.tries if t.feasible]
    infeasible = [t.payload for t in res.tries if not t.feasible]
    assert max(feasible) == res.dlcc and min(infeasible) == res.upper
    assert all(t.message for t in res.tries if not t.feasible)  # every failure says why
    # the limit is a torque limit: the best path saturates a motor
    assert res.best.peak_torque_ratio > 0.99


def test_rest_capacity_exceeds_static_capacity(robot, rigid_bisect):
    """MODEL.md 5: a `rest` optimum may start the load falling, so it can exceed statics."""
    assert rigid_bisect.dlcc > robot.static_capacity()


def test_increment_matches_bisect_to_its_step(robot, rigid_bisect):
    # Near the limit a try is decided by the node cap, and the cap bites differently
    # depending on the warm start's mesh, so feasibility is not exactly monotone in the
    # payload: with max_nodes = 1500 the bisection rejects 22.9 kg while the increments
    # (from a coarser mesh) still carry 23.5 kg. The two searches agree to within the
    # increment step plus the bisection tolerance.
    res = dlcc(robot, "rigid", method="increment", m0=rigid_bisect.dlcc - 1.0, step=1.0, options=FAST)
    assert res.success
    assert abs(res.dlcc - rigid_bisect.dlcc) <= 1.0 + 0.5 + 1e-9
    assert all(t.feasible == (t.status == "SUCCESS") for t in res.tries)


def test_infeasible_start_is_reported(robot):
    res = dlcc(robot, "rigid", m0=60.0, options=FAST)
    assert not res.success and "already infeasible" in res.message and len(res.tries) == 1


def test_bad_arguments(robot):
    with pytest.raises(ValueError, match="method"):
        dlcc(robot, "rigid", method="golden")


def test_require_tension_rejects_slack_flexible_paths(robot):
    """MODEL.md 3: the flexible `rest` optimum at 13 kg drives cables slack, so T >= 0 rejects it."""
    res = dlcc(robot, "flexible", 5.0, m0=13.0, require_tension=True, options=TPBVPOptions(max_nodes=3000))
    assert not res.success and len(res.tries) == 1
    assert res.tries[0].status == "NEGATIVE_TENSION" and "slack" in res.tries[0].message
    assert "already infeasible" in res.message


def test_hint_jumps_to_a_bracket(robot):
    start = TPBVPSolver(robot, "rigid").solve(13.0)
    res = dlcc(robot, "rigid", m0=13.0, tol=0.5, start=start, hint=23.0, options=FAST)
    assert res.success, res.message
    pay = [t.payload for t in res.tries]
    assert pay[0] == 13.0 and res.tries[0].feasible  # the start, judged, not re-solved
    assert pay[1] == pytest.approx(23.0 - 1.0)  # hint - max(2 tol, 0.5% hint)
    assert res.upper - res.dlcc <= 0.5 and len(res.tries) <= 6


def test_bad_hint_and_start(robot):
    start = TPBVPSolver(robot, "rigid").solve(13.0)
    with pytest.raises(ValueError, match="hint"):
        dlcc(robot, "rigid", method="increment", hint=20.0)
    with pytest.raises(ValueError, match="start"):
        dlcc(robot, "rigid", m0=14.0, start=start)
    with pytest.raises(ValueError, match="adaptive_limit"):
        dlcc(robot, "rigid", adaptive_limit=0.5)
    other_k = dataclasses.replace(start, model="flexible", stiffness=5.0)
    with pytest.raises(ValueError, match="stiffness"):
        dlcc(robot, "flexible", 20.0, m0=13.0, start=other_k)
