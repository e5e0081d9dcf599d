"""D, C, G of the symbolic model (paper Eq. 1, docs/model.md section 2) against numeric Pinocchio.

The package obtains D(X; m_p), C(X, Xd; m_p) and G(X; m_p) by casting the URDF model to
CasADi SX with a symbolic point payload. Here the same quantities are computed by plain
numeric Pinocchio from the URDF, with the payload added numerically, and compared at
seeded random states near the workspace for several payloads. Both sides run the same
algorithms in double precision on O(10) kg / O(100) N numbers, so they agree to
roundoff (~1e-13); 1e-9 leaves a wide margin while catching any modelling slip
(a wrong payload placement, a missing term, an unsymmetrized D, ...).
"""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

import cable_robot

PAYLOADS = (0.0, 5.0, 13.0, 25.0)
N_STATES = 24
TOL = 1e-9
GRAVITY = 9.81


def random_states(seed: int, n: int = N_STATES):
    """Poses near the workspace and velocities in [-1, 1] (seeded)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        X = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(1.2, 2.0), rng.uniform(-0.5, 0.5, 3)]
        Xd = rng.uniform(-1.0, 1.0, 6)
        yield X, Xd


def numeric_model(urdf, payload: float, payload_frame: str = "payload"):
    """Numeric Pinocchio model of ``urdf`` with a point mass ``payload`` at the payload frame."""
    model = pin.buildModelFromUrdf(str(urdf))
    frame = model.frames[model.getFrameId(payload_frame)]
    model.inertias[frame.parentJoint] += pin.Inertia(payload, frame.placement.translation,
                                                     np.zeros((3, 3)))
    return model, model.createData()


def reference(model, data, X, Xd):
    """(D, C, G) from numeric Pinocchio; D symmetrized from its upper triangle."""
    M = np.array(pin.crba(model, data, X))
    D = np.triu(M) + np.triu(M, 1).T
    nle = np.array(pin.nonLinearEffects(model, data, X, Xd))
    G = np.array(pin.computeGeneralizedGravity(model, data, X))
    return D, nle - G, G


def package(rob, X, Xd, m_p):
    D = np.asarray(rob.dynamics.D(X, m_p))
    C = np.asarray(rob.dynamics.C(X, Xd, m_p)).ravel()
    G = np.asarray(rob.dynamics.G(X, m_p)).ravel()
    return D, C, G


def _compare(rob, seed):
    models = {m: numeric_model(rob.config.urdf, m, rob.config.payload_frame) for m in PAYLOADS}
    count = 0
    for k, (X, Xd) in enumerate(random_states(seed)):
        for m_p in PAYLOADS:
            D_ref, C_ref, G_ref = reference(*models[m_p], X, Xd)
            D, C, G = package(rob, X, Xd, m_p)
            assert D.shape == (6, 6) and C.shape == (6,) and G.shape == (6,)
            ctx = f"state {k}, X = {X.tolist()}, Xd = {Xd.tolist()}, m_p = {m_p}"
            assert np.max(np.abs(D - D_ref)) < TOL, ctx
            assert np.max(np.abs(C - C_ref)) < TOL, ctx
            assert np.max(np.abs(G - G_ref)) < TOL, ctx
            count += 1
    assert count == N_STATES * len(PAYLOADS)


@pytest.mark.parametrize("which", ["robot", "wide_robot"])
def test_dcg_match_numeric_pinocchio(which, request):
    rob = request.getfixturevalue(which)
    _compare(rob, seed={"robot": 1, "wide_robot": 2}[which])


@pytest.mark.parametrize("which", ["robot", "wide_robot"])
def test_inertia_symmetric_positive_definite(which, request):
    rob = request.getfixturevalue(which)
    for X, _ in random_states(3):
        for m_p in PAYLOADS:
            D = np.asarray(rob.dynamics.D(X, m_p))
            assert np.max(np.abs(D - D.T)) < 1e-12
            eig = np.linalg.eigvalsh(0.5 * (D + D.T))
            assert eig.min() > 1e-3, (X.tolist(), m_p, eig)


@pytest.mark.parametrize("which", ["robot", "wide_robot"])
def test_translational_inertia_and_gravity_conventions(which, request):
    """Independent of Pinocchio: the translational block of D is (m + m_p) I3 (the chain
    starts with prismatic x, y, z), and with z_B pointing down (docs/model.md section 1) the
    generalized gravity is G = -(m + m_p) g e_z with no torque (payload and centre of
    mass at the platform origin)."""
    rob = request.getfixturevalue(which)
    m = rob.structure.platform_mass
    for X, Xd in random_states(4, 6):
        for m_p in PAYLOADS:
            D, C, G = package(rob, X, Xd, m_p)
            np.testing.assert_allclose(D[:3, :3], (m + m_p) * np.eye(3), atol=1e-12)
            np.testing.assert_allclose(D[:3, 3:], 0.0, atol=1e-12)
            np.testing.assert_allclose(G, [0, 0, -(m + m_p) * GRAVITY, 0, 0, 0], atol=1e-9)
            # a point payload on the rotation axes adds no Coriolis term: C does not depend on m_p
            np.testing.assert_allclose(C, package(rob, X, Xd, 0.0)[1], atol=1e-12)


def test_velocity_terms_quadratic(robot):
    """C(X, Xd) is quadratic in Xd (Coriolis and centrifugal terms) and zero at rest."""
    for X, Xd in random_states(5, 5):
        C1 = package(robot, X, Xd, 13.0)[1]
        C2 = package(robot, X, 2.0 * Xd, 13.0)[1]
        C0 = package(robot, X, 0.0 * Xd, 13.0)[1]
        np.testing.assert_allclose(C0, 0.0, atol=1e-12)
        np.testing.assert_allclose(C2, 4.0 * C1, atol=1e-10)
        assert np.max(np.abs(C1)) > 1e-4  # rotating platform: non-trivial C


def test_second_robot_differs(robot, wide_robot):
    X = np.array([0.05, -0.1, 1.5, 0.1, -0.2, 0.15])
    D1, D2 = np.asarray(robot.dynamics.D(X, 13.0)), np.asarray(wide_robot.dynamics.D(X, 13.0))
    J1, J2 = np.asarray(robot.kinematics.jacobian(X)), np.asarray(wide_robot.kinematics.jacobian(X))
    assert np.max(np.abs(D1 - D2)) > 1e-2
    assert np.max(np.abs(J1 - J2)) > 1e-2
    assert robot.structure.platform_mass != pytest.approx(wide_robot.structure.platform_mass)


def test_offset_payload_matches_numeric_pinocchio(robot, tmp_path):
    """A payload frame away from the platform origin (the bundled robots put it at the
    origin): the symbolic payload must sit at the frame's placement, which couples the
    translational and rotational blocks of D and makes C and G depend on m_p."""
    text = robot.config.urdf.read_text()
    new, n = re.subn(r'(<joint name="payload_joint" type="fixed">.*?<origin xyz=")0 0 0(")',
                     r"\g<1>0.05 -0.03 0.02\g<2>", text, flags=re.S)
    assert n == 1
    (tmp_path / "offset_robot.urdf").write_text(new)
    toml = robot.config.source.read_text().replace('"default_robot.urdf"', '"offset_robot.urdf"')
    (tmp_path / "offset_robot.toml").write_text(toml)
    rob = cable_robot.load_robot(tmp_path / "offset_robot.toml")
    assert rob.config.urdf.resolve() == (tmp_path / "offset_robot.urdf").resolve()
    for k, (X, Xd) in enumerate(random_states(6, 8)):
        for m_p in PAYLOADS:
            model, data = numeric_model(rob.config.urdf, m_p)
            refs = reference(model, data, X, Xd)
            for name, got, ref in zip("DCG", package(rob, X, Xd, m_p), refs):
                assert np.max(np.abs(got - ref)) < TOL, (name, k, m_p)
    D = np.asarray(rob.dynamics.D(np.array([0, 0, 1.5, 0, 0, 0.0]), 10.0))
    assert np.max(np.abs(D[:3, 3:])) > 0.1  # the offset really couples the blocks


def test_unaligned_and_reversed_axes_match_numeric_pinocchio(robot, tmp_path):
    """The bridge instantiates Pinocchio for revolute and prismatic joints only, about a
    coordinate axis or any other (its joint collection): a chain with a tilted revolute
    axis and tilted and reversed prismatic ones (Pinocchio's unaligned joint types) gives
    the D, nle and G of numeric Pinocchio with its full joint collection. (The chain no
    longer spans the pose of docs/model.md, so this checks the bridge's Function itself.)"""
    from cable_robot.codegen.dynamics import pinocchio_function

    text = robot.config.urdf.read_text()
    for joint, axis in (("joint_phi", "0.6 0 0.8"), ("joint_z", "0 0 -1"), ("joint_x", "0.8 0.6 0")):
        text, n = re.subn(rf'(<joint name="{joint}" type="\w+">.*?<axis xyz=")[^"]*(")', rf"\g<1>{axis}\g<2>",
                          text, count=1, flags=re.S)
        assert n == 1, joint
    urdf = tmp_path / "tilted_robot.urdf"
    urdf.write_text(text)
    model = pin.buildModelFromUrdf(str(urdf))
    kinds = {model.names[i]: model.joints[i].shortname() for i in range(1, model.njoints)}
    assert kinds["joint_phi"] == "JointModelRevoluteUnaligned" and kinds["joint_x"] == "JointModelPrismaticUnaligned"
    fun = pinocchio_function(urdf, "base", "payload", ["platform"], progress=lambda m: None)
    frame = model.frames[model.getFrameId("payload")]
    body = model.inertias[frame.parentJoint]
    I = body.inertia
    inertia = [body.mass, *body.lever, I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]]
    for k, (X, Xd) in enumerate(random_states(7, 6)):
        for m_p in (0.0, 13.0):
            D_ref, C_ref, G_ref = reference(*numeric_model(urdf, m_p), X, Xd)
            D, nle, G = (np.asarray(v) for v in fun(X, Xd, m_p, inertia, frame.placement.translation)[:3])
            for name, got, ref in (("D", D, D_ref), ("nle", nle.ravel(), C_ref + G_ref), ("G", G.ravel(), G_ref)):
                assert np.max(np.abs(got - ref)) < TOL, (name, k, m_p)


def test_a_joint_type_outside_the_bridge_collection_is_named(robot, tmp_path):
    """The URDF checks admit revolute and prismatic chains only; called directly on a
    floating joint, the bridge itself names the joint and its type (exit 3, a model error)."""
    from cable_robot.codegen.dynamics import pinocchio_function
    from cable_robot.errors import RobotDescriptionError

    urdf = tmp_path / "floating.urdf"
    urdf.write_text('<robot name="f"><link name="base"/><link name="platform"><inertial><mass value="1"/>'
                    '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
                    '<joint name="float" type="floating"><parent link="base"/><child link="platform"/></joint>'
                    '</robot>')
    with pytest.raises(RobotDescriptionError, match=r"joint 'float' is a JointModelFreeFlyer.*revolute and "
                                                    r"prismatic joints only"):
        pinocchio_function(urdf, "base", "platform", ["platform"], progress=lambda m: None)


def test_a_robot_moved_as_a_whole_shares_the_model_of_the_unmoved_one(tmp_path):
    """The edges issue: the world -> base placement (here moved by (1, 2, 3) m and turned
    0.7 rad about the vertical) changes nothing in base coordinates, so the bridge builds
    the same Function, and the generated code it feeds is not compiled again."""
    from cable_robot.codegen.dynamics import pinocchio_function
    from cable_robot.config import default_robot_path, robot_files

    _, _, urdf = robot_files(default_robot_path())
    text = urdf.read_text()
    moved_text = text.replace('<origin xyz="0 0 0" rpy="3.1415926535897931 0 0" />',
                              '<origin xyz="1 2 3" rpy="3.1415926535897931 0 0.7" />', 1)
    assert moved_text != text
    moved = tmp_path / "moved.urdf"
    moved.write_text(moved_text)
    frames = ["platform", "base_anchor_0"]
    a = pinocchio_function(urdf, "base", "payload", frames, progress=lambda m: None)
    b = pinocchio_function(moved, "base", "payload", frames, progress=lambda m: None)
    assert a.serialize() == b.serialize()
