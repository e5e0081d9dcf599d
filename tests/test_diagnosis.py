"""Why a request is infeasible, from the static capacity (cable_robot/app/diagnosis.py)."""

import math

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


def test_a_pushing_cable_is_warned_about_once_and_a_taut_one_not_at_all():
    assert tension_warnings("flexible", 0.0) == [] and tension_warnings("flexible", None) == []
    (w,) = tension_warnings("flexible", -2.85)
    assert "-2.85 N" in w and "--tension on" in w
