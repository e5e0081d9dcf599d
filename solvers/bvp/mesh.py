"""Mesh control of the collocation solver (:mod:`.collocation`): where to add and remove nodes.

An interval whose relative residual ``rms`` exceeds ``tol`` is split into equal parts.
How many follows from how the residual shrinks with the interval length h: like h^3 for
the cubic where the solution is smooth, which asks for (2 rms / tol)^(1/3) parts. Where
it is not smooth, as at a switch of the exact torque clip between a saturated and a free
arc (the right-hand side is continuous there but its slope jumps), the residual of the
interval that holds the switch shrinks only about like h. Splitting such an interval by
the h^3 rule leaves a part above tol, and the next pass splits it again, a few nodes at a
time: near the capacity that took five or six passes.

So every split is remembered (:class:`Splits`): the residual of the interval before and
the number of parts. A part that is still above tol on the next pass gives the order the
residual really has there, p = log(rms_before / rms_now) / log(parts), taken between 1 and
3, and is split into (2 rms / tol)^(1/p) parts, at most :data:`MAX_PARTS`.

Pairs of adjacent intervals whose residuals are both below ``remove_ratio * tol`` lose
their shared node, so that a warm start from a neighbouring solution does not keep the
neighbour's refinements where they are no longer needed.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import CubicHermiteSpline

#: Most parts one interval is split into on one pass.
MAX_PARTS = 32
#: Most parts by the h^3 rule, where no split has shown a lower order yet.
MAX_SMOOTH_PARTS = 5
#: Splits of intervals with residuals above this many tol are not remembered: so far from
#: the tolerance the residual does not scale like any power of h yet.
ASYMPTOTIC = 100.0


@dataclasses.dataclass(frozen=True)
class Splits:
    """What the last refinement split, per interval of the mesh it made.

    Attributes:
        parts: Parts the interval's parent was split into (0: not split last pass), (m - 1,).
        parent_rms: The parent's residual (nan where not split), (m - 1,).
    """

    parts: np.ndarray
    parent_rms: np.ndarray

    @staticmethod
    def none(intervals: int) -> "Splits":
        """No interval was split (an initial mesh)."""
        return Splits(np.zeros(intervals, dtype=int), np.full(intervals, np.nan))


def observed_order(rms: np.ndarray, splits: Splits) -> np.ndarray:
    """The order p of the residual in h per interval: 3 unless a split showed less (in [1, 3])."""
    p = np.full(rms.size, 3.0)
    split = (splits.parts > 1) & np.isfinite(splits.parent_rms) & (rms > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        seen = np.log(splits.parent_rms[split] / rms[split]) / np.log(splits.parts[split])
    p[split] = np.clip(np.nan_to_num(seen, nan=1.0), 1.0, 3.0)
    return p


def refine(t, y, f, rms, *, tol: float, remove_ratio: float, converged: bool, splits: Splits | None = None):
    """New mesh and values from the residuals: split where rms > tol, merge where tiny.

    Args:
        t: Mesh (m,).
        y, f: Values and right-hand side at the nodes (n, m); the new values come from
            their C^1 cubic.
        rms: Relative residual per interval (m - 1,).
        tol: The residual tolerance.
        remove_ratio: Merge interval pairs below ``remove_ratio * tol`` (0: never).
        converged: Whether Newton converged on this mesh. Where it has not, its residuals
            overstate what the mesh needs: every interval above tol gets one node, and
            none is removed.
        splits: What the refinement that made this mesh split (None: nothing).

    Returns:
        (t_new, y_new, nodes added, nodes removed, the :class:`Splits` of the new mesh).
    """
    h = np.diff(t)
    over = rms > tol
    if converged:
        order = observed_order(rms, splits if splits is not None else Splits.none(rms.size))
        cap = np.where(order < 3.0, MAX_PARTS, MAX_SMOOTH_PARTS)
        ratio = 2.0 * np.maximum(rms, tol) / tol
        with np.errstate(over="ignore"):
            parts = np.ceil(np.where(order == 3.0, np.cbrt(ratio), ratio ** (1.0 / order)))
        parts = np.where(over, np.clip(parts, 2, cap), 1).astype(int)
    else:
        parts = np.where(over, 2, 1)
    keep = np.ones(t.size, dtype=bool)
    if converged and remove_ratio > 0:  # an unconverged iterate's small residuals mean nothing
        small = rms < remove_ratio * tol
        i = 0
        while i + 1 < small.size:  # merge interval pairs (i, i+1): drop node i+1
            if small[i] and small[i + 1]:
                keep[i + 1] = False
                i += 2
            else:
                i += 1
    new_t = [t[keep]]
    for k in np.unique(parts[parts > 1]):
        idx = np.flatnonzero(parts == k)
        new_t.extend(t[idx] + h[idx] * j / k for j in range(1, k))
    t_new = np.unique(np.concatenate(new_t))
    y_new = CubicHermiteSpline(t, y, f, axis=1)(t_new)
    parent = np.clip(np.searchsorted(t, 0.5 * (t_new[:-1] + t_new[1:]), side="right") - 1, 0, h.size - 1)
    # only a split from converged residuals says how the residual scales (an unconverged
    # iterate's residuals overstate it)
    was_split = (parts[parent] > 1) & converged & (rms[parent] <= ASYMPTOTIC * tol)
    new_splits = Splits(np.where(was_split, parts[parent], 0), np.where(was_split, rms[parent], np.nan))
    return t_new, y_new, int((parts - 1).sum()), int((~keep).sum()), new_splits
