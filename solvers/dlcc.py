"""Dynamic load carrying capacity by repeated TPBVP solves (docs/model.md section 6, paper Fig. 2b).

A payload is *feasible* when its TPBVP converges with the Eq. 18 accuracy, all torques
inside their bounds and, by default (``require_tension``), every cable tension within its
bounds on the mesh and on the replayed path (``TrajectoryResult.success``). Two searches, both warm-starting each TPBVP from the last feasible
one:

- ``increment`` (the paper): from m0, raise the payload by a step until a payload fails;
  the DLCC is the last feasible payload (resolution: the step).
- ``bisect``: the same stepping brackets the limit, then bisection narrows the bracket
  to ``tol`` [kg]. If the bracket's upper end failed and was never tried from a neighbour
  as near as the bracket's feasible end (only from a farther one, from its seed, or from
  the solver's own start), it is tried once more from that end, and the search goes on
  above it if it converges: a warm start from 1 kg below can run out of work where one
  from 0.06 kg below converges (K = 5 with the tension bounds, 23 kg from 22 kg), and one
  from 0.125 kg below stall where one from 0.062 kg below converges (K = 20 N m/rad at
  tf = 0.6 s: 6.611 kg from 6.486 kg, and from its seed, in the bracket [6.549, 6.611] kg). A
  width within 1e-9 (relative) of ``tol`` counts as done, so the rounding of the last
  digit of a hint cannot decide whether one more try is made. A stiff drive's bracket
  narrows to ``tol / STIFF_TOL_DIVISOR`` (:data:`STIFF_TOL_DIVISOR`), and so does, once it
  has closed, a bracket below the hint's jump payload (:data:`SHORT_TOL_DIVISOR`). Given
  a ``hint`` (the direct method's DLCC), it jumps to just below it and climbs from there
  in steps of ``tol`` that double after every feasible try up to a quarter of the jump's
  margin below the hint (so with the default margin of 2 tol they stay ``tol``, and one
  infeasible try ends the search), and double freely above the hint. A bracket that closes
  more than :data:`PROBE_GAP` below the hint is probed above its failed end (two payloads,
  each from its feasible end, continued in payload if that warm start fails; at most
  :data:`MAX_PROBES` in a search), and the search goes on
  from a probe that holds: near a short move's capacity a warm try converges or diverges by
  the payload's last digits.

For ``hold`` a payload above the static capacity (:meth:`cable_robot.robot.Robot.static_capacity`)
is infeasible without a solve: the motors must hold the load at both ends.

Near the limit a failing TPBVP can grow to thousands of nodes; each try is capped by
``TPBVPOptions.max_nodes`` and by a work cap in node evaluations
(``TPBVPOptions.max_evaluations``, optionally tightened by ``adaptive_limit``), and a
capped try counts as infeasible. Both caps count work, not time, so the same inputs give
the same tries and the same DLCC on every machine, however fast or loaded
(:mod:`cable_robot.solvers.bvp.budget`). The optional CPU-time ``time_limit`` is a safety net only: a
try that reaches it stops the search with :attr:`DLCCStatus.TIME_LIMIT`, and the result
says the DLCC is at least the last feasible payload; it is never counted as infeasible.
Every payload tried is recorded with the reason it failed. With ``partial_on_interrupt``
a Ctrl-C (:class:`KeyboardInterrupt`) ends the search with :attr:`DLCCStatus.INTERRUPTED`:
the tries that finished and the best feasible payload so far, not an exception.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from threadpoolctl import threadpool_limits

from ..errors import ParameterError
from ..names import boundary as parse_boundary
from .dlcc_result import DLCCResult, DLCCStatus, PayloadTry
from .result import SolveStatus, TrajectoryResult
from .tpbvp import TPBVPOptions, TPBVPSolver

__all__ = ["DLCCResult", "DLCCStatus", "PayloadSearch", "PayloadTry", "dlcc"]

#: How many times a failed start payload is halved before the search gives up (13 kg -> 0.8 kg).
DESCENT_HALVINGS = 4
#: The factor of each descent step from a failed start at the hint's jump (a short move whose
#: direct DLCC is below the task's payload), each try seeded by the hint's seed there. The
#: direct method carries every payload below its value, and a lighter payload keeps the cables
#: less taut (their static tension falls with it), so halving goes too far: K = 50 at tf = 0.6 s
#: failed at 6.92 kg with a cable 0.94 N below its bound, and held at 6.0 kg.
HINTED_DESCENT = 0.85
#: A stiff drive's bisection (docs/model.md §4.2) narrows its bracket to ``tol`` divided by
#: this, and its climb steps grow to twice that at most. Its warm tries reach only short
#: steps near the capacity: at K = 1,000 N m/rad and tf = 1 s the search's 0.1 kg step from
#: the jump (23.127 kg) diverged and ended it there, while a chain of 0.05 kg steps, halved
#: once, carried 23.752 kg (direct 23.842 kg).
STIFF_TOL_DIVISOR = 4

#: A bisection whose bracket closes below the hint's jump (its failed end at least tol / 2 below
#: ``hint - hint_margin``, short of where the direct method puts the capacity) narrows it
#: further by this factor, once, and its climb steps stay within twice that: a short move's
#: warm tries reach only short steps near the capacity, as a stiff drive's do (K = 20 N m/rad
#: at tf = 0.6 s: 6.819 kg failed from 6.736 kg at the work cap and closed the bracket, while a
#: chain of steps halved to 0.0125 kg carried 6.975 kg; direct 7.102 kg). A search that
#: reaches the jump's payload, as every search of the paper study does, is unchanged.
SHORT_TOL_DIVISOR = STIFF_TOL_DIVISOR

#: A bisection whose bracket has closed more than this fraction below the hint (the direct
#: DLCC, the sweep's agreement of 1 %) tries payloads above its failed end (:data:`PROBES`):
#: near a short move's capacity a warm try converges or not by the payload's last digits, not
#: by how far it is from its neighbour. K = 50 N m/rad at tf = 0.6 s: from the 6.6025 kg path,
#: 6.61685 kg diverged (and closed the bracket, 7.8 % below the direct 7.119 kg) while 6.605,
#: 6.61, 6.617, 6.65 and 6.70 kg converged, and a climb of 0.05 kg steps, halved on a failure,
#: carried 7.109 kg. A search that closes within it, as every search of the paper study does,
#: is unchanged.
PROBE_GAP = 0.01
#: Probes per closed bracket (at ``hi + j * step``, j = 1, 2, each from the bracket's feasible
#: end, continued in payload if that warm start fails), and in one search at most :data:`MAX_PROBES`.
PROBES = 2
MAX_PROBES = 6


def feasibility(res: TrajectoryResult, require_tension: bool, tension_tol: float = 1e-6) -> tuple[bool, str, str]:
    """The certificate of a carried move: a converged TPBVP that passes Eq. 18 with admissible
    torques (``res.success``) and, if ``require_tension``, every tension within its bounds to
    ``tension_tol`` [N] (the solver checks the mesh and the replay; this checks the slack again).

    Returns:
        ``(feasible, status name, message)``; the status is ``TENSION_VIOLATED`` where only the
        tensions fail.
    """
    feasible, status, message = res.success, res.status.name, res.message
    slack = (res.stats.get("tension") or {}).get("min_slack_mesh_N")
    slack = res.min_tension if slack is None else slack
    if feasible and require_tension and slack < -tension_tol:
        feasible, status = False, SolveStatus.TENSION_VIOLATED.name
        message = f"a cable tension leaves its bounds by {-slack:.3g} N (min tension {res.min_tension:.3g} N)"
    return feasible, status, message


def start_advice(status: str, *, descended: bool, pushed: bool, lowest: float,
                 hint: tuple[float, float, str | None] | None = None, mode=None) -> str:
    """What to do about a search whose starting payload, and every payload it descended to,
    failed (:attr:`DLCCStatus.START_INFEASIBLE`): the advice that ends its message.

    In this order: a start stopped by the node or work cap needs larger caps; a start that
    was not descended from needs a lower start; a descent on which every path made a cable
    push, with the tension barrier, may face tension bounds out of reach at any payload; a
    descent below the hint's jump, to payloads that the hint's source carries, failed in the
    indirect method, not in the robot (a move too short would fail the direct method too), and
    the message names the drive mode where there is one; otherwise no payload converged, and
    the move may be too short for the motors.

    Args:
        status: The status of the first try.
        descended: Whether the search halved the payload after it.
        pushed: Whether every try failed on a pushing cable (``TENSION_VIOLATED``), solved with
            the torque as a state and the tension barrier.
        lowest: The smallest payload that failed [kg].
        hint: ``(hint [kg], margin [kg], source or None)`` of a hinted search, else None.
        mode: The :class:`.drive_mode.DriveMode` of a flexible drive, else None.
    """
    if status in ("MAX_NODES", "WORK_LIMIT"):
        return "raise the node cap (max_nodes, --max-nodes) or the work cap (max_evaluations, --max-evaluations)"
    if not descended:
        return "start lower"
    if pushed:
        return ("every path tried makes a cable push, also solved with the torque as a state and the "
                "tension barrier (docs/model.md section 4.1): the tension bounds may be out of reach at "
                "any payload; the torque-only capacity (tension off) bounds the capacity from above, "
                "and the direct method estimates it")
    if hint is not None and lowest < hint[0] - hint[1]:
        value, _, source = hint
        swing = ""
        if mode is not None and mode.fastest > 0:
            swing = (f" (the drive mode swings at {mode.fastest:.4g} rad/s, {mode.phase:.4g} rad over the move; "
                     "docs/model.md section 4.2)")
        source = source or "the hint"
        rigid = "" if "rigid" in source else ", or the rigid model's DLCC as the limit of a stiff drive"
        return (f"{source} carries {value:.4g} kg over this move, so the payloads tried are likely within the "
                f"robot's reach: the indirect method does not converge on this drive{swing}; take {source}'s "
                f"value as the estimate{rigid}")
    return "no payload converged: the move may be too short for the motors (lengthen tf)"


class PayloadSearch:
    """Search the DLCC of one model by TPBVP solves.

    Args:
        solver: The TPBVP solver of the model.
        stiffness: K [N m/rad] for the flexible model.
        boundary: ``"rest"`` or ``"hold"``.
        require_tension: Require every tension within its bounds (None: as the solver's
            ``options.tension``). The solver certifies it (``TENSION_VIOLATED``, on the mesh
            and on the replayed path); the search checks the result's slack again.
        tension_tol: Tolerance of the tension check [N].
        progress: Message sink.
        adaptive_limit: Cap each try's work at this multiple of the most work a feasible
            try has taken so far (None: only the solver's ``max_evaluations``). Near the
            limit an infeasible payload runs until a cap stops it, so this cap sets the
            cost of every infeasible try. A capped try is infeasible, so a cap that is too
            tight makes the result conservative (lower), never too high; it counts node
            evaluations, so it is the same on every machine.
        min_evaluations: Floor of the adaptive cap [node evaluations].
        stop: Called before every try; True raises :class:`KeyboardInterrupt` there, which
            ends the search like Ctrl-C. For an interrupt that a library caught (IPOPT,
            CasADi) before it reached the search. While it is True, an exception out of a
            try also counts as the interrupt (NumPy turns a Ctrl-C inside CasADi's
            ``DM.__array__`` into a ``SystemError``).

    Raises:
        ParameterError: ``adaptive_limit`` below 1, ``min_evaluations`` not positive, or a
            ``require_tension`` that differs from the solver's ``options.tension``.
    """

    def __init__(self, solver: TPBVPSolver, stiffness=None, boundary: str = "rest", *,
                 require_tension: bool | None = None, tension_tol: float = 1e-6,
                 progress: Callable[[str], None] | None = None, adaptive_limit: float | None = None,
                 min_evaluations: int = 100_000, stop: Callable[[], bool] | None = None) -> None:
        if adaptive_limit is not None and not adaptive_limit >= 1:
            raise ParameterError(f"adaptive_limit must be >= 1 (a multiple of the most work of a feasible try) "
                                 f"or None, got {adaptive_limit}", value=adaptive_limit, name="adaptive_limit")
        if not (isinstance(min_evaluations, int) and min_evaluations > 0):
            raise ParameterError(f"min_evaluations must be a positive int [node evaluations], got {min_evaluations!r}",
                                 value=min_evaluations, name="min_evaluations")
        self.adaptive_limit = adaptive_limit
        self.min_evaluations = min_evaluations
        self.stop = stop
        self.solver = solver
        self.stiffness = stiffness
        self.boundary = parse_boundary(boundary).value
        if require_tension is not None and bool(require_tension) != solver.options.tension:
            raise ParameterError(f"require_tension={bool(require_tension)} needs a solver whose options say the same "
                                 f"(TPBVPOptions(tension={bool(require_tension)})): the solver keeps the tensions in "
                                 "bounds, or not, during the solve", value=require_tension, name="require_tension")
        self.require_tension = solver.options.tension if require_tension is None else bool(require_tension)
        self.tension_tol = tension_tol
        self.progress = progress or (lambda msg: None)
        self.tries: list[PayloadTry] = []
        self._best, self._hi, self._current = None, float("nan"), None  # what an interrupt keeps
        self._nearest: dict[float, float] = {}  # payload -> the nearest other payload a try of it started from
        self._seed: Callable[[float], TrajectoryResult | None] | None = None  # the running search's hint_seed
        K = "" if stiffness is None or solver.kind == "rigid" else f" K={float(np.atleast_1d(stiffness)[0]):g}"
        self._label = f"{solver.kind}{K} {boundary}"
        self.static_capacity = solver.robot.static_capacity() if boundary == "hold" else float("inf")

    def _try(self, payload: float, guess: TrajectoryResult | None,
             continued: bool = False, adaptive: bool = True) -> TrajectoryResult | None:
        """Solve one payload and judge it; None for a `hold` payload above the static capacity.
        ``adaptive``: cap its work by :meth:`_work_limit` (False: by the solver's own cap only)."""
        if self.stop is not None and self.stop():  # an interrupt a library swallowed: no new try
            raise KeyboardInterrupt("stop requested")
        t0, c0 = time.perf_counter(), time.process_time()
        cap = self.static_capacity
        if self.boundary == "hold" and payload > cap:
            # hold fixes tau = r T_s at both ends, which must lie under the motor line at
            # zero speed, tau_s: no trajectory exists, so no TPBVP is needed
            msg = (f"{payload:.4g} kg exceeds the static capacity {cap:.4g} kg: the motors cannot hold "
                   "the load at the ends (docs/model.md section 5)")
            self.tries.append(PayloadTry(payload=float(payload), feasible=False, status="STATIC_CAPACITY",
                                         message=msg, wall_time_s=time.perf_counter() - t0, nodes=0))
            self.progress(f"[dlcc {self._label}] try {len(self.tries)}: m_p = {payload:.4g} kg infeasible "
                          "(above the static capacity, not solved)")
            return None
        self._current = payload  # the try an interrupt cuts short
        if guess is not None and float(guess.payload) != float(payload):  # a neighbour's path, not its seed
            near = self._nearest.get(float(payload))
            if near is None or abs(float(guess.payload) - payload) < abs(near - payload):
                self._nearest[float(payload)] = float(guess.payload)
        limit = self._work_limit() if adaptive else self._full_cap()
        if continued:
            # a long jump: continue in payload if the direct warm start fails; the whole try
            # stays within about 1.5 caps (each solve half a cap, no new step after 1.5)
            res = self.solver.solve_continued(payload, self.stiffness, self.boundary, guess, max_solves=6,
                                              max_evaluations=None if limit is None else max(1, limit // 2),
                                              work_budget=None if limit is None else int(1.5 * limit))
        else:
            # no smoothing schedule after a failed warm start from a path of this model: it never
            # rescued a try (TPBVPSolver.solve)
            same = guess is not None and guess.model == self.solver.kind
            res = self.solver.solve(payload, self.stiffness, self.boundary, guess, max_evaluations=limit,
                                    fallback=not same)
        return self._judge(res, time.perf_counter() - t0, time.process_time() - c0, limit)

    def _try_below(self, payload: float, best: TrajectoryResult | None, expected: float | None):
        """A try of the increments or the bisection, warm-started from ``best``. If it fails at a
        payload below ``expected`` (the hint jump's payload: the direct method carries more),
        it is solved once more from the solver's own start (the quintic through the whole
        smoothing schedule), under the solver's whole work cap, and judged by that solve.
        A chain of warm starts can follow a branch of extremals that ends below the capacity:
        at tf = 0.8 s the rigid chain from 13 kg stopped at 15.69 kg (15.75 kg reached the
        work cap on 7,596 nodes) while the solve from the quintic converged at every payload
        up to 19.4 kg, on another branch (min tension 8 N against 3 N at 15.75 kg). For the
        rigid model only when the search's first try held. A flexible model's own start is its
        rigid path lifted, which near the capacity of a soft drive does not converge: every
        such retry ran to the work cap (K = 20 at tf = 0.8 s at 15.5 and 15.44 kg; on an
        optimised geometry at 19.5 and 20 kg, each spending the cap on the rigid solve and
        leaving the flexible one its 51-node first mesh). A flexible try is solved once more
        from the hint's seed at its payload instead (the direct minimum-effort path there),
        if the search has one: at tf = 0.6 s and K = 20 N m/rad the warm tries from 4.986 kg
        stalled at every payload up to 5.986 kg, and the seeded ones carried the search to
        6.361 kg (the direct value 7.102 kg)."""
        res = self._try(payload, best)
        if (expected is None or not payload < expected - 1e-9 or best is None or res is None or res.success
                or self._timed_out()):
            return res
        if self.solver.kind == "rigid" and self.tries[0].feasible:
            self.progress(f"[dlcc {self._label}] {payload:.4g} kg failed from {best.payload:.4g} kg, below the "
                          f"hint's {expected:.4g} kg: once more from the solver's own start")
            return self._try(payload, None, adaptive=False)  # a cold solve: the start's work says little
        seed = self._seed(payload) if self.solver.kind == "flexible" and self._seed is not None else None
        if seed is not None:
            self.progress(f"[dlcc {self._label}] {payload:.4g} kg failed from {best.payload:.4g} kg, below the "
                          f"hint's {expected:.4g} kg: once more from the hint's seed there")
            return self._try(payload, seed, adaptive=False)
        return res

    def _lightest_failure_above(self, payload: float) -> float:
        """The lightest payload above ``payload`` [kg] whose last try failed (nan if none)."""
        last = {t.payload: t.feasible for t in self.tries}  # a payload's last try decides
        return min((m for m, ok in last.items() if not ok and m > payload + 1e-12), default=float("nan"))

    def _stiff(self) -> bool:
        """Whether the search's drive is stiff (docs/model.md §4.2; False for a solver without modes)."""
        mode = self._mode()
        return bool(mode is not None and mode.stiff)

    def _mode(self):
        """The drive mode of the search's solves (:class:`.drive_mode.DriveMode`), or None (a
        rigid drive, or a solver without modes)."""
        mode_at = getattr(self.solver, "mode_at", None)
        return mode_at(self.stiffness) if self.solver.kind == "flexible" and mode_at is not None else None

    def _last_try(self, payload: float) -> PayloadTry | None:
        """The last try of ``payload`` (None if it was never tried)."""
        return next((t for t in reversed(self.tries) if t.payload == payload), None)

    def _full_cap(self) -> int | None:
        """The solver options' ``max_evaluations`` times the solver's ``work_scale`` (larger for a
        stiff drive) [node evaluations]; None: no cap."""
        cap = self.solver.options.max_evaluations
        return None if cap is None else int(cap * self.solver.work_scale(self.stiffness))

    def _work_limit(self) -> int | None:
        """The work cap of the next try [node evaluations]: ``adaptive_limit`` times the most
        work of a feasible try so far, at least ``min_evaluations``, at most :meth:`_full_cap`."""
        cap = self._full_cap()
        done = [t.evaluations for t in self.tries if t.feasible and t.evaluations > 0]
        if self.adaptive_limit is None or not done:
            return cap
        lim = max(self.min_evaluations, int(self.adaptive_limit * max(done)))
        return lim if cap is None else min(cap, lim)

    def _judge(self, res: TrajectoryResult, wall: float, cpu: float, limit: int | None) -> TrajectoryResult:
        """Apply the feasibility rule to one solve and record it."""
        feasible, status, message = feasibility(res, self.require_tension, self.tension_tol)
        work = int(res.stats.get("node_evaluations", 0))
        self.tries.append(PayloadTry(payload=float(res.payload), feasible=feasible, status=status, message=message,
                                     wall_time_s=wall, nodes=int(res.t.size), cpu_time_s=cpu, evaluations=work,
                                     max_evaluations=limit))
        self._current, out = None, dataclasses.replace(res, success=feasible, message=message)
        if feasible and (self._best is None or out.payload > self._best.payload):
            self._best = out  # the search's best: feasible payloads only ever rise
        self.progress(f"[dlcc {self._label}] try {len(self.tries)}: m_p = {res.payload:.4g} kg "
                      f"{'feasible' if feasible else 'infeasible (' + status + ')'} "
                      f"({res.t.size} nodes, {work:,} node evaluations, {wall:.1f} s)")
        return out

    def _timed_out(self) -> bool:
        """Whether the last try reached the safety-net time limit."""
        return bool(self.tries) and self.tries[-1].status == SolveStatus.TIME_LIMIT.name

    def run(self, m0: float, step: float = 1.0, *, method: str = "bisect", tol: float = 0.01,
            max_payload: float = 200.0, start: TrajectoryResult | None = None,
            guess: TrajectoryResult | None = None, hint: float | None = None, hint_margin: float | None = None,
            hint_seed: Callable[[float], TrajectoryResult | None] | None = None,
            partial_on_interrupt: bool = False, hint_source: str | None = None) -> DLCCResult:
        """Run the search.

        Args:
            m0: Starting payload [kg]. If its try fails (not at the node cap, and for `hold` not
                rejected as above the static capacity, which is reported at once), the search halves it until a try is feasible (:data:`DESCENT_HALVINGS` times,
                each solved from ``guess``) and goes on from there; if none is,
                :attr:`DLCCStatus.START_INFEASIBLE`. With a ``hint`` below m0 the search
                starts at the hint's jump payload instead.
            step: Payload step of the increment phase [kg].
            method: ``"increment"`` (the paper) or ``"bisect"``.
            tol: Bracket width at which bisection stops [kg]; a stiff drive's search, and
                (once it has closed) a bracket whose failed end lies tol / 2 or more below
                the hint's jump, narrow to a quarter of it (:data:`STIFF_TOL_DIVISOR`,
                :data:`SHORT_TOL_DIVISOR`).
            max_payload: Give up above this payload [kg].
            start: A converged result at ``m0`` of this model and boundary; it is
                re-checked against the feasibility rule, not re-solved.
            guess: Without ``start``: the warm start of the first try, at ``m0`` (any
                trajectory of this model and boundary; None: the solver's own guess).
            hint: An estimate of the DLCC [kg] (e.g. the direct method's), ``bisect`` only.
                The search jumps from m0 to ``hint - hint_margin`` (with payload
                continuation if the warm start fails) and then steps up from ``tol``
                until a payload fails, the step doubling after each feasible try up to
                ``max(tol, hint_margin / 4)``, and without a bound once past ``hint +
                hint_margin``. A good hint with the default margin thus brackets the limit
                with one infeasible try, the expensive kind near the capacity (it runs to a
                cap), where bisecting a bracket of ``2 hint_margin`` costs about two; a
                wide margin (a stiff drive's 3 %) is climbed in a few tries.
                If that jump fails it bounds nothing (a far warm start that does not
                converge says nothing about the payload): the search goes on with its
                increments of ``step`` from m0, as without a hint.
                Below the jump's payload, a try that fails from its warm start is solved
                once more (:meth:`_try_below`): a rigid one from the solver's own start, a
                flexible one from ``hint_seed`` there. The direct method carries more there,
                and a chain of warm starts can end on its branch.
                A wrong hint costs tries, never correctness: every bracket end is a
                solved TPBVP (or, for `hold`, a payload above the static capacity,
                which no trajectory can carry).
            hint_margin: How far below the hint the jump lands [kg]; default ``max(2 tol, 0.005 hint)``.
            hint_seed: ``payload [kg] -> warm start`` (or None) for the hint jump, e.g. the
                direct method's minimum-effort solution at that payload, whose costates
                (from its multipliers) put the TPBVP next to its solution. Without one, or
                if it gives None, the jump starts from the best feasible try.
            partial_on_interrupt: On :class:`KeyboardInterrupt` return the partial result
                (:attr:`DLCCStatus.INTERRUPTED`: the finished tries, the best feasible payload
                so far) instead of raising; False (re-raise) for callers that must stop.
            hint_source: What the hint is, for messages (e.g. ``"the direct method (N = 40)"``,
                ``"the rigid model"``; None: ``"the hint"``). A search that fails at every
                payload down to below the hint's jump says that source carries more, so
                the failure is the indirect method's, not the robot's (:func:`start_advice`).

        Returns:
            A :class:`DLCCResult`; its ``status`` says how the search ended.

        Raises:
            ParameterError: Bad ``method``, ``step``, ``tol``, ``hint`` or ``start``
                (a ``ValueError``).
        """
        if method not in ("increment", "bisect"):
            raise ParameterError(f"method must be 'increment' or 'bisect', got {method!r}", value=method, name="method")
        if not (np.isfinite(step) and step > 0):
            raise ParameterError(f"step must be a positive payload increment [kg], got {step!r}", value=step, name="step")
        if not (np.isfinite(tol) and tol > 0):
            raise ParameterError(f"tol must be a positive bisection tolerance [kg], got {tol!r}", value=tol, name="tol")
        if hint is not None and (method != "bisect" or not np.isfinite(hint) or hint <= 0):
            raise ParameterError(f"hint must be a positive payload [kg] and needs method='bisect', got {hint!r}", value=hint,
                                 name="hint")
        t_start = time.perf_counter()
        self.tries, self._best, self._hi, self._current = [], None, float("nan"), None
        # one BLAS thread: small-block numerics run faster, and the numbers do not depend
        # on the machine's core count
        with threadpool_limits(limits=1):
            try:
                return self._search(m0, step, method, tol, max_payload, start, guess,
                                    (hint, hint_margin, hint_seed, hint_source), t_start)
            except KeyboardInterrupt:
                if not partial_on_interrupt:
                    raise
                return self._interrupted(method, t_start)
            except Exception:
                # an interrupt that surfaced as another error: NumPy turns a KeyboardInterrupt
                # raised inside a Python ``__array__`` (CasADi's DM) into a SystemError. The
                # ``stop`` flag says a signal came; without it the error is a real one.
                if not (partial_on_interrupt and self.stop is not None and self.stop()):
                    raise
                return self._interrupted(method, t_start)

    def _search(self, m0, step, method, tol, max_payload, start, guess, hinted, t_start) -> DLCCResult:
        """The body of :meth:`run` (``hinted``: hint, hint_margin, hint_seed, hint_source)."""
        hint, hint_margin, hint_seed, hint_source = hinted
        self._seed = hint_seed
        if start is not None:
            if start.payload != m0 or start.model != self.solver.kind or start.boundary != self.boundary:
                raise ParameterError(f"start is a {start.model} {start.boundary} result at {start.payload} kg; "
                                     f"the search needs {self.solver.kind} {self.boundary} at m0 = {m0} kg",
                                     value=start, name="start")
            if self.solver.kind == "flexible" and self.stiffness is not None and not np.isclose(
                    start.stiffness, float(np.atleast_1d(self.stiffness)[0])):
                raise ParameterError(f"start has stiffness K = {start.stiffness} N m/rad; the search is for "
                                     f"K = {float(np.atleast_1d(self.stiffness)[0])} N m/rad: solve the start "
                                     "at that K", value=start.stiffness, name="start")
            best = self._judge(start, float(start.stats.get("wall_time_s", 0.0)),
                               float(start.stats.get("cpu_time_s", start.stats.get("wall_time_s", 0.0))), None)
        margin = None if hint is None else (max(2 * tol, 0.005 * hint) if hint_margin is None else float(hint_margin))
        below = start is None and hint is not None and hint - margin < m0 - tol
        if below:  # the hint is below the start: begin at the jump's payload, as the jump would
            a = hint - margin
            self.progress(f"[dlcc {self._label}] the hint {hint:.4g} kg is below the start {m0:.4g} kg: "
                          f"starting at {a:.4g} kg")
            seed = hint_seed(a) if hint_seed is not None else None
            m0, best = a, self._try(a, guess if seed is None else seed)
        elif start is None:
            best = self._try(m0, guess)
        if self._timed_out():
            return self._stopped(method, float("nan"), None, t_start)
        first = m0
        node_capped = bool(self.tries) and self.tries[-1].status == "MAX_NODES"
        above_static = bool(self.tries) and self.tries[-1].status == "STATIC_CAPACITY"  # said at once, with the value
        if (best is None or not best.success) and start is None and not node_capped and not above_static:
            # also after a start stopped by the work cap: a lighter payload can be the easier solve (a
            # capacity-map goal near the workspace border capped at 13 kg and converged at 6.5 kg); a
            # start stopped by the node cap says the mesh is too small for this robot: say so instead.
            # For `hold` too: a design whose static capacity is below the task's payload (12.5 kg against
            # 13 kg) started at the hint 12.3 kg, just under it, where the motors cannot hold the load at
            # the ends (BOUNDS_VIOLATED); a lighter one can
            m0, best = self._descend(m0, guess, hint_seed if below else None)
            if self._timed_out():
                return self._stopped(method, float("nan"), None, t_start)
        if best is None or not best.success:
            why = next(t for t in self.tries if t.payload == first)
            down = (f", and so is every payload down to {m0:.3g} kg" if m0 < first else "")
            lowest = min(t.payload for t in self.tries if not t.feasible)
            pushed = all(t.status == "TENSION_VIOLATED" for t in self.tries) and not self.solver.system.tension_barrier
            advice = start_advice(why.status, descended=bool(down), pushed=pushed, lowest=lowest,
                                  hint=None if hint is None else (hint, margin, hint_source),
                                  mode=self._mode())
            # the smallest payload that failed (lowest), as a bracket's upper end is (after a descent, the last)
            return self._done(method, float("nan"), lowest, None, t_start,
                              f"the starting payload {first:g} kg is already infeasible ({why.status}: "
                              f"{why.message}){down}; {advice}", DLCCStatus.START_INFEASIBLE)
        lo, hi = m0, float("nan")
        climb = None  # above this payload the step doubles after every feasible try
        # below it the step doubles up to this [kg]: a margin of many tol (3 % below the direct value
        # for a stiff drive) took 31 tries of 0.01 kg at K = 200 N m/rad and tf = 0.8 s; a quarter of
        # the margin keeps each step small against it (and is tol itself when the margin is 2 tol)
        grow = None if margin is None else max(tol, margin / 4)
        if self._stiff() and method == "bisect":  # short steps near the capacity (STIFF_TOL_DIVISOR)
            tol = tol / STIFF_TOL_DIVISOR
            grow = 2 * tol if grow is None else min(grow, 2 * tol)
            self.progress(f"[dlcc {self._label}] a stiff drive: the bracket narrows to {tol:.4g} kg, "
                          f"steps of at most {grow:.4g} kg")
        if below and m0 == first:  # started at the hint jump, and it held: climb from it
            step, climb = tol, hint + margin
        elif hint is not None and not below:
            a = hint - margin
            if a > lo + tol:
                seed = hint_seed(a) if hint_seed is not None else None
                # the jump gets the solver's whole cap: the start's work says nothing about a try
                # that far from it (from a 13 kg start of 16k node evaluations, the K = 200 jump to
                # 23.1 kg stopped at its adaptive cap of 158k, and the search climbed from 13 kg in
                # 1 kg steps)
                res = (self._try(a, best, continued=True, adaptive=False) if seed is None
                       else self._try(a, seed, adaptive=False))
                if self._timed_out():
                    return self._stopped(method, lo, best, t_start)
                if res is not None and res.success:
                    lo, best, step, climb = a, res, tol, hint + margin
                # else: a jump that far from its converged neighbour failing says nothing about the
                # payload (it failed to converge, not to exist): no bracket end; the increments go
                # on from lo and reach it again from a neighbour within one step
            else:
                step = 2 * margin
        retried: set[float] = set()
        probes = 0  # payloads tried above closed brackets (PROBES, MAX_PROBES)
        expected = None if hint is None else hint - margin  # below it, a failed warm try is tried cold
        fine = self._stiff() and method == "bisect"  # the bracket already narrowed (a stiff drive)
        while True:
            while np.isnan(hi) and lo + step <= max_payload:
                res = self._try_below(lo + step, best, expected)
                if self._timed_out():
                    return self._stopped(method, lo, best, t_start)
                if res is None or not res.success:
                    hi = self._hi = lo + step
                    break
                lo, best = lo + step, res
                if climb is not None and lo >= climb - 1e-9 * tol:
                    step *= 2  # far above the hint: bracket the limit in fewer tries
                elif grow is not None:  # below it (or climbing from a retried cap): tol, 2 tol, ... up to
                    step = max(step, min(2 * step, grow))  # a quarter of the margin; a larger step stays
            if np.isnan(hi):
                return self._done(method, lo, hi, best, t_start, f"no infeasible payload up to {max_payload:g} kg",
                                  DLCCStatus.NO_INFEASIBLE_PAYLOAD)
            if method != "bisect":
                break
            while hi - lo > tol * (1 + 1e-9):  # a bracket of tol, up to rounding, is done
                mid = 0.5 * (lo + hi)
                res = self._try_below(mid, best, expected)
                if self._timed_out():
                    return self._stopped(method, lo, best, t_start, hi)
                if res is not None and res.success:
                    lo, best = mid, res
                else:
                    hi = self._hi = mid
            # An upper end that failed from a farther neighbour than the bracket's feasible end
            # (or only from its seed or the solver's own start) says the warm start was too far,
            # not that the payload is infeasible: try it once more from that end (a rule on
            # statuses and payloads, the same on every machine)
            top = self._last_try(hi)
            near = self._nearest.get(hi)
            held, unsolved = False, top is None or top.status == "STATIC_CAPACITY"  # no TPBVP failed there
            if not (unsolved or hi in retried or (near is not None and abs(hi - near) <= hi - lo + 1e-12)):
                retried.add(hi)
                start_of = f"{near:.4g} kg" if near is not None else "its seed or the solver's own start"
                self.progress(f"[dlcc {self._label}] {hi:.4g} kg failed ({top.status}) from {start_of}: "
                              f"once more from {lo:.4g} kg")
                res = self._try(hi, best)
                if self._timed_out():
                    return self._stopped(method, lo, best, t_start, hi)
                held = res is not None and res.success
            if held:
                # the retried end held: the bracket's next upper end is the lightest payload above it
                # that failed before (the climb's first failure, which the bisection had moved below),
                # else none, and the climb goes on from it
                lo, best, step, climb = hi, res, tol, None
                hi = self._hi = self._lightest_failure_above(lo)
                continue
            if fine or unsolved or expected is None or not hi < expected - 0.5 * tol:
                probed = None
                if hint is not None and not unsolved and hi < hint * (1.0 - PROBE_GAP) and probes < MAX_PROBES:
                    probed, probes = self._probe_above(lo, hi, best, hint, grow or tol, max_payload, probes)
                if self._timed_out():
                    return self._stopped(method, lo, best, t_start, hi)
                if probed is None:
                    break
                # a payload above the failed end held: the climb goes on from it, the bracket's
                # next upper end the lightest payload above it that failed before (else none)
                lo, best, step, climb = float(probed.payload), probed, tol, None
                hi = self._hi = self._lightest_failure_above(lo)
                continue
            # closed short of the hint's jump (its failed end half a tol or more below it): the warm
            # tries there reach only short steps, so the bracket narrows as a stiff drive's does,
            # and the retry rule climbs on from its midpoints
            fine, tol = True, tol / SHORT_TOL_DIVISOR
            grow = 2 * tol if grow is None else min(grow, 2 * tol)
            self.progress(f"[dlcc {self._label}] the bracket [{lo:.4g}, {hi:.4g}] kg closed below the hint's "
                          f"jump ({expected:.4g} kg): it narrows to {tol:.4g} kg, steps of at most {grow:.4g} kg")
        top = next(t for t in self.tries if t.payload == hi and not t.feasible)
        note = ("; that try stopped at a cap, which proves no infeasibility: raise the node cap (max_nodes, "
                "--max-nodes) or the work cap (max_evaluations, --max-evaluations) to look further"
                if top.status in ("MAX_NODES", "WORK_LIMIT") else "")
        return self._done(method, lo, hi, best, t_start,
                          f"DLCC {lo:.4g} kg: {hi:.4g} kg is infeasible ({top.message}){note}", DLCCStatus.BRACKETED)

    def _probe_above(self, lo: float, hi: float, best: TrajectoryResult, hint: float, step: float,
                     max_payload: float, probes: int) -> tuple[TrajectoryResult | None, int]:
        """Try up to :data:`PROBES` payloads above a closed bracket's failed end ``hi`` [kg],
        ``hi + j * step`` (j = 1, 2, ...), each from ``best``, the path at its feasible end
        ``lo``, and continued in payload if that warm start fails; the first that holds ends
        the probe (:data:`PROBE_GAP`). ``probes``: those made so far in the search (at most
        :data:`MAX_PROBES`).

        Returns:
            (the feasible result, or None, the probes made so far).
        """
        for j in range(1, PROBES + 1):
            m = hi + j * step
            if m > max_payload or probes >= MAX_PROBES:
                break
            probes += 1
            self.progress(f"[dlcc {self._label}] the bracket [{lo:.4g}, {hi:.4g}] kg closed "
                          f"{100 * (1 - hi / hint):.1f}% below the hint's {hint:.4g} kg: probing {m:.4g} kg "
                          f"from {lo:.4g} kg")
            # continued in payload if the warm start fails (at most 6 solves of half a cap each,
            # 1.5 caps in all): at K = 50 N m/rad and tf = 0.6 s the probe 6.667 kg diverged from
            # 6.6025 kg and held through 6.635 kg
            res = self._try(m, best, continued=True)
            if self._timed_out():
                break
            if res is not None and res.success:
                return res, probes
        return None, probes

    def _descend(self, m0: float, guess: TrajectoryResult | None,
                 seed: Callable[[float], TrajectoryResult | None] | None = None
                 ) -> tuple[float, TrajectoryResult | None]:
        """After a failed start at ``m0`` [kg]: try m0/2, m0/4, ... (:data:`DESCENT_HALVINGS`
        times), each from ``guess`` (None: the solver's own start), until one is feasible.
        A move too short for the task's payload (the bundled robot at tf = 0.6 s, whose direct
        DLCC is 7.0 kg against the 13 kg start) then still gets its capacity. With ``seed``
        (the hint's seeds, after a start at the hint's jump) the steps are by
        :data:`HINTED_DESCENT` instead, each from ``seed`` there (or ``guess`` if it gives
        None), and if none of those holds, halvings from the last one. Returns the last
        payload tried and its result (None or unsuccessful if none was feasible)."""
        factor = 0.5 if seed is None else HINTED_DESCENT
        m, best = m0, None
        for _ in range(DESCENT_HALVINGS if m0 > 0 else 0):
            self.progress(f"[dlcc {self._label}] {m:.4g} kg failed: trying {m * factor:.4g} kg")
            m *= factor
            s = seed(m) if seed is not None else None
            best = self._try(m, guess if s is None else s)
            if self._timed_out() or best.success:
                return m, best
        if seed is not None and m > 0:
            # the hinted steps end at 0.52 m0; below it, halve as without seeds (K = 200 N m/rad
            # at tf = 0.6 s: every hinted step down to 3.61 kg failed, and halving from the jump
            # had found 1.177 kg)
            return self._descend(m, guess)
        return m, best

    def _stopped(self, method, lo, best, t_start, hi: float = float("nan")) -> DLCCResult:
        """The search stopped at a try that reached the safety-net time limit."""
        t = self.tries[-1]
        known = "no payload is known to be feasible" if not np.isfinite(lo) else f"the DLCC is at least {lo:.4g} kg"
        msg = (f"stopped: the try at {t.payload:.4g} kg reached the time limit ({t.message}), so its outcome is "
               f"unknown and {known}; raise or remove time_limit (the work caps already bound every try)")
        return self._done(method, lo, hi, best, t_start, msg, DLCCStatus.TIME_LIMIT)

    def _interrupted(self, method, t_start) -> DLCCResult:
        """The partial result of an interrupted search: what the finished tries established."""
        best, hi, n = self._best, self._hi, len(self.tries)
        lo = float("nan") if best is None else best.payload
        cut = "between tries" if self._current is None else f"during the try at {self._current:.4g} kg"
        known = ("no payload is known to be feasible yet" if best is None else f"the DLCC is at least {lo:.4g} kg"
                 + (f" and below {hi:.4g} kg" if np.isfinite(hi) else ""))
        msg = f"partial result: interrupted {cut} after {n} finished tr{'y' if n == 1 else 'ies'}; {known}"
        return self._done(method, lo, hi, best, t_start, msg, DLCCStatus.INTERRUPTED)

    def _done(self, method, lo, hi, best, t_start, message, status: DLCCStatus) -> DLCCResult:
        solver = self.solver
        K = None if solver.kind == "rigid" else float(np.atleast_1d(
            solver.robot.drives.array("stiffness") if self.stiffness is None else self.stiffness)[0])
        ok = status is DLCCStatus.BRACKETED
        return DLCCResult(method=method, model=solver.kind, stiffness=K, boundary=self.boundary, dlcc=float(lo),
                          upper=float(hi), success=ok, message=message, tries=tuple(self.tries), best=best,
                          wall_time_s=time.perf_counter() - t_start, status=status, require_tension=self.require_tension)


def dlcc(robot, kind: str, stiffness=None, boundary: str = "rest", *, method: str = "bisect",
         m0: float | None = None, step: float = 1.0, tol: float = 0.01,
         options: TPBVPOptions | None = None, require_tension: bool | None = None,
         progress: Callable[[str], None] | None = None, start: TrajectoryResult | None = None,
         hint: float | None = None, solver: TPBVPSolver | None = None,
         adaptive_limit: float | None = None, min_evaluations: int = 100_000,
         hint_seed: Callable[[float], TrajectoryResult | None] | None = None,
         partial_on_interrupt: bool = False, stop: Callable[[], bool] | None = None,
         hint_margin: float | None = None, guess: TrajectoryResult | None = None,
         hint_source: str | None = None) -> DLCCResult:
    """The DLCC of one model on one robot (docs/model.md section 6).

    Args:
        robot: The robot.
        kind: ``"rigid"`` or ``"flexible"``.
        stiffness: K [N m/rad] (flexible).
        boundary: ``"rest"`` or ``"hold"``.
        method: ``"increment"`` (paper) or ``"bisect"``.
        m0: Starting payload [kg] (default: the task's payload).
        step: Increment [kg].
        tol: Bisection tolerance [kg].
        options: TPBVP options (the per-try caps ``max_nodes`` and ``max_evaluations``,
            and the safety-net ``time_limit``).
        require_tension: Require every cable tension within its bounds (None: as
            ``options.tension``, default True; it sets ``options.tension``).
        progress: Message sink.
        start: A converged result at m0 to start from (see :meth:`PayloadSearch.run`).
        guess: Without ``start``, the warm start of the first try at m0.
        hint: A DLCC estimate to bracket around (see :meth:`PayloadSearch.run`).
        hint_seed: Warm starts for the hint jump (see :meth:`PayloadSearch.run`).
        hint_margin: How far below the hint the jump lands [kg] (see :meth:`PayloadSearch.run`).
        hint_source: What the hint is, for messages (see :meth:`PayloadSearch.run`).
        solver: A TPBVP solver of ``kind`` on ``robot`` to reuse (its compiled
            Functions); ``options`` is ignored then.
        adaptive_limit, min_evaluations: Per-try work cap relative to the most work of a
            feasible try (see :class:`PayloadSearch`).
        partial_on_interrupt: Return the partial result on Ctrl-C (see :meth:`PayloadSearch.run`).
        stop: Called before every try; True ends the search as if interrupted (see
            :class:`PayloadSearch`).

    Returns:
        A :class:`DLCCResult`; its ``status`` says how the search ended.

    Raises:
        ParameterError: A ``solver`` of another kind or robot, a ``require_tension`` that
            differs from the solver's options, or bad search arguments (see
            :meth:`PayloadSearch.run`).
    """
    if solver is None:
        options = options or TPBVPOptions()
        if require_tension is not None and bool(require_tension) != options.tension:
            options = dataclasses.replace(options, tension=bool(require_tension))
        solver = TPBVPSolver(robot, kind, options, progress=None)
    elif solver.kind != kind or solver.robot is not robot:
        raise ParameterError(f"the solver is for {solver.kind} on {solver.robot.name}; need {kind} on {robot.name}",
                             value=solver, name="solver")
    search = PayloadSearch(solver, stiffness, boundary, require_tension=require_tension, progress=progress,
                           adaptive_limit=adaptive_limit, min_evaluations=min_evaluations, stop=stop)
    return search.run(robot.task.payload if m0 is None else m0, step, method=method, tol=tol, start=start,
                      guess=guess, hint=hint, hint_margin=hint_margin, hint_seed=hint_seed,
                      partial_on_interrupt=partial_on_interrupt, hint_source=hint_source)
