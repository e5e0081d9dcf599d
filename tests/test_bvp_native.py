"""The native back end of the TPBVP (solvers/bvp/native.py) on small closed-form problems.

It adapts :func:`~cable_robot.solvers.bvp.collocation.solve_collocation` (tested in
tests/test_collocation.py) to the evaluator interface and the one outcome type
(:class:`~cable_robot.solvers.bvp.outcome.BVPOutcome`): statuses, messages, metering.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from cable_robot.solvers.bvp import native
from cable_robot.solvers.bvp.budget import Meter, cpu_time
from cable_robot.solvers.bvp.outcome import BVPOutcome, BVPStatus

TF = np.pi / 2


def _evaluator(problem: str, calls: list | None = None):
    """A mesh-evaluator stand-in for y = [x; psi] with x(0) = 0, x(TF) = 1 (``calls`` gets the
    node count of every evaluation). ``"harmonic"``: x'' = -x, x = sin t, psi = cos t;
    ``"cubic"``: x'' = 6 t / TF^3, x = (t / TF)^3, psi = 3 t^2 / TF^3 (t enters f)."""
    calls = [] if calls is None else calls

    def fun(t, y):
        calls.append(y.shape[1])
        rhs = -y[0] if problem == "harmonic" else 6.0 * t / TF**3
        return np.vstack([y[1], rhs])

    def fun_jac(t, y):
        calls.append(y.shape[1])
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1] = 1.0
        J[1, 0] = -1.0 if problem == "harmonic" else 0.0
        return J

    bound = types.SimpleNamespace(fun=fun, fun_jac=fun_jac)
    return types.SimpleNamespace(at=lambda p: bound)


def _exact(problem: str, s: np.ndarray) -> np.ndarray:
    if problem == "harmonic":
        return np.vstack([np.sin(s), np.cos(s)])
    return np.vstack([(s / TF) ** 3, 3.0 * s**2 / TF**3])


def _run(problem="harmonic", *, tol=1e-6, max_nodes=1000, meter=None, calls=None, **kw):
    t = np.linspace(0.0, TF, 5)
    return native.run(_evaluator(problem, calls), np.zeros(0), t, np.zeros((2, t.size)), np.array([0.0]),
                      np.array([1.0]), tol=tol, bc_tol=1e-10, max_nodes=max_nodes,
                      meter=Meter() if meter is None else meter, **kw)


@pytest.mark.parametrize("problem, atol", [("harmonic", 1e-6), ("cubic", 1e-10)])
def test_a_closed_form_problem_is_solved_to_its_tolerance(problem, atol):
    res = _run(problem)
    assert isinstance(res, BVPOutcome) and res.status is BVPStatus.SUCCESS and res.success
    assert res.message == "The algorithm converged to the desired accuracy."
    assert res.niter >= 1 and res.rms_residuals.shape == (res.x.size - 1,) and np.max(res.rms_residuals) <= 1e-6
    np.testing.assert_allclose(res.y, _exact(problem, res.x), atol=atol)
    s = np.linspace(0.0, TF, 37)  # between the nodes too: the C1 interpolant
    np.testing.assert_allclose(res.interpolant(s), _exact(problem, s), atol=atol)


def test_end_conditions_fix_the_states_with_a_constant_jacobian():
    cond = native.end_conditions(np.array([1.0, 2.0]), 4)
    r, E = cond(np.array([1.5, 2.0, 7.0, 8.0]))
    np.testing.assert_array_equal(r, [0.5, 0.0])
    np.testing.assert_array_equal(E, [[1, 0, 0, 0], [0, 1, 0, 0]])
    assert cond(np.zeros(4))[1] is E


def test_a_node_cap_too_small_is_max_nodes_with_the_last_pass():
    res = _run(tol=1e-10, max_nodes=8)
    assert res.status is BVPStatus.MAX_NODES and not res.success and not res.status.abandoned
    assert res.message == "The maximum number of mesh nodes is exceeded."
    assert res.x.size <= 8 and res.y.shape == (2, res.x.size) and np.max(res.rms_residuals) > 1e-10
    np.testing.assert_allclose(res.y, _exact("harmonic", res.x), atol=1e-3)  # an iterate, not the guess


def test_every_evaluation_is_charged_to_the_meter():
    calls, meter = [], Meter()
    _run(meter=meter, calls=calls)
    assert meter.evaluations == sum(calls) > 0


@pytest.mark.parametrize("meter, status, message", [
    (Meter(max_evaluations=7), BVPStatus.WORK_LIMIT,
     "work cap of 7 node evaluations reached inside the collocation solver (max_evaluations)"),
    (Meter(time_limit=0.5, started=cpu_time() - 10.0), BVPStatus.TIME_LIMIT,
     "time limit 0.5 s reached inside the collocation solver (the safety net time_limit; raise or remove it)"),
])
def test_a_cap_ends_the_run_with_its_status_and_a_message_naming_it(meter, status, message):
    res = _run(meter=meter)
    assert res.status is status and res.status.abandoned and not res.success
    assert res.message == message
    assert res.x.size == 5 and res.y.shape == (2, 5)  # stopped in the first pass: the starting mesh


def test_factors_that_do_not_fit_in_memory_are_an_out_of_memory_outcome(monkeypatch):
    def exhausted(*args, **kwargs):
        raise MemoryError("no room")

    monkeypatch.setattr(native, "solve_collocation", exhausted)
    t, y = np.linspace(0.0, TF, 4), np.ones((2, 4))
    res = native.run(_evaluator("harmonic"), np.zeros(0), t, y, np.array([0.0]), np.array([1.0]), tol=1e-6,
                     bc_tol=1e-10, max_nodes=123, meter=Meter())
    assert res.status is BVPStatus.OUT_OF_MEMORY and res.status.abandoned
    assert "do not fit in memory at up to 123 nodes; lower max_nodes" in res.message
    assert res.x is t and res.y is y and res.niter == 0
    np.testing.assert_array_equal(res.rms_residuals, np.full(3, np.inf))


def test_progress_gets_one_line_per_mesh_pass():
    said = []
    _run(tol=1e-8, progress=said.append)
    assert len(said) >= 2  # 5 nodes cannot meet 1e-8: refined at least once
    assert [line.split(":")[0] for line in said] == [f"  mesh pass {k}" for k in range(1, len(said) + 1)]
    assert "converged" in said[-1] and "not converged" not in said[-1]
