"""What a capacity map shows: heat maps per height slice, a text table and a rerun recording.

All take the map's records (the sweep table's rows, :data:`cable_robot.app.sweep.store.SCHEMA`,
with ``goal`` and ``goal_static_capacity_kg``):

- ``figures/workspace_<robot>_<axis><value>.png``, one per height slice: the DLCC of each
  model from the start pose to each goal (the indirect value; a goal where the direct
  one differs by more than 1 % is starred, one where a method did not converge shows the
  value it has, with a ``?``), and beside it the static capacity on a finer lattice, on one
  colour scale; goals outside the static workspace are hatched grey, the border of the
  static workspace is dashed on every panel and the start pose is a white star;
- ``figures/workspace_<robot>_poses.png`` for goals that form no lattice (``--poses``):
  the same panels as scatter plots;
- ``workspace.rrd``: the robot's anchors and, per model, the goals as 3-D points coloured
  by their DLCC (outside goals small and grey), the start pose and the table.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..figures import pyplot, save_figure
from ..recording import Recording, entity_name
from ..sweep.worker import AGREEMENT, OUTSIDE

#: Static-capacity lattice of a slice's panel: points per axis.
STATIC_POINTS = 41


def dlcc_value(r: dict) -> float | None:
    """The DLCC a map shows for a record [kg]: the indirect one, else the direct one, 0 outside
    the static workspace, None when neither method has one."""
    if r["status"] == OUTSIDE:
        return 0.0
    for key in ("indirect_kg", "direct_kg"):
        if r.get(key) is not None:
            return float(r[key])
    return None


def _models(records: Sequence[dict]) -> list[str]:
    models = dict.fromkeys(r["model"] for r in records)
    return sorted(models, key=lambda m: (m != "rigid", -float(m.split("=")[1]) if "=" in m else 0.0))


def table_text(records: Sequence[dict], names: Sequence[str], axes: Sequence[int]) -> str:
    """The map as a fixed-width table, one line per goal and model.

    Args:
        records: The map's records.
        names: The pose coordinates' names (:func:`.grid.axis_names`).
        axes: The position coordinates shown (:func:`.grid.position_axes`).

    Returns:
        The table: positions [m], static capacity at the goal, DLCC of both methods [kg],
        their difference [%] and the status.
    """
    cols = [f"{names[a]} [m]" for a in axes]
    head = (" ".join(f"{c:>8}" for c in cols) + f" {'model':<8} {'boundary':<8} {'static':>8} {'indirect':>9} "
            f"{'direct':>9} {'diff':>7} {'time':>6}  status")
    lines = [head, "-" * len(head)]
    order = sorted(records, key=lambda r: (_models(records).index(r["model"]), r["boundary"],
                                           tuple(reversed([(r.get("goal") or [0.0] * (max(axes) + 1))[a]
                                                           for a in axes]))))
    for r in order:
        def f(key, fmt):
            v = r.get(key)
            return "-" if v is None else format(v, fmt)

        goal = r.get("goal") or []
        pos = " ".join(f"{goal[a]:>8.3f}" if len(goal) > a else f"{'-':>8}" for a in axes)
        diff = "-" if r.get("relative_difference") is None else f"{100 * r['relative_difference']:+.2f}%"
        status = r["status"] + (f" ({r['error']})" if r.get("error") and r["status"] != "ok" else "")
        lines.append(f"{pos} {r['model']:<8} {r['boundary']:<8} {f('goal_static_capacity_kg', '.3f'):>8} "
                     f"{f('indirect_kg', '.3f'):>9} {f('direct_kg', '.3f'):>9} {diff:>7} {f('wall_s', '.0f'):>5}s  "
                     f"{status}")
    return "\n".join(lines)


def _lattice(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The sorted x and y values if ``points`` (m, 2) fill their lattice exactly once, else None."""
    xs, ys = np.unique(np.round(points[:, 0], 9)), np.unique(np.round(points[:, 1], 9))
    if len(xs) * len(ys) != len(points) or len(np.unique(np.round(points, 9), axis=0)) != len(points):
        return None
    return xs, ys


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around lattice values (half a step beyond the ends; 0.05 m around a single value)."""
    if len(v) == 1:
        return np.array([v[0] - 0.05, v[0] + 0.05])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.r_[v[0] - (mid[0] - v[0]), mid, v[-1] + (v[-1] - mid[-1])]


def _marker(r: dict) -> str:
    """The mark after a goal's value: ``*`` the methods disagree, ``?`` one did not converge."""
    return {"disagree": "*", "unconverged": "?", "failed": "?"}.get(r["status"], "")


def static_lattice(robot, xs: np.ndarray, ys: np.ndarray, fixed: Sequence[float], axes: Sequence[int],
                   level: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The static capacity [kg] on a :data:`STATIC_POINTS`-square lattice over ``xs`` x ``ys``
    (0 outside the static workspace), at ``level`` on the third axis, other coordinates ``fixed``.

    Returns:
        ``(gx, gy, capacity)``: the lattice's values and the capacities, shape (len(gy), len(gx)).
    """
    from ...static_workspace import pose_capacity

    gx = np.linspace(xs.min(), xs.max(), STATIC_POINTS) if xs.max() > xs.min() else xs
    gy = np.linspace(ys.min(), ys.max(), STATIC_POINTS) if ys.max() > ys.min() else ys
    cap = np.zeros((len(gy), len(gx)))
    X = np.asarray(fixed, float).copy()
    if level is not None:
        X[axes[2]] = level
    for i, y in enumerate(gy):
        for j, x in enumerate(gx):
            X[axes[0]], X[axes[1]] = x, y
            c = pose_capacity(robot, X).capacity_kg
            cap[i, j] = c if np.isfinite(c) else np.nan
    return gx, gy, cap


def fig_slice(records: Sequence[dict], robot, axes: Sequence[int], names: Sequence[str], level: float | None,
              start: Sequence[float], title: str, vmax: float | None = None):
    """One height slice: a DLCC heat map per model and the static capacity beside them.

    Args:
        records: The slice's records (every goal at the same height; one per goal and model).
        robot: The robot (for the static capacity lattice).
        axes: The position coordinates (:func:`.grid.position_axes`); the first two are the
            panels' axes, the third (if any) is the slice's.
        names: The pose coordinates' names.
        level: The slice's value on the third axis [m] (None for a planar grid).
        start: The start pose X0 [m, rad] (a white star where it lies in the slice).
        title: Figure title.
        vmax: Top of the colour scale [kg] (None: the largest value shown).

    Returns:
        The ``matplotlib.figure.Figure``.
    """
    plt = pyplot()
    from matplotlib.colors import Normalize

    models = _models(records)
    goals = np.array([[r["goal"][axes[0]], r["goal"][axes[1]]] for r in records if r["model"] == models[0]])
    lattice = _lattice(goals)
    xs, ys = (lattice if lattice is not None else (np.unique(goals[:, 0]), np.unique(goals[:, 1])))
    fixed = records[0]["goal"]
    gx, gy, cap = static_lattice(robot, _edges(xs)[[0, -1]], _edges(ys)[[0, -1]], fixed, axes, level)
    values = [dlcc_value(r) for r in records]
    top = vmax if vmax is not None else max([v for v in values if v is not None] + [float(np.nanmax(cap)), 1.0])
    norm = Normalize(0.0, top)
    cmap = plt.get_cmap("viridis").copy()
    fig, panels = plt.subplots(1, len(models) + 1, figsize=(4.4 * (len(models) + 1) + 1.0, 4.9), squeeze=False)
    panels = panels[0]
    on_slice = level is None or abs(start[axes[2]] - level) < 1e-9
    for ax, model in zip(panels, models):
        rows = [r for r in records if r["model"] == model]
        if lattice is not None:
            grid = np.full((len(ys), len(xs)), np.nan)
            out = np.zeros_like(grid, dtype=bool)
            for r in rows:
                j = int(np.argmin(abs(xs - r["goal"][axes[0]])))
                i = int(np.argmin(abs(ys - r["goal"][axes[1]])))
                v = dlcc_value(r)
                grid[i, j] = np.nan if v is None else v
                out[i, j] = r["status"] == OUTSIDE
                label = "out" if r["status"] == OUTSIDE else ("-" if v is None else f"{v:.1f}") + _marker(r)
                ax.text(xs[j], ys[i], label, ha="center", va="center", fontsize=7,
                        color="k" if out[i, j] or (v is not None and v > 0.6 * top) else "w")
            ex, ey = _edges(xs), _edges(ys)
            ax.pcolormesh(ex, ey, np.ma.masked_where(out | np.isnan(grid), grid), cmap=cmap, norm=norm)
            ax.pcolormesh(ex, ey, np.ma.masked_where(~out, np.ones_like(grid)), cmap="Greys", vmin=0, vmax=4,
                          hatch="xx", edgecolor="0.6", lw=0.0)
        else:
            g = np.array([[r["goal"][axes[0]], r["goal"][axes[1]]] for r in rows])
            v = np.array([np.nan if dlcc_value(r) is None else dlcc_value(r) for r in rows])
            inside = np.array([r["status"] != OUTSIDE for r in rows])
            ax.scatter(g[inside, 0], g[inside, 1], c=v[inside], cmap=cmap, norm=norm, s=60, edgecolors="k")
            ax.scatter(g[~inside, 0], g[~inside, 1], marker="x", color="0.5", s=40, label="outside")
        ax.set_title(f"DLCC, {model} ({rows[0]['boundary']}, tf = {rows[0]['tf']:g} s)", fontsize=9)
    ax = panels[-1]
    ax.pcolormesh(_edges(gx), _edges(gy), np.ma.masked_where(~(cap > 0), cap), cmap=cmap, norm=norm)
    ax.scatter(goals[:, 0], goals[:, 1], s=6, color="k", label="goals")
    ax.set_title("static capacity (held at rest)", fontsize=9)
    for ax in panels:
        if np.any(cap > 0) and cap.shape[0] > 1 and cap.shape[1] > 1:
            ax.contour(gx, gy, (cap > 0).astype(float), levels=[0.5], colors="0.3", linestyles="--",
                       linewidths=1.0)
        ax.plot(start[axes[0]], start[axes[1]], marker="*", ms=14, color="w" if on_slice else "none",
                markeredgecolor="k", ls="none",
                label="start X0" if on_slice else f"start X0 (at {names[axes[2]]} = {start[axes[2]]:g} m)")
        ax.set_xlabel(f"{names[axes[0]]} [m]")
        ax.set_ylabel(f"{names[axes[1]]} [m]")
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlim(_edges(xs)[0], _edges(xs)[-1])
        ax.set_ylim(_edges(ys)[0], _edges(ys)[-1])
    panels[-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.13), ncol=2, frameon=False)
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=list(panels), label="payload [kg]", shrink=0.85)
    notes = ["numbers: DLCC [kg] (indirect)", "out: outside the static workspace (grey)", "dashed: its border"]
    if any(_marker(r) == "*" for r in records):
        notes.append(f"*: the direct DLCC differs by more than {100 * AGREEMENT:g}%")
    if any(_marker(r) == "?" for r in records):
        notes.append("?: a method did not converge (the value is the other's)")
    fig.suptitle(title, fontsize=10)
    fig.text(0.01, 0.01, textwrap.fill("; ".join(notes), 40 + 45 * len(panels)), fontsize=7, ha="left",
             va="bottom")
    return fig


def slices(records: Sequence[dict], axes: Sequence[int]) -> dict:
    """``{level: records}`` by the value of the third position axis (``{None: records}`` for two axes)."""
    if len(axes) < 3:
        return {None: list(records)}
    out: dict = {}
    for r in records:
        out.setdefault(round(float(r["goal"][axes[2]]), 9), []).append(r)
    return dict(sorted(out.items()))


def write_figures(records: Sequence[dict], out: Path, robot, axes: Sequence[int], names: Sequence[str],
                  start: Sequence[float]) -> list[Path]:
    """One figure per height slice (or one scatter figure for goals that form no lattice).

    Raises:
        OSError: A figure cannot be written.
    """
    records = [r for r in records if r.get("goal") is not None]
    if not records:
        return []
    label = entity_name(records[0]["robot"])
    values = [v for v in (dlcc_value(r) for r in records) if v is not None]
    caps = [r["goal_static_capacity_kg"] for r in records if r.get("goal_static_capacity_kg") is not None
            and np.isfinite(r["goal_static_capacity_kg"])]
    vmax = max(values + caps + [1.0])
    groups = slices(records, axes)
    on_lattice = all(_lattice(np.array([[r["goal"][axes[0]], r["goal"][axes[1]]] for r in rows
                                        if r["model"] == rows[0]["model"]])) is not None for rows in groups.values())
    written = []
    if not on_lattice:
        groups = {None: records} if len(axes) < 3 else groups
    for level, rows in groups.items():
        where = "" if level is None else f"{names[axes[2]]} = {level:g} m"
        stem = (f"workspace_{label}" + ("" if level is None else f"_{names[axes[2]]}{level:g}")
                + ("" if on_lattice else "_poses"))
        fig = fig_slice(rows, robot, axes, names, level, start,
                        f"{records[0]['robot']}: capacity map from X0 = {[round(v, 3) for v in start]}"
                        + (f", goals at {where}" if where else ""), vmax=vmax)
        written.append(save_figure(fig, out / "figures" / f"{stem}.png"))
    return written


def _rgb(values: np.ndarray, top: float) -> np.ndarray:
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    return (np.asarray(cmap(np.clip(values / top, 0.0, 1.0)))[:, :3] * 255).astype(np.uint8)


def record_workspace(records: Sequence[dict], path: Path, robot, axes: Sequence[int], start: Sequence[float],
                     table: str | None = None, say: Callable[[str], None] = lambda m: None) -> Path | None:
    """A rerun recording of the map: the anchors, the goals coloured by DLCC per model, the start pose.

    Entities: ``robot/...`` (:meth:`~cable_robot.app.recording.Recording.log_robot`),
    ``workspace/<model>/goals`` (the goals inside the static workspace, coloured by their
    DLCC on one scale, labelled in kg), ``workspace/<model>/outside`` (grey),
    ``workspace/start`` and ``workspace/table``.

    Returns:
        ``path``, or None if no record has a goal.

    Raises:
        OSError: The recording cannot be written.
    """
    records = [r for r in records if r.get("goal") is not None]
    if not records:
        return None
    rows_by_model = {m: [r for r in records if r["model"] == m] for m in _models(records)}
    values = [v for v in (dlcc_value(r) for r in records) if v is not None]
    top = max(values + [1.0])

    def position(goal) -> np.ndarray:
        p = np.zeros(3)
        p[:len(axes)] = [goal[a] for a in axes]
        return p

    with Recording(path, name=f"cable_robot capacity map of {records[0]['robot']}") as rec:
        rr = rec.rr
        rec.log_robot(robot)
        rec.rec.log("workspace/start", rr.Points3D([position(start)], radii=0.03, colors=[[230, 60, 60]],
                                                   labels=["start X0"]), static=True)
        for model, rows in rows_by_model.items():
            inside = [r for r in rows if r["status"] != OUTSIDE and dlcc_value(r) is not None]
            outside = [r for r in rows if r["status"] == OUTSIDE]
            root = f"workspace/{entity_name(model)}"
            if inside:
                v = np.array([dlcc_value(r) for r in inside])
                rec.rec.log(f"{root}/goals", rr.Points3D(np.array([position(r["goal"]) for r in inside]), radii=0.025,
                                                         colors=_rgb(v, top),
                                                         labels=[f"{x:.2f} kg{_marker(r)}" for x, r in zip(v, inside)]),
                            static=True)
            if outside:
                rec.rec.log(f"{root}/outside", rr.Points3D(np.array([position(r["goal"]) for r in outside]),
                                                           radii=0.01, colors=[[150, 150, 150]],
                                                           labels=["outside"] * len(outside)), static=True)
        if table:
            rec.log_text("workspace/table", "```\n" + table + "\n```")
    say(f"workspace: recorded {len(records)} goals")
    return path
