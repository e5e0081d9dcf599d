"""What a sweep shows: figures of the DLCC against stiffness and duration, bars per geometry,
a text table, and a rerun recording of every point's path at its DLCC.

All take the sweep's table as records (``table.to_pylist()``, :data:`.store.SCHEMA`),
so they draw the points done in earlier runs as well as this run's. Files
(:func:`write_figures`, :func:`record_sweep`; ``table.txt`` is :func:`table_text`):

- ``figures/dlcc_vs_stiffness_<robot>.png``: DLCC against K on a log axis, one line per
  duration and boundary (indirect: filled circles on a line; direct: crosses), and the
  rigid values of the same duration and boundary as horizontal asymptotes (indirect dashed,
  direct dotted: the limit each method's flexible values tend to as K grows);
- ``figures/dlcc_vs_tf_<robot>.png``: DLCC against the move duration, one line per model
  and boundary;
- ``figures/capacity_<robot>.png``: one bar chart per geometry (indirect and direct, per
  model, duration and boundary);
- ``figures/capacity_robots.png`` (two or more geometries): all of them side by side, per
  model, one colour per robot and boundary;
- ``sweep.rrd``: entity ``sweep/<robot>/<boundary>/<model>/tf<tf>`` per point.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..figures import pyplot, fig_capacity, save_figure
from ..recording import Recording, entity_name

_BOUNDARY_STYLE = {"rest": "-", "hold": ":"}


def _robots(records: Sequence[dict]) -> dict[str, str]:
    """``{robot_id: file-name label}``: the robot's name, or its id where two share a name."""
    ids = list(dict.fromkeys(r["robot_id"] for r in records))
    names = {i: next(r["robot"] for r in records if r["robot_id"] == i) for i in ids}
    counts = {n: list(names.values()).count(n) for n in names.values()}
    return {i: (names[i] if counts[names[i]] == 1 else i) for i in ids}


def _value(r: dict, key: str) -> float:
    v = r.get(key)
    return np.nan if v is None else float(v)


def _plot_methods(ax, x, rows, boundary: str, colour: str, label: str) -> None:
    """The indirect DLCC as circles on a line (solid `rest`, dotted `hold`) and the direct one
    as crosses, against ``x``."""
    ax.plot(x, [_value(r, "indirect_kg") for r in rows], _BOUNDARY_STYLE.get(boundary, "-"), marker="o",
            color=colour, label=f"{label}: indirect")
    ax.plot(x, [_value(r, "direct_kg") for r in rows], ls="none", marker="x", ms=8, color=colour,
            label=f"{label}: direct")


def _finish(fig, ax, title: str):
    """Legend outside the axes on the right, title, tight layout."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def fig_dlcc_vs_stiffness(records: Sequence[dict], title: str):
    """DLCC [kg] against K [N m/rad] (log axis); rigid values as asymptotes (see the module docstring).

    Args:
        records: One geometry's records.
        title: Figure title.

    Returns:
        The ``matplotlib.figure.Figure``.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 4.6))
    combos = sorted({(r["tf"], r["boundary"]) for r in records})
    for k, (tf, b) in enumerate(combos):
        colour = f"C{k % 10}"
        flex = sorted((r for r in records if r["tf"] == tf and r["boundary"] == b and r["stiffness"] is not None),
                      key=lambda r: r["stiffness"])
        label = f"tf = {tf:g} s, {b}"
        if flex:
            _plot_methods(ax, [r["stiffness"] for r in flex], flex, b, colour, label)
        rigid = [r for r in records if r["tf"] == tf and r["boundary"] == b and r["stiffness"] is None]
        for r in rigid:  # the K -> infinity limit each method's flexible values tend to
            ax.axhline(_value(r, "indirect_kg"), ls="--", lw=1.0, color=colour, label=f"{label}: rigid (indirect)")
            if r.get("direct_kg") is not None:
                ax.axhline(_value(r, "direct_kg"), ls=":", lw=1.0, color=colour, label=f"{label}: rigid (direct)")
    ax.set_xscale("log")
    ax.set_xlabel("drive stiffness K [N m/rad]")
    ax.set_ylabel("DLCC [kg]")
    ax.grid(alpha=0.3, which="both")
    if not any(r["stiffness"] is not None for r in records):
        ax.text(0.5, 0.5, "no flexible points: only the rigid asymptotes", transform=ax.transAxes, ha="center")
    return _finish(fig, ax, title)


def fig_dlcc_vs_tf(records: Sequence[dict], title: str):
    """DLCC [kg] against the move duration tf [s], one line per model and boundary.

    Args:
        records: One geometry's records.
        title: Figure title.

    Returns:
        The ``matplotlib.figure.Figure``.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 4.6))
    combos = sorted({(r["stiffness"] is None, -(r["stiffness"] or 0.0), r["model"], r["boundary"])
                     for r in records})
    for k, (_, _, model, b) in enumerate(combos):
        rows = sorted((r for r in records if r["model"] == model and r["boundary"] == b), key=lambda r: r["tf"])
        _plot_methods(ax, [r["tf"] for r in rows], rows, b, f"C{k % 10}", f"{model}, {b}")
    ax.set_xlabel("move duration tf [s]")
    ax.set_ylabel("DLCC [kg]")
    ax.grid(alpha=0.3)
    return _finish(fig, ax, title)


def fig_geometry(records: Sequence[dict], title: str):
    """Bars of one geometry: indirect and direct DLCC [kg] per model (and duration, when several).

    Args:
        records: One geometry's records.
        title: Figure title.

    Returns:
        The ``matplotlib.figure.Figure``.
    """
    several = len({r["tf"] for r in records}) > 1
    records = sorted(records, key=lambda r: (r["stiffness"] is None, r["stiffness"] or 0.0, r["tf"]))
    rows = [{"model": r["model"] + (f", tf={r['tf']:g}" if several else ""), "boundary": r["boundary"],
             "indirect_kg": _value(r, "indirect_kg"), "direct_kg": _value(r, "direct_kg")} for r in records]
    return fig_capacity(rows, title)


def table_text(records: Sequence[dict]) -> str:
    """The sweep as a fixed-width text table, one line per point.

    Args:
        records: The records (any order; sorted by robot, K with rigid last, tf, boundary).

    Returns:
        The table: DLCC in [kg], the relative difference in %, time in [s].
    """
    w = max([16] + [len(r["robot"]) for r in records])  # the robot column fits every name
    head = (f"{'robot':<{w}} {'model':<9} {'tf [s]':>6} {'boundary':<8} {'indirect':>9} {'direct':>9} "
            f"{'diff':>7} {'N':>4} {'eps':>8} {'nodes':>6} {'time':>6}  status")
    lines = [head, "-" * len(head)]
    order = sorted(records, key=lambda r: (r["robot"], r["stiffness"] is None, r["stiffness"] or 0.0, r["tf"],
                                           r["boundary"]))
    for r in order:
        def f(key, fmt):
            v = r.get(key)
            return "-" if v is None else format(v, fmt)

        diff = "-" if r.get("relative_difference") is None else f"{100 * r['relative_difference']:+.2f}%"
        status = r["status"] + (f" ({r['error']})" if r.get("error") else "")
        lines.append(f"{r['robot']:<{w}} {r['model']:<9} {r['tf']:>6g} {r['boundary']:<8} "
                     f"{f('indirect_kg', '.3f'):>9} {f('direct_kg', '.3f'):>9} {diff:>7} {f('direct_N', 'd'):>4} "
                     f"{f('indirect_epsilon', '.1e'):>8} {f('indirect_nodes', 'd'):>6} {f('wall_s', '.0f'):>5}s  "
                     f"{status}")
    return "\n".join(lines)


def write_figures(records: Sequence[dict], out: Path) -> list[Path]:
    """Write the three figure kinds per geometry into ``out/figures`` (atomically).

    Args:
        records: The sweep's records.
        out: The sweep's output directory.

    Returns:
        The paths written.

    Raises:
        OSError: A figure cannot be written.
    """
    written = []
    labels = _robots(records)
    for ident, label in labels.items():
        rows = [r for r in records if r["robot_id"] == ident]
        name = entity_name(label)
        written.append(save_figure(fig_dlcc_vs_stiffness(rows, f"{label}: DLCC against drive stiffness"),
                                   out / "figures" / f"dlcc_vs_stiffness_{name}.png"))
        written.append(save_figure(fig_dlcc_vs_tf(rows, f"{label}: DLCC against move duration"),
                                   out / "figures" / f"dlcc_vs_tf_{name}.png"))
        written.append(save_figure(fig_geometry(rows, f"{label}: DLCC per model (bars: indirect; hatched: direct)"),
                                   out / "figures" / f"capacity_{name}.png"))
    if len(labels) > 1:
        written.append(save_figure(fig_robots(records, labels), out / "figures" / "capacity_robots.png"))
    return written


def fig_robots(records: Sequence[dict], labels: dict[str, str]):
    """The geometries side by side: bars per model (and duration, when several), one colour per
    robot and boundary (indirect plain, direct hatched).

    Args:
        records: The sweep's records.
        labels: ``{robot_id: label}`` (:func:`_robots`).
    """
    several = len({r["tf"] for r in records}) > 1
    records = sorted(records, key=lambda r: (r["stiffness"] is None, r["stiffness"] or 0.0, r["tf"]))
    rows = [{"model": r["model"] + (f", tf={r['tf']:g}" if several else ""),
             "boundary": f"{labels[r['robot_id']]}, {r['boundary']}",
             "indirect_kg": _value(r, "indirect_kg"), "direct_kg": _value(r, "direct_kg")} for r in records]
    return fig_capacity(rows, "DLCC per robot and model (bars: indirect; hatched: direct)")


def record_sweep(records: Sequence[dict], out: Path, path: Path, *, say: Callable[[str], None] = lambda m: None,
                 load=None) -> Path | None:
    """A rerun recording of every point's path at its DLCC; None if no point has a path.

    Args:
        records: The sweep's records.
        out: The sweep's output directory (the paths are ``out/<path_file>``).
        path: The ``.rrd`` to write.
        say: Where to say which points have no path.
        load: ``load(robot_file) -> Robot`` (default: :func:`cable_robot.codegen.loader.load_robot`).

    Returns:
        ``path``, or None if no point has a path to record.

    Raises:
        OSError: The recording cannot be written.
    """
    from ...solvers.result import load_result

    if load is None:
        from ...codegen.loader import load_robot

        def load(f):
            return load_robot(f, progress=say)

    with_path = [r for r in records if r.get("path_file") and (out / r["path_file"]).is_file()]
    if len(with_path) < len(records):
        say(f"sweep: {len(records) - len(with_path)} points have no path to record (failed or not converged)")
    if not with_path:
        return None
    labels = _robots(records)
    robots: dict = {}
    from ..robot_spec import RobotSpec

    with Recording(path, name=f"cable_robot sweep of {len(records)} points") as rec:
        for r in with_path:
            rid = r["robot_id"]
            if rid not in robots:
                try:
                    same = RobotSpec.read(r["robot_file"]).ident == rid
                except (OSError, ValueError):
                    same = False
                if not same:  # moved or edited since: its paths belong to another geometry
                    say(f"sweep: {r['robot_file']} is gone or no longer robot {rid}; its points are not recorded")
                    robots[rid] = None
                    continue
                robots[rid] = load(r["robot_file"])
                rec.log_robot(robots[rid], root=f"robots/{entity_name(labels[rid])}")
            if robots[rid] is None:
                continue
            res = load_result(out / r["path_file"])
            root = (f"sweep/{entity_name(labels[rid])}/{r['boundary']}/{entity_name(r['model'])}/"
                    f"tf{entity_name(format(r['tf'], 'g'))}")
            rec.log_trajectory(robots[rid], res, root, label=f"{r['model']}, tf = {r['tf']:g} s, {r['boundary']} "
                                                           f"DLCC {res.payload:.3f} kg ({res.method})")
    return path
