"""``cable-robot frontier`` (cable_robot/app/frontier.py): the payload-duration frontier as a
`rest` sweep of the models over a range of durations, its figure, and one real small run."""

from __future__ import annotations

import numpy as np
import pytest

from cable_robot.app.cli import main
from cable_robot.app.frontier import fig_frontier
from cable_robot.config import bundled_robot_path

from test_sweep_command import SCHEDULER, _in_tmp, no_robot, stand_in  # noqa: F401 - the sweep's fixtures

PM = str(bundled_robot_path("point_mass_robot"))


def test_the_frontier_is_a_rest_sweep_of_the_models_over_the_range(tmp_path, no_robot, stand_in):
    seen = stand_in()
    out = tmp_path / "fr"
    assert main(["frontier", *SCHEDULER, "--model", "rigid,20", "--tf", "0.8:1.2:0.2", "--out", str(out), "--quiet",
                 "--no-rerun"]) == 0
    got = sorted((p.kind, p.stiffness, p.tf, p.boundary) for p in seen["points"])
    assert got == sorted((k, K, tf, "rest") for k, K in (("rigid", None), ("flexible", 20.0)) for tf in (0.8, 1.0, 1.2))
    assert (out / "figures" / "frontier_default_robot.png").stat().st_size > 10_000


def _records():
    rows = []
    for model, K, drop in (("rigid", None, 0.0), ("K=20", 20.0, 0.3)):
        for tf in (0.5, 1.0, 1.5):
            rows.append({"robot": "default_robot", "robot_id": "a", "model": model, "stiffness": K, "tf": tf,
                         "boundary": "rest", "indirect_kg": 10 + 10 * tf - drop, "direct_kg": 10 + 10 * tf - drop / 2,
                         "static_capacity_kg": 18.63})
    return rows


def test_the_figure_has_the_envelope_the_static_capacity_and_the_papers_point():
    fig = fig_frontier(_records(), "t", paper={"rigid": 22.9, "K=20": 19.0})
    left, right = fig.axes
    labels = [t.get_text() for t in left.get_legend().get_texts()]
    assert "rigid (the envelope), indirect" in labels and "static capacity 18.63 kg" in labels
    assert "paper at 1 s (rigid, K=20)" in labels
    # the right panel is the same points with the axes swapped: minimum time against payload
    (rigid_left,) = [ln for ln in left.get_lines() if ln.get_label() == "rigid (the envelope), indirect"]
    (rigid_right,) = [ln for ln in right.get_lines() if ln.get_label() == "rigid (the envelope)"]
    np.testing.assert_array_equal(rigid_left.get_xdata(), rigid_right.get_ydata())
    np.testing.assert_array_equal(rigid_left.get_ydata(), rigid_right.get_xdata())


@pytest.mark.slow  # a real local cluster (12 s of one worker from an empty cache); the stand-in tests cover the rest
def test_a_small_frontier_is_monotone_and_a_rerun_recomputes_nothing(point_mass_robot, tmp_path, capsys):
    """Rigid, on a local cluster of one worker: a longer move carries at least as much (here, on
    the frontier's rising branch, below its peak near 1.5 s)."""
    import json

    out = tmp_path / "fr"
    argv = ["frontier", "--robot", PM, "--model", "rigid", "--tf", "0.8,1", "--workers", "1", "--out", str(out),
            "--tol", "0.05", "--json", "--no-rerun", "--quiet"]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    assert (first["points"], first["computed"], first["failed"]) == (2, 2, 0)
    by_tf = {r["tf"]: r for r in first["rows"]}
    assert by_tf[1.0]["indirect_kg"] >= by_tf[0.8]["indirect_kg"] > 0
    assert by_tf[1.0]["direct_kg"] >= by_tf[0.8]["direct_kg"]
    assert (out / "figures" / "frontier_point_mass_robot.png").is_file()
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert (again["computed"], again["skipped"]) == (0, 2)
    assert [r["indirect_kg"] for r in again["rows"]] == [r["indirect_kg"] for r in first["rows"]]


def test_the_python_api_returns_the_grids_rows_sorted(monkeypatch, stand_in):
    """A table of this grid's points only (the store may hold others), rigid last, by tf."""
    import cable_robot.app.sweep.run as run
    from cable_robot.app.frontier import frontier
    from cable_robot.app.sweep.store import to_table

    seen = stand_in()
    real = run.run_sweep

    def with_a_stranger(points, executor=None, **kw):
        res = real(points, executor, **kw)
        other = dict(res.table.to_pylist()[0], key="another grid's point")
        return res.__class__(**{**res.__dict__, "table": to_table(res.table.to_pylist()[::-1] + [other])})

    monkeypatch.setattr(run, "run_sweep", with_a_stranger)
    table = frontier(PM, models=[None, 20.0], durations=[1.0, 0.8], executor="tcp://127.0.0.1:9")
    rows = table.to_pylist()
    assert [(r["model"], r["tf"]) for r in rows] == [("K=20", 0.8), ("K=20", 1.0), ("rigid", 0.8), ("rigid", 1.0)]
    assert {p.boundary for p in seen["points"]} == {"rest"} and seen["executor"] == "tcp://127.0.0.1:9"


def test_the_minimum_time_branch_drops_the_falling_side():
    from cable_robot.app.frontier import minimum_time_branch

    tf = np.array([1.0, 0.5, 1.5, 2.0, 0.75])
    dlcc = np.array([23.9, np.nan, 26.3, 25.8, 12.2])
    np.testing.assert_array_equal(minimum_time_branch(tf, dlcc), [True, False, True, False, True])
