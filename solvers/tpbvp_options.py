"""Options of the indirect method (:class:`TPBVPOptions`, used by :mod:`.tpbvp`).

A frozen dataclass, validated when it is made: the collocation back end and its
tolerances, the node and work caps, the optional time limit (a safety net), the
smoothing schedule of the torque clip and the `hold` clip width.
"""

from __future__ import annotations

import dataclasses

from ..errors import ParameterError
from .bvp.budget import Meter

#: Default work cap of one solve [node evaluations]; see :class:`TPBVPOptions`.
DEFAULT_MAX_EVALUATIONS = 1_000_000


@dataclasses.dataclass(frozen=True)
class TPBVPOptions:
    """Options of the indirect solver.

    Attributes:
        bvp: The collocation solver: ``"native"`` (default,
            :mod:`cable_robot.solvers.bvp.collocation`: block-structured LU, node removal) or
            ``"scipy"`` (``scipy.integrate.solve_bvp``, kept as the reference). Both use
            the same 4th-order collocation and residual estimate.
        tol: Relative residual tolerance of the collocation cubic. 1e-4 meets the Eq. 18 accuracy 1e-6 on
            the default robot; 1e-6 needs about 10,000 nodes for the flexible model.
        bc_tol: Boundary-condition tolerance.
        max_nodes: Node cap of the collocation mesh (solve_bvp's sparse LU runs out of
            memory beyond about 15,000 nodes of the flexible model; the native solver fits
            20,000 in about 1 GB).
        accuracy: epsilon of Eq. 18.
        smoothing: Schedule of clip widths [N m], decreasing; the last is the final width
            epsilon of every solution (0: the exact clip). A width > 0 keeps the torques
            strictly inside the motor line (:func:`cable_robot.solvers.hamiltonian.smooth_clip`)
            and the Newton iteration smooth where they saturate; the result reports
            epsilon and the largest torque difference to the exact clip at the same
            costates (``stats["epsilon"]``, ``stats["clip_torque_gap_Nm"]``).
        initial_nodes: Nodes of a fresh (or re-meshed warm-start) grid.
        warm_nodes: A warm start from a solution of the same model is thinned (every other
            node dropped, so it stays dense where it was dense) while it has more than this
            many nodes (None: only to half of ``max_nodes``). The first Newton steps, which
            carry the solution to the new payload and evaluate Jacobians, then run on a
            quarter of the nodes, and the refinement passes after them evaluate none
            (:mod:`cable_robot.solvers.bvp.collocation`): the 13 kg K = 20 solve from the 12 kg
            one took about 1 s from 638 of its 2,549 nodes against 1.85 s from all of them
            (``benchmarks/bench_tpbvp.py``). Thinning further was faster still (0.8 s from
            41 nodes) but moved a K = 5 capacity try by one bisection step.
        backend: ``"c"`` (generated C) or ``"vm"`` (CasADi virtual machine).
        costate: ``"minimized"`` (dH*/dx) or ``"paper"`` (dH/dx at fixed tau).
        W: Diagonal state weights (nx,), default 0.
        R: Diagonal torque weights (n,), default 1.
        pull_only: Enforce tau >= 0.
        bounds: Enforce the motor speed-torque line.
        include_jdot: Keep the Jd Xd term of the flexible model.
        bound_tol: Allowed bound violation [N m] when checking a result.
        max_evaluations: Work cap of one solve [node evaluations]: the mesh nodes at which
            the right-hand side or its Jacobian is evaluated, summed over every call of
            the solve (all continuation stages, and the rigid seed of a flexible solve).
            A solve past it stops with ``WORK_LIMIT``. The count is the same on every
            machine, so the outcome is too (:mod:`cable_robot.solvers.bvp.budget`). None: no cap (a solve
            still ends when its mesh passes ``max_nodes``). A Newton iteration on m nodes
            costs about 4 m to 6 m (nodes and midpoints, right-hand side and Jacobian), so
            the default allows some 40 iterations on a 5,000-node mesh (one to two and a
            half minutes of CPU for the 48-state flexible system with the native solver on
            the 2-core machine it was measured on).
        hold_epsilon: Final clip width of the ``hold`` solutions [N m] (None: ``epsilon``).
            The commanded torque of ``hold`` is clipped to the motor line; with the exact
            clip its costate loses all but the rate-penalty signal wherever the clip is
            active, and the TPBVP stopped converging 7-11 % below the static capacity. A
            width > 0 keeps it smooth; the end values of the commanded torque are set so
            that the smoothed clip applies exactly the holding torques
            (:func:`cable_robot.solvers.hamiltonian.inverse_smooth_clip`).
        tension: Require every cable tension within its bounds [T_min, T_max] (the
            ``[drives]`` keys ``min_tension``, default 0 N, and ``max_tension``, default none;
            docs/model.md section 3). A result whose tension leaves them, on the mesh or on
            the replayed path, fails with ``TENSION_VIOLATED``. Where the tension is a
            function of the state (flexible drives; every ``hold`` system) a solution that
            leaves the bounds is continued through the relaxed log barrier of
            :mod:`cable_robot.solvers.hamiltonian` (``barrier``, ``barrier_relax``). False:
            the torque-only definition of the paper's table (tensions reported, not required).
        barrier: Schedule of the tension barrier weight mu [N^2 m^2], decreasing, > 0; the last
            is the final weight of a solution whose unconstrained path leaves the tension
            bounds. The cost of the result is then within about n mu tf of the
            tension-constrained optimum (``stats["tension"]["gap_bound"]``).
        barrier_relax: The relaxation width delta [N] of each stage of ``barrier`` (same length,
            decreasing, > 0): below a slack of delta the barrier is continued by a quadratic,
            so that an infeasible iterate is defined.
        barrier_cap: sigma [N]: the barrier acts only on slacks below it (it is 0, with zero
            slope and curvature, above), so it does not pull up the tensions far from their
            bounds.
        barrier_tighten: How many times a converged barrier solution whose tension still
            leaves its bounds is solved again with delta / 10 (near the capacity the relaxed
            barrier's finite slope at zero slack lets the optimum dip below T_min).
        tension_tol: Allowed tension violation [N] when checking a result.
        drive_damping: Damping ratio zeta of the drive-mode damping term of a flexible
            solve's cost (docs/model.md §4.2, :mod:`cable_robot.solvers.drive_mode`); None
            (the default): 1 for a stiff drive, 0 (the paper's minimum effort) otherwise.
        stiff_epsilon: Least final clip width of a stiff drive's solutions [N m] (the exact
            clip's kinks excite its mode).
        duration_rungs: How many longer durations a ``rest`` solve without a warm start (from
            the quintic; a flexible one, from the rigid path) that does not converge tries
            next, each ``duration_growth`` times the one before, before it continues back to
            the move's own duration from the first that converges
            (:mod:`cable_robot.solvers.duration_continuation`). 0: none. A move too short for
            the quintic start (tf = 0.6 s on the bundled robot, even at 0 kg) is then reached
            from a longer one; every solve is charged to the same work cap.
        duration_growth: The ratio of one duration rung to the next (> 1).
        time_limit: Safety-net CPU-time limit of one solve [s] (None, the default: none),
            checked at every model evaluation. A solve past it stops with ``TIME_LIMIT``,
            which depends on the machine; a payload search stops at such a try and
            reports it instead of counting the payload as infeasible.
    """

    bvp: str = "native"
    tol: float = 1e-4
    bc_tol: float = 1e-9
    max_nodes: int = 20_000
    accuracy: float = 1e-6
    smoothing: tuple[float, ...] = (1.0, 0.3, 0.1, 0.03, 0.01, 0.0)
    initial_nodes: int = 51
    warm_nodes: int | None = 800
    backend: str = "c"
    costate: str = "minimized"
    W: tuple[float, ...] | None = None
    R: tuple[float, ...] | None = None
    pull_only: bool = True
    bounds: bool = True
    include_jdot: bool = True
    bound_tol: float = 1e-6
    max_evaluations: int | None = DEFAULT_MAX_EVALUATIONS
    time_limit: float | None = None
    hold_epsilon: float | None = 0.05
    tension: bool = True
    barrier: tuple[float, ...] = (1.0, 0.1, 0.01)
    barrier_relax: tuple[float, ...] = (1.0, 0.3, 0.1)
    barrier_cap: float = 10.0
    barrier_tighten: int = 3
    tension_tol: float = 1e-6
    drive_damping: float | None = None
    stiff_epsilon: float = 0.01
    duration_rungs: int = 3
    duration_growth: float = 1.5

    def __post_init__(self) -> None:
        for name in ("smoothing", "barrier", "barrier_relax"):  # schedules: a sequence of numbers
            seq = getattr(self, name)
            if isinstance(seq, (str, bytes)) or not isinstance(seq, (tuple, list)):
                raise ParameterError(f"{name} must be a tuple of numbers (a schedule, e.g. ({seq!r},)), got {seq!r}",
                                     value=seq, name=name)
        for name in ("tol", "bc_tol", "accuracy", "bound_tol"):  # tolerances: finite and > 0
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v < float("inf")):
                raise ParameterError(f"{name} must be a finite number > 0, got {v!r}", value=v, name=name)
        for name, lowest in (("initial_nodes", 2), ("barrier_tighten", 0), ("duration_rungs", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lowest:
                raise ParameterError(f"{name} must be an int >= {lowest}, got {v!r}", value=v, name=name)
        if self.backend not in ("c", "vm"):
            raise ParameterError(f"backend must be 'c' (generated C) or 'vm' (CasADi virtual machine), got "
                                 f"{self.backend!r}", value=self.backend, name="backend")
        if self.costate not in ("minimized", "paper"):
            raise ParameterError(f"costate must be 'minimized' or 'paper', got {self.costate!r}", value=self.costate,
                                 name="costate")
        mu, de = tuple(self.barrier), tuple(self.barrier_relax)
        for name, seq in (("barrier", mu), ("barrier_relax", de)):
            if not seq or any(not (v > 0 and v < float("inf")) for v in seq) or any(a < b for a, b in zip(seq, seq[1:])):
                raise ParameterError(f"{name} must be a non-empty decreasing schedule of values > 0, got {seq}",
                                     value=seq, name=name)
        if len(mu) != len(de):
            raise ParameterError(f"barrier and barrier_relax must have one entry per stage, got {len(mu)} and "
                                 f"{len(de)}", value=(mu, de), name="barrier_relax")
        if not (de[0] < self.barrier_cap < float("inf")):
            raise ParameterError(f"barrier_cap must be finite and above every barrier_relax width, got "
                                 f"{self.barrier_cap!r}", value=self.barrier_cap, name="barrier_cap")
        if not self.tension_tol >= 0:
            raise ParameterError(f"tension_tol must be >= 0 N, got {self.tension_tol!r}", value=self.tension_tol,
                                 name="tension_tol")
        if isinstance(self.max_nodes, bool) or not (isinstance(self.max_nodes, int) and self.max_nodes >= 2):
            raise ParameterError(f"max_nodes must be an int >= 2, got {self.max_nodes!r}", value=self.max_nodes,
                                 name="max_nodes")
        if self.warm_nodes is not None and not (isinstance(self.warm_nodes, int) and self.warm_nodes >= 2):
            raise ParameterError(f"warm_nodes must be an int >= 2 or None, got {self.warm_nodes!r}",
                                 value=self.warm_nodes, name="warm_nodes")
        if self.bvp not in ("native", "scipy"):
            raise ParameterError(f"bvp must be 'native' or 'scipy', got {self.bvp!r}", value=self.bvp, name="bvp")
        sm = self.smoothing
        if not sm or any(not e >= 0 for e in sm) or any(a < b for a, b in zip(sm, sm[1:])):
            raise ParameterError(f"smoothing must be a non-empty decreasing schedule of widths >= 0 N m (the last is "
                                 f"the final epsilon; 0 = exact clip), got {sm}", value=sm, name="smoothing")
        if self.max_evaluations is not None and (isinstance(self.max_evaluations, bool) or not (
                isinstance(self.max_evaluations, int) and self.max_evaluations > 0)):
            raise ParameterError(f"max_evaluations must be a positive int [node evaluations] or None, "
                                 f"got {self.max_evaluations!r}", value=self.max_evaluations, name="max_evaluations")
        if self.hold_epsilon is not None and not self.hold_epsilon >= 0:
            raise ParameterError(f"hold_epsilon must be >= 0 N m or None, got {self.hold_epsilon!r}",
                                 value=self.hold_epsilon, name="hold_epsilon")
        d = self.drive_damping
        if d is not None and (isinstance(d, bool) or not isinstance(d, (int, float)) or not (0 <= d < float("inf"))):
            raise ParameterError(f"drive_damping must be a damping ratio >= 0 or None (automatic: 1 for a stiff "
                                 f"drive), got {d!r}", value=d, name="drive_damping")
        e = self.stiff_epsilon
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not (0 <= e < float("inf")):
            raise ParameterError(f"stiff_epsilon must be a clip width >= 0 N m, got {e!r}", value=e,
                                 name="stiff_epsilon")
        g = self.duration_growth
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not (1 < g < float("inf")):
            raise ParameterError(f"duration_growth must be a ratio > 1, got {g!r}", value=g, name="duration_growth")
        if self.time_limit is not None and not self.time_limit > 0:
            raise ParameterError(f"time_limit must be > 0 s or None (no limit), got {self.time_limit!r}",
                                 value=self.time_limit, name="time_limit")

    @property
    def barrier_final(self) -> tuple[float, float]:
        """The final (mu [N^2 m^2], delta [N]) of the tension barrier."""
        return float(self.barrier[-1]), float(self.barrier_relax[-1])

    @property
    def epsilon(self) -> float:
        """The final clip width [N m] (the last entry of ``smoothing``)."""
        return float(self.smoothing[-1])

    def final_width(self, boundary: str) -> float:
        """The final clip width of a ``boundary`` solution [N m] (0 with the bounds off)."""
        if not self.bounds:
            return 0.0
        if boundary == "hold" and self.hold_epsilon is not None:
            return float(self.hold_epsilon)
        return self.epsilon

    def stiff_width(self, boundary: str) -> float:
        """The final clip width of a stiff drive's ``boundary`` solution [N m]: at least
        ``stiff_epsilon`` (0 with the bounds off)."""
        width = self.final_width(boundary)
        return max(width, float(self.stiff_epsilon)) if self.bounds else width

    def stiff_smoothing(self) -> tuple[float, ...]:
        """The smoothing schedule of a stiff drive: ``smoothing`` down to ``stiff_width("rest")``."""
        end = self.stiff_width("rest")
        return tuple(e for e in self.smoothing if e > end) + (end,)

    def warm_limit(self) -> int:
        """The node count a same-model warm start is thinned to (at most half of it stays)."""
        cap = self.max_nodes
        return cap if self.warm_nodes is None else min(cap, 2 * self.warm_nodes)

    def meter(self, max_evaluations: int | None = None, time_limit: float | None = None) -> Meter:
        """A fresh account for one solve: these caps, or the options' where an argument is None."""
        return Meter(max_evaluations=self.max_evaluations if max_evaluations is None else int(max_evaluations),
                     time_limit=self.time_limit if time_limit is None else float(time_limit))
