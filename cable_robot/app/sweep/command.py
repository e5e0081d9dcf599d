"""``cable-robot sweep``: the DLCC over robots x stiffness x duration x boundary, on Dask.

The points run on a local Dask cluster (``--workers``, default one per core) or on a
running one (``--scheduler tcp://HOST:PORT``). Each finished point is added to
``OUT/points.parquet`` at once (the table is rewritten atomically); a rerun skips the
points done. Before a local cluster starts, the Hamiltonian libraries the points need are
compiled, one per core. The table, the exit status, the figures and the recording cover
this command's grid (``OUT`` may hold other grids' points too). After the last point the
table is printed (``--json``: one summary object), then the figures and the recording
are written (:mod:`.report`). Exit status: 0 when every point converged; 1 when some
did not or failed, or the sweep stopped early; 2 for bad input; 3 when the table, a
figure or the recording could not be written; 130 when interrupted (finished points kept).
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Callable

from ...atomic import dumps, write_text_atomic
from .. import exitcodes
from ..command_support import check_out, deferred, precompile_for, progress, record, rerun_path, save, warn
from ..argtypes import resolution_warnings


@dataclasses.dataclass(frozen=True)
class GridReport:
    """How a command on the sweep engine shows its grid (the sweep's own by default).

    Attributes:
        name: The command's name, in its messages.
        table: ``table(records) -> str``, the text table printed and saved as ``OUT/table.txt``.
        figures: ``figures(records, out) -> [Path]``, the figures written into ``OUT/figures``.
        recording: ``recording(records, out, path, say) -> Path | None``, the rerun recording.
        recording_file: The recording's default file name in ``OUT``.
        recording_what: What the recording shows, for the message that names it.
        settled: ``settled(record) -> bool``: the point needs no attention (else it makes the
            exit status 1).
        unsettled: What the unsettled points are, for the closing message.
    """

    name: str = "sweep"
    table: Callable = None
    figures: Callable = None
    recording: Callable = None
    recording_file: str = "sweep.rrd"
    recording_what: str = "every point's path at its DLCC"
    settled: Callable = None
    unsettled: str = "did not converge, failed, or gave two DLCC more than 1% apart"

    def __post_init__(self) -> None:
        from .report import record_sweep, table_text, write_figures

        defaults = {"table": table_text, "figures": write_figures, "settled": lambda r: r["status"] == "ok",
                    "recording": lambda records, out, path, say: record_sweep(records, out, path, say=say)}
        for k, v in defaults.items():
            if getattr(self, k) is None:
                object.__setattr__(self, k, v)


def cmd_sweep(args, extra_figures=None) -> int:
    """Run the sweep of ``args`` (see the module docstring); ``extra_figures(records, out) -> [Path]``
    writes more figures beside the sweep's own (``cable-robot frontier``)."""
    from .points import RobotSpec, grid, parse_boundaries, parse_durations, parse_stiffnesses
    from .report import write_figures

    robots = [RobotSpec.read(p) for p in (args.robot or [None])]
    points = grid(robots, parse_stiffnesses(args.stiffness), None if args.tf is None else parse_durations(args.tf),
                  parse_boundaries(args.boundary))
    report = GridReport() if extra_figures is None else GridReport(
        figures=lambda records, out: write_figures(records, out) + extra_figures(records, out))
    return run_grid(args, robots, points, report)


def settings_of(args):
    """The :class:`~.worker.SweepSettings` of the engine options in ``args``."""
    from .worker import SweepSettings

    return SweepSettings(tol=args.tol, intervals=args.intervals, refine_direct=args.refine_direct,
                         bvp=args.bvp, max_evaluations=args.max_evaluations, time_limit=args.time_limit,
                         tension=getattr(args, "tension", "on") == "on",
                         **({} if args.max_nodes is None else {"max_nodes": args.max_nodes}))


def run_grid(args, robots, points, report: GridReport, *, loaded=None) -> int:
    """Compute ``points`` on the sweep engine with the options of ``args``, then print and save
    them as ``report`` says (see the module docstring for the files and the exit status).

    Args:
        args: The parsed engine options (:func:`add_engine_options`) and ``out``, ``quiet``.
        robots: The points' :class:`~.points.RobotSpec` (each compiled for before a local cluster starts).
        points: The :class:`~.points.SweepPoint` to compute.
        report: How to show them.
        loaded: ``{path: Robot}`` of robots the caller has loaded already (not loaded again).
    """
    from ...codegen.loader import load_robot
    from .run import run_sweep
    from .store import PointStore

    settings = settings_of(args)
    check_out(args.out)
    warn(report.name, resolution_warnings(args.intervals))
    say = progress(args.quiet)
    where = args.scheduler or f"a local Dask cluster of {args.workers} worker{'s' if args.workers != 1 else ''}"
    n_points = f"{len(points)} point{'s' if len(points) != 1 else ''}"
    say(f"cable-robot {report.name}: {n_points} ({len(robots)} robot{'s' if len(robots) != 1 else ''}) on "
        f"{where}; results go to {args.out}/")
    store = PointStore(args.out, settings)  # refuses other settings, or a second driver, before any compile
    todo = len({p.key for p in points} - store.done(retry_failed=args.retry_failed))
    store.close()
    if todo and args.scheduler is None:  # the local workers share this machine's cache
        for spec in robots:
            robot = (loaded or {}).get(spec.path) or load_robot(spec.path, progress=say)
            precompile_for(robot, [p.kind for p in points], [p.boundary for p in points], say, direct=True,
                           spring=any(p.stiff(robot) for p in points))
    result = run_sweep(points, args.scheduler, settings=settings, out=args.out, workers=args.workers,
                       progress=not args.quiet, say=say, stop=args.stop_requested, retry_failed=args.retry_failed,
                       tries=args.tries and not args.quiet)
    records = result.table.to_pylist()
    text = report.table(records)
    print(dumps(result.summary()) if args.json else text, flush=True)  # printed before the report is saved
    cmd = f"cable-robot {report.name}"
    if result.interrupted:  # the finished points are on disk (or, if a write failed, printed above)
        if result.not_saved:
            print(f"{cmd}: error: {result.not_saved}; the results are printed above", file=sys.stderr)
        return exitcodes.INTERRUPTED
    if result.not_saved:
        raise exitcodes.ResultsNotSaved(f"{result.not_saved}; the results are printed above")
    if result.aborted:
        print(f"{cmd}: stopped early: {result.aborted}; rerun the same command to go on", file=sys.stderr)
        return exitcodes.FAILED
    unsaved = deferred(lambda: save(f"the {report.name}'s table into {args.out}",
                                      lambda: write_text_atomic(args.out / "table.txt", text + "\n")))
    if unsaved is None and not args.no_figures and records:
        figs: list = []
        unsaved = deferred(lambda: save(f"the figures into {args.out / 'figures'}",
                                          lambda: figs.extend(report.figures(records, args.out))))
        if unsaved is None:
            say(f"{cmd}: wrote {len(figs)} figures into {args.out / 'figures'}")
    if unsaved is None and records:
        unsaved = deferred(lambda: record(say, report.recording_what,
                                          lambda p: report.recording(records, args.out, p, say),
                                          rerun_path(args, report.recording_file)))
    bad = sum(not report.settled(r) for r in records)
    if bad:
        print(f"{cmd}: {bad} of {len(records)} points {report.unsettled}; see the table", file=sys.stderr)
    if unsaved is not None:
        raise unsaved
    return exitcodes.FAILED if bad else exitcodes.OK


def add_parser(sub, common_caps, add_bvp, add_rerun, types, add_tension=None) -> None:
    """Add the ``sweep`` subparser (called by :func:`cable_robot.app.cli.build_parser`).

    Args:
        sub: The parser's subparsers.
        common_caps: Adds ``--max-evaluations`` and ``--time-limit``.
        add_bvp: Adds ``--bvp``.
        add_rerun: Adds ``--rerun`` / ``--no-rerun``.
        types: :mod:`cable_robot.app.argtypes` (the range-checked converters).
        add_tension: Adds ``--tension on|off``.
    """
    from pathlib import Path

    p = sub.add_parser("sweep", help="DLCC over robots x stiffness x duration x boundary, on Dask (resumable)")
    p.add_argument("--robot", type=Path, nargs="+", default=None, metavar="ROBOT.toml",
                   help="robot files, one per geometry (default: the bundled robot)")
    p.add_argument("--stiffness", default="20,5,rigid", metavar="K,K,...",
                   help="drive stiffnesses [N m/rad], comma-separated; 'rigid' for the rigid model "
                        "(default: %(default)s)")
    p.add_argument("--tf", default=None, metavar="T,T,...",
                   help="move durations [s], comma-separated (default: each robot's task duration)")
    p.add_argument("--boundary", default="rest,hold", metavar="B,B",
                   help="capacity definitions, comma-separated: rest, hold, or both (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("sweep"),
                   help="output directory: points.parquet, paths/, figures/, sweep.rrd (default: %(default)s)")
    add_engine_options(p, common_caps, add_bvp, add_rerun, types, add_tension)


def add_engine_options(p, common_caps, add_bvp, add_rerun, types, add_tension=None,
                       recording_file: str = "sweep.rrd") -> None:
    """The options of the sweep engine, shared by ``sweep``, ``frontier`` and ``workspace``: the
    cluster, the retries, the DLCC's tolerance, grid and caps, the output switches (arguments
    as for :func:`add_parser`; ``recording_file``: the recording's default name in ``--out``)."""
    import os

    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on this running Dask cluster (default: a local cluster)")
    p.add_argument("--workers", type=types.int_at_least(1, "worker processes"), default=os.cpu_count() or 1,
                   help="worker processes of the local cluster (default: one per core, %(default)s)")
    p.add_argument("--retry-failed", action="store_true", help="recompute the points recorded as failed")
    p.add_argument("--tol", type=types.positive_float("[kg]"), default=0.1,
                   help="bisection tolerance of the indirect DLCC [kg] (default: %(default)s)")
    p.add_argument("--intervals", type=types.intervals, default=types.DEFAULT_INTERVALS,
                   help="collocation intervals of the direct method (>= 4; below 20 under-resolved; "
                        "default: %(default)s)")
    p.add_argument("--refine-direct", action="store_true",
                   help="double the direct grid, warm-started, until the DLCC changes by < 0.1%% (slow)")
    p.add_argument("--max-nodes", type=types.int_at_least(2, "mesh nodes"), default=None,
                   help="node cap per TPBVP try (default: the solver's, 20000)")
    add_bvp(p)
    if add_tension is not None:
        add_tension(p)
    common_caps(p)
    p.add_argument("--no-figures", action="store_true", help="do not write the PNG figures")
    p.add_argument("--json", action="store_true", help="print one JSON summary object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar or messages on stderr")
    p.add_argument("--tries", action="store_true",
                   help="also print every TPBVP try, direct NLP and search of every point on stderr, as "
                        "the workers report them (a long point says what it is doing)")
    add_rerun(p, recording_file)
