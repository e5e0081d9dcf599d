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


def _cable_functions(X, Xd, a, c, r, extra: list, extra_names: list[str], n: int, nx: int,
                     platform: tuple, payload) -> CableKinematics:
    """The Functions of :class:`CableKinematics` from anchor expressions ``a``, ``c`` (3 x n)
    in X, and radii ``r``; ``extra`` are further inputs every Function takes (parameters)."""
    q = ca.vertcat(*[ca.norm_2(a[:, i] - c[:, i]) for i in range(n)])
    J = ca.jacobian(q, X)
    jdxd = ca.jtimes(ca.mtimes(J, Xd), X, Xd)
    beta0 = ca.SX.sym("beta0", n)
    q0 = ca.SX.sym("q0", n)

    def fn(name, ins, in_names, outs, out_names):
        return ca.Function(name, [*ins, *extra], outs, [*in_names, *extra_names], out_names)

    return CableKinematics(
        n=n,
        nx=nx,
        anchors=fn("anchors", [X], ["X"], [a, c], ["base", "platform"]),
        lengths=fn("cable_lengths", [X], ["X"], [q], ["q"]),
        jacobian=fn("cable_jacobian", [X], ["X"], [J], ["J"]),
        jdot_xdot=fn("cable_jdot_xdot", [X, Xd], ["X", "Xd"], [jdxd], ["JdXd"]),
        drum_angles=fn("drum_angles", [X, beta0, q0], ["X", "beta0", "q0"], [beta0 - (q - q0) / r], ["beta"]),
        drum_speeds=fn("drum_speeds", [X, Xd], ["X", "Xd"], [-ca.mtimes(J, Xd) / r], ["betad"]),
        platform_pose=fn("platform_pose", [X], ["X"], list(platform), ["p", "R"]),
        payload_position=fn("payload_position", [X], ["X"], [payload], ["p"]),
    )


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
    r = ca.DM(np.asarray(radius, dtype=float))
    return _cable_functions(X, Xd, P[:, :n], P[:, n:2 * n], r, [], [], n, nx,
                            (P[:, 2 * n + 1], R[:, 3 * (2 * n + 1):]), P[:, 2 * n])


def build_parametric_kinematics(pin_fun: ca.Function, n: int) -> CableKinematics:
    """The cable kinematics with the anchors and radii as inputs: robots of one topology share it.

    Every Function takes one more input, ``geometry`` = [a (3n), b (3n), r (n)]: the base
    anchors a_i in B [m], the platform anchors b_i in the platform frame [m] (column-major,
    anchor by anchor), and the pulley radii [m]. The platform anchors are c_i = p(X) + R(X) b_i
    with (p, R) the platform frame's pose from Pinocchio, so the URDF's anchor frames are not
    used.

    Args:
        pin_fun: The bridge Function (the platform frame last among its frames).
        n: Number of cables.
    """
    nx = pin_fun.size1_in(0)
    X = ca.SX.sym("X", nx)
    Xd = ca.SX.sym("Xd", nx)
    geometry = ca.SX.sym("geometry", 7 * n)
    a = ca.reshape(geometry[:3 * n], 3, n)
    b = ca.reshape(geometry[3 * n:6 * n], 3, n)
    r = geometry[6 * n:]
    out = pin_fun(q=X, v=ca.DM.zeros(nx), m_p=0)
    P, R = out["frame_positions"], out["frame_rotations"]
    nf = P.shape[1]
    p, Rp = P[:, nf - 1], R[:, 3 * (nf - 1):]
    c = ca.repmat(p, 1, n) + ca.mtimes(Rp, b)
    return _cable_functions(X, Xd, a, c, r, [geometry], ["geometry"], n, nx, (p, Rp), P[:, nf - 2])


def geometry_vector(base_anchors: np.ndarray, platform_anchors: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """The ``geometry`` input of :func:`build_parametric_kinematics` [m].

    Args:
        base_anchors: (n, 3) in B [m].
        platform_anchors: (n, 3) in the platform frame [m].
        radius: (n,) pulley radii [m].
    """
    return np.concatenate([np.asarray(base_anchors, float).ravel(), np.asarray(platform_anchors, float).ravel(),
                           np.asarray(radius, float).ravel()])


def bind_geometry(parametric: CableKinematics, geometry) -> CableKinematics:
    """The kinematics of one geometry: :func:`build_parametric_kinematics`'s Functions with
    their ``geometry`` input bound to numbers (same names, inputs and outputs as
    :func:`build_kinematics`'s).

    Args:
        parametric: The parametric kinematics of the robot's topology.
        geometry: The ``geometry`` vector [m] (:func:`geometry_vector`), 7n numbers.
    """
    geometry = ca.DM(np.asarray(geometry, float).ravel())

    def bound(f: ca.Function) -> ca.Function:
        ins = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in() - 1)]
        return ca.Function(f.name(), ins, f.call([*ins, geometry]), f.name_in()[:-1], f.name_out())

    fields = {f.name: getattr(parametric, f.name) for f in dataclasses.fields(parametric)}
    return CableKinematics(**{k: bound(v) if isinstance(v, ca.Function) else v for k, v in fields.items()})
