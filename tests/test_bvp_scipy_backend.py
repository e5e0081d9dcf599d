"""The solve_bvp back end of the TPBVP (solvers/bvp/scipy_backend.py) on small closed-form
problems, and its agreement with the native back end (solvers/bvp/native.py): one outcome
type, the same statuses and the same solution."""

from __future__ import annotations

import types

import numpy as np
import pytest

from cable_robot.solvers.bvp import native, scipy_backend
from cable_robot.solvers.bvp.budget import Meter, cpu_time
from cable_robot.solvers.bvp.outcome import BVPOutcome, BVPStatus

TF = np.pi / 2


def _evaluator(calls: list | None = None):
    """A mesh-evaluator stand-in for x'' = -x as y = [x; psi] = [x; x'] (``calls`` gets the node
    count of every evaluation); with x(0) = 0, x(TF) = 1: x = sin t, psi = cos t."""
    calls = [] if calls is None else calls

    def fun(t, y):
        calls.append(y.shape[1])
        return np.vstack([y[1], -y[0]])

    def fun_jac(t, y):
        calls.append(y.shape[1])
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1], J[1, 0] = 1.0, -1.0
        return J

    bound = types.SimpleNamespace(fun=fun, fun_jac=fun_jac)
    return types.SimpleNamespace(at=lambda p: bound)


def _exact(s: np.ndarray) -> np.ndarray:
    return np.vstack([np.sin(s), np.cos(s)])


def _run(backend=scipy_backend, *, tol=1e-6, max_nodes=1000, meter=None, calls=None):
    t = np.linspace(0.0, TF, 5)
    return backend.run(_evaluator(calls), np.zeros(0), t, np.zeros((2, t.size)), np.array([0.0]), np.array([1.0]),
                       tol=tol, bc_tol=1e-10, max_nodes=max_nodes, meter=Meter() if meter is None else meter)


def test_the_harmonic_oscillator_meets_the_closed_form():
    res = _run()
    assert isinstance(res, BVPOutcome) and res.status is BVPStatus.SUCCESS and res.success
    assert res.message == "The algorithm converged to the desired accuracy."
    assert type(res.niter) is int and res.niter >= 1
    assert res.rms_residuals.shape == (res.x.size - 1,) and np.max(res.rms_residuals) <= 1e-6
    np.testing.assert_allclose(res.y, _exact(res.x), atol=1e-6)
    s = np.linspace(0.0, TF, 37)
    np.testing.assert_allclose(res.interpolant(s), _exact(s), atol=1e-6)


def test_a_node_cap_too_small_is_max_nodes():
    res = _run(tol=1e-10, max_nodes=8)
    assert res.status is BVPStatus.MAX_NODES and not res.success and not res.status.abandoned
    assert res.message == "The maximum number of mesh nodes is exceeded."
    assert res.interpolant is not None and res.y.shape == (2, res.x.size)


def test_every_evaluation_is_charged_to_the_meter():
    calls, meter = [], Meter()
    _run(meter=meter, calls=calls)
    assert meter.evaluations == sum(calls) > 0


@pytest.mark.parametrize("cap, status, message", [
    ("work", BVPStatus.WORK_LIMIT, "work cap of 7 node evaluations reached inside solve_bvp (max_evaluations)"),
    ("time", BVPStatus.TIME_LIMIT,
     "time limit 0.5 s reached inside solve_bvp (the safety net time_limit; raise or remove it)"),
    ("memory", BVPStatus.OUT_OF_MEMORY,
     "solve_bvp's sparse LU ran out of memory while refining the mesh (max_nodes = 50); lower max_nodes"),
])
def test_an_abandoned_run_is_its_starting_mesh_with_a_status_and_message(cap, status, message, monkeypatch):
    if cap == "memory":
        def exhausted(*args, **kwargs):
            raise MemoryError("Not enough memory to perform factorization.")

        monkeypatch.setattr(scipy_backend, "solve_bvp", exhausted)
    meter = {"work": Meter(max_evaluations=7), "time": Meter(time_limit=0.5, started=cpu_time() - 10.0),
             "memory": Meter()}[cap]
    t, y = np.linspace(0.0, TF, 5), np.ones((2, 5))
    res = scipy_backend.run(_evaluator(), np.zeros(0), t, y, np.array([0.0]), np.array([1.0]), tol=1e-6,
                            bc_tol=1e-10, max_nodes=50, meter=meter)
    assert isinstance(res, BVPOutcome) and res.status is status and res.status.abandoned and not res.success
    assert res.message == message
    assert res.x is t and res.y is y and res.niter == 0 and res.rms_residuals.size == 0
    assert res.interpolant is None


# ---- both back ends on one problem ---------------------------------------------------------
@pytest.mark.parametrize("tol, max_nodes, status", [(1e-6, 1000, BVPStatus.SUCCESS),
                                                    (1e-10, 8, BVPStatus.MAX_NODES)])
def test_both_back_ends_agree(tol, max_nodes, status):
    got = {b.__name__: _run(b, tol=tol, max_nodes=max_nodes) for b in (native, scipy_backend)}
    assert {type(r) for r in got.values()} == {BVPOutcome}
    assert [r.status for r in got.values()] == [status, status]
    assert len({r.message for r in got.values()}) == 1  # the native solver speaks solve_bvp's words
    if status is BVPStatus.SUCCESS:
        s = np.linspace(0.0, TF, 37)
        a, b = (r.interpolant(s) for r in got.values())
        np.testing.assert_allclose(a, b, atol=2e-6)
        np.testing.assert_allclose(a, _exact(s), atol=1e-6)
