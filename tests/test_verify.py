"""Verification of optimal paths by numeric inverse dynamics and open-loop replay."""

import dataclasses

import numpy as np
import pytest

from cable_robot.solvers.tpbvp import TPBVPSolver
from cable_robot.solvers.verify import verify


@pytest.fixture(scope="module")
def rigid_865(robot):
    return TPBVPSolver(robot, "rigid").solve(8.65)


def test_rigid_optimal_torques_match_inverse_dynamics(robot, rigid_865):
    assert rigid_865.success
    v = verify(robot, rigid_865)
    peak = np.max(np.abs(rigid_865.tau))
    # accelerations come from second-order differences of the velocities on the mesh
    assert v.max_diff < 2e-3 * peak
    assert v.rms_diff < v.max_diff
    assert v.replay_success and v.terminal_pose_error < 5e-3


def test_verification_detects_wrong_torques(robot, rigid_865):
    bad = dataclasses.replace(rigid_865, tau=rigid_865.tau * 1.02)
    v = verify(robot, bad)
    assert v.max_diff > 0.01
    assert v.terminal_pose_error > 10 * verify(robot, rigid_865).terminal_pose_error


def test_flexible_k20_matches_inverse_dynamics(robot, small_study):
    """The paper's verification case: 8.65 kg at K = 20 N m/rad (Fig. 9), on the path the
    session's small study solved (tests/conftest.py), checked here with its own bounds."""
    res = small_study.verification_path
    assert res.success and (res.payload, res.stiffness, res.model) == (8.65, 20.0, "flexible")
    v = verify(robot, res)
    assert v.max_diff < 1e-3 * np.max(np.abs(res.tau))
    assert v.terminal_pose_error < 1e-4
