"""What one run of a BVP back end returns: one outcome type with one status enum.

Both back ends of the TPBVP, the native collocation solver (:mod:`.native`) and the
solve_bvp adapter (:mod:`.scipy_backend`), return a :class:`BVPOutcome`, so the TPBVP solver
(:mod:`cable_robot.solvers.tpbvp`) reads every run the same way. The status codes 0-3 are solve_bvp's; 6-8
are runs stopped from outside the solver's own logic (a cap, or memory).
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Callable

import numpy as np

from ..result import SolveStatus


class BVPStatus(enum.IntEnum):
    """How one BVP run ended (an ``int`` too: solve_bvp's codes, and ours from 6)."""

    #: The residual and boundary tolerances are met.
    SUCCESS = 0
    #: A mesh refinement would pass the node cap.
    MAX_NODES = 1
    #: A singular Newton matrix (or a Newton iteration that left the finite numbers).
    SINGULAR_JACOBIAN = 2
    #: The passes (or solve_bvp's iterations) ran out before the tolerance was met.
    TOLERANCE_NOT_MET = 3
    #: The safety-net CPU-time limit stopped it.
    TIME_LIMIT = 6
    #: The factors did not fit in memory.
    OUT_OF_MEMORY = 7
    #: The work cap (node evaluations) stopped it.
    WORK_LIMIT = 8

    @property
    def abandoned(self) -> bool:
        """Stopped from outside the solver's own logic (a cap, or memory): retrying cannot help."""
        return self in (BVPStatus.TIME_LIMIT, BVPStatus.OUT_OF_MEMORY, BVPStatus.WORK_LIMIT)

    @property
    def solve_status(self) -> SolveStatus:
        """The same outcome as a TPBVP solve's :class:`~cable_robot.solvers.result.SolveStatus`."""
        return SolveStatus[self.name]


@dataclasses.dataclass(frozen=True)
class BVPOutcome:
    """One BVP run.

    Attributes:
        x: Final mesh [s], shape (m,).
        y: Values at the mesh nodes, shape (n, m) (the last iterate if not converged).
        status: How it ended.
        message: Why, in words.
        niter: Newton iterations over all meshes.
        rms_residuals: Relative rms residual per interval of the final mesh (empty if none).
        interpolant: ``t -> y(t)``, the back end's C¹ interpolant of the last iterate, or
            None. The native back end always has one (of its starting guess, if no Newton
            pass finished); solve_bvp's adapter has none for a run stopped before its first.
    """

    x: np.ndarray
    y: np.ndarray
    status: BVPStatus
    message: str
    niter: int
    rms_residuals: np.ndarray
    interpolant: Callable[[np.ndarray], np.ndarray] | None = None

    @property
    def success(self) -> bool:
        """True when the tolerances are met."""
        return self.status is BVPStatus.SUCCESS
