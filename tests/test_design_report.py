"""What ``cable-robot design`` reports (cable_robot.app.design.report): success needs a
converged optimiser, agreeing optima and an ``ok`` certificate; the table shows both designs."""

from __future__ import annotations

import numpy as np
import pytest

from cable_robot.app.design.report import summary, table
from cable_robot.design import design_space
from cable_robot.solvers.design import Candidate, DesignOptions, DesignResult, DesignStatus


def result(name, status, kg, p, start_kg=23.855):
    best = Candidate(tuple(p), kg, (kg,), True, True, "ok", 1.0)
    start = Candidate((1.044,), start_kg, (start_kg,), True, True, "ok", 1.0)
    return DesignResult(success=status is DesignStatus.SUCCESS, status=status, message=f"{name} {status.name}",
                        optimiser=name, p=np.asarray(p), best=best, start=start, history=(), evaluations=3,
                        wall_s=2.0)


@pytest.fixture(scope="module")
def sp(robot):
    return design_space({"robot": "x", "base": {"radius": [0.8, 1.2]}}, robot, source="t.toml")


def cert(ind, direct):
    return {"summary": {"indirect_kg": ind, "indirect_upper_kg": ind + 0.1, "indirect_status": "BRACKETED",
                        "indirect_success": True, "direct_success": True, "direct_kg": direct,
                        "direct_status": "OPTIMUM", "static_capacity_kg": 17.0, "indirect_min_tension_N": 8.0,
                        "relative_difference": (direct - ind) / ind}, "path": None}


@pytest.mark.parametrize("cmaes_kg, ok", [(24.75, True), (26.0, False)])
def test_a_cmaes_at_its_cap_that_agrees_with_the_nlp_is_a_success(robot, sp, cmaes_kg, ok):
    results = {"gradient": result("gradient", DesignStatus.SUCCESS, 24.741, [0.8]),
               "cmaes": result("cmaes", DesignStatus.NOT_CONVERGED, cmaes_kg, [0.8001])}
    chosen = max(results, key=lambda k: results[k].best.objective_kg)
    s = summary(robot, sp, DesignOptions(), results, chosen, {"before": cert(23.855, 23.855),
                                                              "after": cert(cmaes_kg - 0.1, cmaes_kg)}, 0.01)
    assert s["optimisers_agree"] is ok and s["success"] is ok
    assert s["chosen"] == "cmaes" and s["after"]["certificate"] == "ok"
    if not ok:
        assert "more than 1 % apart" in s["message"]
    text = table(s)
    assert "base.radius" in text and "indirect DLCC [kg]" in text and text.splitlines()[-1].startswith(
        "ok: " if ok else "NOT ok: ")


def test_a_certificate_that_fails_is_not_a_success(robot, sp):
    results = {"gradient": result("gradient", DesignStatus.SUCCESS, 24.741, [0.8])}
    s = summary(robot, sp, DesignOptions(), results, "gradient", {"before": cert(23.855, 23.855),
                                                                  "after": cert(23.0, 24.741)}, 0.01)
    assert not s["success"] and s["after"]["certificate"] == "disagree"
    assert "certificate failed" in s["message"]


def test_nothing_feasible_is_not_a_success(robot, sp):
    r = result("cmaes", DesignStatus.INFEASIBLE, -1.0, [1.0])
    s = summary(robot, sp, DesignOptions(), {"cmaes": r}, None, {}, 0.01)
    assert not s["success"] and s["after"] is None and s["message"] == "cmaes INFEASIBLE"
    assert "NOT ok" in table(s)
