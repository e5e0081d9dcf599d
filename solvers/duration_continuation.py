"""Continuation in the move's duration: a short move reached from a longer one.

The cold start of the indirect method is the quintic rest-to-rest path with zero costates
(:func:`.guesses.quintic_guess`). On a short move it is too far from the optimum: on the
bundled robot at tf = 0.6 s the rigid solve from it diverges at every payload, 0 kg
included, where the same solve at tf = 0.8 s converges. The optimum itself changes
smoothly with the duration, so :func:`continue_in_duration`

1. solves from the quintic at longer durations, ``duration_growth`` times longer each
   (at most ``duration_rungs`` of them), until one converges; if none does and the failed
   solve's first stage was the unconstrained one, then at as many shorter ones: a long move
   fails there too (the rigid 13 kg solve at tf = 20 s diverged on its first mesh, from the
   quintic and at 30, 45 and 67.5 s, and converges from 13.3 s);
2. walks back to the move's own duration, each solve warm-started by its neighbour
   stretched in time (:func:`.guesses.rescaled`): the whole way at once, and where a step
   fails, half of it (in log tf), at most :data:`MAX_FAILED_STEPS` failures in all.

Each of these solves may use :data:`STEP_SHARE` of the solve's work cap (of what is left of
it), so that a step too long for its neighbour leaves work for the halved ones. The
flexible model's solves start, as its cold solve does, from the rigid path at the same
payload and duration.

"Converges" is the collocation's verdict (a path whose tension or accuracy check fails is a
good neighbour all the same); every solve is charged to the one work account of the solve
that asked, so the outcome is the same on every machine.
"""

from __future__ import annotations

import math
import time

from .bvp.budget import Meter
from .result import SolveStatus, TrajectoryResult
from .guesses import rescaled

#: Statuses of a solve whose collocation did not converge: the only ones worth a longer duration.
NOT_CONVERGED = frozenset({SolveStatus.SINGULAR_JACOBIAN, SolveStatus.TOLERANCE_NOT_MET, SolveStatus.MAX_NODES})

#: Failed steps back to the move's duration before the continuation gives up.
MAX_FAILED_STEPS = 4

#: The share of the solve's work cap one solve of the continuation may use (of what is left).
STEP_SHARE = 0.25


def _share(meter: Meter, share: float) -> Meter:
    """A meter for one solve of the continuation: ``share`` of the parent's work cap, at most
    what is left of it, and what is left of its time limit."""
    cap = None if meter.max_evaluations is None else max(
        1, min(int(share * meter.max_evaluations), meter.max_evaluations - meter.evaluations))
    left = None if meter.time_limit is None else max(1e-9, meter.time_limit - meter.cpu_seconds())
    return Meter(max_evaluations=cap, time_limit=left)


def _unconstrained_failed(first: TrajectoryResult) -> bool:
    """Whether the failed solve's first stage was the one without the bounds (from the
    quintic): then a long move may be what stops it (the rigid solve at tf = 20 s diverged
    on its 51 nodes, where tf = 12 s converges), so shorter durations are tried after the
    longer ones."""
    stages = first.stats.get("stages") or []
    return bool(stages) and stages[0].get("bounds_on") == 0.0 and stages[0].get("status") != 0


def continue_in_duration(solver, payload: float, first: TrajectoryResult, meter: Meter,
                         stiffness=None) -> TrajectoryResult:
    """The ``rest`` solve of ``payload`` [kg] whose start from the quintic (``first``; for the
    flexible model, from the rigid path at the same payload) did not converge, continued from
    longer durations.

    Args:
        solver: The :class:`~.tpbvp.TPBVPSolver`; its ``_solve(payload, stiffness,
            boundary, guess, meter, tf=)`` is called, ``tf`` [s] the duration of a cold solve.
        payload: m_p [kg].
        first: The failed solve at the move's duration.
        meter: The work account of the whole solve.
        stiffness: K [N m/rad] of a flexible solve (None: the robot file's).

    Returns:
        The solve at the move's duration from its nearest converged neighbour, with
        ``stats["duration_continuation"]``: the durations tried [s] and their statuses; or
        ``first`` (with that record) if no longer duration converged.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    o = solver.options
    tf = float(solver.robot.task.tf)
    tried: list[dict] = []

    def record(res: TrajectoryResult, duration: float, cold: bool) -> TrajectoryResult:
        tried.append({"tf_s": duration, "cold": cold, "status": res.status.name,
                      "node_evaluations": int(meter.evaluations)})
        solver.progress(f"[{solver.kind} m_p={payload:g} kg] duration continuation: tf = {duration:.4g} s "
                        f"{'from the quintic' if cold else 'from its neighbour'}: {res.status.name}")
        return res

    def step(guess: TrajectoryResult | None, duration: float) -> TrajectoryResult:
        """One solve on a share of what is left of the work cap (a step too long for its
        neighbour must not spend the budget of the halved steps after it)."""
        sub = _share(meter, STEP_SHARE)
        try:
            return solver._solve(payload, stiffness, "rest", guess, sub, tf=None if guess is not None else duration)
        finally:
            meter.evaluations += sub.evaluations

    anchor = None
    # longer durations first; shorter ones only after them, and only where the unconstrained
    # stage failed (deciding the direction by that alone sent the rigid seed of a K = 200,
    # tf = 0.8 s search at 19.04 kg the wrong way: its unconstrained stage fails too)
    signs = (1, -1) if _unconstrained_failed(first) else (1,)
    for sign in signs:
        for k in range(1, o.duration_rungs + 1):
            if meter.exhausted:
                break
            duration = tf * o.duration_growth ** (sign * k)
            res = record(step(None, duration), duration, True)
            if res.converged:
                anchor = res
                break
        if anchor is not None:
            break
    out = first
    if anchor is not None:
        failures, target = 0, tf
        while not meter.exhausted:
            at = float(anchor.t[-1])
            res = record(step(rescaled(anchor, target, solver.robot.kinematics.nx), target), target, False)
            if res.converged:
                if target == tf:
                    out = res
                    break
                anchor, target = res, tf
                continue
            failures += 1
            if failures >= MAX_FAILED_STEPS:  # the first solve's failure stands
                break
            target = math.sqrt(at * target)  # half the step, in log tf
    out.stats["duration_continuation"] = tried
    # the times of the whole solve: the failed first one and everything since
    out.stats["wall_time_s"] = float(first.stats.get("wall_time_s", 0.0)) + time.perf_counter() - t0
    out.stats["cpu_time_s"] = float(first.stats.get("cpu_time_s", 0.0)) + time.process_time() - c0
    out.stats["node_evaluations"] = int(meter.evaluations)
    out.stats["max_evaluations"] = meter.max_evaluations
    return out
