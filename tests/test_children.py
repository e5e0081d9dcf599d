"""Child processes (codegen/children.py): exit descriptions, smoke tests, one-line messages.

Killing a child's process group on an interrupt is tested in tests/test_cache_faults.py
(``test_run_child_kills_the_group_on_keyboard_interrupt``) and tests/test_precompile.py
(``test_kill_children_ends_a_child_another_thread_waits_for``)."""

import subprocess
import sys

from cable_robot.codegen.children import describe_exit, one_line, run_child, smoke_test


def test_exits_are_described_by_signal_or_by_the_last_line_of_output():
    killed = run_child([sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGBUS)"])
    assert describe_exit(killed) == "killed by SIGBUS"
    failed = run_child([sys.executable, "-c", "import sys; print('first', file=sys.stderr); sys.exit('the reason')"])
    assert describe_exit(failed) == "exit 1: the reason"
    assert describe_exit(subprocess.CompletedProcess([], 3, "", "")) == "exit 3"


def test_a_smoke_test_is_none_when_it_passes_and_says_why_when_not():
    assert smoke_test("import sys; sys.exit(0)") is None
    assert smoke_test("raise SystemExit('broken library')") == "exit 1: broken library"
    assert smoke_test("import time; time.sleep(30)", timeout=0.5) == "test did not finish in 0 s"


def test_one_line_takes_the_first_line_and_cuts_it():
    assert one_line(ValueError("\n  first line \nsecond")) == "first line"
    assert one_line(RuntimeError()) == "RuntimeError"
    assert one_line("x" * 300, limit=10) == "xxxxxxx..."




def test_a_ctrl_c_while_the_child_starts_still_kills_its_group(monkeypatch, tmp_path):
    """The window of tests/test_cache_faults.py's interrupt test, made certain: SIGINT arrives
    the moment Popen returns, before the child is registered. It is held until the cleanup is
    armed, raised there, and the child's whole group (here a sleep it started) is killed."""
    import os
    import signal
    import time
    from pathlib import Path

    import pytest

    from cable_robot.codegen import children

    pidfile = tmp_path / "sleep.pid"
    real = subprocess.Popen

    def popen_then_interrupt(*args, **kwargs):
        proc = real(*args, **kwargs)
        deadline = time.monotonic() + 20
        while not (pidfile.exists() and pidfile.read_text().strip()) and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGINT)  # as a Ctrl-C would, before run_child gets control back
        return proc

    monkeypatch.setattr(children.subprocess, "Popen", popen_then_interrupt)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_child(["sh", "-c", f"sleep 300 & echo $! > {pidfile}; wait"])
    finally:
        signal.signal(signal.SIGINT, old)
    pid = int(pidfile.read_text())
    deadline = time.monotonic() + 5
    while Path(f"/proc/{pid}").exists() and time.monotonic() < deadline:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        if state in ("Z", "X"):
            break
        time.sleep(0.05)
    else:
        assert not Path(f"/proc/{pid}").exists(), f"the child's sleep {pid} is still running"
