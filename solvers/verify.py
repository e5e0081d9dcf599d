"""Verification of an optimal path (paper, VERIFICATION section and Fig. 9; docs/model.md section 2).

Two checks independent of the symbolic (CasADi) pipeline:

1. **Inverse dynamics.** Along the path, the platform wrench D Xdd + C + G is computed by
   numeric Pinocchio (``pin.rnea`` with the payload added numerically), the tensions by
   solving J^T T = -(D Xdd + C + G) with the reference Jacobian (for n > k cables, whose
   tensions the motion does not fix: the path's own tensions corrected by the least-norm
   change that balances the wrench, so the difference measures how far the optimal
   torques are from satisfying the dynamics), and the motor torques by
   the drive equations: rigid tau = r T + (j + j') betadd; flexible
   tau = j' beta'dd + r T + j betadd, with betadd = -(J Xdd + Jd Xd) / r. Accelerations
   come from differentiating the path's velocities numerically (second order), so the
   difference to the optimal-control torques shrinks with the mesh.
2. **Open-loop replay.** The optimal torques, on the one interpolant both methods and
   Eq. 18 use (quadratic through the node and midpoint torques, :mod:`.replay`), are
   integrated through the full state equation (``solve_ivp``); the terminal pose error is
   reported.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from ..reference import NumericReference
from .result import TrajectoryResult
from .replay import compiled_step, replay as replay_torques


@dataclasses.dataclass(frozen=True)
class Verification:
    """Outcome of :func:`verify`.

    Attributes:
        t: Time grid [s].
        tau_oc: Optimal-control torques [N m], (n, N).
        tau_id: Inverse-dynamics torques [N m], (n, N).
        max_diff: max |tau_oc - tau_id| over interior nodes [N m].
        rms_diff: RMS of the difference over interior nodes [N m].
        terminal_pose_error: |X(tf) - Xf| of the open-loop replay [m, rad] (2-norm).
        replay_success: Whether the replay integrator finished.
    """

    t: np.ndarray
    tau_oc: np.ndarray
    tau_id: np.ndarray
    max_diff: float
    rms_diff: float
    terminal_pose_error: float
    replay_success: bool

    def summary(self) -> dict:
        """Scalars, JSON-serialisable."""
        return {"max_torque_diff_Nm": self.max_diff, "rms_torque_diff_Nm": self.rms_diff,
                "terminal_pose_error": self.terminal_pose_error, "replay_success": self.replay_success}


def drive_torques(ref: NumericReference, payload: float, X, Xd, Xdd, motor_acc=None, tension=None) -> np.ndarray:
    """Motor torques [N m], shape (n, N), that move the platform along X, Xd, Xdd [m, rad and
    their rates] (shape (k, N) each), by numeric inverse dynamics (``pin.rnea``).

    Args:
        ref: The robot's numeric reference.
        payload: m_p [kg].
        X, Xd, Xdd: The platform's pose, velocity and acceleration at N instants.
        motor_acc: Flexible drives: the motors' angular accelerations [rad/s^2], shape (n, N);
            None: rigid drives (motor and pulley turn as one).
        tension: n > k cables: the path's tensions [N], shape (n, N), which the least-norm
            change that balances the wrench corrects (the motion alone does not fix them);
            None: zero.
    """
    ref._set_payload(payload)
    r, jp, jm = ref.r, ref.j_pulley, ref.j_motor
    tau = np.empty((ref.n, X.shape[1]))
    for k in range(X.shape[1]):
        wrench = pin.rnea(ref.model, ref.data, X[:, k], Xd[:, k], Xdd[:, k])  # D Xdd + C + G
        J = ref.jacobian(X[:, k])
        if J.shape[0] == J.shape[1]:
            T = np.linalg.solve(J.T, -wrench)
        else:
            T0 = np.zeros(J.shape[0]) if tension is None else tension[:, k]
            T = T0 + J @ np.linalg.solve(J.T @ J, -wrench - J.T @ T0)
        betadd = -(J @ Xdd[:, k] + ref.jdot_xdot(X[:, k], Xd[:, k])) / r
        if motor_acc is not None:
            tau[:, k] = jm * motor_acc[:, k] + r * T + jp * betadd
        else:
            tau[:, k] = r * T + (jp + jm) * betadd
    return tau


def inverse_dynamics_torques(robot, result: TrajectoryResult) -> np.ndarray:
    """Motor torques along ``result`` by numeric inverse dynamics [N m], shape (n, N)."""
    m = robot.kinematics.nx
    t = result.t
    X, Xd = result.x[:m], result.x[m:2 * m]
    Xdd = np.gradient(Xd, t, axis=1, edge_order=2)
    motor_acc = None
    if result.model == "flexible":
        n = robot.n
        motor_acc = np.gradient(result.x[2 * m + n:2 * m + 2 * n], t, axis=1, edge_order=2)
    return drive_torques(NumericReference(robot), result.payload, X, Xd, Xdd, motor_acc,
                         tension=None if robot.n == m else result.tension)


def replay(robot, result: TrajectoryResult):
    """Integrate the result's torques open loop from its start state (:func:`.replay.replay`);
    a :class:`~cable_robot.solvers.simulate.SimulationResult`."""
    K = robot.drives.array("stiffness") if result.stiffness is None else result.stiffness
    x0, _, p = robot.boundary_states(result.model, result.payload, K)
    step = compiled_step(robot.parametric_drive_model(result.model), robot.theta()) if robot.parametric else None
    return replay_torques(robot.drive_model(result.model), x0, p, result.t, result.tau, result.tau_mid, step=step)


def verify(robot, result: TrajectoryResult) -> Verification:
    """Inverse-dynamics torques vs optimal-control torques, and the open-loop replay."""
    tau_id = inverse_dynamics_torques(robot, result)
    d = (result.tau - tau_id)[:, 1:-1]  # one-sided differences at the ends are less accurate
    rep = replay(robot, result)
    m = robot.kinematics.nx
    err = float(np.linalg.norm(rep.x[:m, -1] - np.asarray(robot.task.xf))) if rep.success else float("inf")
    return Verification(t=result.t, tau_oc=result.tau, tau_id=tau_id, max_diff=float(np.max(np.abs(d))),
                        rms_diff=float(np.sqrt(np.mean(d**2))), terminal_pose_error=err,
                        replay_success=bool(rep.success))
