"""Initial guesses and warm-start meshes (solvers/guesses.py)."""

import numpy as np

from cable_robot.solvers.bvp.scipy_backend import endpoint_conditions
from cable_robot.solvers.guesses import coarse, quintic_guess, thin


def test_quintic_is_rest_to_rest():
    x0, xf = np.r_[0.0, 1.0, -1.0, np.zeros(3)], np.r_[2.0, 1.0, 1.0, np.zeros(3)]
    t = np.linspace(0.0, 1.5, 301)
    g = quintic_guess(x0, xf, 3, t)
    np.testing.assert_allclose(g[:3, 0], x0[:3])
    np.testing.assert_allclose(g[:3, -1], xf[:3])
    np.testing.assert_allclose(g[3:, [0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(g[3:], np.gradient(g[:3], t, axis=1), atol=2e-3)  # rates are derivatives
    # midpoints of a grid (the direct method) need the duration given
    tm = t[:-1] + 0.0025
    np.testing.assert_allclose(quintic_guess(x0, xf, 3, tm, 1.5), quintic_guess(x0, xf, 3, np.r_[tm, 1.5])[:, :-1])


def test_coarse_and_thin_keep_the_ends():
    t = np.r_[np.linspace(0, 0.5, 400), np.linspace(0.51, 1.0, 50)]
    y = np.vstack([np.sin(t), t**2])
    tc, yc = coarse(t, y, 51)
    assert tc.size == 51 and tc[0] == 0 and tc[-1] == 1.0 and np.allclose(yc[1], tc**2, atol=1e-3)
    assert coarse(tc, yc, 100)[0] is tc  # already coarse
    tt, yt = thin(t, y, max_nodes=300)
    assert tt.size <= 150 and tt[0] == 0 and tt[-1] == 1.0
    assert np.sum(tt < 0.5) > np.sum(tt > 0.5)  # keeps the dense part dense
    np.testing.assert_array_equal(yt[0], np.sin(tt))


def test_endpoint_conditions_and_their_jacobians():
    x0, xf = np.arange(3.0), np.arange(3.0) + 10
    bc, jac = endpoint_conditions(x0, xf)
    ya, yb = np.r_[x0, 5, 6, 7], np.r_[xf + 1, 0, 0, 0]
    np.testing.assert_array_equal(bc(ya, yb), np.r_[0, 0, 0, 1, 1, 1])
    Ia, Ib = jac(ya, yb)
    for k in range(6):  # the residual is linear: its Jacobians are exact differences
        e = np.eye(6)[k]
        np.testing.assert_array_equal(bc(ya + e, yb) - bc(ya, yb), Ia[:, k])
        np.testing.assert_array_equal(bc(ya, yb + e) - bc(ya, yb), Ib[:, k])
