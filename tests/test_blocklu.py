"""Block elimination of the staircase Newton matrix against a dense solve."""

import numpy as np
import pytest
import scipy.linalg

from cable_robot.errors import ParameterError
from cable_robot.solvers.bvp.blocklu import BlockLU, SingularMatrixError, assemble_dense


def _blocks(rng, n, na, m):
    return (rng.normal(size=(na, n)), rng.normal(size=(m - 1, n, n)), rng.normal(size=(m - 1, n, n)),
            rng.normal(size=(n - na, n)))


@pytest.mark.parametrize("n, na, m", [(2, 1, 2), (4, 2, 9), (6, 1, 5), (6, 5, 5), (48, 24, 12)])
def test_matches_dense_solve(n, na, m):
    rng = np.random.default_rng(n * 100 + na * 10 + m)
    Ba, A, C, Bb = _blocks(rng, n, na, m)
    b = rng.normal(size=m * n)
    y = BlockLU(Ba, A, C, Bb).solve(b[:na], b[na:na + (m - 1) * n].reshape(m - 1, n), b[na + (m - 1) * n:])
    J = assemble_dense(Ba, A, C, Bb)
    ref = np.linalg.solve(J, b)
    assert y.shape == (m, n)
    assert np.allclose(y.ravel(), ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_pivots_across_the_carried_rows():
    """A zero leading block needs rows from the next interval: partial pivoting must find them."""
    n, na, m = 4, 2, 6
    rng = np.random.default_rng(3)
    Ba, A, C, Bb = _blocks(rng, n, na, m)
    Ba[:, 0] = 0.0
    A[:, :, 0] = 0.0
    A[:, 0, 0] = 1e-14  # a tiny pivot candidate that must not be chosen over the O(1) ones
    A[:, 1, 0] = 1.0
    b = rng.normal(size=m * n)
    y = BlockLU(Ba, A, C, Bb).solve(b[:na], b[na:na + (m - 1) * n].reshape(m - 1, n), b[na + (m - 1) * n:])
    assert np.allclose(y.ravel(), np.linalg.solve(assemble_dense(Ba, A, C, Bb), b), rtol=1e-8, atol=1e-8)


def test_singular_matrix_is_reported():
    n, na, m = 3, 1, 4
    rng = np.random.default_rng(1)
    Ba, A, C, Bb = _blocks(rng, n, na, m)
    A[1] = 0.0
    C[0] = 0.0  # y_1 appears in no row above the last ones: a zero column
    with pytest.raises(SingularMatrixError):
        BlockLU(Ba, A, C, Bb)


def test_shapes_are_checked():
    rng = np.random.default_rng(2)
    Ba, A, C, Bb = _blocks(rng, 4, 2, 3)
    with pytest.raises(ParameterError, match="na \\+ nb = n"):
        BlockLU(Ba, A, C, Bb[:1])


def test_memory_is_linear_in_the_nodes():
    rng = np.random.default_rng(4)
    sizes = []
    for m in (50, 100):
        Ba, A, C, Bb = _blocks(rng, 6, 3, m)
        sizes.append(BlockLU(Ba, A, C, Bb).nbytes)
    assert sizes[1] == pytest.approx(2 * sizes[0], rel=0.03)


@pytest.mark.parametrize("n, na, m", [(3, 1, 4), (48, 24, 40)])
def test_compiled_sweeps_match_the_lapack_loop(n, na, m):
    """solve (the compiled C sweeps) against solve_lapack (a Python loop of LAPACK calls) on a
    collocation-like staircase (A ~ -I, C ~ I), where the two differ by rounding only."""
    rng = np.random.default_rng(7 + m)
    h = 1.0 / m
    Ba, Bb = np.eye(n)[:na], np.eye(n)[na:]
    A = -np.eye(n) - h * rng.normal(size=(m - 1, n, n))
    C = np.eye(n) - h * rng.normal(size=(m - 1, n, n))
    lu = BlockLU(Ba, A, C, Bb)
    b = rng.normal(size=m * n)
    args = (b[:na], b[na:na + (m - 1) * n].reshape(m - 1, n), b[na + (m - 1) * n:])
    fast, ref = lu.solve(*args), lu.solve_lapack(*args)
    assert fast.shape == ref.shape == (m, n)
    assert np.max(np.abs(fast - ref)) <= 1e-12 * np.max(np.abs(ref))
    dense = np.linalg.solve(assemble_dense(Ba, A, C, Bb), b).reshape(m, n)
    assert np.max(np.abs(fast - dense)) <= 1e-10 * np.max(np.abs(dense))


@pytest.mark.parametrize("n, na, m", [(3, 1, 4), (4, 2, 6), (48, 24, 40)])
def test_compiled_factorisation_matches_the_lapack_loop(n, na, m):
    """blocklu_factor (C calling scipy's LAPACK through function pointers) against the Python
    loop of LAPACK calls it replaced: the same pivots and, to rounding, the same factors."""
    rng = np.random.default_rng(11 + m)
    Ba, A, C, Bb = _blocks(rng, n, na, m)
    A[:, :, 0] *= 1e-3  # make row interchanges happen
    fast = BlockLU(Ba, A, C, Bb)
    lu, piv, F, E = BlockLU._factor_lapack(Ba, A, C)
    assert np.array_equal(fast._piv, piv)
    scale = np.max(np.abs(lu))
    assert np.max(np.abs(fast._lu - lu)) <= 1e-12 * scale
    assert np.max(np.abs(fast._F - F)) <= 1e-12 * max(1.0, np.max(np.abs(F)))
    assert fast._lu.shape == (m - 1, n, n + na)  # column-major blocks: [i, column, row]
    # column-major storage: entry (row r, column c) of block i is _lu[i, c, r]; block 0 is the
    # partially pivoted LU of [Ba; A_0], whose U scipy's dense LU finds too
    U = scipy.linalg.lu(np.vstack([Ba, A[0]]))[2]
    assert np.allclose(np.triu(fast._lu[0].T[:n]), U, rtol=1e-12, atol=1e-12)


def test_a_zero_pivot_in_the_compiled_factorisation_names_its_block():
    n, na, m = 3, 1, 5
    rng = np.random.default_rng(5)
    Ba, A, C, Bb = _blocks(rng, n, na, m)
    A[2] = 0.0
    C[1] = 0.0
    with pytest.raises(SingularMatrixError, match="block 2"):
        BlockLU(Ba, A, C, Bb)
    assert BlockLU._factor_lapack(Ba, A, C) == (2,)


def test_factors_from_jacobians_match_factors_from_blocks(monkeypatch):
    """BlockLU.from_jacobians (the blocks formed interval by interval inside the compiled
    factorisation) against BlockLU of the blocks formed first, and against the fallback
    without a compiler; the solves agree with a dense solve."""
    import cable_robot.solvers.bvp.blocklu as blocklu
    from cable_robot.solvers.bvp.collocation_system import interval_blocks_dense, sparsity_pattern

    rng = np.random.default_rng(21)
    m, n, na = 30, 8, 4
    mask = rng.random((n, n)) < 0.3
    J = rng.standard_normal((m, n, n)) * mask
    Jm = rng.standard_normal((m - 1, n, n)) * mask
    h = rng.uniform(0.01, 0.05, m - 1)
    Ba, Bb = np.eye(n)[:na], np.eye(n)[na:]
    A, C = interval_blocks_dense(J, Jm, h)
    ref = BlockLU(Ba, A, C, Bb)
    fused = BlockLU.from_jacobians(Ba, J, Jm, h, Bb, sparsity_pattern(J, Jm), interval_blocks_dense)
    assert np.array_equal(fused._piv, ref._piv)
    assert np.allclose(fused._lu, ref._lu, rtol=1e-12, atol=1e-12) and np.allclose(fused._F, ref._F, rtol=1e-12,
                                                                                   atol=1e-12)
    b = rng.normal(size=m * n)
    args = (b[:na], b[na:na + (m - 1) * n].reshape(m - 1, n), b[na + (m - 1) * n:])
    dense = np.linalg.solve(assemble_dense(Ba, A, C, Bb), b).reshape(m, n)
    assert np.allclose(fused.solve(*args), dense, rtol=1e-9, atol=1e-9)
    monkeypatch.setattr(blocklu, "block_sweeps", lambda *a, **k: None)  # no compiler
    slow = BlockLU.from_jacobians(Ba, J, Jm, h, Bb, sparsity_pattern(J, Jm), interval_blocks_dense)
    assert np.allclose(slow.solve_lapack(*args), dense, rtol=1e-9, atol=1e-9)
    with pytest.raises(ParameterError, match="Jacobians do not fit"):
        BlockLU.from_jacobians(Ba, J[:-1], Jm, h, Bb, sparsity_pattern(J, Jm), interval_blocks_dense)
