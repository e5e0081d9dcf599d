"""cable_robot: optimal trajectories and dynamic load carrying capacity of cable robots.

The robot model (docs/model.md sections 1-3, 5, 7): URDF loading and validation, cable
kinematics, rigid and flexible drive models, statics.
"""

from cable_robot.config import DriveParameters, RobotConfig, Task, default_robot_path
from cable_robot.errors import (BuildError, CableRobotError, CompilerNotFoundError, NegativeTensionError,
                                ParameterError, PoseError, RobotDescriptionError, SingularPoseError)
from cable_robot.robot import Robot, load_robot

__all__ = [
    "BuildError", "CableRobotError", "CompilerNotFoundError", "DriveParameters", "NegativeTensionError",
    "ParameterError", "PoseError", "Robot", "RobotConfig", "RobotDescriptionError", "SingularPoseError",
    "Task", "default_robot_path", "load_robot",
]
__version__ = "0.1.0"
