"""The one interface both methods implement (docs/model.md sections 4 and 6).

:class:`TrajectoryMethod` is what the figures, the recording, the report and the CLI need
from a method: an optimal path for one payload, as a
:class:`~cable_robot.solvers.result.TrajectoryResult`, and the method's DLCC, as the one
:class:`~cable_robot.solvers.dlcc_result.DLCCResult` of both methods (its ``best`` is the
path at the DLCC), so that one path prints, saves and records either. The indirect
method (:class:`IndirectSolver`: the TPBVP of :class:`cable_robot.solvers.tpbvp.TPBVPSolver`
and the payload search of :func:`cable_robot.solvers.dlcc.dlcc`) and the direct one
(:class:`DirectSolver`) both implement it, so a caller can take either and compare them
on equal terms. How they maximise differs: the direct NLP has the payload as a decision
variable; the indirect method brackets it by repeated solves (and can be seeded by the
direct optimum, :meth:`DirectSolver.seeder`).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Protocol, runtime_checkable

from ..errors import ParameterError
from .direct import max_payload_refined, seeder, solve_direct
from .dlcc import dlcc
from .dlcc_result import DLCCResult, direct_dlcc
from .result import TrajectoryResult
from .tpbvp import TPBVPOptions, TPBVPSolver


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

    def max_payload(self, stiffness=None, boundary: str = "rest",
                    guess: TrajectoryResult | None = None) -> DLCCResult:
        """The method's DLCC [kg]; ``success`` says the capacity was found, ``best`` is the path at it."""
        ...


@dataclasses.dataclass(frozen=True)
class IndirectSolver:
    """The indirect method (TPBVP + payload search) as a :class:`TrajectoryMethod`.

    Attributes:
        robot: The robot.
        kind: ``"rigid"`` or ``"flexible"``.
        options: TPBVP options (per-try caps, see :class:`~.tpbvp.TPBVPOptions`).
        m0: Payload the search starts from [kg] (None: the task's payload).
        step: Increment of the search until a payload fails [kg].
        tol: Bisection tolerance [kg].
        require_tension: Require every cable tension within its bounds along a feasible path
            (the default; False: the torque-only definition). It sets ``options.tension``.
    """

    robot: object
    kind: str
    options: TPBVPOptions | None = None
    m0: float | None = None
    step: float = 1.0
    tol: float = 0.01
    require_tension: bool = True

    def __post_init__(self) -> None:
        # the compiled TPBVP, built once here; no call changes it
        options = dataclasses.replace(self.options or TPBVPOptions(), tension=bool(self.require_tension))
        object.__setattr__(self, "_tpbvp", TPBVPSolver(self.robot, self.kind, options, progress=None))

    def solve(self, payload: float, stiffness=None, boundary: str = "rest",
              guess: TrajectoryResult | None = None) -> TrajectoryResult:
        """The optimal path for ``payload`` [kg] (:meth:`.tpbvp.TPBVPSolver.solve`)."""
        return self._tpbvp.solve(payload, stiffness, boundary, guess)

    def search(self, stiffness=None, boundary: str = "rest", *, start: TrajectoryResult | None = None,
               hint: float | None = None, progress: Callable[[str], None] | None = None) -> DLCCResult:
        """The payload search itself, with every try and the bracket (:func:`.dlcc.dlcc`,
        bisection from ``m0``; ``start``: a converged result at ``m0``)."""
        return dlcc(self.robot, self.kind, stiffness, boundary, m0=self.m0, step=self.step, tol=self.tol,
                    require_tension=self.require_tension, progress=progress, start=start, hint=hint,
                    solver=self._tpbvp)

    def max_payload(self, stiffness=None, boundary: str = "rest", guess: TrajectoryResult | None = None, *,
                    hint: float | None = None, progress: Callable[[str], None] | None = None) -> DLCCResult:
        """The indirect DLCC: the bisection's largest feasible payload (:meth:`search`, with
        the first solve at ``m0`` warm-started from ``guess``).

        ``success`` is the search's (a feasible and an infeasible payload ``tol`` apart),
        ``best`` the path at the DLCC. If ``m0`` itself is infeasible, the status is
        :attr:`~.dlcc_result.DLCCStatus.START_INFEASIBLE` and the message says to start lower.
        """
        m0 = self.robot.task.payload if self.m0 is None else float(self.m0)
        first = self._tpbvp.solve(m0, stiffness, boundary, guess)
        return self.search(stiffness, boundary, start=first, hint=hint, progress=progress)


@dataclasses.dataclass(frozen=True)
class DirectSolver:
    """The direct method (Hermite-Simpson collocation + IPOPT) as a :class:`TrajectoryMethod`.

    Attributes:
        robot: The robot.
        kind: ``"rigid"`` or ``"flexible"``.
        N: Collocation intervals.
        require_tension: Impose the tension bounds (T_min <= T <= T_max) at every node and
            midpoint (the default, as for :class:`IndirectSolver`; False: the torque-only
            definition).
        ipopt_options: Options passed to IPOPT.
    """

    robot: object
    kind: str
    N: int = 40
    require_tension: bool = True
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
                    refine: bool = False, progress: Callable[[str], None] | None = None) -> DLCCResult:
        """The direct DLCC: the payload is a decision variable; with ``refine``, the grid is
        doubled until the value changes by < 0.1 % (:func:`.direct.max_payload_refined`). As a
        :class:`DLCCResult` (:func:`.dlcc_result.direct_dlcc`): no tries, ``best`` the optimal
        path (None if IPOPT failed)."""
        if refine:
            optimum = max_payload_refined(self.robot, self.kind, stiffness=stiffness, boundary=boundary, N=self.N,
                                          require_tension=self.require_tension, guess=guess, progress=progress,
                                          ipopt_options=self.ipopt_options)
        else:
            optimum = solve_direct(self.robot, self.kind, problem="max_payload", stiffness=stiffness,
                                   boundary=boundary, N=self.N, require_tension=self.require_tension,
                                   ipopt_options=self.ipopt_options, guess=guess, progress=progress)
        return direct_dlcc(optimum)

    def seeder(self, optimum: TrajectoryResult, stiffness=None, boundary: str = "rest",
               progress: Callable[[str], None] | None = None):
        """Warm starts for the indirect search next to ``optimum`` (:func:`.direct.seeder`)."""
        return seeder(self.robot, self.kind, optimum, stiffness=stiffness, boundary=boundary,
                      require_tension=self.require_tension, progress=progress)
