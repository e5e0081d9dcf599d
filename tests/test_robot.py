"""The loaded robot (cable_robot/robot.py): boundary states, parameters, the drive-model cache."""

import numpy as np
import pytest

from cable_robot.errors import ParameterError


def test_boundary_states_of_both_models(robot):
    x0, xf, p = robot.boundary_states("rigid", 13.0)
    np.testing.assert_array_equal(x0, np.r_[robot.task.x0, np.zeros(6)])
    np.testing.assert_array_equal(xf, np.r_[robot.task.xf, np.zeros(6)])
    x0, xf, p = robot.boundary_states("flexible", 13.0, 20.0)
    assert x0.shape == xf.shape == (24,)
    np.testing.assert_array_equal(x0[12:], 0.0)  # beta'(0) = 0, at rest
    r, K = robot.drives.array("pulley_radius"), p["K"]
    np.testing.assert_allclose(p["beta0"], -r * robot.static_tensions(robot.task.x0, 13.0) / K)
    beta_f = np.asarray(robot.kinematics.drum_angles(robot.task.xf, p["beta0"], p["q0"])).ravel()
    np.testing.assert_allclose(xf[12:18], beta_f + r * robot.static_tensions(robot.task.xf, 13.0) / K)
    np.testing.assert_array_equal(xf[18:], 0.0)


def test_stiffness_is_one_value_or_one_per_cable(robot):
    a = robot.flexible_parameters(13.0, 20.0)
    b = robot.flexible_parameters(13.0, [20.0] * 6)
    np.testing.assert_array_equal(a["K"], b["K"])
    for bad in (0.0, -1.0, [20.0] * 5, float("nan")):
        with pytest.raises(ParameterError, match="stiffness") as exc:
            robot.flexible_parameters(13.0, bad)
        assert exc.value.name == "stiffness"


def test_drive_models_are_built_once(robot):
    assert robot.drive_model("rigid") is robot.drive_model("rigid")
    assert robot.drive_model("rigid") is not robot.drive_model("rigid", gravity=False)


def test_with_duration_changes_only_the_task_duration_and_shares_the_models(robot):
    short = robot.with_duration(0.6)
    assert short.task.tf == 0.6 and robot.task.tf == 1.0  # the original is unchanged (frozen)
    assert short.task.x0 == robot.task.x0 and short.task.payload == robot.task.payload
    assert short.drive_model("flexible") is robot.drive_model("flexible")  # nothing rebuilt
    assert robot.with_duration(robot.task.tf) is robot
    for bad in (0.0, -1.0, float("inf"), "abc"):
        with pytest.raises(ParameterError, match="tf") as exc:
            robot.with_duration(bad)
        assert exc.value.name == "tf"


def test_bad_payload_and_kind(robot):
    with pytest.raises(ParameterError, match="payload") as exc:
        robot.boundary_states("rigid", -1.0)
    assert exc.value.value == -1.0
    with pytest.raises(ParameterError, match="kind"):
        robot.boundary_states("elastic", 13.0)


def test_static_capacity_bounds_the_holding_torques(robot):
    cap = robot.static_capacity()
    tau_s = robot.drives.array("stall_torque")
    worst = max(np.max(robot.holding_torques(X, cap) / tau_s) for X in (robot.task.x0, robot.task.xf))
    assert worst == pytest.approx(1.0, abs=1e-9)
    assert robot.static_capacity(poses=[robot.task.x0]) >= cap


# ---- the task's poses must lie in the static workspace (checked when the Robot is built) -------
def _with_task(robot, **poses):
    import dataclasses

    from cable_robot import Task

    t = robot.task
    task = Task(x0=poses.get("x0", t.x0), xf=poses.get("xf", t.xf), tf=t.tf, payload=poses.get("payload", t.payload))
    return dataclasses.replace(robot, config=dataclasses.replace(robot.config, task=task))


@pytest.mark.parametrize("key, pose, error, fragments", [
    ("x0", [0.0, 0.0, 10.0, 0.0, 0.0, 0.0], "PoseError", ["z = 10 m", "joint 'joint_z'", "[-5, 5]"]),
    ("x0", [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "SingularPoseError", ["singular", "condition number inf"]),
    ("xf", [0.5, 0.0, 1.5, 0.0, 0.0, 0.0], "NegativeTensionError", ["13 kg", "{3: -14.69", "not > 0"]),
    ("xf", [0.0, 0.0, -1.5, 0.0, 0.0, 0.0], "NegativeTensionError", ["not > 0", "cannot hold"]),
])
def test_task_pose_outside_the_workspace(robot, key, pose, error, fragments):
    import cable_robot.errors

    with pytest.raises(getattr(cable_robot.errors, error)) as exc:
        _with_task(robot, **{key: pose})
    assert type(exc.value).__name__ == error
    msg = str(exc.value)
    for frag in [str(robot.config.source), "[task]", f"{key} = {pose}", "Fix", *fragments]:
        assert frag in msg, f"{frag!r} not in {msg!r}"
    assert exc.value.name == key and exc.value.value == pose


def test_task_pose_checks_accept_the_bundled_tasks(robot, wide_robot):
    for rob in (robot, wide_robot):
        assert _with_task(rob).task == rob.task
    same = _with_task(robot, xf=robot.task.x0)  # x0 == xf: a hold task, allowed
    assert same.task.xf == robot.task.x0
    assert np.all(robot.static_tensions(robot.task.x0, 25.0) > 0)  # heavier than the task: still computed


def test_slack_cables_counts_zero_tension_as_slack():
    from cable_robot.statics import slack_cables

    G = np.array([0.0, 0.0, 170.0, 0.0, 0.0, 0.0])
    assert slack_cables([30.0, 0.0, 1e-12, -1.0, 2.0, 5.0], G) == {1: 0.0, 2: 0.0, 3: -1.0}
    assert slack_cables([30.0, 1e-3, 2.0, 5.0, 1.0, 1.0], G) == {}
