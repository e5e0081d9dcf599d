"""The relaxed, truncated log barrier of the tension slack (docs/model.md section 4.1)."""

import numpy as np
import pytest

from cable_robot.solvers.barrier import barrier_multiplier, relaxed_log_barrier


@pytest.mark.parametrize("delta, sigma", [(0.1, 10.0), (1.0, 5.0), (1e-3, 1.0)])
def test_the_barrier_is_c2_and_its_multiplier_is_its_slope(delta, sigma):
    s = np.concatenate([np.linspace(-3 * sigma, 2 * sigma, 2001), [delta, sigma]])
    h = 1e-6 * max(delta, 1e-2)
    b = lambda z: relaxed_log_barrier(z, delta, sigma)  # noqa: E731
    slope = (b(s + h) - b(s - h)) / (2 * h)
    np.testing.assert_allclose(-slope, barrier_multiplier(s, delta, sigma, 1.0), rtol=1e-5, atol=1e-6 / h * 1e-6)
    for knot in (delta, sigma):  # value, slope and curvature agree on both sides of each knot
        e = 1e-7 * knot
        assert abs(b(knot - e) - b(knot + e)) < 1e-5
        d_left = (b(knot - e) - b(knot - 3 * e)) / (2 * e)
        d_right = (b(knot + 3 * e) - b(knot + e)) / (2 * e)
        assert abs(d_left - d_right) < 1e-3 * (1 + abs(d_left))


def test_the_barrier_is_a_log_near_zero_and_nothing_above_its_cap():
    delta, sigma = 1e-4, 10.0
    s = np.array([1e-3, 1e-2, 1e-1])
    # the truncated barrier differs from -log(s / sigma) by a bounded polynomial in s / sigma
    w = s / sigma
    np.testing.assert_allclose(relaxed_log_barrier(s, delta, sigma), -np.log(w) + (w - 1) - 0.5 * (w - 1) ** 2)
    assert np.all(relaxed_log_barrier(np.array([sigma, 2 * sigma, 1e6]), delta, sigma) == 0)
    assert np.all(barrier_multiplier(np.array([sigma, 50.0]), delta, sigma, 1.0) == 0)
    # finite (and decreasing) on infeasible slacks, so Newton can come back from them
    v = relaxed_log_barrier(np.array([-100.0, -1.0, 0.0]), delta, sigma)
    assert np.all(np.isfinite(v)) and v[0] > v[1] > v[2]


def test_the_casadi_barrier_is_the_numpy_one():
    import casadi as ca

    z = ca.SX.sym("z")
    f = ca.Function("b", [z], [relaxed_log_barrier(z, 0.1, 10.0)])
    s = np.array([-5.0, 0.0, 0.05, 0.1, 3.0, 9.99, 10.0, 40.0])
    np.testing.assert_allclose(np.asarray(f(s.reshape(1, -1))).ravel(), relaxed_log_barrier(s, 0.1, 10.0))
