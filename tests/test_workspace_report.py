"""What a capacity map shows (cable_robot/app/workspace/report.py): the table, the heat maps per
slice (lattice and scattered goals) and the recording, read back."""

from __future__ import annotations

import numpy as np
import pytest

from cable_robot.app.recording import read_recording
from cable_robot.app.workspace import report


@pytest.fixture(autouse=True)
def _coarse_static_lattice(monkeypatch):
    monkeypatch.setattr(report, "STATIC_POINTS", 11)  # 121 poses a panel, not 1681: the same code, faster


def _records(levels=(1.5, 1.8), xs=(-0.2, 0.0, 0.2), ys=(-0.2, 0.0, 0.2), models=("rigid",)):
    """A synthetic map: the corner goals outside, one disagreeing and one unconverged goal."""
    rows = []
    for model in models:
        for z in levels:
            for y in ys:
                for x in xs:
                    corner = abs(x) > 0.1 and abs(y) > 0.1
                    status = "outside" if corner else "ok"
                    if (x, y) == (0.0, 0.2):
                        status = "disagree"
                    if (x, y) == (0.2, 0.0):
                        status = "unconverged"
                    v = None if corner else 20.0 - 20 * (x * x + y * y) + (z - 1.5)
                    rows.append({"key": f"{model}{x}{y}{z}", "robot": "default_robot", "model": model, "tf": 1.0,
                                 "boundary": "rest", "goal": [x, y, z, 0.0, 0.0, 0.0], "status": status,
                                 "error": "the goal is outside the static workspace: cable 1" if corner else None,
                                 "indirect_kg": v, "direct_kg": None if v is None else v * 1.02,
                                 "relative_difference": None if v is None else 0.02,
                                 "goal_static_capacity_kg": 0.0 if corner else 25.0, "wall_s": 3.0})
    return rows


def test_the_value_shown_is_the_indirect_one_zero_outside():
    rows = _records()
    assert report.dlcc_value(rows[0]) == 0.0 and rows[0]["status"] == "outside"
    assert report.dlcc_value(rows[4]) == pytest.approx(20.0)
    assert report.dlcc_value({"status": "unconverged", "indirect_kg": None, "direct_kg": 7.0}) == 7.0
    assert report.dlcc_value({"status": "failed"}) is None


def test_the_table_has_a_line_per_goal_and_model_sorted_by_height():
    text = report.table_text(_records(models=("rigid", "K=20")), ("x", "y", "z", "psi", "theta", "phi"), (0, 1, 2))
    lines = text.splitlines()
    assert lines[0].split()[:6] == ["x", "[m]", "y", "[m]", "z", "[m]"]
    assert len(lines) == 2 + 2 * 18
    body = lines[2:]
    assert all("rigid" in ln for ln in body[:18]) and all("K=20" in ln for ln in body[18:])
    assert [float(ln.split()[2]) for ln in body[:18]] == sorted(float(ln.split()[2]) for ln in body[:18])
    assert "outside (the goal is outside the static workspace" in text and "+2.00%" in text


def test_a_slice_figure_has_a_panel_per_model_and_the_static_map(robot):
    rows = [r for r in _records(models=("rigid", "K=20")) if r["goal"][2] == 1.8]
    fig = report.fig_slice(rows, robot, (0, 1, 2), ("x", "y", "z"), 1.8, robot.task.x0, "map", vmax=30.0)
    panels = [a for a in fig.axes if a.get_title()]
    titles = [a.get_title() for a in panels]
    assert titles == ["DLCC, rigid (rest, tf = 1 s)", "DLCC, K=20 (rest, tf = 1 s)", "static capacity (held at rest)"]
    texts = [t.get_text() for t in panels[0].texts]
    assert texts.count("out") == 4 and "20.3" in texts and "19.5*" in texts and "19.5?" in texts
    assert any("*: the direct DLCC differs by more than 1%" in t.get_text() for t in fig.texts)
    # the start is at z = 1.5, not on this slice: a hollow star, labelled with its height
    (star,) = [ln for ln in panels[0].get_lines() if ln.get_marker() == "*"]
    assert star.get_label() == "start X0 (at z = 1.5 m)" and star.get_markerfacecolor() == "none"


def test_the_static_lattice_is_zero_outside_and_the_capacity_inside(robot):
    gx, gy, cap = report.static_lattice(robot, np.array([-0.6, 0.6]), np.array([-0.6, 0.6]), robot.task.xf,
                                        (0, 1, 2), 1.8)
    assert cap.shape == (report.STATIC_POINTS, report.STATIC_POINTS)
    assert cap[0, 0] == 0.0 and cap[-1, -1] == 0.0  # the corners are outside
    centre = report.STATIC_POINTS // 2
    assert cap[centre, centre] == pytest.approx(robot.static_capacity([(0.0, 0.0, 1.8, 0.0, 0.0, 0.0)]))


def test_one_figure_per_slice_and_a_scatter_figure_for_poses_off_a_lattice(robot, tmp_path):
    rows = _records()
    written = report.write_figures(rows, tmp_path, robot, (0, 1, 2), ("x", "y", "z"), robot.task.x0)
    assert [p.name for p in written] == ["workspace_default_robot_z1.5.png", "workspace_default_robot_z1.8.png"]
    assert all(p.stat().st_size > 20_000 for p in written)
    scattered = rows[:5]  # not a full lattice
    written = report.write_figures(scattered, tmp_path, robot, (0, 1, 2), ("x", "y", "z"), robot.task.x0)
    assert [p.name for p in written] == ["workspace_default_robot_z1.5_poses.png"]


def test_the_recording_has_the_goals_coloured_by_dlcc_and_the_outside_ones_grey(robot, tmp_path):
    rows = [r for r in _records() if r["goal"][2] == 1.8]
    path = report.record_workspace(rows, tmp_path / "w.rrd", robot, (0, 1, 2), robot.task.x0, table="t")
    ent = read_recording(path)
    for e in ("/robot/base_anchors", "/workspace/start", "/workspace/rigid/goals", "/workspace/rigid/outside",
              "/workspace/table"):
        assert e in ent, e
    goals = ent["/workspace/rigid/goals"][0]
    pos = np.array(goals.column("Points3D:positions").to_pylist()[0])
    assert pos.shape == (5, 3) and np.allclose(pos[:, 2], 1.8)
    colours = goals.column("Points3D:colors").to_pylist()[0]
    labels = goals.column("Points3D:labels").to_pylist()[0]
    assert len(set(colours)) > 1  # coloured by value
    assert "20.30 kg" in labels and "19.50 kg*" in labels
    outside = ent["/workspace/rigid/outside"][0]
    assert len(outside.column("Points3D:positions").to_pylist()[0]) == 4
    assert report.record_workspace([], tmp_path / "none.rrd", robot, (0, 1, 2), robot.task.x0) is None
