"""The native back end of the TPBVP: :func:`cable_robot.solvers.bvp.collocation.solve_collocation`.

:func:`run` has the signature and the result type of :func:`cable_robot.solvers.bvp.scipy_backend.run`
(:class:`~cable_robot.solvers.bvp.outcome.BVPOutcome`), so the TPBVP solver takes either. The right-hand side and its Jacobian come from a
:class:`~cable_robot.solvers.evaluator.MeshEvaluator` over all nodes (and midpoints) in
one call; the end conditions x(0) = x0, x(tf) = xf are separated, which is what makes
the Newton matrix almost block diagonal (a NaN in x0 or xf frees that state at that end:
its costate is zero there instead, :func:`end_conditions`). Every model evaluation is charged to the
solve's :class:`~cable_robot.solvers.bvp.budget.Meter`; a cap ends the run with the last
iterate and the status WORK_LIMIT or TIME_LIMIT.
"""

from __future__ import annotations

import warnings

import numpy as np

from .budget import Meter, charged
from .outcome import BVPOutcome, BVPStatus
from .collocation import CollocationOptions, CollocationResult, solve_collocation


def end_conditions(x_end: np.ndarray, ny: int):
    """The condition y[:nx] = x_end on one end of y = [x; psi], with its constant Jacobian.

    A NaN entry of ``x_end`` leaves that state free at this end: its row is the natural
    condition psi_i = 0 (its costate vanishes) instead.
    """
    nx = x_end.size
    ns = ny // 2
    free = np.isnan(x_end)
    E = np.zeros((nx, ny))
    E[np.flatnonzero(~free), np.flatnonzero(~free)] = 1.0
    E[np.flatnonzero(free), ns + np.flatnonzero(free)] = 1.0
    target = np.where(free, 0.0, x_end)
    return lambda y_end: (E @ y_end - target, E)


def run(ev, p: np.ndarray, t: np.ndarray, y: np.ndarray, x0: np.ndarray, xf: np.ndarray, *, tol: float,
        bc_tol: float, max_nodes: int, meter: Meter, progress=None, remove_nodes: bool = True) -> BVPOutcome:
    """One native collocation run of the system of ``ev`` at parameters ``p``, charged to ``meter``.

    Args:
        ev: The mesh evaluator of the Hamiltonian system.
        p: Packed runtime parameters.
        t, y: The starting mesh [s] and values.
        x0, xf: End states.
        tol, bc_tol, max_nodes: Residual tolerance, boundary tolerance and node cap.
        meter: The account of the solve this run belongs to.
        progress: Sink for one line per mesh pass, or None.
        remove_nodes: Whether the mesh control may remove nodes (``CollocationOptions.remove_ratio``;
            False: 0). A stiff drive's solve keeps them: its removals and refinements
            cycled without converging (docs/model.md §4.2).

    Returns:
        The :class:`~cable_robot.solvers.bvp.outcome.BVPOutcome` (OUT_OF_MEMORY if the factors
        do not fit in memory), with the collocation solver's C¹ interpolant.
    """
    bound = ev.at(p)
    ny = y.shape[0]

    fun, jac = charged(bound.fun, meter), charged(bound.fun_jac, meter)
    options = CollocationOptions(tol=tol, bc_tol=bc_tol, max_nodes=max_nodes,
                                 **({} if remove_nodes else {"remove_ratio": 0.0}))
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            res = solve_collocation(fun, jac, end_conditions(np.asarray(x0, float), ny),
                                    end_conditions(np.asarray(xf, float), ny), t, y, options, progress)
        except MemoryError:
            return BVPOutcome(x=t, y=y, status=BVPStatus.OUT_OF_MEMORY, niter=0,
                              rms_residuals=np.full(t.size - 1, np.inf),
                              message=f"the collocation factors do not fit in memory at up to {max_nodes} "
                                      "nodes; lower max_nodes")
    message = res.message
    if res.status is BVPStatus.WORK_LIMIT:
        message = (f"work cap of {meter.max_evaluations} node evaluations reached inside the collocation solver "
                   "(max_evaluations)")
    elif res.status is BVPStatus.TIME_LIMIT:
        message = (f"time limit {meter.time_limit:g} s reached inside the collocation solver (the safety net "
                   "time_limit; raise or remove it)")
    return outcome(res, message)


def outcome(res: CollocationResult, message: str | None = None) -> BVPOutcome:
    """The :class:`BVPOutcome` of a collocation run (its interpolant built only when called)."""
    return BVPOutcome(x=res.x, y=res.y, status=BVPStatus(res.status), message=res.message if message is None else message,
                      niter=res.niter, rms_residuals=res.rms_residuals, interpolant=lambda s: res.sol(s))
