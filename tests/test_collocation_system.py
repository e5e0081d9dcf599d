"""The collocation equations of one mesh (solvers/bvp/collocation_system.py): the Newton matrix
against finite differences of the residuals, and the reuse of Jacobians on a refined mesh."""

import numpy as np
import pytest

from cable_robot.solvers.bvp.collocation import CollocationOptions, solve_collocation
from cable_robot.solvers.bvp.collocation_system import CollocationSystem


def _pendulum():
    """y = [q, v, pq, pv] of a nonlinear optimality system (a pendulum with u = -pv)."""
    def fun(t, y):
        q, v, pq, pv = y
        return np.vstack([v, -np.sin(q) - pv, pv * np.cos(q), -pq])

    def jac(t, y):
        q, v, pq, pv = y
        J = np.zeros((4, 4, y.shape[1]))
        J[0, 1] = 1.0
        J[1, 0], J[1, 3] = -np.cos(q), -1.0
        J[2, 0], J[2, 3] = -pv * np.sin(q), np.cos(q)
        J[3, 2] = -1.0
        return J

    return fun, jac


def _ends(values):
    values = np.asarray(values, dtype=float)
    E = np.eye(4)[:values.size]
    return lambda y: (y[:values.size] - values, E)


class _Counting:
    """A Jacobian that records the points it is evaluated at."""

    def __init__(self, jac):
        self.jac, self.points = jac, []

    def __call__(self, t, y):
        self.points.append(np.array(t))
        return self.jac(t, y)


def _system(t, jac=None):
    fun, j = _pendulum()
    return CollocationSystem(fun, jac or j, _ends([0.0, 0.0]), _ends([1.0, 0.0]), t)


def _values(t):
    return np.vstack([np.sin(2 * t), 2 * np.cos(2 * t), 0.3 + t, 0.5 - t**2])


def _dense_newton_matrix(sys_, y):
    """The Jacobian of [ra; R; rb] by central differences of the residuals."""
    def stacked(v):
        ra, R, rb, *_ = sys_.residuals(v.reshape(y.shape, order="F"))
        return np.r_[ra, R.ravel(), rb]

    flat = y.ravel(order="F")
    cols = []
    for k in range(flat.size):
        e = np.zeros_like(flat)
        e[k] = 1e-6
        cols.append((stacked(flat + e) - stacked(flat - e)) / 2e-6)
    return np.column_stack(cols)


def test_the_newton_matrix_is_the_derivative_of_the_residuals():
    t = np.linspace(0.0, 1.0, 7)
    sys_ = _system(t)
    y = _values(t)
    res = sys_.residuals(y)
    lu, jacobians = sys_.factor(y, res[4])
    assert jacobians.evaluated == t.size + (t.size - 1)
    # what the factors solve with is the finite-difference Jacobian of the residuals
    fd = _dense_newton_matrix(sys_, y)
    rhs = np.random.default_rng(1).standard_normal(fd.shape[0])
    na = 2
    dy = lu.solve(rhs[:na], rhs[na:-2].reshape(t.size - 1, 4), rhs[-2:])
    assert np.allclose(fd @ dy.ravel(), rhs, atol=1e-6)


def test_a_refined_mesh_reuses_shared_jacobians_and_interpolates_the_new_ones():
    t = np.linspace(0.0, 1.0, 9)
    y = _values(t)
    sys_ = _system(t)
    _, prior = sys_.factor(y, sys_.residuals(y)[4])
    # split intervals 2 and 5 in two: 2 new nodes, 4 new intervals (their midpoints are new)
    t_new = np.sort(np.r_[t, 0.5 * (t[2] + t[3]), 0.5 * (t[5] + t[6])])
    counting = _Counting(_pendulum()[1])
    fine = _system(t_new, counting)
    y_new = _values(t_new)
    lu, jac = fine.factor(y_new, fine.residuals(y_new)[4], prior)
    assert jac.evaluated == 0 and counting.points == []
    # the shared nodes and intervals keep the prior's Jacobians exactly
    old = np.searchsorted(t_new, t)
    assert np.array_equal(jac.J[old], prior.J)
    kept = [0, 1, 4, 5, 8, 9]  # intervals of the new mesh that were intervals of the old one
    assert np.array_equal(jac.Jm[kept], prior.Jm[[0, 1, 3, 4, 6, 7]])
    # a new node at the midpoint of old interval 2 takes that interval's midpoint Jacobian
    assert np.allclose(jac.J[3], prior.Jm[2], rtol=1e-14, atol=1e-14)
    # a new midpoint at a quarter of old interval 2: the quadratic through J_2, Jm_2, J_3
    q = 0.375 * prior.J[2] + 0.75 * prior.Jm[2] - 0.125 * prior.J[3]
    assert np.allclose(jac.Jm[2], q, rtol=1e-14, atol=1e-14)
    # the nonzero pattern is carried, not scanned again, and is that of the new Jacobians
    from cable_robot.solvers.bvp.collocation_system import sparsity_pattern

    assert jac.pattern is prior.pattern
    assert all(np.array_equal(u, v) for u, v in zip(jac.pattern, sparsity_pattern(jac.J, jac.Jm)))


def test_interpolated_jacobians_are_exact_for_a_quadratic_in_time(monkeypatch):
    """A Jacobian quadratic in t is reproduced exactly anywhere in the old intervals (the
    compiled kernel and the NumPy fallback alike); linear without midpoint Jacobians."""
    import cable_robot.solvers.bvp.collocation_system as cs
    from cable_robot.solvers.bvp.collocation_system import NodeJacobians, interpolated_jacobians

    rng = np.random.default_rng(2)
    a, b, c = rng.standard_normal((3, 3, 3))
    exact = lambda tt: a + b * tt[:, None, None] + c * tt[:, None, None] ** 2  # noqa: E731
    t = np.array([0.0, 0.3, 0.45, 1.0])
    prior = NodeJacobians(t, exact(t), exact(t[:-1] + 0.5 * np.diff(t)), 7)
    tp = np.array([0.0, 0.1, 0.3, 0.31, 0.6, 0.999, 1.0])
    assert np.allclose(interpolated_jacobians(prior, tp), exact(tp), rtol=1e-13, atol=1e-13)
    linear = NodeJacobians(t, a + b * t[:, None, None], None, 4)
    assert np.allclose(interpolated_jacobians(linear, tp), a + b * tp[:, None, None], rtol=1e-13, atol=1e-13)
    monkeypatch.setattr(cs, "block_sweeps", lambda *args, **kwargs: None)  # no compiler: NumPy
    assert np.allclose(interpolated_jacobians(prior, tp), exact(tp), rtol=1e-13, atol=1e-13)
    assert np.allclose(interpolated_jacobians(linear, tp), a + b * tp[:, None, None], rtol=1e-13, atol=1e-13)


def test_reused_jacobians_on_the_same_values_give_the_newton_matrix():
    """Reusing every Jacobian at unchanged values is the same matrix as evaluating them."""
    t = np.linspace(0.0, 1.0, 6)
    y = _values(t)
    sys_ = _system(t)
    ymid = sys_.residuals(y)[4]
    lu0, prior = sys_.factor(y, ymid)
    lu1, again = sys_.factor(y, ymid, prior)
    assert again.evaluated == 0
    rhs = np.arange(4 * t.size, dtype=float)
    a = lu0.solve(rhs[:2], rhs[2:-2].reshape(t.size - 1, 4), rhs[-2:])
    b = lu1.solve(rhs[:2], rhs[2:-2].reshape(t.size - 1, 4), rhs[-2:])
    assert np.array_equal(a, b)


def test_average_midpoint_jacobians_are_the_mean_of_the_node_ones():
    t = np.linspace(0.0, 1.0, 5)
    fun, jac = _pendulum()
    sys_ = CollocationSystem(fun, jac, _ends([0.0, 0.0]), _ends([1.0, 0.0]), t, exact_midpoint_jacobian=False)
    y = _values(t)
    lu, j = sys_.factor(y, sys_.residuals(y)[4])
    assert j.Jm is None and j.evaluated == t.size
    # the matrix differs from Newton's by O(h^2) only
    A = np.random.default_rng(0).standard_normal(4 * t.size)
    exact = _system(t).factor(y, sys_.residuals(y)[4])[0]
    d1 = lu.solve(A[:2], A[2:-2].reshape(t.size - 1, 4), A[-2:])
    d0 = exact.solve(A[:2], A[2:-2].reshape(t.size - 1, 4), A[-2:])
    assert np.max(np.abs(d1 - d0)) < 0.1 * np.max(np.abs(d0))


def test_a_solve_that_refines_reuses_jacobians_and_matches_a_fresh_newton_solve():
    """The pendulum's optimality system needs refinement from 5 nodes; with the Jacobians
    carried over, the passes after the first evaluate none (the chord matrix converges), and
    the solution is the one solve_bvp's rule of fresh matrices finds."""
    fun, jac = _pendulum()
    counting = _Counting(jac)
    t = np.linspace(0.0, 1.0, 5)
    y0 = np.zeros((4, t.size))
    lines = []
    res = solve_collocation(fun, counting, _ends([0.0, 0.0]), _ends([1.0, 0.0]), t, y0,
                            CollocationOptions(tol=1e-7, remove_ratio=0.0), progress=lines.append)
    assert res.success and res.passes >= 2, lines
    reused = [line for line in lines[1:] if "factorizations" in line]
    nodes = [int(line.split(" nodes")[0].split()[-1]) for line in reused]
    jacs = [int(line.split(" Jacobians")[0].split()[-1]) for line in reused]
    assert len(reused) >= 2 and all(j == 0 for j in jacs) and nodes[-1] > nodes[0], lines
    assert counting.points and sum(p.size for p in counting.points) == 9  # the first pass's 5 + 4 only
    # the same BVP with a fresh Newton matrix at every factorisation (no reuse)
    from scipy.integrate import solve_bvp

    ref = solve_bvp(fun, lambda a, b: np.r_[a[0], a[1], b[0] - 1.0, b[1]], t, y0, tol=1e-7,
                    fun_jac=jac, max_nodes=10_000)
    tt = np.linspace(0.0, 1.0, 41)
    assert ref.status == 0
    assert np.max(np.abs(res.sol(tt) - ref.sol(tt))) < 1e-6


@pytest.mark.parametrize("exact", [True, False])
def test_rms_residual_is_zero_for_a_cubic_solution(exact):
    """x'' = 6 - 12 t has a cubic solution: the collocation cubic is exact on any mesh."""
    def fun(t, y):
        return np.vstack([y[1], 6 - 12 * t])

    def jac(t, y):
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1] = 1.0
        return J

    t = np.linspace(0.0, 1.0, 4)
    y = np.vstack([3 * t**2 - 2 * t**3, 6 * t - 6 * t**2])
    sys_ = CollocationSystem(fun, jac, None, None, t, exact)
    h = np.diff(t)
    f = fun(t, y)
    ymid = 0.5 * (y[:, 1:] + y[:, :-1]) - 0.125 * h * (f[:, 1:] - f[:, :-1])
    fm = fun(sys_.t_mid, ymid)
    R = (y[:, 1:] - y[:, :-1] - h / 6 * (f[:, :-1] + f[:, 1:] + 4 * fm)).T
    assert np.max(np.abs(R)) < 1e-14
    assert np.max(sys_.rms_residuals(y, f, R, fm)) < 1e-12


def test_the_compiled_interval_blocks_are_the_dense_products():
    """collocation_block (C, over the pattern the Jacobians share) against the dense batched
    products, through the factors it feeds: a Hamiltonian-like pattern (a quarter nonzero,
    the same at every node) plus one entry that is nonzero at one node only."""
    from cable_robot.solvers.bvp.blocklu import BlockLU
    from cable_robot.solvers.bvp.collocation_system import interval_blocks_dense, sparsity_pattern

    rng = np.random.default_rng(3)
    m, n, na = 9, 12, 6
    mask = rng.random((n, n)) < 0.25
    J = rng.standard_normal((m, n, n)) * mask
    Jm = rng.standard_normal((m - 1, n, n)) * mask
    J[4, 0, n - 1] = 2.5  # outside the common pattern, at one node
    h = rng.uniform(0.01, 0.2, m - 1)
    ptr, cols = sparsity_pattern(J, Jm)
    assert ptr[-1] == np.count_nonzero(mask | (np.arange(n)[:, None] == 0) & (np.arange(n) == n - 1))
    Ba, Bb = np.eye(n)[:na], np.eye(n)[na:]
    fused = BlockLU.from_jacobians(Ba, J, Jm, h, Bb, (ptr, cols), interval_blocks_dense)
    ref = BlockLU(Ba, *interval_blocks_dense(J, Jm, h), Bb)
    assert np.array_equal(fused._piv, ref._piv)
    assert np.allclose(fused._lu, ref._lu, rtol=1e-13, atol=1e-13)
    assert np.allclose(fused._F, ref._F, rtol=1e-13, atol=1e-13)
