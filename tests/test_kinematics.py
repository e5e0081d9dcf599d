"""Cable kinematics (docs/model.md sections 1-2, paper Eq. 4) against independent NumPy code.

- q_i(X) = |a_i - (p + R c_i)| with R = Rz(psi) Ry(theta) Rx(phi), computed here from the
  anchor positions the URDF loader reports, without Pinocchio or CasADi;
- J = dq/dX against central finite differences of q;
- Jd Xd against central finite differences of h -> J(X + h Xd) Xd;
- drum speeds betad = -J Xd / r.

Finite-difference tolerances. For a smooth f, the central difference
(f(h) - f(-h)) / (2h) differs from f'(0) by at most  h^2 / 6 * max|f'''|  (truncation)
plus  delta / h  (roundoff), delta being the absolute error of one evaluation of f.

* Along a direction v, d^k/dh^k q_i(X + h v) <= S_k |v|^k. Sampling the workspace of both
  bundled robots (cables >= 1.2 m long, platform anchors <= 0.35 m from the origin)
  with 7-point differences gave max |d^3 q / dh^3| ~ 0.9 m and max |d^4 q / dh^4| ~ 1.3 m
  for unit v; we take S_3 = S_4 = 5 m, a margin of ~4.
* One evaluation of q (lengths ~1-3 m) is a short chain of rotations and a norm: we allow
  delta_q = 16 eps q_max with q_max = 3 m. J Xd from CasADi AD has a relative error of the
  same order: delta_g = 16 eps |J|_max |Xd|_1 with |J| entries <= 1.5.

J column j:  h = 1e-5:   tol = S_3 h^2 / 6 + delta_q / h ~ 8e-11 + 1.1e-9.
Jd Xd:       h = 1e-5:   tol = S_4 |Xd|^4 h^2 / 6 + delta_g / h (|Xd| <= sqrt(6):
             <= 3e-9 + 3e-9), since d/dh q(X + h Xd) = J(X + h Xd) Xd, so the third
             derivative of h -> J(X + h Xd) Xd is the fourth derivative of q along Xd.
A wrong sign, a missing rotation term or a dropped Jd Xd term gives errors of order
0.01-1, far above these bounds.
"""

from __future__ import annotations

import numpy as np
import pytest

EPS = np.finfo(float).eps
S3 = S4 = 5.0            # bounds on 3rd / 4th directional derivatives of q [m]
Q_MAX = 3.0              # longest cable considered [m]
J_MAX = 1.5              # bound on |J_ij| [m/m, m/rad]
H = 1e-5


def Rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def numpy_lengths(structure, X):
    """Independent cable lengths (docs/model.md section 2)."""
    X = np.asarray(X, float)
    p, (psi, theta, phi) = X[:3], X[3:]
    R = Rz(psi) @ Ry(theta) @ Rx(phi)
    a = structure.base_anchor_positions
    c = structure.platform_anchor_positions
    return np.linalg.norm(a - (p + c @ R.T), axis=1)


def states(seed, n=20):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        X = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(1.2, 2.0), rng.uniform(-0.5, 0.5, 3)]
        yield X, rng.uniform(-1.0, 1.0, 6)


def lengths(rob, X):
    return np.asarray(rob.kinematics.lengths(X)).ravel()


def jac(rob, X):
    return np.asarray(rob.kinematics.jacobian(X))


ROBOTS = ["robot", "wide_robot"]


@pytest.mark.parametrize("which", ROBOTS)
def test_cable_lengths_match_numpy(which, request):
    rob = request.getfixturevalue(which)
    for X, _ in states(10):
        q = lengths(rob, X)
        assert q.shape == (rob.n,)
        np.testing.assert_allclose(q, numpy_lengths(rob.structure, X), rtol=0, atol=1e-12)
        np.testing.assert_allclose(rob.cable_lengths(X), q, rtol=0, atol=0)
        assert q.max() < Q_MAX  # the roundoff bound below assumes it


@pytest.mark.parametrize("which", ROBOTS)
def test_anchor_positions_match_numpy(which, request):
    """The anchors Function gives a_i (fixed) and p + R c_i in the base frame."""
    rob = request.getfixturevalue(which)
    for X, _ in states(11, 5):
        a, c = (np.asarray(v) for v in rob.kinematics.anchors(X))
        R = Rz(X[3]) @ Ry(X[4]) @ Rx(X[5])
        np.testing.assert_allclose(a.T, rob.structure.base_anchor_positions, atol=1e-12)
        np.testing.assert_allclose(c.T, X[:3] + rob.structure.platform_anchor_positions @ R.T,
                                   atol=1e-12)
        p, Rp = (np.asarray(v) for v in rob.kinematics.platform_pose(X))
        np.testing.assert_allclose(p.ravel(), X[:3], atol=1e-12)
        np.testing.assert_allclose(Rp, R, atol=1e-12)


@pytest.mark.parametrize("which", ROBOTS)
def test_jacobian_matches_central_differences(which, request):
    rob = request.getfixturevalue(which)
    tol = S3 * H**2 / 6 + 16 * EPS * Q_MAX / H
    for X, _ in states(12):
        J = jac(rob, X)
        assert J.shape == (rob.n, 6)
        assert np.max(np.abs(J)) < J_MAX
        fd = np.empty_like(J)
        for j in range(6):
            e = np.zeros(6)
            e[j] = H
            fd[:, j] = (numpy_lengths(rob.structure, X + e) - numpy_lengths(rob.structure, X - e)) / (2 * H)
        err = np.max(np.abs(J - fd))
        assert err < tol, (X.tolist(), err, tol)
        np.testing.assert_allclose(rob.jacobian(X), J, rtol=0, atol=0)


@pytest.mark.parametrize("which", ROBOTS)
def test_jdot_xdot_matches_central_differences(which, request):
    rob = request.getfixturevalue(which)
    for X, Xd in states(13):
        vn = np.linalg.norm(Xd)
        tol = S4 * vn**4 * H**2 / 6 + 16 * EPS * J_MAX * np.abs(Xd).sum() / H
        g = lambda h: jac(rob, X + h * Xd) @ Xd  # noqa: E731
        fd = (g(H) - g(-H)) / (2 * H)
        jdxd = np.asarray(rob.kinematics.jdot_xdot(X, Xd)).ravel()
        assert jdxd.shape == (rob.n,)
        err = np.max(np.abs(jdxd - fd))
        assert err < tol, (X.tolist(), Xd.tolist(), err, tol)
        assert np.max(np.abs(jdxd)) > 1e-3  # a non-trivial comparison
        # quadratic in Xd
        np.testing.assert_allclose(np.asarray(rob.kinematics.jdot_xdot(X, -2 * Xd)).ravel(), 4 * jdxd,
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("which", ROBOTS)
def test_drum_speeds_and_angles(which, request):
    """betad = -J Xd / r and beta = beta0 - (q - q0) / r (paper Eq. 4): winding in shortens."""
    rob = request.getfixturevalue(which)
    r = rob.drives.array("pulley_radius")
    for X, Xd in states(14, 8):
        J = jac(rob, X)
        betad = np.asarray(rob.kinematics.drum_speeds(X, Xd)).ravel()
        np.testing.assert_allclose(betad, -(J @ Xd) / r, rtol=0, atol=1e-12)
        beta0 = np.linspace(-0.3, 0.4, rob.n)
        q0 = numpy_lengths(rob.structure, rob.task.x0)
        beta = np.asarray(rob.kinematics.drum_angles(X, beta0, q0)).ravel()
        np.testing.assert_allclose(beta, beta0 - (numpy_lengths(rob.structure, X) - q0) / r, atol=1e-11)


def test_descent_pays_out_cable(robot):
    """z points down (docs/model.md section 1): the paper's task, a 0.3 m descent, lengthens
    every cable, so every drum turns negative (cables paying out, Table 1)."""
    x0, xf = np.array(robot.task.x0), np.array(robot.task.xf)
    assert xf[2] - x0[2] == pytest.approx(0.3)
    assert np.all(numpy_lengths(robot.structure, xf) > numpy_lengths(robot.structure, x0))
    beta_f = np.asarray(robot.kinematics.drum_angles(xf, np.zeros(6), lengths(robot, x0))).ravel()
    assert np.all(beta_f < 0)
    betad = np.asarray(robot.kinematics.drum_speeds(x0, np.array([0, 0, 1.0, 0, 0, 0]))).ravel()
    assert np.all(betad < 0)
