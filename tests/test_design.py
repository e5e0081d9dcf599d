"""The design optimisers (cable_robot.solvers.design): the gradient NLP against a grid of
fixed-geometry DLCCs and against CMA-ES, a bound that binds, and an infeasible space."""

from __future__ import annotations

import numpy as np
import pytest

from cable_robot.design import design_space
from cable_robot.errors import ParameterError
from cable_robot.solvers.design import DesignOptions, DesignStatus, evaluate_design, optimise_cmaes, optimise_gradient

#: A coarse grid: the tests compare optimisers on the same discretisation, not the DLCC itself.
COARSE = DesignOptions(intervals=12)


def space(robot, **data):
    return design_space({"robot": "x", **data}, robot, source="test.toml")


@pytest.fixture(scope="module")
def radius_space(robot):
    return space(robot, base={"radius": [0.8, 1.2]})


def test_the_gradient_optimum_is_the_best_of_a_grid_and_its_bound_binds(robot, radius_space):
    """On the paper's move a smaller base circle carries more (the cables pull more steeply
    upwards): the DLCC falls along a grid of radii, and the NLP stops on the lower bound."""
    grid = [evaluate_design(robot, radius_space, [r], COARSE) for r in (0.8, 0.95, 1.1)]
    kg = [c.objective_kg for c in grid]
    assert all(c.feasible and c.converged for c in grid)
    assert kg[0] > kg[1] > kg[2]
    res = optimise_gradient(robot, radius_space, COARSE)
    assert res.success and res.status is DesignStatus.SUCCESS, res.message
    assert res.p[0] == pytest.approx(0.8, abs=1e-6)
    assert res.best.objective_kg == pytest.approx(kg[0], rel=1e-3)
    assert res.best.objective_kg > res.start.objective_kg
    assert res.nlp_kg == pytest.approx(res.best.objective_kg, rel=1e-3)
    iterates = [h for h in res.history if h.get("stage") == "nlp iterate"]
    assert len(iterates) >= 2  # IPOPT's payload per iteration, for the convergence figure


def test_cmaes_climbs_from_the_robots_own_design(robot, radius_space):
    res = optimise_cmaes(robot, radius_space, COARSE, max_evaluations=9, popsize=4, sigma0=0.3)
    assert res.best.feasible and res.best.objective_kg > res.start.objective_kg
    assert res.best.p[0] < radius_space.initial[0]  # towards the binding lower bound
    assert len(res.history) == res.evaluations == 9
    assert res.status is DesignStatus.NOT_CONVERGED and "cap of 9" in res.message


@pytest.mark.slow
def test_cmaes_and_the_gradient_nlp_agree(robot):
    sp = space(robot, base={"radius": [0.8, 1.2], "rotation_deg": [-20, 20]})
    g = optimise_gradient(robot, sp, COARSE)
    c = optimise_cmaes(robot, sp, COARSE, max_evaluations=36, popsize=6, sigma0=0.3)
    assert g.success and c.best.feasible
    assert c.best.objective_kg >= c.start.objective_kg
    assert c.best.objective_kg == pytest.approx(g.best.objective_kg, rel=0.01)
    assert len(c.history) == c.evaluations
    again = optimise_cmaes(robot, sp, COARSE, max_evaluations=12, popsize=6, sigma0=0.3)
    assert [h["base.radius"] for h in again.history] == [h["base.radius"] for h in c.history[:13]]  # one seed


def test_an_infeasible_space_is_named(robot):
    sp = space(robot, base={"radius": [0.8, 1.2]}, constraints={"min_spacing": 5.0})
    res = optimise_cmaes(robot, sp, COARSE, max_evaluations=8, popsize=4)
    assert not res.success and res.status is DesignStatus.INFEASIBLE
    import re

    shorts = [float(v) for v in re.findall(r"5 m apart \(short by ([0-9.]+)\)", res.message)]
    assert "no design" in res.message and shorts and all(0 < v < 5 for v in shorts)  # metres, not m^2
    assert res.best.objective_kg > res.start.objective_kg  # the nearest candidate, not the start
    assert "and 12 more" in res.message  # 15 pairs, three named
    cand = evaluate_design(robot, sp, [1.0], COARSE)
    assert not cand.feasible and cand.objective_kg < 0


def test_the_task_poses_outside_every_design_make_it_infeasible(robot):
    """Base anchors below the platform at every height of the space: no design holds the task poses."""
    sp = space(robot, kind="anchors", anchors={f"base_anchor_{i}": {"z": [2.5, 3.0]} for i in range(6)})
    cand = evaluate_design(robot, sp, np.full(6, 2.7), COARSE)
    assert not cand.feasible and cand.objective_kg < 0
    assert "infeasible" in cand.message and "tension" in cand.message
    res = optimise_cmaes(robot, sp, COARSE, max_evaluations=8, popsize=4)
    assert res.status is DesignStatus.INFEASIBLE and "no design of test.toml was feasible" in res.message


def test_before_is_the_robots_own_design_when_the_space_fixes_a_parameter(robot):
    """A fixed radius of 1.0 m makes the search's start another design than the robot's own (1.044 m):
    both are evaluated, and ``own`` is the robot's."""
    sp = space(robot, base={"radius": 1.0, "rotation_deg": [-10, 10]})
    res = optimise_cmaes(robot, sp, COARSE, max_evaluations=5, popsize=4)
    own = evaluate_design(robot, sp, None, COARSE)
    assert res.own is not res.start and res.own.objective_kg == pytest.approx(own.objective_kg, rel=1e-9)
    assert res.start.objective_kg != pytest.approx(own.objective_kg, rel=1e-4)


def test_an_end_tension_margin_binds_in_both_optimisers(robot, radius_space):
    """end_tension keeps the end poses' static tensions that far above T_min at the task's payload:
    the gradient NLP's optimum keeps it, and a candidate that breaks it is infeasible."""
    import dataclasses

    sp = dataclasses.replace(radius_space, end_tension=17.0)  # 15.3 N at R = 0.8 m, 17.3 N at 0.9 m
    res = optimise_gradient(robot, sp, COARSE)
    assert res.best.feasible, res.message
    cand = robot.with_geometry(*sp.anchors(res.p))
    least = min(float(np.min(cand.static_tensions(X, 13.0))) for X in (robot.task.x0, robot.task.xf))
    assert least == pytest.approx(17.0, abs=0.01)  # it binds: the optimum moved off the radius bound
    assert 0.85 < res.p[0] < 0.9
    free = evaluate_design(robot, radius_space, [0.8], COARSE)
    assert free.objective_kg > res.best.objective_kg
    short = evaluate_design(robot, dataclasses.replace(radius_space, end_tension=1000.0), [1.0], COARSE)
    assert not short.feasible and "end_tension = 1000 N" in short.message


def test_the_gradient_nlp_takes_one_move(robot):
    sp = space(robot, base={"radius": [0.8, 1.2]}, moves=[{"tf": 1.0}, {"tf": 1.2}])
    with pytest.raises(ParameterError, match="one move"):
        optimise_gradient(robot, sp, COARSE)
