"""Independent NumPy + numeric Pinocchio reference of the state equations.

This module re-implements docs/model.md section 2 (paper Eqs. 1-9) without CasADi, to
cross-check the symbolic model of :mod:`cable_robot.drives` and
:mod:`cable_robot.kinematics`. It shares only the inputs with the CasADi model (the
URDF, the frame names and the drive parameters); every formula is computed in a
different way:

- D, C, G from numeric Pinocchio (``pin.crba``, ``pin.nonLinearEffects``,
  ``pin.computeGeneralizedGravity``) on a model whose payload joint inertia is
  updated numerically for each payload value (the CasADi bridge adds a symbolic
  point mass instead);
- the cable Jacobian J = dq/dX analytically from Pinocchio frame Jacobians, not by
  algorithmic differentiation of q(X);
- Jd Xd from the classical accelerations of the platform anchors at zero joint
  acceleration, not by ``jtimes`` of J Xd;
- the linear systems by :func:`numpy.linalg.solve`.

Conventions (docs/model.md sections 1-2): base frame B with z down; generalized
coordinates X = the k chain joint values (nq = nv = k); cable i from the base anchor
a_i to the platform anchor p_i(X), both in B, length q_i = |a_i - p_i|, unit vector
u_i = (a_i - p_i) / q_i pointing from the platform to the base; the cables pull the
platform with the generalized force -J^T T.

Everything here is NumPy in, NumPy out; it is meant for tests and benchmarks, not
for speed.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import ParameterError, RobotDescriptionError

__all__ = ["NumericReference"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _vec(value, size: int, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size == 1 and size > 1:
        arr = np.full(size, float(arr[0]))
    if arr.shape != (size,):
        raise ParameterError(f"{what} must have {size} entries, got shape {np.shape(value)}", value=value, name=what)
    return arr


class NumericReference:
    """NumPy/Pinocchio reference of the rigid and flexible drive models.

    Built from a loaded :class:`cable_robot.Robot`; it reads the robot's URDF
    (``robot.config.urdf``) again with ``pin.buildModelFromUrdf``, the anchor frame
    names (``robot.structure.base_anchors`` / ``platform_anchors``), the base and
    payload frame names and the drive parameters (``robot.drives``).

    The payload is a point mass m_p [kg] at the payload frame (docs/model.md section 2):
    the inertia of the payload frame's parent joint is set to
    ``original + pin.Inertia(m_p, placement.translation, 0)``, recomputed only when
    m_p changes between calls.

    Args:
        robot: The loaded robot.
        gravity: Include gravity G(X) (False matches ``robot.drive_model(...,
            gravity=False)``).

    Attributes:
        n: Number of cables.
        nv: Number of platform coordinates k.
        r: Pulley radii r [m], shape (n,).
        j_pulley: Pulley inertias j [kg m^2], shape (n,).
        j_motor: Motor inertias j' [kg m^2], shape (n,).
        model: The numeric Pinocchio model (its payload inertia follows the last m_p).
        data: Its Pinocchio data.
    """

    def __init__(self, robot, *, gravity: bool = True) -> None:
        cfg, st = robot.config, robot.structure
        self.model = pin.buildModelFromUrdf(str(cfg.urdf))
        if not gravity:
            self.model.gravity = pin.Motion.Zero()
        self.data = self.model.createData()
        self.nv = self.model.nv
        if self.model.nq != self.nv:
            raise RobotDescriptionError(f"the numeric reference needs nq == nv (1-DOF joints only), got nq={self.model.nq}, "
                                        f"nv={self.nv}: replace continuous or spherical joints by 1-DOF ones", value=(self.model.nq, self.nv))
        self.n = len(st.base_anchors)
        self._base_id = self._frame(cfg.base_frame)
        self._base_anchor_ids = [self._frame(name) for name in st.base_anchors]
        self._platform_anchor_ids = [self._frame(name) for name in st.platform_anchors]
        pf = self.model.frames[self._frame(cfg.payload_frame)]
        self._payload_joint = pf.parentJoint
        self._payload_offset = np.array(pf.placement.translation, dtype=float)
        self._inertia0 = pin.Inertia(self.model.inertias[self._payload_joint])
        self._m_p: float | None = None
        self._set_payload(0.0)
        drives = robot.drives
        self.r = drives.array("pulley_radius")
        self.j_pulley = drives.array("pulley_inertia")
        self.j_motor = drives.array("motor_inertia")

    # ---- helpers ----------------------------------------------------------------------
    def _frame(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise RobotDescriptionError(f"frame {name!r} not found in {self.model.name}: check the frame names of the "
                                        "robot file", value=name, name="frame")
        return self.model.getFrameId(name)

    def _set_payload(self, m_p: float) -> None:
        m_p = float(m_p)
        if not np.isfinite(m_p) or m_p < 0:
            raise ParameterError(f"payload m_p must be a mass >= 0 kg, got {m_p!r}", value=m_p, name="m_p")
        if m_p != self._m_p:
            self.model.inertias[self._payload_joint] = self._inertia0 + pin.Inertia(
                m_p, self._payload_offset, np.zeros((3, 3)))
            self._m_p = m_p

    def _X(self, X) -> np.ndarray:
        return _vec(X, self.nv, "pose X")

    def _base_rotation(self) -> tuple[np.ndarray, np.ndarray]:
        """(R_wb, o_wb): orientation and origin of B in the world, after frame placements."""
        oMb = self.data.oMf[self._base_id]
        return np.array(oMb.rotation), np.array(oMb.translation)

    def _anchor_geometry(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Anchors in B from the current frame placements.

        Returns:
            (a, p, q, u): base anchors a [n x 3] and platform anchors p [n x 3] in B [m],
            lengths q [n] [m] and unit vectors u_i = (a_i - p_i) / q_i [n x 3].
        """
        R_wb, o_wb = self._base_rotation()
        a = np.array([R_wb.T @ (self.data.oMf[f].translation - o_wb) for f in self._base_anchor_ids])
        p = np.array([R_wb.T @ (self.data.oMf[f].translation - o_wb) for f in self._platform_anchor_ids])
        d = a - p
        q = np.linalg.norm(d, axis=1)
        return a, p, q, d / q[:, None]

    # ---- kinematics (docs/model.md section 2, paper Eqs. 1, 4) ------------------------------
    def anchors(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Base and platform anchor positions in B.

        Args:
            X: Pose [x, y, z, psi, theta, phi] (the chain joint values) [m, rad].

        Returns:
            (a, p): base anchors a_i and platform anchors p_i(X), each (n, 3) [m].
        """
        pin.framesForwardKinematics(self.model, self.data, self._X(X))
        a, p, _, _ = self._anchor_geometry()
        return a, p

    def lengths(self, X) -> np.ndarray:
        """Cable lengths q_i(X) = |a_i - p_i(X)| (docs/model.md section 2).

        Args:
            X: Pose [m, rad], shape (k,).

        Returns:
            q [m], shape (n,).
        """
        pin.framesForwardKinematics(self.model, self.data, self._X(X))
        return self._anchor_geometry()[2]

    def jacobian(self, X) -> np.ndarray:
        """Cable Jacobian J = dq/dX from Pinocchio frame Jacobians (docs/model.md section 2).

        With dp_i/dX = R_wb^T Jlin_i (Jlin_i the linear rows of the LOCAL_WORLD_ALIGNED
        frame Jacobian of platform anchor i, R_wb the base orientation in the world),
        J_i = -u_i^T dp_i/dX.

        Args:
            X: Pose [m, rad], shape (k,).

        Returns:
            J [m/m, m/rad], shape (n, k).
        """
        q = self._X(X)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return self._jacobian_from_data()

    def _jacobian_from_data(self) -> np.ndarray:
        R_wb, _ = self._base_rotation()
        _, _, _, u = self._anchor_geometry()
        J = np.empty((self.n, self.nv))
        for i, f in enumerate(self._platform_anchor_ids):
            dp = R_wb.T @ pin.getFrameJacobian(self.model, self.data, f, _LWA)[:3, :]
            J[i] = -u[i] @ dp
        return J

    def jdot_xdot(self, X, Xd) -> np.ndarray:
        """The velocity product Jd(X, Xd) Xd, so that qdd = J Xdd + Jd Xd.

        From qd_i = -u_i^T pd_i and ud_i = -(pd_i + u_i qd_i) / q_i:
        Jd Xd_i = -u_i^T pdd_i + (|pd_i|^2 - (u_i^T pd_i)^2) / q_i, where pd_i and pdd_i
        are the velocity and the classical acceleration of platform anchor i in B at
        zero joint acceleration.

        Args:
            X: Pose [m, rad], shape (k,).
            Xd: Pose rate [m/s, rad/s], shape (k,).

        Returns:
            Jd Xd [m/s^2], shape (n,).
        """
        q, v = self._X(X), _vec(Xd, self.nv, "velocity Xd")
        pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.nv))
        pin.updateFramePlacements(self.model, self.data)
        return self._jdot_xdot_from_data()

    def _jdot_xdot_from_data(self) -> np.ndarray:
        R_wb, _ = self._base_rotation()
        _, _, ql, u = self._anchor_geometry()
        out = np.empty(self.n)
        for i, f in enumerate(self._platform_anchor_ids):
            pd = R_wb.T @ pin.getFrameVelocity(self.model, self.data, f, _LWA).linear
            pdd = R_wb.T @ pin.getFrameClassicalAcceleration(self.model, self.data, f, _LWA).linear
            upd = u[i] @ pd
            out[i] = -u[i] @ pdd + (pd @ pd - upd * upd) / ql[i]
        return out

    def drum_angles(self, X, beta0, q0) -> np.ndarray:
        """Pulley angles beta(X) = beta0 - (q(X) - q0) / r (paper Eq. 4) [rad]."""
        return _vec(beta0, self.n, "beta0") - (self.lengths(X) - _vec(q0, self.n, "q0")) / self.r

    # ---- rigid-body dynamics (paper Eq. 1) ---------------------------------------------
    def mass_matrix(self, X, m_p: float) -> np.ndarray:
        """Joint-space inertia D(X; m_p) [kg, kg m, kg m^2], shape (k, k), symmetric."""
        self._set_payload(m_p)
        M = np.array(pin.crba(self.model, self.data, self._X(X)))
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear_effects(self, X, Xd, m_p: float) -> np.ndarray:
        """C(X, Xd) + G(X) [N, N m], shape (k,) (``pin.nonLinearEffects``)."""
        self._set_payload(m_p)
        return np.array(pin.nonLinearEffects(self.model, self.data, self._X(X), _vec(Xd, self.nv, "Xd")))

    def gravity(self, X, m_p: float) -> np.ndarray:
        """Generalized gravity G(X; m_p) [N, N m], shape (k,) (zero if built without gravity)."""
        self._set_payload(m_p)
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, self._X(X)))

    def static_tensions(self, X, m_p: float) -> np.ndarray:
        """Static tensions solving J^T T_s = -G (docs/model.md section 5), unchecked sign [N];
        for n > k the least |r T_s| (no bounds)."""
        J, G = self.jacobian(X), self.gravity(X, m_p)
        if J.shape[0] == J.shape[1]:
            return np.linalg.solve(J.T, -G)
        Jw = J / self.r[:, None] ** 2
        return Jw @ np.linalg.solve(J.T @ Jw, -G)

    def _terms(self, X, Xd, m_p: float, include_jdot: bool):
        """D, nle, J, Jd Xd and q at (X, Xd) for payload m_p."""
        self._set_payload(m_p)
        D = self.mass_matrix(X, m_p)
        nle = self.nonlinear_effects(X, Xd, m_p)
        J = self.jacobian(X)
        q = self.lengths(X)
        jdxd = self.jdot_xdot(X, Xd) if include_jdot else np.zeros(self.n)
        return D, nle, J, jdxd, q

    def _split(self, x, nx: int):
        x = _vec(x, nx, "state x")
        m = self.nv
        return x, x[:m], x[m:2 * m]

    # ---- drive models (docs/model.md section 2, paper Eqs. 2-9) -----------------------------
    def _rigid(self, x, tau, m_p, include_jdot):
        x, X, Xd = self._split(x, 2 * self.nv)
        tau = _vec(tau, self.n, "tau")
        D, nle, J, jdxd, _ = self._terms(X, Xd, m_p, include_jdot)
        jj = self.j_pulley + self.j_motor
        A = D + J.T @ np.diag(jj / self.r**2) @ J
        b = -J.T @ (tau / self.r) - nle - J.T @ (jj / self.r**2 * jdxd)
        Xdd = np.linalg.solve(A, b)
        betadd = -(J @ Xdd + jdxd) / self.r
        T = (tau - jj * betadd) / self.r
        return np.concatenate([Xd, Xdd]), T

    def rigid_ode(self, x, tau, m_p: float, include_jdot: bool = True) -> np.ndarray:
        """Rigid-drive state equation, 2k states x = [X, Xd] (docs/model.md section 2).

        (D + J^T r^-1 (j + j') r^-1 J) Xdd = -J^T r^-1 tau - C - G
        - J^T r^-1 (j + j') r^-1 Jd Xd, from paper Eq. 1 with the rigid drive
        (j + j') betadd = tau - r T and betadd = -(J Xdd + Jd Xd) / r (Eq. 4).

        Args:
            x: State [X, Xd] [m, rad, m/s, rad/s], shape (2k,).
            tau: Motor torques [N m], shape (n,); positive winds the cable in.
            m_p: Payload mass [kg].
            include_jdot: Include the Jd Xd term.

        Returns:
            xdot = [Xd, Xdd], shape (2k,).
        """
        return self._rigid(x, tau, m_p, include_jdot)[0]

    def tension_rigid(self, x, tau, m_p: float, include_jdot: bool = True) -> np.ndarray:
        """Cable tensions of the rigid drive, T = r^-1 (tau - (j + j') betadd) [N].

        Args:
            x: State [X, Xd], shape (2k,).
            tau: Motor torques [N m], shape (n,).
            m_p: Payload mass [kg].
            include_jdot: Include the Jd Xd term (in Xdd and betadd).

        Returns:
            T [N], shape (n,).
        """
        return self._rigid(x, tau, m_p, include_jdot)[1]

    def _flexible(self, x, tau, m_p, K, beta0, q0, include_jdot):
        m, n = self.nv, self.n
        x, X, Xd = self._split(x, 2 * m + 2 * n)
        bm, bmd = x[2 * m:2 * m + n], x[2 * m + n:]
        tau = _vec(tau, n, "tau")
        K = _vec(K, n, "stiffness K")
        beta0, q0 = _vec(beta0, n, "beta0"), _vec(q0, n, "q0")
        D, nle, J, jdxd, q = self._terms(X, Xd, m_p, include_jdot)
        r, jp, jm = self.r, self.j_pulley, self.j_motor
        beta = beta0 - (q - q0) / r
        A = D + J.T @ np.diag(jp / r**2) @ J
        b = J.T @ (K * (beta - bm) / r) - nle - J.T @ (jp / r**2 * jdxd)
        Xdd = np.linalg.solve(A, b)
        bmdd = (tau + K * (beta - bm)) / jm
        betadd = -(J @ Xdd + jdxd) / r
        T = (K * (bm - beta) - jp * betadd) / r
        return np.concatenate([Xd, Xdd, bmd, bmdd]), T

    def flexible_ode(self, x, tau, m_p: float, K, beta0, q0, include_jdot: bool = True) -> np.ndarray:
        """Flexible-drive state equation, 2k + 2n states x = [X, Xd, beta', beta'd].

        docs/model.md section 2, paper Eqs. 5-9 (Eq. 7 with the Jd Xd term by default):
        (D + J^T r^-1 j r^-1 J) Xdd = J^T r^-1 K (beta(X) - beta') - C - G
        - J^T r^-1 j r^-1 Jd Xd, and beta'dd = j'^-1 (tau + K (beta(X) - beta')), with
        beta(X) = beta0 - (q(X) - q0) / r (Eq. 4) and the spring of Eqs. 2-3.

        Args:
            x: State [X, Xd, beta', beta'd] [m, rad, m/s, rad/s, rad, rad/s], shape (2k + 2n,).
            tau: Motor torques [N m], shape (n,).
            m_p: Payload mass [kg].
            K: Torsional stiffness [N m/rad], scalar or shape (n,).
            beta0: Pulley angles at q = q0 [rad], shape (n,).
            q0: Reference cable lengths [m], shape (n,).
            include_jdot: Include the Jd Xd term (the paper's Eq. 7 drops it).

        Returns:
            xdot, shape (2k + 2n,).
        """
        return self._flexible(x, tau, m_p, K, beta0, q0, include_jdot)[0]

    def tension_flexible(self, x, tau, m_p: float, K, beta0, q0, include_jdot: bool = True) -> np.ndarray:
        """Cable tensions of the flexible drive, T = r^-1 (K (beta' - beta) - j betadd) [N].

        Args:
            x: State [X, Xd, beta', beta'd], shape (2k + 2n,).
            tau: Motor torques [N m], shape (n,).
            m_p: Payload mass [kg].
            K: Torsional stiffness [N m/rad].
            beta0: Pulley angles at q = q0 [rad].
            q0: Reference cable lengths [m].
            include_jdot: Include the Jd Xd term (in Xdd and betadd).

        Returns:
            T [N], shape (n,).
        """
        return self._flexible(x, tau, m_p, K, beta0, q0, include_jdot)[1]
