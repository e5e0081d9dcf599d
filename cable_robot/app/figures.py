"""Figures like the paper's (Figs. 3-9), written as PNG with matplotlib (Agg, no screen).

Every figure has a title, axis labels with units and a legend. Each ``fig_*`` function
takes results, draws one figure and returns the ``matplotlib.figure.Figure``;
:func:`save_figure` writes it atomically. matplotlib is imported lazily, so the solvers
do not depend on it.

Conventions: cables (and motors) are numbered 1..n in titles as in the paper; time in
[s], torques in [N m], tensions in [N], positions in [m].
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..atomic import atomic_path

#: Line colours per model label, fixed so that every figure uses the same ones.
MODEL_COLOURS = {"rigid": "#1f77b4", "K=20": "#d62728", "K=5": "#2ca02c"}


def pyplot():
    """matplotlib's ``pyplot`` on the non-interactive Agg backend (unless one was chosen already)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _colour(label: str, k: int) -> str:
    return MODEL_COLOURS.get(label, f"C{k % 10}")


def _grid(n: int):
    plt = pyplot()
    cols = 3 if n > 4 else 2
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.9 * rows), sharex=True, squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()[:n]


def _finish_grid(fig, axes, title: str, ylabel: str = "torque [N m]"):
    """Label a grid of per-motor axes: units, grid, time on the bottom row, legend, title."""
    cols = fig.axes[0].get_gridspec().ncols if fig.axes else 1
    for ax in axes:
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    for ax in axes[-cols:]:
        ax.set_xlabel("time [s]")
        ax.xaxis.set_tick_params(labelbottom=True)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig_torques_by_model(results: Mapping[str, object], title: str):
    """Motor torques of several models for one payload (paper Fig. 3).

    Args:
        results: ``{label: TrajectoryResult}``, e.g. rigid, K=20, K=5 at 13 kg.
        title: Figure title.
    """
    n = next(iter(results.values())).tau.shape[0]
    fig, axes = _grid(n)
    for i, ax in enumerate(axes):
        for k, (label, res) in enumerate(results.items()):  # the first (rigid) wide, underneath
            ax.plot(res.t, res.tau[i], color=_colour(label, k), lw=2.6 if k == 0 else 1.1, label=label,
                    zorder=2 if k == 0 else 3, alpha=0.6 if k == 0 else 1.0)
        first = next(iter(results.values()))
        ax.plot(first.t, first.upper[i], color="0.4", ls="--", lw=0.8, label="U+ (" + next(iter(results)) + ")")
        ax.set_title(f"motor {i + 1}")
    return _finish_grid(fig, axes, title)


def fig_paths_xyz(paths: Mapping[str, object], title: str, *, x0=None, xf=None, position=None):
    """Platform paths in XYZ (paper Fig. 4).

    Args:
        paths: ``{label: result}``; any object with ``t`` and ``x``.
        title: Figure title.
        x0, xf: Start and goal positions [m] to mark (3 entries).
        position: ``position(x) -> (3, N)``: the platform origin in B [m] of a result's
            states ``x``; default ``x[:3]`` (the chain's first joints are x, y, z).
    """
    position = position or (lambda x: x[:3])
    plt = pyplot()
    fig = plt.figure(figsize=(11, 4.6))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    for k, (label, res) in enumerate(paths.items()):
        c = _colour(label.split(" ")[0], k)
        ls = "-" if k < 10 else "--"
        P = np.asarray(position(res.x))
        ax3.plot(P[0], P[1], P[2], color=c, ls=ls, lw=1.4, label=label)
        # the path's deviation from the straight line X0 -> Xf, against time
        a, b = P[:, 0], P[:, -1]
        d = b - a
        s = np.clip(((P.T - a) @ d) / (d @ d), 0.0, 1.0)
        dev = np.linalg.norm(P.T - (a + s[:, None] * d), axis=1)
        ax2.plot(res.t, 1e3 * dev, color=c, ls=ls, lw=1.4, label=label)
    for X, mk, name in ((x0, "o", "X0"), (xf, "*", "Xf")):
        if X is not None:
            ax3.scatter([X[0]], [X[1]], [X[2]], marker=mk, s=50, color="k", label=name)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("platform path")
    ax3.legend(fontsize=7, loc="upper left")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("distance from the straight line X0-Xf [mm]")
    ax2.set_title("deviation from the straight line")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig_torques_with_bounds(res, title: str):
    """Motor torques with their speed-dependent bounds U+ and max(U-, 0) (paper Figs. 5, 6)."""
    n = res.tau.shape[0]
    fig, axes = _grid(n)
    for i, ax in enumerate(axes):
        ax.fill_between(res.t, res.lower[i], res.upper[i], color="0.85", label="admissible")
        ax.plot(res.t, res.upper[i], color="0.3", ls="--", lw=0.8, label="U+")
        ax.plot(res.t, res.tau[i], color="C0", lw=1.3, label="tau")
        sat = res.tau[i] >= res.upper[i] - 1e-3 * np.max(np.abs(res.upper[i]))
        if np.any(sat):
            ax.plot(res.t[sat], res.tau[i][sat], ".", color="C3", ms=3, label="saturated")
        ax.set_title(f"motor {i + 1}" + (" (saturates)" if np.any(sat) else ""))
    return _finish_grid(fig, axes, title)


def fig_tensions(res, title: str):
    """Cable tensions along a path, with T = 0 marked (paper Figs. 7, 8)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.4))
    colours = cable_colours(res.tension.shape[0])
    for i in range(res.tension.shape[0]):
        ax.plot(res.t, res.tension[i], lw=1.3, color=colours[i], label=f"cable {i + 1}")
    ax.axhline(0.0, color="k", lw=0.8)
    tmin = float(np.min(res.tension))
    if tmin < 0:
        ax.axhspan(min(tmin, 0) * 1.1, 0.0, color="C3", alpha=0.12, label="slack (T < 0)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tension [N]")
    ax.set_title(f"min tension {tmin:.2f} N")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=legend_columns(res.tension.shape[0] + 1))
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def cable_colours(n: int) -> list:
    """One distinct colour per cable: matplotlib's ``tab10`` up to 10 cables, ``tab20`` up
    to 20, then evenly spaced hues (``hsv``)."""
    plt = pyplot()
    if n <= 10:
        return [plt.get_cmap("tab10")(i) for i in range(n)]
    if n <= 20:
        return [plt.get_cmap("tab20")(i) for i in range(n)]
    return [plt.get_cmap("hsv")(i / n) for i in range(n)]


def legend_columns(entries: int) -> int:
    """Columns of a legend of ``entries`` lines: at most four rows per column up to four columns."""
    return int(min(4, max(1, np.ceil(entries / 4))))


def fig_verification(t, tau_oc, tau_id, title: str):
    """Optimal-control torques against inverse-dynamics torques (paper Fig. 9)."""
    n = tau_oc.shape[0]
    fig, axes = _grid(n)
    for i, ax in enumerate(axes):
        ax.plot(t, tau_oc[i], color="C0", lw=1.6, label="optimal control")
        ax.plot(t, tau_id[i], color="C1", ls="--", lw=1.2, label="inverse dynamics (pin.rnea)")
        d = np.max(np.abs(tau_oc[i, 1:-1] - tau_id[i, 1:-1]))
        ax.set_title(f"motor {i + 1}: max diff {d:.1e} N m")
    return _finish_grid(fig, axes, title)


def fig_capacity(rows: Sequence[dict], title: str, paper: Mapping[str, float] | None = None):
    """DLCC per model and boundary: indirect, direct, static capacity and the paper's values.

    Args:
        rows: Dicts with ``model`` (label), ``boundary``, ``indirect_kg``, ``direct_kg``.
        title: Figure title.
        paper: ``{label: kg}`` of the paper (rest).
    """
    plt = pyplot()
    labels = list(dict.fromkeys(r["model"] for r in rows))
    bounds = list(dict.fromkeys(r["boundary"] for r in rows))
    fig, ax = plt.subplots(figsize=(8, 4.4))
    width = 0.8 / (2 * len(bounds) + (1 if paper else 0))
    xs = np.arange(len(labels))
    k = 0
    for i, b in enumerate(bounds):  # one colour per group: rest C0, hold C1 in a study
        for key, hatch in (("indirect_kg", ""), ("direct_kg", "//")):
            vals = [next((r[key] for r in rows if r["model"] == m and r["boundary"] == b), np.nan) for m in labels]
            ax.bar(xs + k * width, vals, width, hatch=hatch, color=f"C{i % 10}",
                   edgecolor="k", label=f"{b}, {key.split('_')[0]}")
            k += 1
    if paper:
        ax.bar(xs + k * width, [paper.get(m, np.nan) for m in labels], width, color="0.7", edgecolor="k",
               label="paper (rest)")
    ax.set_xticks(xs + width * (k - (0 if paper else 1)) / 2, labels)
    ax.set_ylabel("DLCC [kg]")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically and close it.

    Returns:
        The path written.
    """
    plt = pyplot()
    try:
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            fig.savefig(f, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    return Path(path)
