"""The robot: URDF + drives + task, with its symbolic dynamics and kinematics.

A :class:`Robot` holds what :func:`cable_robot.codegen.loader.load_robot` assembles: the
validated URDF structure (:mod:`cable_robot.urdf_model`), the drive and task file
(:mod:`cable_robot.config`), D, C, G and the anchor kinematics from Pinocchio through
CasADi, the cable kinematics (:mod:`cable_robot.kinematics`), and, on demand, the drive
models (:mod:`cable_robot.drives`). This module is the model layer: it never imports
the code generation that builds the Pinocchio Function.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from .config import RobotConfig
from .drives import DriveModel, build_drive_model, build_parametric_drive_model
from .errors import NegativeTensionError, ParameterError, PoseError, SingularPoseError
from .kinematics import CableKinematics, bind_geometry, geometry_vector
from .names import drive_kind
from .statics import check_pose, slack_cables, static_capacity_lp, static_tensions
from .urdf_model import UrdfStructure


@dataclasses.dataclass(frozen=True)
class RigidBodyDynamics:
    """Named CasADi Functions of the platform dynamics (paper Eq. 1).

    Attributes:
        D: ``D(X, m_p) -> D[k x k]`` inertia matrix [kg, kg m, kg m^2] (k platform coordinates).
        C: ``C(X, Xd, m_p) -> C[k]`` Coriolis and centrifugal terms C(X, Xd) Xd [N, N m].
        G: ``G(X, m_p) -> G[k]`` generalized gravity [N, N m] (D Xdd + C + G = forces).
    """

    D: ca.Function
    C: ca.Function
    G: ca.Function


def rigid_body_dynamics(pin_fun: ca.Function) -> RigidBodyDynamics:
    """D, C and G as named Functions of the bridge's ``pinocchio_dynamics`` Function."""
    nx = pin_fun.size1_in(0)
    X, Xd, m_p = ca.SX.sym("X", nx), ca.SX.sym("Xd", nx), ca.SX.sym("m_p")
    out = pin_fun(q=X, v=Xd, m_p=m_p)
    return RigidBodyDynamics(
        D=ca.Function("D", [X, m_p], [out["D"]], ["X", "m_p"], ["D"]),
        C=ca.Function("C", [X, Xd, m_p], [out["nle"] - out["G"]], ["X", "Xd", "m_p"], ["C"]),
        G=ca.Function("G", [X, m_p], [out["G"]], ["X", "m_p"], ["G"]),
    )


@dataclasses.dataclass(frozen=True)
class ParametricModel:
    """The robot's model with its numbers as inputs, shared by every robot of its topology.

    Attributes:
        pin_function: The bridge Function with ``inertia`` and ``payload_offset`` inputs.
        kinematics: :func:`cable_robot.kinematics.build_parametric_kinematics` of it.
        inertia: This robot's platform body: m [kg], c [m] (3), Ixx, Ixy, Iyy, Ixz, Iyz,
            Izz [kg m^2] about c, in the body's joint frame.
        payload_offset: The payload frame's position in that frame [m].
    """

    pin_function: ca.Function
    kinematics: CableKinematics
    inertia: np.ndarray
    payload_offset: np.ndarray


@dataclasses.dataclass(frozen=True)
class Robot:
    """A loaded cable robot.

    Constructing one checks that the task's x0 and xf lie in the static workspace at the
    task's payload (:func:`check_task_poses`), so a bad task fails at load time.

    Attributes:
        config: Drives, task and frame names.
        structure: What the URDF defines (anchors, chain joints, platform mass).
        pin_function: The ``pinocchio_dynamics`` CasADi Function.
        dynamics: D, C, G as named Functions.
        kinematics: Cable kinematics as named Functions.
        parametric: The same model with the robot's numbers as inputs (None: only the
            specialised one); :meth:`theta` gives this robot's numbers.
    """

    config: RobotConfig
    structure: UrdfStructure
    pin_function: ca.Function
    dynamics: RigidBodyDynamics
    kinematics: CableKinematics
    parametric: ParametricModel | None = dataclasses.field(default=None, compare=False, repr=False)
    _models: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_task_poses(self)

    @property
    def n(self) -> int:
        """Number of cables."""
        return self.structure.n_cables

    @property
    def name(self) -> str:
        """Robot name from the URDF."""
        return self.structure.name

    @property
    def drives(self):
        """The :class:`~cable_robot.config.DriveParameters`."""
        return self.config.drives

    @property
    def task(self):
        """The nominal :class:`~cable_robot.config.Task`."""
        return self.config.task

    def with_duration(self, tf: float) -> "Robot":
        """The same robot with the task's duration replaced by ``tf`` [s].

        The drive models do not depend on the duration (it is a runtime input of every
        solver), so the new robot shares this one's built models: nothing is rebuilt or
        compiled.

        Raises:
            ParameterError: ``tf`` is not a positive, finite duration.
        """
        return self.with_task(tf=tf)

    def with_task(self, **changes) -> "Robot":
        """The same robot with fields of the task replaced (``x0``, ``xf``, ``tf``, ``payload``).

        The drive models depend on none of them (the poses, duration and payload are
        runtime inputs of every solver), so the new robot shares this one's built models:
        nothing is rebuilt or compiled. The new task's end poses are checked as a robot's
        are (:func:`check_task_poses`).

        Args:
            **changes: The task fields to replace.

        Raises:
            ParameterError: A field is not a task field, or a value is invalid.
            PoseError: An end pose is outside the static workspace at the task's payload.
        """
        unknown = sorted(set(changes) - {"x0", "xf", "tf", "payload"})
        if unknown:
            raise ParameterError(f"with_task changes x0, xf, tf or payload, not {', '.join(unknown)}",
                                 value=unknown, name="changes")
        task = dataclasses.replace(self.config.task, **changes)  # Task validates its fields (ParameterError)
        if task == self.config.task:
            return self
        return dataclasses.replace(self, config=dataclasses.replace(self.config, task=task), _models=self._models)

    def with_geometry(self, base_anchors=None, platform_anchors=None, *, name: str | None = None) -> "Robot":
        """The same robot with other anchor positions (a design candidate, :mod:`cable_robot.design`).

        The cable kinematics are the robot's parametric ones with the new anchors bound,
        and the parametric drive models (whose generated code takes the geometry as a
        runtime input) are shared: nothing is compiled. The new robot's task poses are
        checked as a loaded robot's are (:func:`check_task_poses`).

        Args:
            base_anchors: (n, 3) base anchors a_i in B [m] (None: unchanged).
            platform_anchors: (n, 3) platform anchors b_i in the platform frame [m] (None: unchanged).
            name: The new robot's name (None: unchanged).

        Raises:
            ParameterError: An anchor array of the wrong shape or with non-finite entries,
                or a robot without its parametric model.
            PoseError: A task pose is outside the new geometry's static workspace at the task's payload.
        """
        if self.parametric is None:
            raise ParameterError("this robot has no parametric model; load it with cable_robot.load_robot",
                                 value=None, name="parametric")
        s = self.structure
        arrays = {}
        for field, value in (("base_anchor_positions", base_anchors), ("platform_anchor_positions", platform_anchors)):
            value = getattr(s, field) if value is None else np.asarray(value, dtype=float)
            if value.shape != (self.n, 3) or not np.all(np.isfinite(value)):
                raise ParameterError(f"{field.replace('_positions', 's')} must be {self.n} x 3 finite numbers [m], "
                                     f"got an array of shape {value.shape}", value=value, name=field)
            arrays[field] = value.copy()
        structure = dataclasses.replace(s, **arrays, **({} if name is None else {"name": name}))
        geometry = geometry_vector(arrays["base_anchor_positions"], arrays["platform_anchor_positions"],
                                   self.drives.array("pulley_radius"))
        shared = {k: v for k, v in self._models.items() if k[0] == "parametric"}
        return dataclasses.replace(self, structure=structure,
                                   kinematics=bind_geometry(self.parametric.kinematics, geometry), _models=shared)

    def drive_model(self, kind: str, *, gravity: bool = True, include_jdot: bool = True) -> DriveModel:
        """The rigid (2k states) or flexible (2k + 2n states) model, built once and cached.

        Args:
            kind: ``"rigid"`` or ``"flexible"``.
            gravity: Include gravity.
            include_jdot: Include the Jd Xd term (docs/model.md section 2; the paper drops it).

        Raises:
            ParameterError: ``kind`` is neither.
        """
        kind = drive_kind(kind).value
        key = (kind, gravity, include_jdot)
        if key not in self._models:
            self._models[key] = build_drive_model(kind, self.pin_function, self.kinematics, self.drives,
                                                  gravity=gravity, include_jdot=include_jdot)
        return self._models[key]

    # ---- numeric helpers -------------------------------------------------------------
    def parametric_drive_model(self, kind: str, *, gravity: bool = True, include_jdot: bool = True) -> DriveModel:
        """The drive model with ``theta`` (:meth:`theta`) as its last input, built once per robot.

        Raises:
            ParameterError: The robot was built without its parametric model.
        """
        if self.parametric is None:
            raise ParameterError("this robot has no parametric model; load it with cable_robot.load_robot",
                                 value=None, name="parametric")
        key = ("parametric", drive_kind(kind).value, gravity, include_jdot)
        if key not in self._models:
            self._models[key] = build_parametric_drive_model(kind, self.parametric.pin_function,
                                                             self.parametric.kinematics, self.n, gravity=gravity,
                                                             include_jdot=include_jdot)
        return self._models[key]

    def theta(self) -> np.ndarray:
        """This robot's numbers, the ``theta`` input of :meth:`parametric_drive_model`
        (:func:`cable_robot.drives.theta_sizes` gives the blocks)."""
        if self.parametric is None:
            raise ParameterError("this robot has no parametric model; load it with cable_robot.load_robot",
                                 value=None, name="parametric")
        s, d = self.structure, self.drives
        geometry = geometry_vector(s.base_anchor_positions, s.platform_anchor_positions, d.array("pulley_radius"))
        return np.concatenate([geometry, d.array("pulley_inertia"), d.array("motor_inertia"),
                               d.array("stall_torque"), d.array("no_load_speed"), self.parametric.inertia,
                               self.parametric.payload_offset])

    def _pose(self, X) -> np.ndarray:
        return check_pose(X, self.kinematics.nx)

    def cable_lengths(self, X) -> np.ndarray:
        """Cable lengths q(X) [m]."""
        return np.asarray(self.kinematics.lengths(self._pose(X))).ravel()

    def jacobian(self, X) -> np.ndarray:
        """Cable Jacobian J(X) = dq/dX (n x k)."""
        return np.asarray(self.kinematics.jacobian(self._pose(X)))

    def static_tensions(self, X, payload: float, *, check_sign: bool = True) -> np.ndarray:
        """Static tensions T_s solving J^T T_s = -G(X; m_p) [N] (docs/model.md section 5).

        For n > k cables the solution is not unique. This is the distribution of least
        holding effort |r T_s|^2 with T_min <= T_s <= T_max
        (:func:`cable_robot.statics.distribution`): the one both methods start and end on,
        for both capacity definitions. For n = k, T_s is unique.

        Raises:
            SingularPoseError: J(X) is singular.
            NegativeTensionError: A tension is negative, or for n > k no distribution
                within the bounds exists (if ``check_sign``).
        """
        X = self._pose(X)
        payload = _check_payload(payload)
        G = np.asarray(self.dynamics.G(X, payload)).ravel()
        return static_tensions(self.jacobian(X), G, X=X, check_sign=check_sign, **self.distribution_terms())

    def distribution_terms(self) -> dict:
        """The weights and bounds of the n > k tension distribution (:meth:`static_tensions`):
        ``{"weights": r, "lower": T_min, "upper": T_max}``."""
        d = self.drives
        return {"weights": d.array("pulley_radius"), "lower": d.array("min_tension"),
                "upper": d.array("max_tension")}

    @property
    def redundancy(self) -> int:
        """n - k: the cables beyond the platform's degrees of freedom (0: fully determined statics)."""
        return self.n - self.kinematics.nx

    def holding_torques(self, X, payload: float) -> np.ndarray:
        """Motor torques that hold the platform at rest, tau = r T_s [N m] (the ``hold`` distribution)."""
        return self.drives.array("pulley_radius") * self.static_tensions(X, payload)

    def static_capacity(self, poses=None) -> float:
        """The largest payload the motors can hold at rest at every pose [kg].

        G is affine in m_p, so for n = k cables T_s(X; m_p) = T_0 + m_p T_1 (docs/model.md
        section 5) and the capacity is the largest m_p with 0 <= r T_s <= tau_s (the stall
        torque, the motor line at zero speed, section 3) at each pose. For n > k it is the
        largest m_p for which some tensions with 0 <= r T <= tau_s balance gravity, a
        linear programme per pose (:func:`cable_robot.statics.static_capacity_lp`). This
        bounds every `hold` DLCC.

        Args:
            poses: Poses to hold; default the task's X0 and Xf.

        Returns:
            The capacity [kg]; ``inf`` if no bound binds, 0 if even the empty platform
            cannot be held.
        """
        poses = (self.task.x0, self.task.xf) if poses is None else poses
        r = self.drives.array("pulley_radius")
        tau_s = self.drives.array("stall_torque")
        cap = np.inf
        if self.redundancy > 0:  # tensions not unique: the largest payload some distribution holds (an LP)
            for X in poses:
                X = self._pose(X)
                G0 = np.asarray(self.dynamics.G(X, 0.0)).ravel()
                G1 = np.asarray(self.dynamics.G(X, 1.0)).ravel() - G0
                cap = min(cap, static_capacity_lp(self.jacobian(X), G0, G1, tau_s / r))
            return cap
        for X in poses:
            t0 = r * self.static_tensions(X, 0.0, check_sign=False)
            t1 = r * self.static_tensions(X, 1.0, check_sign=False) - t0
            if np.any(t0 > tau_s) or np.any(t0 < 0):
                return 0.0
            with np.errstate(divide="ignore"):
                up = np.where(t1 > 0, (tau_s - t0) / t1, np.inf)  # torque reaches stall
                down = np.where(t1 < 0, -t0 / t1, np.inf)  # a cable goes slack
            cap = min(cap, float(np.min(up)), float(np.min(down)))
        return cap

    def flexible_parameters(self, payload: float, stiffness, X0=None) -> dict[str, np.ndarray]:
        """Runtime parameters of the flexible model for a task starting at X0.

        beta'(0) = 0 with the springs in static equilibrium fixes
        beta_0 = -r T_s(X0) / K and q_0 = q(X0) (docs/model.md section 5).

        Returns:
            ``{"m_p", "K", "beta0", "q0"}`` as arrays.
        """
        X0 = self._pose(self.task.x0 if X0 is None else X0)
        K = _check_stiffness(stiffness, self.n)
        r = self.drives.array("pulley_radius")
        Ts = self.static_tensions(X0, payload)
        return {"m_p": np.array(float(payload)), "K": K, "beta0": -r * Ts / K,
                "q0": self.cable_lengths(X0)}

    def boundary_states(self, kind: str, payload: float, stiffness=None, X0=None, Xf=None):
        """States at both ends (docs/model.md section 5).

        Rigid: x = [X, 0]. Flexible: x = [X, 0, beta', 0] with beta'(0) = 0 and
        beta'(tf) = beta(Xf) + r T_s(Xf) / K (for n > k cables, T_s is the distribution of
        :meth:`static_tensions`).

        Returns:
            ``(x0, xf, params)``: the two state vectors and the runtime parameters
            (``m_p``, ``K``, ``beta0``, ``q0``; K, beta0 and q0 are unused by the rigid model).
        """
        X0 = self._pose(self.task.x0 if X0 is None else X0)
        Xf = self._pose(self.task.xf if Xf is None else Xf)
        z = np.zeros(self.kinematics.nx)
        K = self.drives.array("stiffness") if stiffness is None else stiffness
        params = self.flexible_parameters(payload, K, X0)
        kind = drive_kind(kind).value
        if kind == "rigid":
            self.static_tensions(Xf, payload)  # validates the end pose
            return np.r_[X0, z], np.r_[Xf, z], params
        r = self.drives.array("pulley_radius")
        beta_f = np.asarray(self.kinematics.drum_angles(Xf, params["beta0"], params["q0"])).ravel()
        bm_f = beta_f + r * self.static_tensions(Xf, payload) / params["K"]
        zn = np.zeros(self.n)
        return np.r_[X0, z, zn, zn], np.r_[Xf, z, bm_f, zn], params


#: Names and units of the pose coordinates X = [x, y, z, psi, theta, phi].
_COORDINATES = (("x", "m"), ("y", "m"), ("z", "m"), ("psi", "rad"), ("theta", "rad"), ("phi", "rad"))


def check_task_poses(robot: Robot) -> None:
    """Check that the task's end poses lie in the static workspace at its nominal payload.

    For X0 and Xf: within the URDF's joint limits, a regular cable Jacobian J(X) and
    every static tension T_s(X; m_p) strictly positive at the task's payload m_p
    (:func:`cable_robot.statics.slack_cables`), so that the robot can hold both ends at
    rest. Other payloads are checked only when they are used (:meth:`Robot.static_tensions`).
    Called when a :class:`Robot` is constructed.

    Raises:
        PoseError: A pose has the wrong size or lies outside the joint limits.
        SingularPoseError: J is singular at a pose.
        NegativeTensionError: A static tension at a pose is negative or zero (slack).
    """
    task, src = robot.config.task, robot.config.source or "task"
    for key in ("x0", "xf"):
        X = getattr(task, key)
        where = f"{src} [task]: {key} = {list(X)}"
        try:
            X = check_pose(X, robot.kinematics.nx)
        except PoseError as exc:
            raise PoseError(f"{where}: {exc}", value=list(X), name=key) from exc
        names = robot.structure.joint_names
        for i, (lo, hi) in enumerate(robot.structure.joint_limits):
            if not lo <= X[i] <= hi:
                coord, unit = _COORDINATES[i] if len(names) == len(_COORDINATES) else (names[i], "")
                raise PoseError(
                    f"{where} is outside the workspace: {coord} = {X[i]:g} {unit} is beyond the limits "
                    f"[{lo:g}, {hi:g}] of joint '{names[i]}' in {robot.structure.path}. Fix: choose {key} within "
                    f"the limits, or widen that joint's <limit>", value=list(X), name=key)
        G = np.asarray(robot.dynamics.G(X, task.payload)).ravel()
        try:
            T = static_tensions(robot.jacobian(X), G, X=X, check_sign=False, **robot.distribution_terms())
        except SingularPoseError as exc:
            cond = f"{exc.value:.3g}" if isinstance(exc.value, float) else str(exc.value)
            raise SingularPoseError(
                f"{where} is outside the workspace: the cable Jacobian J({key}) is singular (condition number "
                f"{cond}). Fix: move {key} away from the singularity, e.g. with the platform below the anchor "
                "plane (z > 0, z points down)", value=list(X), name=key) from exc
        slack = slack_cables(T, G)
        if slack:
            raise NegativeTensionError(
                f"{where} is outside the static workspace: at the task's payload {task.payload:g} kg the static "
                f"tensions of cables {slack} [N] are not > 0 (all T_s = {np.round(T, 3).tolist()}), so the cables, "
                f"which only pull, cannot hold the platform there. Fix: move {key} towards the middle of the "
                "anchors or change the payload in [task]", value=list(X), name=key)


def _check_payload(payload: float) -> float:
    p = float(payload)
    if not np.isfinite(p) or p < 0:
        raise ParameterError(f"payload must be a mass >= 0 kg, got {payload!r}", value=payload, name="payload")
    return p


def _check_stiffness(stiffness, n: int) -> np.ndarray:
    K = np.atleast_1d(np.asarray(stiffness, dtype=float))
    if K.size == 1:
        K = np.full(n, float(K[0]))
    if K.shape != (n,) or not np.all(np.isfinite(K)) or np.any(K <= 0):
        raise ParameterError(f"stiffness K must be > 0 [N m/rad], one value or {n}; got {np.ravel(stiffness).tolist()}",
                             value=np.ravel(stiffness).tolist(), name="stiffness")
    return K
