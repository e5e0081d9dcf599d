"""Block elimination of the almost block diagonal Newton matrix of a collocation BVP.

With separated boundary conditions the Newton matrix of a collocation method on m nodes
(unknowns y_0 ... y_{m-1}, each of size n) has the staircase shape

.. code-block:: text

    [ Ba                    ]   na rows:  boundary conditions at a, on y_0
    [ A_0  C_0              ]   n rows:   collocation residual of interval 0
    [      A_1  C_1         ]
    [           ...   ...   ]
    [           A_{m-2} C_{m-2}]
    [                   Bb  ]   nb rows:  boundary conditions at b, on y_{m-1}

with na + nb = n. :class:`BlockLU` factors it by Gaussian elimination with partial
(row) pivoting restricted to the staircase: step i stacks the na rows carried from step
i - 1 (which involve y_i only) on the n rows of interval i, factors their y_i columns
with LAPACK ``dgetrf`` ((na + n) x n, rows pivoted), and carries the na rows that are
left (now involving y_{i+1} only) to step i + 1. The last carried rows and Bb form one
n x n system. Pivots are chosen among exactly the rows a banded LU with partial pivoting
would choose from, so it is as stable as ``dgbsv``, in O(m n^3) time and
O(m n^2) memory (two n x n blocks per interval: about 0.74 GB for 20,000 nodes of
n = 48), with no fill outside the staircase.

The factorisation is flop-bound: per block it calls LAPACK (dgetrf, dtrsm, dgemm), from a
compiled C loop that takes scipy's LAPACK as function pointers
(``blocklu_factor`` in ``solvers/bvp/blocklu_sweeps.c``, 30 % faster than the same calls from
a Python loop, which copied each block twice between row- and column-major order). The
factors are kept column-major per block, as LAPACK writes them. A solve with the factors
does only O(n^2) work per block, which a Python loop of LAPACK calls would spend on call
overhead, so its two sweeps (row swaps, unit-lower forward substitution and carry;
coupling and upper back substitution) are compiled C loops too, down the columns
(:func:`cable_robot.solvers.bvp.kernels.block_sweeps`, compiled once into the cache; a sweep
reads the factors once and runs at about the machine's memory bandwidth). The same steps
through LAPACK calls from Python are kept as :meth:`BlockLU._factor_lapack` and
:meth:`BlockLU.solve_lapack`, the references the tests hold the compiled ones to, and the
fallback when there is no C compiler.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from .kernels import block_sweeps
from ...errors import ParameterError


class SingularMatrixError(ArithmeticError):
    """The Newton matrix is singular to working precision (a zero pivot)."""


class BlockLU:
    """LU factors of the staircase matrix (module docstring); :meth:`solve` solves with them.

    Args:
        Ba: (na, n) boundary-condition Jacobian at a.
        A: (m-1, n, n) Jacobians of the interval residuals w.r.t. their left nodes.
        C: (m-1, n, n) Jacobians of the interval residuals w.r.t. their right nodes.
        Bb: (nb, n) boundary-condition Jacobian at b.

    Raises:
        ParameterError: Inconsistent shapes.
        SingularMatrixError: A zero pivot.
    """

    def __init__(self, Ba: np.ndarray, A: np.ndarray | None, C: np.ndarray | None, Bb: np.ndarray,
                 _factors: tuple | None = None) -> None:
        Ba, Bb = np.atleast_2d(np.asarray(Ba, dtype=float)), np.atleast_2d(np.asarray(Bb, dtype=float))
        n, na, nb = Ba.shape[1], Ba.shape[0], Bb.shape[0]
        if _factors is None:
            A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
            k = A.shape[0]
            if A.shape != (k, n, n) or C.shape != (k, n, n) or Bb.shape[1] != n or na + nb != n:
                raise ParameterError(f"staircase blocks do not fit: Ba {Ba.shape}, A {A.shape}, C {C.shape}, "
                                     f"Bb {Bb.shape} (need na + nb = n and A, C of shape (m-1, n, n))",
                                     value=(Ba.shape, A.shape, C.shape, Bb.shape), name="blocks")
            # per block, column-major (what LAPACK writes): _lu[i, c, r] is row r, column c
            kernels = block_sweeps()
            _factors = kernels.factor(Ba, A, C) if kernels is not None else self._factor_lapack(Ba, A, C)
        if len(_factors) == 1:
            raise SingularMatrixError(f"zero pivot in block {_factors[0]} of the Newton matrix")
        self._lu, self._piv, self._F, E = _factors
        self.n, self.na, self.nb, self.m = n, na, nb, self._lu.shape[0] + 1
        last = np.vstack([E, Bb])
        self._last = lapack.dgetrf(last)
        if self._last[2] > 0:
            raise SingularMatrixError("zero pivot in the last block of the Newton matrix")

    @classmethod
    def from_jacobians(cls, Ba: np.ndarray, J: np.ndarray, Jm: np.ndarray, h: np.ndarray, Bb: np.ndarray,
                       pattern: tuple[np.ndarray, np.ndarray], blocks) -> "BlockLU":
        """The factors of a collocation Newton matrix given by its node Jacobians J (m, n, n),
        midpoint Jacobians Jm (m - 1, n, n) and interval lengths h (m - 1,): each interval's
        blocks are formed just before their elimination step, so the blocks of all
        intervals are never held at once (compiled, over the CSR ``pattern`` that holds
        every nonzero of J and Jm; without a compiler, ``blocks(J, Jm, h)`` forms them all
        and the LAPACK loop factors them).

        Raises:
            ParameterError: Inconsistent shapes.
            SingularMatrixError: A zero pivot.
        """
        Ba, Bb = np.atleast_2d(np.asarray(Ba, dtype=float)), np.atleast_2d(np.asarray(Bb, dtype=float))
        J, Jm = np.ascontiguousarray(J, dtype=float), np.ascontiguousarray(Jm, dtype=float)
        n, k = Ba.shape[1], Jm.shape[0]
        if J.shape != (k + 1, n, n) or Jm.shape != (k, n, n) or Bb.shape[1] != n or Ba.shape[0] + Bb.shape[0] != n:
            raise ParameterError(f"Jacobians do not fit: Ba {Ba.shape}, J {J.shape}, Jm {Jm.shape}, Bb {Bb.shape}",
                                 value=(Ba.shape, J.shape, Jm.shape, Bb.shape), name="jacobians")
        kernels = block_sweeps()
        if kernels is None:
            A, C = blocks(J, Jm, h)
            return cls(Ba, A, C, Bb)
        return cls(Ba, None, None, Bb, _factors=kernels.factor_jacobians(Ba, J, Jm, h, pattern))

    @staticmethod
    def _factor_lapack(Ba: np.ndarray, A: np.ndarray, C: np.ndarray):
        """The factorisation by a Python loop of LAPACK calls (without a C compiler): the
        same steps as ``blocklu_factor`` in ``solvers/bvp/blocklu_sweeps.c``, the same storage.

        Returns:
            (lu, piv, F, E) or ``(i,)`` for a zero pivot in block i.
        """
        k, n, na = A.shape[0], A.shape[1], Ba.shape[0]
        lu_all = np.empty((k, n, na + n))         # dgetrf factors of the (na + n) x n pivot block
        piv_all = np.empty((k, n), dtype=np.int32)
        F_all = np.empty((k, n, n))               # L1^{-1} (P [0; C_i])_top: coupling of y_i to y_{i+1}
        E = Ba.copy()                             # rows carried into step i (on y_i)
        M = np.empty((na + n, n), order="F")
        Z = np.empty((na + n, n), order="F")
        for i in range(k):
            M[:na], M[na:] = E, A[i]
            lu, piv, info = lapack.dgetrf(M)
            if info > 0:
                return (i,)
            Z[:na], Z[na:] = 0.0, C[i]
            Z = lapack.dlaswp(Z, piv, overwrite_a=1)
            F = lapack.dtrtrs(lu[:n], Z[:n], lower=1, unitdiag=1)[0]
            E = Z[n:] - lu[n:] @ F
            lu_all[i], piv_all[i], F_all[i] = lu.T, piv, F.T
        return lu_all, piv_all, F_all, E

    @property
    def nbytes(self) -> int:
        """Memory held by the factors [bytes]."""
        return self._lu.nbytes + self._piv.nbytes + self._F.nbytes

    def solve(self, ra: np.ndarray, r: np.ndarray, rb: np.ndarray) -> np.ndarray:
        """Solve J dy = [ra; r_0; ...; r_{m-2}; rb] (compiled sweeps).

        Args:
            ra: (na,) right-hand side of the rows of Ba.
            r: (m-1, n) right-hand sides of the interval rows.
            rb: (nb,) right-hand side of the rows of Bb.

        Returns:
            dy, shape (m, n).
        """
        sweeps = block_sweeps()
        if sweeps is None:
            return self.solve_lapack(ra, r, rb)
        r = np.ascontiguousarray(r, dtype=float)
        g, e = sweeps.forward(self._lu, self._piv, np.asarray(ra, dtype=float), r)
        lu_last, piv_last, _ = self._last
        y_last = lapack.dgetrs(lu_last, piv_last, np.r_[e, np.asarray(rb, dtype=float)])[0]
        return sweeps.backward(self._lu, self._F, g, y_last)

    def solve_lapack(self, ra: np.ndarray, r: np.ndarray, rb: np.ndarray) -> np.ndarray:
        """:meth:`solve` (same arguments and result) by a Python loop of LAPACK calls: the
        reference the tests hold the compiled sweeps to."""
        n, na, k = self.n, self.na, self.m - 1
        g = np.empty((k, n))
        e = np.asarray(ra, dtype=float).copy()
        w = np.empty((na + n, 1), order="F")
        for i in range(k):
            lu = self._lu[i].T  # the (na + n) x n block, Fortran-ordered
            w[:na, 0], w[na:, 0] = e, r[i]
            w = lapack.dlaswp(w, self._piv[i], overwrite_a=1)
            top = lapack.dtrtrs(lu[:n], w[:n, 0], lower=1, unitdiag=1)[0]
            e = w[n:, 0] - lu[n:] @ top
            g[i] = top
        lu_last, piv_last, _ = self._last
        y = np.empty((self.m, n))
        y[-1] = lapack.dgetrs(lu_last, piv_last, np.r_[e, np.asarray(rb, dtype=float)])[0]
        for i in range(k - 1, -1, -1):
            y[i] = lapack.dtrtrs(self._lu[i].T[:n], g[i] - self._F[i].T @ y[i + 1], lower=0)[0]
        return y


def assemble_dense(Ba: np.ndarray, A: np.ndarray, C: np.ndarray, Bb: np.ndarray) -> np.ndarray:
    """The staircase matrix as a dense array (for tests and small checks only)."""
    k, n = A.shape[0], A.shape[1]
    na = np.atleast_2d(Ba).shape[0]
    J = np.zeros(((k + 1) * n, (k + 1) * n))
    J[:na, :n] = Ba
    for i in range(k):
        J[na + i * n: na + (i + 1) * n, i * n:(i + 2) * n] = np.hstack([A[i], C[i]])
    J[na + k * n:, k * n:] = Bb
    return J
