"""Interrupt-safe child processes: compilers, the bridge and smoke tests run in a session of their own.

:func:`run_child` starts a program in a new session and captures its output. On any
exception in the parent (Ctrl-C, SIGTERM, a timeout) the whole process group is
terminated, then killed, before the exception goes on, so that no compiler outlives the
command that started it. :func:`kill_children` does the same for the children other
threads are waiting for. Split out of :mod:`.artefacts`, which re-exports these names.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable, Iterator

#: Child-process test of a shared library: dlopen it.
DLOPEN_TEST = "import ctypes, sys; ctypes.CDLL(sys.argv[1])"

#: Child-process test of CasADi externals against the Functions they were generated from:
#: ``python -c EXTERNAL_VM_TEST LIB REF_DIR NAME...`` loads each external from LIB and its
#: Function from ``REF_DIR/NAME.casadi``, evaluates both on the same seeded sample inputs
#: (uniform in [-1, 1], every structural nonzero) and exits non-zero with the largest
#: difference if they disagree beyond rounding.
EXTERNAL_VM_TEST = (
    "import sys, numpy as np, casadi as ca\n"
    "lib, ref = sys.argv[1], sys.argv[2]\n"
    "rng = np.random.default_rng(20261218)\n"
    "for n in sys.argv[3:]:\n"
    "    f, g = ca.external(n, lib), ca.Function.load(ref + '/' + n + '.casadi')\n"
    "    args = [ca.DM(f.sparsity_in(i), rng.uniform(-1.0, 1.0, f.nnz_in(i))) for i in range(f.n_in())]\n"
    "    for k, (a, b) in enumerate(zip(f.call(args), g.call(args))):\n"
    "        a, b = np.array(ca.densify(a)), np.array(ca.densify(b))\n"
    "        scale = max(1.0, float(np.nanmax(np.abs(np.where(np.isfinite(b), b, 0.0)), initial=0.0)))\n"
    "        if not np.allclose(a, b, rtol=1e-6, atol=1e-9 * scale, equal_nan=True):\n"
    "            d = float(np.nanmax(np.abs(a - b))) if a.size else 0.0\n"
    "            sys.exit(f'{n} output {k} differs from the CasADi virtual machine by {d:.3g} on sample inputs')\n"
)


def one_line(exc: BaseException | str, limit: int = 200) -> str:
    """The first non-empty line of an exception message (or string), cut to ``limit`` characters."""
    text = str(exc).strip()
    line = next((ln.strip() for ln in text.splitlines() if ln.strip()), type(exc).__name__ if
                isinstance(exc, BaseException) else "")
    return line if len(line) <= limit else line[:limit - 3] + "..."


def _group_alive(pgid: int) -> bool:
    """Whether a process group has a live (not zombie) member; Linux /proc, else ``killpg(0)``."""
    try:
        entries = os.listdir("/proc")
    except OSError:
        entries = None
    if entries is None:
        try:
            os.killpg(pgid, 0)
        except (ProcessLookupError, PermissionError):
            return False
        return True
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if len(fields) > 2 and fields[2] == str(pgid) and fields[0] not in ("Z", "X"):
            return True
    return False


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGTERM the child's process group, SIGKILL it if still alive after 2 s, reap the child."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            break
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            proc.poll()
            if not _group_alive(proc.pid):
                break
            time.sleep(0.02)
        else:
            continue
        break
    with contextlib.suppress(Exception):
        proc.wait(timeout=1.0)


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While a child runs, turn a default-handled SIGTERM into SystemExit(143) (main thread only)."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the block runs (main thread only; elsewhere the main
    thread gets them anyway), then deliver them again to the handlers they would have met.

    The handlers are Python-level: a signal that arrives is recorded, not acted on, and
    :func:`signal.raise_signal` sends it again once the old handlers are back, so the
    exception (KeyboardInterrupt, SystemExit) is raised right after the block.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum, frame):
        held.append(signum)

    old = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(sig) is not None:  # None: a handler set outside Python, left alone
                old[sig] = signal.signal(sig, hold)
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(held):
            signal.raise_signal(sig)


_LIVE: set = set()
_LIVE_LOCK = threading.Lock()


def kill_children() -> None:
    """Kill the process group of every child :func:`run_child` is running, in any thread.

    A thread's child does not see the main thread's Ctrl-C; whoever catches it (e.g.
    :func:`cable_robot.solvers.precompile.precompile`) calls this before waiting for the
    threads, so that no compiler is left running.
    """
    with _LIVE_LOCK:
        live = list(_LIVE)
    for proc in live:
        _kill_group(proc)


def run_child(args: list[str], *, timeout: float | None = None, cwd: Path | None = None,
              on_start: Callable[[subprocess.Popen], None] | None = None) -> subprocess.CompletedProcess:
    """Run a program in its own session, capture its output (text), kill its group on any exception.

    Args:
        args: Program and arguments (never a shell string).
        timeout: Seconds before ``subprocess.TimeoutExpired`` (None: no limit).
        cwd: Working directory of the child.
        on_start: Called with the Popen object once it runs (tests use it to see the pid).

    Raises:
        OSError: The program cannot be started.
    """
    with _sigterm_raises():
        proc = None
        try:
            # a Ctrl-C or SIGTERM that lands while the child starts is held until the child is
            # registered, then raised here, inside the cleanup (a busy machine can run the child
            # long before Popen returns to us: the signal used to escape and orphan it)
            with _signals_held():
                proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, errors="replace", cwd=cwd,
                                        start_new_session=True)
                with _LIVE_LOCK:
                    _LIVE.add(proc)
            if on_start is not None:
                on_start(proc)
            out, err = proc.communicate(timeout=timeout)
        except BaseException:
            if proc is not None:
                _kill_group(proc)
            raise
        finally:
            if proc is not None:
                with _LIVE_LOCK:
                    _LIVE.discard(proc)
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


def describe_exit(proc: subprocess.CompletedProcess) -> str:
    """``"killed by SIGBUS"`` or ``"exit 1: <last line of its output>"``."""
    rc = proc.returncode
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    lines = [ln for ln in ((proc.stderr or "") + "\n" + (proc.stdout or "")).splitlines() if ln.strip()]
    return f"exit {rc}" + (f": {one_line(lines[-1])}" if lines else "")


def smoke_test(code: str, *args: str, timeout: float = 300.0) -> str | None:
    """Run ``python -P -c code args...`` in a child; None if it exits 0, else why not.

    Skipped (None) where there is no Python executable to run (an embedded interpreter).
    """
    if not sys.executable:
        return None
    try:
        proc = run_child([sys.executable, "-P", "-c", code, *args], timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"test did not finish in {timeout:.0f} s"
    except OSError as exc:
        return f"cannot run the test: {one_line(exc)}"
    return None if proc.returncode == 0 else describe_exit(proc)
