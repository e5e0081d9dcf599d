"""Faults of the ``cable-robot`` command line: misuse, unwritable output, interrupts, strict
JSON, infeasible requests (docs/commands.md, "Exit status").

In-process through ``main(argv)`` where possible; the signal tests start the console
script in its own session and signal it as a terminal would.
"""

from __future__ import annotations

import dataclasses
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import pytest

from cable_robot.app import exitcodes
from cable_robot.app.cli import main


def strict_loads(text: str):
    """``json.loads`` that rejects NaN, Infinity and -Infinity."""
    def bad(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=bad)


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # recordings go to the current directory by default


@pytest.fixture
def no_robot(monkeypatch):
    """Fail the test if a command builds the robot (the checks must come first)."""
    import cable_robot.codegen.loader as loader

    def load_robot(*args, **kwargs):
        raise AssertionError("the robot was built before the arguments were checked")

    monkeypatch.setattr(loader, "load_robot", load_robot)


@pytest.fixture
def interrupt_solve(monkeypatch):
    """``interrupt_solve(n)``: the n-th TPBVP solve raises KeyboardInterrupt (as Ctrl-C would)."""
    from cable_robot.solvers.tpbvp import TPBVPSolver

    real = TPBVPSolver.solve

    def arm(n: int):
        calls = []

        def solve(self, *args, **kwargs):
            calls.append(args[0])
            if len(calls) == n:
                raise KeyboardInterrupt
            return real(self, *args, **kwargs)

        monkeypatch.setattr(TPBVPSolver, "solve", solve)
        return calls

    return arm


# ---------------------------------------------------------------------------------- misuse
RIGID = ["--model", "rigid"]


@pytest.mark.parametrize("argv, names", [
    (["solve", *RIGID, "--payload", "-1"], ("--payload", "'-1'", ">= 0")),
    (["solve", *RIGID, "--payload", "nan"], ("--payload", "'nan'", "finite")),
    (["solve", *RIGID, "--payload", "inf"], ("--payload", "'inf'", "finite")),
    (["solve", *RIGID, "--payload", "abc"], ("--payload", "'abc'", ">= 0")),
    (["solve", "--model", "flexible", "--payload", "13", "--stiffness", "0"], ("--stiffness", "'0'", "> 0")),
    (["info", "--payload", "-2"], ("--payload", "'-2'", ">= 0")),
    (["dlcc", *RIGID, "--m0", "0"], ("--m0", "'0'", "> 0")),
    (["dlcc", *RIGID, "--step", "-1"], ("--step", "'-1'", "> 0")),
    (["dlcc", *RIGID, "--tol", "0"], ("--tol", "'0'", "> 0")),
    (["dlcc", *RIGID, "--max-nodes", "1"], ("--max-nodes", "'1'", ">= 2")),
    (["dlcc", *RIGID, "--max-evaluations", "0"], ("--max-evaluations", "'0'", ">= 1")),
    (["dlcc", *RIGID, "--time-limit", "0"], ("--time-limit", "'0'", "> 0")),
    (["dlcc", *RIGID, "--method", "direct", "--intervals", "0"], ("--intervals", "'0'", ">= 4")),
    (["dlcc", *RIGID, "--method", "direct", "--intervals", "-3"], ("--intervals", "'-3'", ">= 4")),
    (["dlcc", *RIGID, "--method", "direct", "--intervals", "3"], ("--intervals", "'3'", ">= 4")),
    (["dlcc", *RIGID, "--refine", "--climb"], ("--refine", "--climb skips it")),
    (["dlcc", "--model", "stiff"], ("--model", "invalid choice")),
    (["paper", "--jobs", "0"], ("--jobs", "'0'", ">= 1")),
    (["paper", "--stiffness", "20", "-5"], ("--stiffness", "'-5'", "> 0")),
    (["paper", "--intervals", "2"], ("--intervals", "'2'", ">= 4")),
    (["solve"], ("required", "--model")),
    (["solve", *RIGID, "--payload", "13", "--stiffness", "20"], ("--stiffness", "'20'", "rigid", "--model flexible")),
    (["dlcc", *RIGID, "--stiffness", "5"], ("--stiffness", "'5'", "rigid", "--model flexible")),
    (["dlcc", "--model", "rigid", "--method", "increment", "--from-direct"], ("--from-direct", "--method bisect")),
    (["dlcc", "--model", "rigid", "--method", "increment", "--refine"], ("--refine", "--method direct")),
    (["dlcc", *RIGID, "--climb", "--from-direct"], ("--climb and --from-direct", "give one")),
    (["dlcc", *RIGID, "--method", "increment", "--climb"], ("--climb", "--method bisect")),
])
def test_misuse_exits_2_in_one_line_before_the_robot_is_built(capsys, no_robot, argv, names):
    assert main(argv + ["--quiet"]) == exitcodes.USAGE
    cap = capsys.readouterr()
    line = one_line(cap.err)
    assert line.startswith(f"cable-robot {argv[0]}: error: ") and cap.out == ""
    assert all(n in line for n in names), line


def test_help_exits_0(capsys):
    assert main(["dlcc", "--help"]) == exitcodes.OK
    assert "--intervals" in capsys.readouterr().out


def test_a_coarse_direct_grid_warns(capsys):
    rc = main(["dlcc", *RIGID, "--method", "direct", "--intervals", "10", "--json", "--quiet", "--no-rerun"])
    cap = capsys.readouterr()
    assert rc == exitcodes.OK and strict_loads(cap.out)["intervals"] == 10
    line = one_line(cap.err)
    assert line.startswith("cable-robot dlcc: warning: --intervals 10 under-resolves the direct DLCC")
    assert "--intervals 40" in line


def test_a_coarse_direct_grid_warning_is_in_the_json(capsys, tmp_path):
    """The warning is in the JSON, and the direct result is saved like the indirect one."""
    out = tmp_path / "d"
    assert main(["dlcc", *RIGID, "--method", "direct", "--intervals", "10", "--json", "--quiet", "--no-rerun",
                 "--out", str(out)]) == 0
    d = strict_loads(capsys.readouterr().out)
    assert "under-resolves" in d["warnings"][0] and d["method"] == "direct" and d["status"] == "SUCCESS"
    assert strict_loads((out / "dlcc.json").read_text())["dlcc_kg"] == d["dlcc_kg"]
    assert strict_loads((out / "dlcc_path.json").read_text())["method"] == "direct"


# ---------------------------------------------------------------------------------- --out
@pytest.mark.parametrize("argv", [["solve", *RIGID, "--payload", "13"], ["dlcc", *RIGID], ["paper"]])
def test_an_out_that_is_a_file_is_refused_up_front(capsys, tmp_path, no_robot, argv):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert main(argv + ["--out", str(f), "--quiet", "--no-rerun"]) == exitcodes.USAGE
    line = one_line(capsys.readouterr().err)
    assert str(f) in line and "existing file" in line


def test_a_ctrl_c_that_ipopt_swallows_ends_a_direct_dlcc_as_interrupted(capsys, tmp_path, monkeypatch):
    """IPOPT catches the KeyboardInterrupt of a Ctrl-C and returns its unfinished iterate
    (NonIpopt_Exception_Thrown). That iterate is no DLCC: nothing is printed or saved as one."""
    from cable_robot.solvers.method import DirectSolver

    def swallowing(self, *args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:  # as CasADi's IPOPT interface does: an unfinished iterate
            return types.SimpleNamespace(payload=23.75, summary=lambda: {"success": False, "status": "NLP_FAILED"},
                                         stats={"N": 40, "iterations": 6, "ipopt_status": "NonIpopt_Exception_Thrown"},
                                         save=lambda *a, **k: None)
        raise AssertionError("SIGINT did not arrive")

    monkeypatch.setattr(DirectSolver, "max_payload", swallowing)
    rc = main(["dlcc", *RIGID, "--method", "direct", "--json", "--quiet", "--no-rerun", "--out", str(tmp_path / "o")])
    cap = capsys.readouterr()
    assert rc == exitcodes.INTERRUPTED and cap.out == ""
    assert one_line(cap.err) == "cable-robot dlcc: interrupted"
    assert not (tmp_path / "o" / "dlcc.json").exists()


def test_a_ctrl_c_during_a_refinement_prints_the_grids_solved_before_it(capsys, tmp_path, monkeypatch, robot):
    """``dlcc --method direct --refine``: the refinement stops at the NLP a Ctrl-C interrupts
    (solvers.direct.max_payload_refined), and the grids solved before it stand. They are
    printed and saved as a partial result (status INTERRUPTED), not discarded."""
    from cable_robot.solvers.direct import solve_direct
    from cable_robot.solvers.dlcc_result import direct_dlcc
    from cable_robot.solvers.method import DirectSolver

    coarse = direct_dlcc(solve_direct(robot, "rigid", problem="max_payload", N=8))
    solved = dataclasses.replace(coarse, details=dict(coarse.details, refinement=[{"N": 40, "payload_kg": coarse.dlcc}]))

    def interrupted(self, *args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:  # as IPOPT does in the next grid; the refinement then stops
            return solved
        raise AssertionError("SIGINT did not arrive")

    monkeypatch.setattr(DirectSolver, "max_payload", interrupted)
    out = tmp_path / "o"
    rc = main(["dlcc", *RIGID, "--method", "direct", "--refine", "--json", "--quiet", "--no-rerun", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == exitcodes.INTERRUPTED
    printed = json.loads(cap.out)
    assert printed["search_status"] == "INTERRUPTED" and printed["payload_kg"] == pytest.approx(coarse.dlcc)
    assert "during the grid after N = 40" in printed["message"]
    assert json.loads((out / "dlcc.json").read_text())["payload_kg"] == pytest.approx(coarse.dlcc)
    assert "interrupted: partial result" in one_line(cap.err)


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_an_out_where_nothing_can_be_created_is_refused_up_front(capsys, no_robot):
    """os.access says yes to root in /proc: the check makes (and removes) a directory there."""
    assert main(["solve", *RIGID, "--payload", "13", "--out", "/proc/cable-robot-x", "--quiet",
                 "--no-rerun"]) == exitcodes.USAGE
    line = one_line(capsys.readouterr().err)
    assert "/proc/cable-robot-x" in line and ("nothing can be created in /proc" in line or "not writable" in line)


def test_the_out_check_leaves_nothing_behind(tmp_path):
    from cable_robot.app.command_support import check_out

    check_out(tmp_path / "new" / "dir")
    assert list(tmp_path.iterdir()) == []


def _deny(*args, **kwargs):
    raise PermissionError(13, "Permission denied", "o/x")


def test_a_failed_solve_write_exits_3_with_the_result_printed(capsys, tmp_path, monkeypatch):
    import cable_robot.solvers.result as result_mod

    monkeypatch.setattr(result_mod.TrajectoryResult, "save", _deny)
    out = tmp_path / "o"
    rc = main(["solve", *RIGID, "--payload", "13", "--json", "--quiet", "--no-rerun", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == exitcodes.NOT_SAVED and strict_loads(cap.out)["success"] is True
    line = one_line(cap.err)
    assert line.startswith("cable-robot solve: error: could not write") and str(out) in line
    assert "Permission denied" in line and "printed above" in line


def test_a_failed_dlcc_write_exits_3_with_the_search_printed(capsys, tmp_path, monkeypatch):
    import cable_robot.atomic as atomic

    monkeypatch.setattr(atomic, "write_json_atomic", _deny)
    out = tmp_path / "o"
    rc = main(["dlcc", *RIGID, "--climb", "--max-nodes", "2", "--json", "--quiet", "--no-rerun", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == exitcodes.NOT_SAVED and strict_loads(cap.out)["search_status"] == "START_INFEASIBLE"
    verdict, line = cap.err.strip().splitlines()  # the search's verdict, then what could not be written
    assert "already infeasible" in verdict and "Traceback" not in cap.err
    assert line.startswith("cable-robot dlcc: error: could not write") and str(out) in line
    assert "Permission denied" in line


def test_a_failed_study_write_exits_3_with_the_summary_printed(capsys, tmp_path, monkeypatch):
    import cable_robot.app.study.report as report
    import cable_robot.app.study.run as study_mod

    fake = types.SimpleNamespace(summary=lambda: {"dlcc": [], "x": float("nan")}, table=lambda: "table",
                                 checks={"all_converged": True})
    monkeypatch.setattr(study_mod, "run_study", lambda robot, cfg, progress=None, jobs=1, executor=None: fake)
    monkeypatch.setattr(report, "write_study", _deny)
    out = tmp_path / "study"
    rc = main(["paper", "--out", str(out), "--json", "--quiet", "--no-rerun", "--jobs", "1"])
    cap = capsys.readouterr()
    assert rc == exitcodes.NOT_SAVED and strict_loads(cap.out) == {"dlcc": [], "x": None}
    assert str(out) in one_line(cap.err)


def test_a_failed_recording_exits_3_after_the_verdict(capsys, tmp_path, monkeypatch):
    import cable_robot.app.recording as recording

    monkeypatch.setattr(recording, "record_trajectory", _deny)
    rc = main(["solve", *RIGID, "--payload", "13", "--json", "--quiet", "--rerun", str(tmp_path / "r.rrd")])
    cap = capsys.readouterr()
    assert rc == exitcodes.NOT_SAVED and strict_loads(cap.out)["success"] is True
    line = one_line(cap.err)
    assert line.startswith(f"cable-robot solve: error: could not write the rerun recording {tmp_path / 'r.rrd'}")
    assert "--no-rerun" in line


# ---------------------------------------------------------------------------------- interrupts
def test_an_interrupted_dlcc_prints_and_saves_the_partial_search(capsys, tmp_path, interrupt_solve):
    """Ctrl-C in the 2nd try: the 1st try is printed and written (incomplete), exit 130."""
    interrupt_solve(2)
    out = tmp_path / "o"
    rc = main(["dlcc", *RIGID, "--climb", "--m0", "13", "--step", "3", "--json", "--quiet", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == exitcodes.INTERRUPTED
    d = strict_loads(cap.out)
    assert d["search_status"] == "INTERRUPTED" and d["incomplete"] is True and d["success"] is False
    assert d["dlcc_kg"] == 13.0 and d["upper_kg"] is None and [t["payload"] for t in d["tries"]] == [13.0]
    assert strict_loads((out / "dlcc.json").read_text()) == d and (out / "dlcc_path.npz").is_file()
    line = one_line(cap.err)
    assert line.startswith("cable-robot dlcc: interrupted") and "at least 13 kg" in line
    assert not (out / "dlcc.rrd").exists()  # the user asked to stop: no recording


def test_sigterm_is_an_interrupt_and_the_handlers_are_restored(capsys, monkeypatch):
    from cable_robot.solvers.tpbvp import TPBVPSolver

    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    real, calls = TPBVPSolver.solve, []

    def solve(self, *args, **kwargs):
        calls.append(args[0])
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGTERM)  # main's handler raises KeyboardInterrupt here
            time.sleep(5)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(TPBVPSolver, "solve", solve)
    rc = main(["dlcc", *RIGID, "--climb", "--m0", "13", "--step", "3", "--quiet", "--no-rerun"])
    cap = capsys.readouterr()
    assert rc == exitcodes.INTERRUPTED and "(interrupted: partial)" in cap.out
    assert one_line(cap.err).startswith("cable-robot dlcc: interrupted")
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before


def test_an_interrupt_a_library_swallows_still_exits_130(capsys, monkeypatch):
    """IPOPT turns Ctrl-C into a failed solve; the command then ends as interrupted, not 0/1."""
    from cable_robot.solvers.tpbvp import TPBVPSolver

    real = TPBVPSolver.solve

    def solve(self, *args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:  # swallowed, as a C library would
            pass
        return real(self, *args, **kwargs)

    monkeypatch.setattr(TPBVPSolver, "solve", solve)
    rc = main(["solve", *RIGID, "--payload", "13", "--json", "--quiet", "--no-rerun"])
    cap = capsys.readouterr()
    assert rc == exitcodes.INTERRUPTED and strict_loads(cap.out)["success"] is True
    assert one_line(cap.err) == "cable-robot solve: interrupted"


def test_an_interrupted_solve_is_one_line(capsys, interrupt_solve):
    interrupt_solve(1)
    assert main(["solve", *RIGID, "--payload", "13", "--quiet", "--no-rerun"]) == exitcodes.INTERRUPTED
    cap = capsys.readouterr()
    assert one_line(cap.err) == "cable-robot solve: interrupted" and cap.out == ""


def _session_processes(sid: int) -> list[str]:
    """Live (not zombie) processes of session ``sid``, from /proc."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = open(f"/proc/{pid}/stat").read()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()  # state ppid pgrp session ...
        if int(fields[3]) == sid and fields[0] != "Z":
            found.append(f"{pid} {stat.split(')')[0]})")
    return found


def run_and_signal(argv, marker: str, tmp_path, delay: float, sig=signal.SIGINT):
    """Start ``cable-robot argv`` in its own session, wait for ``marker`` on stderr, then signal
    the whole process group (as Ctrl-C does); returns (exit status, stdout, stderr after the signal)."""
    p = subprocess.Popen([sys.executable, "-P", "-m", "cable_robot.app.cli", *argv], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in p.stderr] + [lines.put(None)], daemon=True).start()
    deadline = time.monotonic() + 120
    try:
        while True:
            line = lines.get(timeout=max(0.1, deadline - time.monotonic()))
            assert line is not None, f"ended before {marker!r}"
            if marker in line:
                break
        time.sleep(delay)
        os.killpg(p.pid, sig)
        out = p.stdout.read()
        rc = p.wait(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    err = []
    while (line := lines.get(timeout=10)) is not None:
        err.append(line)
    for _ in range(100):  # the session empties once the workers and multiprocessing's helpers are gone
        left = _session_processes(p.pid)
        if not left:
            break
        time.sleep(0.1)
    assert not left, left
    return rc, out, "".join(err)


def test_an_interrupt_that_left_code_run_from_a_string_still_exits_130_under_python_m(tmp_path):
    """CPython marks a KeyboardInterrupt that leaves ``exec`` of a string (dataclasses and named
    tuples build their methods so, in the imports of Dask) even when it is caught, and ``python -m``
    then ends killed by SIGINT (status -2; seen in CI, a Ctrl-C while Dask was imported). The CLI
    clears the mark. A module run with ``python -m`` whose command raises the interrupt so."""
    (tmp_path / "interrupted_by_exec.py").write_text(
        "import cable_robot.app.cli as cli\n"
        "cli.cmd_info = lambda args: exec('raise KeyboardInterrupt')\n"
        "raise SystemExit(cli.main(['info']))\n")
    p = subprocess.run([sys.executable, "-m", "interrupted_by_exec"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == exitcodes.INTERRUPTED, (p.returncode, p.stderr)
    assert p.stderr.strip().splitlines()[-1] == "cable-robot info: interrupted" and "Traceback" not in p.stderr


def test_ctrl_c_of_a_dlcc_subprocess(tmp_path):
    rc, out, err = run_and_signal(["dlcc", *RIGID, "--climb", "--m0", "20", "--step", "1", "--no-rerun", "--out", "o"],
                                   "try 1:", tmp_path, delay=0.5)
    assert rc == exitcodes.INTERRUPTED and "Traceback" not in err
    mine = [x for x in err.splitlines() if x.startswith("cable-robot")]
    assert len(mine) == 1 and mine[0].startswith("cable-robot dlcc: interrupted: partial result"), err
    assert "(interrupted: partial)" in out and " 20.0000 kg  ok" in out
    assert strict_loads((tmp_path / "o" / "dlcc.json").read_text())["incomplete"] is True


def test_ctrl_c_of_the_paper_study_with_workers(tmp_path):
    """Ctrl-C while the local cluster starts (the line comes before it; a start takes seconds):
    the workers ignore it, the driver holds it until the cluster is up, then stops them;
    one line, no traceback. (It was lost while the driver ignored SIGINT for the start.)
    A Ctrl-C while the workers run: tests/test_sweep.py."""
    rc, out, err = run_and_signal(["paper", "--stiffness", "--jobs", "2", "--no-verify", "--no-figures",
                                    "--no-rerun", "--tol", "1", "--out", "study"], "[paper] 2 jobs", tmp_path,
                                   delay=0.5)
    assert rc == exitcodes.INTERRUPTED and "Traceback" not in err and out == ""
    assert err.strip().splitlines()[-1] == "cable-robot paper: interrupted", err
    assert not (tmp_path / "study" / "summary.json").exists()


# ---------------------------------------------------------------------------------- strict JSON
def test_a_failed_solve_is_strict_json_on_stdout_and_on_disk(capsys, tmp_path):
    """40 kg (rest) diverges: no NaN/Infinity anywhere, the solver's status kept, and a hint."""
    out = tmp_path / "o"
    rc = main(["solve", *RIGID, "--payload", "40", "--json", "--quiet", "--no-rerun", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == exitcodes.FAILED
    d = strict_loads(cap.out)
    assert d["success"] is False and d["status"] != "SUCCESS" and d["message"]
    assert "21.37 kg above the static capacity 18.63 kg" in d["hint"] and "cable-robot dlcc" in d["hint"]
    assert strict_loads((out / "result.json").read_text())["status"] == d["status"]
    line = one_line(cap.err)
    assert f"not converged ({d['status']})" in line and "hint: 40 kg is 21.37 kg above" in line


def test_an_infeasible_dlcc_is_strict_json(capsys, tmp_path):
    out = tmp_path / "o"
    rc = main(["dlcc", *RIGID, "--climb", "--max-nodes", "2", "--json", "--quiet", "--no-rerun", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == exitcodes.FAILED
    d = strict_loads(cap.out)
    assert d["dlcc_kg"] is None and d["search_status"] == "START_INFEASIBLE" and d["incomplete"] is False
    assert strict_loads((out / "dlcc.json").read_text()) == d


def test_a_hold_dlcc_start_above_the_static_capacity_is_strict_json(capsys):
    assert main(["dlcc", *RIGID, "--climb", "--boundary", "hold", "--m0", "20", "--json", "--quiet", "--no-rerun"]) == 1
    d = strict_loads(capsys.readouterr().out)
    assert d["tries"][0]["status"] == "STATIC_CAPACITY" and d["dlcc_kg"] is None


# ---------------------------------------------------------------------------------- diagnosis
def test_a_hold_solve_above_the_static_capacity_is_refused_unsolved(capsys, monkeypatch):
    from cable_robot.solvers.tpbvp import TPBVPSolver

    def solve(self, *args, **kwargs):
        raise AssertionError("solved a hold payload above the static capacity")

    monkeypatch.setattr(TPBVPSolver, "solve", solve)
    t0 = time.perf_counter()
    rc = main(["solve", *RIGID, "--boundary", "hold", "--payload", "20", "--json", "--quiet", "--no-rerun"])
    cap = capsys.readouterr()
    assert rc == exitcodes.FAILED and time.perf_counter() - t0 < 30
    d = strict_loads(cap.out)
    assert (d["status"], d["success"], d["boundary"]) == ("STATIC_CAPACITY", False, "hold")
    assert "20 kg exceeds the static capacity 18.63 kg" in d["message"]
    assert one_line(cap.err).startswith("cable-robot solve: infeasible (STATIC_CAPACITY): 20 kg exceeds")


def test_a_reader_that_goes_away_ends_the_output_quietly():
    """`cable-robot info | head -1`: stdout's reader is gone before the robot is printed. The
    command stops with status 0 and no traceback (a broken pipe is no error of the user's)."""
    proc = subprocess.Popen([sys.executable, "-P", "-c", "from cable_robot.app.cli import main; "
                             "raise SystemExit(main(['info']))"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    proc.stdout.close()  # before the child has imported anything, let alone printed
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 0, err
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


# ------------------------------------------------- the edges issue's table, by mechanism
# Each case of the table (its number in a comment) and, for each mechanism, one it does not list.
# Two live beside the mechanism they test, where a private cache or process group is at hand:
# case 8 (a poisoned library) in tests/test_cache_faults.py (..._kills_its_loader_..., and a
# library that computes wrong numbers), case 12 (Ctrl-C while a compile starts) in
# tests/test_children.py and tests/test_cache_faults.py; the fuzzed robot files in
# tests/test_fuzz_robot_files.py.
def _robot_with(tmp_path, edit, name="edited"):
    """A copy of the bundled robot whose URDF text went through ``edit``; its TOML path."""
    from cable_robot.config import default_robot_path, robot_files

    toml, _, urdf = robot_files(default_robot_path())
    (tmp_path / f"{name}.urdf").write_text(edit(urdf.read_text()))
    text = toml.read_text().replace(urdf.name, f"{name}.urdf")
    (tmp_path / f"{name}.toml").write_text(text)
    return tmp_path / f"{name}.toml"


def _info_fails(capsys, robot) -> str:
    assert main(["info", "--robot", str(robot)]) == exitcodes.USAGE
    return one_line(capsys.readouterr().err)


@pytest.mark.parametrize("edit, words", [
    # 1: joint_y's parent changed to the platform: a loop through the chain (it hung before)
    (lambda t: t.replace('<parent link="link_x" />', '<parent link="platform" />', 1),
     ["joints ['joint_y'", "form a loop", "must be a tree"]),
    # not in the table: a link that hangs from nothing (a second root)
    (lambda t: t.replace("</robot>", '<link name="spare" /></robot>'), ["separate roots", "'spare'"]),
])
def test_a_urdf_that_is_no_tree_is_refused_in_one_line(capsys, tmp_path, edit, words):
    line = _info_fails(capsys, _robot_with(tmp_path, edit))
    assert all(w in line for w in words), line


@pytest.mark.parametrize("edit, words", [
    # 2: a negative moment of inertia (accepted and solved before)
    (lambda t: t.replace('ixx="0.0631683259647"', 'ixx="-0.0631683259647"'), ["not positive definite", "ixx="]),
    # not in the table: moments no mass distribution has, and a product of inertia that makes it indefinite
    (lambda t: t.replace('izz="0.126266503872"', 'izz="0.3"'), ["triangle inequality", "0.3 exceeds"]),
    (lambda t: t.replace('ixy="0"', 'ixy="0.2"', 1), ["not positive definite"]),
])
def test_an_unphysical_inertia_is_refused_in_one_line(capsys, tmp_path, edit, words):
    line = _info_fails(capsys, _robot_with(tmp_path, edit))
    assert all(w in line for w in words) and "link 'platform'" in line, line


@pytest.mark.parametrize("path, kind", [("/dev/zero", "a character device"), ("/dev/null", "a character device")])
def test_a_robot_path_that_is_a_device_is_named_as_one(capsys, path, kind):  # 3
    line = _info_fails(capsys, path)
    assert f"{path} is {kind}, not a regular file" in line and "does not exist" not in line, line


def test_a_urdf_key_naming_a_fifo_is_named_as_one(capsys, tmp_path):  # not in the table
    robot = _robot_with(tmp_path, lambda t: t)
    os.mkfifo(tmp_path / "pipe.urdf")
    robot.write_text(robot.read_text().replace("edited.urdf", "pipe.urdf"))
    line = _info_fails(capsys, robot)  # reading a FIFO would block: it must not be opened
    assert "pipe.urdf" in line and "is a FIFO (named pipe), not a regular file" in line, line


def _recording(path: Path) -> Path:
    """A small complete recording (rerun writes its footer when the stream is closed)."""
    import rerun as rr

    rec = rr.RecordingStream("faults")
    rec.save(str(path))
    for i in range(40):
        rec.set_time("time", duration=0.01 * i)
        rec.log("traj/torque/motor_0/tau", rr.Scalars(float(i)))
    rec.disconnect()
    return path


@pytest.mark.parametrize("keep", [1 / 3, -1])  # 5: cut to a third; not in the table: only the last byte gone
def test_a_truncated_recording_is_refused_in_one_line(capfd, tmp_path, keep):
    full = _recording(tmp_path / "full.rrd").read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(full[:int(len(full) * keep)] if keep > 0 else full[:-1])
    assert main(["view", "--print", str(cut)]) == exitcodes.USAGE
    out, err = capfd.readouterr()  # file-descriptor level: rerun's Rust log lines must not leak either
    line = one_line(err)
    assert "is incomplete: it has no footer" in line and "write it again" in line and out == "", (out, err)
    assert main(["view", "--print", str(tmp_path / "full.rrd")]) == exitcodes.OK


@pytest.mark.parametrize("make, kind", [  # 6: a directory and a FIFO; not in the table: a text file
    (lambda p: p.mkdir(), "is a directory, not a regular file"),
    (lambda p: os.mkfifo(p), "is a FIFO (named pipe), not a regular file"),
    (lambda p: p.write_text("# not a recording\n"), "is not a readable rerun recording"),
])
def test_view_names_what_it_was_given_instead_of_a_recording(capfd, tmp_path, make, kind):
    target = tmp_path / "x.rrd"
    make(target)
    assert main(["view", str(target)]) == exitcodes.USAGE
    line = one_line(capfd.readouterr().err)
    assert kind in line and "no such file" not in line, line


def _fake_viewer(tmp_path, monkeypatch, script: str) -> None:
    """A ``rerun`` executable on PATH that runs ``script`` (sh), and a DISPLAY set."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    exe = bin_dir / "rerun"
    exe.write_text(f"#!/bin/sh\n{script}\n")
    exe.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("DISPLAY", ":99")


def test_a_viewer_that_dies_at_once_is_an_error_with_its_words(capsys, tmp_path, monkeypatch):  # 7
    _fake_viewer(tmp_path, monkeypatch, 'echo "Error: Failed to open connection to X server" >&2; exit 1')
    assert main(["view", str(_recording(tmp_path / "r.rrd"))]) == exitcodes.FAILED
    cap = capsys.readouterr()
    line = one_line(cap.err)
    assert "exited at once (status 1)" in line and "Failed to open connection to X server" in line, line
    assert "':99'" in line and "--web" in line and "started" not in cap.out


def test_a_viewer_that_stays_up_is_started(capsys, tmp_path, monkeypatch):  # not in the table
    from cable_robot.app import view

    monkeypatch.setattr(view, "VIEWER_GRACE_S", 0.5)
    _fake_viewer(tmp_path, monkeypatch, "exec sleep 30")
    assert main(["view", str(_recording(tmp_path / "r.rrd"))]) == exitcodes.OK
    out = capsys.readouterr().out
    assert "started the rerun viewer" in out, out
    pid = int(out.rsplit("(pid ", 1)[1].split(")")[0])
    os.kill(pid, signal.SIGKILL)


def test_a_sweep_table_that_is_no_parquet_is_refused_in_one_line(capsys, tmp_path, no_robot):  # 9
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "points.parquet").write_text("garbage\n")
    assert main(["sweep", "--quiet", "--out", "s", "--stiffness", "rigid", "--tf", "1"]) == exitcodes.USAGE
    line = one_line(capsys.readouterr().err)
    assert "points.parquet is not a readable sweep table" in line and "mv " in line, line
    assert (tmp_path / "s" / "points.parquet").read_text() == "garbage\n"


def test_a_sweep_settings_file_that_is_no_json_is_refused_in_one_line(capsys, tmp_path, no_robot):  # not listed
    from cable_robot.app.sweep.store import PointStore
    from cable_robot.app.sweep.worker import SweepSettings

    st = PointStore(tmp_path / "s", SweepSettings())
    st.add({"key": "a", "robot": "r", "robot_id": "r-1", "robot_file": "/r.toml", "model": "rigid",
            "stiffness": None, "tf": 1.0, "boundary": "rest", "status": "ok", "attempt": 1})
    st.close()
    (tmp_path / "s" / "sweep.json").write_text("{")
    assert main(["sweep", "--quiet", "--out", "s", "--stiffness", "rigid", "--tf", "1"]) == exitcodes.USAGE
    assert "sweep.json is not readable JSON" in one_line(capsys.readouterr().err)


def test_a_sweep_that_never_reached_its_cluster_leaves_no_settings_behind(capsys, tmp_path, monkeypatch):  # 10
    import contextlib

    import cable_robot.app.sweep.run as sweep_run
    from cable_robot.errors import ClusterError

    @contextlib.contextmanager
    def unreachable(executor, *args, **kwargs):
        raise ClusterError(f"cannot reach the Dask scheduler at {executor!r} (refused)")
        yield

    monkeypatch.setattr(sweep_run, "client_for", unreachable)
    argv = ["sweep", "--quiet", "--no-rerun", "--scheduler", "tcp://127.0.0.1:9", "--out", "s", "--stiffness",
            "rigid", "--tf", "1", "--boundary", "hold"]
    assert main(argv) == exitcodes.USAGE
    assert "cannot reach the Dask scheduler" in one_line(capsys.readouterr().err)
    assert not (tmp_path / "s" / "sweep.json").exists() and not (tmp_path / "s" / "points.parquet").exists()
    # so a rerun with other settings is not refused for points that do not exist
    assert main([*argv, "--tol", "0.5"]) == exitcodes.USAGE
    assert "other settings" not in capsys.readouterr().err


def test_a_result_pair_that_cannot_be_replaced_keeps_the_old_pair(capsys, tmp_path):  # 4
    """The new result.npz must not stay beside a stale result.json; the recording is still
    written, and the one failure is one line (exit 3) after the printed result."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "result.npz").write_bytes(b"old arrays")
    (out / "result.json").mkdir()  # cannot be replaced by a file
    assert main(["solve", *RIGID, "--payload", "13", "--quiet", "--json", "--out", str(out)]) == exitcodes.NOT_SAVED
    cap = capsys.readouterr()
    assert strict_loads(cap.out)["success"] is True  # printed before the save failed
    line = one_line(cap.err)
    assert "could not write the result into" in line and "recording" not in line, line
    assert (out / "result.npz").read_bytes() == b"old arrays" and (out / "solve.rrd").is_file()
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "result.npz", "solve.rrd"]


def test_a_recording_that_was_not_written_is_in_the_same_line(capsys, tmp_path):  # not in the table
    out = tmp_path / "o"
    out.mkdir()
    (out / "result.json").mkdir()
    (tmp_path / "afile").write_text("x")
    argv = ["solve", *RIGID, "--payload", "13", "--quiet", "--out", str(out), "--rerun", str(tmp_path / "afile" / "r.rrd")]
    assert main(argv) == exitcodes.NOT_SAVED
    line = one_line(capsys.readouterr().err)
    assert "could not write the result into" in line and "and could not write the rerun recording" in line, line


def _short_move_robot(tmp_path) -> Path:
    from cable_robot.config import default_robot_path, robot_files

    toml, _, urdf = robot_files(default_robot_path())
    (tmp_path / "short.urdf").write_text(urdf.read_text())
    text = toml.read_text().replace(urdf.name, "short.urdf")
    lines = [("tf = 0.05" if ln.strip().startswith("tf =") else ln) for ln in text.splitlines()]
    (tmp_path / "short.toml").write_text("\n".join(lines) + "\n")
    return tmp_path / "short.toml"


def test_a_move_too_short_is_named_and_its_diverged_iterate_is_no_result(capsys, tmp_path):  # 11
    """tf = 0.05 s: the solve diverges; the JSON says so without the diverged iterate's numbers
    as results (they are under last_iterate), and the hint names the duration and the motor line."""
    rc = main(["solve", "--robot", str(_short_move_robot(tmp_path)), *RIGID, "--payload", "13", "--json",
               "--quiet", "--no-rerun"])
    cap = capsys.readouterr()
    d = strict_loads(cap.out)
    assert rc == exitcodes.FAILED and d["success"] is False
    assert all(d[k] is None for k in ("min_tension_N", "peak_torque_ratio")) and "min_tension_N" in d["last_iterate"]
    assert "too short for the motors" in d["hint"] and "tf = 0.05 s" in d["hint"]
    line = one_line(cap.err)
    assert "not converged" in line and "too short for the motors" in line


def test_a_search_whose_start_cannot_succeed_names_the_duration(capsys, tmp_path):  # not in the table
    # the default search: the direct NLP first (N = 20, the coarsest grid without a warning), which fails, then
    # the climb from m0, whose every try fails
    rc = main(["dlcc", "--robot", str(_short_move_robot(tmp_path)), *RIGID, "--intervals", "20", "--json", "--quiet",
               "--no-rerun"])
    cap = capsys.readouterr()
    d = strict_loads(cap.out)
    assert rc == exitcodes.FAILED and d["search_status"] == "START_INFEASIBLE"
    assert "too short for the motors" in d["hint"]
    assert "too short for the motors" in one_line(cap.err)
