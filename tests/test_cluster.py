"""The Dask executor of sweeps and studies: local cluster, retries, unreachable schedulers."""

from __future__ import annotations

import concurrent.futures as cf
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from cable_robot.app.cluster import Runner, client_for, open_client
from cable_robot.errors import CableRobotError, ClusterError


def _die():
    os._exit(3)


def _sigint_bits(pid="self") -> tuple[int, int]:
    """(ignored, blocked) of SIGINT in a process, from /proc."""
    status = dict(line.split(":\t", 1) for line in open(f"/proc/{pid}/status").read().splitlines())
    bit = 1 << (signal.SIGINT - 1)
    return int(bool(int(status["SigIgn"], 16) & bit)), int(bool(int(status["SigBlk"], 16) & bit))


def _pid_and_threads():
    return os.getpid(), os.environ.get("OPENBLAS_NUM_THREADS")


def _sigint_blocked_in_task():
    return _sigint_bits()[1]


def test_a_local_cluster_runs_single_threaded_workers_and_gives_up_on_a_task_that_kills_twice():
    with open_client(workers=1) as client:
        r = Runner(client)
        f = r.submit(_pid_and_threads, key="probe")
        done, _ = r.wait({f}, timeout=60)
        pid, threads = f.result()
        assert pid != os.getpid() and threads == "1"
        if sys.platform.startswith("linux"):  # the workers never see a Ctrl-C (and the driver does)
            assert r.submit(_sigint_blocked_in_task, key="sigint").result(timeout=60) == 1
            assert _sigint_bits()[1] == 0
        bad = r.submit(_die, key="die")
        for _ in range(120):
            done, _ = r.wait({bad}, timeout=1)
            if done:
                break
        assert done and r.is_killed_worker(bad.exception())  # retried once, then KilledWorker
        after = r.submit(_pid_and_threads, key="after")  # the nanny restarted the worker
        assert after.result(timeout=60)[0] != pid


def test_an_unreachable_scheduler_is_one_clear_error():
    with pytest.raises(ClusterError) as exc:
        with open_client("tcp://127.0.0.1:9", timeout=2):
            pass
    assert isinstance(exc.value, CableRobotError) and "tcp://127.0.0.1:9" in str(exc.value)
    assert "dask scheduler" in str(exc.value)


def test_a_concurrent_futures_executor_serves_as_is():
    with cf.ThreadPoolExecutor(1) as ex, client_for(ex) as same:
        assert same is ex
        r = Runner(ex)
        f = r.submit(sum, [1, 2])
        assert r.wait({f}, timeout=5)[0] == {f} and f.result() == 3 and not r.is_killed_worker(ValueError())
    with pytest.raises(ClusterError, match="executor"):
        Runner("not an executor")


_FORKSERVER_PROBE = textwrap.dedent("""
    import os, signal, time
    from multiprocessing import forkserver
    import dask
    from cable_robot.app import cluster

    got = []
    signal.signal(signal.SIGINT, lambda s, f: got.append(s))
    real = forkserver.ensure_running

    def start_with_a_ctrl_c():  # a Ctrl-C while the server is spawned
        real()
        os.kill(os.getpid(), signal.SIGINT)

    forkserver.ensure_running = start_with_a_ctrl_c
    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
        cluster.start_forkserver()
    for _ in range(100):
        if got:
            break
        time.sleep(0.01)
    def bits(pid):
        status = dict(line.split(":\\t", 1) for line in open(f"/proc/{pid}/status").read().splitlines())
        return int(status["SigBlk"], 16) >> (signal.SIGINT - 1) & 1
    print(len(got), bits(forkserver._forkserver._forkserver_pid), bits("self"))
""")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_fork_server_blocks_sigint_and_a_ctrl_c_during_its_start_is_not_lost():
    """The local workers' parent blocks SIGINT (and hands that to the workers), while the
    driver keeps its handler throughout: a Ctrl-C during the start reaches it once,
    afterwards. (It was lost while the driver ignored SIGINT for the start.) Run in the
    repository's root, where ``cable_robot`` is also the source tree: nothing of it may be
    imported by the server (Python 3.11's server has the current directory on sys.path)."""
    p = subprocess.run([sys.executable, "-P", "-c", _FORKSERVER_PROBE], capture_output=True, text=True, timeout=180,
                       cwd=Path(__file__).resolve().parents[1])
    assert p.returncode == 0, p.stderr
    handled, blocked_in_server, blocked_in_driver = map(int, p.stdout.split())
    assert (handled, blocked_in_server, blocked_in_driver) == (1, 1, 0)


def test_a_close_that_fails_is_said_in_one_line_and_does_not_replace_the_result():
    """An interrupt can leave a local cluster half gone; closing it then raises. The sweep's
    points are kept by then, so the error is said, not raised (a flaky interrupt test lost its
    'rerun the same command' line to it)."""
    from cable_robot.app.cluster import _close

    class Broken:
        closed = False

        def close(self):
            Broken.closed = True
            raise RuntimeError("the scheduler is gone")

    said: list[str] = []
    _close(Broken(), "local cluster", said.append)
    _close(None, "client", said.append)
    assert Broken.closed and len(said) == 1
    assert said[0].startswith("dask: closing the local cluster failed (RuntimeError: the scheduler is gone)")

    class Interrupted:
        def close(self):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # an interrupt is not an error of the close
        _close(Interrupted(), "client", said.append)
