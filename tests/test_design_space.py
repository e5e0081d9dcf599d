"""Design spaces (cable_robot.design): the map p -> anchors, constraints, the design file,
Robot.with_geometry against a loaded URDF of the same anchors, and the export."""

from __future__ import annotations

import numpy as np
import pytest

from cable_robot.design import design_space, design_texts, read_design_file, write_design
from cable_robot.errors import ParameterError, PoseError

X = np.array([0.05, -0.02, 1.6, 0.05, -0.03, 0.02])


def space(robot, **data):
    return design_space({"robot": "x", **data}, robot, source="test.toml")


def test_the_robots_own_design_is_the_start(robot):
    sp = space(robot, base={"radius": [0.8, 1.2], "rotation_deg": [-60, 60], "angles_deg": [-20, 20]},
               platform={"radius": [0.2, 0.5]})
    a, b = sp.anchors(sp.initial)
    np.testing.assert_allclose(a, robot.structure.base_anchor_positions, atol=1e-12)
    np.testing.assert_allclose(b, robot.structure.platform_anchor_positions, atol=1e-12)
    assert sp.names[:2] == ["base.radius", "base.rotation_deg"] and sp.size == 2 + 6 + 1
    assert sp.initial[0] == pytest.approx(np.mean(np.hypot(*robot.structure.base_anchor_positions[:, :2].T)))


def test_a_third_of_a_turn_maps_the_three_fold_robot_onto_itself(robot):
    """The bundled base has three anchor pairs 120 deg apart: turned by 120 deg, the set of
    anchors is the same (each pair takes the next one's place)."""
    sp = space(robot, base={"rotation_deg": [-180, 180]})
    a, _ = sp.anchors([120.0])
    a0 = robot.structure.base_anchor_positions
    d = np.linalg.norm(a[:, None, :] - a0[None, :, :], axis=2)
    assert np.all(d.min(axis=1) < 1e-12)
    assert not np.allclose(a, a0)


def test_a_pair_turns_its_two_anchors_together(robot):
    sp = space(robot, base={"pairs": [[0, 1], [2, 3], [4, 5]], "pair_angles_deg": [-40, 40]})
    assert sp.names == ["base.pair_0_deg", "base.pair_1_deg", "base.pair_2_deg"]
    a, _ = sp.anchors([0.0, 30.0, 0.0])
    a0 = robot.structure.base_anchor_positions
    np.testing.assert_allclose(a[[0, 1, 4, 5]], a0[[0, 1, 4, 5]], atol=1e-12)
    turn = np.deg2rad(30.0)
    rot = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
    np.testing.assert_allclose(a[[2, 3]], a0[[2, 3]] @ rot.T, atol=1e-12)
    assert np.linalg.norm(a[2] - a[3]) == pytest.approx(np.linalg.norm(a0[2] - a0[3]))  # the pair keeps its gap
    with pytest.raises(ParameterError, match="each anchor in one group"):
        space(robot, base={"pairs": [[0, 1], [1, 2]], "pair_angles_deg": [-40, 40]})
    with pytest.raises(ParameterError, match="need pairs"):
        space(robot, base={"pair_angles_deg": [-40, 40]})


def test_a_height_raises_the_anchors(robot):
    sp = space(robot, base={"height": [-0.5, 0.5]}, platform={"height": 0.01})
    a, b = sp.anchors([0.2])
    np.testing.assert_allclose(a[:, 2], robot.structure.base_anchor_positions[:, 2] - 0.2)
    np.testing.assert_allclose(a[:, :2], robot.structure.base_anchor_positions[:, :2])
    np.testing.assert_allclose(b[:, 2], robot.structure.platform_anchor_positions[:, 2] - 0.01)  # fixed, not free
    assert sp.names == ["base.height"] and sp.fixed == {"platform.height": 0.01}


def test_radius_scales_the_horizontal_distances_and_keeps_the_heights(robot):
    sp = space(robot, base={"radius": [0.5, 2.0]})
    r0 = sp.initial[0]
    a, _ = sp.anchors([2 * r0 / 1.5])
    a0 = robot.structure.base_anchor_positions
    np.testing.assert_allclose(a[:, :2], a0[:, :2] * 2 / 1.5, atol=1e-12)
    np.testing.assert_allclose(a[:, 2], a0[:, 2])


def test_anchor_coordinates_and_the_room_and_spacing_constraints(robot):
    sp = space(robot, kind="anchors", anchors={"base_anchor_1": {"x": [-1.5, 1.5], "y": [0.0, 1.5]}},
               constraints={"min_spacing": 0.2, "room": {"lower": [-1.2, -1.2, -0.1], "upper": [1.2, 1.2, 0.1]}})
    assert sp.names == ["base_anchor_1.x", "base_anchor_1.y"]
    a0 = robot.structure.base_anchor_positions
    assert sp.initial.tolist() == pytest.approx(a0[1, :2].tolist())
    assert sp.violations(sp.initial) == []
    near = a0[0, :2] + [0.05, 0.0]  # within 0.2 m of anchor 0
    assert any("base anchors 0 and 1" in v for v in sp.violations(near))
    assert any("x <= 1.2 m (room)" in v for v in sp.violations([1.4, 0.5]))
    with pytest.raises(ParameterError, match="outside its bounds"):
        sp.check([2.0, 0.5])


@pytest.mark.parametrize("data, match", [
    ({"base": {"radius": [1.2, 0.8]}}, "lower < upper"),
    ({"base": {"radius": "wide"}}, r"\[lower, upper\]"),
    ({"base": {"radus": [0.8, 1.2]}}, "unknown key.*radus"),
    ({"base": {"angle_9_deg": [-5, 5]}}, "anchors 0..5"),
    ({"kind": "anchors", "anchors": {"base_anchor_7": {"x": [0, 1]}}}, "i in 0..5"),
    ({"kind": "anchors", "base": {"radius": [0.8, 1.2]}}, "belongs to kind"),
    ({"kind": "spiral", "base": {"radius": [0.8, 1.2]}}, "circle.*anchors"),
    ({}, "no free parameter"),
    ({"base": {"radius": [0.8, 1.2]}, "objective": {"combine": "best"}}, "weighted.*worst"),
    ({"base": {"radius": [0.8, 1.2]}, "moves": [{"x0": [0, 0, 1.5], "tf": 1}]}, "6 finite numbers"),
    ({"base": {"radius": [0.8, 1.2]}, "constraints": {"room": {"lower": [0, 0, 0]}}}, "room must be"),
])
def test_a_bad_design_file_is_named_with_its_fix(robot, data, match):
    with pytest.raises(ParameterError, match=match) as info:
        space(robot, **data)
    assert "test.toml" in str(info.value)


def test_the_bundled_design_file_reads(robot):
    from cable_robot.app.design.command import default_design_path

    data, robot_path = read_design_file(default_design_path())
    assert robot_path.name == "default_robot.toml"
    sp = design_space(data, robot)
    assert sp.names[0] == "base.radius" and (sp.lower[0], sp.upper[0]) == (0.8, 1.2)
    assert sp.violations(sp.initial) == []


def test_with_geometry_is_the_robot_a_urdf_of_those_anchors_loads(robot, tmp_path):
    """Two ways to the same robot: the parametric kinematics with the anchors bound, and the
    URDF written with them, loaded through the bridge."""
    import cable_robot
    from cable_robot.config import default_robot_path

    sp = space(robot, base={"radius": [0.8, 1.2], "rotation_deg": [-60, 60]}, platform={"rotation_deg": [-30, 30]})
    p = [0.9, 17.0, -8.0]
    a, b = sp.anchors(p)
    moved = robot.with_geometry(a, b, name="moved")
    urdf, toml = design_texts(robot, a, b, "moved", toml_text=default_robot_path().read_text(),
                              urdf_text=robot.structure.path.read_text(), note="a test")
    loaded = cable_robot.load_robot(write_design(tmp_path, "moved", urdf, toml))
    assert loaded.name == moved.name == "moved"
    np.testing.assert_allclose(loaded.jacobian(X), moved.jacobian(X), atol=1e-12)
    np.testing.assert_allclose(loaded.static_tensions(X, 13.0), moved.static_tensions(X, 13.0), atol=1e-9)
    np.testing.assert_allclose(loaded.theta(), moved.theta(), atol=1e-12)
    assert not np.allclose(moved.jacobian(X), robot.jacobian(X))
    assert "a test" in toml.splitlines()[0]


def test_a_design_builds_nothing_new(robot):
    """The parametric models (whose generated code takes the geometry as an input) are shared by
    every design, so an optimiser compiles nothing."""
    model = robot.parametric_drive_model("rigid")
    moved = robot.with_geometry(robot.structure.base_anchor_positions * 0.9)
    assert moved.parametric_drive_model("rigid") is model
    assert not np.allclose(moved.theta(), robot.theta())


def test_an_anchor_that_does_not_hang_from_its_frame_cannot_be_exported(robot):
    text = robot.structure.path.read_text().replace(
        '<joint name="base_anchor_2_joint" type="fixed">\n    <parent link="base" />',
        '<joint name="base_anchor_2_joint" type="fixed">\n    <parent link="base_anchor_1" />', 1)
    assert "base_anchor_1\" />" in text
    with pytest.raises(ParameterError, match="base_anchor_2 hangs from 'base_anchor_1'"):
        design_texts(robot, robot.structure.base_anchor_positions, robot.structure.platform_anchor_positions, "x",
                     toml_text='urdf = "a.urdf"\n', urdf_text=text)


def test_with_geometry_checks_its_input_and_the_task_poses(robot):
    with pytest.raises(ParameterError, match="6 x 3"):
        robot.with_geometry(np.zeros((5, 3)))
    below = robot.structure.base_anchor_positions.copy()
    below[:, 2] = 3.0  # every base anchor below the platform: the cables cannot hold it up
    with pytest.raises(PoseError):
        robot.with_geometry(below)
