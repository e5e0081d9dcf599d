"""Exception hierarchy of the package.

Every exception raised on purpose derives from :class:`CableRobotError`. Errors about
bad arguments or bad input files also derive from :class:`ValueError`, so callers that
already catch ``ValueError`` keep working. Messages say what was wrong, the offending
value, and how to fix it; the value itself is the ``value`` attribute, and ``name`` is
the argument or field it was given for (both None where they do not apply).
"""

from __future__ import annotations


class CableRobotError(Exception):
    """Base class of all errors raised by this package.

    Args:
        message: What was wrong, the value, and how to fix it.
        value: The offending value (None if there is none).
        name: The argument, option or field the value was given for.
    """

    def __init__(self, message: str = "", *, value: object = None, name: str | None = None) -> None:
        super().__init__(message)
        self.value = value
        self.name = name


class RobotDescriptionError(CableRobotError, ValueError):
    """A URDF or drive/task file is malformed, incomplete or inconsistent."""


class ParameterError(CableRobotError, ValueError):
    """An argument or numeric parameter is out of range or of an unknown name (e.g. a
    non-positive radius or stiffness, an unknown drive kind)."""


class PoseError(CableRobotError, ValueError):
    """A pose is unusable: singular cable Jacobian, negative static tension, bad shape."""


class SingularPoseError(PoseError):
    """The cable Jacobian J(X) is (numerically) singular at the pose."""


class NegativeTensionError(PoseError):
    """The static tensions at the pose have a negative entry (the robot cannot hold it)."""


class RecordingError(CableRobotError, ValueError):
    """A file given as a rerun recording is not a complete, readable one (truncated, of
    another format, or no regular file)."""


class ResultFileError(CableRobotError, ValueError):
    """Saved result files that cannot be read as one result (from different saves)."""


class NotFoundError(CableRobotError, KeyError):
    """A lookup by name found nothing (e.g. a study row of an unknown model)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class SerialisationError(CableRobotError, TypeError):
    """An object cannot be written as JSON (raised from ``json.dumps``'s ``default``)."""


class MissingDependencyError(CableRobotError, ImportError):
    """An optional dependency is not installed (``value`` is the package to install)."""


class BuildError(CableRobotError):
    """Compiling native code (the Pinocchio bridge or generated C) failed."""


class CompilerNotFoundError(BuildError):
    """No C/C++ compiler is available; the message says what to install."""


class ClusterError(CableRobotError):
    """The Dask cluster a sweep or study should run on cannot be reached or started."""
