"""Child processes (codegen/children.py): exit descriptions, smoke tests, one-line messages.

Killing a child's process group on an interrupt is tested in tests/test_cache_faults.py
(``test_run_child_kills_the_group_on_keyboard_interrupt``) and tests/test_precompile.py
(``test_kill_children_ends_a_child_another_thread_waits_for``)."""

import subprocess
import sys

from cable_robot.codegen import artefacts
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


def test_artefacts_re_exports_the_child_process_names():
    assert artefacts.run_child is run_child and artefacts.smoke_test is smoke_test
