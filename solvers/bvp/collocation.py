"""A native collocation solver for two-point boundary value problems with separated conditions.

Solves y' = f(t, y) on [a, b] with g_a(y(a)) = 0 (na conditions) and g_b(y(b)) = 0 (nb
conditions), na + nb = n, by the same 4th-order collocation as ``scipy.integrate.solve_bvp``
(and MATLAB's bvp4c, which the paper used): a C^1 cubic through the nodes that satisfies
the ODE at the nodes and interval midpoints (three-stage Lobatto IIIA; the equations of one
mesh are :class:`~cable_robot.solvers.bvp.collocation_system.CollocationSystem`).

What differs from solve_bvp:

- **Structured linear algebra.** The Newton matrix is almost block diagonal; it is
  factored by :class:`~cable_robot.solvers.bvp.blocklu.BlockLU` (block elimination with
  row pivoting) in O(m n^3) time and O(m n^2) memory instead of a general sparse LU.
  The interval blocks dR_i/dy_i, dR_i/dy_{i+1} come from the node and midpoint
  Jacobians in one compiled loop over the Jacobians' nonzeros (``solvers/bvp/collocation_blocks.c``),
  with no Python loop over intervals.
- **Mesh control in both directions** (:mod:`.mesh`). Intervals whose residual exceeds
  tol are split in as many parts as the h^3 scaling of the residual asks for (solve_bvp
  adds one or two nodes), or the lower order a previous split showed there (a switch of
  the torque clip); pairs of adjacent intervals whose residuals
  are below ``tol * remove_ratio`` lose their shared node, so a warm start from a
  neighbouring solution does not keep the neighbour's refinements where they are no
  longer needed. While Newton still takes full steps it goes on on the same mesh instead
  of refining from the residuals of an unconverged iterate, unless the iterate is within
  :data:`NEAR` times the Newton criterion: then its residuals already say what the mesh
  needs, and it is refined at once.
- **Jacobians carried across meshes.** The Jacobians of f cost about 15 right-hand sides
  per node on the flexible system. A run on a mesh goes on with the matrix the last run
  ended with (the same chord), and after a refinement from a (nearly) converged iterate
  the next matrix is built from the last Jacobians without evaluating any: as they are at
  the nodes and intervals the meshes share, interpolated at the nodes and midpoints the
  refinement made (:func:`~cable_robot.solvers.bvp.collocation_system.interpolated_jacobians`).
  The values there barely move, so the chord converges; a damped step rebuilds it from
  evaluated Jacobians.
- **Caps that return the best iterate.** A work or time cap of the
  :class:`~cable_robot.solvers.bvp.budget.Meter` that ``fun`` charges ends the solve with the
  current iterate and a status instead of an exception, as does the node cap.

The Newton iteration is solve_bvp's: the step is damped by an affine-invariant
backtracking line search on |J^{-1} R|^2 (Armijo constant sigma, halving), and the
matrix is kept while full steps are accepted (a chord iteration). A mesh is accepted
when the relative residual of the cubic, estimated by 5-point Lobatto quadrature of
|S' - f(t, S)| / (1 + |f|) over each interval, is at most tol everywhere, and Newton has
converged on it.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ...errors import ParameterError
from .blocklu import BlockLU, SingularMatrixError
from .budget import TimeLimitReached, WorkLimitReached
from .outcome import BVPStatus
from .collocation_system import BC, CollocationSystem, Fun, NodeJacobians
from .mesh import Splits, refine

#: The statuses a run ends with (:class:`cable_robot.solvers.bvp.outcome.BVPStatus`).
SUCCESS, MAX_NODES, SINGULAR, NOT_CONVERGED, TIME_LIMIT, WORK_LIMIT = (
    BVPStatus.SUCCESS, BVPStatus.MAX_NODES, BVPStatus.SINGULAR_JACOBIAN, BVPStatus.TOLERANCE_NOT_MET,
    BVPStatus.TIME_LIMIT, BVPStatus.WORK_LIMIT)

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
        jacobians: Factorisations of the Newton matrix per mesh (solve_bvp: 4 Jacobians); after
            the last one a damped step ends the run on that mesh, full steps go on.
        max_passes: Meshes tried before giving up with ``NOT_CONVERGED``.
        midpoint_jacobian: ``"exact"`` (J at the collocation midpoints, Newton's matrix) or
            ``"average"`` (the mean of the two node Jacobians, O(h^2) from it: half the
            Jacobian evaluations, the same solution).
        newton_restarts: Times Newton may start again on the same mesh (with a fresh
            Jacobian) when it ran out of iterations while still taking full steps.
        remove_ratio: Pairs of intervals with residuals below ``remove_ratio * tol`` are
            merged (0 disables removal). 1/50 leaves a margin for the about 8-fold growth of
            the residual when h doubles.
        diverge_ratio: End with ``NOT_CONVERGED`` when Newton fails on consecutive passes
            and the largest residual of the last one exceeds the smallest of them by more
            than this factor (None: never). Refining a mesh under an iterate that is running
            away only multiplies the nodes; near the capacity such a try used its whole work
            cap, or doubled its mesh four times with every step damped before its iterate
            overflowed (41 s of a 46 s K = 20 try, when the rule compared only the last two
            passes). A rule on residuals, so the same on every machine. 10: of the about
            1,000 converged runs of the test suite, the paper study and an 8-point sweep,
            none had a residual above 4.7 times the smallest of the failed passes before
            it, and 23 failed ones grew 10- to 100-fold (each then refined again, under 100).
        stall_passes: End with ``NOT_CONVERGED`` when this many passes of one run of failed
            passes were stalled: every Newton step damped to :data:`STALL_STEP` or less, the
            line search finding no descent near the full step (None: never). Such an iterate
            is outside the region where the linearisation holds, and refining the mesh under
            it doubles the nodes on every pass: above the K = 5 `rest` capacity a try did so
            from 470 to 7,505 nodes and used its whole work cap, the residual staying
            within 100-fold of its smallest. No pass of a converged try of the study's
            searches was stalled.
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
    diverge_ratio: float | None = 10.0
    stall_passes: int | None = 2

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
        if self.stall_passes is not None and (isinstance(self.stall_passes, bool) or not (
                isinstance(self.stall_passes, int) and self.stall_passes >= 1)):
            raise ParameterError(f"stall_passes must be an int >= 1 or None, got {self.stall_passes!r}",
                                 value=self.stall_passes, name="stall_passes")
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
        status: How it ended (:class:`~cable_robot.solvers.bvp.outcome.BVPStatus`: success,
            node cap, singular Newton matrix, pass cap, time cap, work cap).
        message: Why it stopped.
        niter: Newton iterations over all meshes.
        rms_residuals: Relative rms residual per interval of the final mesh.
        passes: Meshes solved.
        nodes_added: Nodes inserted over all passes.
        nodes_removed: Nodes removed over all passes.
        max_bc_residual: Largest boundary-condition residual of the final iterate.
        factorizations: Newton matrices factored over all meshes.
    """

    x: np.ndarray
    y: np.ndarray
    yp: np.ndarray
    status: BVPStatus
    message: str
    niter: int
    rms_residuals: np.ndarray
    passes: int
    nodes_added: int
    nodes_removed: int
    max_bc_residual: float
    factorizations: int = 0

    @property
    def success(self) -> bool:
        """True when the tolerance is met."""
        return self.status == SUCCESS

    @functools.cached_property
    def sol(self) -> CubicHermiteSpline:
        """The C^1 cubic interpolant of the solution, callable at any t in [a, b] (built once)."""
        return CubicHermiteSpline(self.x, self.y, self.yp, axis=1)


def _converged(o: CollocationOptions, h, R, f_mid, ra, rb, slack: float = 1.0) -> bool:
    """solve_bvp's Newton criterion: residuals below 2/3 h 5e-2 tol (1 + |f_mid|), and the BCs
    below bc_tol (both times ``slack``)."""
    tol_r = (2.0 / 3.0 * h * 5e-2 * o.tol * slack)[:, None]
    bc = o.bc_tol * slack
    return bool(np.all(np.abs(R) < tol_r * (1.0 + np.abs(f_mid.T)))
                and np.all(np.abs(ra) < bc) and np.all(np.abs(rb) < bc))


#: A Newton step damped to this length or less is a stalled one (:attr:`CollocationOptions.stall_passes`).
STALL_STEP = 0.25

#: An unconverged iterate within this factor of the Newton criterion has residual estimates
#: that are good enough to refine the mesh from: its collocation residual adds at most
#: 0.5 tol to an interval's relative residual (the criterion itself: 0.05 tol).
NEAR = 10.0


@dataclasses.dataclass(frozen=True)
class _Chord:
    """The Newton matrix a run on one mesh ended with, for the next run to go on from.

    Attributes:
        lu: Its factors, valid on the mesh ``jacobians.t`` only (None once the mesh changed:
            only the Jacobians carry over).
        jacobians: The node and midpoint Jacobians it was built from.
    """

    lu: BlockLU | None
    jacobians: NodeJacobians


def _newton(o: CollocationOptions, sys_: CollocationSystem, y: np.ndarray, chord: _Chord | None = None,
            res: tuple | None = None):
    """Damped Newton on one mesh (solve_bvp's iteration; module docstring).

    Args:
        o: The options.
        sys_: The equations of this mesh.
        y: The starting values (n, m).
        chord: What the last run ended with. On the same mesh its factors are used as they
            are (the chord iteration goes on); on another mesh its Jacobians are copied at
            the nodes and intervals the two meshes share and interpolated at the others,
            and none is evaluated. None: a Newton matrix of evaluated Jacobians.
        res: ``sys_.residuals(y)`` if the caller has it (a run again on the same mesh).

    Returns:
        (y, step lengths taken, converged, residual tuple, the :class:`_Chord` it ended with
        (None if it ended on a step that asked for a new matrix), Jacobian evaluations
        [nodes + midpoints], factorizations).
    """
    sigma, shrink, n_trial = 0.2, 0.5, 4
    res = sys_.residuals(y) if res is None else res
    alphas: list[float] = []
    if _converged(o, sys_.h, res[1], res[5], res[0], res[2]):
        return y, alphas, True, res, chord, 0, 0
    lu, jacobians, prior = None, None, None
    if chord is not None and chord.lu is not None and np.array_equal(chord.jacobians.t, sys_.t):
        lu, jacobians = chord.lu, chord.jacobians
    elif chord is not None:
        prior = chord.jacobians
    del chord  # an old mesh's factors are freed before new ones are made
    step, cost, njev, evaluated = None, 0.0, 0, 0
    for _ in range(o.newton_iterations):
        if lu is None:
            lu, jacobians = sys_.factor(y, res[4], prior)
            prior = None
            njev += 1
            evaluated += jacobians.evaluated
        if step is None:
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
            return y, alphas, True, res, _Chord(lu, jacobians), evaluated, njev
        if alpha == 1.0:  # keep the matrix while full steps are accepted (BVP_SOLVER's rule)
            step, cost = step_new, cost_new
        elif njev >= o.jacobians:
            lu = None
            break
        else:
            lu, step = None, None
    chord = _Chord(lu, jacobians) if lu is not None else None
    return y, alphas, False, res, chord, evaluated, njev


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
        A :class:`CollocationResult`. A :class:`~cable_robot.solvers.bvp.budget.WorkLimitReached`
        or :class:`~cable_robot.solvers.bvp.budget.TimeLimitReached` raised by ``fun`` or ``jac``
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
    failed_rms = None  # the smallest largest residual of the passes that failed in a row
    stalls = 0  # stalled passes (every step damped to STALL_STEP or less) among them
    splits = Splits.none(t.size - 1)  # what the last refinement split (:mod:`.mesh`)
    chord = None  # the Newton matrix the last pass ended with, and its Jacobians
    res = None  # the residuals of y on the mesh t, when the last pass ended on it
    factorizations = 0
    try:
        while passes < o.max_passes:
            passes += 1
            sys_ = CollocationSystem(fun, jac, bc_a, bc_b, t, o.midpoint_jacobian == "exact")
            try:
                y, alphas, newton_ok, res, chord, evaluated, njev = _newton(o, sys_, y, chord, res)
            except SingularMatrixError:
                status, message = SINGULAR, _MESSAGES[SINGULAR]
                break
            niter += len(alphas)
            factorizations += njev
            f = res[3]
            if not (np.all(np.isfinite(y)) and np.all(np.isfinite(f))):  # f overflows before y does
                status, message = SINGULAR, "The Newton iteration diverged (non-finite values)."
                break
            rms = sys_.rms_residuals(y, f, res[1], res[5])
            last = (t, y, f, rms, float(np.max(np.abs(np.r_[res[0], res[2]]), initial=0.0)))
            worst = float(np.max(rms))
            # close enough to the solution of this mesh for its residuals to say what the mesh needs
            near = newton_ok or _converged(o, sys_.h, res[1], res[5], res[0], res[2], slack=NEAR)
            if progress is not None:
                state = "converged" if newton_ok else ("nearly converged" if near else "not converged")
                progress(f"  mesh pass {passes}: {t.size} nodes, {len(alphas)} Newton iterations ({state}; steps "
                         f"{' '.join(f'{a:g}' for a in alphas) or '-'}; {njev} factorizations, {evaluated} "
                         f"Jacobians), max rms residual {worst:.2e}")
            if not newton_ok and failed_rms is not None and o.diverge_ratio is not None \
                    and worst > o.diverge_ratio * failed_rms:
                status = NOT_CONVERGED
                message = (f"The Newton iteration is diverging: the largest residual grew from {failed_rms:.3g} to "
                           f"{worst:.3g} over passes that did not converge.")
                break
            stalls = 0 if newton_ok else stalls + int(bool(alphas) and max(alphas) <= STALL_STEP)
            if o.stall_passes is not None and stalls >= o.stall_passes:
                status = NOT_CONVERGED
                message = (f"The Newton iteration is stalled: every step of {stalls} passes that did not converge "
                           f"was damped to {STALL_STEP:g} or less.")
                break
            # the smallest largest residual of the passes that failed in a row since the last success
            failed_rms = None if newton_ok else (worst if failed_rms is None else min(failed_rms, worst))
            done = worst <= o.tol and newton_ok
            if done:
                # once, drop nodes a warm start no longer needs, then confirm on the coarser mesh
                if not (removal_after_success and o.remove_ratio > 0
                        and np.count_nonzero(rms < o.remove_ratio * o.tol) > 0.25 * rms.size):
                    status, message = SUCCESS, _MESSAGES[SUCCESS]
                    break
                removal_after_success = False
            if not newton_ok and alphas and alphas[-1] == 1.0 and stays < o.newton_restarts \
                    and not (near and worst > o.tol):
                # Newton is still taking full steps, and either its residuals say nothing about the
                # mesh yet or the mesh needs nothing: go on iterating on this mesh (with the matrix
                # it ended with) rather than refining everywhere (which multiplies the node count
                # far from the solution)
                stays += 1
                continue
            stays = 0
            t_new, y_new, a, r, new_splits = refine(t, y, f, rms, tol=o.tol, remove_ratio=o.remove_ratio,
                                                    converged=near, splits=splits)
            if t_new.size > o.max_nodes:
                status, message = MAX_NODES, _MESSAGES[MAX_NODES]
                break
            if a == 0 and r == 0 and stuck < o.newton_restarts:
                # a mesh that needs no refinement, and Newton not converged on it: start Newton again
                # from its last iterate with a fresh Jacobian (near a saturation switch the damped
                # steps of one run can stall where a new linearisation goes on)
                stuck += 1
                chord = None
                continue
            if a == 0 and r == 0:  # nothing to change and not converged: Newton is stuck
                status = NOT_CONVERGED
                message = "The Newton iteration does not converge on a mesh whose residuals need no refinement."
                break
            t, y, added, removed, stuck, splits = t_new, y_new, added + a, removed + r, 0, new_splits
            res = None
            if not near or chord is None:  # the Jacobians of an iterate far from this mesh's solution: none
                chord = None
            else:  # keep only the Jacobians: the factors belong to the old mesh
                chord = _Chord(None, chord.jacobians)
    except WorkLimitReached as exc:
        status, message = WORK_LIMIT, f"work cap reached ({exc}); returning the last iterate"
    except TimeLimitReached as exc:
        status, message = TIME_LIMIT, f"time limit reached ({exc}); returning the last iterate"
    t, y, f, rms, bc_res = last
    return CollocationResult(x=t, y=y, yp=f, status=status, message=message, niter=niter, rms_residuals=rms,
                             passes=passes, nodes_added=added, nodes_removed=removed, max_bc_residual=bc_res,
                             factorizations=factorizations)
