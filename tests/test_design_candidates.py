"""CMA-ES candidates on the sweep engine (cable_robot.app.design.candidates): a feasible
candidate becomes a robot file and a sweep point, an infeasible one is scored without one, and
asking again recomputes nothing."""

from __future__ import annotations

import concurrent.futures as cf

import pyarrow.parquet as pq
import pytest

from cable_robot.app.design.candidates import SweepEvaluator
from cable_robot.app.sweep.worker import SweepSettings
from cable_robot.config import default_robot_path
from cable_robot.design import design_space
from cable_robot.solvers.design import DesignOptions, evaluate_design

OPTIONS = DesignOptions(intervals=12)
SETTINGS = SweepSettings(tol=0.5, intervals=12)


def test_a_generation_on_the_sweep_engine_is_stored_and_resumed(robot, tmp_path):
    import cable_robot

    sp = design_space({"robot": "x", "base": {"radius": [0.8, 1.2]}, "constraints": {"min_spacing": 0.55}},
                      robot, source="t.toml")
    said = []
    with cf.ThreadPoolExecutor(1) as ex:
        ev = SweepEvaluator(robot, sp, OPTIONS, default_robot_path(), tmp_path, ex, SETTINGS, said.append)
        narrow, wide = ev([[0.85], [1.1]])  # the pairs' anchors 0.6 m apart scale to 0.49 m at R = 0.85
        assert not narrow.feasible and "0.55 m apart" in narrow.message and narrow.objective_kg < 0
        assert wide.feasible and wide.converged, wide.message
        assert wide.objective_kg == pytest.approx(evaluate_design(robot, sp, [1.1], OPTIONS).objective_kg, rel=1e-3)
        files = sorted(p.name for p in (tmp_path / "candidates").glob("*.toml"))
        assert files == [f"{ev.name([1.1])}.toml"]
        loaded = cable_robot.load_robot(tmp_path / "candidates" / files[0])
        assert loaded.name == ev.name([1.1])
        assert pq.read_table(tmp_path / "candidates" / "points.parquet").num_rows == 1
        said.clear()
        (again,) = ev([[1.1]])
        assert again.objective_kg == wide.objective_kg
        assert any("already done" in m for m in said)
    assert ev.records[0]["indirect_kg"] is not None  # every candidate certified on the way
