"""The one DLCC result of both methods (solvers/dlcc_result.py)."""

import json
import math

import pytest

from cable_robot.atomic import dumps
from cable_robot.solvers.direct import solve_direct
from cable_robot.solvers.dlcc_result import DLCCStatus, direct_dlcc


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
