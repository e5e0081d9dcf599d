"""Statics (docs/model.md section 5, paper Eq. 1 at rest): J^T T_s = -G(X), T_s >= 0,
holding torques r T_s, and the rejection of unusable poses and parameters."""

from __future__ import annotations

import numpy as np
import pytest

import cable_robot
from cable_robot import NegativeTensionError, ParameterError, PoseError, SingularPoseError
from cable_robot.statics import check_pose

PAYLOADS = (0.0, 5.0, 13.0, 25.0)


def states(seed, n=20):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield np.r_[rng.uniform(-0.2, 0.2, 2), rng.uniform(1.3, 2.0), rng.uniform(-0.2, 0.2, 3)]


def G_of(rob, X, m_p):
    return np.asarray(rob.dynamics.G(X, m_p)).ravel()


@pytest.mark.parametrize("which", ["robot", "wide_robot"])
def test_static_tensions_balance_gravity(which, request):
    rob = request.getfixturevalue(which)
    checked = 0
    for X in states(20):
        for m_p in PAYLOADS:
            T = rob.static_tensions(X, m_p, check_sign=False)
            J = np.asarray(rob.kinematics.jacobian(X))
            assert T.shape == (rob.n,)
            assert np.max(np.abs(J.T @ T + G_of(rob, X, m_p))) < 1e-9
            checked += 1
    assert checked == 20 * len(PAYLOADS)


def test_static_tensions_positive_at_task_endpoints(robot):
    """13 kg (the paper's optimal-path payload) at X0 and Xf of the default robot."""
    for X in (robot.task.x0, robot.task.xf):
        T = robot.static_tensions(X, 13.0)
        assert np.all(T > 0), (X, T)
        # the vertical components of the cable forces carry the whole weight (z down: the
        # cables lengthen when the platform descends, dq/dz > 0, and pull it up)
        m = robot.structure.platform_mass + 13.0
        J = np.asarray(robot.kinematics.jacobian(np.asarray(X)))
        assert np.all(J[:, 2] > 0)
        assert J[:, 2] @ T == pytest.approx(m * 9.81, rel=1e-12)
        assert T.sum() > m * 9.81  # inclined cables: |dq/dz| < 1, so sum(T) exceeds the weight


def test_static_tensions_scale_with_total_mass(robot):
    """T_s is linear in the weight (m + m_p) g."""
    X = np.asarray(robot.task.x0)
    m = robot.structure.platform_mass
    T0, T13 = robot.static_tensions(X, 0.0), robot.static_tensions(X, 13.0)
    np.testing.assert_allclose(T13, T0 * (m + 13.0) / m, rtol=1e-12)


def test_holding_torques(robot, wide_robot):
    for rob in (robot, wide_robot):
        for X in (rob.task.x0, rob.task.xf):
            tau = rob.holding_torques(X, 13.0)
            r = rob.drives.array("pulley_radius")
            np.testing.assert_allclose(tau, r * rob.static_tensions(X, 13.0), rtol=1e-15)
            assert np.all(tau > 0)
    assert not np.allclose(robot.drives.array("pulley_radius"), wide_robot.drives.array("pulley_radius"))


def test_singular_pose_raises(robot):
    """z = 0: the platform lies in the anchor plane, every cable is horizontal, so
    dq/dz = 0 and J is rank deficient."""
    X = np.zeros(6)
    J = np.asarray(robot.kinematics.jacobian(X))
    np.testing.assert_allclose(J[:, 2], 0.0, atol=1e-15)
    assert np.linalg.svd(J, compute_uv=False).min() < 1e-12
    with pytest.raises(SingularPoseError, match="singular") as info:
        robot.static_tensions(X, 13.0)
    assert isinstance(info.value, PoseError) and isinstance(info.value, ValueError)
    with pytest.raises(SingularPoseError, match="singular"):
        robot.holding_torques(X, 0.0)
    # the same pose shifted sideways, still in the plane
    with pytest.raises(SingularPoseError, match="singular"):
        robot.static_tensions([0.1, -0.05, 0.0, 0.2, 0.0, 0.0], 5.0)


@pytest.mark.parametrize("X", [[3.0, 0.0, 1.5, 0.0, 0.0, 0.0],      # far outside the base
                               [0.0, 0.0, -1.5, 0.0, 0.0, 0.0]])    # above the anchor plane
def test_negative_tension_raises(robot, X):
    T = robot.static_tensions(X, 13.0, check_sign=False)
    assert np.any(T < 0)
    with pytest.raises(NegativeTensionError, match="negative") as info:
        robot.static_tensions(X, 13.0)
    assert isinstance(info.value, PoseError)
    with pytest.raises(NegativeTensionError):
        robot.holding_torques(X, 13.0)


@pytest.mark.parametrize("X", [[0.0, 0.0, 1.5, 0.0, 0.0],
                               [0.0, 0.0, 1.5, 0.0, 0.0, 0.0, 0.0],
                               [],
                               [0.0, 0.0, np.nan, 0.0, 0.0, 0.0],
                               [0.0, 0.0, np.inf, 0.0, 0.0, 0.0]])
def test_bad_pose_raises_pose_error(robot, X):
    with pytest.raises(PoseError, match="pose must be 6"):
        robot.static_tensions(X, 13.0)
    with pytest.raises(PoseError):
        robot.cable_lengths(X)
    with pytest.raises(PoseError):
        robot.jacobian(X)


@pytest.mark.parametrize("X", [np.zeros((2, 3)),
                               np.zeros((3, 2)),
                               np.zeros((1, 1, 6)),
                               [[0.0, 0.0, 1.5], [0.0, 0.0]],
                               [0.0, 0.0, [1.5], 0.0, 0.0, 0.0],
                               "0 0 1.5 0 0 0",
                               "1.5",
                               ["0", "0", "1.5", "0", "0", "0"],
                               {"z": 1.5},
                               [0.0, 0.0, 1.5j, 0.0, 0.0, 0.0],
                               None])
def test_malformed_pose_raises_pose_error(robot, X):
    """Wrong shapes, ragged lists, text and non-numeric entries are PoseErrors, not
    NumPy's TypeError/ValueError or a silently flattened pose."""
    with pytest.raises(PoseError, match="pose must be 6"):
        check_pose(X, 6)
    with pytest.raises(PoseError, match="pose must be 6"):
        robot.cable_lengths(X)
    with pytest.raises(PoseError, match="pose must be 6"):
        robot.static_tensions(X, 13.0)


@pytest.mark.parametrize("shape", [(6,), (6, 1), (1, 6)])
def test_pose_column_and_row_vectors_accepted(robot, shape):
    X = np.asarray(robot.task.x0, dtype=float)
    got = check_pose(X.reshape(shape), 6)
    assert got.shape == (6,) and got.dtype == float
    np.testing.assert_array_equal(got, X)
    np.testing.assert_allclose(robot.cable_lengths(X.reshape(shape)), robot.cable_lengths(X))


@pytest.mark.parametrize("m_p", [-1.0, -1e-9, float("nan"), float("inf")])
def test_bad_payload_raises_parameter_error(robot, m_p):
    with pytest.raises(ParameterError, match="payload") as info:
        robot.static_tensions(robot.task.x0, m_p)
    assert isinstance(info.value, ValueError)
    with pytest.raises(ParameterError):
        robot.holding_torques(robot.task.x0, m_p)


def test_error_hierarchy():
    for exc in (SingularPoseError, NegativeTensionError):
        assert issubclass(exc, PoseError)
    for exc in (PoseError, ParameterError, cable_robot.RobotDescriptionError):
        assert issubclass(exc, ValueError) and issubclass(exc, cable_robot.CableRobotError)


@pytest.mark.parametrize("which", ["robot", "wide_robot"])
def test_static_capacity_is_where_a_holding_torque_reaches_stall(which, request):
    r = request.getfixturevalue(which)
    cap = r.static_capacity()
    tau_s = r.drives.array("stall_torque")
    assert 0 < cap < np.inf
    ratio = max(np.max(r.holding_torques(X, cap) / tau_s) for X in (r.task.x0, r.task.xf))
    assert ratio == pytest.approx(1.0, abs=1e-9)
    for X in (r.task.x0, r.task.xf):  # just below, every motor holds
        assert np.all(r.holding_torques(X, 0.999 * cap) < tau_s)
    # one pose alone holds at least as much as both together
    assert r.static_capacity([r.task.x0]) >= cap and r.static_capacity([r.task.xf]) >= cap
