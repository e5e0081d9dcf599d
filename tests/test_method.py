"""One interface for both methods (solvers/method.py): same protocol, same result type."""

import numpy as np
import pytest

from cable_robot.errors import ParameterError
from cable_robot.solvers.method import DirectSolver, TrajectoryMethod
from cable_robot.solvers.result import TrajectoryResult
from cable_robot.solvers.tpbvp import TPBVPSolver


def test_both_methods_implement_the_protocol_and_return_one_result_type(robot):
    methods = [TPBVPSolver(robot, "rigid"), DirectSolver(robot, "rigid", N=30)]
    results = []
    for m in methods:
        assert isinstance(m, TrajectoryMethod)
        r = m.solve(13.0)
        assert isinstance(r, TrajectoryResult) and r.success, r.message
        results.append(r)
    ind, dire = results
    assert (ind.method, dire.method) == ("indirect", "direct")
    assert set(ind.summary()) == set(dire.summary())  # the same fields, for the report and the CLI
    assert abs(ind.cost - dire.cost) < 1e-3 * ind.cost
    # the same torque interpolant answers the same question for both
    s = np.linspace(0.0, robot.task.tf, 57)
    assert np.max(np.abs(ind.torque().at(s) - dire.torque().at(s))) < 0.05


def test_direct_solver_max_payload_and_bad_arguments(robot):
    d = DirectSolver(robot, "rigid", N=20).max_payload()
    assert d.success and d.stats["problem"] == "max_payload" and 20.0 < d.payload < 30.0
    for kwargs in ({"kind": "stiff"}, {"kind": "rigid", "N": 0}, {"kind": "rigid", "N": 2.5}):
        with pytest.raises(ParameterError):
            DirectSolver(robot, **kwargs)
