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


def _torque_barrier(c, lower, upper, lever, mu=0.1, delta=1.0, sigma=10.0):
    import casadi as ca

    from cable_robot.solvers.barrier import torque_barrier

    P = {"torque_barrier": ca.DM(lever), "barrier_relax": ca.DM(delta), "barrier_cap": ca.DM(sigma),
         "barrier": ca.DM(mu)}
    return float(torque_barrier(ca.DM(c), ca.DM(lower), ca.DM(upper), P))


def test_the_torque_barrier_acts_only_near_the_motor_line_and_inside_it():
    """Widths are the tension barrier's times the lever arm (0.05 m: delta_t = 0.05 N m,
    sigma_t = 0.5 N m), and the bounds are taken in by delta_t."""
    lower, upper = [0.0, 0.0], [3.0, 3.0]
    assert _torque_barrier([1.5, 1.0], lower, upper, 0.05) == 0.0  # more than sigma_t inside: nothing
    near = _torque_barrier([1.5, 0.1], lower, upper, 0.05)
    on_line = _torque_barrier([1.5, 0.0], lower, upper, 0.05)
    assert 0 < near < on_line  # it grows toward the line
    # the shifted log singularity: at lower + delta_t the slack of the relaxed barrier is delta_t
    expected = 0.1 * relaxed_log_barrier(np.array([0.05]), 0.05, 0.5)[0]
    assert _torque_barrier([1.5, 0.1], lower, upper, 0.05) == pytest.approx(expected)
    # symmetric at the upper bound; finite (relaxed) beyond the line
    assert _torque_barrier([1.5, 2.9], lower, upper, 0.05) == pytest.approx(near)
    assert np.isfinite(_torque_barrier([1.5, -1.0], lower, upper, 0.05))


def test_the_torque_barrier_off_is_finite_and_its_weight_carries_it():
    # lever 0 (off) stays finite beyond the line, so 0 times it is 0 in the generated code
    assert np.isfinite(_torque_barrier([-5.0, 9.0], [0.0, 0.0], [3.0, 3.0], 0.0))
    assert _torque_barrier([0.0, 0.0], [0.0, 0.0], [3.0, 3.0], 0.05, mu=0.0) == 0.0
