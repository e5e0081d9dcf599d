"""Rerun recordings (cable_robot/recording.py), read back with rerun's own reader."""

import numpy as np
import pytest

from cable_robot.app.recording import (Recording, entity_name, read_recording, record_study, record_trajectory,
                                   scalar_series, tension_colours)
from cable_robot.solvers.tpbvp import TPBVPSolver


@pytest.fixture(scope="module")
def rigid_13(robot):
    return TPBVPSolver(robot, "rigid").solve(13.0)


def test_trajectory_recording_reads_back(robot, rigid_13, tmp_path):
    path = record_trajectory(robot, rigid_13, tmp_path / "r.rrd")
    assert [p.name for p in tmp_path.iterdir()] == ["r.rrd"]  # no temporary file left
    ent = read_recording(path)
    root = "/rest/rigid/13_00kg"
    for i in range(1, robot.n + 1):
        for sub in (f"torque/motor_{i}/tau", f"torque/motor_{i}/upper", f"torque/motor_{i}/lower",
                    f"tension/cable_{i}", f"motor_speed/motor_{i}", f"cable_length/cable_{i}"):
            assert f"{root}/{sub}" in ent, sub
    assert f"{root}/spring_twist/motor_1" not in ent  # rigid drives have no spring
    for sub in ("platform", "platform/outline", "platform/anchors", "cables", "info"):
        assert f"{root}/{sub}" in ent, sub
    assert "/robot/base_anchors" in ent
    # every mesh node is a sample, and the logged torques are the result's
    for i in range(robot.n):
        t, v = scalar_series(ent[f"{root}/torque/motor_{i + 1}/tau"])
        assert t.size == rigid_13.t.size
        np.testing.assert_allclose(t, rigid_13.t, atol=1e-9)
        np.testing.assert_array_equal(v, rigid_13.tau[i])
    t, v = scalar_series(ent[f"{root}/torque/motor_3/upper"])
    np.testing.assert_array_equal(v, rigid_13.upper[2])
    # the 3D cables: one row per frame, six strips each
    cables = ent[f"{root}/cables"]
    assert sum(b.num_rows for b in cables) == min(201, rigid_13.t.size)
    strips = cables[0].column("LineStrips3D:strips").to_pylist()[0]
    assert len(strips) == robot.n
    info = ent[f"{root}/info"]
    props = [b for b in info if "payload_kg" in b.schema.names][0]
    assert props.column("payload_kg").to_pylist()[0] == [13.0]
    assert props.column("status").to_pylist()[0] == ["SUCCESS"]


def test_flexible_recording_has_spring_twist(robot, small_study, tmp_path):
    res = small_study.verification_path  # the 8.65 kg K = 20 `rest` path, solved once per session
    assert (res.model, res.payload, res.stiffness, res.boundary, res.success) == ("flexible", 8.65, 20.0, "rest", True)
    ent = read_recording(record_trajectory(robot, res, tmp_path / "f.rrd"))
    t, twist = scalar_series(ent["/rest/K20/8_65kg/spring_twist/motor_1"])
    assert t.size == res.t.size
    # at rest at t = 0 the spring carries the static tension: K (beta' - beta) = r T_s
    r = robot.drives.array("pulley_radius")[0]
    assert 20.0 * twist[0] == pytest.approx(r * robot.static_tensions(robot.task.x0, 8.65)[0], rel=1e-6)


def test_study_recording_has_every_model_and_payload(robot, small_study, tmp_path):
    ent = read_recording(record_study(robot, small_study, tmp_path / "paper.rrd"))
    roots = {e.split("/torque/")[0] for e in ent if "/torque/" in e}
    assert roots == {"/paper/paths_13_00kg/rigid", "/paper/dlcc/rest/rigid", "/paper/dlcc/hold/rigid",
                     "/paper/verification/K20_8_65kg"}
    assert "/paper/table" in ent
    best = small_study.row("rigid", "rest").indirect.best
    t, v = scalar_series(ent["/paper/dlcc/rest/rigid/torque/motor_5/tau"])
    np.testing.assert_array_equal(v, best.tau[4])


def test_failed_recording_leaves_no_file(robot, rigid_13, tmp_path):
    with pytest.raises(RuntimeError):
        with Recording(tmp_path / "x.rrd") as rec:
            rec.log_robot(robot)
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_tension_colours_mark_slack():
    c = tension_colours(np.array([-1.0, 0.0, 50.0, 100.0]), 100.0)
    assert c.dtype == np.uint8 and c.shape == (4, 3)
    assert tuple(c[0]) == (255, 0, 255)  # slack: magenta
    assert c[1, 2] > c[1, 0] and c[3, 0] > c[3, 2]  # blue when loose, red when taut


def test_entity_names_are_safe():
    assert entity_name("K=20") == "K20" and entity_name("23.50kg") == "23_50kg"
    assert entity_name("a b/c") == "ab_c"


def test_a_point_mass_recording_has_four_cables_and_no_outline(point_mass_robot, tmp_path):
    """n = 4, k = 3: every cable's series and 3-D strip; the carrier is a ball, not a loop."""
    res = TPBVPSolver(point_mass_robot, "rigid").solve(9.0)
    ent = read_recording(record_trajectory(point_mass_robot, res, tmp_path / "pm.rrd"))
    root = "/rest/rigid/9_00kg"
    for i in range(1, 5):
        assert f"{root}/tension/cable_{i}" in ent and f"{root}/torque/motor_{i}/tau" in ent
    assert f"{root}/tension/cable_5" not in ent
    assert f"{root}/platform/outline" not in ent and f"{root}/platform/anchors" in ent
    strips = ent[f"{root}/cables"][0].column("LineStrips3D:strips").to_pylist()[0]
    assert len(strips) == 4


def test_the_platform_outline_is_a_loop_through_distinct_anchors():
    from cable_robot.app.recording import platform_outline

    square = np.array([[1, 1, 0], [-1, -1, 0], [1, -1, 0], [-1, 1, 0], [1, 1, 0]], float)  # one repeated
    ring = platform_outline(square)
    assert ring.shape == (5, 3) and np.array_equal(ring[0], ring[-1])
    angles = np.arctan2(ring[:-1, 1], ring[:-1, 0])
    assert np.all(np.diff(angles) > 0)  # around, not across
    assert platform_outline(np.zeros((4, 3))) is None
