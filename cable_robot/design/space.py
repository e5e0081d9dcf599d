"""A design space of anchor geometries: parameters with bounds, the map to the anchors, constraints.

A design is a vector p of named parameters, each within its bounds. The map p -> anchors
is one CasADi Function (``design_geometry``), so the same expressions give the numbers a
derivative-free search evaluates and the symbols the gradient NLP differentiates
(:mod:`cable_robot.solvers.design_nlp`). Two parametrisations (docs/design.md):

- ``circle``: polar coordinates about the z_B axis. Base anchor i of the robot sits at
  radius rho_i, angle phi_i and z_i; a design puts it at radius rho_i * R / R_0, angle
  phi_i + rotation + delta_i and z_i - height (z_B points down, so a height raises the
  anchors), where R_0 is the robot's mean base-anchor radius. Free: ``base.radius`` R [m],
  ``base.rotation_deg``, ``base.angle_<i>_deg`` delta_i (each anchor's own turn),
  ``base.pair_<k>_deg`` (one turn of the k-th group of anchors, e.g. a pair), ``base.height`` [m], and the same for the platform anchors in the platform frame
  (``platform.radius``, ...). The robot's own geometry is R = R_0 with every angle and
  height zero.
- ``anchors``: named anchor coordinates free within bounds, e.g. ``base_anchor_2.x``.

Constraints, g(p) >= 0 (:meth:`DesignSpace.constraints`): a minimum spacing between any
two base anchors, and a room box that holds every base anchor. The task poses must also
stay in the static workspace, which the robot of a design checks itself
(:meth:`cable_robot.robot.Robot.with_geometry`).

This module is the model layer: numbers and CasADi expressions, no solver.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from ..errors import ParameterError


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One free number of a design.

    Attributes:
        name: E.g. ``base.radius``, ``base.rotation_deg``, ``base_anchor_0.x``.
        lower: Lower bound (in the parameter's unit).
        upper: Upper bound.
        initial: The search's start: the robot's own value clipped into the bounds.
        unit: ``m`` or ``deg``.
        own: The robot's own value, as it is (set from ``initial`` before the clipping).
    """

    name: str
    lower: float
    upper: float
    initial: float
    unit: str
    own: float = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lower) and math.isfinite(self.upper) and self.lower < self.upper):
            raise ParameterError(f"design parameter {self.name}: bounds must be two finite numbers with lower < upper, "
                                 f"got [{self.lower}, {self.upper}]", value=(self.lower, self.upper), name=self.name)
        object.__setattr__(self, "own", float(self.initial))
        object.__setattr__(self, "initial", float(min(max(self.initial, self.lower), self.upper)))


@dataclasses.dataclass(frozen=True)
class Move:
    """One move of the design objective.

    Attributes:
        x0: Start pose [m, rad].
        xf: Goal pose [m, rad].
        tf: Duration [s].
        weight: Its weight in a ``weighted`` objective (> 0).
    """

    x0: tuple[float, ...]
    xf: tuple[float, ...]
    tf: float
    weight: float = 1.0


@dataclasses.dataclass(frozen=True)
class DesignSpace:
    """Free anchor coordinates with bounds, the moves to carry and how to combine them.

    Attributes:
        kind: ``circle`` or ``anchors`` (see the module docstring).
        parameters: The free parameters, in the order of p.
        base_anchors: The robot's base anchors (n, 3) in B [m] (the fixed values).
        platform_anchors: The robot's platform anchors (n, 3) in the platform frame [m].
        moves: The moves whose DLCC is maximised (at least one).
        combine: ``weighted`` (sum of weight x DLCC / sum of weights) or ``worst`` (the
            smallest DLCC of the moves).
        min_spacing: Least distance between two base anchors [m] (0: none).
        end_tension: Least static tension above T_min at the end poses of every move at the
            task's payload [N] (0: the poses need only be in the static workspace). A margin
            keeps the ends away from the workspace border, where a `hold` move's holding torques
            near zero are hard to meet.
        room: ``(lower[3], upper[3])`` box of the base anchors in B [m], or None.
        fixed: Parameters set to a value but not free (``{name: value}``, e.g. a radius
            given as one number).
        pairs: ``{side: ((i, j), ...)}``: groups of anchors that ``<side>.pair_<k>_deg`` turns
            together (a ``circle`` design; the k-th group).
        source: Where the space was read from, for messages.
    """

    kind: str
    parameters: tuple[Parameter, ...]
    base_anchors: np.ndarray
    platform_anchors: np.ndarray
    moves: tuple[Move, ...]
    combine: str = "weighted"
    min_spacing: float = 0.0
    end_tension: float = 0.0
    room: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    fixed: dict = dataclasses.field(default_factory=dict)
    pairs: dict = dataclasses.field(default_factory=dict)
    source: str = "design space"

    def __post_init__(self) -> None:
        if self.kind not in ("circle", "anchors"):
            raise ParameterError(f"{self.source}: kind must be 'circle' or 'anchors', got {self.kind!r}",
                                 value=self.kind, name="kind")
        if self.combine not in ("weighted", "worst"):
            raise ParameterError(f"{self.source}: combine must be 'weighted' or 'worst', got {self.combine!r}",
                                 value=self.combine, name="combine")
        if not self.parameters:
            raise ParameterError(f"{self.source}: no free parameter; give at least one bound, e.g. "
                                 "[base] radius = [0.8, 1.2]", value=None, name="parameters")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ParameterError(f"{self.source}: a parameter is named twice in {names}", value=names,
                                 name="parameters")
        if not self.moves:
            raise ParameterError(f"{self.source}: no move to carry", value=None, name="moves")
        if not (math.isfinite(self.end_tension) and self.end_tension >= 0):
            raise ParameterError(f"{self.source}: end_tension must be >= 0 N, got {self.end_tension}",
                                 value=self.end_tension, name="end_tension")
        if not (math.isfinite(self.min_spacing) and self.min_spacing >= 0):
            raise ParameterError(f"{self.source}: min_spacing must be >= 0 m, got {self.min_spacing}",
                                 value=self.min_spacing, name="min_spacing")

    # ---- the parameter vector -------------------------------------------------------------
    @property
    def size(self) -> int:
        """Number of free parameters."""
        return len(self.parameters)

    @property
    def names(self) -> list[str]:
        """The parameters' names, in the order of p."""
        return [p.name for p in self.parameters]

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds of p."""
        return np.array([p.lower for p in self.parameters])

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds of p."""
        return np.array([p.upper for p in self.parameters])

    @property
    def initial(self) -> np.ndarray:
        """The robot's own p (clipped into the bounds)."""
        return np.array([p.initial for p in self.parameters])

    def to_unit(self, p) -> np.ndarray:
        """p scaled to [0, 1] per parameter (the optimisers' coordinates)."""
        return (np.asarray(p, float) - self.lower) / (self.upper - self.lower)

    def from_unit(self, u):
        """The inverse of :meth:`to_unit` (numbers or CasADi symbols)."""
        if isinstance(u, (ca.SX, ca.MX)):
            return ca.DM(self.lower) + u * ca.DM(self.upper - self.lower)
        return self.lower + np.asarray(u, float) * (self.upper - self.lower)

    def named(self, p) -> dict[str, float]:
        """``{name: value}`` of p."""
        return {name: float(v) for name, v in zip(self.names, np.asarray(p, float).ravel())}

    def check(self, p) -> np.ndarray:
        """p as an array, or ParameterError: the wrong size, or a value outside its bounds."""
        arr = np.asarray(p, float).ravel()
        if arr.size != self.size or not np.all(np.isfinite(arr)):
            raise ParameterError(f"{self.source}: a design has {self.size} finite parameters ({', '.join(self.names)}), "
                                 f"got {np.asarray(p).tolist()}", value=p, name="p")
        tol = 1e-9 * np.maximum(1.0, self.upper - self.lower)
        for prm, v, eps in zip(self.parameters, arr, tol):
            if not (prm.lower - eps <= v <= prm.upper + eps):
                raise ParameterError(f"{self.source}: {prm.name} = {v:g} {prm.unit} is outside its bounds "
                                     f"[{prm.lower:g}, {prm.upper:g}]", value=v, name=prm.name)
        return arr

    # ---- the map p -> anchors ---------------------------------------------------------------
    def _anchors(self, p):
        """(a (3 x n), b (3 x n)) of p as SX expressions."""
        n = self.base_anchors.shape[0]
        a, b = ca.SX(self.base_anchors.T), ca.SX(self.platform_anchors.T)
        value = {**self.fixed, **{name: p[i] for i, name in enumerate(self.names)}}
        if self.kind == "anchors":
            for name, v in value.items():
                side, axis = name.split(".")
                which, i = side.rsplit("_anchor_", 1)
                target = a if which == "base" else b
                target[("x", "y", "z").index(axis), int(i)] = v
            return a, b
        return (_polar(self.base_anchors, value, "base", n, self.pairs.get("base", ())),
                _polar(self.platform_anchors, value, "platform", n, self.pairs.get("platform", ())))

    @property
    def function(self) -> ca.Function:
        """``design_geometry(p) -> (base[3 x n], platform[3 x n])`` [m]."""
        p = ca.SX.sym("p", self.size)
        a, b = self._anchors(p)
        return ca.Function("design_geometry", [p], [a, b], ["p"], ["base", "platform"])

    def anchors(self, p) -> tuple[np.ndarray, np.ndarray]:
        """The base anchors (n, 3) in B and the platform anchors (n, 3) in the platform frame [m] of p."""
        a, b = self.function(self.check(p))
        return np.asarray(a).T.copy(), np.asarray(b).T.copy()

    # ---- constraints g(p) >= 0 ----------------------------------------------------------------
    def constraint_expressions(self, p) -> tuple[list, list[str]]:
        """The constraints of p (SX or MX) as expressions g >= 0, with a name for each.

        Spacing: |a_i - a_j| - d for every pair of base anchors (smoothed by
        :data:`SPACING_EPS` where they meet); room: a - lower and upper - a per coordinate of
        every base anchor. All in metres. p may be any CasADi symbol.
        """
        a, _ = self.function(p)
        g, names = [], []
        n = self.base_anchors.shape[0]
        if self.min_spacing > 0:
            for i in range(n):
                for j in range(i + 1, n):
                    d = a[:, i] - a[:, j]
                    g.append(ca.sqrt(ca.dot(d, d) + SPACING_EPS**2) - self.min_spacing)  # [m], smooth at 0
                    names.append(f"base anchors {i} and {j} at least {self.min_spacing:g} m apart")
        if self.room is not None:
            lo, hi = (np.asarray(v, float) for v in self.room)
            for i in range(n):
                for k, axis in enumerate("xyz"):
                    if np.isfinite(lo[k]):
                        g.append(a[k, i] - lo[k])
                        names.append(f"base anchor {i} {axis} >= {lo[k]:g} m (room)")
                    if np.isfinite(hi[k]):
                        g.append(hi[k] - a[k, i])
                        names.append(f"base anchor {i} {axis} <= {hi[k]:g} m (room)")
        return g, names

    def _values(self, p) -> list[tuple[float, str]]:
        """The constraint values g(p) [m] with their names."""
        g, names = self.constraint_expressions(ca.DM(self.check(p)))
        return [(float(gi), name) for gi, name in zip(g, names)]

    def violations(self, p, tol: float = 1e-9) -> list[str]:
        """The constraints p breaks (their names, with by how much), empty if none."""
        return [f"{name} (short by {-v:.3g})" for v, name in self._values(p) if v < -tol]

    def shortfall(self, p) -> float:
        """How far p is from the constraints: the sum of the shortfalls [m], 0 if it keeps them."""
        return float(sum(max(0.0, -v) for v, _ in self._values(p)))


#: [m] smoothing of the distance in the spacing constraint, sqrt(|d|^2 + eps^2), so that its
#: derivative exists where two anchors meet.
SPACING_EPS = 1e-6


def summarise(violations: list[str], most: int = 3) -> str:
    """The first ``most`` violations, and how many more, in one line."""
    head = "; ".join(violations[:most])
    return head + (f"; and {len(violations) - most} more" if len(violations) > most else "")


def _polar(anchors: np.ndarray, value: dict, side: str, n: int, pairs=()):
    """The anchors (3 x n SX) of one side of a ``circle`` design: each scaled radially by
    R / R_0, turned about z by rotation + its own angle and raised by the height (the others
    as they are)."""
    x, y, z = (anchors[:, k] for k in range(3))
    rho, phi = np.hypot(x, y), np.arctan2(y, x)
    r0 = float(np.mean(rho))
    scale = value.get(f"{side}.radius", r0) / r0 if r0 > 0 else 1.0
    turn = value.get(f"{side}.rotation_deg", 0.0) * math.pi / 180
    out = ca.SX(3, n)
    group = {i: k for k, members in enumerate(pairs) for i in members}
    for i in range(n):
        own = value.get(f"{side}.angle_{i}_deg", 0.0) + (value.get(f"{side}.pair_{group[i]}_deg", 0.0)
                                                          if i in group else 0.0)
        angle = phi[i] + turn + own * math.pi / 180
        out[0, i] = scale * rho[i] * ca.cos(angle)
        out[1, i] = scale * rho[i] * ca.sin(angle)
        out[2, i] = z[i] - value.get(f"{side}.height", 0.0)  # z points down: a height raises the anchors
    return out


def mean_radius(anchors: np.ndarray) -> float:
    """The mean distance [m] of anchors (n, 3) from the z axis: R_0 of a ``circle`` design."""
    return float(np.mean(np.hypot(anchors[:, 0], anchors[:, 1])))
