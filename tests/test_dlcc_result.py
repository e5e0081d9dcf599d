"""The one DLCC result of both methods (solvers/dlcc_result.py)."""

import json
import math

import pytest

from cable_robot.atomic import dumps
from cable_robot.solvers.direct import solve_direct
from cable_robot.solvers.dlcc_result import DLCCStatus, direct_dlcc, tension_inactive


@pytest.fixture(scope="module")
def optimum(robot):
    return solve_direct(robot, "rigid", problem="max_payload", payload=13.0, N=8)


def test_a_direct_optimum_is_a_dlcc_result_without_tries(optimum):
    res = direct_dlcc(optimum)
    assert optimum.success and res.success and res.status is DLCCStatus.OPTIMUM
    assert res.method == "direct" and res.dlcc == optimum.payload and math.isnan(res.upper)
    assert res.tries == () and res.best is optimum and res.tension_definition == "torque-only"
    s = json.loads(dumps(res.summary()))  # strict JSON: the missing upper end is null, not NaN
    assert s["search_status"] == "OPTIMUM" and s["upper_kg"] is None and s["intervals"] == 8
    assert s["ipopt_status"] == optimum.stats["ipopt_status"] and s["nlp_status"] == "SUCCESS"


def test_a_failed_nlp_is_no_dlcc(robot):
    failed = solve_direct(robot, "rigid", problem="max_payload", payload=13.0, N=8, ipopt_options={"max_iter": 2})
    res = direct_dlcc(failed)
    assert not failed.success and not res.success and res.status is DLCCStatus.NLP_FAILED
    assert math.isnan(res.dlcc) and res.best is None  # IPOPT's last iterate is not a capacity
    assert res.details["nlp_status"] == failed.status.name and "IPOPT" in res.message


def test_a_torque_only_optimum_is_the_bounded_one_only_with_every_cable_strictly_inside(optimum, robot):
    import dataclasses

    res = direct_dlcc(optimum)

    def with_slack(value):
        stats = dict(res.best.stats, tension=dict(res.best.stats["tension"], min_slack_N=value))
        return dataclasses.replace(res, best=dataclasses.replace(res.best, stats=stats))

    inside = tension_inactive(with_slack(1.0))
    assert inside.require_tension and inside.details["tension_inactive"] and inside.dlcc == res.dlcc
    assert inside.tension_definition != res.tension_definition
    assert tension_inactive(with_slack(0.0)) is None  # on a bound: the bounded NLP must be solved
    assert tension_inactive(with_slack(None)) is None
    failed = solve_direct(robot, "rigid", problem="max_payload", payload=13.0, N=8, ipopt_options={"max_iter": 2})
    assert tension_inactive(direct_dlcc(failed)) is None
