"""The drive mode of a flexible drive, and what the indirect method does when it is fast.

docs/model.md §4.2. The spring K between motor and pulley gives each flexible drive a mode
of natural frequency about omega = sqrt(K / j') [rad/s]. The minimum-effort optimum of an
undamped mode is not damped either: its costates obey the same oscillator, so the optimum
carries a small oscillation at omega over the whole move (measured at K = 200 N m/rad:
0.01 N m of torque at 500 rad/s, which the collocation resolved with 7,640 nodes). A
*stiff* drive, one whose mode swings many times in the move (omega tf > :data:`STIFF_PHASE`),
then gets three things:

- **drive-mode damping** in the running cost, 1/2 sum_i w_i (beta'd_i - betad_i)^2 with
  w_i = 4 zeta^2 j'_i K_i: the twist rate of the spring, weighted so that the mode of the
  optimality system is damped with ratio zeta (1: critically, the fast part of the optimum
  decays like exp(-omega t) from the ends instead of swinging through the move);
- a first mesh **graded** at both ends (:func:`graded_nodes`), whose first interval is a
  fraction of 1/omega, so that the boundary layers are resolved from the first Newton step;
- a work cap :attr:`DriveMode.work_scale` times ``TPBVPOptions.max_evaluations``;
- a final clip width of at least ``TPBVPOptions.stiff_epsilon`` instead of the exact clip,
  whose kinks at every switch between a saturated and a free arc start a layer of the
  mode each (the mesh control chased them between passes without converging at K = 1000).

The capacity is a feasibility limit, which the cost only selects a path within, so the
damping does not move it; the cost it adds to a path is reported
(``stats["drive_mode"]``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: A flexible drive is stiff when omega tf exceeds this [rad]: more than about 32 periods
#: of its mode in the move (the paper's K = 20 N m/rad at tf = 1 s: 158 rad, not stiff).
STIFF_PHASE = 200.0


@dataclasses.dataclass(frozen=True)
class DriveMode:
    """The drive mode of one solve, and how the solver treats it.

    Attributes:
        omega: Natural frequency of each drive's mode, sqrt(K / j') [rad/s] (zeros for
            the rigid model).
        stiff: Whether the fastest mode swings more than :data:`STIFF_PHASE` rad in the move.
        zeta: Damping ratio of the drive-mode damping term (0: none).
        weights: Its weights w_i = 4 zeta^2 j'_i K_i [N^2 m^2 s^2/rad^2], (n,).
        phase: omega tf of the fastest mode [rad].
    """

    omega: np.ndarray
    stiff: bool
    zeta: float
    weights: np.ndarray
    phase: float = 0.0

    @property
    def fastest(self) -> float:
        """Natural frequency of the fastest drive mode [rad/s] (0 for the rigid model)."""
        return float(np.max(self.omega, initial=0.0))

    @property
    def work_scale(self) -> float:
        """How much larger a stiff drive's work cap is [-]: omega tf / :data:`STIFF_PHASE`,
        between 1 and :data:`MAX_WORK_SCALE` (1 for a soft drive). Near the capacity a stiff
        drive's meshes resolve a drive-mode layer at every switch of the torque clip: at
        K = 1,000 N m/rad 11,000-15,000 nodes and 0.75-1.5M node evaluations per try, where
        the default cap of 1M stopped the search 1.2 % short (23.43 kg; 23.63 kg with 4M)."""
        return min(self.phase / STIFF_PHASE, MAX_WORK_SCALE) if self.stiff else 1.0

    def as_dict(self) -> dict:
        """The record of a result's ``stats["drive_mode"]`` (strict JSON)."""
        return {"omega_rad_s": self.fastest, "stiff": self.stiff,
                "damping_ratio": self.zeta, "work_scale": self.work_scale}


def drive_mode(kind: str, K, motor_inertia, tf: float, damping: float | None) -> DriveMode:
    """The drive mode of a solve.

    Args:
        kind: ``"rigid"`` or ``"flexible"``.
        K: Stiffness of each drive [N m/rad] (scalar or (n,)).
        motor_inertia: j' of each drive [kg m^2], (n,).
        tf: Duration of the move [s].
        damping: The damping ratio zeta (``TPBVPOptions.drive_damping``); None: 1 for a
            stiff drive, 0 otherwise.

    Returns:
        The :class:`DriveMode`; the rigid model's has no mode and no damping.
    """
    jm = np.asarray(motor_inertia, dtype=float).ravel()
    if kind != "flexible":
        return DriveMode(omega=np.zeros(jm.size), stiff=False, zeta=0.0, weights=np.zeros(jm.size))
    K = np.broadcast_to(np.asarray(K, dtype=float).ravel(), jm.shape)
    omega = np.sqrt(K / jm)
    phase = float(np.max(omega) * tf)
    stiff = phase > STIFF_PHASE
    zeta = (1.0 if stiff else 0.0) if damping is None else float(damping)
    return DriveMode(omega=omega, stiff=stiff, zeta=zeta, weights=4.0 * zeta**2 * jm * K, phase=phase)


#: Most a stiff drive's work cap grows over ``TPBVPOptions.max_evaluations`` (:attr:`DriveMode.work_scale`).
MAX_WORK_SCALE = 4.0

#: Longest interval of a stiff drive's first mesh, as omega h [rad]. Where omega h is
#: large the collocation maps the damped drive mode to a nearly neutral one (its stability
#: function tends to 1), so an error of the guess is not damped along the mesh and the
#: Newton matrix becomes nearly singular: at K = 10,000 N m/rad (omega h = 70 on a 51-node
#: mesh) the first Newton steps were damped to 1/16 and the solve failed.
MAX_PHASE_STEP = 2.0


def graded_nodes(tf: float, nodes: int, omega: float, *, first: float = 0.3, growth: float = 1.4,
                 max_phase: float = MAX_PHASE_STEP) -> np.ndarray:
    """A mesh on [0, tf] uniform in the middle and graded geometrically towards both ends.

    The middle is uniform with the spacing of a uniform mesh of ``nodes`` nodes, tf /
    (nodes - 1), or ``max_phase / omega`` where that is shorter. The first interval at each
    end is ``first / omega`` long, and each next one ``growth`` times the last, until they
    reach that spacing.

    Args:
        tf: Duration [s].
        nodes: Nodes of the uniform mesh whose spacing the middle keeps (at most).
        omega: Natural frequency of the fastest drive mode [rad/s].
        first: The first interval, as a fraction of 1/omega.
        growth: Ratio of neighbouring intervals in the graded parts (> 1).
        max_phase: Longest interval, as omega h [rad].

    Returns:
        Increasing times [s] from 0 to tf.
    """
    spacing = min(tf / (nodes - 1), max_phase / omega)
    h, left = first / omega, [0.0]
    while h < spacing and left[-1] + h < 0.25 * tf:
        left.append(left[-1] + h)
        h *= growth
    left = np.asarray(left)
    a = left[-1]
    middle = np.linspace(a, tf - a, max(2, int(np.ceil((tf - 2 * a) / spacing)) + 1))
    return np.unique(np.r_[left, middle, tf - left[::-1]])
