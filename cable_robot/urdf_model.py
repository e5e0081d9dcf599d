"""Load a cable-robot URDF and validate the structure the package relies on.

Conventions (README.md "Robot description", docs/model.md section 1):

- a ``world`` link and a fixed joint ``world`` -> ``base`` (rpy = (pi, 0, 0) makes z_B
  point down, so Pinocchio's default gravity is +9.81 m/s^2 along z_B);
- one serial chain of k 1-DOF joints (prismatic or revolute, 2 <= k <= 6) from
  ``base`` to ``platform``; their values, in chain order, are the generalized
  coordinates X;
- links ``base_anchor_<i>`` rigidly attached (fixed joints only) to ``base`` and
  ``platform_anchor_<i>`` rigidly attached to ``platform``, i = 0..n-1, n >= k; cable i
  joins them (anchors may coincide: two cables from one point);
- a ``payload`` link rigidly attached to ``platform``;
- the platform (with anything fixed to it) has a positive mass.

Every error names the file, the element and the fix.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .errors import RobotDescriptionError
from .files import describe, is_regular_file

#: The platform's degrees of freedom k (chain joints) this version supports.
MIN_DOF, MAX_DOF = 2, 6

_MOVING = ("prismatic", "revolute")
_ANCHOR_RE = re.compile(r"^(base|platform)_anchor_(\d+)$")


@dataclasses.dataclass(frozen=True)
class UrdfStructure:
    """What the loader found in a valid URDF.

    Attributes:
        path: The URDF file.
        name: The robot name.
        joint_names: The k chain joints base -> platform, in order (the coordinates X).
        joint_types: Their types.
        base_anchors: ``base_anchor_<i>`` link names, i = 0..n-1.
        platform_anchors: ``platform_anchor_<i>`` link names.
        base_anchor_positions: Anchor positions in the base frame [m], shape (n, 3).
        platform_anchor_positions: Anchor positions in the platform frame [m], shape (n, 3).
        platform_mass: Mass of the platform link [kg].
        joint_limits: (lower, upper) of each chain joint [m or rad], +-inf where the URDF
            gives none; a task pose must lie within them.
    """

    path: Path
    name: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    base_anchors: tuple[str, ...]
    platform_anchors: tuple[str, ...]
    base_anchor_positions: np.ndarray
    platform_anchor_positions: np.ndarray
    platform_mass: float
    joint_limits: tuple[tuple[float, float], ...] = ()

    @property
    def n_cables(self) -> int:
        """Number of cables n."""
        return len(self.base_anchors)

    @property
    def dof(self) -> int:
        """The platform's degrees of freedom k (chain joints)."""
        return len(self.joint_names)


def _err(path: Path, element: str, problem: str, fix: str) -> RobotDescriptionError:
    return RobotDescriptionError(f"{path}: {element}: {problem}. Fix: {fix}", value=element, name=str(path))


#: Numeric attributes of URDF elements: tag -> {attribute: number of values}.
_NUMERIC = {
    "origin": {"xyz": 3, "rpy": 3}, "axis": {"xyz": 3}, "mass": {"value": 1},
    "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "box": {"size": 3}, "cylinder": {"radius": 1, "length": 1}, "sphere": {"radius": 1},
}


def _check_xml(path: Path, root: ET.Element, platform_frame: str) -> None:
    """Checks yourdfpy and Pinocchio would report without the element or the fix, or not at
    all: unique link and joint names, one parent per link, one tree (:func:`_check_tree`),
    numeric attributes that parse, non-negative masses, physical inertias."""
    for tag in ("link", "joint"):
        names = [el.get("name") for el in root.findall(tag)]
        for name in dict.fromkeys(names):
            if names.count(name) > 1:
                raise _err(path, f"{tag} '{name}'", f"is defined {names.count(name)} times; {tag} names must be "
                           "unique", f"rename or remove the extra <{tag} name=\"{name}\">"
                           + (" (one base_anchor_<i> and one platform_anchor_<i> per cable i)"
                              if _ANCHOR_RE.match(str(name)) else ""))
    parents: dict[str, str] = {}
    for j in root.findall("joint"):
        child = j.find("child")
        link = child.get("link") if child is not None else None
        if link is not None and link in parents:
            raise _err(path, f"link '{link}'", f"is the child of two joints, '{parents[link]}' and '{j.get('name')}'",
                       "give every link exactly one parent joint")
        parents[str(link)] = j.get("name")
    _check_tree(path, root)
    _check_numbers(path, root, platform_frame)
    _check_inertias(path, root, platform_frame)


def _check_numbers(path: Path, root: ET.Element, platform_frame: str) -> None:
    """Numeric attributes that parse to finite numbers of the right count; masses >= 0
    (> 0 for the platform)."""
    for owner in root:
        if owner.tag not in ("link", "joint"):
            continue
        for el in owner.iter():
            for attr, count in _NUMERIC.get(el.tag, {}).items():
                text = el.get(attr)
                if text is None:
                    continue
                try:
                    values = [float(v) for v in text.split()]
                except ValueError:
                    values = []
                ok = len(values) == count and all(np.isfinite(values))
                if el.tag == "mass":
                    plat = owner.get("name") == platform_frame
                    if not (ok and (values[0] > 0 if plat else values[0] >= 0)):
                        raise _err(path, f"link '{owner.get('name')}'",
                                   f"<mass value=\"{text}\">: the mass must be a "
                                   + ("positive number" if plat else "number >= 0") + f" in kg, got '{text}'",
                                   "write the mass in kg as a number, e.g. <mass value=\"4.2\"/>")
                elif not ok:
                    what = f"{count} finite numbers" if count > 1 else "a finite number"
                    raise _err(path, f"{owner.tag} '{owner.get('name')}'",
                               f"<{el.tag} {attr}=\"{text}\">: {attr} must be {what}",
                               f"write {count} numbers separated by spaces, e.g. {attr}=\"0 0 0\"" if count > 1
                               else f"write one number, e.g. {attr}=\"1.0\"")


def _check_tree(path: Path, root: ET.Element) -> None:
    """The links and joints form one tree: no joint loops back to a link above it (a walk
    up from any link ends at the root), and there is one root.

    Every link has at most one parent joint (checked before), so a walk up from any link
    either ends at a root or comes back to a link it passed: a cycle, named by its joints.
    """
    up: dict[str, tuple[str, str]] = {}  # child link -> (parent link, joint)
    for j in root.findall("joint"):
        parent, child = j.find("parent"), j.find("child")
        if parent is not None and child is not None and parent.get("link") and child.get("link"):
            up[child.get("link")] = (parent.get("link"), str(j.get("name")))
    links = [str(el.get("name")) for el in root.findall("link")]
    done: set[str] = set()  # links whose walk reached a root
    for start in links:
        seen: list[str] = []
        cur = start
        while cur in up and cur not in done:
            if cur in seen:
                loop = seen[seen.index(cur):]
                joints = [up[link][1] for link in loop]
                raise _err(path, f"joints {joints}", f"form a loop through the links {loop + [cur]}: a robot "
                           "description must be a tree", f"give joint '{joints[0]}' a parent that is not below "
                           f"'{loop[0]}' (the chain runs world -> base -> ... -> platform)")
            seen.append(cur)
            cur = up[cur][0]
        done.update(seen)
    roots = [ln for ln in links if ln not in up]
    if len(roots) > 1:
        raise _err(path, f"links {roots}", f"are {len(roots)} separate roots: the links are not one tree",
                   f"attach each of them by a joint (only '{roots[0]}' or 'world' may have no parent joint), or "
                   "remove the unused ones")


#: Relative tolerance of the inertia checks (a thin plate meets izz = ixx + iyy to rounding).
_INERTIA_RTOL = 1e-9


def _check_inertias(path: Path, root: ET.Element, platform_frame: str) -> None:
    """Every ``<inertia>`` is a physical one: symmetric positive semi-definite (positive
    definite for the platform, which rotates), with principal moments that meet the triangle
    inequalities (each at most the sum of the other two)."""
    for link in root.findall("link"):
        inertial = link.find("inertial")
        el = inertial.find("inertia") if inertial is not None else None
        if el is None:
            if link.get("name") == platform_frame and inertial is not None:
                raise _err(path, f"link '{platform_frame}'", "its <inertial> has no <inertia>",
                           'add <inertia ixx=".." iyy=".." izz=".." ixy="0" ixz="0" iyz="0"/> in kg m^2')
            continue
        v = {k: float(el.get(k, 0.0)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        inertia = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                            [v["ixz"], v["iyz"], v["izz"]]])
        lam = np.linalg.eigvalsh(inertia)
        scale = max(float(np.max(np.abs(lam))), 1e-300)
        name = str(link.get("name"))
        text = " ".join(f'{k}="{el.get(k, "0")}"' for k in v)
        plat = name == platform_frame
        if lam[0] < -_INERTIA_RTOL * scale or (plat and not lam[0] > _INERTIA_RTOL * scale):
            raise _err(path, f"link '{name}'", f"<inertia {text}> is not positive {'definite' if plat else 'semi-definite'}"
                       f" (principal moments {np.round(lam, 12).tolist()} kg m^2)",
                       "use the inertia tensor about the link's centre of mass in kg m^2: ixx, iyy, izz > 0, e.g. "
                       "a solid box of mass m and sides a, b, c has ixx = m (b^2 + c^2) / 12")
        a, b, c = lam
        if c > a + b + _INERTIA_RTOL * scale:
            raise _err(path, f"link '{name}'", f"<inertia {text}> breaks the triangle inequality: its largest "
                       f"principal moment {c:.6g} exceeds the sum of the other two, {a + b:.6g} kg m^2, which no "
                       "mass distribution has", "check the moments (e.g. izz <= ixx + iyy)")


def _fixed_transform_to(urdf, path: Path, link: str, ancestor: str) -> np.ndarray:
    """4x4 transform ancestor <- link through fixed joints only."""
    T = np.eye(4)
    child_to_joint = {j.child: j for j in urdf.robot.joints}
    cur = link
    for _ in range(len(child_to_joint) + 1):  # bounded: a walk up passes each joint at most once
        if cur == ancestor:
            break
        joint = child_to_joint.get(cur)
        if joint is None:
            raise _err(path, f"link '{link}'", f"is not attached to '{ancestor}'",
                       f"add a fixed joint with parent '{ancestor}' and child '{link}'")
        if joint.type != "fixed":
            raise _err(path, f"joint '{joint.name}'",
                       f"'{link}' must be rigidly fixed to '{ancestor}', but joint type is '{joint.type}'",
                       "make every joint between them type=\"fixed\"")
        origin = joint.origin if joint.origin is not None else np.eye(4)
        T = origin @ T
        cur = joint.parent
    else:
        raise _err(path, f"link '{link}'", f"its joints loop without reaching '{ancestor}'",
                   "make the links one tree (every link one parent joint, no loops)")
    return T


def load_urdf(path: str | Path, *, base_frame: str = "base", platform_frame: str = "platform",
              payload_frame: str = "payload") -> UrdfStructure:
    """Parse and validate a cable-robot URDF.

    Args:
        path: URDF file.
        base_frame: Name of the base link.
        platform_frame: Name of the platform link.
        payload_frame: Name of the payload link.

    Returns:
        The validated :class:`UrdfStructure`.

    Raises:
        RobotDescriptionError: The file is missing, malformed, or breaks a convention.
    """
    import yourdfpy

    path = Path(path)
    if not is_regular_file(path):
        raise RobotDescriptionError(f"URDF file {path} {describe(path)}; pass the path of a .urdf file",
                                    value=str(path), name="urdf")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise _err(path, "XML", f"malformed ({exc})", "repair the XML syntax at that line") from exc
    _check_xml(path, root, platform_frame)
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                      build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as exc:
        raise _err(path, "robot", f"yourdfpy cannot read it ({type(exc).__name__}: {exc})",
                   "check that every <link>, <joint>, <parent> and <child> has a name/link attribute") from exc
    links = set(urdf.link_map)
    for j in urdf.robot.joints:
        for role, ln in (("parent", j.parent), ("child", j.child)):
            if ln not in links:
                raise _err(path, f"joint '{j.name}'", f"its {role} link '{ln}' is not defined",
                           f"add <link name=\"{ln}\"/> or correct the {role} link name")
    for name, role in ((base_frame, "base"), (platform_frame, "platform"), (payload_frame, "payload")):
        if name not in links:
            raise _err(path, f"link '{name}'", f"the {role} link is missing",
                       f"add a <link name=\"{name}\"/> (see README.md, Robot description)")

    child_to_joint = {j.child: j for j in urdf.robot.joints}
    base_joint = child_to_joint.get(base_frame)
    if base_joint is None or base_joint.type != "fixed":
        raise _err(path, f"link '{base_frame}'", "must hang from 'world' by a fixed joint",
                   f"add <joint type=\"fixed\"> with parent 'world', child '{base_frame}', rpy=\"3.14159 0 0\"")

    # Gravity (-z of the root link, Pinocchio's default) must be +z of the base (docs/model.md section 1).
    roots = sorted(links - {j.child for j in urdf.robot.joints})
    if len(roots) == 1:
        g_base = _fixed_transform_to(urdf, path, base_frame, roots[0])[:3, :3].T @ np.array([0.0, 0.0, -1.0])
        if not np.allclose(g_base, [0.0, 0.0, 1.0], atol=1e-6):
            raise _err(path, f"joint '{base_joint.name}'",
                       f"gravity must point along +z of '{base_frame}' (z down, docs/model.md section 1), "
                       f"but it points along {np.round(g_base, 6).tolist()}",
                       'give the world -> base joint <origin rpy="3.141592653589793 0 0"/>')

    # Walk the chain platform -> base.
    chain = []
    cur = platform_frame
    for _ in range(len(child_to_joint) + 1):  # bounded: a walk up passes each joint at most once
        if cur == base_frame:
            break
        joint = child_to_joint.get(cur)
        if joint is None:
            raise _err(path, f"link '{platform_frame}'", f"is not connected to '{base_frame}'",
                       f"connect base -> platform by a serial chain of {MIN_DOF} to {MAX_DOF} 1-DOF joints")
        if joint.type not in _MOVING + ("fixed",):
            raise _err(path, f"joint '{joint.name}'", f"type '{joint.type}' is not supported in the chain",
                       "use prismatic or revolute joints (a continuous joint has two configuration "
                       "variables in Pinocchio; give it type=\"revolute\" with wide limits)")
        if joint.type != "fixed":
            chain.append(joint)
        cur = joint.parent
    else:
        raise _err(path, f"link '{platform_frame}'", f"its joints loop without reaching '{base_frame}'",
                   "make the links one tree (every link one parent joint, no loops)")
    chain.reverse()
    for j in chain:
        lim = j.limit
        missing = ("<limit>" if lim is None else
                   " and ".join(f"its {k}" for k in ("effort", "velocity") if getattr(lim, k, None) is None))
        if missing:
            raise _err(path, f"joint '{j.name}'", f"a {j.type} joint needs {missing}: the URDF format requires "
                       "it, and Pinocchio refuses the file without",
                       'give it <limit lower="-5" upper="5" effort="0" velocity="0"/> (lower and upper bound '
                       "the task poses)")
        axis = None if j.axis is None else np.asarray(j.axis, dtype=float).tolist()
        if axis is None or not np.linalg.norm(axis) > 1e-9:
            raise _err(path, f"joint '{j.name}'", f"its axis {axis} is zero",
                       "give it a unit <axis xyz=...>, e.g. \"1 0 0\"")
    moving = [j for j in urdf.robot.joints if j.type not in ("fixed",)]
    extra = sorted({j.name for j in moving} - {j.name for j in chain})
    if extra:
        raise _err(path, f"joints {extra}", "move but are not on the base -> platform chain",
                   "make them fixed or remove them; only the platform moves")
    if not MIN_DOF <= len(chain) <= MAX_DOF:
        raise _err(path, f"chain {base_frame} -> {platform_frame}",
                   f"has {len(chain)} moving joints ({[j.name for j in chain]})",
                   f"use {MIN_DOF} to {MAX_DOF} 1-DOF joints, e.g. six: prismatic x, y, z then revolute z, y, x; "
                   "three for a point mass: prismatic x, y, z")

    found: dict[str, dict[int, str]] = {"base": {}, "platform": {}}
    for ln in links:
        m = _ANCHOR_RE.match(ln)
        if m:
            found[m.group(1)][int(m.group(2))] = ln
    nb = len(found["base"])
    for side, other in (("base", "platform"), ("platform", "base")):
        missing = sorted(set(found[other]) - set(found[side]))
        if missing:
            raise _err(path, f"link '{side}_anchor_{missing[0]}'",
                       f"is missing: cable {missing[0]} has a {other} anchor but no {side} anchor",
                       f"add a link '{side}_anchor_{missing[0]}' fixed to '{side}'")
    if nb == 0:
        raise _err(path, "anchors", "no base_anchor_<i> / platform_anchor_<i> links found",
                   "add one pair of anchor links per cable (README.md, Robot description)")
    idx = sorted(found["base"])
    if idx != list(range(nb)):
        raise _err(path, "anchors", f"cable indices must be 0..{nb - 1} without gaps, found {idx}",
                   "renumber the anchor links consecutively from 0")
    if nb < len(chain):
        raise _err(path, "anchors", f"defines {nb} cables for a platform of {len(chain)} degrees of freedom "
                   f"(chain joints {[j.name for j in chain]})",
                   f"give it at least {len(chain)} cables (n >= k: fewer cables cannot hold every pose), or "
                   "fewer chain joints")

    base_names = tuple(found["base"][i] for i in range(nb))
    plat_names = tuple(found["platform"][i] for i in range(nb))
    a = np.array([_fixed_transform_to(urdf, path, ln, base_frame)[:3, 3] for ln in base_names])
    c = np.array([_fixed_transform_to(urdf, path, ln, platform_frame)[:3, 3] for ln in plat_names])
    _fixed_transform_to(urdf, path, payload_frame, platform_frame)

    plat = urdf.link_map[platform_frame]
    mass = float(plat.inertial.mass) if plat.inertial is not None and plat.inertial.mass is not None else 0.0
    if not mass > 0:
        raise _err(path, f"link '{platform_frame}'", f"mass is {mass}",
                   "give the platform an <inertial> with a positive <mass value=...>")
    limits = tuple(_limits(j) for j in chain)
    for j, (lo, hi) in zip(chain, limits):
        if not lo <= hi:
            raise _err(path, f"joint '{j.name}'", f"<limit lower=\"{lo}\" upper=\"{hi}\">: lower is above upper",
                       "swap them or correct the limits")
    return UrdfStructure(path=path, name=urdf.robot.name, joint_names=tuple(j.name for j in chain),
                         joint_types=tuple(j.type for j in chain), base_anchors=base_names,
                         platform_anchors=plat_names, base_anchor_positions=a,
                         platform_anchor_positions=c, platform_mass=mass, joint_limits=limits)


def _limits(joint) -> tuple[float, float]:
    """(lower, upper) of a chain joint, +-inf where the URDF gives no limit."""
    lim = joint.limit
    lo = -np.inf if lim is None or lim.lower is None else float(lim.lower)
    hi = np.inf if lim is None or lim.upper is None else float(lim.upper)
    return lo, hi
