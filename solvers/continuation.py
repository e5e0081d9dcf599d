"""Continuation in payload and stiffness for the TPBVP (docs/model.md section 6).

A warm start from a converged neighbour usually converges in one jump. When it does not,
:func:`solve_continued` walks the straight line from the neighbour's (m_p, K) to the
target in steps that grow after a success and halve after a failure.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .result import SolveStatus, TrajectoryResult


def solve_continued(solver, payload: float, stiffness=None, boundary: str = "rest",
                    guess: TrajectoryResult | None = None, *, max_solves: int = 12,
                    min_step: float = 1.0 / 64, max_evaluations: int | None = None,
                    work_budget: int | None = None, time_limit: float | None = None) -> TrajectoryResult:
    """Solve, and if the direct jump from ``guess`` fails, continue in payload and stiffness.

    The parameters move along the straight line from the guess's (m_p, K) to the
    target; each successful step warm-starts the next and grows the step by 1.5, a
    failed step halves it. The returned result is the target's; on failure its
    message says where the continuation stalled. Every decision depends only on
    solver outcomes and work counts, never on time, except that a step that reaches
    the safety-net ``time_limit`` ends the continuation with ``TIME_LIMIT``.

    Args:
        solver: The :class:`~cable_robot.solvers.tpbvp.TPBVPSolver` of the model.
        payload: Target m_p [kg].
        stiffness: Target K [N m/rad] (flexible).
        boundary: ``"rest"`` or ``"hold"``.
        guess: A converged result of the same model (rigid seeds flexible too).
        max_solves: Cap on TPBVP solves.
        min_step: Smallest step, as a fraction of the distance to the target.
        max_evaluations: Work cap of each solve [node evaluations]; None: the options'.
        work_budget: Work of the whole continuation [node evaluations]; no new step
            starts after it. None: only ``max_solves`` and ``min_step`` bound it.
        time_limit: Safety-net CPU-time limit of each solve [s]; None: the options'.

    Returns:
        The target's result; ``stats["node_evaluations"]`` is the whole
        continuation's work.
    """
    first = solver.solve(payload, stiffness, boundary, guess, max_evaluations=max_evaluations,
                       time_limit=time_limit)
    work = int(first.stats.get("node_evaluations", 0))
    if first.success or guess is None or not guess.success or first.status is SolveStatus.TIME_LIMIT:
        return first
    K1 = float(np.atleast_1d(solver.robot.drives.array("stiffness") if stiffness is None else stiffness)[0])
    m0 = guess.payload
    K0 = guess.stiffness if (guess.stiffness is not None and guess.model == solver.kind) else K1
    cur, a, step, solves, last = guess, 0.0, 0.5, 1, first
    path = []
    while (a < 1.0 and solves < max_solves and step >= min_step
           and (work_budget is None or work < work_budget)):
        b = min(1.0, a + step)
        m, K = m0 + b * (payload - m0), K0 + b * (K1 - K0)
        res = solver.solve(m, K, boundary, cur, max_evaluations=max_evaluations, time_limit=time_limit)
        solves += 1
        work += int(res.stats.get("node_evaluations", 0))
        path.append((round(m, 6), round(K, 6), res.success))
        solver.progress(f"[{solver.kind} continuation] m_p={m:.4g} kg K={K:.4g}: "
                      f"{'ok' if res.success else res.status.name}")
        last = res
        if res.success:
            cur, a, step = res, b, step * 1.5
        elif res.status is SolveStatus.TIME_LIMIT:
            break
        else:
            step /= 2
    stats = dict(last.stats)
    stats["continuation_path"] = path
    stats["continuation_solves"] = solves
    stats["node_evaluations"] = work
    if a >= 1.0:
        return dataclasses.replace(last, stats=stats)
    k_txt = (lambda K: f", K={K:.4g}") if solver.kind == "flexible" else (lambda K: "")
    msg = (f"continuation from m_p={m0:g} kg{k_txt(K0)} stalled at m_p={m0 + a * (payload - m0):.4g} kg"
           f"{k_txt(K0 + a * (K1 - K0))} after {solves} solves: {last.message}")
    status = SolveStatus.TIME_LIMIT if last.status is SolveStatus.TIME_LIMIT else first.status
    return dataclasses.replace(first, success=False, status=status, message=msg, stats=stats)
