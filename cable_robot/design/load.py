"""Read a design space from its TOML file (docs/design.md "The design file").

The file sits beside the robot it varies::

    robot = "default_robot.toml"      # relative to this file
    kind = "circle"                   # or "anchors"

    [base]                            # circle: polar coordinates about z_B
    radius = [0.8, 1.2]               # [m] bounds of R; one number fixes it
    rotation_deg = [-60, 60]          # one turn of every base anchor [deg]
    angles_deg = [-30, 30]            # each anchor's own turn; angle_<i>_deg gives one anchor's (it wins)
    height = [-0.2, 0.3]              # [m] raises the anchors (z_B points down)
    pairs = [[0, 1], [2, 3], [4, 5]]  # groups of anchors that turn together,
    pair_angles_deg = [-40, 40]       # by pair_<k>_deg each (or give one pair's)

    [platform]
    radius = [0.25, 0.4]

    [anchors.base_anchor_0]           # anchors: a coordinate's bounds [m]
    x = [-1.2, 1.2]

    [constraints]
    min_spacing = 0.1                 # [m] between two base anchors
    end_tension = 5.0                 # [N] above T_min at the end poses, at the task's payload
    room = { lower = [-1.5, -1.5, -0.5], upper = [1.5, 1.5, 0.5] }   # [m] in B

    [objective]
    combine = "weighted"              # or "worst"

    [[moves]]                         # default: the robot's task
    x0 = [-0.1, -0.1, 1.5, 0, 0, 0]
    xf = [0.1, 0.1, 1.8, 0, 0, 0]
    tf = 1.0
    weight = 1.0

Every error names the file, the key, the value and the fix.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from ..errors import ParameterError, RobotDescriptionError
from .space import DesignSpace, Move, Parameter, mean_radius

_TOP = {"robot", "kind", "base", "platform", "anchors", "constraints", "objective", "moves"}
_CIRCLE = {"radius", "rotation_deg", "angles_deg", "height", "pairs", "pair_angles_deg"}


def read_design_file(path: str | Path) -> tuple[dict, Path]:
    """The design file's table and the robot file it names (absolute).

    Raises:
        RobotDescriptionError: The file is missing, not TOML, or names no robot file that exists.
    """
    path = Path(path)
    if not path.is_file():
        raise RobotDescriptionError(f"design file {path} does not exist; give a TOML design space "
                                    "(docs/design.md)", value=str(path), name="design")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RobotDescriptionError(f"{path} is not valid TOML: {exc}", value=str(path), name="design") from exc
    unknown = sorted(set(data) - _TOP)
    if unknown:
        raise RobotDescriptionError(f"{path}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(sorted(_TOP))}",
                                    value=unknown, name="design")
    robot = data.get("robot")
    if not isinstance(robot, str):
        raise RobotDescriptionError(f"{path}: robot = \"<robot TOML, relative to this file>\" is required, got "
                                    f"{robot!r}", value=robot, name="robot")
    robot_path = (path.parent / robot).resolve()
    if not robot_path.is_file():
        raise RobotDescriptionError(f"{path}: robot = {robot!r}: {robot_path} does not exist", value=robot,
                                    name="robot")
    return data, robot_path


def _bounds(value, where: str, unit: str) -> tuple[float, float] | float:
    """A ``[lower, upper]`` pair (free) or one number (fixed)."""
    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if number(value):
        return float(value)
    if isinstance(value, list) and len(value) == 2 and all(number(v) for v in value) and value[0] < value[1]:
        return float(value[0]), float(value[1])
    raise ParameterError(f"{where} must be [lower, upper] {unit} with lower < upper (free) or one number (fixed), "
                         f"got {value!r}", value=value, name=where)


def design_space(data: dict, robot, source: str = "design space") -> DesignSpace:
    """The :class:`DesignSpace` of a design table (:func:`read_design_file`) for a loaded robot.

    Args:
        data: The design file's table.
        robot: The robot it varies (its anchors are the fixed values and the start).
        source: The file's name, for messages.

    Raises:
        ParameterError: A bad kind, bound, parameter name, move or constraint.
    """
    kind = data.get("kind", "circle")
    a0 = np.asarray(robot.structure.base_anchor_positions, float)
    b0 = np.asarray(robot.structure.platform_anchor_positions, float)
    n = robot.n
    params, fixed, pairs = [], {}, {}

    def add(name, value, initial, unit, where):
        b = _bounds(value, where, f"[{unit}]")
        if isinstance(b, float):
            fixed[name] = b
        else:
            params.append(Parameter(name, b[0], b[1], initial, unit))

    if kind == "circle":
        if "anchors" in data:
            raise ParameterError(f"{source}: [anchors] belongs to kind = \"anchors\"; this file has kind = "
                                 "\"circle\"", value="anchors", name="kind")
        for side, anchors in (("base", a0), ("platform", b0)):
            table = data.get(side, {})
            if not isinstance(table, dict):
                raise ParameterError(f"{source}: [{side}] must be a table", value=table, name=side)
            keys = set(table)
            angle_keys = {k for k in keys if k.startswith("angle_") and k.endswith("_deg")}
            pair_keys = {k for k in keys if k.startswith("pair_") and k.endswith("_deg") and k != "pair_angles_deg"}
            unknown = sorted(keys - _CIRCLE - angle_keys - pair_keys)
            if unknown:
                raise ParameterError(f"{source}: [{side}] unknown key(s) {', '.join(unknown)}; valid: radius, "
                                     "rotation_deg, angles_deg, angle_<i>_deg, height, pairs, pair_angles_deg, "
                                     "pair_<k>_deg", value=unknown, name=side)
            if "radius" in table:
                where = f"{source}: [{side}] radius"
                b = _bounds(table["radius"], where, "[m]")
                if min(b if isinstance(b, tuple) else (b,)) <= 0:
                    raise ParameterError(f"{where} must be > 0 m (the circle's radius), got {table['radius']!r}",
                                         value=table["radius"], name="radius")
                add(f"{side}.radius", table["radius"], mean_radius(anchors), "m", where)
            if "rotation_deg" in table:
                add(f"{side}.rotation_deg", table["rotation_deg"], 0.0, "deg", f"{source}: [{side}] rotation_deg")
            if "height" in table:
                add(f"{side}.height", table["height"], 0.0, "m", f"{source}: [{side}] height")
            per = {}
            if "angles_deg" in table:
                per = {i: table["angles_deg"] for i in range(n)}
            for k in sorted(angle_keys):
                i = k[len("angle_"):-len("_deg")]
                if not (i.isdigit() and int(i) < n):
                    raise ParameterError(f"{source}: [{side}] {k}: the robot has anchors 0..{n - 1}", value=k, name=k)
                per[int(i)] = table[k]
            for i in sorted(per):
                add(f"{side}.angle_{i}_deg", per[i], 0.0, "deg", f"{source}: [{side}] angle_{i}_deg")
            groups = _groups(table.get("pairs"), n, f"{source}: [{side}] pairs") if "pairs" in table else ()
            if (pair_keys or "pair_angles_deg" in table) and not groups:
                raise ParameterError(f"{source}: [{side}] pair angles need pairs = [[0, 1], [2, 3], ...] (the anchors "
                                     "each pair turns together)", value=sorted(pair_keys), name="pairs")
            if groups:
                pairs[side] = groups
            per = {k: table["pair_angles_deg"] for k in range(len(groups))} if "pair_angles_deg" in table else {}
            for key in sorted(pair_keys):
                k = key[len("pair_"):-len("_deg")]
                if not (k.isdigit() and int(k) < len(groups)):
                    raise ParameterError(f"{source}: [{side}] {key}: there are pairs 0..{len(groups) - 1}", value=key,
                                         name=key)
                per[int(k)] = table[key]
            for k in sorted(per):
                add(f"{side}.pair_{k}_deg", per[k], 0.0, "deg", f"{source}: [{side}] pair_{k}_deg")
    elif kind == "anchors":
        for side in ("base", "platform"):
            if side in data:
                raise ParameterError(f"{source}: [{side}] belongs to kind = \"circle\"; for kind = \"anchors\" give "
                                     f"[anchors.{side}_anchor_<i>] x/y/z bounds", value=side, name="kind")
        table = data.get("anchors", {})
        for link in sorted(table):
            side, _, i = link.rpartition("_anchor_")
            if side not in ("base", "platform") or not i.isdigit() or int(i) >= n or not isinstance(table[link], dict):
                raise ParameterError(f"{source}: [anchors.{link}]: name base_anchor_<i> or platform_anchor_<i> with "
                                     f"i in 0..{n - 1}, as a table of x/y/z bounds", value=link, name="anchors")
            start = (a0 if side == "base" else b0)[int(i)]
            for axis, value in table[link].items():
                if axis not in ("x", "y", "z"):
                    raise ParameterError(f"{source}: [anchors.{link}] {axis}: the coordinates are x, y and z",
                                         value=axis, name="anchors")
                add(f"{link}.{axis}", value, float(start["xyz".index(axis)]), "m", f"{source}: [anchors.{link}] {axis}")
    else:
        raise ParameterError(f"{source}: kind must be \"circle\" or \"anchors\", got {kind!r}", value=kind,
                             name="kind")

    cons = data.get("constraints", {})
    unknown = sorted(set(cons) - {"min_spacing", "room", "end_tension"})
    if unknown:
        raise ParameterError(f"{source}: [constraints] unknown key(s) {', '.join(unknown)}; valid: min_spacing, room, "
                             "end_tension",
                             value=unknown, name="constraints")
    spacing = cons.get("min_spacing", 0.0)
    if isinstance(spacing, bool) or not isinstance(spacing, (int, float)):
        raise ParameterError(f"{source}: [constraints] min_spacing must be a distance [m], got {spacing!r}",
                             value=spacing, name="min_spacing")
    end_tension = cons.get("end_tension", 0.0)
    if isinstance(end_tension, bool) or not isinstance(end_tension, (int, float)) or not end_tension >= 0:
        raise ParameterError(f"{source}: [constraints] end_tension must be a tension >= 0 [N], got {end_tension!r}",
                             value=end_tension, name="end_tension")
    room = cons.get("room")
    if room is not None:
        try:
            lo, hi = (tuple(float(v) for v in room[k]) for k in ("lower", "upper"))
            ok = len(lo) == len(hi) == 3 and all(a < b for a, b in zip(lo, hi))
        except (KeyError, TypeError, ValueError):
            ok = False
        if not ok:
            raise ParameterError(f"{source}: [constraints] room must be {{ lower = [x, y, z], upper = [x, y, z] }} "
                                 f"[m] with lower < upper, got {room!r}", value=room, name="room")
        room = (lo, hi)
    objective = data.get("objective", {})
    unknown = sorted(set(objective) - {"combine"})
    if unknown:
        raise ParameterError(f"{source}: [objective] unknown key(s) {', '.join(unknown)}; valid: combine",
                             value=unknown, name="objective")
    return DesignSpace(kind=kind, parameters=tuple(params), base_anchors=a0, platform_anchors=b0,
                       moves=_moves(data.get("moves"), robot, source), combine=objective.get("combine", "weighted"),
                       min_spacing=float(spacing), end_tension=float(end_tension), room=room, fixed=fixed, pairs=pairs,
                       source=source)


def _groups(value, n: int, where: str) -> tuple[tuple[int, ...], ...]:
    """``pairs = [[0, 1], [2, 3], ...]``: groups of anchor indices, each anchor in one group at most."""
    ok = isinstance(value, list) and value and all(
        isinstance(g, list) and g and all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < n for i in g)
        for g in value)
    flat = [i for g in value for i in g] if ok else []
    if not ok or len(flat) != len(set(flat)):
        raise ParameterError(f"{where} must be a list of groups of anchor indices 0..{n - 1}, each anchor in one "
                             f"group at most, e.g. [[0, 1], [2, 3], [4, 5]]; got {value!r}", value=value, name="pairs")
    return tuple(tuple(g) for g in value)


def _moves(value, robot, source: str) -> tuple[Move, ...]:
    """The ``[[moves]]`` (default: the robot's task)."""
    task = robot.task
    if value is None:
        return (Move(tuple(task.x0), tuple(task.xf), float(task.tf)),)
    if not isinstance(value, list) or not value:
        raise ParameterError(f"{source}: [[moves]] must be a list of tables with x0, xf, tf (and weight)",
                             value=value, name="moves")
    k = len(task.x0)
    out = []
    for j, m in enumerate(value):
        where = f"{source}: move {j + 1}"
        unknown = sorted(set(m) - {"x0", "xf", "tf", "weight"}) if isinstance(m, dict) else ["(not a table)"]
        if unknown:
            raise ParameterError(f"{where}: unknown key(s) {', '.join(unknown)}; valid: x0, xf, tf, weight",
                                 value=m, name="moves")
        try:
            x0 = tuple(float(v) for v in m.get("x0", task.x0))
            xf = tuple(float(v) for v in m.get("xf", task.xf))
            tf, weight = float(m.get("tf", task.tf)), float(m.get("weight", 1.0))
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"{where}: x0 and xf are poses of {k} numbers, tf and weight numbers ({exc})",
                                 value=m, name="moves") from exc
        if len(x0) != k or len(xf) != k or not all(math.isfinite(v) for v in (*x0, *xf)):
            raise ParameterError(f"{where}: x0 and xf must be poses of {k} finite numbers [m, rad]", value=m,
                                 name="moves")
        if not (math.isfinite(tf) and tf > 0 and math.isfinite(weight) and weight > 0):
            raise ParameterError(f"{where}: tf [s] and weight must be > 0, got tf = {tf}, weight = {weight}",
                                 value=m, name="moves")
        out.append(Move(x0, xf, tf, weight))
    return tuple(out)

