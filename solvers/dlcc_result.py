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
    #: The direct method's NLP converged: the payload is one of its unknowns, so its optimum is
    #: the DLCC, with no bracket and no tries.
    OPTIMUM = "optimum"
    #: The direct method's NLP did not converge (IPOPT's status is in the message).
    NLP_FAILED = "nlp_failed"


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
    """The DLCC of one model, by either method: a payload search (indirect) or the
    max-payload NLP (direct, :func:`direct_dlcc`).

    Attributes:
        method: ``"increment"`` or ``"bisect"`` (the indirect searches), or ``"direct"``.
        model: ``"rigid"`` or ``"flexible"``.
        stiffness: K [N m/rad] (None for rigid).
        boundary: ``"rest"`` or ``"hold"``.
        dlcc: The largest feasible payload found [kg] (nan if none).
        upper: The smallest infeasible payload found [kg] (nan if none).
        success: A feasible payload and an infeasible one bracket the DLCC to the resolution
            (direct: the NLP converged).
        message: Outcome in words.
        tries: Every payload tried, in order (none for the direct method).
        best: The optimal trajectory at ``dlcc`` (None if none).
        wall_time_s: Total time [s].
        status: How the search ended.
        require_tension: Whether a feasible payload had to keep every cable tension within
            its bounds (``tension_definition``).
        details: What only one method has (direct: ``intervals``, ``iterations``,
            ``ipopt_status``, ``refinement``, ``last_change``, ``nlp_status``).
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
    details: dict = dataclasses.field(default_factory=dict)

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
                "tries": [dataclasses.asdict(t) for t in self.tries], **self.details}


def direct_dlcc(optimum: TrajectoryResult) -> DLCCResult:
    """The direct max-payload solution (:func:`cable_robot.solvers.direct.solve_direct` with
    ``problem="max_payload"``, or its refinement) as a :class:`DLCCResult`.

    Its ``dlcc`` is the optimal payload if IPOPT converged (:attr:`DLCCStatus.OPTIMUM`), nan
    otherwise (:attr:`DLCCStatus.NLP_FAILED`: the last iterate is no DLCC, and ``best`` is
    None). Its ``upper`` is nan, except for a grid solved by bisection
    (:mod:`cable_robot.solvers.direct_bisection`): the lightest payload that failed there.
    ``success`` is IPOPT's; whether the torques replay to the goal is the path's ``verified``.
    """
    st = optimum.stats
    ok = bool(optimum.success)
    bracket = st.get("dlcc_bracket_kg") or (None, None)  # a grid solved by bisection (direct_bisection)
    upper = float(bracket[1]) if ok and bracket[1] is not None else float("nan")
    return DLCCResult(method="direct", model=optimum.model, stiffness=optimum.stiffness, boundary=optimum.boundary,
                      dlcc=float(optimum.payload) if ok else float("nan"), upper=upper, success=ok,
                      message=optimum.message, tries=(), best=optimum if ok else None,
                      wall_time_s=float(st.get("wall_time_s", 0.0)),
                      status=DLCCStatus.OPTIMUM if ok else DLCCStatus.NLP_FAILED,
                      require_tension=bool((st.get("tension") or {}).get("required", False)),
                      details={"intervals": st.get("N"), "iterations": st.get("iterations"),
                               "ipopt_status": st.get("ipopt_status"), "refinement": st.get("refinement"),
                               "last_change": st.get("last_change"), "nlp_status": optimum.status.name})


def tension_inactive(free: DLCCResult) -> DLCCResult | None:
    """The torque-only direct DLCC ``free`` as the DLCC with the tension bounds, when it is one:
    its path keeps every cable strictly inside the bounds at every node and midpoint (the points
    where the NLP imposes them), so it is the bounded optimum too (its KKT point, with zero
    multipliers on the inactive bounds). Marked ``details["tension_inactive"]``; None when it
    failed or a tension touches a bound (the bounded NLP must be solved)."""
    slack = (free.best.stats.get("tension") or {}).get("min_slack_N") if free.success and free.best else None
    if slack is None or not slack > 0.0:
        return None
    return dataclasses.replace(free, require_tension=True, details=dict(free.details, tension_inactive=True))
