"""A native collocation solver for two-point boundary value problems with separated conditions.

Solves y' = f(t, y) on [a, b] with g_a(y(a)) = 0 (na conditions) and g_b(y(b)) = 0 (nb
conditions), na + nb = n, by the same 4th-order collocation as ``scipy.integrate.solve_bvp``
(and MATLAB's bvp4c, which the paper used): a C^1 cubic through the nodes that satisfies
the ODE at the nodes and interval midpoints (three-stage Lobatto IIIA). On interval
[t_i, t_i + h] the residual is

.. math::
    y_{m} = \\tfrac12 (y_i + y_{i+1}) - \\tfrac{h}{8} (f_{i+1} - f_i), \\qquad
    R_i = y_{i+1} - y_i - \\tfrac{h}{6} (f_i + 4 f(t_i + h/2, y_m) + f_{i+1}).

What differs from solve_bvp:

- **Structured linear algebra.** The Newton matrix is almost block diagonal; it is
  factored by :class:`~cable_robot.solvers.blocklu.BlockLU` (block elimination with
  row pivoting) in O(m n^3) time and O(m n^2) memory instead of a general sparse LU.
  The interval blocks dR_i/dy_i, dR_i/dy_{i+1} come from the node and midpoint
  Jacobians by batched matrix products, with no Python loop over intervals.
- **Mesh control in both directions** (:mod:`.mesh`). Intervals whose residual exceeds
  tol are split in as many parts as the h^3 scaling of the residual asks for (solve_bvp
  adds one or two nodes), or the lower order a previous split showed there (a switch of
  the torque clip); pairs of adjacent intervals whose residuals
  are below ``tol * remove_ratio`` lose their shared node, so a warm start from a
  neighbouring solution does not keep the neighbour's refinements where they are no
  longer needed. While Newton still takes full steps it goes on on the same mesh instead
  of refining from the residuals of an unconverged iterate.
- **Caps that return the best iterate.** A work or time cap of the
  :class:`~cable_robot.solvers.budget.Meter` that ``fun`` charges ends the solve with the
  current iterate and a status instead of an exception, as does the node cap.

The Newton iteration is solve_bvp's: the step is damped by an affine-invariant
backtracking line search on |J^{-1} R|^2 (Armijo constant sigma, halving), and the
Jacobian is kept while full steps are accepted. A mesh is accepted when the relative
residual of the cubic, estimated by 5-point Lobatto quadrature of
|S' - f(t, S)| / (1 + |f|) over each interval, is at most tol everywhere.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ..errors import ParameterError
from .blocklu import BlockLU, SingularMatrixError
from .budget import TimeLimitReached, WorkLimitReached
from .mesh import Splits, refine

#: Status codes, shared with :mod:`cable_robot.solvers.bvp_scipy` (solve_bvp's 0-3; ours 6-8).
SUCCESS, MAX_NODES, SINGULAR, NOT_CONVERGED, TIME_LIMIT, WORK_LIMIT = 0, 1, 2, 3, 6, 8

_MESSAGES = {SUCCESS: "The algorithm converged to the desired accuracy.",
             MAX_NODES: "The maximum number of mesh nodes is exceeded.",
             SINGULAR: "A singular Newton matrix was encountered when solving the collocation system.",
             NOT_CONVERGED: "The maximum number of mesh passes is reached without meeting the tolerance."}


@dataclasses.dataclass(frozen=True)
class CollocationOptions:
    """Options of :func:`solve_collocation`.

    Attributes:
        tol: Relative residual tolerance of the cubic (as solve_bvp's ``tol``).
        bc_tol: Absolute tolerance of the boundary conditions.
        max_nodes: Node cap; a mesh refinement past it ends with ``MAX_NODES``.
        newton_iterations: Newton iterations per mesh (solve_bvp: 8).
        jacobians: Jacobian evaluations per mesh (solve_bvp: 4).
        max_passes: Meshes tried before giving up with ``NOT_CONVERGED``.
        midpoint_jacobian: ``"exact"`` (J at the collocation midpoints, Newton's matrix) or
            ``"average"`` (the mean of the two node Jacobians, O(h^2) from it: half the
            Jacobian evaluations, the same solution).
        newton_restarts: Times Newton may start again on the same mesh (with a fresh
            Jacobian) when it ran out of iterations while still taking full steps.
        remove_ratio: Pairs of intervals with residuals below ``remove_ratio * tol`` are
            merged (0 disables removal). 1/50 leaves a margin for the about 8-fold growth of
            the residual when h doubles.
        diverge_ratio: End with ``NOT_CONVERGED`` when Newton fails on two passes in a row
            and the largest residual grew by more than this factor from the first to the
            second (None: never). Refining a mesh under an iterate that is running away
            only multiplies the nodes; near the capacity such a try used its whole work
            cap. A rule on residuals, so the same on every machine.
    """

    tol: float = 1e-4
    bc_tol: float = 1e-9
    max_nodes: int = 20_000
    newton_iterations: int = 8
    jacobians: int = 4
    max_passes: int = 40
    newton_restarts: int = 3
    midpoint_jacobian: str = "exact"
    remove_ratio: float = 0.02
    diverge_ratio: float | None = 100.0

    def __post_init__(self) -> None:
        for name in ("tol", "bc_tol"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"{name} must be > 0, got {getattr(self, name)!r}", value=getattr(self, name),
                                     name=name)
        if not (isinstance(self.newton_restarts, int) and self.newton_restarts >= 0):
            raise ParameterError(f"newton_restarts must be an int >= 0, got {self.newton_restarts!r}",
                                 value=self.newton_restarts, name="newton_restarts")
        for name in ("max_nodes", "newton_iterations", "jacobians", "max_passes"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ParameterError(f"{name} must be an int >= 1, got {getattr(self, name)!r}",
                                     value=getattr(self, name), name=name)
        if self.midpoint_jacobian not in ("exact", "average"):
            raise ParameterError(f"midpoint_jacobian must be 'exact' or 'average', got {self.midpoint_jacobian!r}",
                                 value=self.midpoint_jacobian, name="midpoint_jacobian")
        if self.diverge_ratio is not None and not self.diverge_ratio > 1:
            raise ParameterError(f"diverge_ratio must be > 1 or None, got {self.diverge_ratio!r}",
                                 value=self.diverge_ratio, name="diverge_ratio")
        if not 0 <= self.remove_ratio < 1:
            raise ParameterError(f"remove_ratio must be in [0, 1), got {self.remove_ratio!r}",
                                 value=self.remove_ratio, name="remove_ratio")


@dataclasses.dataclass(frozen=True)
class CollocationResult:
    """Outcome of :func:`solve_collocation` (field names follow solve_bvp's result).

    Attributes:
        x: Final mesh, shape (m,).
        y: Values at the mesh nodes, shape (n, m) (the last iterate if not converged).
        yp: f at the mesh nodes, shape (n, m).
        status: 0 success, 1 node cap, 2 singular Newton matrix, 3 pass cap, 6 time cap,
            8 work cap.
        message: Why it stopped.
        niter: Newton iterations over all meshes.
        rms_residuals: Relative rms residual per interval of the final mesh.
        passes: Meshes solved.
        nodes_added: Nodes inserted over all passes.
        nodes_removed: Nodes removed over all passes.
        max_bc_residual: Largest boundary-condition residual of the final iterate.
    """

    x: np.ndarray
    y: np.ndarray
    yp: np.ndarray
    status: int
    message: str
    niter: int
    rms_residuals: np.ndarray
    passes: int
    nodes_added: int
    nodes_removed: int
    max_bc_residual: float

    @property
    def success(self) -> bool:
        """True when the tolerance is met."""
        return self.status == SUCCESS

    @functools.cached_property
    def sol(self) -> CubicHermiteSpline:
        """The C^1 cubic interpolant of the solution, callable at any t in [a, b] (built once)."""
        return CubicHermiteSpline(self.x, self.y, self.yp, axis=1)


#: Right-hand side f(t (m,), y (n, m)) -> (n, m) and its Jacobian -> (n, n, m).
Fun = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: Boundary conditions g(y_end (n,)) -> (residual (k,), Jacobian (k, n)).
BC = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


class _System:
    """The collocation equations of one mesh (values of f, midpoints and residuals)."""

    def __init__(self, fun: Fun, jac: Fun, bc_a: BC, bc_b: BC, t: np.ndarray,
                 exact_midpoint_jacobian: bool = True) -> None:
        self.fun, self.jac, self.bc_a, self.bc_b = fun, jac, bc_a, bc_b
        self.exact_midpoint_jacobian = exact_midpoint_jacobian
        self.t = t
        self.h = np.diff(t)
        self.t_mid = t[:-1] + 0.5 * self.h

    def residuals(self, y: np.ndarray):
        """(ra, R (m-1, n), rb, f (n, m), y_mid (n, m-1), f_mid (n, m-1)) at values y (n, m)."""
        h = self.h
        f = self.fun(self.t, y)
        y_mid = 0.5 * (y[:, 1:] + y[:, :-1]) - 0.125 * h * (f[:, 1:] - f[:, :-1])
        f_mid = self.fun(self.t_mid, y_mid)
        R = y[:, 1:] - y[:, :-1] - h / 6.0 * (f[:, :-1] + f[:, 1:] + 4.0 * f_mid)
        ra = np.asarray(self.bc_a(y[:, 0])[0], dtype=float)
        rb = np.asarray(self.bc_b(y[:, -1])[0], dtype=float)
        return ra, R.T.copy(), rb, f, y_mid, f_mid

    def factor(self, y: np.ndarray, y_mid: np.ndarray) -> BlockLU:
        """Block LU of the Newton matrix at y (the midpoints y_mid belong to y)."""
        n = y.shape[0]
        h = self.h[:, None, None]
        J = np.moveaxis(self.jac(self.t, y), 2, 0)            # (m, n, n)
        if self.exact_midpoint_jacobian:
            Jm = np.moveaxis(self.jac(self.t_mid, y_mid), 2, 0)   # (m-1, n, n)
        else:  # O(h^2) from J(y_mid): a Newton-like iteration at half the Jacobian evaluations
            Jm = 0.5 * (J[:-1] + J[1:])
        # dR_i/dy_i = -I - h/6 (J_i + 4 Jm (I/2 + h/8 J_i)) = -I - h/6 J_i - h/3 Jm - h^2/12 Jm J_i,
        # dR_i/dy_{i+1} = I - h/6 J_{i+1} - h/3 Jm + h^2/12 Jm J_{i+1}: two batched products, in place
        J = np.ascontiguousarray(J)
        Jm = np.ascontiguousarray(Jm)
        diag = np.arange(n)
        A = Jm @ J[:-1]
        A *= -h * h / 12.0
        A -= (h / 6.0) * J[:-1]
        A -= (h / 3.0) * Jm
        A[:, diag, diag] -= 1.0
        C = Jm @ J[1:]
        C *= h * h / 12.0
        C -= (h / 6.0) * J[1:]
        C -= (h / 3.0) * Jm
        C[:, diag, diag] += 1.0
        Ba = np.atleast_2d(self.bc_a(y[:, 0])[1])
        Bb = np.atleast_2d(self.bc_b(y[:, -1])[1])
        return BlockLU(Ba, A, C, Bb)

    def rms_residuals(self, y: np.ndarray, f: np.ndarray, R: np.ndarray, f_mid: np.ndarray) -> np.ndarray:
        """Relative rms residual of the cubic on each interval (solve_bvp's estimate)."""
        h = self.h
        r_mid = 1.5 * R.T / h / (1.0 + np.abs(f_mid))  # S'(mid) - f(mid): 3 R / (2 h)
        total = 32.0 / 45.0 * np.sum(r_mid**2, axis=0)
        for s in (0.5 - np.sqrt(21.0) / 14.0, 0.5 + np.sqrt(21.0) / 14.0):
            h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
            d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
            S = h00 * y[:, :-1] + h10 * h * f[:, :-1] + h01 * y[:, 1:] + h11 * h * f[:, 1:]
            dS = (d00 * y[:, :-1] + d01 * y[:, 1:]) / h + d10 * f[:, :-1] + d11 * f[:, 1:]
            fs = self.fun(self.t[:-1] + s * h, S)
            total += 49.0 / 90.0 * np.sum(((dS - fs) / (1.0 + np.abs(fs)))**2, axis=0)
        return np.sqrt(0.5 * total)


def _converged(o: CollocationOptions, h, R, f_mid, ra, rb) -> bool:
    """solve_bvp's Newton criterion: residuals below 2/3 h 5e-2 tol (1 + |f_mid|), and the BCs."""
    tol_r = (2.0 / 3.0 * h * 5e-2 * o.tol)[:, None]
    return bool(np.all(np.abs(R) < tol_r * (1.0 + np.abs(f_mid.T)))
                and np.all(np.abs(ra) < o.bc_tol) and np.all(np.abs(rb) < o.bc_tol))


def _newton(o: CollocationOptions, sys_: _System, y: np.ndarray):
    """Damped Newton on one mesh. Returns (y, step lengths taken, converged, residual tuple)."""
    sigma, shrink, n_trial = 0.2, 0.5, 4
    res = sys_.residuals(y)
    alphas: list[float] = []
    if _converged(o, sys_.h, res[1], res[5], res[0], res[2]):
        return y, alphas, True, res
    lu, step, cost, njev = None, None, 0.0, 0
    for _ in range(o.newton_iterations):
        if lu is None:
            lu = sys_.factor(y, res[4])
            njev += 1
            step = lu.solve(res[0], res[1], res[2]).T
            cost = float(np.sum(step**2))
        alpha = 1.0
        for trial in range(n_trial + 1):
            y_new = y - alpha * step
            res_new = sys_.residuals(y_new)
            step_new = lu.solve(res_new[0], res_new[1], res_new[2]).T
            cost_new = float(np.sum(step_new**2))
            if cost_new < (1.0 - 2.0 * alpha * sigma) * cost:
                break
            if trial < n_trial:
                alpha *= shrink
        y, res = y_new, res_new
        alphas.append(alpha)
        if _converged(o, sys_.h, res[1], res[5], res[0], res[2]):
            return y, alphas, True, res
        if njev >= o.jacobians:
            break
        if alpha == 1.0:  # keep the Jacobian while full steps are accepted (BVP_SOLVER's rule)
            step, cost = step_new, cost_new
        else:
            lu = None
    return y, alphas, False, res


def solve_collocation(fun: Fun, jac: Fun, bc_a: BC, bc_b: BC, t: np.ndarray, y: np.ndarray,
                      options: CollocationOptions | None = None,
                      progress: Callable[[str], None] | None = None) -> CollocationResult:
    """Solve the BVP from the initial mesh t (m,) and values y (n, m).

    Args:
        fun: f(t, y) over nodes, (m,), (n, m) -> (n, m).
        jac: df/dy over nodes -> (n, n, m).
        bc_a: Conditions at t[0]: y_a -> (residual (na,), Jacobian (na, n)).
        bc_b: Conditions at t[-1]: y_b -> (residual (nb,), Jacobian (nb, n)), na + nb = n.
        t, y: Initial mesh [same unit as fun's t] and guess.
        options: Tolerances and caps.
        progress: Message sink for one line per mesh pass, or None.

    Returns:
        A :class:`CollocationResult`. A :class:`~cable_robot.solvers.budget.WorkLimitReached`
        or :class:`~cable_robot.solvers.budget.TimeLimitReached` raised by ``fun`` or ``jac``
        ends the solve with status 8 or 6 and the last iterate.
    """
    o = options or CollocationOptions()
    t = np.asarray(t, dtype=float)
    y = np.array(y, dtype=float)
    if t.ndim != 1 or t.size < 2 or y.shape != (y.shape[0], t.size) or np.any(np.diff(t) <= 0):
        raise ParameterError(f"need a strictly increasing mesh of >= 2 nodes and y of shape (n, {t.size}), got "
                             f"t {t.shape}, y {y.shape}", value=(t.shape, y.shape), name="mesh")
    niter = passes = added = removed = 0
    # the last completed pass: (mesh, values, f, rms residuals, boundary residual)
    last = (t, y, np.zeros_like(y), np.full(t.size - 1, np.inf), float("inf"))
    status, message = NOT_CONVERGED, _MESSAGES[NOT_CONVERGED]
    removal_after_success = True
    stays = stuck = 0  # Newton runs again on the same mesh: still taking full steps; stuck
    failed_rms = None  # the largest residual of the last pass, while Newton keeps failing
    splits = Splits.none(t.size - 1)  # what the last refinement split (:mod:`.mesh`)
    try:
        while passes < o.max_passes:
            passes += 1
            sys_ = _System(fun, jac, bc_a, bc_b, t, o.midpoint_jacobian == "exact")
            try:
                y, alphas, newton_ok, res = _newton(o, sys_, y)
            except SingularMatrixError:
                status, message = SINGULAR, _MESSAGES[SINGULAR]
                break
            niter += len(alphas)
            f = res[3]
            if not (np.all(np.isfinite(y)) and np.all(np.isfinite(f))):  # f overflows before y does
                status, message = SINGULAR, "The Newton iteration diverged (non-finite values)."
                break
            rms = sys_.rms_residuals(y, f, res[1], res[5])
            last = (t, y, f, rms, float(np.max(np.abs(np.r_[res[0], res[2]]), initial=0.0)))
            worst = float(np.max(rms))
            if progress is not None:
                progress(f"  mesh pass {passes}: {t.size} nodes, {len(alphas)} Newton iterations "
                         f"({'converged' if newton_ok else 'not converged'}; steps "
                         f"{' '.join(f'{a:g}' for a in alphas) or '-'}), max rms residual {worst:.2e}")
            if not newton_ok and failed_rms is not None and o.diverge_ratio is not None \
                    and worst > o.diverge_ratio * failed_rms:
                status = NOT_CONVERGED
                message = (f"The Newton iteration is diverging: the largest residual grew from {failed_rms:.3g} to "
                           f"{worst:.3g} between two passes that did not converge.")
                break
            failed_rms = None if newton_ok else worst
            done = worst <= o.tol and newton_ok
            if done:
                # once, drop nodes a warm start no longer needs, then confirm on the coarser mesh
                if not (removal_after_success and o.remove_ratio > 0
                        and np.count_nonzero(rms < o.remove_ratio * o.tol) > 0.25 * rms.size):
                    status, message = SUCCESS, _MESSAGES[SUCCESS]
                    break
                removal_after_success = False
            if not newton_ok and alphas and alphas[-1] == 1.0 and stays < o.newton_restarts:
                # Newton is still taking full steps: its residuals say nothing about the mesh yet, so
                # keep iterating on this mesh rather than refining everywhere (which multiplies the
                # node count far from the solution)
                stays += 1
                continue
            stays = 0
            t_new, y_new, a, r, new_splits = refine(t, y, f, rms, tol=o.tol, remove_ratio=o.remove_ratio,
                                                    converged=newton_ok, splits=splits)
            if t_new.size > o.max_nodes:
                status, message = MAX_NODES, _MESSAGES[MAX_NODES]
                break
            if a == 0 and r == 0 and stuck < o.newton_restarts:
                # a mesh that needs no refinement, and Newton not converged on it: start Newton again
                # from its last iterate with a fresh Jacobian (near a saturation switch the damped
                # steps of one run can stall where a new linearisation goes on)
                stuck += 1
                continue
            if a == 0 and r == 0:  # nothing to change and not converged: Newton is stuck
                status = NOT_CONVERGED
                message = "The Newton iteration does not converge on a mesh whose residuals need no refinement."
                break
            t, y, added, removed, stuck, splits = t_new, y_new, added + a, removed + r, 0, new_splits
    except WorkLimitReached as exc:
        status, message = WORK_LIMIT, f"work cap reached ({exc}); returning the last iterate"
    except TimeLimitReached as exc:
        status, message = TIME_LIMIT, f"time limit reached ({exc}); returning the last iterate"
    t, y, f, rms, bc_res = last
    return CollocationResult(x=t, y=y, yp=f, status=status, message=message, niter=niter, rms_residuals=rms,
                             passes=passes, nodes_added=added, nodes_removed=removed, max_bc_residual=bc_res)
