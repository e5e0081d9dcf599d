"""Why a request is infeasible, from the static capacity and the move's demand on the motors
(cable_robot/app/diagnosis.py)."""

import math

import pytest

from cable_robot.app.diagnosis import capacity_hint, hold_infeasible, tension_warnings


def test_a_hold_payload_above_the_static_capacity_is_explained_with_the_way_out():
    msg = hold_infeasible("rigid", 20.0, 18.629)
    assert "20 kg exceeds the static capacity 18.63 kg by 1.37 kg" in msg
    assert "not solved" in msg and "cable-robot dlcc --model rigid --boundary hold" in msg


def test_a_rest_hint_only_above_the_static_capacity():
    assert capacity_hint("flexible", "rest", 18.0, 18.629) is None
    assert capacity_hint("flexible", "hold", 25.0, 18.629) is None  # hold is refused, not hinted
    assert capacity_hint("flexible", "rest", 25.0, math.inf) is None
    hint = capacity_hint("flexible", "rest", 25.0, 18.629)
    assert "above the static capacity" in hint and "cable-robot dlcc --model flexible" in hint


def test_the_suggested_dlcc_command_keeps_the_requests_settings():
    """A hint that drops the user's K and tf sends them to the default robot's K = 20 at tf = 1 s."""
    from cable_robot.app.diagnosis import dlcc_command

    assert dlcc_command("rigid") == "cable-robot dlcc --model rigid"
    assert dlcc_command("rigid", stiffness=200.0) == "cable-robot dlcc --model rigid"  # no spring to set
    cmd = dlcc_command("flexible", "hold", robot="my robots/r.toml", stiffness=200.0, tf=0.8)
    assert cmd == "cable-robot dlcc --model flexible --robot 'my robots/r.toml' --stiffness 200 --tf 0.8 --boundary hold"
    hint = capacity_hint("flexible", "rest", 200.0, 18.629, dlcc_command("flexible", stiffness=200.0, tf=0.8))
    assert "`cable-robot dlcc --model flexible --stiffness 200 --tf 0.8`" in hint
    assert hold_infeasible("flexible", 20.0, 18.629, "cable-robot dlcc --model flexible --tf 2 --boundary hold") \
        .endswith("`cable-robot dlcc --model flexible --tf 2 --boundary hold`")


def test_a_pushing_cable_is_warned_about_once_and_a_taut_one_not_at_all():
    assert tension_warnings("flexible", 0.0) == [] and tension_warnings("flexible", None) == []
    assert tension_warnings("flexible", -6.5e-7) == []  # a solver's tolerance on a path held taut: no push
    (w,) = tension_warnings("flexible", -2.85)
    assert "-2.85 N" in w and "--tension on" in w


def test_the_smooth_move_demand_scales_with_the_duration(robot):
    """The quintic's drum speeds scale exactly as 1/tf; its torques are a static part plus an
    inertial part in 1/tf^2, so a 20 times shorter move needs far more than 20 times the torque."""
    from cable_robot.app.diagnosis import smooth_move_demand

    torque_1, speed_1 = smooth_move_demand(robot, 13.0)
    torque_05, speed_05 = smooth_move_demand(robot.with_duration(0.05), 13.0)
    assert speed_05 == pytest.approx(20 * speed_1, rel=1e-9)
    assert 0.5 < torque_1 < 1.0 and torque_05 > 100 * torque_1
    assert smooth_move_demand(robot, 23.0)[0] > torque_1  # a heavier load asks more


def test_a_move_too_short_for_the_motors_is_named_and_a_feasible_one_is_not(robot):
    from cable_robot.app.diagnosis import duration_hint

    assert duration_hint(robot, 13.0) is None
    hint = duration_hint(robot.with_duration(0.05), 13.0)
    assert hint is not None and "too short for the motors" in hint and "tf = 0.05 s" in hint
    assert "times the stall torque" in hint and "lengthen the move (--tf" in hint
    # at 0.05 s the empty platform alone asks too much: a lighter payload is not advised
    assert "lower the payload" not in hint and "even with no payload it needs" in hint
    # at 0.3 s the 13 kg move is out of reach but the empty one is not: a lighter payload may help
    short = duration_hint(robot.with_duration(0.3), 13.0)
    assert short is not None and short.endswith("or lower the payload")


def test_a_duration_the_continuation_reached_is_named():
    """A failed solve whose duration continuation converged at another duration names the
    nearest one that carried the payload (K = 0.01 N m/rad at 13 kg: 1.43 s, not 1 s)."""
    from cable_robot.app.diagnosis import continuation_hint

    tried = [{"tf_s": 1.5, "cold": True, "status": "SUCCESS"}, {"tf_s": 1.0, "cold": False, "status": "SINGULAR_JACOBIAN"},
             {"tf_s": 1.2247, "cold": False, "status": "TOLERANCE_NOT_MET"},
             {"tf_s": 1.4262, "cold": False, "status": "SUCCESS"}, {"tf_s": 1.0, "cold": False, "status": "WORK_LIMIT"}]
    hint = continuation_hint({"duration_continuation": tried}, 1.0)
    assert hint is not None and "is carried over tf = 1.43 s" in hint and "too short" in hint and "--tf" in hint
    # converged but refused (a tension check) is named as such, not as carried
    refused = [{"tf_s": 1.5, "cold": True, "status": "TENSION_VIOLATED"}]
    assert "converges over tf = 1.5 s (the duration continuation, TENSION_VIOLATED)" in continuation_hint(
        {"duration_continuation": refused}, 1.0)
    # a shorter duration that converged (a long move continued from shorter ones)
    assert "lighter payload" in continuation_hint({"duration_continuation": [
        {"tf_s": 13.3, "cold": True, "status": "SUCCESS"}]}, 20.0)
    for nothing in ({}, {"duration_continuation": []}, {"duration_continuation": tried[1:3]}):
        assert continuation_hint(nothing, 1.0) is None
