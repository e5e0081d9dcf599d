"""What a sweep shows (cable_robot.app.sweep.report), from records made up here."""

from __future__ import annotations

from cable_robot.app.sweep import report


def _records():
    out = []
    for rid, name, base in (("a1", "default_robot", 23.9), ("b2", "eight_cable_robot", 28.2)):
        for model, K in (("K=20", 20.0), ("rigid", None)):
            out.append({"robot": name, "robot_id": rid, "robot_file": f"{name}.toml", "model": model,
                        "stiffness": K, "tf": 1.0, "boundary": "rest", "status": "ok",
                        "indirect_kg": base - (0.3 if K else 0.0), "direct_kg": base - (0.2 if K else 0.0)})
    return out


def test_two_geometries_get_a_side_by_side_capacity_figure(tmp_path):
    written = report.write_figures(_records(), tmp_path)
    names = sorted(p.name for p in written)
    assert "capacity_robots.png" in names and "capacity_default_robot.png" in names
    assert (tmp_path / "figures" / "capacity_robots.png").stat().st_size > 10_000


def test_the_side_by_side_figure_has_each_robots_bars():
    fig = report.fig_robots(_records(), {"a1": "default_robot", "b2": "eight_cable_robot"})
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["default_robot, rest, indirect", "default_robot, rest, direct",
                      "eight_cable_robot, rest, indirect", "eight_cable_robot, rest, direct"]
    heights = sorted(round(p.get_height(), 3) for p in ax.patches)
    assert heights == [23.6, 23.7, 23.9, 23.9, 27.9, 28.0, 28.2, 28.2]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["K=20", "rigid"]


def test_the_stiffness_figure_draws_both_rigid_limits():
    """Each method's flexible values tend to its own rigid value: both are drawn, the direct one dotted."""
    one = [r | ({"direct_kg": 24.0} if r["stiffness"] is None else {}) for r in _records() if r["robot_id"] == "a1"]
    ax = report.fig_dlcc_vs_stiffness(one, "t").axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert lines["tf = 1 s, rest: rigid (indirect)"].get_ydata()[0] == 23.9
    assert lines["tf = 1 s, rest: rigid (direct)"].get_ydata()[0] == 24.0
    assert lines["tf = 1 s, rest: rigid (direct)"].get_linestyle() == ":"


def test_one_geometry_has_no_side_by_side_figure(tmp_path):
    one = [r for r in _records() if r["robot_id"] == "a1"]
    assert "capacity_robots.png" not in [p.name for p in report.write_figures(one, tmp_path)]


def test_the_table_shows_whole_robot_names():
    lines = report.table_text(_records()).splitlines()
    assert any(line.startswith("eight_cable_robot ") for line in lines)
    assert len({line.index(" K=20") for line in lines if " K=20" in line}) == 1  # one column for the model
