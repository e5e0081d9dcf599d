"""The rule that judges a finished TPBVP solve (solvers/tpbvp_outcome.py), check by check."""

import dataclasses

import numpy as np
import pytest

from cable_robot.solvers.bvp.budget import Meter
from cable_robot.solvers.bvp.outcome import BVPOutcome, BVPStatus
from cable_robot.solvers.result import SolveStatus
from cable_robot.solvers.tpbvp_options import TPBVPOptions
from cable_robot.solvers.tpbvp_outcome import Checks, classify

GOOD = Checks(completed=True, accuracy=1e-9, bound_violation=0.0, slack_mesh=0.5, slack_replay=0.4,
              min_tension_mesh=0.5)


def _run(status=BVPStatus.SUCCESS, message="converged"):
    return BVPOutcome(x=np.zeros(2), y=np.zeros((2, 2)), status=status, message=message, niter=1,
                      rms_residuals=np.zeros(1))


def test_a_certified_solve_is_a_success():
    assert classify(_run(), GOOD, TPBVPOptions(), Meter()) == (SolveStatus.SUCCESS, "converged")


def test_a_failed_run_keeps_its_own_status_whatever_the_checks():
    bad = dataclasses.replace(GOOD, accuracy=1.0, slack_mesh=-5.0)
    assert classify(_run(BVPStatus.MAX_NODES, "too many"), bad, TPBVPOptions(), Meter()) == \
        (SolveStatus.MAX_NODES, "too many")


@pytest.mark.parametrize("change, status, words", [
    ({"completed": False}, SolveStatus.WORK_LIMIT, "work cap"),
    ({"accuracy": 1e-3}, SolveStatus.ACCURACY_NOT_MET, "Eq. 18 accuracy"),
    ({"bound_violation": 0.1}, SolveStatus.BOUNDS_VIOLATED, "leave their bounds"),
    ({"slack_mesh": -0.2}, SolveStatus.TENSION_VIOLATED, "on the mesh"),
    ({"slack_replay": -0.2}, SolveStatus.TENSION_VIOLATED, "on the replayed path"),
    ({"hold_gap": 0.1}, SolveStatus.BOUNDS_VIOLATED, "cannot hold the load"),
])
def test_each_check_fails_a_converged_run_with_its_own_status(change, status, words):
    got, message = classify(_run(), dataclasses.replace(GOOD, **change), TPBVPOptions(), Meter())
    assert got is status and words in message


def test_the_checks_come_in_order_and_tension_only_when_required():
    worst = dataclasses.replace(GOOD, accuracy=1.0, bound_violation=1.0, slack_mesh=-1.0, hold_gap=1.0)
    assert classify(_run(), worst, TPBVPOptions(), Meter())[0] is SolveStatus.ACCURACY_NOT_MET
    slack = dataclasses.replace(GOOD, slack_mesh=-1.0, slack_replay=float("nan"))
    assert classify(_run(), slack, TPBVPOptions(tension=False), Meter())[0] is SolveStatus.SUCCESS
    assert classify(_run(), slack, TPBVPOptions(), Meter())[0] is SolveStatus.TENSION_VIOLATED
