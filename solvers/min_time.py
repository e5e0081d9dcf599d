"""Minimum-time moves: the shortest duration in which a payload makes the move (docs/model.md §6).

The question inverse to the DLCC: at a fixed payload, how short may the move be? Both
methods answer it:

- **indirect** (:func:`min_time`): the minimum-effort TPBVP at duration tf is feasible by
  the same certificate as a DLCC try (:func:`.dlcc.feasibility`: converged, Eq. 18, the
  torques and, by default, the tensions within their bounds). A longer move is easier, so
  feasibility is monotone in tf and a bisection on tf finds the shortest one. From the
  start duration (the task's) the search steps down (a feasible start) or up (an
  infeasible one) by :data:`STEP_FACTOR` until the two kinds bracket the minimum, then
  bisects the bracket to ``tol``. Every try after the first is warm-started from the
  feasible path nearest to it, stretched in time (:func:`.guesses.rescaled`); a try that
  fails from it is solved again from the quintic (the duration continuation of the TPBVP
  solver, :mod:`.duration_continuation`).
- **direct** (:func:`direct_min_time`): tf is an unknown of the NLP
  (:func:`.direct.solve_direct` with ``problem="minimum_time"``).

The search's decisions rest on convergence and node counts only, never on time, so the
result is the same on every machine.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from typing import Callable, Iterator

import numpy as np

from ..errors import ParameterError
from ..names import boundary as parse_boundary
from ..names import drive_kind
from .dlcc import feasibility
from .guesses import rescaled
from .result import TrajectoryResult
from .tpbvp import TPBVPOptions, TPBVPSolver

#: Factor between the durations of the bracketing steps (down from a feasible start, up from
#: an infeasible one).
STEP_FACTOR = 0.8
#: Bracketing steps at most, each way.
MAX_STEPS = 12


class MinTimeStatus(enum.Enum):
    """How a minimum-time search ended."""

    #: A feasible and an infeasible duration bracket the minimum to the tolerance.
    BRACKETED = "bracketed"
    #: No duration up to the largest tried was feasible.
    NO_FEASIBLE_DURATION = "no_feasible_duration"
    #: Every duration down to the smallest tried was feasible.
    NO_INFEASIBLE_DURATION = "no_infeasible_duration"
    #: The direct NLP converged: tf is one of its unknowns, so its optimum is the minimum.
    OPTIMUM = "optimum"
    #: The direct NLP did not converge.
    NLP_FAILED = "nlp_failed"


@dataclasses.dataclass(frozen=True)
class DurationTry:
    """One TPBVP solve of a minimum-time search.

    Attributes:
        tf: The duration tried [s].
        feasible: Whether the payload makes the move in it.
        status: The solver's status name, or ``TENSION_VIOLATED``.
        message: Why it failed (or the solver's message).
        nodes: Final mesh size.
        evaluations: Work of the solve [node evaluations].
        wall_time_s: Solve time [s] (informative only).
    """

    tf: float
    feasible: bool
    status: str
    message: str
    nodes: int
    evaluations: int
    wall_time_s: float


@dataclasses.dataclass(frozen=True)
class MinTimeResult:
    """The minimum duration of one move at one payload, by either method.

    Attributes:
        method: ``"bisect"`` (indirect) or ``"direct"``.
        model: ``"rigid"`` or ``"flexible"``.
        stiffness: K [N m/rad] (None for rigid).
        boundary: ``"rest"`` or ``"hold"``.
        payload: m_p [kg].
        tf: The shortest feasible duration found [s] (nan if none).
        lower: The longest infeasible duration found [s] (nan if none; direct: nan).
        success: The minimum is bracketed to the tolerance (direct: the NLP converged).
        status: How the search ended.
        message: The outcome in words.
        tries: Every duration tried, in order (none for the direct method).
        best: The path at ``tf`` (None if none).
        wall_time_s: Total time [s].
        require_tension: Whether the tensions had to stay within their bounds.
    """

    method: str
    model: str
    stiffness: float | None
    boundary: str
    payload: float
    tf: float
    lower: float
    success: bool
    status: MinTimeStatus
    message: str
    tries: tuple[DurationTry, ...]
    best: TrajectoryResult | None
    wall_time_s: float
    require_tension: bool = True

    def summary(self) -> dict:
        """JSON-serialisable summary (without the path)."""
        return {"method": self.method, "model": self.model, "stiffness": self.stiffness, "boundary": self.boundary,
                "payload_kg": self.payload, "tf_s": self.tf, "lower_s": self.lower, "success": self.success,
                "search_status": self.status.name, "message": self.message, "wall_time_s": self.wall_time_s,
                "tension_definition": "tension" if self.require_tension else "torque-only",
                "tries": [dataclasses.asdict(t) for t in self.tries]}


def min_time(robot, kind: str, payload: float, *, stiffness=None, boundary: str = "rest", tf0: float | None = None,
             tol: float = 0.005, options: TPBVPOptions | None = None,
             progress: Callable[[str], None] | None = None, adaptive_limit: float | None = 10.0,
             min_evaluations: int = 100_000, solve: Callable | None = None,
             seed: Callable[[float], TrajectoryResult | None] | None = None) -> MinTimeResult:
    """The shortest duration of the robot's move at ``payload``, by bisection on tf (indirect).

    Args:
        robot: The robot (its task's X0, Xf).
        kind: ``"rigid"`` or ``"flexible"``.
        payload: m_p [kg].
        stiffness: K [N m/rad] (flexible; default the robot file's).
        boundary: ``"rest"`` or ``"hold"``.
        tf0: The first duration tried [s] (default the task's).
        tol: Width of the final bracket [s].
        options: TPBVP options (its ``tension`` decides whether the tensions must stay in bounds).
        progress: Message sink.
        adaptive_limit, min_evaluations: Cap each try's work at ``adaptive_limit`` times the
            most work of a feasible try so far, at least ``min_evaluations`` (as the DLCC
            search, :class:`.dlcc.PayloadSearch`); a capped try counts as infeasible, so the
            minimum found is never too short. None: only ``options.max_evaluations``.
        solve: ``solve(tf, guess, max_evaluations) -> TrajectoryResult``, a stand-in for the
            TPBVP solve at duration tf (tests); default the solver of ``kind`` on
            ``robot.with_duration(tf)``.
        seed: ``tf [s] -> warm start`` (None, one, or an iterable of them, asked for one at a
            time) for a try that failed from its neighbour and from the quintic: solved once
            more from each until one is feasible, e.g. the direct minimum-effort path at
            that duration (:func:`direct_seeder`), whose costates come from its multipliers. Near
            the minimum time of a soft drive the stretched neighbours and the quintic do not
            converge where the move is feasible (K = 20 N m/rad at 13 kg). After a try that
            only its seed made feasible, the next try starts from its seed, and from its
            neighbour (and the quintic) only if that fails: the same starts, cheaper in that order.

    Returns:
        A :class:`MinTimeResult`.

    Raises:
        ParameterError: A bad ``kind``, ``boundary``, ``payload``, ``tf0`` or ``tol``.
    """
    kind = drive_kind(kind).value
    boundary = parse_boundary(boundary).value
    for name, v in (("payload", payload), ("tol", tol)) + ((("tf0", tf0),) if tf0 is not None else ()):
        if not (np.isfinite(v) and v >= 0 and (name != "tol" or v > 0) and (name != "tf0" or v > 0)):
            raise ParameterError(f"{name} must be a finite number > 0 (payload >= 0), got {v!r}", value=v, name=name)
    options = options or TPBVPOptions()
    say = progress or (lambda m: None)
    m = robot.kinematics.nx
    t_start = time.perf_counter()
    K = robot.drives.array("stiffness") if stiffness is None and kind == "flexible" else stiffness
    label = f"{kind}{'' if kind == 'rigid' else f' K={float(np.atleast_1d(K)[0]):g}'} {boundary} {payload:g} kg"

    def default_solve(tf, guess, limit):
        solver = TPBVPSolver(robot.with_duration(tf), kind, options)
        if guess is not None and guess.method == "direct" and np.isclose(guess.t[-1], tf, rtol=1e-12):  # a seed: as it is
            return solver.solve(payload, K, boundary, guess, max_evaluations=limit)
        warm = None if guess is None or boundary == "hold" else rescaled(guess, tf, m)
        res = solver.solve(payload, K, boundary, warm, max_evaluations=limit)
        if not res.success and warm is not None:  # the stretched neighbour did not serve: from the quintic
            res = solver.solve(payload, K, boundary, None, max_evaluations=limit)
        return res

    def work_limit():
        done = [t.evaluations for t in tries if t.feasible and t.evaluations > 0]
        if adaptive_limit is None or not done:
            return options.max_evaluations
        lim = max(min_evaluations, int(adaptive_limit * max(done)))
        return lim if options.max_evaluations is None else min(options.max_evaluations, lim)

    solve = solve or default_solve
    tries: list[DurationTry] = []
    feasible: dict[float, TrajectoryResult] = {}
    last_seeded = False  # whether only its seed made the last feasible try so

    def attempt(tf: float) -> bool:
        nonlocal last_seeded
        near = min(feasible, key=lambda t: abs(t - tf), default=None)
        t0 = time.perf_counter()
        # once the neighbour and the quintic have failed where the seed served, the next try
        # starts from its seed (the same starts, in another order: the same outcome whichever
        # certifies the try; K = 20 at 13 kg needed the seed at every try below 0.72 s)
        seed_first = seed is not None and last_seeded

        def candidates():
            """(warm start, work cap, is a seed), in the order they are tried, computed lazily."""
            seeds = _starts(seed(tf)) if seed_first else None  # (none below the direct minimum)
            if seeds is not None:
                first = next(seeds, None)
                if first is not None:
                    yield first, options.max_evaluations, True
            yield feasible.get(near), work_limit(), False
            if seed is not None:  # a seed's own cap: its neighbour's work says little
                yield from ((s, options.max_evaluations, True) for s in (seeds or _starts(seed(tf))))

        status = ""
        for k, (guess, cap, from_seed) in enumerate(candidates()):
            if k:
                say(f"[mintime {label}] tf = {tf:.4g} s failed ({status}): once more from a seed there")
            elif from_seed:
                say(f"[mintime {label}] tf = {tf:.4g} s from a seed first (the last try needed one)")
            res = solve(tf, guess, cap)
            ok, status, message = feasibility(res, options.tension)
            if ok:
                break
        tries.append(DurationTry(tf=float(tf), feasible=ok, status=status, message=message, nodes=int(res.t.size),
                                 evaluations=int(res.stats.get("node_evaluations", 0)),
                                 wall_time_s=time.perf_counter() - t0))
        say(f"[mintime {label}] try {len(tries)}: tf = {tf:.4g} s {'feasible' if ok else 'infeasible (' + status + ')'}"
            f" ({res.t.size} nodes)")
        if ok:
            feasible[float(tf)] = res
            last_seeded = from_seed
        return ok

    tf = float(robot.task.tf if tf0 is None else tf0)
    lo, hi = float("nan"), float("nan")
    if attempt(tf):
        hi = tf
        for _ in range(MAX_STEPS):
            tf *= STEP_FACTOR
            if not attempt(tf):
                lo = tf
                break
            hi = tf
    else:
        lo = tf
        for _ in range(MAX_STEPS):
            tf /= STEP_FACTOR
            if attempt(tf):
                hi = tf
                break
            lo = tf
    if np.isnan(hi) or np.isnan(lo):
        status = MinTimeStatus.NO_FEASIBLE_DURATION if np.isnan(hi) else MinTimeStatus.NO_INFEASIBLE_DURATION
        message = (f"no duration up to {lo:.4g} s is feasible at {payload:g} kg: the payload is beyond the move's "
                   "reach at any duration tried (compare the static capacity)" if np.isnan(hi) else
                   f"every duration down to {hi:.4g} s is feasible; pass a smaller tf0")
        return MinTimeResult(method="bisect", model=kind, stiffness=None if kind == "rigid" else float(
            np.atleast_1d(K)[0]), boundary=boundary, payload=float(payload), tf=hi, lower=lo, success=False,
            status=status, message=message, tries=tuple(tries), best=feasible.get(hi),
            wall_time_s=time.perf_counter() - t_start, require_tension=options.tension)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if attempt(mid):
            hi = mid
        else:
            lo = mid
    return MinTimeResult(method="bisect", model=kind, stiffness=None if kind == "rigid" else float(np.atleast_1d(K)[0]),
                         boundary=boundary, payload=float(payload), tf=hi, lower=lo, success=True,
                         status=MinTimeStatus.BRACKETED,
                         message=f"minimum time {hi:.4g} s at {payload:g} kg: {lo:.4g} s is infeasible "
                                 f"({next(t for t in tries if t.tf == lo).status})",
                         tries=tuple(tries), best=feasible[hi], wall_time_s=time.perf_counter() - t_start,
                         require_tension=options.tension)


def _starts(seeds) -> Iterator[TrajectoryResult]:
    """The warm starts a ``seed`` callable gave: None (none), one result, or an iterable of them
    (consumed lazily, so that a later one is computed only if the earlier ones fail)."""
    if seeds is None:
        return iter(())
    if isinstance(seeds, TrajectoryResult):
        return iter((seeds,))
    return iter(seeds)


def direct_seeder(robot, kind: str, payload: float, optimum: TrajectoryResult, *, stiffness=None,
                  boundary: str = "rest", N: int = 40, require_tension: bool = True,
                  progress: Callable[[str], None] | None = None) -> Callable[[float], Iterator[TrajectoryResult]]:
    """Seeds of the indirect search (:func:`min_time`'s ``seed``) from the direct minimum time.

    Args:
        robot, kind, payload, stiffness, boundary, N, require_tension: As in :func:`direct_min_time`.
        optimum: The direct minimum-time path (:attr:`MinTimeResult.best` of :func:`direct_min_time`).
        progress: Message sink, or None.

    Returns:
        ``seed(tf [s])``: an iterator of the direct minimum-effort paths at duration tf, with
        their multipliers' costates, computed as they are asked for: started from ``optimum``
        stretched to tf (:func:`.guesses.rescaled`), then from the NLP's own default guess
        (the NLP is not convex, and the TPBVP does not end alike from the two: at K = 20,
        13 kg and 0.68 s from the first a cable stayed 0.41 N below its bound, from the
        second it converged with every tension in bounds). Empty below the direct minimum (no path exists there
        for the NLP); a start where IPOPT fails is left out.
    """
    from .direct import solve_direct

    say = progress or (lambda msg: None)
    shortest = float(optimum.t[-1])
    m = robot.kinematics.nx

    def seed(tf: float) -> Iterator[TrajectoryResult]:
        if tf < shortest:
            return
        for guess, what in ((rescaled(optimum, tf, m), "from the stretched minimum"), (None, "from its default guess")):
            s = solve_direct(robot.with_duration(tf), kind, payload=payload, stiffness=stiffness, boundary=boundary,
                             N=N, guess=guess, require_tension=require_tension)
            say(f"[direct {kind} {boundary}] seed at tf = {tf:.4g} s {what}: {s.status.name} "
                f"({s.stats['wall_time_s']:.1f} s)")
            if s.success:
                yield s

    return seed


def direct_min_time(robot, kind: str, payload: float, *, stiffness=None, boundary: str = "rest", N: int = 40,
                    require_tension: bool = True, guess: TrajectoryResult | None = None,
                    progress: Callable[[str], None] | None = None) -> MinTimeResult:
    """The shortest duration by the direct method: tf an unknown of the NLP, started at the
    task's duration (:func:`.direct.solve_direct`, ``problem="minimum_time"``).

    Returns:
        A :class:`MinTimeResult` (``OPTIMUM`` or ``NLP_FAILED``; no tries, no bracket).
    """
    from .direct import solve_direct

    t0 = time.perf_counter()
    res = solve_direct(robot, kind, problem="minimum_time", payload=payload, stiffness=stiffness, boundary=boundary,
                       N=N, require_tension=require_tension, guess=guess, progress=progress)
    ok = bool(res.success)
    return MinTimeResult(method="direct", model=res.model, stiffness=res.stiffness, boundary=boundary,
                         payload=float(payload), tf=float(res.stats["tf_s"]) if ok else float("nan"),
                         lower=float("nan"), success=ok, status=MinTimeStatus.OPTIMUM if ok else MinTimeStatus.NLP_FAILED,
                         message=res.message, tries=(), best=res if ok else None,
                         wall_time_s=time.perf_counter() - t0, require_tension=require_tension)
