"""Design sweeps: the DLCC over robots x drive stiffness x move duration x boundary, on Dask.

Each point (:class:`~.points.SweepPoint`) is one DLCC found the way the paper study
finds it (:func:`~.worker.run_point`: the direct NLP, then the indirect bisection
confirming it). The points run as tasks on a Dask cluster (:mod:`.cluster`): a local one
by default, or a running one given by its scheduler's address. Every finished point is
stored at once (:class:`~.store.PointStore`, ``OUT/points.parquet``), so:

- rerunning the same sweep skips the points already done, and says how many;
- Ctrl-C (or ``stop()`` returning True) cancels the rest and keeps every finished point;
- a worker that dies has its task retried by the scheduler; a point whose computation
  raises twice, or whose task the scheduler gives up on (:class:`distributed.KilledWorker`:
  on the local cluster after its second worker death, on a running cluster after that
  cluster's ``allowed-failures``), is recorded as failed, with the error, and the sweep
  goes on.

:func:`sweep` is the notebook entry point and returns a :class:`pyarrow.Table`;
:func:`run_sweep` returns a :class:`SweepResult` with the counts as well.
"""

from __future__ import annotations

import dataclasses
import sys
from collections import deque
import time
import warnings
from pathlib import Path
from typing import Callable, Sequence

from ...errors import ParameterError
from ..cluster import Runner, client_for
from .points import SweepPoint
from .store import PointStore
from .worker import PROGRESS_TOPIC, SweepSettings, failed_record, run_point

#: Attempts per point before it is recorded as failed.
ATTEMPTS = 2


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """What a sweep did.

    Attributes:
        table: Every finished point of this sweep's grid (computed in this run or found done
            in ``out``), a :class:`pyarrow.Table` with the columns of
            :data:`.store.SCHEMA`. ``out`` may hold other grids' points too.
        total: Distinct points asked for.
        computed: Points computed in this run (failed ones included).
        skipped: Points already done in the output, not recomputed.
        failed: Points of this run recorded as failed.
        interrupted: The run was stopped before every point was done.
        wall_time_s: This run's wall time [s].
        out: The output directory (None: in memory only).
        not_saved: Why the table could not be written (None if it was).
        aborted: Why the sweep stopped early other than by an interrupt, e.g. a lost
            scheduler (None if it did not).
    """

    table: object
    total: int
    computed: int
    skipped: int
    failed: int
    interrupted: bool
    wall_time_s: float
    out: Path | None
    not_saved: str | None = None
    aborted: str | None = None

    @property
    def pending(self) -> int:
        """Points neither done before nor computed now."""
        return self.total - self.computed - self.skipped

    def summary(self) -> dict:
        """JSON-serialisable: the counts and one row per point (without the search's tries)."""
        rows = [{k: v for k, v in r.items() if k != "search_json"} for r in self.table.to_pylist()]
        return {"points": self.total, "computed": self.computed, "skipped": self.skipped, "failed": self.failed,
                "pending": self.pending, "interrupted": self.interrupted, "wall_time_s": self.wall_time_s,
                "out": None if self.out is None else str(self.out), "not_saved": self.not_saved,
                "aborted": self.aborted, "rows": rows}


def _unique(points: Sequence[SweepPoint]) -> list[SweepPoint]:
    if not all(isinstance(p, SweepPoint) for p in points):
        raise ParameterError("points must be SweepPoint objects (see cable_robot.app.sweep.points.grid)",
                             value=points, name="points")
    return list({p.key: p for p in points}.values())


def _bar(total: int, initial_failed: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    tty = sys.stderr.isatty()  # a log file gets a line every 30 s, not every redraw
    bar = tqdm(total=total, desc="sweep", unit="pt", file=sys.stderr, dynamic_ncols=True, smoothing=0.0,
               mininterval=0.5 if tty else 30.0)
    bar.set_postfix(failed=initial_failed)
    return bar


def run_sweep(points: Sequence[SweepPoint], executor=None, *, settings: SweepSettings | None = None,
              out: str | Path | None = None, workers: int | None = None, progress: bool = False,
              say: Callable[[str], None] | None = None, stop: Callable[[], bool] | None = None,
              retry_failed: bool = False, tries: bool = False) -> SweepResult:
    """Compute the DLCC of every point not already in ``out``.

    Args:
        points: The points (:func:`.points.grid`); duplicates are computed once.
        executor: A :class:`distributed.Client`, a scheduler address ``tcp://HOST:PORT``, a
            :class:`concurrent.futures.Executor`, or None for a local Dask cluster.
        settings: How precisely each point is computed (default :class:`SweepSettings`).
        out: Output directory (``points.parquet``, ``paths/``, ``sweep.json``); None keeps
            the points in memory only (nothing to resume).
        workers: Worker processes of the local cluster (default: one per core).
        progress: Show a progress bar on stderr (points done / total, failures, elapsed, ETA).
        say: Sink of the sweep's messages, and of one line per finished point when there
            is no progress bar (with one, those lines go to stderr above the bar).
        stop: Polled about twice a second; when it returns True the sweep stops as on Ctrl-C.
        retry_failed: Recompute the points recorded as failed in ``out``.
        tries: Also pass on the workers' progress lines (every TPBVP try, direct NLP and
            search of every point, as :data:`.worker.PROGRESS_TOPIC` events of a Dask
            cluster; a ``concurrent.futures`` executor has none) as ``say`` does its own.

    Returns:
        A :class:`SweepResult`; ``interrupted`` if Ctrl-C or ``stop`` ended it early.

    Raises:
        ParameterError: Bad points, or ``out`` holds points of other settings.
        ClusterError: The scheduler cannot be reached.
    """
    t0 = time.perf_counter()
    settings = SweepSettings() if settings is None else settings
    if not isinstance(settings, SweepSettings):
        raise ParameterError(f"settings must be SweepSettings, got {type(settings).__name__}", value=settings,
                             name="settings")
    points = _unique(points)
    store = PointStore(None if out is None else Path(out), settings)
    try:
        done = store.done(retry_failed=retry_failed)
        todo = sorted((p for p in points if p.key not in done), key=lambda p: -p.cost_rank)
        skipped = len(points) - len(todo)
        bar = None
        emit = say or (lambda m: None)

        def tell(msg: str) -> None:
            if bar is not None:
                bar.write(msg, file=sys.stderr)
            else:
                emit(msg)

        if skipped:
            emit(f"sweep: {skipped} of {len(points)} points already done in {out}; not recomputed")
        computed = failed = 0
        interrupted = False
        aborted = None
        if todo:
            with client_for(executor, workers, emit) as ex:
                runner = Runner(ex)
                futures = {}
                bar = _bar(len(todo), 0, progress)
                listening = tries and runner.dask
                if listening:  # called on the client's event loop thread, one event at a time
                    ex.subscribe_topic(PROGRESS_TOPIC, lambda event: tell(f"  {event[1]}"))

                def start(p: SweepPoint, attempt: int) -> None:
                    f = runner.submit(run_point, p, settings, attempt, key=f"dlcc-{p.slug}-{attempt}-{time.time_ns()}",
                                      priority=p.cost_rank)
                    futures[f] = (p, attempt)

                queue = deque((p, 1) for p in todo)  # longest first; a retry goes to the front
                try:
                    while futures or queue:
                        if stop is not None and stop():
                            interrupted = True
                            break
                        while queue and len(futures) < runner.capacity():
                            start(*queue.popleft())
                        finished, _ = runner.wait(set(futures), timeout=0.5)
                        for f in finished:
                            p, attempt = futures.pop(f)
                            try:
                                record, path = f.result()
                            except Exception as exc:  # the point's computation raised, or its workers died
                                if attempt < ATTEMPTS and not runner.is_killed_worker(exc):
                                    tell(f"sweep: {p.key} failed ({type(exc).__name__}: {exc}); retrying")
                                    queue.appendleft((p, attempt + 1))
                                    continue
                                record, path = failed_record(p, settings, f"{type(exc).__name__}: {exc}", attempt), None
                            record = _store(store, record, path, p, settings)
                            computed += 1
                            failed += record["status"] == "failed"
                            tell(_line(record))
                            if bar is not None:
                                bar.update(1)
                                bar.set_postfix(failed=failed)
                except KeyboardInterrupt:
                    interrupted = True
                except Exception as exc:  # e.g. the scheduler went away: keep what is done, say why
                    aborted = f"{type(exc).__name__}: {exc}"
                    emit(f"sweep: stopped early ({aborted}); {computed} points finished in this run are kept")
                finally:
                    runner.cancel(futures)
                    if listening:
                        ex.unsubscribe_topic(PROGRESS_TOPIC)
                    if bar is not None:
                        bar.close()
                if interrupted:  # said before the cluster closes, which an interrupt can make fail
                    emit(f"sweep: interrupted; {computed} points finished in this run are kept"
                         + (f" in {store.table_path}" if store.out is not None else "")
                         + "; rerun the same command to go on")
    finally:
        store.close()
    return SweepResult(table=store.table(p.key for p in points), total=len(points), computed=computed,
                       skipped=skipped, failed=failed, interrupted=interrupted, wall_time_s=time.perf_counter() - t0,
                       out=store.out, not_saved=store.write_error, aborted=aborted)


def _store(store: PointStore, record: dict, path, point: SweepPoint, settings: SweepSettings) -> dict:
    """Store a finished point; a record the table cannot hold is stored as a failure instead."""
    try:
        return store.add(record, path, point.slug)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for a record off the schema
        return store.add(failed_record(point, settings, f"cannot store the record ({type(exc).__name__}: {exc})",
                                       record.get("attempt") or 1))


def sweep(points: Sequence[SweepPoint], executor=None, **kwargs):
    """The DLCC of every point, as a :class:`pyarrow.Table`.

    Args:
        points: The points (:func:`.points.grid`).
        executor: A :class:`distributed.Client`, a scheduler address, a
            :class:`concurrent.futures.Executor`, or None for a local Dask cluster.
        **kwargs: The keyword arguments of :func:`run_sweep` (``settings``, ``out``,
            ``workers``, ``progress``, ``say``, ``stop``, ``retry_failed``).

    Returns:
        The grid's finished points (columns of :data:`.store.SCHEMA`). An interrupted
        or aborted sweep returns the points it finished, with a warning.

    Raises:
        ParameterError: Bad points or settings, or ``out`` holds points of other settings.
        ClusterError: The scheduler cannot be reached.
    """
    result = run_sweep(points, executor, **kwargs)
    if result.interrupted or result.aborted:
        why = "interrupted" if result.interrupted else f"stopped early ({result.aborted})"
        warnings.warn(f"sweep {why}: {result.pending} of {result.total} points not computed", stacklevel=2)
    return result.table


def _line(r: dict) -> str:
    """One line per finished point."""
    head = f"  {r['robot']} {r['model']} tf={r['tf']:g} s {r['boundary']}" + (
        "" if r.get("goal") is None else " to " + ",".join(f"{v:g}" for v in r["goal"])) + ":"
    if r["status"] == "failed":
        return f"{head} FAILED (attempt {r['attempt']}): {r['error']}"
    if r["status"] == "outside":  # a capacity map's goal, marked and not searched
        return f"{head} {r['error']}"
    ind, d = r.get("indirect_kg"), r.get("direct_kg")
    txt = f"{head} indirect {_kg(ind)}, direct {_kg(d)}"
    if r.get("wall_s") is not None:
        txt += f" ({r['wall_s']:.0f} s)"
    return txt + ("" if r["status"] == "ok" else f" [{r['error']}]")


def _kg(v) -> str:
    return "-" if v is None else f"{v:.3f} kg"
