"""``cable-robot workspace`` (cable_robot/app/workspace/command.py): the goals it sends to the
sweep engine, the misuse it refuses, the outside goals it marks, and one real small map that a
rerun does not recompute."""

from __future__ import annotations

import concurrent.futures as cf
import json

import numpy as np
import pytest

from cable_robot.app.cli import main
from cable_robot.config import bundled_robot_path

from test_faults import one_line
from test_sweep_command import SCHEDULER, _in_tmp, stand_in  # noqa: F401 - the sweep's fixtures

PM = str(bundled_robot_path("point_mass_robot"))


def test_the_default_map_is_a_5x5x2_grid_of_rigid_rest_moves_from_the_task_start(robot, tmp_path, stand_in):
    seen = stand_in(status="outside")
    out = tmp_path / "ws"
    assert main(["workspace", *SCHEDULER, "--out", str(out), "--quiet", "--no-rerun", "--no-figures"]) == 0
    points = seen["points"]
    assert len(points) == 50
    assert {(p.kind, p.tf, p.boundary, p.start) for p in points} == {("rigid", 1.0, "rest", None)}
    goals = np.array([p.goal for p in points])
    assert sorted(set(goals[:, 2])) == [1.5, 1.8]  # the task's start and goal heights
    assert np.allclose(goals[:, 3:], 0.0)  # the goal's orientation
    assert len(set(goals[:, 0])) == 5 and len(set(goals[:, 1])) == 5
    assert (out / "table.txt").read_text().count("outside") == 50  # outside goals are settled: exit 0


def test_options_shape_the_grid(tmp_path, stand_in):
    seen = stand_in()
    assert main(["workspace", *SCHEDULER, "--grid", "3x2", "--x=-0.1:0.1", "--y", "0:0.05", "--z", "1.7",
                 "--orientation", "0,0.05,0", "--start", "0,0,1.6,0,0,0", "--model", "rigid,20", "--tf", "0.8",
                 "--out", str(tmp_path / "ws"), "--quiet", "--no-rerun", "--no-figures"]) == 0
    points = seen["points"]
    assert len(points) == 2 * 6
    goals = sorted({p.goal for p in points})
    assert goals[0] == (-0.1, 0.0, 1.7, 0.0, 0.05, 0.0) and goals[-1] == (0.1, 0.05, 1.7, 0.0, 0.05, 0.0)
    assert {p.start for p in points} == {(0.0, 0.0, 1.6, 0.0, 0.0, 0.0)} and {p.tf for p in points} == {0.8}
    assert {p.stiffness for p in points} == {None, 20.0}


def test_goals_from_a_file(tmp_path, stand_in):
    seen = stand_in()
    f = tmp_path / "goals.txt"
    f.write_text("0.1 0.1 1.8\n-0.1 0.0 1.7\n")
    assert main(["workspace", *SCHEDULER, "--robot", PM, "--poses", str(f), "--out", str(tmp_path / "ws"),
                 "--quiet", "--no-rerun", "--no-figures"]) == 0
    assert [p.goal for p in seen["points"]] == [(0.1, 0.1, 1.8), (-0.1, 0.0, 1.7)]


@pytest.mark.parametrize("args, words", [
    (["--grid", "5x0"], ("--grid", "'5x0'")),
    (["--x", "1:0"], ("--x takes a range", "'1:0'")),
    (["--orientation", "0,0"], ("--orientation takes 3 numbers", "psi, theta, phi")),
    (["--start", "0,0,1.5"], ("--start takes 6 numbers",)),
    (["--start", "0.9,0,1.5,0,0,0"], ("start pose", "outside the static workspace", "cable")),
    (["--poses", "missing.txt"], ("--poses missing.txt", "cannot read it")),
    (["--z=-1"], ("static workspace; give the ranges",)),
    (["--x", "-0.3:0.3"], ("--x: expected one argument", "goes after '=', e.g. --x=-0.3:0.3")),
])
def test_misuse_exits_2_with_one_line(args, words, capsys, stand_in):
    stand_in()
    assert main(["workspace", *SCHEDULER, *args, "--quiet", "--no-rerun"]) == 2
    line = one_line(capsys.readouterr().err)
    for w in words:
        assert w in line, (w, line)


def test_an_outside_goal_is_marked_without_a_search(point_mass_robot, monkeypatch):
    """The worker marks it (status outside, DLCC none, the reason) and builds no solver."""
    import cable_robot.app.sweep.worker as worker
    from cable_robot.app.robot_spec import RobotSpec
    from cable_robot.app.sweep.points import SweepPoint

    monkeypatch.setattr(worker, "_context", lambda *a: pytest.fail("a solver was built"))
    point = SweepPoint(RobotSpec.read(PM), None, 1.0, "rest", goal=(0.0, 0.0, -0.5))
    record, path = worker.run_point(point, worker.SweepSettings())
    assert path is None and record["status"] == "outside" and record["goal"] == [0.0, 0.0, -0.5]
    assert record["goal_static_capacity_kg"] == 0.0 and record.get("indirect_kg") is None
    assert record["error"].startswith("the goal is outside the static workspace: ")


def test_a_real_map_marks_the_outside_goal_and_a_rerun_recomputes_nothing(point_mass_robot, tmp_path, monkeypatch):
    """Two goals of the point-mass robot, rigid, in this process: the DLCC to the inside goal is
    found by both methods; the table is resumable."""
    import cable_robot.app.sweep.run as run
    from cable_robot.app.sweep.worker import SweepSettings
    from cable_robot.app.workspace import workspace

    goals = [(0.1, 0.1, 1.8), (0.0, 0.0, -0.5)]
    settings = SweepSettings(tol=0.1, intervals=20)
    with cf.ThreadPoolExecutor(1) as ex:
        table = workspace(PM, goals, out=tmp_path / "ws", executor=ex, settings=settings)
    rows = table.to_pylist()
    assert [r["status"] for r in rows][1] == "outside"
    inside = rows[0]
    assert inside["status"] in ("ok", "disagree") and inside["indirect_kg"] > 0 and inside["direct_kg"] > 0
    assert inside["goal_static_capacity_kg"] == pytest.approx(point_mass_robot.static_capacity([goals[0]]))
    assert table.column("goal_z").to_pylist() == [1.8, -0.5]
    # the inside goal is the task's: the map's DLCC is the task's DLCC
    monkeypatch.setattr(run, "run_point", lambda *a, **k: pytest.fail("a point was recomputed"))
    with cf.ThreadPoolExecutor(1) as ex:
        again = workspace(PM, goals, out=tmp_path / "ws", executor=ex, settings=settings)
    assert again.column("indirect_kg").to_pylist() == table.column("indirect_kg").to_pylist()
    summary = json.loads((tmp_path / "ws" / "sweep.json").read_text())
    assert summary["settings"]["intervals"] == 20


def test_json_is_one_strict_object_with_the_goals(tmp_path, capsys, stand_in):
    from test_faults import strict_loads

    stand_in(statuses=["outside", "ok", "disagree", "ok"])
    rc = main(["workspace", *SCHEDULER, "--grid", "2x2", "--x=-0.1:0.1", "--y=-0.1:0.1", "--z", "1.8", "--json",
               "--quiet", "--no-rerun", "--no-figures", "--out", str(tmp_path / "ws")])
    d = strict_loads(capsys.readouterr().out)
    assert rc == 1  # a disagreeing goal inside the static workspace needs attention; an outside one does not
    assert d["points"] == 4 and [r["status"] for r in d["rows"]].count("outside") == 1
    assert all(len(r["goal"]) == 6 for r in d["rows"])
