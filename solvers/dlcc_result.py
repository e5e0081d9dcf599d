"""What a payload search returns (:mod:`.dlcc`): how it ended, every try, the bracket."""

from __future__ import annotations

import dataclasses
import enum

from .result import TrajectoryResult


class DLCCStatus(enum.Enum):
    """How a payload search ended."""

    #: A feasible and an infeasible payload bracket the DLCC to the resolution.
    BRACKETED = "bracketed"
    #: The starting payload is infeasible.
    START_INFEASIBLE = "start_infeasible"
    #: Every payload up to ``max_payload`` was feasible.
    NO_INFEASIBLE_PAYLOAD = "no_infeasible_payload"
    #: A try reached the safety-net time limit: the DLCC is at least ``dlcc`` (machine-dependent).
    TIME_LIMIT = "time_limit"
    #: Interrupted (Ctrl-C): a partial result, the DLCC is at least ``dlcc``.
    INTERRUPTED = "interrupted"


@dataclasses.dataclass(frozen=True)
class PayloadTry:
    """One TPBVP solve of a search.

    Attributes:
        payload: m_p [kg].
        feasible: Whether it counts as carried.
        status: The solver status name (:class:`cable_robot.solvers.result.SolveStatus`), or
            ``TENSION_VIOLATED`` (``require_tension``), or ``STATIC_CAPACITY`` (a `hold`
            payload above the static capacity, rejected without a solve).
        message: Why it failed (or the solver's message).
        wall_time_s: Solve time [s] (informative; no decision uses it).
        nodes: Final mesh size.
        cpu_time_s: CPU time of the solve [s] (informative; no decision uses it).
        evaluations: Work of the solve [node evaluations], what the work caps count.
        max_evaluations: The work cap the try ran under [node evaluations] (None: none).
    """

    payload: float
    feasible: bool
    status: str
    message: str
    wall_time_s: float
    nodes: int
    cpu_time_s: float = 0.0
    evaluations: int = 0
    max_evaluations: int | None = None

    def outcome(self) -> tuple:
        """What a search decides on: the same on every machine for the same inputs."""
        return (self.payload, self.feasible, self.status, self.nodes, self.evaluations, self.max_evaluations)


@dataclasses.dataclass(frozen=True)
class DLCCResult:
    """Outcome of a payload search.

    Attributes:
        method: ``"increment"`` or ``"bisect"``.
        model: ``"rigid"`` or ``"flexible"``.
        stiffness: K [N m/rad] (None for rigid).
        boundary: ``"rest"`` or ``"hold"``.
        dlcc: The largest feasible payload found [kg] (nan if none).
        upper: The smallest infeasible payload found [kg] (nan if none).
        success: A feasible payload and an infeasible one bracket the DLCC to the resolution.
        message: Outcome in words.
        tries: Every payload tried, in order.
        best: The optimal trajectory at ``dlcc`` (None if none).
        wall_time_s: Total time [s].
        status: How the search ended.
        require_tension: Whether a feasible payload had to keep every cable tension within
            its bounds (``tension_definition``).
    """

    method: str
    model: str
    stiffness: float | None
    boundary: str
    dlcc: float
    upper: float
    success: bool
    message: str
    tries: tuple[PayloadTry, ...]
    best: TrajectoryResult | None
    wall_time_s: float
    status: DLCCStatus = DLCCStatus.BRACKETED
    require_tension: bool = True

    @property
    def tension_definition(self) -> str:
        """``"tension"`` (a payload counts only with every cable tension within its bounds) or
        ``"torque-only"`` (the paper's definition)."""
        return "tension" if self.require_tension else "torque-only"

    def summary(self) -> dict:
        """JSON-serialisable summary (without the trajectory)."""
        return {"method": self.method, "model": self.model, "stiffness": self.stiffness,
                "boundary": self.boundary, "dlcc_kg": self.dlcc, "upper_kg": self.upper,
                "success": self.success, "search_status": self.status.name, "message": self.message,
                "wall_time_s": self.wall_time_s, "tension_definition": self.tension_definition,
                "tries": [dataclasses.asdict(t) for t in self.tries]}
