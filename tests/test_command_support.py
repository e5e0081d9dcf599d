"""The helpers the ``cable-robot`` commands share (cable_robot/app/command_support.py):
progress and warnings on stderr, the rerun recording's path, the ``--out`` check before the
work, and the deferred writes that turn a failure into exit status 3 after the verdict.
Called directly; no robot is built."""

from __future__ import annotations

import errno
import os
import tempfile
from argparse import Namespace
from pathlib import Path

import pytest

from cable_robot.app import exitcodes
from cable_robot.app.command_support import (check_out, deferred, node_cap, precompile_for, progress, record,
                                             rerun_path, save, warn)
from cable_robot.errors import CableRobotError, ParameterError


# ------------------------------------------------------------------------ stderr
def test_progress_goes_to_stderr_unless_quiet(capsys):
    progress(False)("solving")
    progress(True)("hidden")
    cap = capsys.readouterr()
    assert cap.err == "solving\n" and cap.out == ""


def test_each_warning_is_one_prefixed_line_and_is_returned(capsys):
    ws = ["first thing", "second thing"]
    assert warn("sweep", ws) is ws
    assert warn("dlcc", []) == []
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err.splitlines() == ["cable-robot sweep: warning: first thing", "cable-robot sweep: warning: second thing"]


def test_node_cap_is_given_only_when_asked_for():
    assert node_cap(Namespace(max_nodes=None)) == {}
    assert node_cap(Namespace(max_nodes=500)) == {"max_nodes": 500}


# ------------------------------------------------------------------------ rerun recording
@pytest.mark.parametrize("ns, expected", [
    (Namespace(no_rerun=True, rerun=Path("x.rrd"), out=Path("o")), None),
    (Namespace(no_rerun=False, rerun=Path("x.rrd"), out=Path("o")), Path("x.rrd")),
    (Namespace(no_rerun=False, rerun=None, out=Path("o")), Path("o") / "d.rrd"),
    (Namespace(no_rerun=False, rerun=None, out=None), Path(".") / "d.rrd"),
    (Namespace(no_rerun=False, rerun=None), Path(".") / "d.rrd"),  # a command without --out
])
def test_rerun_path_prefers_no_rerun_then_rerun_then_out(ns, expected):
    assert rerun_path(ns, "d.rrd") == expected


def test_record_writes_after_the_results_and_says_how_to_open_it(tmp_path):
    said, calls = [], []

    def fn(path):
        calls.append(path)
        return path

    target = tmp_path / "r.rrd"
    assert record(said.append, "the paths", fn, target) == target
    assert calls == [target]
    assert said == [f"cable-robot: wrote the rerun recording {target} (the paths); open it with: "
                    f"cable-robot view {target}"]
    # no path: nothing is called; nothing recorded: nothing is said
    assert record(said.append, "x", lambda p: calls.append(p), None) is None
    assert record(said.append, "x", lambda p: None, target) is None
    assert calls == [target] and len(said) == 1


def test_a_failed_recording_is_results_not_saved_naming_the_file_and_the_way_out(tmp_path):
    target = tmp_path / "r.rrd"
    boom = RuntimeError("rerun SDK broke")

    def fn(path):
        raise boom

    with pytest.raises(exitcodes.ResultsNotSaved) as exc:
        record(lambda m: None, "x", fn, target)
    msg = str(exc.value)
    assert isinstance(exc.value, CableRobotError) and exc.value.__cause__ is boom
    assert f"could not write the rerun recording {target} (rerun SDK broke)" in msg
    assert "printed above" in msg and "--rerun FILE" in msg and "--no-rerun" in msg


def test_an_interrupt_while_recording_stays_an_interrupt(tmp_path):
    def fn(path):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        record(lambda m: None, "x", fn, tmp_path / "r.rrd")


# ------------------------------------------------------------------------ saving
def test_save_turns_a_failed_write_into_results_not_saved():
    denied = PermissionError(13, "Permission denied", "o/table.txt")

    def fn():
        raise denied

    with pytest.raises(exitcodes.ResultsNotSaved) as exc:
        save("the table into o", fn)
    assert exc.value.__cause__ is denied
    assert str(exc.value) == (f"could not write the table into o ({denied}); the results are printed above")


def test_save_lets_errors_that_are_not_write_failures_through():
    def fn():
        raise TypeError("a bug, not a full disk")

    with pytest.raises(TypeError, match="a bug"):
        save("x", fn)


def test_deferred_returns_the_failure_for_the_caller_to_raise_after_the_verdict():
    calls = []
    assert deferred(lambda: calls.append(1)) is None and calls == [1]
    failure = exitcodes.ResultsNotSaved("could not write x")

    def write():
        raise failure

    assert deferred(write) is failure
    with pytest.raises(OSError):  # only ResultsNotSaved is deferred (save() makes one of an OSError)
        deferred(lambda: (_ for _ in ()).throw(OSError("raw")))


# ------------------------------------------------------------------------ --out
def test_no_out_and_an_existing_directory_are_accepted(tmp_path):
    (tmp_path / "keep").write_text("x")
    check_out(None)
    check_out(tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["keep"]  # the probe directory is gone again


def test_an_out_that_is_a_file_is_a_parameter_error_naming_it(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    with pytest.raises(ParameterError) as exc:
        check_out(f)
    assert isinstance(exc.value, ValueError)
    assert (exc.value.name, exc.value.value) == ("--out", str(f))
    assert str(exc.value).startswith(f"--out {f} is an existing file") and "name a directory" in str(exc.value)
    with pytest.raises(ParameterError) as exc:  # nor can anything be made below a file
        check_out(f / "sub")
    assert exc.value.value == str(f / "sub")
    assert str(exc.value) == (f"--out {f / 'sub'}: {f} is an existing file, so no directory can be made under it; "
                              "name a directory elsewhere")


def test_an_out_under_an_unwritable_directory_names_the_directory(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "access", lambda path, mode: False)  # as for a user without rights (tests run as root)
    out = tmp_path / "new" / "deeper"
    with pytest.raises(ParameterError) as exc:
        check_out(out)
    assert (exc.value.name, exc.value.value) == ("--out", str(out))
    assert str(exc.value) == f"--out {out}: {tmp_path} is not writable; choose a directory you can write to"


def test_an_out_where_nothing_can_be_created_gives_the_reason(tmp_path, monkeypatch):
    def mkdtemp(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    with pytest.raises(ParameterError) as exc:
        check_out(tmp_path / "o")
    assert str(exc.value) == (f"--out {tmp_path / 'o'}: nothing can be created in {tmp_path} (Read-only file "
                              "system); choose a directory you can write to")
    assert isinstance(exc.value.__cause__, OSError)


# ------------------------------------------------------------------------ compiles
def test_precompile_for_compiles_each_variant_once_with_rest_always_among_them(monkeypatch):
    import cable_robot.solvers.precompile as pre

    calls = []
    monkeypatch.setattr(pre, "precompile", lambda robot, variants, progress=None, direct=False, spring=False:
                        calls.append((robot, variants, progress, direct, spring)))
    say = print
    precompile_for("R", ["flexible", "rigid", "flexible"], ["hold", "hold"], say, direct=True, spring=True)
    precompile_for("R", ["rigid"], ["rest", "rest"], say)
    assert calls == [
        ("R", [("flexible", "rest"), ("flexible", "hold"), ("rigid", "rest"), ("rigid", "hold")], say, True, True),
        ("R", [("rigid", "rest")], say, False, False),
    ]
