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


# ---- n > k cables: the least-effort distribution (a QP) and the static capacity (an LP) ----

def _random_problem(rng):
    n = int(rng.integers(3, 9))
    k = int(rng.integers(2, n))
    J = rng.normal(size=(n, k))
    G = -J.T @ rng.uniform(1.0, 10.0, n)  # some positive tensions balance it
    return J, G, rng.uniform(0.5, 2.0, n), np.full(n, rng.uniform(0.0, 3.0)), np.full(n, rng.uniform(8.0, 20.0))


def test_distribution_is_the_least_effort_within_the_bounds():
    """Against SLSQP on random problems: balanced, within the bounds, and no larger effort."""
    from scipy.optimize import minimize

    from cable_robot.statics import distribution

    rng = np.random.default_rng(20261222)
    compared = 0
    for _ in range(60):
        J, G, w, lo, hi = _random_problem(rng)
        T = distribution(J, G, weights=w, lower=lo, upper=hi)
        ref = minimize(lambda t: np.sum((w * t) ** 2), np.clip(np.ones(len(w)) * 5, lo, hi), method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda t: J.T @ t + G}], bounds=list(zip(lo, hi)),
                       options={"ftol": 1e-14, "maxiter": 500})
        ref_ok = ref.success and np.max(np.abs(J.T @ ref.x + G)) < 1e-6
        if T is None:
            assert not ref_ok, "the QP found no distribution where SLSQP found one"
            continue
        assert np.max(np.abs(J.T @ T + G)) < 1e-8
        assert np.all(T >= lo - 1e-9) and np.all(T <= hi + 1e-9)
        if ref_ok:
            assert np.sum((w * T) ** 2) <= np.sum((w * ref.x) ** 2) * (1 + 1e-7) + 1e-9
            compared += 1
    assert compared >= 30


def test_distribution_without_active_bounds_is_the_weighted_minimum_norm():
    from cable_robot.statics import distribution, minimum_norm

    rng = np.random.default_rng(3)
    J = rng.normal(size=(8, 6))
    G = -J.T @ np.full(8, 10.0)
    w = rng.uniform(0.5, 2.0, 8)
    T = minimum_norm(J, G, w)
    # the stationarity of min |w T|^2 on J^T T = -G: w^2 T lies in the range of J
    coef = np.linalg.lstsq(J, w**2 * T, rcond=None)[0]
    np.testing.assert_allclose(J @ coef, w**2 * T, atol=1e-9)
    if np.all(T > 0):
        np.testing.assert_allclose(distribution(J, G, weights=w, lower=np.zeros(8), upper=np.full(8, np.inf)), T)


def test_no_distribution_within_bounds_is_none_and_named():
    from cable_robot.statics import distribution, static_tensions

    J = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    G = np.array([-30.0, -30.0])  # needs T0 + T2 = 30 and T1 + T2 = 30
    assert distribution(J, G, lower=np.zeros(3), upper=np.full(3, 10.0)) is None
    with pytest.raises(NegativeTensionError, match="no static tensions"):
        static_tensions(J, G, lower=np.zeros(3), upper=np.full(3, 10.0))
    T = static_tensions(J, G, lower=np.zeros(3), upper=np.full(3, 10.0), check_sign=False)
    np.testing.assert_allclose(J.T @ T, -G)  # the unbounded least-norm one, for a caller that checks itself


def test_static_capacity_lp_matches_the_closed_form_for_six_cables(robot):
    """For n = k the LP has one feasible T per payload, so it gives the closed form's capacity."""
    from cable_robot.statics import static_capacity_lp

    r, tau_s = robot.drives.array("pulley_radius"), robot.drives.array("stall_torque")
    caps = []
    for X in (robot.task.x0, robot.task.xf):
        G0 = G_of(robot, X, 0.0)
        caps.append(static_capacity_lp(robot.jacobian(X), G0, G_of(robot, X, 1.0) - G0, tau_s / r))
    assert min(caps) == pytest.approx(robot.static_capacity(), rel=1e-9)


def test_static_capacity_lp_matches_brute_force_on_the_point_mass(point_mass_robot):
    """n = k + 1: the tensions are T_p(m) + z n (n spanning the null space of J^T), so a payload
    is held iff an interval of z is non-empty; bisect on that, without any LP."""
    rob = point_mass_robot
    r, tau_s = rob.drives.array("pulley_radius"), rob.drives.array("stall_torque")
    cap_T = tau_s / r
    for X in (rob.task.x0, rob.task.xf):
        J = rob.jacobian(X)
        null = np.linalg.svd(J.T)[2][-1]

        def held(m):
            Tp = np.linalg.lstsq(J.T, -G_of(rob, X, m), rcond=None)[0]
            lo, hi = -np.inf, np.inf
            for i in range(rob.n):  # 0 <= Tp_i + z null_i <= cap_i
                a, b = (-Tp[i]) / null[i], (cap_T[i] - Tp[i]) / null[i]
                lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
            return lo <= hi

        a, b = 0.0, 100.0
        assert held(a) and not held(b)
        for _ in range(60):
            mid = 0.5 * (a + b)
            a, b = (mid, b) if held(mid) else (a, mid)
        assert rob.static_capacity([X]) == pytest.approx(a, abs=1e-6)


@pytest.mark.parametrize("which", ["point_mass_robot", "eight_cable_robot"])
def test_redundant_static_tensions_balance_gravity_within_their_bounds(which, request):
    rob = request.getfixturevalue(which)
    assert rob.redundancy == rob.n - rob.kinematics.nx > 0
    cap = rob.static_capacity()
    for X in (rob.task.x0, rob.task.xf):
        J = rob.jacobian(X)
        for m_p in (0.0, 0.5 * cap, cap, 2 * cap):  # above the capacity too: a rest end has its tensions
            T = rob.static_tensions(X, m_p)
            assert np.max(np.abs(J.T @ T + G_of(rob, X, m_p))) < 1e-8
            assert np.all(T > 0)


def test_a_tension_floor_above_the_least_effort_tensions_binds(point_mass_robot):
    """T_min = 33 N is above the least-effort tension of a cable at X0 (9 kg): it sits on it."""
    import dataclasses

    rob = point_mass_robot
    X = rob.task.x0
    free = rob.static_tensions(X, 9.0)
    bound = dataclasses.replace(rob, config=dataclasses.replace(
        rob.config, drives=rob.drives.with_tension_bounds(min_tension=33.0)), _models={})
    T = bound.static_tensions(X, 9.0)
    assert np.min(free) < 33.0 and np.min(T) == pytest.approx(33.0, abs=1e-9)
    assert np.max(np.abs(rob.jacobian(X).T @ T + G_of(rob, X, 9.0))) < 1e-8
    assert np.sum(T**2) > np.sum(free**2)  # the floor costs effort
