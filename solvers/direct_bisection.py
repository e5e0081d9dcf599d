"""The direct DLCC on one grid by bisection of minimum-effort NLPs (docs/model.md section 6).

The max-payload NLP of :func:`cable_robot.solvers.direct.solve_direct` makes the payload a
decision variable. On the grids finer than N = 40 a flexible drive's NLP crawls: at
tf = 0.6 s and K = 20 N m/rad, warm-started from the N = 40 optimum (7.102 kg), IPOPT ran
its 1,500 iterations at N = 80 with the Hessian regularised at almost every one, its payload
rising by about 0.005 kg per iteration (6.98 kg after 331 s; 7.014 kg with a limited-memory
Hessian after 600 iterations, still rising). Without the tension bounds it crawled too. The
minimum-effort NLP at a fixed payload is well posed on the same grid: 32-35 iterations and
3-4 s at 6.9, 7.0 and 7.05 kg, and IPOPT reported the problem infeasible at 7.1 and
7.15 kg (174 and 183 iterations, about 17 s).

:func:`max_payload_bisected` therefore brackets the DLCC of one grid by payloads whose
minimum-effort NLP converges (feasible) or does not (infeasible, or stopped at IPOPT's
iteration cap: not known to be feasible), each warm-started from the heaviest feasible path
so far, as the indirect search brackets its TPBVPs. A payload counts as carried only by a
converged NLP with the same bounds, so the lower end is a direct DLCC in the same sense as
the max-payload NLP's optimum; it is a lower bound where IPOPT fails at a feasible payload.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

from ..errors import ParameterError
from .result import TrajectoryResult

#: The first step from the start payload, relative to it [-]: the coarser grid's DLCC is
#: usually within 1 % of the finer one's (K = 20 N m/rad at tf = 0.6 s: 7.102 kg at N = 40,
#: between 7.05 and 7.1 kg at N = 80 and 160).
FIRST_STEP = 0.005

#: Steps before the search gives up finding a feasible (or an infeasible) payload; each step
#: doubles the last.
MAX_STEPS = 6


def max_payload_bisected(robot, kind: str, *, start: TrajectoryResult, N: int, stiffness=None,
                         boundary: str = "rest", require_tension: bool = False, resolution: float = 5e-4,
                         ipopt_options: dict | None = None, progress: Callable[[str], None] | None = None,
                         stop: Callable[[], bool] | None = None) -> TrajectoryResult:
    """The direct DLCC on N intervals, bracketed by minimum-effort NLPs.

    From ``start.payload`` the payload steps up (or, if that payload fails, down) by
    :data:`FIRST_STEP` of it, doubling, until the other end of a bracket is found, then the
    bracket is bisected until it is narrower than ``resolution`` times the start payload.

    Args:
        robot, kind, stiffness, boundary, require_tension, ipopt_options: As in
            :func:`cable_robot.solvers.direct.solve_direct`.
        start: A direct path of this model (usually a coarser grid's max-payload optimum):
            the first payload tried and the first warm start.
        N: Collocation intervals of this grid.
        resolution: The bracket's final width, relative to ``start.payload`` [-] (> 0).
        progress: Message sink, one line per NLP, or None.
        stop: Polled after every NLP; True ends the bisection there (a Ctrl-C that IPOPT
            turned into a failed solve is no infeasible payload), with what is known so far
            and ``stats["interrupted"]`` True.

    Returns:
        The minimum-effort path at the bracket's lower end (a :class:`TrajectoryResult`
        whose ``payload`` is the DLCC of this grid), with ``stats["problem"]`` set to
        ``"max_payload"``, ``stats["dlcc_method"]`` ``"bisection"``,
        ``stats["dlcc_bracket_kg"]`` (lower, upper; upper None if no heavier payload failed
        within :data:`MAX_STEPS` steps), ``stats["bisection"]`` (payload [kg], feasible, IPOPT
        status, iterations, wall time [s] of each NLP), ``stats["iterations"]`` (their sum)
        and ``stats["wall_time_s"]`` (all of them). If no payload converged, the last failed
        NLP's result with ``success`` False and the lower end None.

    Raises:
        ParameterError: ``resolution`` not > 0, or a ``start`` without a positive payload.
    """
    from .direct import solve_direct

    if not resolution > 0:
        raise ParameterError(f"resolution must be > 0, got {resolution!r}", value=resolution, name="resolution")
    if not start.payload > 0:
        raise ParameterError(f"start needs a positive payload [kg], got {start.payload!r}", value=start.payload,
                             name="start")
    say = progress or (lambda msg: None)
    t0 = time.perf_counter()
    width = resolution * start.payload
    tries: list[dict] = []

    def attempt(m: float, guess: TrajectoryResult) -> TrajectoryResult:
        r = solve_direct(robot, kind, payload=m, stiffness=stiffness, boundary=boundary, N=N,
                         require_tension=require_tension, guess=guess, ipopt_options=ipopt_options)
        tries.append({"payload_kg": m, "feasible": bool(r.success), "ipopt_status": r.stats.get("ipopt_status"),
                      "iterations": r.stats.get("iterations"), "wall_time_s": r.stats.get("wall_time_s")})
        say(f"[direct {kind} {boundary}] N = {N}: {m:.4f} kg {'carried' if r.success else 'not carried'} "
            f"({r.stats.get('ipopt_status')}, {r.stats.get('iterations')} iterations)")
        state["last"] = r
        state["stopped"] = stop is not None and bool(stop())
        return r

    state = {"lo": None, "hi": None, "best": None, "last": None, "stopped": False}
    _bracket(attempt, start, float(start.payload), FIRST_STEP * start.payload, width, state)
    interrupted = state["stopped"]
    lo, hi, best = state["lo"], state["hi"], state["best"]
    res = best if best is not None else state["last"]
    ok = best is not None
    return dataclasses.replace(res, stats=dict(res.stats, problem="max_payload", dlcc_method="bisection",
                                               dlcc_bracket_kg=(lo, hi), bisection=tries, interrupted=interrupted,
                                               iterations=sum(t["iterations"] or 0 for t in tries),
                                               wall_time_s=time.perf_counter() - t0),
                               success=ok and res.success)


def _bracket(attempt: Callable[[float, TrajectoryResult], TrajectoryResult], start: TrajectoryResult, m: float,
             step: float, width: float, state: dict) -> None:
    """The steps and the bisection of :func:`max_payload_bisected`, recording the bracket's
    ends and the heaviest feasible path in ``state`` as they are found, and ending after the
    first NLP at which ``state["stopped"]`` is set (an interrupted search keeps what it found;
    the failed NLP of a Ctrl-C bounds nothing)."""
    r = attempt(m, start)
    if state["stopped"]:
        if r.success:
            state.update(lo=m, best=r)
        return
    if r.success:
        state.update(lo=m, best=r)
        for _ in range(MAX_STEPS):  # up until a payload fails
            lo = state["lo"]
            r = attempt(lo + step, state["best"])
            if state["stopped"] and not r.success:
                return
            if not r.success:
                state["hi"] = lo + step
                break
            state.update(lo=lo + step, best=r)
            if state["stopped"]:
                return
            step *= 2
    else:
        state["hi"] = m
        for _ in range(MAX_STEPS):  # down until a payload holds
            m = state["hi"] - step
            if m <= 0:
                break
            r = attempt(m, start)
            if state["stopped"] and not r.success:
                return
            if r.success:
                state.update(lo=m, best=r)
                break
            state["hi"] = m
            step *= 2
    if state["best"] is None or state["stopped"]:
        return
    while state["hi"] is not None and state["hi"] - state["lo"] > width:
        mid = 0.5 * (state["lo"] + state["hi"])
        r = attempt(mid, state["best"])
        if r.success:
            state.update(lo=mid, best=r)
        elif not state["stopped"]:
            state["hi"] = mid
        if state["stopped"]:
            return
