"""Compile the generated C a command needs before its work starts, several at once.

A cold cache needs one library per Hamiltonian system (drive kind x boundary; docs/model.md
sections 4-5), each 20-30 s of compiler time. :func:`precompile` builds the systems, and
compiles their C concurrently in ``jobs`` threads (each compile is a child process, so the
threads only wait), one per core by default. Afterwards every solver, in this process or
in a worker sharing the cache, finds its library cached. With the per-artefact build lock
(:func:`cable_robot.codegen.artefacts.build_lock`) a library another process is already
compiling is waited for, not compiled twice. Ctrl-C kills every running compiler first.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Iterable

from ..names import boundary as _boundary, drive_kind
from .hamiltonian import build_hamiltonian, build_hold_hamiltonian


def precompile(robot, variants: Iterable[tuple[str, str]], *, costate: str = "minimized", jobs: int | None = None,
               progress: Callable[[str], None] | None = None, direct: bool = False, by_kind: bool = False,
               spring: bool = False) -> int:
    """Compile (or find cached) the Hamiltonian library of every ``(kind, boundary)`` in ``variants``,
    and the replay step of every kind (:func:`cable_robot.solvers.replay.compiled_step`).

    Args:
        robot: The robot.
        variants: ``(kind, boundary)`` pairs, e.g. ``[("rigid", "rest"), ("flexible", "hold")]``.
        costate: Costate form of the `rest` systems (``minimized`` or ``paper``).
        jobs: Compiles at once (default: one per core).
        progress: Message sink of the compiles.
        direct: Also the direct method's node function of every kind
            (:mod:`cable_robot.codegen.node_c`).
        spring: Also the flexible node function in spring coordinates, which a stiff drive's
            direct NLP uses (docs/model.md §4.2; with ``direct`` and a flexible variant only).
        by_kind: Start the compiles kind by kind (the first kind's Hamiltonians, node function
            and replay step, then the next kind's), so that the first kind is complete early;
            default: the Hamiltonians of every kind first, the largest, so that the compiles end
            together.

    Returns:
        The number of distinct systems (all cached on return).

    Raises:
        BuildError: A compile failed (the first failure).
    """
    from ..codegen.children import kill_children
    from ..codegen.hamiltonian_c import compiled_functions

    wanted = list(dict.fromkeys((drive_kind(k).value, _boundary(b).value) for k, b in variants))
    def model(kind):  # the model the TPBVP solver builds its systems from
        return robot.parametric_drive_model(kind) if robot.parametric is not None else robot.drive_model(kind)

    systems = [build_hamiltonian(model(k), costate=costate) if b == "rest" else build_hold_hamiltonian(model(k))
               for k, b in wanted]
    if not systems:
        return 0
    tasks = [(k, lambda s=s: compiled_functions(s, progress=progress)) for (k, _), s in zip(wanted, systems)]
    if robot.parametric is not None:  # the direct node function (if asked) and the replay step of every kind
        from ..codegen.node_c import compiled_node_function
        from .replay import compiled_step

        kinds = list(dict.fromkeys(k for k, _ in wanted))
        if direct:
            tasks += [(k, lambda k=k: compiled_node_function(model(k), progress=progress)) for k in kinds]
            if spring and "flexible" in kinds:
                tasks += [("flexible", lambda: compiled_node_function(model("flexible"), spring=True,
                                                                     progress=progress))]
        theta = robot.theta()
        tasks += [(k, lambda k=k: compiled_step(model(k), theta, progress=progress)) for k in kinds]
    if by_kind:
        order = list(dict.fromkeys(k for k, _ in wanted))
        tasks.sort(key=lambda kt: order.index(kt[0]))  # stable: within a kind, the order above
    tasks = [task for _, task in tasks]
    jobs = max(1, min(len(tasks), jobs or os.cpu_count() or 1))
    pool = ThreadPoolExecutor(jobs, thread_name_prefix="precompile")
    futures: list = []
    try:
        futures = [pool.submit(task) for task in tasks]  # the largest first, so that the compiles end together
        for f in futures:
            f.result()
    except (KeyboardInterrupt, SystemExit):  # Ctrl-C, SIGTERM: stop every compile now
        pool.shutdown(wait=False, cancel_futures=True)
        while not all(f.done() for f in futures):  # the threads' compilers do not see the main thread's Ctrl-C
            kill_children()
            time.sleep(0.05)
        raise
    finally:
        pool.shutdown(wait=True)
    return len(systems)
