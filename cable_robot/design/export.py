"""Write a design as a robot: a URDF + TOML pair that every command loads as it is.

The URDF is the robot's own with the origins of its anchor joints moved (the rest,
masses, chain and names, unchanged); the TOML is the robot's own with its ``urdf`` key
pointing at the new file and a header that says where it came from.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..atomic import write_text_atomic
from ..errors import ParameterError, RobotDescriptionError


def _fmt(values) -> str:
    return " ".join(repr(round(float(v), 12)) for v in values)


def design_texts(robot, base_anchors, platform_anchors, name: str, *, toml_text: str, urdf_text: str,
                 note: str = "") -> tuple[str, str]:
    """The (URDF, TOML) texts of ``robot`` with these anchors, named ``name``.

    Args:
        robot: The robot the design varies (its anchor link names and frames).
        base_anchors: (n, 3) in B [m].
        platform_anchors: (n, 3) in the platform frame [m].
        name: The new robot's name (the URDF's robot name and the files' stem).
        toml_text: The robot's TOML text.
        urdf_text: The robot's URDF text.
        note: A line for the files' headers (e.g. the design's DLCC).

    Raises:
        ParameterError: An anchor is not attached straight to the base or platform frame (a
            fixed chain between them cannot be moved by setting one origin).
    """
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise ParameterError(f"robot name {name!r}: use letters, digits, '_', '-' and '.'", value=name, name="name")
    root = ET.fromstring(urdf_text)
    root.set("name", name)
    joints = {j.find("child").get("link"): j for j in root.findall("joint") if j.find("child") is not None}
    cfg = robot.config
    for links, positions, frame in ((robot.structure.base_anchors, base_anchors, cfg.base_frame),
                                    (robot.structure.platform_anchors, platform_anchors, cfg.platform_frame)):
        positions = np.asarray(positions, float)
        for link, xyz in zip(links, positions):
            joint = joints.get(link)
            parent = joint.find("parent").get("link") if joint is not None else None
            if parent != frame:
                raise ParameterError(f"anchor {link} hangs from {parent!r}, not straight from {frame!r}: a design "
                                     f"moves an anchor by its joint's origin; attach {link} to {frame}",
                                     value=link, name="anchor")
            origin = joint.find("origin")
            if origin is None:
                origin = ET.SubElement(joint, "origin")
            rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
            if any(abs(v) > 1e-12 for v in rpy):
                raise ParameterError(f"anchor joint {joint.get('name')} has rpy {rpy}: its origin is not in "
                                     f"{frame}'s axes; set rpy = 0 0 0 on anchor joints", value=rpy, name="anchor")
            origin.set("xyz", _fmt(xyz))
            origin.set("rpy", "0 0 0")
    head = f"Written by cable-robot design from {robot.name}.{(' ' + note) if note else ''}"
    body = "\n".join(line for line in ET.tostring(root, encoding="unicode").splitlines() if line.strip())
    urdf = f'<?xml version="1.0"?>\n<!-- {head.replace("--", "- -")} -->\n{body}\n'
    if not re.search(r'(?m)^\s*urdf\s*=', toml_text):
        raise RobotDescriptionError("the robot's TOML has no urdf = key to point at the new URDF", value=None,
                                    name="urdf")
    toml = re.sub(r'(?m)^(\s*urdf\s*=\s*)"[^"]*"', lambda m: f'{m.group(1)}"{name}.urdf"', toml_text, count=1)
    toml = f"# {head} The drives and the task below are the robot's, as they were.\n" + toml
    return urdf, toml


def write_design(folder: Path, name: str, urdf_text: str, toml_text: str) -> Path:
    """Write ``<folder>/<name>.urdf`` and ``<name>.toml`` atomically; return the TOML's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_text_atomic(folder / f"{name}.urdf", urdf_text)
    write_text_atomic(folder / f"{name}.toml", toml_text)
    return folder / f"{name}.toml"
