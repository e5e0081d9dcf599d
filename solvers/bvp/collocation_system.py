"""The collocation equations of one mesh and their Newton matrix (:mod:`.collocation`).

On interval [t_i, t_i + h] of the mesh, the C^1 cubic through the nodes satisfies the ODE
at both nodes and at the midpoint (three-stage Lobatto IIIA, as ``solve_bvp``):

.. math::
    y_{m} = \\tfrac12 (y_i + y_{i+1}) - \\tfrac{h}{8} (f_{i+1} - f_i), \\qquad
    R_i = y_{i+1} - y_i - \\tfrac{h}{6} (f_i + 4 f(t_i + h/2, y_m) + f_{i+1}).

The Newton matrix takes the node and midpoint Jacobians of f. Those are the dearest part
of a Newton step (about 15 right-hand sides per node for the 48-state flexible system),
so :meth:`CollocationSystem.factor` can take the :class:`NodeJacobians` of an earlier
factorisation on another mesh and evaluate none: at the nodes and intervals the two
meshes share it takes them as they are, and at the nodes and midpoints a refinement made
(or a merge moved) it interpolates them, by the quadratic through the old interval's node,
midpoint and node Jacobians (:func:`interpolated_jacobians`, O(h^3) off where f is
smooth). Both belong to an earlier iterate, which makes the matrix a chord (simplified
Newton) matrix; :mod:`cable_robot.solvers.bvp.collocation` rebuilds it from evaluated
Jacobians as soon as a step has to be damped.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from .kernels import block_sweeps
from .blocklu import BlockLU

#: Right-hand side f(t (m,), y (n, m)) -> (n, m) and its Jacobian -> (n, n, m).
Fun = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: Boundary conditions g(y_end (n,)) -> (residual (k,), Jacobian (k, n)).
BC = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclasses.dataclass(frozen=True)
class NodeJacobians:
    """The Jacobians of f behind one factorisation, for reuse on a refined mesh.

    Attributes:
        t: The mesh they were evaluated on, (m,).
        J: df/dy at the nodes, (m, n, n).
        Jm: df/dy at the interval midpoints, (m - 1, n, n) (None: the midpoint
            Jacobians were the mean of the node ones).
        evaluated: Nodes plus midpoints whose Jacobian was evaluated for this
            factorisation (the rest were copied or interpolated from an earlier one).
        pattern: The CSR pattern of their nonzeros (:func:`sparsity_pattern`), which the
            Jacobians interpolated from them share (None: not known yet).
    """

    t: np.ndarray
    J: np.ndarray
    Jm: np.ndarray | None
    evaluated: int
    pattern: tuple[np.ndarray, np.ndarray] | None = None


def sparsity_pattern(J: np.ndarray, Jm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The CSR pattern (row pointers (n + 1,), columns) int64 of the entries that are nonzero
    (or not finite) at any node of J (m, n, n) or midpoint of Jm (m - 1, n, n)."""
    used = np.any(J != 0, axis=0) | np.any(Jm != 0, axis=0)
    rows, cols = np.nonzero(used)
    ptr = np.zeros(used.shape[0] + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=used.shape[0]), out=ptr[1:])
    return ptr, cols.astype(np.int64)


def interval_blocks_dense(J: np.ndarray, Jm: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A_i = dR_i/dy_i and C_i = dR_i/dy_{i+1} (each (m - 1, n, n)) by dense batched products.

    dR_i/dy_i = -I - h/6 (J_i + 4 Jm (I/2 + h/8 J_i)) = -I - h/6 J_i - h/3 Jm - h^2/12 Jm J_i and
    dR_i/dy_{i+1} = I - h/6 J_{i+1} - h/3 Jm + h^2/12 Jm J_{i+1}, with J_i the node and Jm
    the midpoint Jacobians (m, n, n) and (m - 1, n, n), and h the interval lengths [s].
    """
    n = J.shape[1]
    h = np.asarray(h, dtype=float)[:, None, None]
    diag = np.arange(n)
    A = Jm @ J[:-1]
    A *= -h * h / 12.0
    A -= (h / 6.0) * J[:-1]
    A -= (h / 3.0) * Jm
    A[:, diag, diag] -= 1.0
    C = Jm @ J[1:]
    C *= h * h / 12.0
    C -= (h / 6.0) * J[1:]
    C -= (h / 3.0) * Jm
    C[:, diag, diag] += 1.0
    return A, C


def interpolated_jacobians(prior: NodeJacobians, tp: np.ndarray, idx: np.ndarray | None = None,
                           s: np.ndarray | None = None) -> np.ndarray:
    """The prior's Jacobians interpolated to the points tp (k,): for a point at fraction s of
    the old interval i, the quadratic through J_i, Jm_i and J_{i+1} (linear where the prior
    has no midpoint Jacobians); at s = 0, 1 (and 1/2 with midpoint Jacobians) the old one
    as it is. Compiled (``solvers/bvp/collocation_blocks.c``) where possible.

    Args:
        prior: The Jacobians of the old mesh.
        tp: The points [same unit as ``prior.t``].
        idx, s: Each point's old interval and fraction where the caller knows them exactly
            (as for the nodes and midpoints the meshes share); None: from tp.

    Returns:
        (k, n, n).
    """
    t_old = prior.t
    if idx is None or s is None:
        h = np.diff(t_old)
        idx = np.clip(np.searchsorted(t_old, tp, side="right") - 1, 0, h.size - 1)
        s = np.clip((tp - t_old[idx]) / h[idx], 0.0, 1.0)
    kernels = block_sweeps()
    if kernels is not None:
        return kernels.interpolate(prior.J, prior.Jm, idx, s)
    w = s[:, None, None]
    J0, J1 = prior.J[idx], prior.J[idx + 1]
    if prior.Jm is None:
        out = (1.0 - w) * J0 + w * J1
    else:
        out = 2.0 * (w - 0.5) * (w - 1.0) * J0 - 4.0 * w * (w - 1.0) * prior.Jm[idx] + 2.0 * w * (w - 0.5) * J1
        out[s == 0.5] = prior.Jm[idx[s == 0.5]]
    out[s == 0.0], out[s == 1.0] = J0[s == 0.0], J1[s == 1.0]
    return out


class CollocationSystem:
    """The collocation equations of one mesh: residuals, Newton matrix, residual estimate.

    Args:
        fun: f over nodes, (m,), (n, m) -> (n, m).
        jac: df/dy over nodes -> (n, n, m).
        bc_a, bc_b: The separated boundary conditions at t[0] and t[-1].
        t: The mesh (m,).
        exact_midpoint_jacobian: Evaluate df/dy at the midpoints (Newton's matrix) rather
            than averaging the node Jacobians (O(h^2) from it, half the evaluations).
    """

    def __init__(self, fun: Fun, jac: Fun, bc_a: BC, bc_b: BC, t: np.ndarray,
                 exact_midpoint_jacobian: bool = True) -> None:
        self.fun, self.jac, self.bc_a, self.bc_b = fun, jac, bc_a, bc_b
        self.exact_midpoint_jacobian = exact_midpoint_jacobian
        self.t = t
        self.h = np.diff(t)
        self.t_mid = t[:-1] + 0.5 * self.h

    def residuals(self, y: np.ndarray):
        """(ra, R (m-1, n), rb, f (n, m), y_mid (n, m-1), f_mid (n, m-1)) at values y (n, m)."""
        h = self.h
        f = self.fun(self.t, y)
        y_mid = 0.5 * (y[:, 1:] + y[:, :-1]) - 0.125 * h * (f[:, 1:] - f[:, :-1])
        f_mid = self.fun(self.t_mid, y_mid)
        R = y[:, 1:] - y[:, :-1] - h / 6.0 * (f[:, :-1] + f[:, 1:] + 4.0 * f_mid)
        ra = np.asarray(self.bc_a(y[:, 0])[0], dtype=float)
        rb = np.asarray(self.bc_b(y[:, -1])[0], dtype=float)
        return ra, R.T.copy(), rb, f, y_mid, f_mid

    def _jac_at(self, t: np.ndarray, y: np.ndarray, prior: NodeJacobians | None,
                shared: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """df/dy (k, n, n) at points (t, y), and how many were evaluated: all without a prior;
        with one, none: its interpolation (:func:`interpolated_jacobians`), which at a node
        the meshes share (s = 0 or 1 exactly) is the prior's node Jacobian, and where
        ``shared`` >= 0 (midpoints of shared intervals) the prior's midpoint Jacobian ``shared``."""
        if prior is None:
            return np.ascontiguousarray(np.moveaxis(self.jac(t, y), 2, 0)), t.size
        h = np.diff(prior.t)
        idx = np.clip(np.searchsorted(prior.t, t, side="right") - 1, 0, h.size - 1)
        s = np.clip((t - prior.t[idx]) / h[idx], 0.0, 1.0)
        if shared is not None:
            old = shared >= 0
            idx[old], s[old] = shared[old], 0.5
        return interpolated_jacobians(prior, t, idx, s), 0

    @staticmethod
    def _shared_intervals(t: np.ndarray, t_old: np.ndarray) -> np.ndarray:
        """For each interval of the mesh t, the index of the same interval of the mesh t_old,
        or -1 (its midpoint is not an old midpoint)."""
        idx = np.clip(np.searchsorted(t_old, t), 0, t_old.size - 1)
        node = np.where(t_old[idx] == t, idx, -1)
        same = (node[:-1] >= 0) & (node[1:] == node[:-1] + 1)
        return np.where(same, node[:-1], -1)

    def factor(self, y: np.ndarray, y_mid: np.ndarray,
               prior: NodeJacobians | None = None) -> tuple[BlockLU, NodeJacobians]:
        """Block LU of the Newton matrix at y (the midpoints y_mid belong to y).

        Args:
            y: Values at the nodes (n, m).
            y_mid: The cubic's midpoint values of y (n, m - 1).
            prior: Jacobians of an earlier factorisation, reused where the meshes agree and
                interpolated elsewhere (None: evaluate all).

        Returns:
            (the factors, the Jacobians they were built from).
        """
        J, evaluated = self._jac_at(self.t, y, prior)
        if self.exact_midpoint_jacobian and (prior is None or prior.Jm is not None):
            shared = self._shared_intervals(self.t, prior.t) if prior is not None else None
            Jm, k = self._jac_at(self.t_mid, y_mid, prior, shared)
            evaluated += k
        else:  # O(h^2) from J(y_mid): a Newton-like iteration at half the Jacobian evaluations
            Jm = 0.5 * (J[:-1] + J[1:])
        Ba = np.atleast_2d(self.bc_a(y[:, 0])[1])
        Bb = np.atleast_2d(self.bc_b(y[:, -1])[1])
        # interpolation keeps the zeros of the prior's Jacobians (and a mean of them, too)
        pattern = prior.pattern if prior is not None and prior.pattern is not None else sparsity_pattern(J, Jm)
        jacobians = NodeJacobians(self.t, J, Jm if self.exact_midpoint_jacobian else None, evaluated, pattern)
        lu = BlockLU.from_jacobians(Ba, J, Jm, self.h, Bb, pattern, interval_blocks_dense)
        return lu, jacobians

    def rms_residuals(self, y: np.ndarray, f: np.ndarray, R: np.ndarray, f_mid: np.ndarray) -> np.ndarray:
        """Relative rms residual of the cubic on each interval (solve_bvp's estimate)."""
        h = self.h
        r_mid = 1.5 * R.T / h / (1.0 + np.abs(f_mid))  # S'(mid) - f(mid): 3 R / (2 h)
        total = 32.0 / 45.0 * np.sum(r_mid**2, axis=0)
        for s in (0.5 - np.sqrt(21.0) / 14.0, 0.5 + np.sqrt(21.0) / 14.0):
            h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
            d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
            S = h00 * y[:, :-1] + h10 * h * f[:, :-1] + h01 * y[:, 1:] + h11 * h * f[:, 1:]
            dS = (d00 * y[:, :-1] + d01 * y[:, 1:]) / h + d10 * f[:, :-1] + d11 * f[:, 1:]
            fs = self.fun(self.t[:-1] + s * h, S)
            total += 49.0 / 90.0 * np.sum(((dS - fs) / (1.0 + np.abs(fs)))**2, axis=0)
        return np.sqrt(0.5 * total)
