"""Loading a robot (codegen/loader.py): which files are read, what the bridge is asked for,
and how its Function is bound to the URDF's body numbers.

The bridge is stood in for by the session robot's own parametric Function (it takes the
platform inertia and payload offset as inputs), so nothing is compiled or run here; the
bridge itself is tested in tests/test_dynamics.py and tests/test_cache_faults.py.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import cable_robot.codegen.loader as loader
from cable_robot.config import default_robot_path
from cable_robot.errors import ParameterError, RobotDescriptionError

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"
POSE = np.array([0.05, -0.02, 1.6, 0.1, -0.05, 0.2])


@pytest.fixture
def bridge(robot, monkeypatch):
    """Replace the bridge by the session robot's parametric Function; the list gets each call."""
    calls = []

    def pinocchio_function(urdf, base_frame, payload_frame, frames, *, cache=None, progress=None):
        calls.append({"urdf": Path(urdf), "base": base_frame, "payload": payload_frame, "frames": list(frames),
                      "cache": cache, "progress": progress})
        return robot.parametric.pin_function

    monkeypatch.setattr(loader, "pinocchio_function", pinocchio_function)
    return calls


def _copy(tmp_path: Path, toml_edits=(), urdf_edits=(), name: str = "default_robot") -> Path:
    """The default robot's files in tmp_path as ``name``.urdf/.toml, with regex edits."""
    texts = {}
    for suffix, edits in ((".urdf", urdf_edits), (".toml", toml_edits)):
        text = (URDF_DIR / f"default_robot{suffix}").read_text().replace("default_robot.urdf", f"{name}.urdf")
        for old, new in edits:
            text, n = re.subn(old, new, text, flags=re.M)
            assert n >= 1, old
        texts[suffix] = text
        (tmp_path / f"{name}{suffix}").write_text(text)
    return tmp_path / f"{name}.toml"


def test_the_bundled_default_robot_is_loaded_without_a_path(bridge):
    rob = loader.load_robot()
    assert rob.config.source == default_robot_path()
    (call,) = bridge
    assert call["urdf"] == default_robot_path().with_suffix(".urdf")
    assert call["cache"] is None and call["progress"] is None  # the bridge picks its default cache and sink


def test_a_urdf_path_reads_the_toml_of_the_same_stem_beside_it(tmp_path, bridge):
    toml = _copy(tmp_path, toml_edits=[(r"^tf = 1.0", "tf = 1.5")])
    rob = loader.load_robot(tmp_path / "default_robot.urdf")
    assert rob.config.source == toml.resolve() and rob.config.task.tf == 1.5
    assert bridge[0]["urdf"] == (tmp_path / "default_robot.urdf").resolve()


def test_the_bridge_is_asked_for_the_anchor_payload_and_platform_frames_of_the_toml(tmp_path, bridge):
    path = _copy(tmp_path, name="hook_robot",
                 toml_edits=[(r'^base_frame = "base"', 'base_frame = "ground"'),
                             (r'^payload_frame = "payload"', 'payload_frame = "hook"')],
                 urdf_edits=[(r'(link|child) name="payload"', r'\1 name="hook"'),
                             (r'<(parent|child) link="payload" />', r'<\1 link="hook" />'),
                             (r'"base"', '"ground"')])
    cache, said = tmp_path / "cache", []
    progress = said.append
    rob = loader.load_robot(path, cache=cache, progress=progress)
    (call,) = bridge
    assert call["urdf"] == (tmp_path / "hook_robot.urdf").resolve()
    assert (call["base"], call["payload"]) == ("ground", "hook")
    assert call["frames"] == [*(f"base_anchor_{i}" for i in range(6)), *(f"platform_anchor_{i}" for i in range(6)),
                              "hook", "platform"]
    assert call["cache"] == cache and call["progress"] is progress
    assert (rob.config.base_frame, rob.config.payload_frame) == ("ground", "hook")


def test_the_dynamics_carry_the_urdf_platform_mass_and_the_toml_pulley_radii(tmp_path, bridge, robot):
    path = _copy(tmp_path, urdf_edits=[(r'<mass value="4.20888346239" />', '<mass value="6.5" />')],
                 toml_edits=[(r"^pulley_radius = 0.05 ", "pulley_radius = 0.08 ")])
    rob = loader.load_robot(path)
    assert rob.parametric.inertia[0] == pytest.approx(6.5) and rob.structure.platform_mass == pytest.approx(6.5)
    extra = np.asarray(rob.dynamics.D(POSE, 2.0)) - np.asarray(robot.dynamics.D(POSE, 2.0))
    np.testing.assert_allclose(extra[:3, :3], (6.5 - 4.20888346239) * np.eye(3), atol=1e-9)
    np.testing.assert_allclose(np.asarray(rob.kinematics.lengths(POSE)), np.asarray(robot.kinematics.lengths(POSE)))
    beta = [np.asarray(r.kinematics.drum_angles(POSE, np.zeros(6), np.zeros(6))).ravel() for r in (rob, robot)]
    np.testing.assert_allclose(beta[0] * 0.08, beta[1] * 0.05, rtol=1e-12)  # beta = beta0 - (L - q0) / r, the same L


@pytest.mark.parametrize("edit, error, fragment", [
    ((r"^payload = ", "paylod = "), RobotDescriptionError, "did you mean 'payload'"),
    ((r"^pulley_radius = 0.05", "pulley_radius = -0.05"), ParameterError, "pulley_radius"),
])
def test_the_files_are_checked_before_the_bridge_is_asked(tmp_path, bridge, edit, error, fragment):
    with pytest.raises(error, match=fragment):
        loader.load_robot(_copy(tmp_path, toml_edits=[edit]))
    assert bridge == []
