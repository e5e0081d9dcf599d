"""Continuation in the move's duration (solvers/duration_continuation.py, guesses.rescaled)."""

import dataclasses

import numpy as np
import pytest

from cable_robot.solvers.guesses import rescaled
from cable_robot.solvers.result import SolveStatus, TrajectoryResult


def _fake(nx: int, m: int = 6, tf: float = 1.0) -> TrajectoryResult:
    t = np.linspace(0.0, tf, 5)
    x = np.arange(nx * 5, dtype=float).reshape(nx, 5) + 1.0
    z = np.zeros((6, 5))
    return TrajectoryResult(model="rigid" if nx == 2 * m else "flexible", payload=1.0, stiffness=None,
                            boundary="rest", t=t, x=x, psi=-x, tau=z, tau_mid=z[:, :4], upper=z, lower=z,
                            tension=z, cable_lengths=z, motor_speed=z, success=True, status=SolveStatus.SUCCESS,
                            message="", accuracy=0.0, max_residual=0.0, cost=0.0, stats={})


@pytest.mark.parametrize("nx", [12, 24])
def test_rescaled_stretches_time_and_scales_rates_and_costates(nx):
    res = _fake(nx)
    out = rescaled(res, 0.5, 6)  # s = 1/2
    rate = (np.arange(nx) // 6) % 2 == 1  # rigid [X, Xd]; flexible [X, Xd, beta', betad']
    assert rate.sum() == nx // 2
    np.testing.assert_allclose(out.t, 0.5 * res.t)
    np.testing.assert_array_equal(out.x[~rate], res.x[~rate])  # the poses and motor angles keep their path
    np.testing.assert_allclose(out.x[rate], 2.0 * res.x[rate])  # rates 1/s
    np.testing.assert_allclose(out.psi[rate], 4.0 * res.psi[rate])  # 1/s^2
    np.testing.assert_allclose(out.psi[~rate], 8.0 * res.psi[~rate])  # 1/s^3
    back = rescaled(out, 1.0, 6)
    np.testing.assert_allclose(back.x, res.x) and np.testing.assert_allclose(back.psi, res.psi)
    assert res.t[-1] == 1.0  # the input is not changed


def test_rescaled_finds_the_motor_blocks_of_a_redundant_robot():
    """k = 3, n = 4 (the point mass): [X (3), Xd (3), beta' (4), beta'd (4)], 14 rows."""
    res = _fake(14)
    out = rescaled(res, 0.5, 3)
    rate = np.r_[np.zeros(3), np.ones(3), np.zeros(4), np.ones(4)].astype(bool)
    np.testing.assert_array_equal(out.x[~rate], res.x[~rate])
    np.testing.assert_allclose(out.x[rate], 2.0 * res.x[rate])
    np.testing.assert_allclose(out.psi[rate], 4.0 * res.psi[rate])


def test_a_short_move_is_reached_from_a_longer_one(robot):
    """At tf = 0.6 s the rigid solve from the quintic diverges (at every payload, 0 kg too);
    from the converged 0.9 s path, stretched, it converges, and its torques replay to the goal.
    Without the continuation (duration_rungs = 0) it fails as before."""
    from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver

    short = robot.with_duration(0.6)
    opts = TPBVPOptions(tension=False)
    res = TPBVPSolver(short, "rigid", opts).solve(4.0)
    steps = res.stats["duration_continuation"]
    assert res.success and res.verified and res.t[-1] == pytest.approx(0.6)
    assert steps[0] == {**steps[0], "tf_s": pytest.approx(0.9), "cold": True, "status": "SUCCESS"}
    assert steps[-1]["tf_s"] == pytest.approx(0.6) and not steps[-1]["cold"]
    assert res.stats["node_evaluations"] == steps[-1]["node_evaluations"]  # one work account for all
    plain = TPBVPSolver(short, "rigid", dataclasses.replace(opts, duration_rungs=0)).solve(4.0)
    assert not plain.success and "duration_continuation" not in plain.stats
    # a converged cold solve never continues
    assert "duration_continuation" not in TPBVPSolver(robot, "rigid", opts).solve(4.0).stats


def test_a_long_move_is_reached_from_a_shorter_one(robot):
    """At tf = 20 s the unconstrained first stage diverges on its first mesh: the length is the
    trouble, and the longer durations fail too (30, 45, 67.5 s). The continuation then comes
    from 20 / 1.5 = 13.3 s, and the path replays to the goal."""
    from cable_robot.solvers.tpbvp import TPBVPSolver

    res = TPBVPSolver(robot.with_duration(20.0), "rigid").solve(13.0)
    steps = res.stats["duration_continuation"]
    assert res.success and res.verified and res.t[-1] == pytest.approx(20.0)
    assert [s["tf_s"] for s in steps[:3]] == pytest.approx([30.0, 45.0, 67.5])
    assert all(s["cold"] and s["status"] != "SUCCESS" for s in steps[:3])
    assert steps[3] == {**steps[3], "tf_s": pytest.approx(20.0 / 1.5), "cold": True, "status": "SUCCESS"}
    assert steps[-1]["tf_s"] == pytest.approx(20.0) and not steps[-1]["cold"]


def test_the_continuation_is_charged_to_the_solve_s_work_cap(robot):
    """A cap that the failed first solve exhausts leaves nothing for longer durations."""
    from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver

    res = TPBVPSolver(robot.with_duration(0.6), "rigid", TPBVPOptions(tension=False)).solve(4.0, max_evaluations=5_000)
    assert res.status is SolveStatus.WORK_LIMIT and res.stats["node_evaluations"] < 10_000
    assert "duration_continuation" not in res.stats


def test_each_continuation_solve_gets_a_share_of_what_is_left():
    from cable_robot.solvers.bvp.budget import Meter
    from cable_robot.solvers.duration_continuation import STEP_SHARE, _share

    m = Meter(max_evaluations=1_000_000, evaluations=100_000)
    sub = _share(m, STEP_SHARE)
    assert sub.max_evaluations == 250_000 and sub.evaluations == 0 and sub.time_limit is None
    assert _share(Meter(max_evaluations=1_000_000, evaluations=900_000), 0.25).max_evaluations == 100_000
    assert _share(Meter(), 0.25).max_evaluations is None  # no cap, none shared
    timed = _share(Meter(time_limit=1e6), 0.25)
    assert timed.time_limit is not None and 0 < timed.time_limit <= 1e6
