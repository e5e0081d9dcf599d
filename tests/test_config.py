"""Robot/task TOML (cable_robot.config) and the URDF generator's committed output."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cable_robot
from cable_robot import DriveParameters, ParameterError, RobotDescriptionError

REPO = Path(__file__).resolve().parent.parent
URDF_DIR = REPO / "urdf"
GENERATOR = REPO / "tools" / "generate_robots.py"


def _copy(tmp_path: Path, replace: tuple[str, str] | None = None, *, toml_text: str | None = None) -> Path:
    """Copy default_robot.urdf and a (modified) default_robot.toml into tmp_path."""
    shutil.copy(URDF_DIR / "default_robot.urdf", tmp_path / "default_robot.urdf")
    text = (URDF_DIR / "default_robot.toml").read_text() if toml_text is None else toml_text
    if replace is not None:
        old, new = replace
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / "default_robot.toml"
    path.write_text(text)
    return path


def test_negative_pulley_radius(tmp_path):
    path = _copy(tmp_path, ("pulley_radius = 0.05", "pulley_radius = -0.05"))
    with pytest.raises(ParameterError, match="pulley_radius") as info:
        cable_robot.load_robot(path)
    assert isinstance(info.value, ValueError)
    assert "-0.05" in str(info.value) and str(path) in str(info.value)


@pytest.mark.parametrize("value", ["0.0", "[0.05, 0.05, 0.05, 0.05, 0.05, 0.0]", "nan"])
def test_non_positive_or_non_finite_parameters(tmp_path, value):
    path = _copy(tmp_path, ("stiffness = 20.0", f"stiffness = {value}"))
    with pytest.raises(ParameterError, match="stiffness"):
        cable_robot.load_robot(path)


@pytest.mark.parametrize("value", ["[8e-4, 8e-4]", "[8e-4, 8e-4, 8e-4, 8e-4, 8e-4, 8e-4, 8e-4]", "[]"])
def test_wrong_length_per_cable_list(tmp_path, value):
    path = _copy(tmp_path, ("pulley_inertia = 8e-4", f"pulley_inertia = {value}"))
    with pytest.raises(ParameterError, match="pulley_inertia") as info:
        cable_robot.load_robot(path)
    assert "6" in str(info.value)


@pytest.mark.parametrize("value", ["true", "false", "[true, 0.05, 0.05, 0.05, 0.05, 0.05]", '"0.05"',
                                   '["0.05", 0.05, 0.05, 0.05, 0.05, 0.05]', "[[0.05, 0.05], [0.05]]",
                                   "[[0.05]]", "{ r = 0.05 }"])
def test_drive_value_of_wrong_type(tmp_path, value):
    """TOML booleans, strings, nested lists and tables are ParameterErrors naming the key,
    not a silent 1.0 / 0.05 or NumPy's TypeError/ValueError."""
    path = _copy(tmp_path, ("pulley_radius = 0.05", f"pulley_radius = {value}"))
    with pytest.raises(ParameterError, match="pulley_radius") as info:
        cable_robot.load_robot(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("value", [True, "20", [20.0] * 5 + [False], {"k": 20.0}])
def test_with_stiffness_rejects_wrong_types(robot, value):
    with pytest.raises(ParameterError, match="stiffness"):
        robot.drives.with_stiffness(value)


@pytest.mark.parametrize("old, new", [
    ("x0 = [-0.1, -0.1, 1.5, 0.0, 0.0, 0.0]", "x0 = [-0.1, -0.1, nan, 0.0, 0.0, 0.0]"),
    ("xf = [0.1, 0.1, 1.8, 0.0, 0.0, 0.0]", "xf = [0.1, 0.1, 1.8, 0.0, inf, 0.0]"),
    ("xf = [0.1, 0.1, 1.8, 0.0, 0.0, 0.0]", "xf = [0.1, 0.1, 1.8, 0.0, 0.0]"),
    ("x0 = [-0.1, -0.1, 1.5, 0.0, 0.0, 0.0]", "x0 = [-0.1, -0.1, 1.5, 0.0, 0.0, true]"),
    ("x0 = [-0.1, -0.1, 1.5, 0.0, 0.0, 0.0]", 'x0 = [-0.1, -0.1, "1.5", 0.0, 0.0, 0.0]'),
    ("x0 = [-0.1, -0.1, 1.5, 0.0, 0.0, 0.0]", "x0 = 1.5"),
    ("x0 = [-0.1, -0.1, 1.5, 0.0, 0.0, 0.0]", "x0 = [[-0.1, -0.1, 1.5], [0.0, 0.0, 0.0]]"),
    ("tf = 1.0", "tf = true"),
    ("tf = 1.0", 'tf = "1.0"'),
    ("payload = 13.0", "payload = [13.0]"),
])
def test_task_values_of_wrong_type_or_not_finite(tmp_path, old, new):
    key = new.split()[0]
    path = _copy(tmp_path, (old, new))
    with pytest.raises(ParameterError, match=key) as info:
        cable_robot.load_robot(path)
    assert str(path) in str(info.value) and "[task]" in str(info.value)


@pytest.mark.parametrize("kwargs, key", [
    (dict(x0=(0.0, 0.0, float("nan"), 0.0, 0.0, 0.0)), "x0"),
    (dict(xf=(0.0, 0.0, 1.5, float("-inf"), 0.0, 0.0)), "xf"),
    (dict(xf=(0.0,) * 7), "xf"),
    (dict(x0=[True] * 6), "x0"),
    (dict(tf=True), "tf"),
    (dict(payload="13"), "payload"),
])
def test_task_constructor_validates(kwargs, key):
    args = dict(x0=(0.0, 0.0, 1.5, 0.0, 0.0, 0.0), xf=(0.0, 0.0, 1.8, 0.0, 0.0, 0.0), tf=1.0) | kwargs
    with pytest.raises(ParameterError, match=key):
        cable_robot.Task(**args)


def test_task_constructor_normalizes_to_float_tuples():
    task = cable_robot.Task(x0=np.array([0, 0, 1.5, 0, 0, 0]), xf=[0, 0, 2, 0, 0, 0], tf=1, payload=np.float64(2))
    assert task.x0 == (0.0, 0.0, 1.5, 0.0, 0.0, 0.0) and task.xf == (0.0, 0.0, 2.0, 0.0, 0.0, 0.0)
    assert all(type(v) is float for v in task.x0 + task.xf + (task.tf, task.payload))
    hash(task)


def test_missing_task_table(tmp_path):
    text = (URDF_DIR / "default_robot.toml").read_text()
    head, sep, _ = text.partition("[task]")
    assert sep
    path = _copy(tmp_path, toml_text=head)
    with pytest.raises(RobotDescriptionError, match=r"\[task\]") as info:
        cable_robot.load_robot(path)
    assert isinstance(info.value, ValueError) and str(path) in str(info.value)


def test_missing_drive_parameter(tmp_path):
    path = _copy(tmp_path, ("no_load_speed = 330.0", ""))
    with pytest.raises(RobotDescriptionError, match="no_load_speed"):
        cable_robot.load_robot(path)


def test_invalid_toml_syntax(tmp_path):
    path = _copy(tmp_path, ("tf = 1.0", "tf = = 1.0"))
    with pytest.raises(RobotDescriptionError, match="invalid TOML"):
        cable_robot.load_robot(path)


def test_per_cable_list_is_honoured(tmp_path):
    """A valid per-cable list, loading by the URDF path (the TOML of the same stem beside it)."""
    radii = [0.05, 0.051, 0.052, 0.053, 0.054, 0.055]
    _copy(tmp_path, ("pulley_radius = 0.05", f"pulley_radius = {radii}"))
    rob = cable_robot.load_robot(tmp_path / "default_robot.urdf")
    np.testing.assert_array_equal(rob.drives.array("pulley_radius"), radii)
    assert rob.config.urdf.resolve() == (tmp_path / "default_robot.urdf").resolve()
    X, Xd = np.array(rob.task.x0), np.array([0.1, -0.2, 0.3, 0.1, 0.0, -0.1])
    J = np.asarray(rob.kinematics.jacobian(X))
    np.testing.assert_allclose(np.asarray(rob.kinematics.drum_speeds(X, Xd)).ravel(),
                               -(J @ Xd) / np.array(radii), atol=1e-12)


def test_default_config_values(robot):
    """docs/model.md section 7 / paper Table 2."""
    d = robot.drives
    assert d.n == 6
    for name, value in (("pulley_radius", 0.05), ("pulley_inertia", 8e-4), ("motor_inertia", 8e-4),
                        ("stall_torque", 2.84), ("no_load_speed", 330.0)):
        np.testing.assert_array_equal(d.array(name), np.full(6, value))
    assert robot.task.x0 == (-0.1, -0.1, 1.5, 0.0, 0.0, 0.0)
    assert robot.task.xf == (0.1, 0.1, 1.8, 0.0, 0.0, 0.0)
    assert robot.task.tf == 1.0


def test_drive_parameters_frozen(robot):
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.drives.pulley_radius = (0.1,) * 6
    with pytest.raises(dataclasses.FrozenInstanceError):
        robot.config.task = None
    stiffer = robot.drives.with_stiffness(5.0)
    assert isinstance(stiffer, DriveParameters)
    assert stiffer.stiffness == (5.0,) * 6 and robot.drives.stiffness == (20.0,) * 6
    with pytest.raises(ParameterError, match="stiffness"):
        robot.drives.with_stiffness(-5.0)


def test_unknown_bundled_robot():
    with pytest.raises(RobotDescriptionError, match="default_robot"):
        cable_robot.config.bundled_robot_path("no_such_robot")


def test_committed_urdfs_match_generator():
    proc = subprocess.run([sys.executable, str(GENERATOR), "--check"], cwd=REPO,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr + proc.stdout


def test_generator_check_detects_stale_urdf(tmp_path):
    """The --check above can fail: a hand-edited copy of a URDF is reported as stale."""
    for name in ("default_robot.urdf", "wide_robot.urdf"):
        shutil.copy(URDF_DIR / name, tmp_path / name)
    urdf = tmp_path / "wide_robot.urdf"
    urdf.write_text(urdf.read_text().replace('name="wide_robot"', 'name="edited_robot"', 1))
    proc = subprocess.run([sys.executable, str(GENERATOR), "--check", "--dir", str(tmp_path)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "wide_robot.urdf" in proc.stderr and "default_robot.urdf" not in proc.stderr


def test_from_mapping_suggests_the_close_drive_key():
    data = dict(pulley_radius=0.05, pulley_inertia=8e-4, motor_inertia=8e-4, stifness=20.0, stall_torque=2.84,
                no_load_speed=330.0)
    with pytest.raises(RobotDescriptionError, match="did you mean 'stiffness'") as info:
        DriveParameters.from_mapping(data, 6)
    assert info.value.value == "stifness" and "no_load_speed" in str(info.value)


@pytest.mark.parametrize("x0, xf, named", [
    ((0.0,) * 3, (0.0,) * 4, "x0, xf"), ((0.0,) * 5, (0.0,) * 6, "x0"), ((0.0,) * 6, (0.0,) * 7, "xf")])
def test_task_names_every_pose_of_wrong_length(x0, xf, named):
    with pytest.raises(ParameterError, match="must have 6 entries") as info:
        cable_robot.Task(x0=x0, xf=xf, tf=1.0)
    assert info.value.name == named
    for key in named.split(", "):
        assert f"{key} has {len(x0 if key == 'x0' else xf)} entries" in str(info.value)


def test_tension_bounds_default_to_taut_cables_with_no_upper_bound(robot):
    assert robot.drives.min_tension == (0.0,) * robot.n
    assert robot.drives.max_tension == (float("inf"),) * robot.n


def test_tension_bounds_are_read_per_cable_or_for_all(tmp_path):
    caps = [300, 300, 250, 250, 300, "inf"]
    path = _copy(tmp_path, ("no_load_speed = 330.0", f"no_load_speed = 330.0\nmin_tension = 2.5\n"
                                                     f"max_tension = [{', '.join(map(str, caps))}]"))
    text = path.read_text().replace('"inf"', "inf")  # TOML's own infinity
    path.write_text(text)
    rob = cable_robot.load_robot(path)
    assert rob.drives.min_tension == (2.5,) * 6
    np.testing.assert_array_equal(rob.drives.array("max_tension"), [300, 300, 250, 250, 300, np.inf])


@pytest.mark.parametrize("line, match", [
    ("min_tension = -1.0", "min_tension must be a tension >= 0 N"),
    ("min_tension = inf", "min_tension must be a tension >= 0 N"),
    ("min_tension = nan", "min_tension"),
    ('min_tension = "0"', "not a boolean or text"),
    ("max_tension = [100.0, 100.0]", "one number or 6 numbers"),
    ("max_tension = -5.0", "max_tension must be a tension >= 0 N"),
    ("min_tension = 50.0\nmax_tension = 40.0", "max_tension must exceed min_tension"),
])
def test_bad_tension_bounds_name_the_key_and_value(tmp_path, line, match):
    path = _copy(tmp_path, ("no_load_speed = 330.0", f"no_load_speed = 330.0\n{line}"))
    with pytest.raises(ParameterError, match=match) as info:
        cable_robot.load_robot(path)
    assert isinstance(info.value, ValueError)


def test_a_misspelt_tension_key_suggests_the_right_one(tmp_path):
    path = _copy(tmp_path, ("no_load_speed = 330.0", "no_load_speed = 330.0\nmin_tensoin = 1.0"))
    with pytest.raises(RobotDescriptionError, match="min_tension"):
        cable_robot.load_robot(path)
