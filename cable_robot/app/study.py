"""The paper's study on one robot (paper, SIMULATION and VERIFICATION sections; docs/model.md 6).

:func:`run_study` does, in order:

1. the optimal 13 kg paths of the rigid, K = 20 and K = 5 [N m/rad] models (`rest`, Fig. 3);
2. for each boundary definition (`rest`, `hold`) and each model, the DLCC by the
   direct method (max-payload NLP, :func:`cable_robot.solvers.direct.solve_direct`) and by the
   indirect method (warm-started TPBVP bisection, :func:`cable_robot.solvers.dlcc.dlcc`), the
   indirect search bracketing around the direct value; the two are independent
   solutions of the same problem and their difference is reported;
3. optionally the direct DLCC with T >= 0 imposed along the path (`rest`), since the
   flexible `rest` optima drive cables slack;
4. the verification at 8.65 kg and K = 20: optimal-control torques against numeric
   inverse dynamics (``pin.rnea``) and an open-loop replay (Fig. 9).

The result holds every trajectory, a table beside the paper's numbers (22.9 / 19 /
17.7 kg, `rest`), the physical checks (hold <= rest, hold <= static capacity, the order
rigid >= K = 20 >= K = 5 as found, not as forced) and a JSON summary.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from ..errors import NotFoundError, ParameterError
from ..names import boundary

from ..solvers.direct import DirectResult, max_payload_refined, solve_direct
from ..solvers.dlcc import DLCCResult, dlcc
from ..solvers.result import TrajectoryResult
from ..solvers.tpbvp import DEFAULT_MAX_EVALUATIONS, TPBVPOptions, TPBVPSolver
from ..solvers.verify import Verification, verify

#: The paper's DLCC [kg] (rest definition), docs/model.md section 6.
PAPER_DLCC_KG = {"rigid": 22.9, "K=20": 19.0, "K=5": 17.7}


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """What the study computes and how precisely.

    Attributes:
        payload: Payload of the comparison paths [kg] (paper: 13).
        stiffnesses: K of the flexible models [N m/rad] (paper: 20, 5).
        boundaries: Capacity definitions to compute (docs/model.md section 5).
        tol: Bracket width of the indirect bisection [kg].
        intervals: Collocation intervals of the direct method (the first grid if ``refine_direct``).
        refine_direct: Double the direct grid, warm-started, until its DLCC changes by less than
            0.1 % (:func:`cable_robot.solvers.direct.max_payload_refined`); slow for flexible drives.
        max_nodes: Node cap per TPBVP try.
        bvp: Collocation solver of the TPBVP (``TPBVPOptions.bvp``): ``"native"`` or ``"scipy"``.
        max_evaluations: Work cap per TPBVP try [node evaluations] (a capped try is
            infeasible; the same on every machine, :mod:`cable_robot.solvers.budget`). The
            default is the solver's, as for ``cable-robot paper --max-evaluations``.
        adaptive_limit: Also cap each try's work at this multiple of the most work of a
            feasible try of the search (:class:`cable_robot.solvers.dlcc.PayloadSearch`); None: only
            ``max_evaluations``.
        min_evaluations: Floor of that adaptive cap [node evaluations].
        time_limit: Safety-net CPU-time limit per TPBVP try [s]; None (the default): none.
            A search whose try reaches it stops there and says so; it depends on the
            machine, so a study that should reproduce leaves it off.
        tension_rows: Also compute the direct DLCC with T >= 0 along the path (`rest`).
        verify_payload: Payload of the verification [kg] (paper: 8.65).
        verify_stiffness: K of the verification [N m/rad] (paper: 20).
        verify: Run the verification (without it, the result has no verification and
            no Fig. 9).
    """

    payload: float = 13.0
    stiffnesses: tuple[float, ...] = (20.0, 5.0)
    boundaries: tuple[str, ...] = ("rest", "hold")
    tol: float = 0.1
    intervals: int = 40
    refine_direct: bool = False
    max_nodes: int = TPBVPOptions.max_nodes
    bvp: str = "native"
    max_evaluations: int | None = DEFAULT_MAX_EVALUATIONS
    adaptive_limit: float | None = 10.0
    min_evaluations: int = 100_000
    time_limit: float | None = None
    tension_rows: bool = False
    verify_payload: float = 8.65
    verify_stiffness: float = 20.0
    verify: bool = True

    def __post_init__(self) -> None:
        if not self.payload > 0:
            raise ParameterError(f"payload must be > 0 kg, got {self.payload}", value=self.payload, name="payload")
        if any(not k > 0 for k in self.stiffnesses):
            raise ParameterError(f"stiffnesses must be > 0 N m/rad, got {self.stiffnesses}", value=self.stiffnesses,
                                 name="stiffnesses")
        if not self.boundaries:
            raise ParameterError("boundaries must name at least one of 'rest', 'hold', got none", value=self.boundaries,
                                 name="boundaries")
        try:
            for b in self.boundaries:
                boundary(b)
        except ParameterError as exc:
            raise ParameterError(f"boundaries must be a subset of ('rest', 'hold'), got {self.boundaries}",
                                 value=exc.value, name="boundaries") from None
        if not self.tol > 0:
            raise ParameterError(f"tol must be > 0 kg, got {self.tol}", value=self.tol, name="tol")
        self.tpbvp_options  # the per-try caps are the solver's options: their check serves both

    @property
    def tpbvp_options(self) -> TPBVPOptions:
        """The TPBVP options of every try: the node cap, the work cap and the time limit."""
        return TPBVPOptions(max_nodes=self.max_nodes, max_evaluations=self.max_evaluations,
                            time_limit=self.time_limit, bvp=self.bvp)

    @property
    def models(self) -> tuple[tuple[str, str, float | None], ...]:
        """``(label, kind, K)`` of every model, rigid first."""
        return (("rigid", "rigid", None),) + tuple((f"K={k:g}", "flexible", float(k)) for k in self.stiffnesses)


@dataclasses.dataclass(frozen=True)
class CapacityRow:
    """The DLCC of one model under one boundary definition, by both methods.

    Attributes:
        model: Label (``rigid``, ``K=20``, ...).
        boundary: ``rest`` or ``hold``.
        indirect: The TPBVP bisection.
        direct: The max-payload NLP.
        direct_tension: The NLP with T >= 0 imposed (None if not computed).
        static_capacity: The largest payload held at rest at both ends [kg].
        paper: The paper's value [kg] (rest only; None otherwise).
    """

    model: str
    boundary: str
    indirect: DLCCResult
    direct: DirectResult
    direct_tension: DirectResult | None
    static_capacity: float
    paper: float | None

    @property
    def relative_difference(self) -> float:
        """(direct - indirect) / indirect."""
        return (self.direct.payload - self.indirect.dlcc) / self.indirect.dlcc

    def summary(self) -> dict:
        """JSON-serialisable."""
        d = self.direct
        out = {"model": self.model, "boundary": self.boundary, "indirect_kg": self.indirect.dlcc,
               "indirect_upper_kg": self.indirect.upper, "indirect_success": self.indirect.success,
               "indirect_status": self.indirect.status.name,
               "indirect_message": self.indirect.message, "indirect_tries": len(self.indirect.tries),
               "indirect_wall_s": self.indirect.wall_time_s,
               "direct_kg": d.payload, "direct_success": d.success, "direct_status": d.status,
               "direct_wall_s": d.stats["wall_time_s"], "direct_min_tension_N": float(np.min(d.tension)),
               "direct_N": d.stats["N"], "direct_last_change": d.stats.get("last_change"),
               "direct_refinement": d.stats.get("refinement"),
               "relative_difference": self.relative_difference, "static_capacity_kg": self.static_capacity,
               "paper_kg": self.paper, "search": self.indirect.summary()}
        if self.indirect.best is not None:
            b = self.indirect.best
            out.update({"indirect_min_tension_N": b.min_tension, "indirect_peak_torque_ratio": b.peak_torque_ratio,
                        "indirect_accuracy": b.accuracy, "indirect_epsilon": b.stats.get("epsilon"),
                        "indirect_nodes": b.t.size, "indirect_clip_torque_gap_Nm": b.stats.get("clip_torque_gap_Nm")})
        if self.direct_tension is not None:
            out.update({"direct_tension_kg": self.direct_tension.payload,
                        "direct_tension_success": self.direct_tension.success})
        return out


@dataclasses.dataclass(frozen=True)
class StudyResult:
    """Everything :func:`run_study` computed.

    Attributes:
        robot: The robot's name.
        config: The study's configuration.
        paths: ``{label: TrajectoryResult}`` at ``config.payload`` (`rest`).
        rows: One :class:`CapacityRow` per boundary and model.
        verification: The verification at ``config.verify_payload`` (None if not run).
        verification_path: The trajectory it verified (None if not run).
        wall_time_s: Total time [s].
        timings: Wall time per stage [s].
    """

    robot: str
    config: StudyConfig
    paths: dict
    rows: tuple[CapacityRow, ...]
    verification: Verification | None
    verification_path: TrajectoryResult | None
    wall_time_s: float
    timings: dict

    def row(self, model: str, boundary: str) -> CapacityRow:
        """The row of ``model`` (label) and ``boundary``."""
        for r in self.rows:
            if r.model == model and r.boundary == boundary:
                return r
        raise NotFoundError(f"no row for model {model!r} and boundary {boundary!r}", value=(model, boundary))

    @property
    def checks(self) -> dict:
        """Physical relations, each True/False (None where it cannot be evaluated)."""
        out = {}
        labels = [m[0] for m in self.config.models]
        bnds = self.config.boundaries
        if "rest" in bnds and "hold" in bnds:
            out["hold_le_rest_indirect"] = all(self.row(m, "hold").indirect.dlcc <= self.row(m, "rest").indirect.dlcc
                                               + self.config.tol for m in labels)
            out["hold_le_rest_direct"] = all(self.row(m, "hold").direct.payload <= self.row(m, "rest").direct.payload
                                             + 1e-6 for m in labels)
        if "hold" in bnds:
            out["hold_le_static_capacity"] = all(
                self.row(m, "hold").indirect.dlcc <= self.row(m, "hold").static_capacity + 1e-9
                and self.row(m, "hold").direct.payload <= self.row(m, "hold").static_capacity + 1e-6
                for m in labels)
        for b in bnds:  # the paper's trend rigid >= K = 20 >= K = 5, as found (within the tolerance)
            ind = [self.row(m, b).indirect.dlcc for m in labels]
            dire = [self.row(m, b).direct.payload for m in labels]
            out[f"stiffer_carries_more_{b}_indirect"] = bool(all(a >= c - self.config.tol
                                                                 for a, c in zip(ind, ind[1:])))
            out[f"stiffer_carries_more_{b}_direct"] = bool(all(a >= c - 1e-6 for a, c in zip(dire, dire[1:])))
        for r in self.rows:
            out[f"indirect_direct_within_1pct_{r.model}_{r.boundary}"] = bool(abs(r.relative_difference) <= 0.01)
        out["all_converged"] = (all(r.indirect.success and r.direct.success for r in self.rows)
                                and all(p.success for p in self.paths.values())
                                and (self.verification_path is None or self.verification_path.success))
        return out

    def table(self) -> str:
        """The DLCC table beside the paper's numbers, as text."""
        lines = [f"DLCC on {self.robot}: indirect (TPBVP bisection, tol {self.config.tol:g} kg) vs direct "
                 f"(Hermite-Simpson NLP, N = {self.config.intervals})",
                 f"{'model':<7} {'boundary':<8} {'indirect [kg]':>13} {'direct [kg]':>11} {'diff':>7} "
                 f"{'T>=0 direct':>11} {'static':>7} {'paper':>6}  min T [N]"]
        for r in self.rows:
            flag = "" if (r.indirect.success and r.direct.success) else "  (not converged: see summary.json)"
            tmin = r.indirect.best.min_tension if r.indirect.best is not None else float("nan")
            dt = "-" if r.direct_tension is None else f"{r.direct_tension.payload:.3f}"
            paper = "-" if r.paper is None else f"{r.paper:g}"
            lines.append(f"{r.model:<7} {r.boundary:<8} {r.indirect.dlcc:>13.3f} {r.direct.payload:>11.3f} "
                         f"{100 * r.relative_difference:>6.2f}% {dt:>11} {r.static_capacity:>7.3f} {paper:>6}  "
                         f"{tmin:9.2f}{flag}")
        v = self.verification
        if v is not None:
            lines.append(f"verification at {self.config.verify_payload:g} kg, K = {self.config.verify_stiffness:g} "
                         f"N m/rad: max |tau_oc - tau_id| = {v.max_diff:.2e} N m, RMS {v.rms_diff:.2e} N m, "
                         f"open-loop terminal pose error {v.terminal_pose_error:.2e}")
        lines.append("checks:")
        lines += [f"  {k}: {'yes' if v_ else 'NO'}" for k, v_ in self.checks.items()]
        lines.append(f"study wall time {self.wall_time_s:.1f} s")
        return "\n".join(lines)

    def summary(self) -> dict:
        """JSON-serialisable summary (no arrays)."""
        return {"robot": self.robot, "config": dataclasses.asdict(self.config),
                "paper_dlcc_kg": PAPER_DLCC_KG,
                "paths": {k: v.summary() for k, v in self.paths.items()},
                "dlcc": [r.summary() for r in self.rows],
                "verification": None if self.verification is None else {
                    "payload_kg": self.config.verify_payload, "stiffness": self.config.verify_stiffness,
                    **self.verification.summary(), "path": self.verification_path.summary()},
                "checks": self.checks, "wall_time_s": self.wall_time_s, "timings_s": self.timings}


class _Context:
    """A robot with one TPBVP solver per model kind, in the parent or in a worker process."""

    def __init__(self, robot, cfg: StudyConfig, say: Callable[[str], None]) -> None:
        self.robot, self.cfg, self.say = robot, cfg, say
        opts = cfg.tpbvp_options
        self.solvers = {k: TPBVPSolver(robot, k, opts) for k in ("rigid", "flexible")}
        self._paths: dict[tuple, TrajectoryResult] = {}

    def path(self, label: str, kind: str, K, payload: float) -> TrajectoryResult:
        """The `rest` optimum of one model, solved once per context; flexible ones are seeded
        by the rigid one."""
        key = (kind, K, payload)
        if key not in self._paths:
            seed = self.path("rigid", "rigid", None, payload) if kind == "flexible" else None
            res = self.solvers[kind].solve(payload, K, "rest", guess=seed)
            self.say(f"  {label} {payload:g} kg: {res.status.name}, {res.t.size} nodes, "
                     f"{res.stats['wall_time_s']:.1f} s")
            self._paths[key] = res
        return self._paths[key]

    def capacity(self, label: str, kind: str, K, boundary: str) -> tuple[CapacityRow, TrajectoryResult]:
        """Direct NLP, then the indirect bisection bracketing around it."""
        cfg, robot, say = self.cfg, self.robot, self.say
        path = self.path(label, kind, K, cfg.payload)
        start = path
        if boundary == "hold":
            start = self.solvers[kind].solve(cfg.payload, K, "hold", guess=path if path.success else None)
            say(f"  {label} hold {cfg.payload:g} kg: {start.status.name}, {start.stats['wall_time_s']:.1f} s")
        guess = start if start.success else None
        if cfg.refine_direct:
            d = max_payload_refined(robot, kind, payload=cfg.payload, stiffness=K, boundary=boundary,
                                    N=cfg.intervals, guess=guess, progress=lambda m: say("  " + m))
        else:
            d = solve_direct(robot, kind, problem="max_payload", payload=cfg.payload, stiffness=K,
                             boundary=boundary, N=cfg.intervals, guess=guess)
        say(f"  [{label} {boundary}] direct: {d.payload:.3f} kg ({d.status}, {d.stats['wall_time_s']:.1f} s)")
        dt = None
        if cfg.tension_rows and boundary == "rest":
            dt = solve_direct(robot, kind, problem="max_payload", payload=cfg.payload, stiffness=K,
                              boundary=boundary, N=cfg.intervals, guess=guess, require_tension=True)
            say(f"  [{label} {boundary}] direct with T >= 0: {dt.payload:.3f} kg ({dt.status}, "
                f"{dt.stats['wall_time_s']:.1f} s)")
        ind = dlcc(robot, kind, K, boundary, method="bisect", m0=cfg.payload, step=1.0, tol=cfg.tol,
                   start=guess, hint=d.payload if d.success else None, solver=self.solvers[kind],
                   progress=lambda m: say("  " + m), adaptive_limit=cfg.adaptive_limit,
                   min_evaluations=cfg.min_evaluations)
        say(f"  [{label} {boundary}] indirect: {ind.dlcc:.3f} kg ({len(ind.tries)} tries, "
            f"{ind.wall_time_s:.1f} s)")
        row = CapacityRow(model=label, boundary=boundary, indirect=ind, direct=d, direct_tension=dt,
                          static_capacity=robot.static_capacity(),
                          paper=PAPER_DLCC_KG.get(label) if boundary == "rest" else None)
        return row, path

    def verification(self) -> tuple[Verification, TrajectoryResult]:
        cfg = self.cfg
        vpath = self.path(f"K={cfg.verify_stiffness:g}", "flexible", cfg.verify_stiffness, cfg.verify_payload)
        ver = verify(self.robot, vpath)
        self.say(f"  verification: max |tau_oc - tau_id| = {ver.max_diff:.2e} N m, terminal pose error "
                 f"{ver.terminal_pose_error:.2e}")
        return ver, vpath

    def run(self, job: tuple):
        t0 = time.perf_counter()
        if job[0] == "verify":
            self.say(f"[paper] verification at {self.cfg.verify_payload:g} kg, K = {self.cfg.verify_stiffness:g}")
            out = self.verification()
        else:
            _, label, kind, K, boundary = job
            self.say(f"[paper] DLCC {label} {boundary}: direct NLP, then indirect bisection around it")
            out = self.capacity(label, kind, K, boundary)
        return job, out, time.perf_counter() - t0


_WORKER: dict = {}


def _worker_init(robot_file: str, cfg: StudyConfig, quiet: bool) -> None:
    import sys

    from ..codegen.loader import load_robot

    def say(msg: str) -> None:
        if not quiet:
            print(msg, file=sys.stderr, flush=True)

    _WORKER["ctx"] = _Context(load_robot(robot_file, progress=say), cfg, say)


def _worker_run(job: tuple):
    return _WORKER["ctx"].run(job)


def run_study(robot, config: StudyConfig | None = None, *, progress: Callable[[str], None] | None = None,
              jobs: int = 1) -> StudyResult:
    """Run the paper's study on ``robot`` (see the module docstring).

    Args:
        robot: The robot (the paper's: :func:`cable_robot.load_robot` with no argument).
        config: What to compute; default :class:`StudyConfig`.
        progress: Message sink for progress (stage by stage, try by try).
        jobs: Worker processes. Each (model, boundary) capacity and the verification is
            one job; with ``jobs > 1`` they run in that many spawned processes, each
            loading the robot from its robot file (the compiled code is cached, so this is
            cheap), and their progress goes straight to stderr unless ``progress`` is
            None.

    Returns:
        A :class:`StudyResult`. Failures of single solves are recorded in it, not raised.
    """
    cfg = StudyConfig() if config is None else config
    say = progress or (lambda msg: None)
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ParameterError(f"jobs must be an int >= 1, got {jobs!r}", value=jobs, name="jobs")
    t_start = time.perf_counter()
    # longest first, so that the workers finish together: flexible models, then rigid
    work = [("capacity", label, kind, K, b) for label, kind, K in reversed(cfg.models) for b in cfg.boundaries]
    if cfg.verify:
        work.insert(len(work) - len(cfg.boundaries), ("verify",))
    say(f"[paper] {len(work)} jobs on {jobs} process{'es' if jobs > 1 else ''}: "
        + ", ".join("verification" if j[0] == "verify" else f"{j[1]} {j[4]}" for j in work))
    if jobs == 1:
        ctx = _Context(robot, cfg, say)
        done = [ctx.run(j) for j in work]
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"), initializer=_worker_init,
                                 initargs=(str(robot.config.source or robot.config.urdf), cfg,
                                           progress is None)) as pool:
            done = list(pool.map(_worker_run, work))
    timings, rows, paths = {}, {}, {}
    ver = vpath = None
    for job, out, wall in done:
        if job[0] == "verify":
            ver, vpath = out
            timings["verification"] = wall
        else:
            row, path = out
            rows[(job[1], job[4])] = row
            paths.setdefault(job[1], path)
            timings[f"dlcc {job[1]} {job[4]}"] = wall
    ordered = tuple(rows[(label, b)] for b in cfg.boundaries for label, _, _ in cfg.models)
    paths = {label: paths[label] for label, _, _ in cfg.models}
    return StudyResult(robot=robot.name, config=cfg, paths=paths, rows=ordered, verification=ver,
                       verification_path=vpath, wall_time_s=time.perf_counter() - t_start, timings=timings)
