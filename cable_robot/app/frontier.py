"""``cable-robot frontier``: the payload-duration frontier of one robot, on the sweep engine.

The DLCC of each model against the move's duration tf (``rest``, both methods), as the
points of a sweep (:mod:`cable_robot.app.sweep`): on a local Dask cluster or a running one,
with its progress bar, Ctrl-C, resume (``OUT/points.parquet``) and killed-worker handling.
Read the other way, the same curve is the minimum time of each payload: the DLCC at tf is
the heaviest payload whose minimum time is tf (the two questions are inverse to each
other; ``cable-robot mintime`` answers one point of it directly). Beside the sweep's own
files it writes ``figures/frontier_<robot>.png`` (:func:`fig_frontier`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .figures import pyplot, save_figure


def fig_frontier(records: Sequence[dict], title: str, paper: Mapping[str, float] | None = None):
    """The frontier: DLCC against tf (left) and the minimum time against payload (right).

    One line per model (indirect: circles on a line; direct: crosses), the rigid model
    thick, as the envelope the flexible ones approach as K grows; the static capacity as
    a dashed horizontal line (the level long, slow moves fall back to: they must hold the
    load); the paper's 1 s values as stars, where given. The right panel reads the
    indirect points the other way, minimum time against payload, on their rising branch
    (:func:`minimum_time_branch`).

    Args:
        records: One robot's sweep records (``rest``).
        title: Figure title.
        paper: ``{model label: kg}`` at tf = 1 s to mark (None: none).

    Returns:
        The ``matplotlib.figure.Figure``.
    """
    plt = pyplot()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.6))
    models = sorted({r["model"] for r in records}, key=lambda m: (m == "rigid", -_stiffness(m)))
    for k, model in enumerate(models):
        rows = sorted((r for r in records if r["model"] == model), key=lambda r: r["tf"])
        tf = np.array([r["tf"] for r in rows])
        ind = np.array([np.nan if r.get("indirect_kg") is None else r["indirect_kg"] for r in rows])
        dir_ = np.array([np.nan if r.get("direct_kg") is None else r["direct_kg"] for r in rows])
        rigid = model == "rigid"
        style = {"color": "k" if rigid else f"C{k % 10}", "lw": 2.6 if rigid else 1.4}
        label = "rigid (the envelope)" if rigid else model
        ax.plot(tf, ind, marker="o", label=f"{label}, indirect", **style)
        ax.plot(tf, dir_, ls="none", marker="x", ms=7, color=style["color"], label=f"{label}, direct")
        rising = minimum_time_branch(tf, ind)
        ax2.plot(ind[rising], tf[rising], marker="o", label=label, **style)
    caps = [r["static_capacity_kg"] for r in records if r.get("static_capacity_kg") is not None]
    if caps:
        cap = float(np.min(caps))
        ax.axhline(cap, color="0.4", ls="--", lw=1.0, label=f"static capacity {cap:.2f} kg")
        ax2.axvline(cap, color="0.4", ls="--", lw=1.0, label="static capacity")
    for model, kg in (paper or {}).items():
        ax.plot([1.0], [kg], marker="*", ms=12, ls="none", color="0.5", markeredgecolor="k",
                label=f"paper at 1 s ({', '.join(paper)})" if model == next(iter(paper)) else None)
    ax.set_xlabel("move duration tf [s]")
    ax.set_ylabel("DLCC [kg]")
    ax.set_title("payload against duration (rest)")
    ax2.set_xlabel("payload [kg]")
    ax2.set_ylabel("minimum time [s]")
    ax2.set_title("minimum time against payload (the rising branch)")
    for a in (ax, ax2):
        a.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    ax2.legend(fontsize=7, loc="upper left")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def minimum_time_branch(tf: np.ndarray, dlcc: np.ndarray) -> np.ndarray:
    """The points of a frontier that are minimum times: those whose DLCC exceeds that of
    every shorter duration (a mask over ``tf``, sorted ascending).

    Above the static capacity a longer `rest` move must hold the load for longer, so the
    DLCC falls again past its peak; a payload on that falling branch is carried sooner, at
    the rising branch's duration, so those points are no minimum times.
    """
    best, keep = -np.inf, np.zeros(len(tf), dtype=bool)
    for i in np.argsort(tf, kind="stable"):
        if np.isfinite(dlcc[i]) and dlcc[i] > best:
            keep[i], best = True, dlcc[i]
    return keep


def _stiffness(model: str) -> float:
    return float(model.split("=")[1]) if model.startswith("K=") else float("inf")


def frontier_figures(records: Sequence[dict], out: Path, grid: set[tuple]) -> list[Path]:
    """``figures/frontier_<robot>.png`` per robot, from the records of this command's grid
    (``(robot_id, model, tf)`` in ``grid``; ``OUT`` may hold other points too)."""
    from .recording import entity_name
    from .study.config import PAPER_DLCC_KG, PAPER_ROBOT

    mine = [r for r in records if (r["robot_id"], r["model"], r["tf"]) in grid and r["boundary"] == "rest"]
    written = []
    for rid in dict.fromkeys(r["robot_id"] for r in mine):
        rows = [r for r in mine if r["robot_id"] == rid]
        name = rows[0]["robot"]
        paper = {m: v for m, v in PAPER_DLCC_KG.items() if any(r["model"] == m for r in rows)} \
            if name == PAPER_ROBOT else None
        written.append(save_figure(fig_frontier(rows, f"{name}: the payload-duration frontier", paper),
                                   out / "figures" / f"frontier_{entity_name(name)}.png"))
    return written


def frontier(robot=None, models: Sequence[float | None] = (None, 20.0, 5.0),
             durations: Sequence[float] = tuple(0.5 + 0.25 * i for i in range(7)), *, out: str | Path | None = None,
             executor=None, workers: int | None = None, settings=None, progress: bool = False):
    """The frontier as a table: one row per (model, tf), ``rest``, both methods (Python API).

    Args:
        robot: The robot file (None: the bundled robot).
        models: Drive stiffnesses K [N m/rad]; None is the rigid model.
        durations: Move durations [s].
        out: Output directory, resumable as a sweep's (None: in memory only).
        executor: A Dask client, a scheduler address, a ``concurrent.futures`` executor,
            or None for a local Dask cluster (:func:`cable_robot.app.sweep.run.run_sweep`).
        workers: Worker processes of a local cluster.
        settings: :class:`cable_robot.app.sweep.worker.SweepSettings` (tolerance, grid, caps).
        progress: Show the progress bar.

    Returns:
        The :class:`pyarrow.Table` of the points (:data:`cable_robot.app.sweep.store.SCHEMA`;
        ``.to_pandas()`` where pandas is installed), sorted by model and duration.
    """
    from .sweep.points import RobotSpec, grid
    from .sweep.run import run_sweep

    spec = RobotSpec.read(robot)
    points = grid([spec], list(models), [float(t) for t in durations], ("rest",))
    table = run_sweep(points, executor, settings=settings, out=out, workers=workers, progress=progress).table
    keys = {p.key for p in points}
    rows = sorted((r for r in table.to_pylist() if r["key"] in keys),
                  key=lambda r: (r["stiffness"] is None, r["stiffness"] or 0.0, r["tf"]))
    from .sweep.store import to_table

    return to_table(rows)


def _model_list(text: str) -> str:
    """``--model rigid,20,5`` as the sweep's ``--stiffness`` list (``rigid`` or K values)."""
    return ",".join(s.strip() for s in str(text).split(","))


def cmd_frontier(args) -> int:
    from .sweep.command import cmd_sweep
    from .sweep.points import RobotSpec, parse_durations, parse_stiffnesses

    spec = RobotSpec.read(args.robot)
    stiff = parse_stiffnesses(_model_list(args.model))
    durations = parse_durations(args.tf)
    labels = {None: "rigid", **{k: f"K={k:g}" for k in stiff if k is not None}}
    grid = {(spec.ident, labels[k], tf) for k in stiff for tf in durations}
    sweep_args = argparse.Namespace(**{**vars(args), "robot": [args.robot] if args.robot else None,
                                       "stiffness": _model_list(args.model), "boundary": "rest"})
    return cmd_sweep(sweep_args, extra_figures=lambda records, out: frontier_figures(records, out, grid))


def add_parser(sub, add_sweep_options) -> None:
    """Add the ``frontier`` subparser; ``add_sweep_options(p)`` adds the sweep's engine options."""
    p = sub.add_parser("frontier", help="the payload-duration frontier: DLCC against tf per model, on Dask "
                                        "(resumable, as a sweep)")
    p.add_argument("--robot", type=Path, default=None, metavar="ROBOT.toml",
                   help="robot file (default: the bundled robot)")
    p.add_argument("--model", default="rigid,20,5", metavar="M,M,...",
                   help="models, comma-separated: 'rigid' or a drive stiffness K [N m/rad] (default: %(default)s)")
    p.add_argument("--tf", default="0.5:2:0.25", metavar="T0:T1:STEP",
                   help="move durations [s]: a range start:stop:step and/or values, comma-separated "
                        "(default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("frontier"),
                   help="output directory: points.parquet, paths/, figures/ (frontier_<robot>.png), "
                        "sweep.rrd (default: %(default)s)")
    add_sweep_options(p)
