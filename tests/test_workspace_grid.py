"""The goals of a capacity map (cable_robot/app/workspace/grid.py): counts, ranges, poses from a
file, the lattice's order and the default box around the static workspace."""

from __future__ import annotations

import numpy as np
import pytest

from cable_robot.app.workspace import grid as g
from cable_robot.errors import ParameterError
from cable_robot.static_workspace import pose_capacity


@pytest.mark.parametrize("text, counts", [("5x5x2", (5, 5, 2)), ("5x5", (5, 5, 1)), ("3", (3, 1, 1)),
                                          ("4X3x1", (4, 3, 1))])
def test_counts(text, counts):
    assert g.parse_counts(text, 3) == counts


@pytest.mark.parametrize("text", ["", "5x0", "axb", "5x5x2x2", "2.5x2"])
def test_bad_counts_say_what_a_grid_is(text):
    with pytest.raises(ParameterError, match="--grid takes up to 3 whole numbers >= 1 joined by 'x'"):
        g.parse_counts(text, 3)


def test_ranges_and_poses():
    assert g.parse_range("-0.3:0.3", "x") == (-0.3, 0.3)
    assert g.parse_range("1.8", "z") == (1.8, 1.8)
    for bad in ("0.3:-0.3", "a:b", "1:2:3", "nan"):
        with pytest.raises(ParameterError, match="--x takes a range low:high"):
            g.parse_range(bad, "x")
    assert g.parse_pose("0,0,1.5", 3, "start") == (0.0, 0.0, 1.5)
    with pytest.raises(ParameterError, match="--start takes 6 numbers"):
        g.parse_pose("0,0,1.5", 6, "start")


def test_the_lattice_runs_x_fastest_at_the_fixed_orientation():
    grid = g.GoalGrid(axes=(0, 1, 2), counts=(3, 2, 2), box=((-1, 1), (0, 1), (1.5, 1.8)),
                      fixed=(9.0, 9.0, 9.0, 0.1, 0.2, 0.3))
    P = grid.poses()
    assert P.shape == (12, 6)
    np.testing.assert_allclose(P[:3, 0], [-1, 0, 1])
    np.testing.assert_allclose(P[:6, 2], 1.5)
    np.testing.assert_allclose(P[6:, 2], 1.8)
    np.testing.assert_allclose(P[:, 3:], np.tile([0.1, 0.2, 0.3], (12, 1)))
    assert len({tuple(p) for p in P}) == 12


def test_a_grid_too_large_or_with_a_flat_range_is_refused():
    with pytest.raises(ParameterError, match="more than 10000"):
        g.GoalGrid(axes=(0, 1, 2), counts=(100, 100, 2), box=((0, 1),) * 3, fixed=(0.0,) * 6)
    with pytest.raises(ParameterError, match="low < high for more than one"):
        g.GoalGrid(axes=(0, 1), counts=(3, 1), box=((1, 1), (0, 0)), fixed=(0.0,) * 6)


def test_poses_from_a_file(tmp_path):
    f = tmp_path / "goals.txt"
    f.write_text("# x y z\n0.1, 0.1, 1.8\n\n0.0 0.2 1.6  # a comment\n")
    np.testing.assert_allclose(g.read_poses(f, 3), [[0.1, 0.1, 1.8], [0.0, 0.2, 1.6]])
    f.write_text("0.1, 0.1\n")
    with pytest.raises(ParameterError, match="line 1: a pose is 3 finite numbers"):
        g.read_poses(f, 3)
    f.write_text("# nothing\n")
    with pytest.raises(ParameterError, match="holds no pose"):
        g.read_poses(f, 3)
    with pytest.raises(ParameterError, match="cannot read it"):
        g.read_poses(tmp_path / "missing.txt", 3)


def test_the_default_box_is_the_static_workspace_at_the_task_heights(robot):
    axes = g.position_axes(robot)
    assert axes == (0, 1, 2) and g.axis_names(robot)[:4] == ("x", "y", "z", "psi")
    box = g.default_box(robot, axes, (5, 5, 2), robot.task.xf, [None, None, None])
    assert box[2] == (1.5, 1.8)  # the task's start and goal heights
    for j in (0, 1):
        lo, hi = box[j]
        assert -1.1 < lo < 0 < hi < 1.1
    # the box's corners are outside, its edge midpoints on the x axis inside, and just beyond is outside
    corner = (box[0][1], box[1][1], 1.8, 0.0, 0.0, 0.0)
    assert not pose_capacity(robot, corner).inside
    assert pose_capacity(robot, (box[0][1], 0.0, 1.8, 0.0, 0.0, 0.0)).inside
    assert not pose_capacity(robot, (box[0][1] + 0.1, 0.0, 1.8, 0.0, 0.0, 0.0)).inside


def test_given_ranges_are_kept_and_a_box_with_no_pose_inside_is_refused(robot):
    box = g.default_box(robot, (0, 1, 2), (2, 2, 1), robot.task.xf, [(-0.1, 0.1), None, (1.7, 1.7)])
    assert box[0] == (-0.1, 0.1) and box[2] == (1.7, 1.7)
    # 1 m above the anchor plane (z points down): the cables, which pull towards it, cannot hold the weight
    with pytest.raises(ParameterError, match="static workspace; give the ranges"):
        g.default_box(robot, (0, 1, 2), (3, 3, 1), robot.task.xf, [None, None, (-1.0, -1.0)])


def test_a_chain_with_one_prismatic_joint_needs_a_file_of_poses():
    class Structure:
        joint_types = ("prismatic", "revolute")
        joint_names = ("joint_z", "joint_phi")

    class Robot:
        name = "pendulum"
        structure = Structure()

    with pytest.raises(ParameterError, match="give the goals as a file with --poses"):
        g.position_axes(Robot())
