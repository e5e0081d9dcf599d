"""The names a user chooses from: drive kinds and boundary (capacity) definitions.

Each is a ``str`` :class:`enum.Enum`, so a member compares equal to its plain string
(``DriveKind.RIGID == "rigid"``). :func:`drive_kind` and :func:`boundary` validate a
name once, at the entry point that receives it, and raise :class:`ParameterError` with
the allowed names.
"""

from __future__ import annotations

import enum

from .errors import ParameterError


class DriveKind(str, enum.Enum):
    """The drive model (docs/model.md section 2)."""

    RIGID = "rigid"
    FLEXIBLE = "flexible"


class Boundary(str, enum.Enum):
    """The boundary conditions, one per capacity definition (docs/model.md section 5)."""

    REST = "rest"
    HOLD = "hold"


def _parse(cls: type[enum.Enum], value, what: str):
    try:
        return cls(value.value if isinstance(value, enum.Enum) else value)
    except (ValueError, TypeError):
        allowed = ", ".join(repr(m.value) for m in cls)
        raise ParameterError(f"{what} must be one of {allowed}, got {value!r}", value=value, name=what) from None


def drive_kind(value) -> DriveKind:
    """The :class:`DriveKind` named ``value`` (a member or its string).

    Raises:
        ParameterError: Not a drive kind.
    """
    return _parse(DriveKind, value, "kind")


def boundary(value) -> Boundary:
    """The :class:`Boundary` named ``value`` (a member or its string).

    Raises:
        ParameterError: Not a boundary definition.
    """
    return _parse(Boundary, value, "boundary")
