"""cable_robot: optimal trajectories and dynamic load carrying capacity of cable robots.

The package has four one-way layers, each importing only the ones before it:

1. the model (this package's top-level modules): URDF loading and validation, drive and
   task files, cable kinematics, rigid and flexible drive models, statics, the numeric
   Pinocchio reference, errors (docs/model.md sections 1-3, 5, 7);
2. :mod:`cable_robot.codegen`: the Pinocchio-CasADi bridge, generated C, the one
   compile function with its cache, and :func:`load_robot`;
3. :mod:`cable_robot.solvers`: the indirect method (TPBVP), the direct method, the
   payload searches, verification;
4. :mod:`cable_robot.app`: the command line, the paper study, reports, figures and rerun
   recordings.

``tests/test_layers.py`` enforces the order. :func:`load_robot` is re-exported here
lazily, so importing the model never imports code generation.
"""

from .config import DriveParameters, RobotConfig, Task, default_robot_path
from .errors import (BuildError, CableRobotError, CompilerNotFoundError, NegativeTensionError, ParameterError,
                     PoseError, RobotDescriptionError, SingularPoseError)
from .robot import Robot

__all__ = [
    "BuildError", "CableRobotError", "CompilerNotFoundError", "DriveParameters", "NegativeTensionError",
    "ParameterError", "PoseError", "Robot", "RobotConfig", "RobotDescriptionError", "SingularPoseError",
    "Task", "default_robot_path", "load_robot",
]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name == "load_robot":
        from .codegen.loader import load_robot

        return load_robot
    raise AttributeError(f"module 'cable_robot' has no attribute {name!r}")
