"""A robot file as a value for workers (cable_robot/app/robot_spec.py): what
:meth:`RobotSpec.read` takes from the files, its errors, and the copy
:meth:`RobotSpec.local_path` writes when the original is gone or was edited.
(Digest changes and the basic copy for a missing file: tests/test_sweep_points.py.)"""

from __future__ import annotations

import dataclasses
import hashlib
import re
import tempfile
from pathlib import Path

import pytest

from cable_robot.app.robot_spec import RobotSpec
from cable_robot.config import default_robot_path, read_toml, robot_files
from cable_robot.errors import RobotDescriptionError


@pytest.fixture(autouse=True)
def _own_tmp(tmp_path, monkeypatch):
    """Copies go to ``<tmp>/cable_robot-robots``: a temporary directory of this test's own."""
    tmp = tmp_path / "tmpdir"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    return tmp


def _copy_robot(folder: Path, toml_text: str | None = None, stem: str = "myrobot",
                urdf_name: str | None = None) -> Path:
    """The default robot copied into ``folder`` as ``<stem>.toml`` (and its URDF)."""
    toml, _, urdf = robot_files(default_robot_path())
    folder.mkdir(parents=True, exist_ok=True)
    urdf_name = urdf_name or f"{stem}.urdf"
    (folder / urdf_name).parent.mkdir(parents=True, exist_ok=True)
    (folder / urdf_name).write_text(urdf.read_text())
    text = toml.read_text() if toml_text is None else toml_text
    text = re.sub(r'(?m)^urdf = .*$', f'urdf = "{urdf_name}"', text)
    (folder / f"{stem}.toml").write_text(text)
    return folder / f"{stem}.toml"


def test_read_takes_the_texts_their_hash_and_the_task_duration(tmp_path):
    path = _copy_robot(tmp_path / "src")
    spec = RobotSpec.read(path)
    toml_text, urdf_text = path.read_text(), (tmp_path / "src" / "myrobot.urdf").read_text()
    assert (spec.path, spec.name, spec.tf) == (str(path.resolve()), "myrobot", 1.0)
    assert Path(spec.path).is_absolute()
    assert (spec.toml_text, spec.urdf_text) == (toml_text, urdf_text)
    assert spec.digest == hashlib.sha256(toml_text.encode() + b"\0" + urdf_text.encode()).hexdigest()
    assert spec.ident == f"myrobot-{spec.digest[:10]}"


def test_read_defaults_to_the_bundled_robot_and_takes_its_urdf_too():
    spec = RobotSpec.read()
    assert spec == RobotSpec.read(default_robot_path()) and spec.name == "default_robot"
    _, _, urdf = robot_files(default_robot_path())
    assert RobotSpec.read(urdf) == spec  # the URDF, with its TOML beside it


@pytest.mark.parametrize("tf_line, got", [("", "none"), ('tf = "fast"', "'fast'"), ("tf = [1.0]", "[1.0]"),
                                          ("tf = -1.0", "-1.0"), ("tf = 0", "0"), ("tf = nan", "nan"),
                                          ("tf = true", "True")])
def test_a_missing_or_non_numeric_duration_is_a_robot_description_error(tmp_path, tf_line, got):
    toml, _, _ = robot_files(default_robot_path())
    text = re.sub(r"(?m)^tf = .*$", tf_line, toml.read_text())
    path = _copy_robot(tmp_path, text)
    with pytest.raises(RobotDescriptionError) as exc:
        RobotSpec.read(path)
    assert isinstance(exc.value, ValueError)
    assert (exc.value.name, exc.value.value) == ("tf", str(path.resolve()))
    assert str(exc.value) == f"{path.resolve()}: [task] needs tf = <move duration in s, > 0>, got {got}"


def test_a_missing_robot_or_urdf_file_is_a_robot_description_error(tmp_path):
    with pytest.raises(RobotDescriptionError, match="does not exist"):
        RobotSpec.read(tmp_path / "nope.toml")
    path = _copy_robot(tmp_path)
    (tmp_path / "myrobot.urdf").unlink()
    with pytest.raises(RobotDescriptionError, match=r"myrobot\.urdf.*does not exist"):
        RobotSpec.read(path)


def test_local_path_is_the_original_while_both_files_are_unchanged(tmp_path, _own_tmp):
    path = _copy_robot(tmp_path / "src")
    spec = RobotSpec.read(path)
    assert spec.local_path() == path.resolve()
    assert not (_own_tmp / "cable_robot-robots").exists()  # no copy made


@pytest.mark.parametrize("edited", ["myrobot.toml", "myrobot.urdf"])
def test_an_edited_original_is_not_loaded_but_the_texts_read_before(tmp_path, _own_tmp, edited):
    """A point names the robot by its contents: after an edit, its worker must still load
    what was read, not the new file."""
    path = _copy_robot(tmp_path / "src")
    spec = RobotSpec.read(path)
    f = tmp_path / "src" / edited
    new = f.read_text().replace("stall_torque = 2.84", "stall_torque = 3.5") + "\n<!-- edited -->\n" * (
        edited.endswith(".urdf"))
    f.write_text(new)
    copy = spec.local_path()
    assert copy.parent == _own_tmp / "cable_robot-robots" / spec.ident and copy.name == "myrobot.toml"
    assert f.read_text() == new  # the original is left alone
    toml, data, urdf = robot_files(copy)
    assert data["drives"]["stall_torque"] == 2.84 and urdf.read_text() == spec.urdf_text
    assert sorted(p.name for p in copy.parent.iterdir()) == ["myrobot.toml", "myrobot.urdf"]  # no temporaries


def test_the_copy_points_at_its_own_urdf_wherever_the_original_named_it(tmp_path):
    path = _copy_robot(tmp_path / "src", urdf_name="models/geometry.urdf")
    spec = RobotSpec.read(path)
    assert robot_files(path)[2] == (tmp_path / "src" / "models" / "geometry.urdf").resolve()
    remote = dataclasses.replace(spec, path=str(tmp_path / "elsewhere" / "myrobot.toml"))
    copy = remote.local_path()
    _, data, urdf = robot_files(copy)
    assert data["urdf"] == "myrobot.urdf" and urdf == copy.parent / "myrobot.urdf"
    assert urdf.read_text() == spec.urdf_text
    # everything but the urdf key is what was read
    assert {k: v for k, v in data.items() if k != "urdf"} == {k: v for k, v in read_toml(path).items() if k != "urdf"}
    assert remote.local_path() == copy  # a second call finds the same copy


def test_the_copy_of_a_toml_without_urdf_key_gets_one(tmp_path):
    toml, _, _ = robot_files(default_robot_path())
    text = re.sub(r"(?m)^urdf = .*\n", "", toml.read_text())
    src = tmp_path / "src"
    src.mkdir()
    (src / "bare.urdf").write_text(robot_files(default_robot_path())[2].read_text())
    (src / "bare.toml").write_text(text)
    assert "urdf" not in read_toml(src / "bare.toml")  # the URDF is the one of the same stem
    spec = RobotSpec.read(src / "bare.toml")
    copy = dataclasses.replace(spec, path=str(tmp_path / "gone" / "bare.toml")).local_path()
    assert copy.read_text() == 'urdf = "bare.urdf"\n' + text
    assert robot_files(copy)[2] == copy.parent / "bare.urdf"
    assert RobotSpec.read(copy).tf == spec.tf


def test_the_copy_of_a_toml_with_a_quoted_urdf_key_is_valid(tmp_path):
    toml, _, _ = robot_files(default_robot_path())
    path = _copy_robot(tmp_path / "src", toml.read_text())
    path.write_text(re.sub(r'(?m)^urdf = ', '"urdf" = ', path.read_text()))  # the same key in TOML
    spec = RobotSpec.read(path)
    copy = dataclasses.replace(spec, path=str(tmp_path / "gone" / "myrobot.toml")).local_path()
    assert robot_files(copy)[2] == copy.parent / "myrobot.urdf"
