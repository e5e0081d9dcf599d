"""The points of a design sweep: robot files, drive stiffness, move duration and boundary.

A :class:`SweepPoint` is one DLCC to find: one robot (a :class:`~cable_robot.app.robot_spec.RobotSpec`,
which carries the robot's file contents so that a worker without the driver's filesystem
can still load it), one drive model (rigid, or flexible with stiffness K), one move duration tf
and one capacity definition. :func:`grid` is the Cartesian product the ``sweep`` command
asks for. A point's :attr:`~SweepPoint.key` names it in the result table, so that a
rerun can skip the points already done; it holds the robot's content hash, so editing a
robot file makes new points.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Iterable, Sequence

from ...errors import ParameterError
from ...names import boundary as _boundary
from ..robot_spec import RobotSpec

__all__ = ["RIGID", "RobotSpec", "SweepPoint", "grid", "parse_boundaries", "parse_durations", "parse_stiffnesses"]

#: The word for the rigid drive model in a stiffness list (``--stiffness 5,20,rigid``).
RIGID = "rigid"


@dataclasses.dataclass(frozen=True)
class SweepPoint:
    """One DLCC of a sweep.

    Attributes:
        robot: The robot.
        stiffness: K [N m/rad] of the flexible drives, or None for the rigid model.
        tf: Move duration [s] (replaces the task's).
        boundary: ``rest`` or ``hold`` (docs/model.md section 5).
        goal: The goal pose X(tf) [m, rad] (replaces the task's; None: the task's), as for
            the capacity maps of ``cable-robot workspace``.
        start: The start pose X(0) [m, rad] (replaces the task's; None: the task's).
    """

    robot: RobotSpec
    stiffness: float | None
    tf: float
    boundary: str
    goal: tuple[float, ...] | None = None
    start: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "boundary", _boundary(self.boundary).value)
        for name in ("goal", "start"):
            value = getattr(self, name)
            if value is None:
                continue
            try:
                pose = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                pose = ()
            if not pose or not all(math.isfinite(v) for v in pose):
                raise ParameterError(f"{name} must be a pose of finite numbers [m, rad] or None, got {value!r}",
                                     value=value, name=name)
            object.__setattr__(self, name, pose)
        if self.stiffness is not None and not (math.isfinite(self.stiffness) and self.stiffness > 0):
            raise ParameterError(f"stiffness must be > 0 N m/rad or None (rigid), got {self.stiffness}",
                                 value=self.stiffness, name="stiffness")
        if not (math.isfinite(self.tf) and self.tf > 0):
            raise ParameterError(f"tf must be a positive duration [s], got {self.tf}", value=self.tf, name="tf")

    @property
    def kind(self) -> str:
        """``rigid`` or ``flexible``."""
        return "rigid" if self.stiffness is None else "flexible"

    def stiff(self, robot) -> bool:
        """Whether this point's drive is stiff on ``robot`` (docs/model.md §4.2: its mode swings
        more than about 32 times in the move), so that its direct NLP runs in spring coordinates."""
        if self.stiffness is None:
            return False
        from ...solvers.drive_mode import drive_mode

        return drive_mode("flexible", self.stiffness, robot.drives.array("motor_inertia"), self.tf, None).stiff

    @property
    def model(self) -> str:
        """The model's label: ``rigid`` or ``K=<K>``."""
        return RIGID if self.stiffness is None else f"K={self.stiffness:.12g}"

    @property
    def key(self) -> str:
        """``<robot ident>/<model>/tf=<tf>/<boundary>``, then ``/start=<x>,<y>,...`` and
        ``/goal=<x>,<y>,...`` where given: the point's name in the table."""
        key = f"{self.robot.ident}/{self.model}/tf={self.tf:.12g}/{self.boundary}"
        for name in ("start", "goal"):
            pose = getattr(self, name)
            if pose is not None:
                key += f"/{name}=" + ",".join(f"{v:.12g}" for v in pose)
        return key

    @property
    def slug(self) -> str:
        """The key as a file name."""
        return re.sub(r"[^A-Za-z0-9_.\-]+", "_", self.key.replace("/", "__"))

    @property
    def cost_rank(self) -> float:
        """Larger for the points expected to take longest (soft drives, then `rest`), so
        that they start first and the workers finish together."""
        soft = 0.0 if self.stiffness is None else 1.0 + 100.0 / (1.0 + self.stiffness)
        return soft + (0.5 if self.boundary == "rest" else 0.0) + 0.1 * self.tf


def parse_stiffnesses(text: str) -> tuple[float | None, ...]:
    """``"2,5,rigid"`` -> ``(2.0, 5.0, None)``.

    Args:
        text: Comma-separated K [N m/rad], or ``rigid`` for the rigid model.

    Returns:
        The values, each once, in order (None for rigid).

    Raises:
        ParameterError: An entry is neither ``rigid`` nor a number > 0.
    """
    out: list[float | None] = []
    for item in _items(text, "stiffness"):
        if item.lower() == RIGID:
            out.append(None)
            continue
        k = _number(item, "stiffness", "[N m/rad]")
        out.append(k)
    return tuple(dict.fromkeys(out))


#: Durations a range ``start:stop:step`` may expand to at most.
MAX_RANGE_POINTS = 200


def parse_durations(text: str) -> tuple[float, ...]:
    """``"0.5,1,2"`` -> ``(0.5, 1.0, 2.0)`` [s]; an entry ``start:stop:step`` is the range from
    start to stop (included) in steps, e.g. ``"0.5:2:0.25"`` -> 0.5, 0.75, ..., 2.0.

    Args:
        text: Comma-separated move durations or ranges [s].

    Returns:
        The durations, each once, in order (rounded to 1e-9 s, so that a range's steps
        meet the same values as written ones).

    Raises:
        ParameterError: An entry is not a number > 0, or a range is not start < stop with a
            step > 0 and at most :data:`MAX_RANGE_POINTS` values.
    """
    out = []
    for item in _items(text, "tf"):
        if ":" not in item:
            out.append(_number(item, "tf", "[s]"))
            continue
        parts = item.split(":")
        if len(parts) != 3:
            raise ParameterError(f"--tf: a range is start:stop:step, e.g. 0.5:2:0.25 [s], got {item!r}", value=item,
                                 name="tf")
        a, b, h = (_number(v, "tf", "[s]") for v in parts)
        count = math.floor((b - a) / h + 1e-9) + 1
        if not b > a or count > MAX_RANGE_POINTS:
            raise ParameterError(f"--tf: the range {item!r} needs start < stop and at most {MAX_RANGE_POINTS} "
                                 f"steps (it has {max(count, 0)})", value=item, name="tf")
        out.extend(a + i * h for i in range(count))
    return tuple(dict.fromkeys(round(v, 9) for v in out))


def parse_boundaries(text: str) -> tuple[str, ...]:
    """``"rest,hold"`` -> ``("rest", "hold")``; ``"both"`` is both (case does not matter).

    Args:
        text: Comma-separated boundary names.

    Returns:
        The names, each once, in order.

    Raises:
        ParameterError: An entry is not ``rest``, ``hold`` or ``both``.
    """
    out: list[str] = []
    for item in _items(text, "boundary"):
        item = item.lower()
        if item not in ("rest", "hold", "both"):
            raise ParameterError(f"--boundary takes 'rest', 'hold' or 'both', comma-separated; got {item!r} in {text!r}",
                                 value=item, name="--boundary")
        out += ["rest", "hold"] if item == "both" else [_boundary(item).value]
    return tuple(dict.fromkeys(out))


def _items(text: str, what: str) -> list[str]:
    items = [s.strip() for s in str(text).split(",")]
    if not items or any(not s for s in items):
        raise ParameterError(f"--{what} must be a comma-separated list without empty entries, got {text!r}",
                             value=text, name=what)
    return items


def _number(item: str, what: str, unit: str) -> float:
    try:
        v = float(item)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        extra = " or 'rigid'" if what == "stiffness" else ""
        raise ParameterError(f"--{what}: each entry must be a number > 0 {unit}{extra}, got {item!r}",
                             value=item, name=what)
    return v


def grid(robots: Sequence[RobotSpec], stiffnesses: Iterable[float | None], durations: Iterable[float] | None,
         boundaries: Iterable[str], goals: Iterable[Sequence[float]] | None = None,
         start: Sequence[float] | None = None) -> tuple[SweepPoint, ...]:
    """The Cartesian product robots x stiffnesses x durations x boundaries (x goals), in that order.

    Args:
        robots: The geometries.
        stiffnesses: K [N m/rad] of the flexible model, None for the rigid one.
        durations: Move durations tf [s]; None: each robot's own task duration.
        boundaries: ``rest`` and/or ``hold``.
        goals: Goal poses [m, rad]; None: each robot's own task goal.
        start: The start pose of every point [m, rad]; None: each robot's own task start.

    Returns:
        The points.

    Raises:
        ParameterError: An axis is empty, or a robot (name and contents) is given twice.
    """
    axes = {"robot": list(robots), "stiffness": list(stiffnesses), "tf": [None] if durations is None else list(durations),
            "boundary": list(boundaries), "goal": [None] if goals is None else [tuple(g) for g in goals]}
    for name, values in axes.items():
        if not values:
            raise ParameterError(f"the sweep's {name} axis is empty; give at least one value", value=values,
                                 name=name)
    idents = [r.ident for r in axes["robot"]]
    dup = sorted({i for i in idents if idents.count(i) > 1})
    if dup:
        raise ParameterError(f"--robot names the same robot twice ({', '.join(dup)}); give each geometry once",
                             value=dup, name="robot")
    start = None if start is None else tuple(start)
    return tuple(SweepPoint(r, k, r.tf if tf is None else tf, b, g, start) for r in axes["robot"] for k in axes["stiffness"]
                 for tf in axes["tf"] for b in axes["boundary"] for g in axes["goal"])
