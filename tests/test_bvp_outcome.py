"""One BVP outcome type and one status enum for both back ends (solvers/bvp/outcome.py)."""

import types

import numpy as np
import pytest

from cable_robot.solvers.bvp import native as bvp_native, scipy_backend as bvp_scipy
from cable_robot.solvers.bvp.budget import Meter
from cable_robot.solvers.bvp.outcome import BVPOutcome, BVPStatus
from cable_robot.solvers.result import SolveStatus


def _evaluator():
    """A mesh-evaluator stand-in for x' = -psi, psi' = 0 (minimum effort of a single integrator):
    with x(0) = 0, x(1) = 1 the solution is x = t, psi = -1."""
    def fun(t, y):
        return np.vstack([-y[1], np.zeros_like(y[1])])

    def fun_jac(t, y):
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1] = -1.0
        return J

    bound = types.SimpleNamespace(fun=fun, fun_jac=fun_jac)
    return types.SimpleNamespace(at=lambda p: bound)


@pytest.mark.parametrize("backend", [bvp_native, bvp_scipy], ids=["native", "scipy"])
def test_both_back_ends_return_one_outcome_type(backend):
    t = np.linspace(0.0, 1.0, 5)
    res = backend.run(_evaluator(), np.zeros(0), t, np.zeros((2, t.size)), np.array([0.0]), np.array([1.0]),
                      tol=1e-8, bc_tol=1e-10, max_nodes=100, meter=Meter())
    assert isinstance(res, BVPOutcome) and res.status is BVPStatus.SUCCESS and res.success
    s = np.linspace(0.0, 1.0, 7)
    assert np.allclose(res.interpolant(s), np.vstack([s, -np.ones_like(s)]), atol=1e-10)


@pytest.mark.parametrize("backend", [bvp_native, bvp_scipy], ids=["native", "scipy"])
def test_a_work_cap_is_an_abandoned_run_in_both(backend):
    t = np.linspace(0.0, 1.0, 5)
    res = backend.run(_evaluator(), np.zeros(0), t, np.zeros((2, t.size)), np.array([0.0]), np.array([1.0]),
                      tol=1e-8, bc_tol=1e-10, max_nodes=100, meter=Meter(max_evaluations=1))
    assert isinstance(res, BVPOutcome) and res.status is BVPStatus.WORK_LIMIT and not res.success
    assert res.status.abandoned and "work cap" in res.message


def test_every_bvp_status_is_a_solve_status_of_the_same_name():
    assert [s.solve_status for s in BVPStatus] == [SolveStatus[s.name] for s in BVPStatus]
    assert {s for s in BVPStatus if s.abandoned} == {BVPStatus.TIME_LIMIT, BVPStatus.OUT_OF_MEMORY,
                                                     BVPStatus.WORK_LIMIT}
    assert BVPStatus(3) is BVPStatus.TOLERANCE_NOT_MET and BVPStatus.SUCCESS == 0
