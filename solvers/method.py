"""The one interface both methods implement (docs/model.md sections 4 and 6).

:class:`TrajectoryMethod` is what the payload search, the figures, the recording, the report
and the CLI need from a method: an optimal path for one payload, as a
:class:`~cable_robot.solvers.result.TrajectoryResult`. The indirect method
(:class:`cable_robot.solvers.tpbvp.TPBVPSolver`) and the direct one (:class:`DirectSolver`)
both implement it, so a caller can take either and compare them on equal terms.
Maximising the payload differs by method: the direct NLP has the payload as a decision
variable (:meth:`DirectSolver.max_payload`); the indirect method searches it by repeated
solves (:func:`cable_robot.solvers.dlcc.dlcc`), and can be seeded by the direct optimum
(:meth:`DirectSolver.seeder`).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Protocol, runtime_checkable

from ..errors import ParameterError
from .direct import max_payload_refined, seeder, solve_direct
from .result import TrajectoryResult


@runtime_checkable
class TrajectoryMethod(Protocol):
    """An optimal-control method for one model of one robot.

    Attributes:
        robot: The robot.
        kind: ``"rigid"`` or ``"flexible"``.
    """

    robot: object
    kind: str

    def solve(self, payload: float, stiffness=None, boundary: str = "rest",
              guess: TrajectoryResult | None = None) -> TrajectoryResult:
        """The optimal path for ``payload`` [kg] (K [N m/rad] for flexible drives)."""
        ...


@dataclasses.dataclass(frozen=True)
class DirectSolver:
    """The direct method (Hermite-Simpson collocation + IPOPT) as a :class:`TrajectoryMethod`.

    Attributes:
        robot: The robot.
        kind: ``"rigid"`` or ``"flexible"``.
        N: Collocation intervals.
        require_tension: Impose T >= 0 at every node and midpoint.
        ipopt_options: Options passed to IPOPT.
    """

    robot: object
    kind: str
    N: int = 40
    require_tension: bool = False
    ipopt_options: dict | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("rigid", "flexible"):
            raise ParameterError(f"kind must be 'rigid' or 'flexible', got {self.kind!r}", value=self.kind,
                                 name="kind")
        if not (isinstance(self.N, int) and not isinstance(self.N, bool) and self.N >= 1):
            raise ParameterError(f"N must be a whole number of intervals >= 1, got {self.N!r}", value=self.N,
                                 name="N")

    def solve(self, payload: float, stiffness=None, boundary: str = "rest",
              guess: TrajectoryResult | None = None) -> TrajectoryResult:
        """The minimum-effort path for ``payload`` [kg] (:func:`.direct.solve_direct`)."""
        return solve_direct(self.robot, self.kind, payload=payload, stiffness=stiffness, boundary=boundary,
                            N=self.N, require_tension=self.require_tension, ipopt_options=self.ipopt_options,
                            guess=guess)

    def max_payload(self, stiffness=None, boundary: str = "rest", guess: TrajectoryResult | None = None, *,
                    refine: bool = False, progress: Callable[[str], None] | None = None) -> TrajectoryResult:
        """The DLCC: the payload is a decision variable; with ``refine``, the grid is doubled
        until the value changes by < 0.1 % (:func:`.direct.max_payload_refined`)."""
        if refine:
            return max_payload_refined(self.robot, self.kind, stiffness=stiffness, boundary=boundary, N=self.N,
                                       require_tension=self.require_tension, guess=guess, progress=progress)
        return solve_direct(self.robot, self.kind, problem="max_payload", stiffness=stiffness, boundary=boundary,
                            N=self.N, require_tension=self.require_tension, ipopt_options=self.ipopt_options,
                            guess=guess)

    def seeder(self, optimum: TrajectoryResult, stiffness=None, boundary: str = "rest",
               progress: Callable[[str], None] | None = None):
        """Warm starts for the indirect search next to ``optimum`` (:func:`.direct.seeder`)."""
        return seeder(self.robot, self.kind, optimum, stiffness=stiffness, boundary=boundary, progress=progress)
