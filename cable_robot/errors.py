"""Exception hierarchy of the package.

Every exception raised on purpose derives from :class:`CableRobotError`. Errors about
bad arguments or bad input files also derive from :class:`ValueError`, so callers that
already catch ``ValueError`` keep working. Messages say what was wrong, the offending
value, and how to fix it.
"""

from __future__ import annotations


class CableRobotError(Exception):
    """Base class of all errors raised by this package."""


class RobotDescriptionError(CableRobotError, ValueError):
    """A URDF or drive/task file is malformed, incomplete or inconsistent."""


class ParameterError(CableRobotError, ValueError):
    """A numeric parameter is out of range (e.g. a non-positive radius or stiffness)."""


class PoseError(CableRobotError, ValueError):
    """A pose is unusable: singular cable Jacobian, negative static tension, bad shape."""


class SingularPoseError(PoseError):
    """The cable Jacobian J(X) is (numerically) singular at the pose."""


class NegativeTensionError(PoseError):
    """The static tensions at the pose have a negative entry (the robot cannot hold it)."""


class BuildError(CableRobotError):
    """Compiling native code (the Pinocchio bridge or generated C) failed."""


class CompilerNotFoundError(BuildError):
    """No C/C++ compiler is available; the message says what to install."""
