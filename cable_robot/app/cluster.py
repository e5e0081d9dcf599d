"""Where sweeps and the paper study run: a Dask cluster (``dask.distributed``).

:func:`open_client` gives a :class:`distributed.Client`: on a running cluster when a
scheduler address is given (``tcp://HOST:PORT``, as ``--scheduler`` takes it), else on a
:class:`distributed.LocalCluster` of single-threaded worker processes, one per core by
default, closed again on exit. The local workers are forked from a fork server that
blocks SIGINT (:func:`start_forkserver`), so a Ctrl-C in the terminal reaches the
driver alone, which cancels the work and closes the cluster; a Ctrl-C while the cluster
starts or closes is held until it has (:func:`_sigint_deferred`). They run with one BLAS
thread. A local worker that dies is restarted by its nanny and its task is retried by
the scheduler once (``distributed.scheduler.allowed-failures = 1``); the second death of
the same task is a :class:`distributed.KilledWorker`, which the caller records as a
failure.

:class:`Runner` is the small interface the sweep and the study use on either a Dask
client or a :class:`concurrent.futures.Executor` (in-process tests, notebooks).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import os
import signal
import threading
from typing import Callable, Iterator

from ..errors import ClusterError, MissingDependencyError
from . import allocator

#: Environment of the local workers: small-block numerics want one BLAS thread.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def worker_environment() -> dict[str, str]:
    """:data:`WORKER_ENV` and the allocator policy (:func:`cable_robot.app.allocator.environment`):
    the environment the fork server of the local workers starts with, so that glibc reads
    the policy when it starts and every worker forked from it inherits it."""
    return {**WORKER_ENV, **allocator.environment()}


def _distributed():
    try:
        import dask
        import distributed
    except ImportError as exc:  # pragma: no cover - a dependency
        raise MissingDependencyError("dask.distributed is needed for sweeps and parallel studies: "
                                     "pip install 'distributed>=2026.11'", value="distributed",
                                     name="distributed") from exc
    return dask, distributed


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()  # signal.signal works there only


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread while the block runs: a child process started in it
    inherits the mask, and a SIGINT that arrives meanwhile stays pending (or is taken by
    another thread) and is handled as usual afterwards, never lost."""
    if not _main_thread():
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)  # as it was (unblocked, unless a caller had blocked it)


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """A SIGINT that arrives while the block runs is held, and handed to the previous
    handler (the CLI's: KeyboardInterrupt, status 130) when the block has finished, so
    that a half-started or half-closed cluster is never left behind. When the block
    raised, the interrupt replaces that error (a cluster start that failed because of it)."""
    if not _main_thread():
        yield
        return
    held: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old if old is not None else signal.default_int_handler)
        if held:
            if callable(old):
                old(signal.SIGINT, None)
            elif old != signal.SIG_IGN:
                raise KeyboardInterrupt("SIGINT")


@contextlib.contextmanager
def _environ(values: dict) -> Iterator[None]:
    """``os.environ`` with ``values`` set while the block runs."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def start_forkserver() -> None:
    """Start multiprocessing's fork server, the parent of the local workers (Dask's
    ``forkserver`` method), with SIGINT blocked and :func:`worker_environment`.

    The server inherits the blocked SIGINT and hands it to every process it forks, so
    the workers (and a nanny's restart of a dead one) never see a Ctrl-C in the
    terminal, whenever it comes: it reaches the driver alone. The driver blocks SIGINT
    only in its own thread and only while it spawns the server, keeping its handler, so
    a Ctrl-C meanwhile is held and handled when the start is over, never lost. A no-op
    when the server already runs. Call with the ``forkserver`` method configured.

    (Not a preload module of the server that ignores SIGINT: Python 3.11's server
    imports its preloads with the current directory first on ``sys.path``, so in a
    clone of this repository it imported the source tree, not the installed package.)
    """
    from multiprocessing import forkserver, resource_tracker
    from distributed.utils import get_mp_context

    get_mp_context()  # sets Dask's preload list of the server (distributed, numpy, ...)
    # the resource tracker first: the server's start would start it otherwise, and the
    # tracker's start unblocks SIGINT after its own spawn, before the server's
    resource_tracker.ensure_running()
    with _sigint_deferred(), _sigint_blocked(), _environ(worker_environment()):
        forkserver.ensure_running()


@contextlib.contextmanager
def open_client(scheduler: str | None = None, workers: int | None = None, *,
                say: Callable[[str], None] = lambda m: None, timeout: float = 15.0) -> Iterator:
    """A Dask client: on the cluster at ``scheduler``, else on a local cluster of ``workers``.

    Args:
        scheduler: Address of a running scheduler (``tcp://HOST:PORT``), or None.
        workers: Local worker processes (default: one per core); ignored with ``scheduler``.
        say: Progress sink.
        timeout: How long to try to reach ``scheduler`` [s].

    Yields:
        The client.

    Raises:
        ClusterError: The scheduler cannot be reached, or the local cluster cannot start.
    """
    dask, distributed = _distributed()
    if scheduler:
        try:
            client = distributed.Client(scheduler, timeout=f"{timeout}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"cannot reach the Dask scheduler at {scheduler!r} ({exc}). Fix: start one "
                               "(`dask scheduler`, then `dask worker ADDRESS` on each machine) and pass its "
                               "tcp://HOST:PORT", value=scheduler, name="scheduler") from None
        try:
            n = len(client.scheduler_info().get("workers", {}))
            say(f"dask: connected to {scheduler} ({n} worker{'s' if n != 1 else ''})")
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    # worker-saturation 1.0: a worker holds only the task it runs (the sweep and the study
    # also feed one task per free thread, Runner.capacity); the workers are forked from a
    # server that blocks SIGINT (start_forkserver), restarts included, so the method
    # stays configured while the cluster runs
    config = {"distributed.scheduler.allowed-failures": 1, "distributed.scheduler.worker-saturation": 1.0,
              "distributed.admin.system-monitor.gil.enabled": False,
              "distributed.worker.multiprocessing-method": "forkserver"}
    with dask.config.set(config):
        start_forkserver()
        cluster = client = None
        try:
            with _sigint_deferred():
                try:
                    cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                       dashboard_address=":0", silence_logs=logging.CRITICAL,
                                                       env=worker_environment())
                    client = distributed.Client(cluster)
                except Exception as exc:
                    raise ClusterError(f"cannot start a local Dask cluster of {n} workers ({exc})", value=n,
                                       name="workers") from exc
            say(f"dask: local cluster of {n} single-threaded worker process{'es' if n != 1 else ''}")
            yield client
        finally:
            with _sigint_deferred():
                _close(client, "client", say)
                _close(cluster, "local cluster", say)


def _close(thing, what: str, say: Callable[[str], None]) -> None:
    """Close a Dask client or cluster (None: nothing to close). The work is done and kept by
    then: an error of the close (a cluster whose workers an interrupt left half gone) is said
    in one line instead of replacing the caller's result."""
    if thing is None:
        return
    try:
        thing.close()
    except Exception as exc:  # noqa: BLE001 - see the docstring
        say(f"dask: closing the {what} failed ({type(exc).__name__}: {exc}); its processes end with this one")


@contextlib.contextmanager
def client_for(executor, workers: int | None = None, say: Callable[[str], None] = lambda m: None) -> Iterator:
    """The executor to run on.

    Args:
        executor: A :class:`distributed.Client` or :class:`concurrent.futures.Executor`
            (yielded as it is), a scheduler address ``tcp://HOST:PORT``, or None (a local
            cluster of ``workers``); the last two are closed on exit.
        workers: Local worker processes (default: one per core).
        say: Progress sink.

    Yields:
        The executor.

    Raises:
        ClusterError: The scheduler cannot be reached, or the local cluster cannot start.
    """
    if executor is None or isinstance(executor, str):
        with open_client(executor, workers, say=say) as client:
            yield client
    else:
        yield executor


class Runner:
    """Submit tasks and wait for them on a Dask client or a ``concurrent.futures`` executor.

    Args:
        executor: A :class:`distributed.Client` or a :class:`concurrent.futures.Executor`.
    """

    def __init__(self, executor) -> None:
        self.executor = executor
        try:
            import distributed
        except ImportError:  # pragma: no cover - a dependency
            distributed = None
        self.dask = distributed is not None and isinstance(executor, distributed.Client)
        if not self.dask and not isinstance(executor, cf.Executor):
            raise ClusterError(f"executor must be a distributed.Client or a concurrent.futures.Executor, got "
                               f"{type(executor).__name__}", value=executor, name="executor")
        self._distributed = distributed

    def submit(self, fn, *args, key: str | None = None, priority: float = 0.0):
        """Start ``fn(*args)``.

        Args:
            fn: A picklable function (it runs in a worker process).
            *args: Its arguments (pickled).
            key: The Dask task's name (Dask only; unique per submission).
            priority: Dask's priority, higher first (Dask only).

        Returns:
            The task's future.
        """
        if self.dask:
            return self.executor.submit(fn, *args, key=key, priority=priority, pure=False, retries=0)
        return self.executor.submit(fn, *args)

    def capacity(self) -> int:
        """Tasks the executor can run at once: its worker threads (at least 1, so that work
        waits at a scheduler that has no workers yet).

        The sweep and the study keep this many tasks in flight and submit the next, in
        their own order, when one finishes: Dask assigns the first tasks of a batch to
        workers before it knows how long they take, so a long task could queue behind
        another on one worker while a second worker idles.
        """
        if self.dask:
            try:
                return max(1, sum(self.executor.nthreads().values()))
            except Exception:  # noqa: BLE001 - a scheduler that does not answer now: keep one in flight
                return 1
        return max(1, int(getattr(self.executor, "_max_workers", 1) or 1))

    def wait(self, futures, timeout: float) -> tuple[set, set]:
        """Wait for the first of ``futures`` to finish.

        Args:
            futures: Futures of :meth:`submit`.
            timeout: Longest wait [s].

        Returns:
            ``(done, not done)``, both empty-safe sets.
        """
        if not futures:
            return set(), set()
        if self.dask:
            try:
                done, pending = self._distributed.wait(list(futures), timeout=timeout, return_when="FIRST_COMPLETED")
            except TimeoutError:
                return set(), set(futures)
            return set(done), set(pending)
        done, pending = cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return set(done), set(pending)

    def is_killed_worker(self, exc: BaseException) -> bool:
        """Whether ``exc``, a future's exception, says the task's workers died (Dask gave up
        retrying it: :class:`distributed.KilledWorker`)."""
        return self.dask and isinstance(exc, self._distributed.KilledWorker)

    def cancel(self, futures) -> None:
        """Cancel the futures not finished (Dask: also the running ones).

        Args:
            futures: Futures of :meth:`submit`.
        """
        futures = list(futures)
        if self.dask:
            if futures:
                self.executor.cancel(futures, force=True)
        else:
            for f in futures:
                f.cancel()
