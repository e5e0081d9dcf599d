"""Atomic file output (cable_robot/atomic.py)."""

import json
import os
import stat

import numpy as np
import pytest

from cable_robot.atomic import atomic_path, json_default, write_json_atomic, write_text_atomic
from cable_robot.errors import SerialisationError


def test_replaces_the_target_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "sub" / "a.txt"
    write_text_atomic(target, "old")
    write_text_atomic(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in target.parent.iterdir()) == ["a.txt"]


def test_a_failed_write_keeps_the_old_file_and_removes_the_temporary(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_nested_paths_commit_inner_first(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    with atomic_path(a) as ta:
        with atomic_path(b) as tb:
            tb.write_text("b")
        assert b.exists() and not a.exists()
        ta.write_text("a")
    assert a.read_text() == "a"


def test_permissions_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        p = write_text_atomic(tmp_path / "x", "1")
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == 0o644


def test_json_serialises_numpy_first_and_writes_nothing_on_failure(tmp_path):
    p = write_json_atomic(tmp_path / "r.json", {"a": np.float64(1.5), "b": np.arange(3), "c": np.int32(2)})
    assert json.loads(p.read_text()) == {"a": 1.5, "b": [0, 1, 2], "c": 2}
    with pytest.raises(SerialisationError) as exc:
        write_json_atomic(tmp_path / "bad.json", {"x": object()})
    assert isinstance(exc.value, TypeError) and not (tmp_path / "bad.json").exists()
    assert json_default(np.bool_(True)) is True


def test_json_is_strict_no_nan_or_infinity(tmp_path):
    from cable_robot.atomic import dumps, strict

    data = {"a": float("nan"), "b": [1.0, float("inf"), np.float64(-np.inf)], "c": np.array([np.nan, 2.0]),
            "d": (1, "x"), "e": {"f": np.float32(0.5)}}
    assert strict(data) == {"a": None, "b": [1.0, None, None], "c": [None, 2.0], "d": [1, "x"], "e": {"f": 0.5}}
    text = dumps(data)
    assert "NaN" not in text and "Infinity" not in text
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict constant {c}"))
    p = write_json_atomic(tmp_path / "r.json", {"x": float("nan")})
    assert json.loads(p.read_text()) == {"x": None}


def test_a_set_is_committed_together(tmp_path):
    from cable_robot.atomic import atomic_set

    (tmp_path / "a.npz").write_text("old a")
    with atomic_set([tmp_path / "a.npz", tmp_path / "a.json"]) as (ta, tj):
        ta.write_text("new a")
        tj.write_text("new json")
        assert not (tmp_path / "a.json").exists()  # nothing is replaced before the body ends
    assert (tmp_path / "a.npz").read_text() == "new a" and (tmp_path / "a.json").read_text() == "new json"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "a.npz"]  # no temporary, no backup


def test_a_set_whose_last_file_cannot_be_replaced_leaves_every_old_file(tmp_path):
    """The edges issue's case 4: a new array file must not stay beside a stale JSON."""
    from cable_robot.atomic import atomic_set

    (tmp_path / "a.npz").write_text("old a")
    (tmp_path / "a.json").mkdir()  # a JSON that cannot be replaced
    with pytest.raises(OSError):
        with atomic_set([tmp_path / "a.npz", tmp_path / "a.json"]) as (ta, tj):
            ta.write_text("new a")
            tj.write_text("new json")
    assert (tmp_path / "a.npz").read_text() == "old a" and (tmp_path / "a.json").is_dir()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "a.npz"]
    with pytest.raises(OSError):  # a new file, where there was none, is removed again
        with atomic_set([tmp_path / "b.npz", tmp_path / "a.json"]) as (tb, tj):
            tb.write_text("new b")
            tj.write_text("x")
    assert not (tmp_path / "b.npz").exists()


def test_an_error_in_the_body_replaces_nothing(tmp_path):
    from cable_robot.atomic import atomic_set

    (tmp_path / "a").write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_set([tmp_path / "a", tmp_path / "b"]) as (ta, tb):
            ta.write_text("new")
            raise RuntimeError("disk full")
    assert (tmp_path / "a").read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a"]
