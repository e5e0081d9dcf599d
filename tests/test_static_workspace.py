"""The static workspace (cable_robot/static_workspace.py): which poses are held at rest, with
how much payload, and why the others are not."""

from __future__ import annotations

import numpy as np
import pytest

from cable_robot.errors import PoseError
from cable_robot.static_workspace import capacity_map, pose_capacity


def test_inside_the_capacity_is_the_robots_static_capacity_at_that_pose(robot):
    for X in (robot.task.x0, robot.task.xf, (0.2, -0.1, 1.7, 0.0, 0.0, 0.0)):
        held = pose_capacity(robot, X)
        assert held.inside and held.reason is None
        assert held.capacity_kg == pytest.approx(robot.static_capacity([X]), rel=1e-12) and held.capacity_kg > 0


def test_at_the_capacity_a_motor_reaches_its_stall_torque(robot):
    """The capacity is the largest payload held: there r T_s = tau_s on some motor, below it on all."""
    X = (0.2, -0.1, 1.7, 0.0, 0.0, 0.0)
    cap = pose_capacity(robot, X).capacity_kg
    torque = robot.drives.array("pulley_radius") * robot.static_tensions(X, cap)
    stall = robot.drives.array("stall_torque")
    assert np.max(torque / stall) == pytest.approx(1.0, abs=1e-9)
    assert np.all(robot.static_tensions(X, cap) > 0)


def test_a_pose_beyond_the_hexagon_has_a_cable_that_would_push(robot):
    held = pose_capacity(robot, (0.45, 0.0, 1.8, 0.0, 0.0, 0.0))
    assert not held.inside and held.capacity_kg == 0.0
    assert "cable 4 would have to push" in held.reason


def test_a_pose_beyond_the_joint_limits_and_a_singular_one_are_outside_with_their_reason(robot):
    beyond = pose_capacity(robot, (0.0, 0.0, 6.0, 0.0, 0.0, 0.0))
    assert not beyond.inside and "joint_z = 6 is beyond the joint's limits [-5, 5]" in beyond.reason
    flat = pose_capacity(robot, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # the platform in the anchor plane
    assert not flat.inside and "singular" in flat.reason


def test_a_pose_that_is_no_pose_of_the_robot_is_an_error(robot):
    with pytest.raises(PoseError, match="6 finite numbers"):
        pose_capacity(robot, (0.0, 0.0, 1.5))


def test_the_redundant_robot_takes_the_linear_programme(eight_cable_robot):
    """n > k: the capacity is the LP's, the largest payload some admissible distribution holds."""
    r = eight_cable_robot
    X = r.task.xf
    held = pose_capacity(r, X)
    assert held.inside and held.capacity_kg == pytest.approx(r.static_capacity([X]), rel=1e-9)
    out = capacity_map(r, [X, (1.5, 0.0, 1.8, 0.0, 0.0, 0.0)])
    assert [h.inside for h in out] == [True, False]


def test_the_point_mass_robot_has_three_coordinates(point_mass_robot):
    r = point_mass_robot
    held = pose_capacity(r, r.task.xf)
    assert held.inside and held.pose == tuple(r.task.xf)
    assert not pose_capacity(r, (0.0, 0.0, 0.0)).inside
