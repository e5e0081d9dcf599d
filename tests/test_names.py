"""The names a user chooses from (cable_robot/names.py)."""

import pytest

from cable_robot.errors import ParameterError
from cable_robot.names import Boundary, DriveKind, boundary, drive_kind


def test_a_member_equals_its_string_and_parses_from_either():
    assert DriveKind.RIGID == "rigid" and Boundary.HOLD == "hold"
    assert drive_kind("flexible") is DriveKind.FLEXIBLE and drive_kind(DriveKind.RIGID) is DriveKind.RIGID
    assert boundary("rest") is Boundary.REST and boundary(Boundary.HOLD) is Boundary.HOLD


@pytest.mark.parametrize("parse, bad, allowed", [(drive_kind, "stiff", "'rigid', 'flexible'"),
                                                 (boundary, "Rest", "'rest', 'hold'"),
                                                 (boundary, 3, "'rest', 'hold'"),
                                                 (drive_kind, Boundary.REST, "'rigid', 'flexible'")])
def test_a_wrong_name_is_a_parameter_error_that_lists_the_allowed_ones(parse, bad, allowed):
    with pytest.raises(ParameterError, match=allowed) as exc:
        parse(bad)
    assert isinstance(exc.value, ValueError) and exc.value.value == bad
