"""Dynamic load carrying capacity by repeated TPBVP solves (MODEL.md section 6, paper Fig. 2b).

A payload is *feasible* when its TPBVP converges with the Eq. 18 accuracy and all
torques inside their bounds (``TrajectoryResult.success``), and optionally with every
cable tension >= 0. Two searches, both warm-starting each TPBVP from the last feasible
one:

- ``increment`` (the paper): from m0, raise the payload by a step until a payload fails;
  the DLCC is the last feasible payload (resolution: the step).
- ``bisect``: the same stepping brackets the limit, then bisection narrows the bracket
  to ``tol`` [kg].

Near the limit a failing TPBVP can grow to thousands of nodes; each try is capped by
``TPBVPOptions.max_nodes`` (and ``time_limit``), and a capped try counts as infeasible.
Every payload tried is recorded with the reason it failed.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from solvers.result import TrajectoryResult
from solvers.tpbvp import TPBVPOptions, TPBVPSolver


@dataclasses.dataclass(frozen=True)
class PayloadTry:
    """One TPBVP solve of a search.

    Attributes:
        payload: m_p [kg].
        feasible: Whether it counts as carried.
        status: The solver status name, or ``NEGATIVE_TENSION``.
        message: Why it failed (or the solver's message).
        wall_time_s: Solve time [s].
        nodes: Final mesh size.
    """

    payload: float
    feasible: bool
    status: str
    message: str
    wall_time_s: float
    nodes: int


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

    def summary(self) -> dict:
        """JSON-serialisable summary (without the trajectory)."""
        return {"method": self.method, "model": self.model, "stiffness": self.stiffness,
                "boundary": self.boundary, "dlcc_kg": self.dlcc, "upper_kg": self.upper,
                "success": self.success, "message": self.message, "wall_time_s": self.wall_time_s,
                "tries": [dataclasses.asdict(t) for t in self.tries]}


class PayloadSearch:
    """Search the DLCC of one model by TPBVP solves.

    Args:
        solver: The TPBVP solver of the model.
        stiffness: K [N m/rad] for the flexible model.
        boundary: ``"rest"`` or ``"hold"``.
        require_tension: Also require T >= -``tension_tol`` at every node.
        tension_tol: Tolerance of the tension check [N].
        progress: Message sink.
    """

    def __init__(self, solver: TPBVPSolver, stiffness=None, boundary: str = "rest", *,
                 require_tension: bool = False, tension_tol: float = 1e-6,
                 progress: Callable[[str], None] | None = None) -> None:
        self.solver = solver
        self.stiffness = stiffness
        self.boundary = boundary
        self.require_tension = require_tension
        self.tension_tol = tension_tol
        self.progress = progress or (lambda msg: None)
        self.tries: list[PayloadTry] = []

    def _try(self, payload: float, guess: TrajectoryResult | None) -> TrajectoryResult:
        t0 = time.perf_counter()
        res = self.solver.solve(payload, self.stiffness, self.boundary, guess)
        feasible, status, message = res.success, res.status.name, res.message
        if feasible and self.require_tension and res.min_tension < -self.tension_tol:
            feasible, status = False, "NEGATIVE_TENSION"
            message = f"a cable goes slack: min tension {res.min_tension:.3g} N"
        self.tries.append(PayloadTry(payload=float(payload), feasible=feasible, status=status, message=message,
                                     wall_time_s=time.perf_counter() - t0, nodes=int(res.t.size)))
        self.progress(f"[dlcc {self.solver.kind} {self.boundary}] m_p = {payload:.4g} kg: "
                      f"{'feasible' if feasible else 'infeasible (' + status + ')'}")
        return dataclasses.replace(res, success=feasible, message=message)

    def run(self, m0: float, step: float = 1.0, *, method: str = "bisect", tol: float = 0.01,
            max_payload: float = 200.0) -> DLCCResult:
        """Run the search.

        Args:
            m0: Starting payload [kg]; it must be feasible.
            step: Payload step of the increment phase [kg].
            method: ``"increment"`` (the paper) or ``"bisect"``.
            tol: Bracket width at which bisection stops [kg].
            max_payload: Give up above this payload [kg].

        Raises:
            ValueError: Bad ``method``, ``step`` or ``tol``.
        """
        if method not in ("increment", "bisect"):
            raise ValueError(f"method must be 'increment' or 'bisect', got {method!r}")
        if not (step > 0 and tol > 0):
            raise ValueError(f"step and tol must be > 0 kg, got step={step}, tol={tol}")
        t_start = time.perf_counter()
        self.tries = []
        best = self._try(m0, None)
        if not best.success:
            return self._done(method, float("nan"), m0, None, t_start,
                              f"the starting payload {m0:g} kg is already infeasible ({best.message}); "
                              "start lower")
        lo, hi = m0, float("nan")
        while lo + step <= max_payload:
            res = self._try(lo + step, best)
            if not res.success:
                hi = lo + step
                break
            lo, best = lo + step, res
        if np.isnan(hi):
            return self._done(method, lo, hi, best, t_start, f"no infeasible payload up to {max_payload:g} kg")
        if method == "bisect":
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                res = self._try(mid, best)
                if res.success:
                    lo, best = mid, res
                else:
                    hi = mid
        why = next(t.message for t in self.tries if t.payload == hi and not t.feasible)
        return self._done(method, lo, hi, best, t_start, f"DLCC {lo:.4g} kg: {hi:.4g} kg is infeasible ({why})")

    def _done(self, method, lo, hi, best, t_start, message) -> DLCCResult:
        solver = self.solver
        K = None if solver.kind == "rigid" else float(np.atleast_1d(
            solver.robot.drives.array("stiffness") if self.stiffness is None else self.stiffness)[0])
        ok = bool(np.isfinite(lo) and np.isfinite(hi))
        return DLCCResult(method=method, model=solver.kind, stiffness=K, boundary=self.boundary, dlcc=float(lo),
                          upper=float(hi), success=ok, message=message, tries=tuple(self.tries), best=best,
                          wall_time_s=time.perf_counter() - t_start)


def dlcc(robot, kind: str, stiffness=None, boundary: str = "rest", *, method: str = "bisect",
         m0: float | None = None, step: float = 1.0, tol: float = 0.01,
         options: TPBVPOptions | None = None, require_tension: bool = False,
         progress: Callable[[str], None] | None = None) -> DLCCResult:
    """The DLCC of one model on one robot (MODEL.md section 6).

    Args:
        robot: The robot.
        kind: ``"rigid"`` or ``"flexible"``.
        stiffness: K [N m/rad] (flexible).
        boundary: ``"rest"`` or ``"hold"``.
        method: ``"increment"`` (paper) or ``"bisect"``.
        m0: Starting payload [kg] (default: the task's payload).
        step: Increment [kg].
        tol: Bisection tolerance [kg].
        options: TPBVP options (cap ``max_nodes`` / ``time_limit`` per try here).
        require_tension: Also require T >= 0 along the path.
        progress: Message sink.
    """
    solver = TPBVPSolver(robot, kind, options, progress=None)
    search = PayloadSearch(solver, stiffness, boundary, require_tension=require_tension, progress=progress)
    return search.run(robot.task.payload if m0 is None else m0, step, method=method, tol=tol)
