"""One point of a sweep, computed where a worker runs it.

:func:`run_point` finds one DLCC the way the paper study does (:meth:`.study.StudyContext.capacity`:
the direct max-payload NLP, then the indirect TPBVP bisection seeded next to it, whose
bracket ends are converged solutions checked by Eq. 18) and returns the point's record
and its path at the DLCC. A worker process keeps the robots and TPBVP solvers it has
built (one per robot, duration and settings), so the points after its first reuse them;
the compiled code comes from the cache (:mod:`cable_robot.codegen`), shared when the
workers share a filesystem and compiled by each worker when they do not.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import socket
import time

import numpy as np

from ...atomic import dumps
from ...errors import ParameterError
from ..study.config import StudyConfig
from .points import SweepPoint

#: Payload [kg] the search starts from when a robot's task has none.
DEFAULT_START_KG = 13.0

#: The Dask event topic of the workers' progress lines (one per TPBVP try, direct NLP and
#: search), which ``cable-robot sweep --tries`` prints (:func:`.run.run_sweep` ``tries``).
PROGRESS_TOPIC = "cable-robot-sweep-progress"


def publisher(prefix: str):
    """A progress sink that sends ``prefix + message`` to :data:`PROGRESS_TOPIC` of the Dask
    scheduler this process works for, and drops it outside a Dask worker (a thread pool, a
    test) or when the scheduler cannot take it: progress never fails a point."""

    def say(msg: str) -> None:
        try:
            from distributed import get_worker

            get_worker().log_event(PROGRESS_TOPIC, prefix + msg.strip())
        except Exception:  # noqa: BLE001 - not in a worker, or no scheduler: nobody is listening
            pass

    return say


@dataclasses.dataclass(frozen=True)
class SweepSettings:
    """How precisely every point of a sweep is computed: the study's options (and defaults), per point.

    Attributes:
        tol: Bracket width of the indirect bisection [kg].
        intervals: Collocation intervals of the direct method.
        refine_direct: Refine the direct grid until its DLCC changes by < 0.1 %.
        max_nodes: Node cap per TPBVP try.
        bvp: Collocation solver of the TPBVP (``native`` or ``scipy``).
        max_evaluations: Work cap per TPBVP try [node evaluations].
        adaptive_limit: Cap each try at this multiple of the most work of a feasible try.
        min_evaluations: Floor of that adaptive cap [node evaluations].
        time_limit: Safety-net CPU-time limit per TPBVP try [s] (None: none).
        tension: Require the cable tension bounds in the indirect searches (default; False:
            the torque-only definition).
    """

    tol: float = StudyConfig.tol
    intervals: int = StudyConfig.intervals
    refine_direct: bool = StudyConfig.refine_direct
    max_nodes: int = StudyConfig.max_nodes
    bvp: str = StudyConfig.bvp
    max_evaluations: int | None = StudyConfig.max_evaluations
    adaptive_limit: float | None = StudyConfig.adaptive_limit
    min_evaluations: int = StudyConfig.min_evaluations
    time_limit: float | None = StudyConfig.time_limit
    tension: bool = StudyConfig.tension

    def __post_init__(self) -> None:
        for name in ("tol", "adaptive_limit", "time_limit"):  # 1 and 1.0 are one setting (the fingerprint)
            v = getattr(self, name)
            if isinstance(v, int) and not isinstance(v, bool):
                object.__setattr__(self, name, float(v))
        self.study_config(DEFAULT_START_KG)  # the study's checks serve both

    def study_config(self, payload: float) -> StudyConfig:
        """The study configuration of the points of one robot and duration (no verification)."""
        return StudyConfig(payload=payload, stiffnesses=(), verify=False, **dataclasses.asdict(self))

    def fingerprint(self) -> str:
        """sha256 of the settings (hex, 16 digits): points of other settings are not reused."""
        return hashlib.sha256(json.dumps(dataclasses.asdict(self), sort_keys=True).encode()).hexdigest()[:16]


_ROBOTS: dict = {}
_CONTEXTS: dict = {}


#: Contexts a worker keeps (the least recently used go first: a capacity map has a goal per point).
MAX_CONTEXTS = 8


def _loaded(point: SweepPoint):
    """The point's robot as its file describes it, loaded once per process."""
    from ...codegen.loader import load_robot

    spec = point.robot
    if spec.digest not in _ROBOTS:
        _ROBOTS[spec.digest] = load_robot(spec.local_path(), progress=lambda m: None)
    return _ROBOTS[spec.digest]


def start_payload(robot, start=None, goal=None) -> float:
    """The payload [kg] a point's search starts from: the task's (13 kg by default) where every
    cable pulls at both end poses (the task's, or ``start`` and ``goal``) under it, else half
    their static capacity.

    Not the static capacity itself: a `rest` move may carry more than the ends can hold
    (docs/model.md section 5), and a light payload preloads the cables less, so its path is
    not the easier one when the tension bounds are required.
    """
    from ...errors import PoseError

    m = robot.task.payload if robot.task.payload > 0 else DEFAULT_START_KG
    poses = {k: v for k, v in (("x0", start), ("xf", goal)) if v is not None}
    try:
        robot.with_task(payload=m, **poses)  # checks T_s > 0 at both ends (check_task_poses)
        return m
    except PoseError:
        cap = robot.static_capacity((robot.task.x0 if start is None else start, robot.task.xf if goal is None else goal))
        return round(0.5 * cap, 3)


def _robot(point: SweepPoint):
    """The point's robot: its duration and, with a start or goal, those poses and a start
    payload held at both ends.

    Raises:
        PoseError: An end pose is outside the static workspace at the start payload.
    """
    robot = _loaded(point)
    if point.goal is None and point.start is None:
        return robot.with_duration(point.tf)
    poses = {k: v for k, v in (("x0", point.start), ("xf", point.goal)) if v is not None}
    return robot.with_task(tf=point.tf, payload=start_payload(robot, point.start, point.goal), **poses)


def _context(point: SweepPoint, settings: SweepSettings):
    from ..study.run import StudyContext

    key = (point.robot.digest, point.tf, point.start, point.goal, settings)  # rest and hold share the first path
    if key not in _CONTEXTS:
        robot = _robot(point)
        payload = robot.task.payload if robot.task.payload > 0 else DEFAULT_START_KG
        while len(_CONTEXTS) >= MAX_CONTEXTS:
            _CONTEXTS.pop(next(iter(_CONTEXTS)))
        where = f"{robot.name} tf={point.tf:g}s" + ("" if point.goal is None else f" goal={list(point.goal)}")
        _CONTEXTS[key] = StudyContext(robot, settings.study_config(payload), publisher(f"[{where}] "))
    _CONTEXTS[key] = _CONTEXTS.pop(key)  # the most recently used last
    return _CONTEXTS[key]


def point_fields(point: SweepPoint) -> dict:
    """The record fields that name a point."""
    return {"key": point.key, "robot": point.robot.name, "robot_id": point.robot.ident,
            "robot_file": point.robot.path, "model": point.model,
            "stiffness": point.stiffness, "tf": point.tf, "boundary": point.boundary,
            "goal": None if point.goal is None else list(point.goal),
            "start": None if point.start is None else list(point.start)}


#: The status of a goal outside the static workspace (marked, not searched: its DLCC is 0).
OUTSIDE = "outside"

#: Largest relative distance [-] of the direct DLCC from the indirect bracket for a point
#: to be ``ok``; the paper study's check (``indirect_direct_within_1pct``) uses 1% too.
AGREEMENT = 0.01


def outcome(summary: dict) -> tuple[str, str | None]:
    """The status and reason of a computed point, from its study-table summary.

    Args:
        summary: :meth:`cable_robot.app.study.result.CapacityRow.summary` of the point.

    Returns:
        ``("ok", None)``; ``("unconverged", reason)`` when a method did not converge; or
        ``("disagree", reason)`` when both did but the direct DLCC lies outside the
        indirect bisection's bracket (``indirect_kg`` to ``indirect_upper_kg``, as wide as
        the search tolerance) by more than :data:`AGREEMENT` (one method stopped short of
        the capacity: often the indirect search at its work cap, on a stiff drive).
    """
    reasons = [f"{m}: {summary[m + '_status']}" + (f" ({summary[m + '_message']})" if summary.get(m + "_message")
                                                   else "")
               for m in ("indirect", "direct") if not summary[m + "_success"]]
    if reasons:
        return "unconverged", "; ".join(reasons)
    ind, upper, direct = (summary.get(k) for k in ("indirect_kg", "indirect_upper_kg", "direct_kg"))
    upper = ind if upper is None else upper  # the bisection's bracket [ind, upper] holds the DLCC
    if None not in (ind, direct) and not (ind * (1 - AGREEMENT) <= direct <= upper * (1 + AGREEMENT)):
        rel = summary["relative_difference"]  # (direct - indirect) / indirect
        return "disagree", (f"the direct DLCC is {100 * rel:+.2f}% off the indirect one, outside the indirect "
                            f"bracket [{ind:.3f}, {upper:.3f}] kg by more than {100 * AGREEMENT:g}%: one method "
                            "stopped short of the capacity; try a larger --max-evaluations or a smaller --tol")
    return "ok", None


def run_point(point: SweepPoint, settings: SweepSettings, attempt: int = 1):
    """Find the DLCC of one point (direct, then confirmed by the indirect method).

    Args:
        point: The point.
        settings: How precisely.
        attempt: Which attempt this is (1, or 2 on the retry), recorded.

    Returns:
        ``(record, path)``: the record (a flat dict of the study table's fields, see
        :data:`cable_robot.app.sweep.store.SCHEMA`) and the path at the DLCC (the indirect
        search's best converged solution, else the direct optimum of the same definition;
        None if neither).
    """
    if not isinstance(point, SweepPoint) or not isinstance(settings, SweepSettings):
        raise ParameterError(f"run_point needs a SweepPoint and SweepSettings, got {type(point).__name__} and "
                             f"{type(settings).__name__}", value=point, name="point")
    t0 = time.perf_counter()
    goal_cap = None
    if point.goal is not None:  # a goal outside the static workspace is marked, not searched
        from ...static_workspace import pose_capacity

        held = pose_capacity(_loaded(point), point.goal)
        goal_cap = held.capacity_kg
        if not held.inside:
            record = point_fields(point) | {
                "status": OUTSIDE, "error": f"the goal is outside the static workspace: {held.reason}",
                "goal_static_capacity_kg": 0.0, "settings": settings.fingerprint(), "attempt": attempt,
                "worker": f"{socket.gethostname()}:{os.getpid()}", "wall_s": time.perf_counter() - t0}
            return record, None
    ctx = _context(point, settings)
    row, _ = ctx.capacity(point.model, point.kind, point.stiffness, point.boundary)
    s = row.summary()
    best = row.indirect.best
    path = best if best is not None else row.same_direct.best  # the direct path of the same definition
    status, error = outcome(s)
    record = point_fields(point) | {
        "status": status,
        "error": error,
        "indirect_kg": s["indirect_kg"], "indirect_upper_kg": s["indirect_upper_kg"],
        "indirect_status": s["indirect_status"], "indirect_message": s["indirect_message"],
        "indirect_tries": s["indirect_tries"], "indirect_nodes": s.get("indirect_nodes"),
        "indirect_epsilon": s.get("indirect_epsilon"), "indirect_accuracy": s.get("indirect_accuracy"),
        "indirect_min_tension_N": s.get("indirect_min_tension_N"),
        "indirect_peak_torque_ratio": s.get("indirect_peak_torque_ratio"),
        "indirect_wall_s": s["indirect_wall_s"],
        "direct_kg": s["direct_kg"], "direct_status": s["direct_status"], "direct_N": s["direct_N"],
        "direct_last_change": s["direct_last_change"], "direct_min_tension_N": s["direct_min_tension_N"],
        "direct_wall_s": s["direct_wall_s"],
        "relative_difference": s["relative_difference"], "static_capacity_kg": s["static_capacity_kg"],
        "path_method": None if path is None else path.method,
        "search_json": dumps(s["search"]),
        "tension_definition": "tension" if settings.tension else "torque-only",
        "direct_torque_only_kg": s["direct_torque_only_kg"],
        "min_tension_bound_N": float(np.min(ctx.robot.drives.array("min_tension"))),
        "max_tension_bound_N": float(np.min(ctx.robot.drives.array("max_tension"))),
        "goal_static_capacity_kg": goal_cap, "start_kg": ctx.cfg.payload,
        "settings": settings.fingerprint(), "attempt": attempt,
        "worker": f"{socket.gethostname()}:{os.getpid()}", "wall_s": time.perf_counter() - t0,
    }
    return {k: _finite(v) for k, v in record.items()}, path


def failed_record(point: SweepPoint, settings: SweepSettings, error: str, attempt: int) -> dict:
    """The record of a point whose computation raised (on every attempt)."""
    return point_fields(point) | {"status": "failed", "error": error, "settings": settings.fingerprint(),
                                  "attempt": attempt}


def _finite(v):
    """NaN and infinities become None (null in the table and in JSON)."""
    if isinstance(v, (float, np.floating)):
        return float(v) if np.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v

