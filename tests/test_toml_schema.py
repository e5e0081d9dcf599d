"""The layout of a robot's TOML file (cable_robot/toml_schema.py): tables, keys, text values.

The checks run on parsed dictionaries here; tests/test_robot_files.py drives the same
faults through whole files and ``load_robot``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cable_robot.errors import RobotDescriptionError
from cable_robot.toml_schema import TASK_KEYS, check_keys, check_layout, unknown_keys_error

SOURCE = Path("/robots/r.toml")


def _layout(**top):
    """A parsed file with empty [drives] and [task] tables (the numbers are checked elsewhere)."""
    return {"drives": {}, "task": {}, **top}


def test_several_unknown_keys_are_sorted_each_with_its_own_suggestion():
    err = unknown_keys_error("r.toml [task]", {"zzz", "tff", "paylod"}, TASK_KEYS, "task")
    assert isinstance(err, ValueError)
    msg = str(err)
    assert msg.startswith("r.toml [task]: unknown keys 'paylod' (did you mean 'payload'?), 'tff' (did you mean "
                          "'tf'?), 'zzz' in [task]; valid keys in [task]: x0, xf, tf, payload."), msg
    assert "'zzz' (did you mean" not in msg  # no close match, no suggestion
    assert err.value == ["paylod", "tff", "zzz"] and err.name == "task"


def test_one_unknown_key_is_the_value_and_only_top_level_tables_are_bracketed():
    err = unknown_keys_error("r.toml", ["drivs"], ["urdf", "drives"], None)
    assert "unknown key 'drivs' (did you mean 'drives'?) at the top level" in str(err)
    assert "valid keys at the top level: urdf, [drives]." in str(err)
    assert err.value == "drivs" and err.name == "toml"
    inner = unknown_keys_error("r.toml", ["x"], ["drives"], "task")  # a key named like a table, inside one
    assert "valid keys in [task]: drives." in str(inner)


def test_check_keys_accepts_a_subset_and_names_the_table_of_an_extra_key():
    check_keys({"x0": 1, "tf": 2}, TASK_KEYS, "r.toml", "task")
    with pytest.raises(RobotDescriptionError) as info:
        check_keys({"x0": 1, "speed": 2}, TASK_KEYS, "r.toml", "task")
    assert info.value.name == "task" and info.value.value == "speed"


@pytest.mark.parametrize("key, value, shown, hint", [
    ("urdf", True, "True (a boolean)", "(a path relative to the TOML file)"),
    ("urdf", 1.5, "1.5 (a number)", "(a path relative to the TOML file)"),
    ("base_frame", "   ", "'   ' (text)", "(a link name of the URDF)"),
    ("platform_frame", ["platform"], "['platform'] (a list)", "(a link name of the URDF)"),
    ("payload_frame", {"name": "payload"}, "{'name': 'payload'} (a table)", "(a link name of the URDF)"),
])
def test_a_text_key_must_be_non_empty_text(key, value, shown, hint):
    with pytest.raises(RobotDescriptionError) as info:
        check_layout(_layout(**{key: value}), SOURCE)
    msg = str(info.value)
    assert msg.startswith(f"{SOURCE}: {key} must be a non-empty text in quotes, got {shown}"), msg
    assert f'Fix: write {key} = "..." at the top of the file {hint}' in msg
    assert info.value.name == key and info.value.value == value


def test_a_frame_may_not_name_the_default_link_of_another_frame():
    with pytest.raises(RobotDescriptionError, match="three different links") as info:
        check_layout(_layout(base_frame="payload"), SOURCE)  # payload_frame left at its default
    assert info.value.name == "frames"
    assert info.value.value == {"base_frame": "payload", "platform_frame": "platform", "payload_frame": "payload"}
    check_layout(_layout(base_frame="ground", platform_frame="plate", payload_frame="hook"), SOURCE)


@pytest.mark.parametrize("data, fragment, name, value", [
    ({}, "missing [drives] table; add it with the keys pulley_radius, pulley_inertia, motor_inertia, stiffness, "
         "stall_torque, no_load_speed, min_tension, max_tension (see", "table", "drives"),  # drives first
    ({"drives": {}}, "missing [task] table; add it with the keys x0, xf, tf, payload", "table", "task"),
    ({"drives": {}, "task": [1, 2]}, "task must be the table [task], got task = [1, 2]", "task", [1, 2]),
])
def test_a_missing_table_or_a_table_given_as_a_value(data, fragment, name, value):
    with pytest.raises(RobotDescriptionError) as info:
        check_layout(data, SOURCE)
    assert str(info.value).startswith(f"{SOURCE}: ") and fragment in str(info.value), str(info.value)
    assert info.value.name == name and info.value.value == value


def test_the_drives_table_takes_the_optional_tension_bounds_but_not_task_keys():
    check_layout({"drives": {"min_tension": 1.0, "max_tension": 50.0}, "task": {"payload": 1.0}}, SOURCE)
    with pytest.raises(RobotDescriptionError) as info:
        check_layout({"drives": {"payload": 1.0}, "task": {}}, SOURCE)
    assert info.value.name == "drives" and "'payload' in [drives]" in str(info.value)
