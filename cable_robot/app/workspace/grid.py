"""The goals of a capacity map: a grid of positions at one orientation, or poses from a file.

A :class:`GoalGrid` is the Cartesian product of evenly spaced values of the platform's
position coordinates (the URDF's prismatic chain joints: x, y, z for the usual platform),
at fixed values of the other coordinates (the orientation psi, theta, phi). Without a box
the grid spans the static workspace at the slices' heights (:func:`default_box`): its
corners and edges show where the capacity falls to zero. :func:`read_poses` reads a list of
poses instead.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ...errors import ParameterError

#: Points per axis of the lattice :func:`default_box` scans for the static workspace.
SCAN_POINTS = 31
#: Largest number of goals of a grid.
MAX_GOALS = 10_000


def position_axes(robot) -> tuple[int, ...]:
    """Indices of the pose coordinates a grid spans: the prismatic chain joints, at most three.

    Raises:
        ParameterError: The chain has fewer than two prismatic joints (give the poses as a file).
    """
    axes = tuple(i for i, t in enumerate(robot.structure.joint_types) if t == "prismatic")[:3]
    if len(axes) < 2:
        raise ParameterError(f"a grid of goals needs at least two prismatic chain joints; {robot.name} has "
                             f"{len(axes)} ({', '.join(robot.structure.joint_names)}). Fix: give the goals as a "
                             "file with --poses", value=len(axes), name="--grid")
    return axes


def axis_names(robot) -> tuple[str, ...]:
    """The pose coordinates' short names: the joint names without a leading ``joint_`` (x, y, z, psi, ...)."""
    return tuple(n[6:] if n.startswith("joint_") else n for n in robot.structure.joint_names)


@dataclasses.dataclass(frozen=True)
class GoalGrid:
    """Goals on a lattice of positions at one orientation.

    Attributes:
        axes: Indices of the pose coordinates the lattice spans (:func:`position_axes`).
        counts: Values per axis.
        box: ``(low, high)`` per axis [m] (a single value when its count is 1 and low == high).
        fixed: The whole pose whose other coordinates every goal shares [m, rad] (the
            entries on ``axes`` are ignored).
    """

    axes: tuple[int, ...]
    counts: tuple[int, ...]
    box: tuple[tuple[float, float], ...]
    fixed: tuple[float, ...]

    def __post_init__(self) -> None:
        if not (len(self.axes) == len(self.counts) == len(self.box)):
            raise ParameterError(f"a goal grid needs one count and one range per axis, got {len(self.axes)} axes, "
                                 f"{len(self.counts)} counts and {len(self.box)} ranges", value=self.counts,
                                 name="--grid")
        for c in self.counts:
            if not (isinstance(c, int) and c >= 1):
                raise ParameterError(f"--grid: each count must be a whole number >= 1, got {c!r}", value=c,
                                     name="--grid")
        total = math.prod(self.counts)
        if total > MAX_GOALS:
            raise ParameterError(f"--grid {'x'.join(map(str, self.counts))} has {total} goals, more than "
                                 f"{MAX_GOALS}; use a coarser grid", value=total, name="--grid")
        for (lo, hi), c in zip(self.box, self.counts):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi) or (c > 1 and lo == hi):
                raise ParameterError(f"a goal grid's range must be low <= high (low < high for more than one "
                                     f"value), got {lo:g}:{hi:g}", value=(lo, hi), name="--grid")

    def values(self) -> list[np.ndarray]:
        """The values of each axis [m]."""
        return [np.linspace(lo, hi, c) if c > 1 else np.array([0.5 * (lo + hi)]) for (lo, hi), c in
                zip(self.box, self.counts)]

    def poses(self) -> np.ndarray:
        """The goals, one pose per row, the first axis varying fastest [m, rad]."""
        vals = self.values()
        mesh = np.meshgrid(*vals[::-1], indexing="ij")  # the last axis slowest
        base = np.tile(np.asarray(self.fixed, float), (mesh[0].size, 1))
        for j, axis in enumerate(self.axes):
            base[:, axis] = mesh[len(self.axes) - 1 - j].ravel()
        return base


def parse_counts(text: str, n_axes: int) -> tuple[int, ...]:
    """``"5x5x2"`` -> ``(5, 5, 2)``; missing trailing counts are 1 (``"5x5"`` is one slice).

    Raises:
        ParameterError: Not whole numbers >= 1 joined by ``x``, or more counts than axes.
    """
    parts = str(text).lower().replace("×", "x").split("x")
    try:
        counts = tuple(int(p) for p in parts)
    except ValueError:
        counts = ()
    if not counts or any(c < 1 for c in counts) or len(counts) > n_axes:
        raise ParameterError(f"--grid takes up to {n_axes} whole numbers >= 1 joined by 'x' (values per axis), "
                             f"e.g. 5x5x2; got {text!r}", value=text, name="--grid")
    return counts + (1,) * (n_axes - len(counts))


def parse_range(text: str, name: str) -> tuple[float, float]:
    """``"-0.3:0.3"`` -> ``(-0.3, 0.3)``; a single value ``"1.8"`` -> ``(1.8, 1.8)`` [m].

    Raises:
        ParameterError: Not a number or two numbers low:high with low <= high.
    """
    parts = str(text).split(":")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals) or vals[0] > vals[1]:
        raise ParameterError(f"--{name} takes a range low:high or one value [m], e.g. -0.3:0.3; got {text!r}",
                             value=text, name=f"--{name}")
    return vals[0], vals[1]


def parse_pose(text: str, size: int, name: str) -> tuple[float, ...]:
    """``"0,0,1.5,0,0,0"`` -> a pose of ``size`` numbers [m, rad].

    Raises:
        ParameterError: Not ``size`` finite numbers, comma-separated.
    """
    try:
        vals = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        vals = ()
    if len(vals) != size or not all(math.isfinite(v) for v in vals):
        raise ParameterError(f"--{name} takes {size} numbers, comma-separated [m, rad]; got {text!r}", value=text,
                             name=f"--{name}")
    return vals


def read_poses(path: str | Path, size: int) -> np.ndarray:
    """The poses of a text file: one pose per line, ``size`` numbers separated by commas or
    blanks [m, rad]; ``#`` starts a comment.

    Raises:
        ParameterError: The file cannot be read, is empty, or a line is not ``size`` finite numbers.
    """
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"--poses {path}: cannot read it ({exc}); give a text file with one pose per line",
                             value=str(path), name="--poses") from None
    poses = []
    for number, line in enumerate(lines, 1):
        line = line.split("#", 1)[0].replace(",", " ").strip()
        if not line:
            continue
        try:
            vals = [float(v) for v in line.split()]
        except ValueError:
            vals = []
        if len(vals) != size or not all(math.isfinite(v) for v in vals):
            raise ParameterError(f"--poses {path}, line {number}: a pose is {size} finite numbers [m, rad], got "
                                 f"{line!r}", value=line, name="--poses")
        poses.append(vals)
    if not poses:
        raise ParameterError(f"--poses {path} holds no pose; give one pose per line, {size} numbers each",
                             value=str(path), name="--poses")
    if len(poses) > MAX_GOALS:
        raise ParameterError(f"--poses {path} holds {len(poses)} poses, more than {MAX_GOALS}", value=len(poses),
                             name="--poses")
    return np.asarray(poses, float)


def slice_values(robot, axes: Sequence[int], count: int) -> tuple[float, float]:
    """The default range of the grid's last axis (the height): from the task's start to its
    goal value (0.25 m either side of it when they are equal and ``count`` > 1; the goal's
    value alone when ``count`` is 1)."""
    a, b = robot.task.x0[axes[-1]], robot.task.xf[axes[-1]]
    if count == 1:
        return b, b
    lo, hi = min(a, b), max(a, b)
    return (lo - 0.25, hi + 0.25) if hi - lo < 1e-9 else (lo, hi)


def default_box(robot, axes: Sequence[int], counts: Sequence[int], fixed: Sequence[float],
                given: Sequence[tuple[float, float] | None]) -> tuple[tuple[float, float], ...]:
    """The grid's box: the ranges given, and for the others the extent of the static workspace.

    The last axis (the height) defaults to :func:`slice_values`. Each other axis without a
    range spans the static workspace (:func:`cable_robot.static_workspace.pose_capacity`)
    found on a lattice of :data:`SCAN_POINTS` values per axis over the base anchors' extent,
    at the grid's heights (the smallest box holding every pose of the lattice inside it).

    Raises:
        ParameterError: No pose of the scan is in the static workspace.
    """
    from ...static_workspace import pose_capacity

    box = list(given)
    if len(axes) > 2 and box[-1] is None:
        box[-1] = slice_values(robot, axes, counts[-1])
    free = [j for j, b in enumerate(box) if b is None]
    if not free:
        return tuple(box)
    anchors = np.asarray(robot.structure.base_anchor_positions, float)
    scan = {j: np.linspace(anchors[:, j].min(), anchors[:, j].max(), SCAN_POINTS) for j in free}
    fixed_vals = {j: (np.linspace(*box[j], counts[j]) if counts[j] > 1 else [0.5 * sum(box[j])])
                  for j in range(len(axes)) if j not in free}
    names = axis_names(robot)
    inside = []
    for combo in np.stack(np.meshgrid(*[scan.get(j, fixed_vals.get(j)) for j in range(len(axes))],
                                      indexing="ij"), -1).reshape(-1, len(axes)):
        X = np.asarray(fixed, float).copy()
        X[list(axes)] = combo
        if pose_capacity(robot, X).inside:
            inside.append(combo)
    if not inside:
        where = ", ".join(f"{names[axes[j]]} in [{scan[j][0]:g}, {scan[j][-1]:g}]" for j in free)
        raise ParameterError(f"no pose with {where} at the grid's other coordinates {list(map(float, fixed))} is in "
                             "the static workspace; give the ranges (--x, --y, --z) or another --orientation",
                             value=list(fixed), name="--grid")
    inside = np.asarray(inside)
    for j in free:
        lo, hi = float(inside[:, j].min()), float(inside[:, j].max())
        if hi - lo < 1e-9:  # one lattice point wide: a step either side
            step = scan[j][1] - scan[j][0]
            lo, hi = lo - step, hi + step
        box[j] = (round(lo, 3), round(hi, 3))
    return tuple(box)
