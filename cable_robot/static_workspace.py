"""The static workspace: which poses the robot can hold at rest, and with how much payload.

A pose X is in the static workspace when it lies within the URDF's joint limits, the
cable Jacobian J(X) is regular, and the empty platform is held there by cables that all
pull (T_s > 0) and motors within their stall torque (r T_s <= tau_s). Its static
capacity is the largest payload held there (:meth:`cable_robot.robot.Robot.static_capacity`,
docs/model.md section 5): 0 outside the workspace. Every `rest` or `hold` move must start
and end held, so the static capacity at the goal bounds the DLCC of any move to it
(docs/workspace.md).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .errors import SingularPoseError
from .statics import check_pose, slack_cables, static_tensions


@dataclasses.dataclass(frozen=True)
class PoseCapacity:
    """The static capacity at one pose.

    Attributes:
        pose: The pose X [m, rad].
        capacity_kg: The largest payload held at rest there [kg] (0 outside the static
            workspace; ``inf`` if no bound binds).
        reason: Why the pose is outside the static workspace (None inside).
    """

    pose: tuple[float, ...]
    capacity_kg: float
    reason: str | None = None

    @property
    def inside(self) -> bool:
        """The pose is in the static workspace (the empty platform is held there)."""
        return self.reason is None


def pose_capacity(robot, X) -> PoseCapacity:
    """The static capacity at ``X`` and, outside the static workspace, the reason.

    Args:
        robot: The :class:`~cable_robot.robot.Robot`.
        X: The pose [m, rad], one value per chain joint.

    Returns:
        The :class:`PoseCapacity`.

    Raises:
        PoseError: ``X`` is not a pose of this robot (wrong size, not finite numbers).
    """
    X = check_pose(X, robot.kinematics.nx)
    pose = tuple(float(v) for v in X)
    names = robot.structure.joint_names
    for i, (lo, hi) in enumerate(robot.structure.joint_limits):
        if not lo <= X[i] <= hi:
            return PoseCapacity(pose, 0.0, f"{names[i]} = {X[i]:g} is beyond the joint's limits [{lo:g}, {hi:g}]")
    G = np.asarray(robot.dynamics.G(X, 0.0)).ravel()
    try:
        T = static_tensions(robot.jacobian(X), G, X=X, check_sign=False, **robot.distribution_terms())
    except SingularPoseError as exc:
        cond = f"{exc.value:.3g}" if isinstance(exc.value, float) else "inf"
        return PoseCapacity(pose, 0.0, f"the cable Jacobian is singular (condition number {cond})")
    slack = slack_cables(T, G)
    if slack:
        cables = ", ".join(str(i + 1) for i in slack)
        return PoseCapacity(pose, 0.0, f"cable{'s' if len(slack) > 1 else ''} {cables} would have to push to hold "
                                       "the empty platform")
    r, tau_s = robot.drives.array("pulley_radius"), robot.drives.array("stall_torque")
    over = np.flatnonzero(r * T > tau_s)
    if over.size and robot.redundancy == 0:
        return PoseCapacity(pose, 0.0, f"motor{'s' if over.size > 1 else ''} {', '.join(str(i + 1) for i in over)} "
                                       "would exceed the stall torque holding the empty platform")
    cap = float(robot.static_capacity([X]))
    if cap <= 0.0:
        return PoseCapacity(pose, 0.0, "no tensions within the stall torques hold the empty platform")
    return PoseCapacity(pose, cap)


def capacity_map(robot, poses) -> list[PoseCapacity]:
    """:func:`pose_capacity` at each of ``poses`` (an iterable of poses, or an array with one pose per row)."""
    return [pose_capacity(robot, X) for X in poses]
