"""The ``scipy.integrate.solve_bvp`` back end of the TPBVP, with work caps and memory guard.

:func:`run` solves one stage of the Hamiltonian TPBVP on a mesh: the right-hand side and
its Jacobian come from a :class:`~cable_robot.solvers.evaluator.MeshEvaluator` over all
nodes at once, the boundary conditions are x(0) = x0, x(tf) = xf with constant
Jacobians (:func:`endpoint_conditions`). solve_bvp cannot be interrupted, so every model
evaluation is charged to a :class:`~cable_robot.solvers.bvp.budget.Meter`; a run past a cap,
or one whose sparse LU runs out of memory, comes back as a failed solution on its
starting mesh (a :class:`~cable_robot.solvers.bvp.outcome.BVPOutcome` that says so) instead of
an exception.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.integrate import solve_bvp

from .budget import Meter, TimeLimitReached, WorkLimitReached, charged
from .outcome import BVPOutcome, BVPStatus

def endpoint_conditions(x0: np.ndarray, xf: np.ndarray):
    """Boundary conditions x(0) = x0, x(tf) = xf on y = [x; psi] and their constant Jacobians
    (a NaN entry frees that state at that end: its costate is zero there, as in
    :func:`cable_robot.solvers.bvp.native.end_conditions`).

    Returns:
        ``(bc, bc_jac)`` in the form ``scipy.integrate.solve_bvp`` takes.
    """
    from .native import end_conditions

    nx = x0.size
    ny = 2 * nx
    ca, cb = end_conditions(np.asarray(x0, float), ny), end_conditions(np.asarray(xf, float), ny)
    Ia = np.zeros((ny, ny))
    Ia[:nx] = ca(np.zeros(ny))[1]
    Ib = np.zeros((ny, ny))
    Ib[nx:] = cb(np.zeros(ny))[1]

    def bc(ya, yb):
        return np.r_[ca(ya)[0], cb(yb)[0]]

    return bc, lambda ya, yb: (Ia, Ib)


def run(ev, p: np.ndarray, t: np.ndarray, y: np.ndarray, x0: np.ndarray, xf: np.ndarray, *, tol: float,
        bc_tol: float, max_nodes: int, meter: Meter, remove_nodes: bool = True) -> BVPOutcome:
    """One solve_bvp run of the system of ``ev`` at parameters ``p``, charged to ``meter``.

    Args:
        ev: The mesh evaluator of the Hamiltonian system.
        p: Packed runtime parameters.
        t, y: The starting mesh [s] and values.
        x0, xf: End states.
        tol, bc_tol, max_nodes: solve_bvp's residual tolerance, boundary tolerance and node cap.
        meter: The account of the solve this run belongs to.
        remove_nodes: Accepted for the native back end's signature; solve_bvp never removes nodes.

    Returns:
        The :class:`~cable_robot.solvers.bvp.outcome.BVPOutcome` of solve_bvp's result (with
        its interpolant), or of a run abandoned at the starting mesh: WORK_LIMIT past the
        work cap, TIME_LIMIT past the time limit, OUT_OF_MEMORY when SuperLU runs out of
        memory (seen beyond about 15,000 nodes of the flexible model).
    """
    bound = ev.at(p)
    bc, bc_jac = endpoint_conditions(x0, xf)

    fun, fun_jac = charged(bound.fun, meter), charged(bound.fun_jac, meter)
    # a diverging Newton iteration overflows inside solve_bvp; its status reports it
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            r = solve_bvp(fun, bc, t, y, fun_jac=fun_jac, bc_jac=bc_jac, tol=tol, bc_tol=bc_tol, max_nodes=max_nodes)
        except WorkLimitReached:
            return _abandoned(t, y, BVPStatus.WORK_LIMIT, f"work cap of {meter.max_evaluations} node evaluations "
                                                          "reached inside solve_bvp (max_evaluations)")
        except TimeLimitReached:
            return _abandoned(t, y, BVPStatus.TIME_LIMIT, f"time limit {meter.time_limit:g} s reached inside "
                                                          "solve_bvp (the safety net time_limit; raise or remove it)")
        except MemoryError:  # SuperLU's factorisation of the collocation Jacobian on a huge mesh
            return _abandoned(t, y, BVPStatus.OUT_OF_MEMORY, f"solve_bvp's sparse LU ran out of memory while "
                                                             f"refining the mesh (max_nodes = {max_nodes}); lower "
                                                             "max_nodes")
    return BVPOutcome(x=r.x, y=r.y, status=BVPStatus(int(r.status)), message=str(r.message), niter=int(r.niter),
                      rms_residuals=np.asarray(r.rms_residuals), interpolant=r.sol)


def _abandoned(t: np.ndarray, y: np.ndarray, status: BVPStatus, message: str) -> BVPOutcome:
    """A run stopped before solve_bvp returned: the starting mesh, no interpolant."""
    return BVPOutcome(x=t, y=y, status=status, message=message, niter=0, rms_residuals=np.array([]))
