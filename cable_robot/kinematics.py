"""Cable kinematics as named CasADi Functions (docs/model.md section 2, paper Eqs. 1, 4).

- Cable length q_i(X) = |a_i - p_i(X)|, with a_i the base anchor and p_i(X) the
  platform anchor, both in the base frame B (from Pinocchio's frame kinematics).
- Jacobian J(X) = dq/dX (n x 6), and the velocity product Jd(X, Xd) Xd.
- Drum angles beta(X) = beta_0 - (q(X) - q_0) / r and speeds betad = -J Xd / r (Eq. 4).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np


@dataclasses.dataclass(frozen=True)
class CableKinematics:
    """Named CasADi Functions of the cable kinematics of one robot.

    Attributes:
        n: Number of cables.
        nx: Number of platform coordinates (6).
        anchors: ``anchors(X) -> (base[3 x n], platform[3 x n])`` anchor positions in B [m].
        lengths: ``cable_lengths(X) -> q[n]`` [m].
        jacobian: ``cable_jacobian(X) -> J[n x 6]`` [m/m, m/rad].
        jdot_xdot: ``cable_jdot_xdot(X, Xd) -> JdXd[n]`` [m/s^2].
        drum_angles: ``drum_angles(X, beta0, q0) -> beta[n]`` [rad], with
            beta = beta0 - (q(X) - q0) / r.
        drum_speeds: ``drum_speeds(X, Xd) -> betad[n]`` [rad/s] = -J Xd / r.
        platform_pose: ``platform_pose(X) -> (p[3], R[3 x 3])`` of the platform frame in B.
        payload_position: ``payload_position(X) -> p[3]`` [m].
    """

    n: int
    nx: int
    anchors: ca.Function
    lengths: ca.Function
    jacobian: ca.Function
    jdot_xdot: ca.Function
    drum_angles: ca.Function
    drum_speeds: ca.Function
    platform_pose: ca.Function
    payload_position: ca.Function


def build_kinematics(pin_fun: ca.Function, n: int, radius: np.ndarray) -> CableKinematics:
    """Build the cable kinematics from the Pinocchio bridge Function.

    Args:
        pin_fun: ``pinocchio_dynamics`` of :func:`cable_robot.codegen.dynamics.pinocchio_function`,
            built with frames ``[base_anchor_0..n-1, platform_anchor_0..n-1, payload, platform]``.
        n: Number of cables.
        radius: Pulley radii r [m], shape (n,).

    Returns:
        The :class:`CableKinematics`.
    """
    nx = pin_fun.size1_in(0)
    X = ca.SX.sym("X", nx)
    Xd = ca.SX.sym("Xd", nx)
    out = pin_fun(q=X, v=ca.DM.zeros(nx), m_p=0)
    P, R = out["frame_positions"], out["frame_rotations"]
    a, c = P[:, :n], P[:, n:2 * n]
    q = ca.vertcat(*[ca.norm_2(a[:, i] - c[:, i]) for i in range(n)])
    J = ca.jacobian(q, X)
    jdxd = ca.jtimes(ca.mtimes(J, Xd), X, Xd)
    beta0 = ca.SX.sym("beta0", n)
    q0 = ca.SX.sym("q0", n)
    r = ca.DM(np.asarray(radius, dtype=float))
    return CableKinematics(
        n=n,
        nx=nx,
        anchors=ca.Function("anchors", [X], [a, c], ["X"], ["base", "platform"]),
        lengths=ca.Function("cable_lengths", [X], [q], ["X"], ["q"]),
        jacobian=ca.Function("cable_jacobian", [X], [J], ["X"], ["J"]),
        jdot_xdot=ca.Function("cable_jdot_xdot", [X, Xd], [jdxd], ["X", "Xd"], ["JdXd"]),
        drum_angles=ca.Function("drum_angles", [X, beta0, q0], [beta0 - (q - q0) / r],
                                ["X", "beta0", "q0"], ["beta"]),
        drum_speeds=ca.Function("drum_speeds", [X, Xd], [-ca.mtimes(J, Xd) / r], ["X", "Xd"], ["betad"]),
        platform_pose=ca.Function("platform_pose", [X], [P[:, 2 * n + 1], R[:, 3 * (2 * n + 1):]],
                                  ["X"], ["p", "R"]),
        payload_position=ca.Function("payload_position", [X], [P[:, 2 * n]], ["X"], ["p"]),
    )
