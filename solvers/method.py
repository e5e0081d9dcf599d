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

import numpy as np

from ..errors import ParameterError
from .direct import max_payload_refined, seeder, solve_direct
from .dlcc import dlcc
from .dlcc_result import DLCCResult, direct_dlcc, tension_inactive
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
        search: ``"bisect"`` (the default) or ``"increment"`` (the paper's: steps of
            ``step`` until a payload fails).
        adaptive_limit: Cap each try's work at this multiple of the most work of a feasible
            try (:class:`~.dlcc.PayloadSearch`; None: only ``options.max_evaluations``).
        min_evaluations: Floor of that adaptive cap [node evaluations].
    """

    robot: object
    kind: str
    options: TPBVPOptions | None = None
    m0: float | None = None
    step: float = 1.0
    tol: float = 0.01
    require_tension: bool = True
    search: str = "bisect"
    adaptive_limit: float | None = None
    min_evaluations: int = 100_000

    def __post_init__(self) -> None:
        for name, low in (("m0", 0.0), ("step", None), ("tol", None)):
            v = getattr(self, name)
            if v is None and name == "m0":
                continue
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
            if not ok or (v < low if low is not None else v <= 0):
                rule = "a payload >= 0 kg (or None: the task's)" if name == "m0" else "a finite number > 0 kg"
                raise ParameterError(f"{name} must be {rule}, got {v!r}", value=v, name=name)
        if self.search not in ("bisect", "increment"):
            raise ParameterError(f"search must be 'bisect' or 'increment', got {self.search!r}", value=self.search,
                                 name="search")
        # the compiled TPBVP, built once here; no call changes it
        options = dataclasses.replace(self.options or TPBVPOptions(), tension=bool(self.require_tension))
        object.__setattr__(self, "_tpbvp", TPBVPSolver(self.robot, self.kind, options, progress=None))

    @property
    def start_payload(self) -> float:
        """The payload the search starts from [kg]: ``m0``, or the task's payload."""
        return self.robot.task.payload if self.m0 is None else float(self.m0)

    def solve(self, payload: float, stiffness=None, boundary: str = "rest",
              guess: TrajectoryResult | None = None) -> TrajectoryResult:
        """The optimal path for ``payload`` [kg] (:meth:`.tpbvp.TPBVPSolver.solve`)."""
        return self._tpbvp.solve(payload, stiffness, boundary, guess)

    def hint_margin(self, direct: DLCCResult, boundary: str, stiffness=None) -> float | None:
        """How far below the direct DLCC the search's first jump lands [kg] (None: the
        search's default, ``max(2 tol, 0.005 hint)``).

        A flexible NLP with the tension bounds, at N = 40, lands about 1 % above the TPBVP's
        reach (its bounds hold at the nodes and midpoints only, the TPBVP's everywhere on
        its finer mesh), so that jump goes 1.5 % below it; the rigid and `hold` values have
        no such gap and keep the default. For a stiff drive (docs/model.md §4.2) the NLP's
        25 ms intervals do not describe the drive mode and its value does not replay: at
        K = 200 N m/rad it was 1.9 % above the TPBVP's reach, so the jump goes 3 % below it.
        """
        if self.require_tension and self.kind == "flexible" and boundary == "rest":
            return max(2 * self.tol, (0.03 if self._stiff(stiffness) else 0.015) * direct.dlcc)
        return None

    def _stiff(self, stiffness) -> bool:
        """Whether the drive of this search is stiff (docs/model.md §4.2)."""
        return self._tpbvp.mode_at(stiffness).stiff

    def _rigid_hint(self, progress, stop, stiffness=None) -> dict:
        """The hint of a stiff drive's ``rest`` search without a direct value: the rigid model's
        DLCC (the limit K -> infinity; the same definition), 3 % below it, from the rigid path
        there. Without it the K = 10,000 N m/rad search climbed from 13 kg in 1 kg steps, each
        bracketed by tries at the work cap. No hint (``{}``) if the rigid search fails."""
        rigid = IndirectSolver(self.robot, "rigid", self._tpbvp.options, m0=self.m0, step=self.step, tol=self.tol,
                               require_tension=self.require_tension)
        res = rigid.max_payload(boundary="rest", progress=progress, stop=stop)
        if not res.success:
            return {}
        if progress is not None:
            progress(f"[{self.kind} rest] the rigid DLCC {res.dlcc:.4g} kg is the hint of this stiff drive's search")
        return {"hint": res.dlcc, "hint_source": "the rigid model",
                "hint_seed": self._rigid_seed(progress, rigid._tpbvp, stiffness),
                "hint_margin": max(2 * self.tol, 0.03 * res.dlcc)}

    def _rigid_seed(self, progress, rigid: TPBVPSolver | None = None,
                    stiffness=None) -> Callable[[float], TrajectoryResult | None]:
        """``payload -> the rigid TPBVP's path there`` (None if it fails): the hint jump's seed for a
        stiff drive, which the flexible solve lifts with consistent costates (docs/model.md §4.2).
        The direct path does not serve there: it does not replay, and the jump from it failed
        at K = 200 N m/rad (23.42 kg, SINGULAR_JACOBIAN after 647k node evaluations), where the
        rigid seed converged. ``rigid``: the rigid TPBVP solver to use (None: a new one).

        A drive whose mode swings more than :data:`LIFT_PHASE` rad in the move (``stiffness``
        [N m/rad], None: the robot file's) is seeded through softer ones instead: the rigid path
        lifted to K / 10 (, K / 100, ...: the first below that phase), whose solution there seeds
        the next stiffer one, up to the last before K. At K = 10,000 N m/rad and tf = 1 s
        (3,536 rad) the jump to 23.135 kg from the rigid path stalled; from the K = 1,000
        solution there (1,118 rad) it converged."""
        rigid = rigid or TPBVPSolver(self.robot, "rigid", self._tpbvp.options, progress=None)
        K = np.atleast_1d(self.robot.drives.array("stiffness") if stiffness is None else stiffness).astype(float)
        softer = []  # K / 10, K / 100, ... down to the first whose mode swings at most LIFT_PHASE
        while self._tpbvp.mode_at(K / 10 ** len(softer)).phase > LIFT_PHASE and len(softer) < 4:
            softer.append(K / 10 ** (len(softer) + 1))

        def seed(payload: float) -> TrajectoryResult | None:
            res = rigid.solve(payload)
            if progress is not None:
                progress(f"[{self.kind} rest] rigid seed at {payload:.4g} kg: {res.status.name}")
            # a rigid path whose only fault is a pushing cable (its tensions are checked, not
            # kept: docs/model.md §4.1) still seeds the flexible one, whose barrier keeps them
            if not res.converged:
                return None
            for k in reversed(softer):
                res = self._tpbvp.solve(payload, float(k[0]) if np.all(k == k[0]) else k, "rest", res)
                if progress is not None:
                    progress(f"[{self.kind} rest] seed at {payload:.4g} kg through K = {float(k[0]):.4g} N m/rad: "
                             f"{res.status.name}")
                if not res.converged:
                    return None
            return res

        return seed

    def max_payload(self, stiffness=None, boundary: str = "rest", guess: TrajectoryResult | None = None, *,
                    direct: DLCCResult | None = None, progress: Callable[[str], None] | None = None,
                    stop: Callable[[], bool] | None = None, partial_on_interrupt: bool = False) -> DLCCResult:
        """The indirect DLCC: the payload search from ``m0`` (:func:`.dlcc.dlcc`).

        Args:
            stiffness: K [N m/rad] (flexible).
            boundary: ``"rest"`` or ``"hold"``.
            guess: A converged result of this model, boundary and K at ``m0`` starts the
                search as its first try (re-checked, not re-solved); any other trajectory is
                the warm start of the first solve at ``m0``.
            direct: The direct method's DLCC of the same definition (``require_tension``),
                :meth:`DirectSolver.max_payload`. If it succeeded, the search jumps to just
                below it (:meth:`hint_margin`), warm-started by the direct minimum-effort
                path there (:meth:`DirectSolver.seeder`; for a stiff drive's ``rest`` search,
                the rigid TPBVP's path there), and brackets from there. A stiff drive's
                ``rest`` search without one takes the rigid model's DLCC as its hint
                (:meth:`_rigid_hint`); every
                bracket end is still a converged TPBVP checked by Eq. 18, so the two values
                stay independent answers. ``bisect`` only.
            progress: Message sink, try by try.
            stop: Called before every try; True ends the search as if interrupted.
            partial_on_interrupt: On Ctrl-C return the partial result
                (:attr:`~.dlcc_result.DLCCStatus.INTERRUPTED`) instead of raising.

        Returns:
            A :class:`DLCCResult`: ``success`` is the search's (a feasible and an infeasible
            payload ``tol`` apart), ``best`` the path at the DLCC. An infeasible ``m0`` gives
            :attr:`~.dlcc_result.DLCCStatus.START_INFEASIBLE`, whose message says what to do.

        Raises:
            ParameterError: A ``direct`` result of another model, boundary or definition, or
                with the ``increment`` search.
        """
        m0 = self.start_payload
        start = guess if guess is not None and self._at_start(guess, m0, stiffness, boundary) else None
        hinted: dict = {}
        if direct is not None:
            if (direct.model, direct.boundary, bool(direct.require_tension)) != (
                    self.kind, boundary, bool(self.require_tension)):
                raise ParameterError(
                    f"direct is the {direct.tension_definition} DLCC of the {direct.model} model ({direct.boundary}); "
                    f"this search is for the {'tension' if self.require_tension else 'torque-only'} DLCC of the "
                    f"{self.kind} model ({boundary}): pass the DirectSolver result of the same model, boundary and "
                    "require_tension", value=direct, name="direct")
            if self.search != "bisect":
                raise ParameterError("a direct DLCC to bracket around needs search='bisect', got 'increment'",
                                     value=self.search, name="direct")
            if direct.success:
                if self._stiff(stiffness) and boundary == "rest":
                    seed = self._rigid_seed(progress, stiffness=stiffness)
                else:
                    seed = DirectSolver(self.robot, self.kind, require_tension=self.require_tension).seeder(
                        direct.best, stiffness, boundary, progress=progress)
                N = (direct.details or {}).get("intervals")
                hinted = {"hint": direct.dlcc, "hint_seed": seed,
                          "hint_source": "the direct method" + (f" (N = {N})" if N else ""),
                          "hint_margin": self.hint_margin(direct, boundary, stiffness)}
        if not hinted and self.search == "bisect" and boundary == "rest" and self._stiff(stiffness):
            hinted = self._rigid_hint(progress, stop, stiffness)
        return dlcc(self.robot, self.kind, stiffness, boundary, method=self.search, m0=m0, step=self.step,
                    tol=self.tol, require_tension=self.require_tension, progress=progress, start=start,
                    guess=None if start is not None else guess, solver=self._tpbvp,
                    adaptive_limit=self.adaptive_limit, min_evaluations=self.min_evaluations, stop=stop,
                    partial_on_interrupt=partial_on_interrupt, **hinted)

    def _at_start(self, res: TrajectoryResult, m0: float, stiffness, boundary: str) -> bool:
        """Whether ``res`` is a converged result of this model and boundary at ``m0`` (and K)."""
        if not (res.success and res.method == "indirect" and res.model == self.kind and res.boundary == boundary
                and res.payload == m0):
            return False
        if self.kind == "flexible" and stiffness is not None:
            return bool(np.isclose(res.stiffness, float(np.atleast_1d(stiffness)[0])))
        return True


#: A stiff drive whose mode swings more than this in the move [rad] (omega tf) seeds its hint
#: jump through softer drives (:meth:`IndirectSolver._rigid_seed`): the rigid path lifted to it
#: has costates inconsistent by O(K) (docs/model.md §4.2).
LIFT_PHASE = 2000.0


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
                    refine: bool = False, progress: Callable[[str], None] | None = None,
                    stop: Callable[[], bool] | None = None) -> DLCCResult:
        """The direct DLCC: the payload is a decision variable; with ``refine``, the grid is
        doubled until the value changes by < 0.1 % (:func:`.direct.max_payload_refined`, which
        polls ``stop`` after every NLP). As a :class:`DLCCResult`
        (:func:`.dlcc_result.direct_dlcc`): no tries, ``best`` the optimal path (None if IPOPT
        failed).

        With the tension bounds and no ``guess``, the torque-only optimum is solved first and
        the bounded NLP starts from it, as the paper study and the sweep start theirs: at
        t_f = 0.6 s and K = 2 N m/rad the bounded NLP from the default start stopped at a local
        optimum of 4.917 kg, from the torque-only optimum it found 6.144 kg (the indirect
        DLCC there is 6.039 kg, a verified path). A torque-only optimum whose tensions stay
        inside the bounds at every node and midpoint is the bounded one too (its KKT point),
        and is returned as it is unless ``refine``."""
        if self.require_tension and guess is None:
            free = dataclasses.replace(self, require_tension=False).max_payload(stiffness, boundary, progress=progress)
            if free.success and not (stop is not None and stop()):
                bounded = None if refine else tension_inactive(free)
                if bounded is not None:
                    return bounded
                guess = free.best
        if refine:
            optimum = max_payload_refined(self.robot, self.kind, stiffness=stiffness, boundary=boundary, N=self.N,
                                          require_tension=self.require_tension, guess=guess, progress=progress,
                                          ipopt_options=self.ipopt_options, stop=stop)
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
