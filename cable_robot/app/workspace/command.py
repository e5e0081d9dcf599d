"""``cable-robot workspace``: capacity maps of the workspace, on the sweep engine.

The DLCC of a move from one start pose (the task's X0 by default) to every goal of a grid
of positions at one orientation (``--grid 5x5x2``, the box ``--x/--y/--z``, by default the
static workspace at the task's heights, :func:`.grid.default_box`), or to every pose of a
file (``--poses``), for the chosen models, as the points of a sweep: on a local Dask
cluster or a running one, with its progress bar, Ctrl-C, resume (``OUT/points.parquet``)
and killed-worker handling. A goal outside the static workspace is marked ``outside``
(its DLCC is 0), not searched and not failed. The poses are runtime inputs of the compiled
code: a map compiles nothing the study has not. Beside ``points.parquet`` and ``paths/``
it writes ``table.txt``, the heat maps (:mod:`.report`) and ``workspace.rrd``. Exit
status as the sweep's (an ``outside`` goal counts as settled).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ...errors import ParameterError
from . import grid as goal_grid
from .report import record_workspace, table_text, write_figures


def goals_for(robot, *, grid: str | Sequence[int] = "5x5x2", x=None, y=None, z=None, orientation=None,
              poses=None) -> tuple[np.ndarray, goal_grid.GoalGrid | None]:
    """The goals of a map: the poses given, or the grid's.

    Args:
        robot: The robot.
        grid: Values per position axis (``"5x5x2"`` or a sequence).
        x, y, z: Ranges ``(low, high)`` [m] of the position axes (None: :func:`.grid.default_box`).
        orientation: The other pose coordinates of every goal [rad] (None: the task goal's).
        poses: The goals as an array, one pose per row (instead of a grid).

    Returns:
        ``(goals, grid)``: the goals (one pose per row) and the :class:`.grid.GoalGrid` (None for ``poses``).

    Raises:
        ParameterError: A bad count, range, orientation or pose.
    """
    k = robot.kinematics.nx
    if poses is not None:
        arr = np.atleast_2d(np.asarray(poses, float))
        if arr.shape[1] != k or not np.all(np.isfinite(arr)):
            raise ParameterError(f"each goal is a pose of {k} finite numbers, got an array of shape {arr.shape}",
                                 value=arr.shape, name="poses")
        return arr, None
    axes = goal_grid.position_axes(robot)
    counts = goal_grid.parse_counts(grid, len(axes)) if isinstance(grid, str) else tuple(int(c) for c in grid)
    if len(counts) != len(axes):
        raise ParameterError(f"the grid needs {len(axes)} counts, one per position axis, got {counts}", value=counts,
                             name="--grid")
    others = [i for i in range(k) if i not in axes]
    fixed = np.asarray(robot.task.xf, float).copy()
    if orientation is not None:
        vals = np.asarray(orientation, float).ravel()
        if vals.size != len(others) or not np.all(np.isfinite(vals)):
            names = goal_grid.axis_names(robot)
            raise ParameterError(f"--orientation takes {len(others)} numbers ({', '.join(names[i] for i in others)}) "
                                 f"[rad], got {list(vals)}", value=list(vals), name="--orientation")
        fixed[others] = vals
    given = [x, y, z][:len(axes)]
    box = goal_grid.default_box(robot, axes, counts, fixed, given)
    g = goal_grid.GoalGrid(axes=axes, counts=counts, box=box, fixed=tuple(float(v) for v in fixed))
    return g.poses(), g


def check_start(robot, start) -> tuple[float, ...]:
    """The start pose (the task's X0 when None), which must lie in the static workspace.

    Raises:
        ParameterError: The start is outside the static workspace (with the reason).
    """
    from ...static_workspace import pose_capacity

    X0 = robot.task.x0 if start is None else start
    held = pose_capacity(robot, X0)
    if not held.inside:
        raise ParameterError(f"the start pose {list(held.pose)} is outside the static workspace: {held.reason}. "
                             "Fix: give --start inside it", value=list(held.pose), name="--start")
    return held.pose


def workspace(robot=None, goals=None, *, grid: str | Sequence[int] = "5x5x2", x=None, y=None, z=None,
              orientation=None, start=None, models: Sequence[float | None] = (None,), tf: float | None = None,
              boundary: str = "rest", out: str | Path | None = None, executor=None, workers: int | None = None,
              settings=None, progress: bool = False):
    """A capacity map as a table: one row per goal and model (Python API).

    Args:
        robot: The robot file (None: the bundled robot).
        goals: Goal poses, one per row (None: the grid's, see :func:`goals_for`).
        grid, x, y, z, orientation: The grid of goals (:func:`goals_for`).
        start: The start pose [m, rad] (None: the task's X0).
        models: Drive stiffnesses K [N m/rad]; None is the rigid model.
        tf: Move duration [s] (None: the task's).
        boundary: ``rest`` or ``hold``.
        out: Output directory, resumable as a sweep's (None: in memory only).
        executor: A Dask client, a scheduler address, a ``concurrent.futures`` executor, or
            None for a local Dask cluster (:func:`cable_robot.app.sweep.run.run_sweep`).
        workers: Worker processes of a local cluster.
        settings: :class:`cable_robot.app.sweep.worker.SweepSettings`.
        progress: Show the progress bar.

    Returns:
        The :class:`pyarrow.Table` of the points (:data:`cable_robot.app.sweep.store.SCHEMA`)
        with one more column per pose coordinate of the goal (``goal_x``, ``goal_y``, ...),
        sorted by model and goal; ``.to_pandas()`` where pandas is installed.
    """
    from ...codegen.loader import load_robot
    from ..sweep.points import RobotSpec
    from ..sweep.points import grid as sweep_grid
    from ..sweep.run import run_sweep

    spec = RobotSpec.read(robot)
    loaded = load_robot(spec.path, progress=lambda m: None)
    poses, _ = goals_for(loaded, grid=grid, x=x, y=y, z=z, orientation=orientation, poses=goals)
    X0 = check_start(loaded, start)
    points = sweep_grid([spec], list(models), [spec.tf if tf is None else float(tf)], (boundary,), poses,
                        None if start is None else X0)
    table = run_sweep(points, executor, settings=settings, out=out, workers=workers, progress=progress).table
    return with_goal_columns(table, points, goal_grid.axis_names(loaded))


def with_goal_columns(table, points, names: Sequence[str]):
    """The map's rows of ``table``, in the order of ``points``, with a column ``goal_<name>`` per coordinate."""
    import pyarrow as pa

    order = {p.key: i for i, p in enumerate(points)}
    rows = sorted((r for r in table.to_pylist() if r["key"] in order), key=lambda r: order[r["key"]])
    from ..sweep.store import to_table

    out = to_table(rows)
    for j, name in enumerate(names):
        out = out.append_column(f"goal_{name}", pa.array([r["goal"][j] for r in rows], pa.float64()))
    return out


def cmd_workspace(args) -> int:
    from ...codegen.loader import load_robot
    from ..command_support import progress
    from ..sweep.command import GridReport, run_grid
    from ..sweep.points import RobotSpec, grid, parse_boundaries, parse_stiffnesses

    say = progress(args.quiet)
    spec = RobotSpec.read(args.robot)
    robot = load_robot(spec.path, progress=say)
    k = robot.kinematics.nx
    poses = goal_grid.read_poses(args.poses, k) if args.poses is not None else None
    ranges = {a: None if getattr(args, a) is None else goal_grid.parse_range(getattr(args, a), a) for a in "xyz"}
    orientation = None if args.orientation is None else [float(v) for v in _numbers(args.orientation, "orientation")]
    start = None if args.start is None else goal_grid.parse_pose(args.start, k, "start")
    goals, g = goals_for(robot, grid=args.grid, orientation=orientation, poses=poses, **ranges)
    X0 = check_start(robot, start)
    tf = spec.tf if args.tf is None else args.tf
    points = grid([spec], parse_stiffnesses(args.model), [tf], parse_boundaries(args.boundary), goals,
                  None if start is None else X0)
    names = goal_grid.axis_names(robot)
    if g is not None:
        axes = g.axes
    else:  # goals from a file: drawn over the position axes, or the first coordinates of another chain
        try:
            axes = goal_grid.position_axes(robot)
        except ParameterError:
            axes = tuple(range(min(3, k)))
    if g is not None:
        say("cable-robot workspace: goals on a " + " x ".join(
            f"{c} ({names[a]} {lo:g}..{hi:g} m)" for a, c, (lo, hi) in zip(g.axes, g.counts, g.box))
            + f" grid at {', '.join(f'{names[i]} = {g.fixed[i]:g}' for i in range(k) if i not in g.axes) or 'one pose'}")
    report = GridReport(  # the records are this map's points only (SweepResult.table)
        name="workspace",
        table=lambda records: table_text(records, names, axes),
        figures=lambda records, out: write_figures(records, out, robot, axes, names, X0),
        recording=lambda records, out, path, say: record_workspace(records, path, robot, axes, X0,
                                                                   table_text(records, names, axes)),
        recording_file="workspace.rrd", recording_what="the goals coloured by their DLCC",
        settled=lambda r: r["status"] in ("ok", "outside"),
        unsettled="inside the static workspace did not converge, failed, or gave two DLCC more than 1% apart")
    return run_grid(args, [spec], points, report, loaded={spec.path: robot})


def _numbers(text: str, name: str) -> list[float]:
    try:
        return [float(v) for v in str(text).split(",")]
    except ValueError:
        raise ParameterError(f"--{name} takes numbers, comma-separated, got {text!r}", value=text,
                             name=f"--{name}") from None


def add_parser(sub, add_sweep_options, types) -> None:
    """Add the ``workspace`` subparser; ``add_sweep_options(p)`` adds the sweep's engine options."""
    p = sub.add_parser("workspace", help="capacity maps: the DLCC from the start pose to every goal of a grid, and "
                                         "the static capacity, on Dask (resumable, as a sweep)")
    p.add_argument("--robot", type=Path, default=None, metavar="ROBOT.toml",
                   help="robot file (default: the bundled robot)")
    p.add_argument("--grid", default="5x5x2", metavar="NXxNYxNZ",
                   help="goals per position axis, e.g. 5x5x2: x, y and z (height) values (default: %(default)s)")
    for a, what in (("x", "x"), ("y", "y"), ("z", "z (height, down)")):
        p.add_argument(f"--{a}", default=None, metavar="LOW:HIGH",
                       help=f"range of the goals' {what} [m] (default: "
                            + ("the task's start to goal height)" if a == "z" else "the extent of the static workspace)"))
    p.add_argument("--orientation", default=None, metavar="PSI,THETA,PHI",
                   help="the goals' other coordinates [rad] (default: the task goal's)")
    p.add_argument("--poses", type=Path, default=None, metavar="FILE",
                   help="goals from a text file, one pose per line (instead of the grid)")
    p.add_argument("--start", default=None, metavar="X,Y,Z,...",
                   help="start pose [m, rad], comma-separated (default: the task's x0)")
    p.add_argument("--model", default="rigid", metavar="M,M,...",
                   help="models, comma-separated: 'rigid' or a drive stiffness K [N m/rad] (default: %(default)s)")
    p.add_argument("--tf", type=types.positive_float("[s]"), default=None,
                   help="move duration [s] (default: the task's)")
    p.add_argument("--boundary", default="rest", metavar="B",
                   help="capacity definition: rest or hold (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("workspace"),
                   help="output directory: points.parquet, paths/, table.txt, figures/, workspace.rrd "
                        "(default: %(default)s)")
    add_sweep_options(p)


__all__ = ["add_parser", "check_start", "cmd_workspace", "goals_for", "workspace", "with_goal_columns"]
