#!/usr/bin/env python3
"""Generate the bundled robot URDFs reproducibly from their parameters.

Run ``python tools/generate_robots.py`` from the repository root; it rewrites
``urdf/default_robot.urdf`` (docs/model.md section 7, paper Table 2),
``urdf/wide_robot.urdf`` (a second, clearly different geometry),
``urdf/eight_cable_robot.urdf`` (8 cables on a 6-DOF box platform, redundant, in the
manner of CoGiRo; docs/robots.md) and ``urdf/point_mass_robot.urdf`` (4 cables on a
3-DOF point mass, Skycam-like; docs/robots.md). The files are committed; ``tests/test_config.py`` checks that they match this script
(``--check``). ``--dir DIR`` works on another directory. This is a maintainer's tool,
not part of the installed package.

URDF conventions (README.md, "Robot description"):
- ``world`` -> ``base`` fixed joint with rpy = (pi, 0, 0): the base frame B has z down.
- One serial chain ``base`` -> prismatic x, y, z -> revolute z, y, x -> ``platform``
  through massless links; its joint values are X = [x, y, z, psi, theta, phi]. The
  point mass has the three prismatic joints only, X = [x, y, z].
- Links ``base_anchor_<i>`` fixed to ``base`` and ``platform_anchor_<i>`` fixed to
  ``platform``: cable i joins the two.
- A ``payload`` link fixed to the platform, where the point payload sits.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"


@dataclasses.dataclass(frozen=True)
class PlateRobot:
    """Parameters of an octahedral (RoboCrane-like) robot with a triangular plate.

    Attributes:
        name: Robot name.
        base_radius: Radius of the circle of anchor-pair centres [m].
        pair_half_gap: Half the distance a between the two anchors of a pair [m].
        pair_angles_deg: Angles of the pair centres on the base circle [deg].
        half_side: Half side b of the equilateral plate [m].
        thickness: Plate thickness t [m].
        density: Plate density rho [kg/m^3].
        vertex_angles_deg: Angles of the plate vertices [deg].
    """

    name: str
    base_radius: float = 1.0
    pair_half_gap: float = 0.3
    pair_angles_deg: tuple[float, float, float] = (90.0, 210.0, 330.0)
    half_side: float = 0.3
    thickness: float = 0.01
    density: float = 2700.0
    vertex_angles_deg: tuple[float, float, float] = (30.0, 150.0, 270.0)

    @property
    def mass(self) -> float:
        """Plate mass rho sqrt(3) b^2 t [kg] (paper Table 2)."""
        b, t, rho = self.half_side, self.thickness, self.density
        return rho * math.sqrt(3.0) * b**2 * t

    @property
    def inertia(self) -> tuple[float, float, float]:
        """(Ixx, Iyy, Izz) [kg m^2] of the plate about its centroid (paper Table 2)."""
        b, t, rho = self.half_side, self.thickness, self.density
        ixx = rho * b**4 * t / (2 * math.sqrt(3)) + rho * b**2 * t**3 / (4 * math.sqrt(3))
        return ixx, ixx, rho * b**4 * t / math.sqrt(3)

    def vertices(self) -> list[tuple[float, float, float]]:
        """Plate vertices in the platform frame, on the circle of radius 2b/sqrt(3) [m]."""
        rad = 2 * self.half_side / math.sqrt(3)
        return [(rad * math.cos(math.radians(a)), rad * math.sin(math.radians(a)), 0.0)
                for a in self.vertex_angles_deg]

    def base_anchors(self) -> list[tuple[float, float, float]]:
        """Base anchors, two per pair, along the tangent of the base circle [m]."""
        out = []
        for ang in self.pair_angles_deg:
            th = math.radians(ang)
            cx, cy = self.base_radius * math.cos(th), self.base_radius * math.sin(th)
            tx, ty = -math.sin(th), math.cos(th)
            for s in (-1.0, 1.0):
                out.append((cx + s * self.pair_half_gap * tx, cy + s * self.pair_half_gap * ty, 0.0))
        return out

    def cables(self) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """(base anchor, platform anchor) per cable: each anchor goes to the nearest vertex."""
        verts = self.vertices()
        pairs = []
        for a in self.base_anchors():
            v = min(verts, key=lambda c: math.dist(a[:2], c[:2]))
            pairs.append((a, v))
        counts = [sum(1 for _, v in pairs if v == c) for c in verts]
        if counts != [2, 2, 2]:
            raise ValueError(f"{self.name}: each vertex must carry two cables, got {counts}")
        return pairs


@dataclasses.dataclass(frozen=True)
class BoxRobot:
    """An eight-cable suspended robot: a square frame with two anchors at each corner and a
    box-shaped platform, each corner's two cables crossing to the two neighbouring platform
    corners, one on the top face and one on the bottom face (docs/robots.md).

    Attributes:
        name: Robot name.
        half_span: Half side A of the square of frame corners, at z = 0 [m].
        gap: Distance of each anchor from its frame corner, along the frame's edge [m].
        half_width: Half side of the platform's square cross-section [m].
        half_height: Half height of the platform box [m].
        mass: Platform mass [kg] (a frame of struts, lighter than a solid box).
    """

    name: str
    half_span: float = 1.0
    gap: float = 0.1
    half_width: float = 0.2
    half_height: float = 0.05
    mass: float = 5.0

    @property
    def inertia(self) -> tuple[float, float, float]:
        """(Ixx, Iyy, Izz) [kg m^2] of a uniform box of the platform's mass and size."""
        w, h, m = 2 * self.half_width, 2 * self.half_height, self.mass
        ixx = m * (w**2 + h**2) / 12
        return ixx, ixx, m * (2 * w**2) / 12

    def cables(self) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """(base anchor, platform anchor) per cable, two per frame corner, the corners in turn
        by quarter turns about z."""
        A, g, b, h = self.half_span, self.gap, self.half_width, self.half_height
        first = [((A - g, A, 0.0), (-b, b, h)), ((A, A - g, 0.0), (b, -b, -h))]
        out = []
        for quarter in range(4):
            c, s = ((1, 0), (0, 1), (-1, 0), (0, -1))[quarter]
            for a, p in first:
                out.append(tuple((c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]) for v in (a, p)))
        return [(_clean(a), _clean(p)) for a, p in out]


@dataclasses.dataclass(frozen=True)
class PointMassRobot:
    """A point mass on four cables from the corners of a square (a camera crane): 3 DOF,
    one redundant cable (docs/robots.md).

    Attributes:
        name: Robot name.
        half_span: Half side of the square of anchors, at z = 0 [m].
        mass: The carrier's mass [kg].
        radius: The carrier's radius [m]: a small solid sphere (its rotation is not a
            coordinate; the URDF format wants an inertia).
    """

    name: str
    half_span: float = 1.0
    mass: float = 2.0
    radius: float = 0.05

    @property
    def inertia(self) -> tuple[float, float, float]:
        """(I, I, I) of a solid sphere, 2/5 m r^2 [kg m^2]."""
        i = 0.4 * self.mass * self.radius**2
        return i, i, i

    def cables(self) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """(base anchor, platform anchor) per cable: the square's corners, all to the carrier's centre."""
        A = self.half_span
        return [((sx * A, sy * A, 0.0), (0.0, 0.0, 0.0)) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]


def _clean(v) -> tuple[float, float, float]:
    """Coordinates without negative zeros [m]."""
    return tuple(float(x) + 0.0 for x in v)


DEFAULT = PlateRobot(name="default_robot")
WIDE = PlateRobot(name="wide_robot", base_radius=1.4, pair_half_gap=0.2, half_side=0.25,
                  thickness=0.02, pair_angles_deg=(60.0, 180.0, 300.0),
                  vertex_angles_deg=(0.0, 120.0, 240.0))
EIGHT = BoxRobot(name="eight_cable_robot")
POINT_MASS = PointMassRobot(name="point_mass_robot")

#: The platform chain: (coordinate, joint type, axis).
SPATIAL_CHAIN = (("x", "prismatic", (1, 0, 0)), ("y", "prismatic", (0, 1, 0)), ("z", "prismatic", (0, 0, 1)),
                 ("psi", "revolute", (0, 0, 1)), ("theta", "revolute", (0, 1, 0)), ("phi", "revolute", (1, 0, 0)))


def _fmt(v: tuple[float, ...]) -> str:
    return " ".join(f"{x:.17g}" for x in v)


def _fixed(robot: ET.Element, name: str, parent: str, child: str, xyz=(0.0, 0.0, 0.0),
           rpy=(0.0, 0.0, 0.0)) -> None:
    j = ET.SubElement(robot, "joint", name=name, type="fixed")
    ET.SubElement(j, "parent", link=parent)
    ET.SubElement(j, "child", link=child)
    ET.SubElement(j, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))


def build_urdf(p) -> str:
    """Return the URDF text of robot ``p`` (a :class:`PlateRobot`, :class:`BoxRobot` or
    :class:`PointMassRobot`)."""
    robot = ET.Element("robot", name=p.name)
    robot.append(ET.Comment(
        f" Generated by tools/generate_robots.py from {p!r}. Do not edit by hand. "))
    ET.SubElement(robot, "link", name="world")
    _fixed(robot, "world_to_base", "world", "base", rpy=(math.pi, 0.0, 0.0))
    ET.SubElement(robot, "link", name="base")
    chain = SPATIAL_CHAIN[:3] if isinstance(p, PointMassRobot) else SPATIAL_CHAIN
    parent = "base"
    for k, (name, kind, axis) in enumerate(chain):
        child = "platform" if k == len(chain) - 1 else f"link_{name}"
        j = ET.SubElement(robot, "joint", name=f"joint_{name}", type=kind)
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=child)
        ET.SubElement(j, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(j, "axis", xyz=_fmt(axis))
        lim = 5.0 if kind == "prismatic" else math.pi
        ET.SubElement(j, "limit", lower=f"{-lim:.12g}", upper=f"{lim:.12g}", effort="0", velocity="0")
        if child != "platform":
            ET.SubElement(robot, "link", name=child)
        parent = child
    plat = ET.SubElement(robot, "link", name="platform")
    inertial = ET.SubElement(plat, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{p.mass:.12g}")
    ixx, iyy, izz = p.inertia
    ET.SubElement(inertial, "inertia", ixx=f"{ixx:.12g}", iyy=f"{iyy:.12g}", izz=f"{izz:.12g}",
                  ixy="0", ixz="0", iyz="0")
    visual = ET.SubElement(plat, "visual")
    ET.SubElement(visual, "origin", xyz="0 0 0", rpy="0 0 0")
    geom = ET.SubElement(visual, "geometry")
    if isinstance(p, PlateRobot):
        ET.SubElement(geom, "cylinder", radius=f"{2 * p.half_side / math.sqrt(3):.12g}",
                      length=f"{p.thickness:.12g}")
    elif isinstance(p, BoxRobot):
        w, h = 2 * p.half_width, 2 * p.half_height
        ET.SubElement(geom, "box", size=f"{w:.12g} {w:.12g} {h:.12g}")
    else:
        ET.SubElement(geom, "sphere", radius=f"{p.radius:.12g}")
    for i, (a, c) in enumerate(p.cables()):
        ET.SubElement(robot, "link", name=f"base_anchor_{i}")
        _fixed(robot, f"base_anchor_{i}_joint", "base", f"base_anchor_{i}", xyz=a)
        ET.SubElement(robot, "link", name=f"platform_anchor_{i}")
        _fixed(robot, f"platform_anchor_{i}_joint", "platform", f"platform_anchor_{i}", xyz=c)
    ET.SubElement(robot, "link", name="payload")
    _fixed(robot, "payload_joint", "platform", "payload")
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


ROBOTS = (DEFAULT, WIDE, EIGHT, POINT_MASS)


def main(argv: list[str] | None = None) -> int:
    """Write every bundled URDF into ``urdf/`` (or ``--dir DIR``), or check them with ``--check``."""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only check that the committed URDFs are current")
    ap.add_argument("--dir", type=Path, default=URDF_DIR, help="directory of the URDFs (default: %(default)s)")
    args = ap.parse_args(argv)
    stale = []
    for robot in ROBOTS:
        path = args.dir / f"{robot.name}.urdf"
        text = build_urdf(robot)
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(path.name)
        else:
            tmp = path.with_suffix(".urdf.tmp")
            tmp.write_text(text)
            tmp.replace(path)
            print(f"wrote {path}")
    if stale:
        print(f"stale URDFs: {stale}; run python tools/generate_robots.py", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
