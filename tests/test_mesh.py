"""Mesh control (solvers/bvp/mesh.py): the h^3 rule, the observed order after a split, removal."""

import numpy as np

from cable_robot.solvers.bvp import collocation as col
from cable_robot.solvers.bvp import mesh
from cable_robot.solvers.bvp.mesh import Splits, observed_order, refine

TOL = 1e-4


def _refine(rms, splits=None, converged=True, remove_ratio=0.0):
    rms = np.asarray(rms, float)
    t = np.linspace(0.0, 1.0, rms.size + 1)
    y = np.vstack([t, np.ones_like(t)])  # y = t, f = 1: the cubic is exact
    return refine(t, y, np.ones_like(y), np.asarray(rms, float), tol=TOL, remove_ratio=remove_ratio,
                  converged=converged, splits=splits)


def test_a_smooth_interval_is_split_by_the_h3_rule_and_remembered():
    """rms = 10 tol: (2 * 10)^(1/3) -> 3 parts; the 3 new intervals remember their parent."""
    t, y, added, removed, splits = _refine([0.5 * TOL, 10 * TOL])
    assert (added, removed) == (2, 0) and t.size == 5
    np.testing.assert_allclose(t, [0, 0.5, 0.5 + 1 / 6, 0.5 + 2 / 6, 1.0])
    np.testing.assert_allclose(y[0], t, atol=1e-14)  # values from the cubic
    assert list(splits.parts) == [0, 3, 3, 3]
    np.testing.assert_allclose(splits.parent_rms[1:], 10 * TOL)


def test_a_split_that_shrank_the_residual_like_h_gives_order_one_and_more_parts():
    """Split in 5 parts, the residual went from 50 tol to 10 tol: order 1, so 20 parts now
    (the h^3 rule alone would ask for 3)."""
    splits = Splits(np.array([5, 0]), np.array([50 * TOL, np.nan]))
    rms = np.array([10 * TOL, 0.5 * TOL])
    np.testing.assert_allclose(observed_order(rms, splits), [1.0, 3.0])
    _, _, added, _, _ = _refine(rms, splits)
    assert added == 19
    _, _, added_h3, _, _ = _refine(rms)
    assert added_h3 == 2


def test_a_split_that_followed_h3_keeps_the_h3_rule_and_its_cap():
    splits = Splits(np.array([2]), np.array([40 * TOL]))  # 40 -> 5 tol: a factor 8 = 2^3
    rms = np.array([5 * TOL])
    assert observed_order(rms, splits)[0] == 3.0
    assert _refine(rms, splits)[2] == 2  # ceil(10^(1/3)) = 3 parts
    assert _refine(np.array([1e6 * TOL]))[2] == mesh.MAX_SMOOTH_PARTS - 1


def test_unconverged_or_far_residuals_are_not_remembered_and_get_one_node():
    t, _, added, _, splits = _refine([10 * TOL, 10 * TOL], converged=False)
    assert added == 2 and not splits.parts.any()
    _, _, _, _, splits = _refine([0.1 * TOL, 10 * mesh.ASYMPTOTIC * TOL])
    assert not splits.parts.any()  # so far from tol the residual follows no power of h yet


def test_pairs_of_tiny_intervals_lose_their_shared_node():
    t, _, added, removed, _ = _refine([1e-4 * TOL] * 4 + [0.5 * TOL], remove_ratio=0.02)
    assert (added, removed) == (0, 2) and t.size == 4
    np.testing.assert_allclose(t, [0.0, 0.4, 0.8, 1.0])


def test_a_kink_in_the_right_hand_side_takes_fewer_mesh_passes_than_by_the_h3_rule(monkeypatch):
    """y'' = 50 |t - c| (the slope of f jumps at c, as at a switch of the exact clip), y(0) =
    y(1) = 0: the closed form is a piecewise cubic. The remembered splits find the order-1
    interval at c and split it harder than the h^3 rule does."""
    c = 1 / 3 + 0.01

    def fun(t, y):
        return np.vstack([y[1], 50.0 * np.abs(t - c)])

    def jac(t, y):
        J = np.zeros((2, 2, t.size))
        J[0, 1] = 1.0
        return J

    def exact(t):
        a = 50.0 / 6.0 * np.abs(t - c) ** 3
        a0, a1 = 50.0 / 6.0 * c**3, 50.0 / 6.0 * (1 - c) ** 3
        return a - a0 - (a1 - a0) * t

    def bc(y):
        return np.array([y[0]]), np.array([[1.0, 0.0]])

    def solve():
        t = np.linspace(0.0, 1.0, 11)
        return col.solve_collocation(fun, jac, bc, bc, t, np.zeros((2, 11)),
                                     col.CollocationOptions(tol=TOL, remove_ratio=0.0))

    observed = solve()
    monkeypatch.setattr(mesh, "observed_order", lambda rms, splits: np.full(rms.size, 3.0))
    h3_only = solve()
    assert observed.success and h3_only.success
    assert observed.passes < h3_only.passes
    np.testing.assert_allclose(observed.y[0], exact(observed.x), atol=1e-5)
