"""The indirect method: the TPBVP of Pontryagin's minimum principle for one payload.

docs/model.md sections 4-5, paper Eqs. 10-18 and the first algorithm of Fig. 2. The 2 nx
Hamiltonian ODE (:mod:`cable_robot.solvers.hamiltonian`) with x(0) = x0 and x(tf) = xf (``rest``
boundary conditions, section 5) is solved by 4th-order collocation (the method of the
paper's bvp4c), using the analytic ODE and boundary-condition Jacobians: by default with
the package's own solver (:mod:`cable_robot.solvers.bvp.collocation`, docs/solver.md), or with
``scipy.integrate.solve_bvp`` (``TPBVPOptions.bvp = "scipy"``, the reference).

Continuation that makes it converge:

1. without a guess, a quintic rest-to-rest path with zero costates seeds the problem
   with the bounds off (an unconstrained minimum-effort problem);
2. the bounds are switched on through a smoothed clip whose width epsilon shrinks
   step by step to the exact clip (skipped when no node is near a bound);
3. the flexible model is seeded by the rigid solution, as the paper does;
4. a warm start that fails is retried through the smoothing schedule;
5. :meth:`TPBVPSolver.solve_continued` continues in payload and stiffness when a direct
   jump from a converged neighbour fails.

``hold`` boundary conditions (docs/model.md section 5) use the torque-state system of
:func:`cable_robot.solvers.hamiltonian.build_hold_hamiltonian`, seeded by the `rest` solution.

Accuracy (Eq. 18): the solution's torques are replayed open loop through the state
equation from x0 and 1/2 |x(tf) - xf|^2 is reported, with the largest collocation
residual.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np
from threadpoolctl import threadpool_limits

from ..errors import ParameterError
from ..names import boundary as parse_boundary
from ..robot import Robot
from .bvp import native as bvp_native, scipy_backend as bvp_scipy
from .bvp.budget import Meter
from .bvp.outcome import BVPOutcome, BVPStatus
from .evaluator import MeshEvaluator
from .drive_mode import MAX_PHASE_STEP, DriveMode, drive_mode, graded_nodes
from .duration_continuation import NOT_CONVERGED, continue_in_duration
from .guesses import coarse, flexible_from_rigid, graded, quintic_guess, thin
from .hamiltonian import HamiltonianSystem, build_hamiltonian, build_hold_hamiltonian, inverse_smooth_clip
from .result import SolveStatus, TrajectoryResult
from .replay import compiled_step, midpoint_linear, replay, terminal_error
from .tension_stages import DIRECT_SEED_BARRIER, NO_BARRIER, HALVING_TIGHTEN, TensionStages
from .tpbvp_outcome import Checks, classify
from .tpbvp_options import DEFAULT_MAX_EVALUATIONS, TPBVPOptions

__all__ = ["DEFAULT_MAX_EVALUATIONS", "TPBVPOptions", "TPBVPSolver"]

class TPBVPSolver(TensionStages):
    """Solve the optimal-control TPBVP of one robot and drive model for given payloads.

    Args:
        robot: The robot.
        kind: ``"rigid"`` or ``"flexible"``.
        options: Solver options.
        progress: Message sink (e.g. stderr printer), or None for silence.
    """

    def __init__(self, robot: Robot, kind: str, options: TPBVPOptions | None = None,
                 progress: Callable[[str], None] | None = None) -> None:
        self.robot = robot
        self.kind = kind
        self.options = options or TPBVPOptions()
        self.progress = progress or (lambda msg: None)
        model = robot.drive_model(kind, include_jdot=self.options.include_jdot)
        self.model = model  # the robot's own Functions: tensions, speeds, replay, bounds
        # the Hamiltonian is built from the parametric model, with the robot's numbers in p:
        # its generated code is shared by every robot of the same topology
        self._hmodel = (robot.parametric_drive_model(kind, include_jdot=self.options.include_jdot)
                        if robot.parametric is not None else model)
        self._theta = robot.theta() if robot.parametric is not None else None
        self._step: tuple | None | bool = False  # the replay's compiled step, looked up at the first replay
        self.system = build_hamiltonian(self._hmodel, costate=self.options.costate)
        self.evaluator = MeshEvaluator(self.system, self.options.backend, progress=self.progress)
        self.nx = model.nx
        self._rigid: TPBVPSolver | None = None
        self._hold: tuple[HamiltonianSystem, MeshEvaluator] | None = None

    def _machinery(self, boundary: str) -> tuple[HamiltonianSystem, MeshEvaluator]:
        """The Hamiltonian system and evaluator of a boundary type (``hold`` built lazily)."""
        if boundary == "rest":
            return self.system, self.evaluator
        if self._hold is None:
            system = build_hold_hamiltonian(self._hmodel)
            self._hold = (system, MeshEvaluator(system, self.options.backend, progress=self.progress))
        return self._hold

    # ------------------------------------------------------------------ helpers
    def _params(self, params: dict, bounds_on: float, smoothing: float,
                barrier: tuple[float, float] = NO_BARRIER) -> np.ndarray:
        o = self.options
        d = self.robot.drives
        return self.system.layout.pack(m_p=params["m_p"], K=params["K"], beta0=params["beta0"],
                                       q0=params["q0"], W=o.W, R=o.R, pull_only=float(o.pull_only),
                                       bounds_on=bounds_on, smoothing=smoothing, T_min=d.array("min_tension"),
                                       T_max=d.array("max_tension"), barrier=barrier[0],
                                       barrier_relax=barrier[1], barrier_cap=o.barrier_cap,
                                       twist_damping=self._mode(params).weights,
                                       torque_barrier=params.get("torque_barrier", 0.0), theta=self._theta)

    def mode_at(self, stiffness=None) -> DriveMode:
        """The drive mode of a solve at ``stiffness`` [N m/rad] (None: the robot file's;
        docs/model.md §4.2)."""
        K = self.robot.drives.array("stiffness") if stiffness is None else stiffness
        return drive_mode(self.kind, K, self.robot.drives.array("motor_inertia"), self.robot.task.tf,
                          self.options.drive_damping)

    def _mode(self, params: dict) -> DriveMode:
        """The drive mode of a solve with the runtime parameters ``params``."""
        return self.mode_at(params.get("K"))

    def _width(self, boundary: str, params: dict) -> float:
        """The final clip width of a ``boundary`` solution [N m] (at least ``stiff_epsilon`` for a stiff drive)."""
        o = self.options
        return o.stiff_width(boundary) if self._mode(params).stiff else o.final_width(boundary)

    def _smoothing(self, params: dict) -> tuple[float, ...]:
        """The smoothing schedule of a solve (it ends at :meth:`_width` of ``rest``)."""
        o = self.options
        return o.stiff_smoothing() if self._mode(params).stiff else tuple(o.smoothing)

    def _warm(self, t, y, params: dict):
        """A same-model warm start's mesh, thinned (``TPBVPOptions.warm_nodes``); a stiff drive's
        only where no interval grows past omega h = 2 (thinned everywhere, the K = 10,000
        N m/rad 13 -> 14 kg step took 608k node evaluations and 15 kg failed on 492 nodes;
        not thinned at all, the K = 1,000 meshes near the capacity grew to 13,541 nodes)."""
        mode = self._mode(params)
        h_max = MAX_PHASE_STEP / mode.fastest if mode.stiff else np.inf
        return thin(t, y, self.options.warm_limit(), h_max)

    def _remesh(self, t, y, params: dict):
        """A guess on a fresh mesh of ``initial_nodes``: uniform, or graded towards both ends for a stiff drive."""
        mode = self._mode(params)
        if mode.stiff:
            return graded(t, y, self.options.initial_nodes, mode.fastest)
        return coarse(t, y, self.options.initial_nodes)

    def _bvp(self, t, y, x0, xf, p, ev: MeshEvaluator, meter: Meter, params: dict):
        """One collocation run of the chosen back end, charged to ``meter``
        (:func:`cable_robot.solvers.bvp.native.run` or :func:`cable_robot.solvers.bvp.scipy_backend.run`);
        a stiff drive's run keeps its nodes (docs/model.md §4.2)."""
        o = self.options
        backend = bvp_native if o.bvp == "native" else bvp_scipy
        return backend.run(ev, p, t, y, x0, xf, tol=o.tol, bc_tol=o.bc_tol, max_nodes=o.max_nodes, meter=meter,
                           remove_nodes=not self._mode(params).stiff)

    def _bound_gap(self, y, p_on) -> np.ndarray:
        """How far each unconstrained torque of y stays inside its nearer bound [N m], (n, m)
        (<= 0: on or past it)."""
        c = self.evaluator.control(y, p_on)
        return np.minimum(c["upper"] - c["tau_unconstrained"], c["tau_unconstrained"] - c["lower"])

    def _homotopy(self, t, y, x0, xf, params, schedule, *, ev, stats, label, payload, meter: Meter,
                  tried_full, barrier: tuple[float, float] = NO_BARRIER):
        """Run the stages (bounds_on, smoothing) of ``schedule``, each warm-starting the next.

        A failed stage restarts once from the same guess through the full smoothing
        schedule (unless ``tried_full``). After an unconstrained first stage with no node
        near a bound, the schedule jumps to the exact clip. One whose torques come near a
        bound but stay inside it (by twice the final width) already solves the clipped
        problem: if a smoothing stage after it fails (a light payload, whose torques lie in
        the widest smoothing band of the pull-only bound 0), the schedule jumps from it to
        the final width. Returns (solution, completed).
        """
        o = self.options
        sol, k = None, 0
        admissible = None  # (t, y) of an unconstrained first stage whose torques are inside the bounds
        while k < len(schedule):
            bounds_on, eps = schedule[k]
            if sol is not None and meter.exhausted:
                break
            sol = self._bvp(t, y, x0, xf, self._params(params, bounds_on, eps, barrier), ev, meter, params)
            stats["newton_iterations"] += int(sol.niter)
            stats["stages"].append({"bounds_on": bounds_on, "smoothing": eps, "barrier_mu": barrier[0],
                                    "status": int(sol.status),
                                    "nodes": int(sol.x.size), "iterations": int(sol.niter)})
            self.progress(f"[{label} m_p={payload:g} kg] stage bounds={'on' if bounds_on else 'off'} "
                          f"eps={eps:g}: {sol.message} ({sol.x.size} nodes, {sol.niter} iterations)")
            if sol.status != 0:
                if not tried_full and o.bounds and not sol.status.abandoned:
                    tried_full = True
                    schedule, k = [(1.0, e) for e in self._smoothing(params)], 0
                    stats["continuation_steps"] += 1
                    continue
                if admissible is not None and not sol.status.abandoned:
                    (t, y), admissible = admissible, None
                    schedule, k = schedule[:1] + [(1.0, self._width("rest", params))], 1
                    self.progress(f"[{label} m_p={payload:g} kg] the unconstrained torques are inside the bounds: "
                                  f"on to eps={self._width('rest', params):g} from them")
                    stats["continuation_steps"] += 1
                    continue
                break
            t, y = self._remesh(sol.x, sol.y, params) if k + 1 < len(schedule) else (sol.x, sol.y)
            if bounds_on == 0.0 and o.bounds and k == 0:
                gap = self._bound_gap(sol.y, self._params(params, 1.0, 0.0))
                if np.all(gap > 0.05 * self.robot.drives.array("stall_torque")[:, None]):
                    schedule = schedule[:1] + [(1.0, self._width("rest", params))]  # no node near a bound: final width
                elif np.all(gap > 2.0 * self._width("rest", params)):
                    admissible = (t, y)
            k += 1
            stats["continuation_steps"] += 1
        return sol, k == len(schedule)

    # ------------------------------------------------------------------ solve
    def solve(self, payload: float, stiffness=None, boundary: str = "rest",
              guess: TrajectoryResult | None = None, *, max_evaluations: int | None = None,
              time_limit: float | None = None, fallback: bool = True) -> TrajectoryResult:
        """Optimal trajectory for ``payload`` [kg].

        Args:
            payload: m_p [kg].
            stiffness: K [N m/rad] (flexible; default from the robot file).
            boundary: ``"rest"`` or ``"hold"`` (docs/model.md section 5; for ``hold`` see
                :func:`cable_robot.solvers.hamiltonian.build_hold_hamiltonian`).
            guess: A previous result to warm-start from (same model, or rigid for flexible).
            max_evaluations: Work cap of this solve [node evaluations]; None: the options', times
                :meth:`work_scale` (a stiff drive's is larger).
            time_limit: Safety-net CPU-time limit of this solve [s]; None: the options'.
            fallback: After a warm start from ``guess`` (a solution of the same model) whose
                one stage fails, run the whole smoothing schedule from it (False: the solve
                ends there). The payload search's tries pass False: of 105 such fallbacks in
                the test suite, the paper study and a sweep of 8 points, one converged (a step
                of a duration continuation, which keeps it), none in a payload search, and each
                failed one spent the rest of its try's work cap (docs/model.md §6).

        Returns:
            A :class:`TrajectoryResult`; check ``success``. ``stats["node_evaluations"]``
            is the work it took.

        Raises:
            ValueError: Unknown ``boundary``.
        """
        boundary = parse_boundary(boundary).value
        if max_evaluations is None and self.options.max_evaluations is not None:
            max_evaluations = int(self.options.max_evaluations * self.work_scale(stiffness))
        # one BLAS thread: small-block numerics run faster, and no result depends on the core count
        with threadpool_limits(limits=1):
            return self._solve(payload, stiffness, boundary, guess, self.options.meter(max_evaluations, time_limit),
                               fallback=fallback)

    def work_scale(self, stiffness=None) -> float:
        """How much larger than ``options.max_evaluations`` a solve's work cap is at ``stiffness``
        [N m/rad] (:attr:`~.drive_mode.DriveMode.work_scale`: 1 unless the drive is stiff)."""
        return self.mode_at(stiffness).work_scale

    def _prologue(self, payload: float, stiffness, boundary: str) -> tuple:
        """What every solve starts from: ``(K, x0, xf, params, stats, label)``, the stiffness, the
        end states and runtime parameters of docs/model.md section 5, a fresh stats record and
        the label of its progress lines."""
        K = self.robot.drives.array("stiffness") if stiffness is None else stiffness
        x0, xf, params = self.robot.boundary_states(self.kind, payload, K)
        stats = {"method": "indirect", "newton_iterations": 0, "continuation_steps": 0,
                 "backend": self._machinery(boundary)[1].backend, "stages": []}
        label = (f"{self.kind}{' hold' if boundary == 'hold' else ''}"
                 + (f" K={float(np.atleast_1d(K)[0]):g}" if self.kind == "flexible" else ""))
        return K, x0, xf, params, stats, label

    def _solve(self, payload: float, stiffness, boundary: str, guess: TrajectoryResult | None,
               meter: Meter, tf: float | None = None, fallback: bool = True) -> TrajectoryResult:
        """:meth:`solve` with the account to charge (shared with a seeding solve); ``tf``: the
        duration [s] of a solve from the quintic (None: the task's). A ``rest`` solve from the
        quintic (a flexible one: from the rigid path) that does not converge continues from
        longer durations
        (:func:`.duration_continuation.continue_in_duration`, ``TPBVPOptions.duration_rungs``).
        ``fallback``: as :meth:`solve`'s."""
        blocked = self._unresolvable(payload, stiffness, boundary, meter, tf)
        if blocked is not None:
            return blocked
        if boundary == "hold":
            return self._solve_hold(payload, stiffness, guess, meter, fallback)
        res = self._solve_rest(payload, stiffness, guess, meter, tf, fallback)
        if (guess is None and tf is None and self.options.duration_rungs > 0 and res.status in NOT_CONVERGED
                and not meter.exhausted):
            res = continue_in_duration(self, payload, res, meter, stiffness)
        return res

    def _unresolvable(self, payload: float, stiffness, boundary: str, meter: Meter,
                      tf: float | None = None) -> TrajectoryResult | None:
        """A failed result, without a solve, for a drive whose mode no mesh within the node cap
        resolves; None for every other drive.

        A stiff drive's mesh keeps omega h <= :data:`~.drive_mode.MAX_PHASE_STEP` (docs/model.md
        §4.2), so its first mesh has about omega tf / 2 nodes: 559,026 at K = 1e9 N m/rad on the
        default drives, whose solve allocated them all and ran out of memory, and 55,910 at
        K = 1e7, which ran for 4 minutes to its work cap. Such a drive is rigid for this move
        (the rigid model is the limit K -> infinity), which the message says, with the ways on.
        The result has the status MAX_NODES, the end states on a two-node mesh and zero work
        (for ``hold`` the same result relabelled: the model's states only, without the
        commanded-torque rows a solved `hold` path has).
        """
        mode = self.mode_at(stiffness)
        if not mode.stiff:  # every soft drive's solve: nothing to compute
            return None
        o = self.options
        duration = self.robot.task.tf if tf is None else float(tf)
        need = int(graded_nodes(duration, o.initial_nodes, mode.fastest).size)
        if need <= o.max_nodes:
            return None
        t_start, cpu_start, calls = time.perf_counter(), time.process_time(), self._calls()
        K, x0, xf, params, stats, label = self._prologue(payload, stiffness, "rest")
        k = float(np.max(np.atleast_1d(K)))
        message = (f"not solved: the drive mode of K = {k:g} N m/rad (omega = {mode.fastest:.4g} rad/s, "
                   f"{mode.phase:.3g} rad over the {duration:g} s move) needs a first mesh of {need:,} nodes "
                   f"(omega h <= {MAX_PHASE_STEP:g}), more than the node cap max_nodes = {o.max_nodes:,}. A drive this "
                   "stiff moves as a rigid one (the rigid model is the limit K -> infinity): use the rigid model, or "
                   "the direct method (its spring coordinates stay accurate at any K), or raise the node cap (max_nodes, "
                   "--max-nodes)")
        self.progress(f"[{label} m_p={payload:g} kg] {message}")
        nx = self.nx
        t = np.array([0.0, duration])
        y = np.zeros((2 * nx, 2))
        y[:nx] = np.column_stack([x0, xf])
        sol = BVPOutcome(x=t, y=y, status=BVPStatus.MAX_NODES, niter=0, rms_residuals=np.full(1, np.inf),
                         message=message)
        stats["first_mesh_nodes"] = need
        self._account(stats, sol, meter, t_start, cpu_start, calls)
        res = self._result(sol, payload, K, "rest", x0, xf, params, stats, completed=False, meter=meter)
        return res if boundary == "rest" else dataclasses.replace(res, boundary=boundary)

    def _solve_rest(self, payload: float, stiffness, guess: TrajectoryResult | None, meter: Meter,
                    tf: float | None = None, fallback: bool = True) -> TrajectoryResult:
        """The ``rest`` TPBVP (``tf``: the duration of a start from the quintic, None: the task's;
        ``fallback``: as :meth:`solve`'s)."""
        t_start, cpu_start, calls = time.perf_counter(), time.process_time(), self._calls()
        o = self.options
        K, x0, xf, params, stats, label = self._prologue(payload, stiffness, "rest")
        nx = self.nx

        if (o.tension and guess is not None and guess.torque_state is not None and guess.model == self.kind
                and guess.boundary == "rest"):  # warm-start the torque-state system from its last solution
            taut = self._torque_state_stage(None, x0, xf, params, stats=stats, label=label, payload=payload,
                                            meter=meter, warm=guess)
            sol, barrier, completed, x0a, xfa, params = taut
            self._account(stats, sol, meter, t_start, cpu_start, calls)
            return self._result(sol, payload, K, "rest", x0a, xfa, params, stats, completed=completed, meter=meter,
                                barrier=barrier, machinery="hold")
        if guess is None and self.kind == "flexible":
            if self._rigid is None:
                # the seed without the tension bounds: the flexible solve keeps the tensions
                # with its own barrier, and a rigid seed that must hold them fails first where
                # they bind (tf = 0.6 s, 6 kg: the rigid tightening stage ran to its work cap
                # twice, and the flexible solve had no seed; torque-only it converges)
                self._rigid = TPBVPSolver(self.robot, "rigid", dataclasses.replace(o, tension=False), self.progress)
            self.progress(f"[{label} m_p={payload:g} kg] seeding from the rigid model")
            guess = self._rigid._solve(payload, None, "rest", None, meter, tf=tf)
            stats["newton_iterations"] += guess.stats["newton_iterations"]
        if guess is None:
            t = np.linspace(0.0, self.robot.task.tf if tf is None else float(tf), o.initial_nodes)
            y = np.zeros((2 * nx, t.size))
            y[:2 * self.robot.kinematics.nx] = quintic_guess(x0, xf, self.robot.kinematics.nx, t)
            schedule = [(0.0, 0.0)] + [(1.0, e) for e in self._smoothing(params)] if o.bounds else [(0.0, 0.0)]
        else:
            if guess.model == "rigid" and self.kind == "flexible":
                t, y = flexible_from_rigid(self.robot, guess, params, self.options.R,
                                           consistent=self._mode(params).stiff)
                t, y = self._remesh(t, y, params)
            else:  # same model: its converged mesh, thinned (TPBVPOptions.warm_nodes)
                t, y = self._warm(guess.t, np.vstack([guess.x, guess.psi]), params)
            schedule = [(1.0 if o.bounds else 0.0, self._width("rest", params))]
        barrier = self._guess_barrier(guess) if (o.tension and self.system.tension_barrier
                                                 and guess is not None and guess.model == self.kind) else NO_BARRIER
        # a start from a direct path with the final barrier that fails is retried with a wider
        # barrier (below), not through the smoothing schedule, which diverged or stalled from it
        # (eps = 1 N m makes a payload near the capacity infeasible) and spent the work cap on it
        direct = (guess is not None and guess.method == "direct" and barrier == o.barrier_final
                  and barrier[0] > 0)
        sol, completed = self._homotopy(t, y, x0, xf, params, schedule, ev=self.evaluator, stats=stats,
                                        label=label, payload=payload, meter=meter,
                                        tried_full=guess is None or direct or not fallback, barrier=barrier)
        halving = None
        if direct and not completed and not sol.status.abandoned and not meter.exhausted:
            # a direct path's tensions sit on their bounds, in the final barrier's relaxed part:
            # once more from it with a wider barrier, tightened by halves
            barrier, halving = DIRECT_SEED_BARRIER, HALVING_TIGHTEN
            self.progress(f"[{label} m_p={payload:g} kg] once more from the direct path with the barrier "
                          f"mu={barrier[0]:g} delta={barrier[1]:g} N, tightened by halves")
            sol, completed = self._homotopy(t, y, x0, xf, params, schedule, ev=self.evaluator, stats=stats,
                                            label=label, payload=payload, meter=meter, tried_full=True,
                                            barrier=barrier)
            stats["direct_seed_retry"] = True
        if completed:
            sol, barrier, completed = self._tension_stages(sol, x0, xf, params, barrier, boundary="rest",
                                                           stats=stats, label=label, payload=payload, meter=meter,
                                                           schedule=halving)
        machinery = "rest"
        taut = self._torque_state_stage(sol, x0, xf, params, stats=stats, label=label, payload=payload,
                                        meter=meter) if completed else None
        if taut is not None:  # the tensions depend on the torque: solved with the torque as a state
            sol, barrier, completed, x0, xf, params = taut
            machinery = "hold"
        self._account(stats, sol, meter, t_start, cpu_start, calls)
        return self._result(sol, payload, K, "rest", x0, xf, params, stats, completed=completed, meter=meter,
                            barrier=barrier, machinery=machinery)

    def _calls(self) -> tuple[int, int]:
        """Right-hand side and Jacobian calls made so far on this solver's evaluators (`rest`, and
        `hold` once built)."""
        evs = [self.evaluator] + ([self._hold[1]] if self._hold is not None else [])
        return sum(e.n_rhs_calls for e in evs), sum(e.n_jac_calls for e in evs)

    def _account(self, stats: dict, sol, meter: Meter, t_start: float, cpu_start: float,
                 calls: tuple[int, int]) -> None:
        """Record what a solve cost: the deterministic work, the evaluator calls since ``calls``
        (:meth:`_calls` at its start: the calls of this solve on either system, not of the
        solver's earlier solves), and the (informative) times."""
        stats["wall_time_s"] = time.perf_counter() - t_start
        stats["cpu_time_s"] = time.process_time() - cpu_start
        stats["node_evaluations"] = int(meter.evaluations)
        stats["max_evaluations"] = meter.max_evaluations
        stats["nodes"] = int(sol.x.size) if sol is not None else 0
        now = self._calls()
        stats["n_rhs_calls"], stats["n_jac_calls"] = now[0] - calls[0], now[1] - calls[1]

    # ------------------------------------------------------------------ post-process
    def _result(self, sol, payload, K, boundary, x0, xf, params, stats, completed,
                meter: Meter, holding: tuple | None = None,
                barrier: tuple[float, float] = NO_BARRIER, machinery: str | None = None) -> TrajectoryResult:
        """The trajectory result of a finished solve (``holding``: the end torques of ``hold``;
        ``barrier``: the (mu, delta) of the tension barrier it was solved with; ``machinery``:
        the system it was solved with, if not that of ``boundary``: ``hold`` for a ``rest``
        solve with the torque as a state, whose result keeps the model's states and costates)."""
        o, nx = self.options, self.nx
        machinery = boundary if machinery is None else machinery
        system, ev = self._machinery(machinery)
        ns = system.n_state
        width = self._width(machinery, params)
        p = self._params(params, 1.0 if o.bounds else 0.0, width, barrier)
        p_effort = self._params(params, 1.0 if o.bounds else 0.0, width) if barrier[0] > 0 else p
        t, y = sol.x, sol.y
        c = ev.control(y, p)
        N = t.size
        tension = self._tensions(y, c["tau"], params)
        w = np.asarray(self.model.motor_speed.map(N)(y[:nx]))
        lengths = np.asarray(self.robot.kinematics.lengths.map(N)(y[:self.robot.kinematics.nx]))
        L = np.asarray(system.hamiltonian.map(N)(y, p_effort)[1]).ravel()  # the effort, without the barrier
        cost = float(np.trapezoid(L, t))
        barrier_cost = (float(np.trapezoid(np.asarray(system.hamiltonian.map(N)(y, p)[1]).ravel() - L, t))
                        if barrier[0] > 0 and N else 0.0)
        # what the smoothing changes: the torques of the exact clip at the same states and costates
        exact = ev.control(y, self._params(params, 1.0 if o.bounds else 0.0, 0.0))["tau"]
        stats["epsilon"] = width
        mode = self._mode(params)
        stats["drive_mode"] = mode.as_dict()
        if mode.zeta > 0 and N:  # the share of the cost that the damping term adds (docs/model.md §4.2)
            layout = system.layout
            plain = p_effort.copy()
            plain[layout.slices()["twist_damping"]] = 0.0
            L0 = np.asarray(system.hamiltonian.map(N)(y, plain)[1]).ravel()
            stats["drive_mode"]["damping_cost"] = float(np.trapezoid(L - L0, t))
        stats["accuracy_threshold"] = o.accuracy  # what TrajectoryResult.verified tests the replay against
        stats["clip_torque_gap_Nm"] = float(np.max(np.abs(c["tau"] - exact))) if N else 0.0
        converged = sol.status == 0 and bool(np.all(np.isfinite(y)))
        # the replay of a diverged solution can take minutes and means nothing: skip it
        tau_mid = self._midpoint_torques(sol, p, ev) if np.all(np.isfinite(y)) else \
            np.full((c["tau"].shape[0], max(N - 1, 0)), np.nan)
        if converged:
            accuracy, rep = self._accuracy(t, c["tau"], tau_mid, x0, xf, params)
            replay_tension = self._tensions(rep.x, rep.tau, params)
        else:
            accuracy, replay_tension = float("inf"), np.zeros((self.robot.n, 0))
        max_res = float(np.max(sol.rms_residuals)) if sol.rms_residuals.size else float("nan")
        slack_mesh = float(np.min(self._slack(tension))) if N else float("nan")
        slack_replay = float(np.min(self._slack(replay_tension))) if replay_tension.size else float("nan")
        mu, delta = barrier
        stats["tension"] = {
            "required": bool(o.tension), "barrier": bool(system.tension_barrier),
            "min_tension_N": self.robot.drives.min_tension, "max_tension_N": self.robot.drives.max_tension,
            "barrier_mu": mu, "barrier_delta": delta if mu > 0 else None,
            "gap_bound": float(mu * self.robot.n * (t[-1] - t[0])) if mu > 0 and N else 0.0,
            "barrier_cost": barrier_cost,
            "min_slack_mesh_N": slack_mesh, "min_slack_replay_N": slack_replay,
            "min_tension_replay_N": float(np.min(replay_tension)) if replay_tension.size else None}
        hold_gap = 0.0
        if boundary == "hold":  # the applied torque must equal the holding torque at both ends
            tau0, tauf = holding
            hold_gap = float(max(np.max(np.abs(c["tau"][:, 0] - tau0)), np.max(np.abs(c["tau"][:, -1] - tauf))))
        checks = Checks(completed=completed, accuracy=accuracy,
                        bound_violation=float(max(np.max(c["tau"] - c["upper"]), np.max(c["lower"] - c["tau"]), 0.0)),
                        slack_mesh=slack_mesh, slack_replay=slack_replay,
                        min_tension_mesh=float(np.min(tension)) if tension.size else float("nan"),
                        hold_gap=hold_gap, barrier_mu=mu)
        status, message = classify(sol, checks, o, meter)
        if not converged:  # a diverged iterate's tensions are no result: kept apart, as in summary()
            ten = stats["tension"]
            ten["last_iterate"] = {k: ten[k] for k in ("min_slack_mesh_N", "min_slack_replay_N",
                                                       "min_tension_replay_N")}
            ten.update({k: None for k in ten["last_iterate"]})
        K_out = None if self.kind == "rigid" else float(np.atleast_1d(K)[0])
        stats["hold_gap_Nm"] = hold_gap
        keep = slice(0, ns) if machinery == boundary else slice(0, nx)  # a torque-state rest: the model's rows
        return TrajectoryResult(
            model=self.kind, payload=float(payload), stiffness=K_out, boundary=boundary, t=t,
            x=y[keep], psi=y[ns:][keep], tau=c["tau"], tau_mid=tau_mid, upper=c["upper"], lower=c["lower"], tension=tension,
            cable_lengths=lengths, motor_speed=w, success=status is SolveStatus.SUCCESS, status=status,
            message=message, accuracy=accuracy, max_residual=max_res, cost=cost, stats=stats,
            torque_state=None if machinery == boundary else np.vstack([y[nx:ns], y[ns + nx:]]))

    def _midpoint_torques(self, sol, p, ev: MeshEvaluator) -> np.ndarray:
        """The control law on the collocation solution at the interval midpoints (n, N - 1);
        the mean of the node torques where the back end returned no interpolant."""
        t = sol.x
        if t.size < 2:
            return np.zeros((self.robot.n, 0))
        if sol.interpolant is None:
            return midpoint_linear(ev.control(sol.y, p)["tau"])
        return ev.control(sol.interpolant(0.5 * (t[:-1] + t[1:])), p)["tau"]

    def _accuracy(self, t, tau, tau_mid, x0, xf, params):
        """Eq. 18: replay the torques open loop through the state equation.

        x' = f(x, tau(t)) from x(0) = x0, with tau(t) the one torque interpolant of
        :mod:`.replay` (quadratic through the control law at the nodes and midpoints,
        docs/model.md section 4); returns 1/2 |x(tf) - xf|^2 over the model states.
        (Integrating the Hamiltonian system itself forward is unstable for the `hold`
        system, whose torque-rate costates grow like exp(t sqrt(R/R_u)).)

        Returns:
            (accuracy, the replay's :class:`~cable_robot.solvers.simulate.SimulationResult`).
        """
        if self._step is False:
            self._step = (compiled_step(self._hmodel, self._theta, progress=self.progress)
                          if self.options.backend == "c" else None)
        rep = replay(self.model, x0[:self.nx], params, t, tau, tau_mid, step=self._step)
        return terminal_error(rep, xf[:self.nx]), rep

    # ------------------------------------------------------------------ hold
    def _solve_hold(self, payload: float, stiffness, guess: TrajectoryResult | None,
                    meter: Meter, fallback: bool = True) -> TrajectoryResult:
        """The `hold` TPBVP: commanded torque as a state, fixed to the holding torques
        (``fallback``: as :meth:`solve`'s)."""
        t_start, cpu_start, calls = time.perf_counter(), time.process_time(), self._calls()
        o = self.options
        K, x0, xf, params, stats, label = self._prologue(payload, stiffness, "hold")
        X0, Xf = x0[:self.robot.kinematics.nx], xf[:self.robot.kinematics.nx]
        eps = self._width("hold", params)
        holding = (self.robot.holding_torques(X0, payload), self.robot.holding_torques(Xf, payload))
        ends = []
        for x_end, tau_hold in zip((x0, xf), holding):  # commanded torques whose smoothed clip holds the load
            upper, lower = (np.asarray(v).ravel() for v in self.model.bounds(x_end[:self.nx], float(o.pull_only)))
            try:
                ends.append(np.r_[x_end, inverse_smooth_clip(tau_hold, lower, upper, eps)])
            except ParameterError:  # no admissible command holds it: the exact values, judged by _result
                ends.append(np.r_[x_end, tau_hold])
        x0a, xfa = ends
        system, ev = self._machinery("hold")
        same = guess is not None and guess.model == self.kind
        rest_seed = None
        if same and guess.boundary == "hold" and guess.method == "indirect":
            t, y = self._warm(guess.t, np.vstack([guess.x, guess.psi]), params)
        else:  # seeded by a rest path, or by a direct one (which has no torque states)
            rest = guess if (same and (guess.boundary == "rest" or guess.method == "direct")) \
                else self._solve(payload, K, "rest", guess, meter, fallback=fallback)
            rest_seed = rest
            stats["newton_iterations"] += rest.stats.get("newton_iterations", 0)
            self.progress(f"[{label} m_p={payload:g} kg] seeded by the rest solution ({rest.status.name})")
            t, y = self._torque_state_seed(rest.t, rest.x, rest.tau, rest.psi, params)
        schedule = [(1.0 if o.bounds else 0.0, eps)]
        barrier = NO_BARRIER
        if o.tension:  # the barrier its seed had, or the final one if the seed was a rest barrier path
            src = guess if (same and guess.boundary == "hold" and guess.method == "indirect") else rest_seed
            mu = self._guess_barrier(src)[0] if src is not None else 0.0
            barrier = o.barrier_final if mu > 0 else NO_BARRIER
        sol, completed = self._homotopy(t, y, x0a, xfa, params, schedule, ev=ev, stats=stats, label=label,
                                        payload=payload, meter=meter, tried_full=not fallback, barrier=barrier)
        if completed:
            sol, barrier, completed = self._tension_stages(sol, x0a, xfa, params, barrier, boundary="hold",
                                                           stats=stats, label=label, payload=payload, meter=meter)
        self._account(stats, sol, meter, t_start, cpu_start, calls)
        return self._result(sol, payload, K, "hold", x0a, xfa, params, stats, completed=completed, meter=meter,
                            holding=holding, barrier=barrier)

    # ------------------------------------------------------------------ continuation
    def solve_continued(self, payload: float, stiffness=None, boundary: str = "rest",
                        guess: TrajectoryResult | None = None, **kwargs) -> TrajectoryResult:
        """Solve, continuing in payload and stiffness if the direct jump from ``guess`` fails
        (:func:`cable_robot.solvers.continuation.solve_continued`, which takes the keywords)."""
        from .continuation import solve_continued

        return solve_continued(self, payload, stiffness, boundary, guess, **kwargs)
