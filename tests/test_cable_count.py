"""Robots of n cables on k platform degrees of freedom, n >= k (docs/robots.md, docs/model.md
section 5): the bundled 4-cable point mass (k = 3), the 8-cable robot (k = 6) and a limit case
that ties a 7-cable robot to the 6-cable default one."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import cable_robot
from cable_robot import ParameterError
from cable_robot.app.cli import main
from cable_robot.config import bundled_robot_path


def test_the_point_mass_has_three_coordinates_and_four_cables(point_mass_robot):
    rob = point_mass_robot
    assert (rob.n, rob.kinematics.nx, rob.redundancy) == (4, 3, 1)
    assert rob.structure.joint_names == ("joint_x", "joint_y", "joint_z")
    assert rob.drive_model("rigid").nx == 6 and rob.drive_model("flexible").nx == 14
    J = rob.jacobian(rob.task.x0)
    assert J.shape == (4, 3)
    # a point mass: J's rows are the unit vectors from the base anchors to the mass
    np.testing.assert_allclose(np.linalg.norm(J, axis=1), 1.0, rtol=1e-12)


def test_a_six_number_pose_on_the_point_mass_is_refused_in_one_line(tmp_path):
    src = bundled_robot_path("point_mass_robot")
    text = src.read_text().replace("x0 = [-0.1, -0.1, 1.5]", "x0 = [-0.1, -0.1, 1.5, 0.0, 0.0, 0.0]")
    (tmp_path / "pm.toml").write_text(text.replace('urdf = "point_mass_robot.urdf"',
                                                   f'urdf = "{src.with_suffix(".urdf")}"'))
    with pytest.raises(ParameterError) as info:
        cable_robot.load_robot(tmp_path / "pm.toml")
    msg = str(info.value)
    assert "x0 has 6 entries" in msg and "must have 3 entries" in msg and "give each pose 3 numbers" in msg
    assert "\n" not in msg


@pytest.mark.parametrize("name, n, k", [("point_mass_robot", 4, 3), ("eight_cable_robot", 8, 6)])
def test_info_reports_every_cable(name, n, k, capsys):
    assert main(["info", "--robot", str(bundled_robot_path(name)), "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n_cables"] == n and len(d["cables"]) == n and len(d["task"]["x0"]) == k
    for end in d["ends"].values():
        assert len(end["static_tensions_N"]) == n and min(end["static_tensions_N"]) > 0


# ---- the limit case: a cable split in two halves is the 6-cable robot ---------------------

@pytest.fixture(scope="module")
def split_robot(tmp_path_factory, robot):
    """The default robot with cable 0 split into two cables 0 and 6 on the same anchors, each
    with half of cable 0's drive (inertias, stall torque and stiffness; the same radius and
    speed): with equal torques it is the 6-cable robot (docs/robots.md)."""
    folder = tmp_path_factory.mktemp("split")
    tree = ET.parse(robot.config.urdf)
    root = tree.getroot()
    for side in ("base", "platform"):
        (joint,) = [j for j in root.findall("joint") if j.get("name") == f"{side}_anchor_0_joint"]
        ET.SubElement(root, "link", name=f"{side}_anchor_6")
        twin = ET.SubElement(root, "joint", name=f"{side}_anchor_6_joint", type="fixed")
        ET.SubElement(twin, "parent", link=side)
        ET.SubElement(twin, "child", link=f"{side}_anchor_6")
        ET.SubElement(twin, "origin", xyz=joint.find("origin").get("xyz"), rpy="0 0 0")
    tree.write(folder / "split.urdf", encoding="unicode", xml_declaration=True)
    d = robot.drives
    half = {f: [getattr(d, f)[0] / 2, *getattr(d, f)[1:], getattr(d, f)[0] / 2]
            for f in ("pulley_inertia", "motor_inertia", "stall_torque", "stiffness")}
    same = {f: [*getattr(d, f), getattr(d, f)[0]] for f in ("pulley_radius", "no_load_speed")}
    t = robot.task
    lines = ['urdf = "split.urdf"', "[drives]"]
    lines += [f"{k} = {v}" for k, v in {**half, **same}.items()]
    lines += ["[task]", f"x0 = {list(t.x0)}", f"xf = {list(t.xf)}", f"tf = {t.tf}", f"payload = {t.payload}"]
    (folder / "split.toml").write_text("\n".join(lines) + "\n")
    return cable_robot.load_robot(folder / "split.toml")


def test_a_split_cable_shares_its_static_tension_equally(split_robot, robot):
    for X in (robot.task.x0, robot.task.xf):
        for m_p in (0.0, 13.0):
            T6, T7 = robot.static_tensions(X, m_p), split_robot.static_tensions(X, m_p)
            np.testing.assert_allclose(T7[[0, 6]], T6[0] / 2, rtol=1e-10)
            np.testing.assert_allclose(T7[1:6], T6[1:], rtol=1e-10)
    assert split_robot.static_capacity() == pytest.approx(robot.static_capacity(), rel=1e-9)


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_a_split_cable_with_equal_torques_moves_as_the_six_cable_robot(split_robot, robot, kind):
    """The state equations agree when the two halves get half of cable 0's torque each."""
    rng = np.random.default_rng(7)
    m6, m7 = robot.drive_model(kind), split_robot.drive_model(kind)
    K6 = robot.drives.array("stiffness")
    for _ in range(5):
        X = np.r_[rng.uniform(-0.1, 0.1, 2), rng.uniform(1.5, 1.8), rng.uniform(-0.05, 0.05, 3)]
        Xd = rng.normal(scale=0.3, size=6)
        tau6 = rng.uniform(0.5, 2.5, 6)
        tau7 = np.r_[tau6[0] / 2, tau6[1:], tau6[0] / 2]
        p6 = robot.flexible_parameters(13.0, K6)
        p7 = split_robot.flexible_parameters(13.0, split_robot.drives.array("stiffness"))
        if kind == "rigid":
            x6 = x7 = np.r_[X, Xd]
        else:
            bm = rng.normal(scale=0.01, size=6) + np.asarray(robot.kinematics.drum_angles(X, p6["beta0"],
                                                                                         p6["q0"])).ravel()
            bmd = rng.normal(scale=0.5, size=6)
            x6, x7 = np.r_[X, Xd, bm, bmd], np.r_[X, Xd, bm, bm[0], bmd, bmd[0]]
        args6 = [x6, tau6, 13.0, p6["K"], p6["beta0"], p6["q0"]]
        args7 = [x7, tau7, 13.0, p7["K"], p7["beta0"], p7["q0"]]
        f6, f7 = np.asarray(m6.ode(*args6)).ravel(), np.asarray(m7.ode(*args7)).ravel()
        np.testing.assert_allclose(f7[:12], f6[:12], rtol=1e-9, atol=1e-9)
        T6, T7 = np.asarray(m6.tension(*args6)).ravel(), np.asarray(m7.tension(*args7)).ravel()
        np.testing.assert_allclose(T7[[0, 6]], T6[0] / 2, rtol=1e-9)


# ---- both methods on the point mass (small generated code: it compiles in seconds) ----------

@pytest.fixture(scope="module")
def point_mass_rigid_9kg(point_mass_robot):
    from cable_robot.solvers.tpbvp import TPBVPSolver

    return TPBVPSolver(point_mass_robot, "rigid").solve(9.0)


def test_the_optimal_torques_of_a_redundant_robot_satisfy_the_dynamics(point_mass_robot, point_mass_rigid_9kg):
    """Inverse dynamics (numeric Pinocchio) from the path's own tensions, corrected by the least
    change that balances the wrench: the correction, in torque, is what the optimal torques
    miss of the dynamics; and the torques replayed open loop reach the goal."""
    from cable_robot.solvers.verify import verify

    res = point_mass_rigid_9kg
    assert res.success and res.verified and res.stats["tension"]["min_slack_replay_N"] > 0
    v = verify(point_mass_robot, res)
    assert v.max_diff < 1e-2 * float(np.max(np.abs(res.tau)))  # differentiated velocities: mesh-limited
    assert v.terminal_pose_error < 1e-6


def test_the_point_mass_dlcc_agrees_between_the_methods(point_mass_robot, point_mass_rigid_9kg):
    """Rigid, rest, tension required: the indirect bisection and the direct NLP within 1 %,
    above the static capacity (the rest definition carries more than the motors hold)."""
    from cable_robot.solvers.direct import solve_direct
    from cable_robot.solvers.dlcc import dlcc

    ind = dlcc(point_mass_robot, "rigid", tol=0.05, start=point_mass_rigid_9kg, m0=9.0)
    direct = solve_direct(point_mass_robot, "rigid", problem="max_payload", require_tension=True)
    assert ind.success and direct.success
    assert ind.dlcc == pytest.approx(direct.payload, rel=0.01)
    assert ind.dlcc > point_mass_robot.static_capacity()


# ---- k = 2: a planar point mass on three cables --------------------------------------------

PLANAR_URDF = """<?xml version="1.0"?>
<robot name="planar_point_mass">
  <link name="world"/>
  <joint name="world_to_base" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0 0 0" rpy="3.141592653589793 0 0"/></joint>
  <link name="base"/>
  <joint name="joint_x" type="prismatic"><parent link="base"/><child link="link_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-5" upper="5" effort="0" velocity="0"/></joint>
  <link name="link_x"/>
  <joint name="joint_z" type="prismatic"><parent link="link_x"/><child link="platform"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-5" upper="5" effort="0" velocity="0"/></joint>
  <link name="platform"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/>
    <inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="payload"/>
  <joint name="payload_joint" type="fixed"><parent link="platform"/><child link="payload"/>
    <origin xyz="0 0 0" rpy="0 0 0"/></joint>
{anchors}
</robot>
"""


@pytest.fixture(scope="module")
def planar_robot(tmp_path_factory):
    """k = 2 (x and z), n = 3: cables from (-1, 0), (0.2, 0) and (1, 0) in the base's x-z plane."""
    folder = tmp_path_factory.mktemp("planar")
    anchors = []
    for i, x in enumerate((-1.0, 0.2, 1.0)):
        for side, xyz in (("base", f"{x} 0 0"), ("platform", "0 0 0")):
            anchors.append(f'  <link name="{side}_anchor_{i}"/><joint name="{side}_anchor_{i}_joint" type="fixed">'
                           f'<parent link="{side}"/><child link="{side}_anchor_{i}"/>'
                           f'<origin xyz="{xyz}" rpy="0 0 0"/></joint>')
    (folder / "planar.urdf").write_text(PLANAR_URDF.replace("{anchors}", "\n".join(anchors)))
    (folder / "planar.toml").write_text(
        'urdf = "planar.urdf"\n[drives]\npulley_radius = 0.05\npulley_inertia = 8e-4\nmotor_inertia = 8e-4\n'
        "stiffness = 20.0\nstall_torque = 2.84\nno_load_speed = 330.0\n"
        "[task]\nx0 = [-0.1, 1.0]\nxf = [0.1, 1.2]\ntf = 1.0\npayload = 2.0\n")
    return cable_robot.load_robot(folder / "planar.toml")


def test_a_planar_point_mass_moves_on_three_cables(planar_robot):
    """The smallest platform the package takes: its path, tensions and the Fig. 4 positions."""
    from cable_robot.app.figures import fig_paths_xyz
    from cable_robot.app.study.report import platform_positions
    from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver

    rob = planar_robot
    assert (rob.n, rob.kinematics.nx) == (3, 2)
    res = TPBVPSolver(rob, "rigid", TPBVPOptions(backend="vm")).solve(2.0)  # CasADi's VM: nothing to compile
    assert res.success and res.verified and res.tension.shape[0] == 3
    P = platform_positions(rob)(res.x)
    np.testing.assert_allclose(P[[0, 2]], res.x[:2], atol=1e-12)  # x and z of B; y stays 0
    np.testing.assert_allclose(P[1], 0.0, atol=1e-12)
    fig = fig_paths_xyz({"rigid": res}, "planar", x0=P[:, 0], xf=P[:, -1], position=platform_positions(rob))
    assert fig.axes and fig.axes[0].get_title() == "platform path"


def test_the_direct_nlp_follows_the_end_distribution_onto_its_next_piece(point_mass_robot):
    """With T_min = 33 N a cable sits on its floor at X0 at 9 kg, not at the `hold` optimum: the
    NLP solved on the 9 kg piece of the distribution ends off it, is solved again on the next
    piece, and ends where the exact distribution holds (the 12.60 kg of T_min = 0, where the
    floor no longer binds)."""
    import dataclasses

    from cable_robot.solvers.direct import solve_direct

    rob = point_mass_robot
    floor = dataclasses.replace(rob, config=dataclasses.replace(
        rob.config, drives=rob.drives.with_tension_bounds(min_tension=33.0)), _models={})
    assert min(floor.static_tensions(rob.task.x0, 9.0)) == pytest.approx(33.0)
    res = solve_direct(floor, "rigid", problem="max_payload", boundary="hold", payload=9.0)
    free = solve_direct(rob, "rigid", problem="max_payload", boundary="hold", payload=9.0)
    assert res.success and res.stats["distribution_passes"] >= 2
    assert res.stats["end_distribution_error_N"] < 1e-6
    assert res.payload == pytest.approx(free.payload, rel=1e-6)
