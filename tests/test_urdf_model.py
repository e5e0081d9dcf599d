"""URDF loading and validation (cable_robot.urdf_model; docs/model.md sections 1, 2, 7).

The error cases are modified copies of ``urdf/default_robot.urdf`` written to tmp_path;
each must raise RobotDescriptionError (a ValueError) whose message names the file and
the offending element.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import cable_robot
from cable_robot import RobotDescriptionError
from cable_robot.urdf_model import load_urdf

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"
DEFAULT_URDF = URDF_DIR / "default_robot.urdf"
CHAIN = ("joint_x", "joint_y", "joint_z", "joint_psi", "joint_theta", "joint_phi")
CHAIN_TYPES = ("prismatic",) * 3 + ("revolute",) * 3


# ---- helpers -----------------------------------------------------------------------------
def _edit(tmp_path: Path, name: str, edit) -> Path:
    """Write a copy of the default URDF, modified by ``edit(root)``, to tmp_path."""
    tree = ET.parse(DEFAULT_URDF)
    edit(tree.getroot())
    path = tmp_path / f"{name}.urdf"
    tree.write(path, encoding="unicode", xml_declaration=True)
    return path


def _remove_link(root: ET.Element, link: str) -> None:
    """Remove a link and the joint(s) whose child it is."""
    hits = [el for el in root.findall("link") if el.get("name") == link]
    hits += [j for j in root.findall("joint") if j.find("child").get("link") == link]
    assert len(hits) == 2, f"expected one link and one joint for {link}"
    for el in hits:
        root.remove(el)


def _joint(root: ET.Element, name: str) -> ET.Element:
    (j,) = [j for j in root.findall("joint") if j.get("name") == name]
    return j


def _raises(path: Path, *fragments: str) -> RobotDescriptionError:
    with pytest.raises(RobotDescriptionError) as info:
        load_urdf(path)
    msg = str(info.value)
    assert isinstance(info.value, ValueError)
    assert str(path) in msg, msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"
    return info.value


# ---- the bundled URDFs -------------------------------------------------------------------
@pytest.mark.parametrize("name", ["default_robot", "wide_robot"])
def test_bundled_urdfs_load(name):
    s = load_urdf(URDF_DIR / f"{name}.urdf")
    assert s.name == name
    assert s.n_cables == 6
    assert s.joint_names == CHAIN
    assert s.joint_types == CHAIN_TYPES
    assert s.base_anchors == tuple(f"base_anchor_{i}" for i in range(6))
    assert s.platform_anchors == tuple(f"platform_anchor_{i}" for i in range(6))
    assert s.base_anchor_positions.shape == (6, 3) and s.platform_anchor_positions.shape == (6, 3)
    # base anchors in the anchor plane z = 0, platform anchors in the plate plane
    np.testing.assert_allclose(s.base_anchor_positions[:, 2], 0.0, atol=1e-15)
    np.testing.assert_allclose(s.platform_anchor_positions[:, 2], 0.0, atol=1e-15)
    assert s.platform_mass > 0


def test_default_geometry_matches_model_md():
    """docs/model.md section 7: pair centres at 90/210/330 deg on a 1 m circle, pairs 0.6 m apart
    along the tangent; vertices at 30/150/270 deg on radius 2b/sqrt(3), b = 0.3 m; each
    anchor goes to the nearest vertex; plate mass rho sqrt(3) b^2 t (4.21 kg)."""
    s = load_urdf(DEFAULT_URDF)
    a, c = s.base_anchor_positions, s.platform_anchor_positions
    np.testing.assert_allclose(np.linalg.norm(a[:, :2], axis=1), math.hypot(1.0, 0.3), atol=1e-12)
    centres = []
    for k in range(3):
        pair = a[2 * k:2 * k + 2]
        assert np.linalg.norm(pair[0] - pair[1]) == pytest.approx(0.6, abs=1e-12)
        centres.append(pair.mean(axis=0))
    angles = sorted(math.degrees(math.atan2(p[1], p[0])) % 360 for p in centres)
    np.testing.assert_allclose(angles, [90.0, 210.0, 330.0], atol=1e-9)
    b = 0.3
    verts = np.array([[2 * b / math.sqrt(3) * math.cos(math.radians(t)),
                       2 * b / math.sqrt(3) * math.sin(math.radians(t)), 0.0] for t in (30, 150, 270)])
    for i in range(6):
        nearest = verts[np.argmin(np.linalg.norm(verts - a[i], axis=1))]
        np.testing.assert_allclose(c[i], nearest, atol=1e-12)
    for v in verts:  # two cables per vertex, from two different pairs
        users = [i for i in range(6) if np.allclose(c[i], v)]
        assert len(users) == 2 and users[0] // 2 != users[1] // 2
    assert s.platform_mass == pytest.approx(2700 * math.sqrt(3) * b**2 * 0.01, rel=1e-10)


# ---- error cases -------------------------------------------------------------------------
def test_missing_anchor(tmp_path):
    path = _edit(tmp_path, "missing_anchor", lambda r: _remove_link(r, "base_anchor_3"))
    _raises(path, "base_anchor_3", "missing")


def test_five_cables(tmp_path):
    def edit(root):
        _remove_link(root, "base_anchor_5")
        _remove_link(root, "platform_anchor_5")

    path = _edit(tmp_path, "five_cables", edit)
    _raises(path, "5 cables", "6")


def test_malformed_xml(tmp_path):
    text = DEFAULT_URDF.read_text()
    path = tmp_path / "truncated.urdf"
    path.write_text(text[: len(text) // 2])
    _raises(path, "XML", "malformed")


def test_missing_platform_link(tmp_path):
    def edit(root):
        (plat,) = [el for el in root.findall("link") if el.get("name") == "platform"]
        root.remove(plat)

    path = _edit(tmp_path, "no_platform", edit)
    _raises(path, "'platform'", "not defined")


def test_platform_link_renamed(tmp_path):
    """No link called 'platform' at all (every reference renamed): the loader names the
    missing platform link."""
    text = DEFAULT_URDF.read_text().replace('"platform"', '"plate"')
    path = tmp_path / "renamed_platform.urdf"
    path.write_text(text)
    _raises(path, "link 'platform'", "platform link is missing")


def _freeze(root: ET.Element, *names: str) -> None:
    for name in names:
        j = _joint(root, name)
        j.set("type", "fixed")
        for tag in ("axis", "limit"):
            j.remove(j.find(tag))


def test_a_chain_of_five_joints_is_a_five_dof_platform(tmp_path):
    """k = 5 with six cables: one redundant cable, accepted (n >= k)."""
    s = load_urdf(_edit(tmp_path, "five_joints", lambda r: _freeze(r, "joint_phi")))
    assert s.joint_names == CHAIN[:5] and s.dof == 5 and s.n_cables == 6


def test_a_chain_of_one_joint_is_refused(tmp_path):
    path = _edit(tmp_path, "one_joint", lambda r: _freeze(r, *CHAIN[1:]))
    _raises(path, "1 moving joints", "joint_x", "2 to 6 1-DOF joints")


def test_fewer_cables_than_degrees_of_freedom_are_refused(tmp_path):
    """n < k: named with the chain and the fix, in one line."""
    def edit(root):
        for i in (3, 4, 5):
            _remove_link(root, f"base_anchor_{i}")
            _remove_link(root, f"platform_anchor_{i}")

    err = _raises(_edit(tmp_path, "three_cables", edit), "3 cables", "6 degrees of freedom", "at least 6 cables")
    assert "\n" not in str(err)


def test_coincident_base_anchors_are_accepted(tmp_path):
    """Two cables from one point (RoboCrane-like): base anchor 1 moved onto base anchor 0."""
    def edit(root):
        xyz = _joint(root, "base_anchor_0_joint").find("origin").get("xyz")
        _joint(root, "base_anchor_1_joint").find("origin").set("xyz", xyz)

    s = load_urdf(_edit(tmp_path, "coincident", edit))
    np.testing.assert_array_equal(s.base_anchor_positions[0], s.base_anchor_positions[1])


def test_continuous_joint_in_chain(tmp_path):
    path = _edit(tmp_path, "continuous", lambda r: _joint(r, "joint_phi").set("type", "continuous"))
    _raises(path, "joint_phi", "continuous")


def test_anchor_not_rigidly_attached(tmp_path):
    path = _edit(tmp_path, "loose_anchor",
                 lambda r: _joint(r, "base_anchor_0_joint").find("parent").set("link", "link_x"))
    _raises(path, "base_anchor_0", "fixed")


def test_platform_without_mass(tmp_path):
    def edit(root):
        (plat,) = [el for el in root.findall("link") if el.get("name") == "platform"]
        plat.remove(plat.find("inertial"))

    path = _edit(tmp_path, "massless", edit)
    _raises(path, "link 'platform'", "mass")


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.urdf"
    _raises(path, "does not exist")


def test_load_robot_propagates_urdf_errors(tmp_path):
    """load_robot validates the URDF before anything is compiled or run."""
    _edit(tmp_path, "default_robot", lambda r: _remove_link(r, "base_anchor_3"))
    (tmp_path / "default_robot.toml").write_text((URDF_DIR / "default_robot.toml").read_text())
    with pytest.raises(RobotDescriptionError, match="base_anchor_3"):
        cable_robot.load_robot(tmp_path / "default_robot.toml")


@pytest.mark.parametrize("rpy", ["0 0 0", "1.5707963267948966 0 0", "0 1.5707963267948966 0"])
def test_base_z_not_down(tmp_path, rpy):
    """docs/model.md section 1: gravity is +z of the base frame; a world -> base joint that does
    not turn z down is rejected."""
    path = _edit(tmp_path, "base_z_up",
                 lambda r: _joint(r, "world_to_base").find("origin").set("rpy", rpy))
    _raises(path, "world_to_base", "gravity", "+z of 'base'")


def test_base_z_down_with_yaw_and_offset(tmp_path):
    """A yaw about the vertical and a translation of the base keep gravity along +z_B."""
    def edit(root):
        o = _joint(root, "world_to_base").find("origin")
        o.set("rpy", "3.141592653589793 0 0.7")
        o.set("xyz", "1 2 3")

    s = load_urdf(_edit(tmp_path, "base_yawed", edit))
    assert s.n_cables == 6


# ---- faults a user found: attribute values, duplicates ----------------------------------------
def _platform_mass(root: ET.Element, value: str) -> None:
    (plat,) = [el for el in root.findall("link") if el.get("name") == "platform"]
    plat.find("inertial/mass").set("value", value)


@pytest.mark.parametrize("value", ["heavy", "-4", "nan", "0"])
def test_platform_mass_not_a_positive_number(tmp_path, value):
    """The message says the mass must be a positive number and shows the value (not yourdfpy's
    "could not convert string to float" with a hint about names)."""
    path = _edit(tmp_path, "bad_mass", lambda r: _platform_mass(r, value))
    err = _raises(path, "link 'platform'", f'<mass value="{value}">', "positive number", "Fix")
    assert "name" not in str(err).split("Fix")[1]


def _duplicate(root: ET.Element, tag: str, name: str) -> None:
    (el,) = [e for e in root.findall(tag) if e.get("name") == name]
    root.append(ET.fromstring(ET.tostring(el)))


@pytest.mark.parametrize("tag, name", [("link", "base_anchor_0"), ("joint", "joint_x")])
def test_duplicate_names(tmp_path, tag, name):
    path = _edit(tmp_path, f"duplicate_{tag}", lambda r: _duplicate(r, tag, name))
    _raises(path, f"{tag} '{name}'", "defined 2 times", "unique", "Fix")


def test_link_with_two_parent_joints(tmp_path):
    def edit(root):
        j = ET.fromstring(ET.tostring(_joint(root, "base_anchor_0_joint")))
        j.set("name", "second_joint")
        root.append(j)

    path = _edit(tmp_path, "two_parents", edit)
    _raises(path, "link 'base_anchor_0'", "base_anchor_0_joint", "second_joint")


@pytest.mark.parametrize("where, attr, value, fragments", [
    ("base_anchor_0_joint", "origin@xyz", "0.3 1", ["joint 'base_anchor_0_joint'", 'xyz="0.3 1"', "3 finite numbers"]),
    ("joint_x", "limit@lower", "x", ["joint 'joint_x'", 'lower="x"', "a finite number"]),
    ("joint_x", "axis@xyz", "0 0 0", ["joint 'joint_x'", "axis", "zero"]),
    ("joint_x", "limit@lower", "6", ["joint 'joint_x'", "lower is above upper"]),
])
def test_bad_joint_attribute(tmp_path, where, attr, value, fragments):
    tag, name = attr.split("@")
    path = _edit(tmp_path, "bad_attr", lambda r: _joint(r, where).find(tag).set(name, value))
    _raises(path, *fragments)


def test_joint_limits_are_recorded():
    s = load_urdf(DEFAULT_URDF)
    assert s.joint_limits[:3] == ((-5.0, 5.0),) * 3
    assert s.joint_limits[3] == pytest.approx((-math.pi, math.pi), abs=1e-10)
