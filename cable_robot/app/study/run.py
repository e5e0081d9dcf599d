"""The paper's study on one robot (paper, SIMULATION and VERIFICATION sections; docs/model.md 6).

:func:`run_study` does, in order:

1. the optimal 13 kg paths of the rigid, K = 20 and K = 5 [N m/rad] models (`rest`, Fig. 3);
2. for each boundary definition (`rest`, `hold`) and each model, the DLCC by both methods,
   each through its :meth:`~cable_robot.solvers.method.TrajectoryMethod.max_payload`: the
   direct one (the max-payload NLP, torque-only and, with ``tension``, with the tension
   bounds) and the indirect one (the warm-started TPBVP bisection). The indirect search
   jumps next to the direct value of its own definition, seeded by the direct
   minimum-effort path there (states and multiplier costates), then brackets and bisects.
   Every bracket end is still a converged TPBVP that passes Eq. 18, so the two values
   remain independent answers to one problem, and their difference is reported;
3. with ``tension_rows`` and the torque-only definition, the direct DLCC with the tension
   bounds beside it (`rest`), since the flexible `rest` optima drive cables slack;
4. the verification at 8.65 kg and K = 20: optimal-control torques against numeric
   inverse dynamics (``pin.rnea``) and an open-loop replay (Fig. 9).

The result holds every trajectory, a table beside the paper's numbers (22.9 / 19 /
17.7 kg, `rest`), the physical checks (hold <= rest, hold <= static capacity, the order
rigid >= K = 20 >= K = 5 as found, not as forced) and a JSON summary.
"""

from __future__ import annotations

import time
from typing import Callable

from ...errors import ParameterError
from ...solvers.dlcc_result import DLCCResult, tension_inactive
from ...solvers.method import DirectSolver, IndirectSolver
from ...solvers.result import TrajectoryResult
from ...solvers.verify import Verification, verify
from .config import PAPER_DLCC_KG, PAPER_ROBOT, StudyConfig
from .result import CapacityRow, StudyResult

__all__ = ["PAPER_DLCC_KG", "CapacityRow", "StudyConfig", "StudyResult", "run_study"]


class StudyContext:
    """A robot with both methods of each model kind, in the parent or in a worker process.

    The indirect method (:class:`~cable_robot.solvers.method.IndirectSolver`, built once per
    kind: its compiled TPBVP) and the direct one (:class:`~cable_robot.solvers.method.DirectSolver`,
    torque-only and with the tension bounds) give each capacity through their one
    :meth:`~cable_robot.solvers.method.TrajectoryMethod.max_payload`.
    """

    def __init__(self, robot, cfg: StudyConfig, say: Callable[[str], None]) -> None:
        self.robot, self.cfg, self.say = robot, cfg, say
        self.indirect = {k: IndirectSolver(robot, k, cfg.tpbvp_options, m0=cfg.payload, step=1.0, tol=cfg.tol,
                                           require_tension=cfg.tension, adaptive_limit=cfg.adaptive_limit,
                                           min_evaluations=cfg.min_evaluations) for k in ("rigid", "flexible")}
        self.direct = {(k, t): DirectSolver(robot, k, N=cfg.intervals, require_tension=t)
                       for k in ("rigid", "flexible") for t in (False, True)}
        self._paths: dict[tuple, TrajectoryResult] = {}

    def path(self, label: str, kind: str, K, payload: float) -> TrajectoryResult:
        """The `rest` optimum of one model, solved once per context; flexible ones are seeded
        by the rigid one."""
        key = (kind, K, payload)
        if key not in self._paths:
            seed = self.path("rigid", "rigid", None, payload) if kind == "flexible" else None
            res = self.indirect[kind].solve(payload, K, "rest", guess=seed)
            self.say(f"  {label} {payload:g} kg: {res.status.name}, {res.t.size} nodes, "
                     f"{res.stats['wall_time_s']:.1f} s")
            self._paths[key] = res
        return self._paths[key]

    def _direct(self, label: str, kind: str, K, boundary: str, tension: bool, guess) -> DLCCResult:
        """The direct DLCC of one definition (refined with ``refine_direct``)."""
        say = self.say
        d = self.direct[(kind, tension)].max_payload(K, boundary, guess, refine=self.cfg.refine_direct,
                                                     progress=(lambda m: say("  " + m)) if self.cfg.refine_direct
                                                     else None)
        what = "direct with the tension bounds" if tension else "direct"
        say(f"  [{label} {boundary}] {what}: {d.dlcc:.3f} kg ({d.status.name}, {d.wall_time_s:.1f} s)")
        return d

    def capacity(self, label: str, kind: str, K, boundary: str) -> tuple[CapacityRow, TrajectoryResult]:
        """Direct NLP, then the indirect bisection bracketing around it."""
        cfg, robot, say = self.cfg, self.robot, self.say
        path = self.path(label, kind, K, cfg.payload)
        start = path
        if boundary == "hold":
            start = self.indirect[kind].solve(cfg.payload, K, "hold", guess=path if path.success else None)
            say(f"  {label} hold {cfg.payload:g} kg: {start.status.name}, {start.stats['wall_time_s']:.1f} s")
        guess = start if start.success else None
        d = self._direct(label, kind, K, boundary, False, guess)
        dt = None
        if cfg.tension or (cfg.tension_rows and boundary == "rest"):  # the direct DLCC with the tension bounds
            dt = tension_inactive(d)
            if dt is not None:
                say(f"  [{label} {boundary}] direct with the tension bounds: {dt.dlcc:.3f} kg (the bounds "
                    "inactive at the torque-only optimum)")
            else:
                dt = self._direct(label, kind, K, boundary, True, d.best if d.success else guess)
        ind = self.indirect[kind].max_payload(K, boundary, guess, direct=dt if cfg.tension else d,
                                              progress=lambda m: say("  " + m))
        say(f"  [{label} {boundary}] indirect: {ind.dlcc:.3f} kg ({len(ind.tries)} tries, "
            f"{ind.wall_time_s:.1f} s)")
        row = CapacityRow(model=label, boundary=boundary, indirect=ind, direct=d, direct_tension=dt, tension=cfg.tension,
                          static_capacity=robot.static_capacity(),
                          paper=PAPER_DLCC_KG.get(label) if boundary == "rest" and robot.name == PAPER_ROBOT else None)
        return row, path

    def verification(self) -> tuple[Verification, TrajectoryResult]:
        cfg = self.cfg
        vpath = self.path(f"K={cfg.verify_stiffness:g}", "flexible", cfg.verify_stiffness, cfg.verify_payload)
        ver = verify(self.robot, vpath)
        self.say(f"  verification: max |tau_oc - tau_id| = {ver.max_diff:.2e} N m, terminal pose error "
                 f"{ver.terminal_pose_error:.2e}")
        return ver, vpath

    def run(self, job: tuple, seed: TrajectoryResult | None = None):
        """One job; ``seed``: the model's 13 kg `rest` path, solved by another job (a `hold`
        job seeds its own 13 kg solve with it instead of solving it again)."""
        t0 = time.perf_counter()
        if seed is not None and job[0] == "capacity":
            self._paths.setdefault((job[2], job[3], self.cfg.payload), seed)
        if job[0] == "verify":
            self.say(f"[paper] verification at {self.cfg.verify_payload:g} kg, K = {self.cfg.verify_stiffness:g}")
            out = self.verification()
        else:
            _, label, kind, K, boundary = job
            self.say(f"[paper] DLCC {label} {boundary}: direct NLP, then indirect bisection around it")
            out = self.capacity(label, kind, K, boundary)
        return job, out, time.perf_counter() - t0


_CONTEXTS: dict = {}


def _study_job(spec, cfg: StudyConfig, quiet: bool, job: tuple, seed: TrajectoryResult | None = None):
    """One study job on a Dask worker; the worker keeps its robot and solvers for the next.
    ``seed``: the 13 kg `rest` path of the job's model, if another job solved it."""
    import sys

    key = (spec.digest, cfg, quiet)
    if key not in _CONTEXTS:
        from ...codegen.loader import load_robot

        def say(msg: str) -> None:
            if not quiet:
                print(msg, file=sys.stderr, flush=True)

        _CONTEXTS[key] = StudyContext(load_robot(spec.local_path(), progress=say), cfg, say)
    return _CONTEXTS[key].run(job, seed)


def _next_job(pending: list, work: list, paths: dict) -> tuple:
    """The next job to start, taken out of ``pending`` (``(index, job)`` in ``work``'s order):
    the first whose model's 13 kg `rest` path is known or is solved by no `rest` job of
    ``work``; else the first. A `hold` job then starts from that path (``paths``: label ->
    path) instead of solving it a second time in another process."""
    rest = {j[1] for j in work if j[0] == "capacity" and j[4] == "rest"}
    for k, (_, job) in enumerate(pending):
        if not (job[0] == "capacity" and job[4] == "hold" and job[1] in rest and job[1] not in paths):
            return pending.pop(k)
    return pending.pop(0)


def _run_on(executor, jobs: int, robot, cfg: StudyConfig, work: list, quiet: bool, say) -> list:
    """The jobs as Dask tasks (:mod:`.cluster`), one per free worker, longest first, a `hold`
    job after its model's `rest` one where another job can run meanwhile (:func:`_next_job`);
    their results in ``work``'s order."""
    from ..cluster import Runner, client_for
    from ..robot_spec import RobotSpec

    spec = RobotSpec.read(robot.config.source or robot.config.urdf)
    with client_for(executor, jobs, say) as ex:
        runner = Runner(ex)
        queue = list(enumerate(work))  # longest first
        index: dict = {}
        results: list = [None] * len(work)
        paths: dict = {}  # label -> the 13 kg rest path a finished rest job solved
        try:
            while index or queue:
                while queue and len(index) < runner.capacity():  # one job per free worker
                    i, job = _next_job(queue, work, paths)
                    seed = paths.get(job[1]) if job[0] == "capacity" else None
                    index[runner.submit(_study_job, spec, cfg, quiet, job, seed, key=f"study-{i}-{time.time_ns()}",
                                        priority=len(work) - i)] = i
                done, _ = runner.wait(set(index), timeout=0.5)
                for f in done:
                    i = index.pop(f)
                    results[i] = f.result()
                    job, out, _ = results[i]
                    if job[0] == "capacity" and job[4] == "rest":
                        paths[job[1]] = out[1]
        except BaseException:  # Ctrl-C (or SIGTERM through the CLI), or a job that raised
            runner.cancel(index)
            raise
    return results


def run_study(robot, config: StudyConfig | None = None, *, progress: Callable[[str], None] | None = None,
              jobs: int = 1, executor=None) -> StudyResult:
    """Run the paper's study on ``robot`` (see the module docstring).

    Args:
        robot: The robot (the paper's: :func:`cable_robot.load_robot` with no argument).
        config: What to compute; default :class:`StudyConfig`.
        progress: Message sink for progress (stage by stage, try by try).
        jobs: Worker processes. Each (model, boundary) capacity and the verification is
            one job; with ``jobs > 1`` they run as tasks on a local Dask cluster of that
            many single-threaded workers (:mod:`.cluster`), each loading the robot from
            its robot file (the compiled code is cached, so this is cheap), and their
            progress goes straight to the workers' stderr unless ``progress`` is None.
        executor: Run the jobs on this Dask cluster instead: a :class:`distributed.Client`
            or a scheduler address ``tcp://HOST:PORT`` (``jobs`` is then ignored).

    Returns:
        A :class:`StudyResult`. Failures of single solves are recorded in it, not raised.
    """
    cfg = StudyConfig() if config is None else config
    say = progress or (lambda msg: None)
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ParameterError(f"jobs must be an int >= 1, got {jobs!r}", value=jobs, name="jobs")
    t_start = time.perf_counter()
    # longest first, so that the workers finish together (measured on the bundled robot: K = 20
    # rest 125 s, K = 5 rest 82 s, K = 20 hold 60 s, K = 5 hold 26 s, rigid rest 26 s, rigid
    # hold 12 s, the verification 6 s): flexible before rigid, rest before hold, the stiffer
    # drive (the faster motor mode, the finer mesh) first, the verification last
    work = sorted((("capacity", label, kind, K, b) for label, kind, K in cfg.models for b in cfg.boundaries),
                  key=lambda j: (j[2] == "rigid", j[4] != "rest", -(j[3] or 0.0)))
    if cfg.verify:
        work.append(("verify",))
    where = (f"the Dask cluster {executor}" if isinstance(executor, str) else "a Dask cluster" if executor is not None
             else f"{jobs} process{'es' if jobs > 1 else ''}")
    say(f"[paper] {len(work)} jobs on {where}: "
        + ", ".join("verification" if j[0] == "verify" else f"{j[1]} {j[4]}" for j in work))
    if jobs == 1 and executor is None:
        ctx = StudyContext(robot, cfg, say)
        done = [ctx.run(j) for j in work]
    else:
        done = _run_on(executor, jobs, robot, cfg, work, progress is None, say)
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
