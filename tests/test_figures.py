"""Figure functions on synthetic data: each draws, labels its axes with units and saves a PNG."""

from types import SimpleNamespace

import numpy as np
import pytest

from cable_robot.app import figures as F


def _fake(n=6, N=50, scale=1.0):
    t = np.linspace(0.0, 1.0, N)
    tau = scale * (1.5 + np.sin(2 * np.pi * t[None, :] + np.arange(n)[:, None]))
    x = np.zeros((12, N))
    x[0], x[1], x[2] = -0.1 + 0.2 * t, -0.1 + 0.2 * t + 0.01 * np.sin(np.pi * t), 1.5 + 0.3 * t
    return SimpleNamespace(t=t, tau=tau, upper=np.full((n, N), 2.84), lower=np.zeros((n, N)),
                           tension=40 * tau - 5, x=x, payload=13.0)


@pytest.mark.parametrize("make", [
    lambda: F.fig_torques_by_model({"rigid": _fake(), "K=20": _fake(scale=1.1)}, "torques"),
    lambda: F.fig_paths_xyz({"rigid": _fake()}, "paths", x0=[-0.1, -0.1, 1.5], xf=[0.1, 0.1, 1.8]),
    lambda: F.fig_torques_with_bounds(_fake(scale=1.3), "bounds"),
    lambda: F.fig_tensions(_fake(), "tensions"),
    lambda: F.fig_verification(_fake().t, _fake().tau, _fake().tau * 1.01, "verification"),
    lambda: F.fig_capacity([{"model": "rigid", "boundary": "rest", "indirect_kg": 23.8, "direct_kg": 23.9}],
                           "capacity", {"rigid": 22.9}),
])
def test_figure_is_labelled_and_saved(make, tmp_path):
    fig = make()
    labelled = [ax for ax in fig.axes if ax.get_visible() and ax.get_ylabel()]
    assert labelled and all("[" in ax.get_ylabel() for ax in labelled)  # units in brackets
    assert fig.texts or any(ax.get_title() for ax in fig.axes)
    path = F.save_figure(fig, tmp_path / "f.png")
    assert path.stat().st_size > 5000 and path.read_bytes()[:4] == b"\x89PNG"
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]


def test_negative_tension_is_marked(tmp_path):
    res = _fake()
    res.tension[0, 10] = -8.0
    fig = F.fig_tensions(res, "slack")
    assert "min tension -8.00 N" in fig.axes[0].get_title()
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "slack (T < 0)" in labels
