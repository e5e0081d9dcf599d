"""Broken robot files (README.md "Robot description"): every fault is one error naming the
file, the key or element, the value and the fix, raised before anything is compiled.

Each case is a modified copy of ``urdf/default_robot.*`` in tmp_path. The TOML and URDF
checks run before the Pinocchio bridge is built; the pose checks (workspace of the task's
x0 and xf) need the built robot and live in tests/test_robot.py, with one CLI case here.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

import cable_robot
from cable_robot import ParameterError, PoseError, RobotDescriptionError
from cable_robot.app.cli import main
from cable_robot.config import robot_files

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"
X0 = "x0 = [-0.1, -0.1, 1.5, 0.0, 0.0, 0.0]"
XF = "xf = [0.1, 0.1, 1.8, 0.0, 0.0, 0.0]"


def _robot(tmp_path: Path, *edits: tuple[str, str], name: str = "default_robot") -> Path:
    """Copy the default robot into tmp_path (TOML as ``name``.toml), applying regex edits to the TOML."""
    shutil.copy(URDF_DIR / "default_robot.urdf", tmp_path / "default_robot.urdf")
    text = (URDF_DIR / "default_robot.toml").read_text()
    for old, new in edits:
        text, n = re.subn(old, new, text, flags=re.M)
        assert n == 1, old
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _one_error_line(capsys, argv: list[str]) -> str:
    """Run the CLI, check exit status 2 and a one-line error without traceback; return it."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"cable-robot {argv[0]}: error: "), err
    return err


# ---- TOML: unknown keys, value types ---------------------------------------------------------
TOML_FAULTS = {
    "urdf not text": ((r'^urdf = .*$', "urdf = 5"), RobotDescriptionError, "urdf", ["urdf", "5", 'urdf = "..."']),
    "task key typo": ((r"^payload = ", "paylod = "), RobotDescriptionError, "task",
                      ["'paylod'", "did you mean 'payload'", "[task]", "x0, xf, tf, payload"]),
    "top-level key typo": ((r"^platform_frame", "platfrom_frame"), RobotDescriptionError, "toml",
                           ["'platfrom_frame'", "did you mean 'platform_frame'", "top level", "[drives], [task]"]),
    "drive key typo": ((r"^stiffness", "stifness"), RobotDescriptionError, "drives",
                       ["'stifness'", "did you mean 'stiffness'", "[drives]", "no_load_speed"]),
    "table typo": ((r"^\[drives\]", "[drive]"), RobotDescriptionError, "toml", ["'drive'", "did you mean 'drives'"]),
    "sub-table in task": ((r"^payload = 13.0", "payload = 13.0\n[task.extra]\nx = 1"), RobotDescriptionError, "task",
                          ["'extra'", "[task]"]),
    "frame not text": ((r"^base_frame = .*$", "base_frame = 5"), RobotDescriptionError, "base_frame",
                       ["base_frame", "5"]),
    "empty frame": ((r"^platform_frame = .*$", 'platform_frame = ""'), RobotDescriptionError, "platform_frame",
                    ["platform_frame", "''"]),
    "same frame twice": ((r"^payload_frame = .*$", 'payload_frame = "platform"'), RobotDescriptionError, "frames",
                         ["payload_frame", "'platform'", "three different links"]),
    "tf zero": ((r"^tf = .*$", "tf = 0"), ParameterError, "tf", ["[task]", "tf", "0.0", "positive"]),
    "tf text": ((r"^tf = .*$", 'tf = "1 s"'), ParameterError, "tf", ["[task]", "tf", "'1 s'", "Fix"]),
    "negative payload": ((r"^payload = .*$", "payload = -1"), ParameterError, "payload", ["payload", "-1.0", ">= 0"]),
    "nan in pose": ((re.escape(X0), "x0 = [-0.1, -0.1, nan, 0.0, 0.0, 0.0]"), ParameterError, "x0",
                    ["x0", "nan", "finite"]),
    "pose of text": ((re.escape(XF), 'xf = "0 0 1.8 0 0 0"'), ParameterError, "xf", ["xf", "0 0 1.8"]),
    "missing urdf file": ((r'^urdf = .*$', 'urdf = "nothere.urdf"'), RobotDescriptionError, "urdf",
                          ["urdf = 'nothere.urdf'", "nothere.urdf", "does not exist", 'urdf = "..."']),
}


@pytest.mark.parametrize("edit, exc_type, name, fragments", TOML_FAULTS.values(), ids=TOML_FAULTS.keys())
def test_toml_faults_name_file_key_and_value(tmp_path, edit, exc_type, name, fragments):
    path = _robot(tmp_path, edit)
    with pytest.raises(exc_type) as info:
        cable_robot.load_robot(path)
    msg = str(info.value)
    assert isinstance(info.value, ValueError)
    assert str(path) in msg, msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"
    assert info.value.name == name


@pytest.mark.parametrize("poses, named", [
    (("x0 = [0.0, 0.0, 1.5]", "xf = [0.1, 0.1, 1.8, 0.0]"), ["x0 has 3 entries", "xf has 4 entries", "6"]),
    (("x0 = [0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0]", XF), ["x0 has 7 entries", "6"]),
])
def test_poses_of_wrong_length_are_both_named(tmp_path, poses, named):
    path = _robot(tmp_path, (re.escape(X0), poses[0]), (re.escape(XF), poses[1]))
    with pytest.raises(ParameterError) as info:
        cable_robot.load_robot(path)
    for frag in named:
        assert frag in str(info.value)
    assert ("xf" in str(info.value)) == ("xf has" in named[1])


def test_drives_or_task_not_a_table(tmp_path):
    text = (URDF_DIR / "default_robot.toml").read_text()
    head, drives, rest = re.split(r"^(\[drives\].*?)(?=^\[task\])", text, flags=re.M | re.S)
    path = tmp_path / "default_robot.toml"
    path.write_text('drives = 5\n' + head + rest)
    shutil.copy(URDF_DIR / "default_robot.urdf", tmp_path)
    with pytest.raises(RobotDescriptionError, match=r"drives must be the table \[drives\], got drives = 5"):
        robot_files(path)


def test_x0_equal_to_xf_is_allowed(tmp_path):
    path = _robot(tmp_path, (re.escape(XF), X0.replace("x0", "xf")))
    config = cable_robot.config.load_config(path, 6)
    assert config.task.x0 == config.task.xf


# ---- paths --------------------------------------------------------------------------------
def test_directory_lists_its_toml_files(tmp_path):
    _robot(tmp_path)
    with pytest.raises(RobotDescriptionError) as info:
        robot_files(tmp_path)
    msg = str(info.value)
    assert "is a directory" in msg and ".toml" in msg and str(tmp_path / "default_robot.toml") in msg
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(RobotDescriptionError, match="holds no .toml file"):
        robot_files(empty)


def test_urdf_without_toml_beside_it(tmp_path):
    shutil.copy(URDF_DIR / "default_robot.urdf", tmp_path / "lonely.urdf")
    with pytest.raises(RobotDescriptionError) as info:
        robot_files(tmp_path / "lonely.urdf")
    assert str(tmp_path / "lonely.toml") in str(info.value) and "does not exist" in str(info.value)


def test_default_urdf_of_same_stem_missing(tmp_path):
    path = _robot(tmp_path, (r'^urdf = .*$', ""), name="other")
    with pytest.raises(RobotDescriptionError, match="has no urdf key") as info:
        robot_files(path)
    assert str(tmp_path / "other.urdf") in str(info.value) and info.value.name == "urdf"


def test_wrong_suffix_and_close_match(tmp_path):
    path = _robot(tmp_path)
    other = tmp_path / "robot.xml"
    other.write_text("<robot/>")
    with pytest.raises(RobotDescriptionError, match="expected a .toml"):
        robot_files(other)
    with pytest.raises(RobotDescriptionError, match="did you mean") as info:
        robot_files(tmp_path / "default_robt.toml")
    assert str(path) in str(info.value)


# ---- the command line: one line, exit status 2 ------------------------------------------------
@pytest.mark.parametrize("edit, fragment", [
    ((r'^urdf = .*$', "urdf = 5"), "urdf must be"),
    ((r"^payload = ", "paylod = "), "did you mean 'payload'"),
    ((r"^tf = .*$", "tf = 0"), "tf must be a positive"),
])
def test_cli_reports_toml_faults_in_one_line(tmp_path, capsys, edit, fragment):
    path = _robot(tmp_path, edit)
    err = _one_error_line(capsys, ["info", "--quiet", "--robot", str(path)])
    assert fragment in err and str(path) in err


def test_cli_directory(tmp_path, capsys):
    _robot(tmp_path)
    err = _one_error_line(capsys, ["info", "--quiet", "--robot", str(tmp_path)])
    assert "is a directory" in err and "default_robot.toml" in err


def test_cli_pose_outside_workspace(tmp_path, capsys):
    """x0 at z = 10 m: beyond joint_z's limits [-5, 5] m; reported at load, not by the solver."""
    path = _robot(tmp_path, (re.escape(X0), "x0 = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]"))
    err = _one_error_line(capsys, ["info", "--quiet", "--robot", str(path)])
    for frag in (str(path), "[task]", "x0 = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]", "joint_z", "[-5, 5]", "Fix"):
        assert frag in err, err
    with pytest.raises(PoseError) as info:
        cable_robot.load_robot(path)
    assert info.value.name == "x0" and info.value.value == [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]


def test_cli_payload_heavier_than_the_task(capsys):
    """The workspace check uses the task's nominal payload; another payload is still computed."""
    assert main(["info", "--quiet", "--json", "--payload", "25"]) == 0
    assert "25" in capsys.readouterr().out
