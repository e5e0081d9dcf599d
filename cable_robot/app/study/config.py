"""Configuration of the paper's study (:mod:`.study`): a frozen, validated dataclass."""

from __future__ import annotations

import dataclasses

from ...errors import ParameterError
from ...names import boundary
from ...solvers.tpbvp import DEFAULT_MAX_EVALUATIONS, TPBVPOptions

#: The paper's DLCC [kg] (rest definition), docs/model.md section 6.
PAPER_DLCC_KG = {"rigid": 22.9, "K=20": 19.0, "K=5": 17.7}
#: The robot of the paper, whose study rows carry :data:`PAPER_DLCC_KG` (other robots: none).
PAPER_ROBOT = "default_robot"


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """What the study computes and how precisely.

    Attributes:
        payload: Payload of the comparison paths [kg] (paper: 13).
        stiffnesses: K of the flexible models [N m/rad] (paper: 20, 5).
        boundaries: Capacity definitions to compute (docs/model.md section 5).
        tol: Bracket width of the indirect bisection [kg].
        intervals: Collocation intervals of the direct method (the first grid if ``refine_direct``).
        refine_direct: Double the direct grid, warm-started, until its DLCC changes by less than
            0.1 % (:func:`cable_robot.solvers.direct.max_payload_refined`); slow for flexible drives.
        max_nodes: Node cap per TPBVP try.
        bvp: Collocation solver of the TPBVP (``TPBVPOptions.bvp``): ``"native"`` or ``"scipy"``.
        max_evaluations: Work cap per TPBVP try [node evaluations] (a capped try is
            infeasible; the same on every machine, :mod:`cable_robot.solvers.bvp.budget`). The
            default is the solver's, as for ``cable-robot paper --max-evaluations``.
        adaptive_limit: Also cap each try's work at this multiple of the most work of a
            feasible try of the search (:class:`cable_robot.solvers.dlcc.PayloadSearch`); None: only
            ``max_evaluations``.
        min_evaluations: Floor of that adaptive cap [node evaluations].
        time_limit: Safety-net CPU-time limit per TPBVP try [s]; None (the default): none.
            A search whose try reaches it stops there and says so; it depends on the
            machine, so a study that should reproduce leaves it off.
        tension: Require every cable tension within its bounds in the indirect searches (the
            default, docs/model.md section 3; False: the torque-only definition of the
            paper's table).
        tension_rows: Also compute the direct DLCC with T >= 0 along the path (`rest`).
        verify_payload: Payload of the verification [kg] (paper: 8.65).
        verify_stiffness: K of the verification [N m/rad] (paper: 20).
        verify: Run the verification (without it, the result has no verification and
            no Fig. 9).
    """

    payload: float = 13.0
    stiffnesses: tuple[float, ...] = (20.0, 5.0)
    boundaries: tuple[str, ...] = ("rest", "hold")
    tol: float = 0.1
    intervals: int = 40
    refine_direct: bool = False
    max_nodes: int = TPBVPOptions.max_nodes
    bvp: str = "native"
    max_evaluations: int | None = DEFAULT_MAX_EVALUATIONS
    adaptive_limit: float | None = 10.0
    min_evaluations: int = 100_000
    time_limit: float | None = None
    tension: bool = True
    tension_rows: bool = False
    verify_payload: float = 8.65
    verify_stiffness: float = 20.0
    verify: bool = True

    def __post_init__(self) -> None:
        if not self.payload > 0:
            raise ParameterError(f"payload must be > 0 kg, got {self.payload}", value=self.payload, name="payload")
        if any(not k > 0 for k in self.stiffnesses):
            raise ParameterError(f"stiffnesses must be > 0 N m/rad, got {self.stiffnesses}", value=self.stiffnesses,
                                 name="stiffnesses")
        if not self.boundaries:
            raise ParameterError("boundaries must name at least one of 'rest', 'hold', got none", value=self.boundaries,
                                 name="boundaries")
        try:
            for b in self.boundaries:
                boundary(b)
        except ParameterError as exc:
            raise ParameterError(f"boundaries must be a subset of ('rest', 'hold'), got {self.boundaries}",
                                 value=exc.value, name="boundaries") from None
        if not self.tol > 0:
            raise ParameterError(f"tol must be > 0 kg, got {self.tol}", value=self.tol, name="tol")
        self.tpbvp_options  # the per-try caps are the solver's options: their check serves both

    def for_robot(self, robot) -> "StudyConfig":
        """This configuration at ``robot``'s task payload: the comparison paths at it and the
        verification at the same fraction of it as the paper's (8.65 of 13 kg). The default
        robot's task payload is the paper's 13 kg, so its study is unchanged."""
        payload = float(robot.task.payload)
        if payload == self.payload or not payload > 0:
            return self
        return dataclasses.replace(self, payload=payload, verify_payload=round(self.verify_payload * payload / self.payload, 3))

    @property
    def tpbvp_options(self) -> TPBVPOptions:
        """The TPBVP options of every try: the node cap, the work cap and the time limit."""
        return TPBVPOptions(max_nodes=self.max_nodes, max_evaluations=self.max_evaluations,
                            time_limit=self.time_limit, bvp=self.bvp, tension=self.tension)

    @property
    def models(self) -> tuple[tuple[str, str, float | None], ...]:
        """``(label, kind, K)`` of every model, rigid first."""
        return (("rigid", "rigid", None),) + tuple((f"K={k:g}", "flexible", float(k)) for k in self.stiffnesses)
