"""What a user's path is (cable_robot/files.py), for errors that name it."""

from __future__ import annotations

import os

import pytest

from cable_robot.files import MISSING, describe, is_regular_file, path_kind


def test_a_regular_file_and_a_link_to_one_are_regular(tmp_path):
    f = tmp_path / "a.toml"
    f.write_text("x = 1\n")
    (tmp_path / "link.toml").symlink_to(f)
    for p in (f, tmp_path / "link.toml", str(f)):
        assert path_kind(p) is None and is_regular_file(p) and describe(p) == "is a regular file"


@pytest.mark.parametrize("make, kind", [
    (lambda p: None, MISSING),
    (lambda p: p.mkdir(), "a directory"),
    (lambda p: os.mkfifo(p), "a FIFO (named pipe)"),
    (lambda p: p.symlink_to(p.parent / "gone"), "a broken symbolic link"),
])
def test_what_is_no_regular_file_is_named(tmp_path, make, kind):
    p = tmp_path / "x"
    make(p)
    assert path_kind(p) == kind and not is_regular_file(p)
    assert describe(p) == ("does not exist" if kind == MISSING else f"is {kind}, not a regular file")


def test_devices_and_a_file_used_as_a_folder():
    assert path_kind("/dev/null") == "a character device"
    assert path_kind("/dev/null/inside") == MISSING  # a parent that is no directory
