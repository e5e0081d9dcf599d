"""Load a robot: validate its files, build its Pinocchio dynamics through the bridge.

This is where the model layer meets code generation: :func:`load_robot` reads the URDF
and the TOML file (model layer), compiles or reuses the Pinocchio-CasADi bridge
(:mod:`.dynamics`) and returns a :class:`cable_robot.robot.Robot`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from ..config import default_robot_path, load_config, robot_files
from ..kinematics import build_kinematics, build_parametric_kinematics
from ..robot import ParametricModel, Robot, rigid_body_dynamics
from ..urdf_model import load_urdf
from .dynamics import body_parameters, pinocchio_function, specialise


def load_robot(path: str | Path | None = None, *, cache: Path | None = None,
               progress: Callable[[str], None] | None = None) -> Robot:
    """Load a robot from its TOML file (or its URDF with a TOML of the same stem beside it).

    Args:
        path: Robot file; the bundled default robot (docs/model.md section 7) when None.
        cache: Cache directory for the compiled Pinocchio bridge.
        progress: Message sink for slow steps (default: stderr).

    Raises:
        RobotDescriptionError: The URDF or TOML is malformed or breaks a convention.
        ParameterError: A drive parameter is not positive or has the wrong length.
        BuildError: The Pinocchio bridge could not be built.
    """
    path = Path(path) if path is not None else default_robot_path()
    files = robot_files(path)
    _, data, urdf = files
    frames = {k: data.get(f"{k}_frame", k) for k in ("base", "platform", "payload")}
    structure = load_urdf(urdf, base_frame=frames["base"], platform_frame=frames["platform"],
                          payload_frame=frames["payload"])
    config = load_config(path, structure.n_cables, dof=structure.dof, files=files)
    pin_param = pinocchio_function(
        urdf, config.base_frame, config.payload_frame,
        [*structure.base_anchors, *structure.platform_anchors, config.payload_frame, config.platform_frame],
        cache=cache, progress=progress)
    inertia, offset = body_parameters(urdf, config.payload_frame)
    pin_fun = specialise(pin_param, inertia, offset)
    kin = build_kinematics(pin_fun, structure.n_cables, config.drives.array("pulley_radius"))
    parametric = ParametricModel(pin_function=pin_param, kinematics=build_parametric_kinematics(pin_param,
                                                                                                structure.n_cables),
                                 inertia=inertia, payload_offset=offset)
    return Robot(config=config, structure=structure, pin_function=pin_fun,
                 dynamics=rigid_body_dynamics(pin_fun), kinematics=kin, parametric=parametric)
