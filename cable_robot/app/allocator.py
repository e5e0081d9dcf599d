"""The C allocator's policy in the processes that solve: freed memory is kept and reused.

A Newton iteration of the collocation solver allocates arrays of 10-700 MB and frees them
again: the block LU factors (about 45 kB per mesh interval of the flexible system), the
node and midpoint Jacobians, the mapped evaluations. glibc's malloc serves every request
above its mmap threshold (at most 32 MB) with a fresh ``mmap`` and gives it back on
``free``, so each factorisation faults in and zeroes its memory again: in a K = 20 N m/rad
payload search that was 6.6 s of system time in a 41 s run (16 %), and on this machine a
single factorisation sometimes took 400 ms instead of 93 ms. With mmap off, trimming off
and one arena, the freed memory stays in the process's heap and the next array reuses it,
already mapped: the same search took 2.1 s of system time, and the paper's study 50 s
instead of 62 s, with every number the same (memory placement does not enter the
arithmetic; ``benchmarks/bench_allocator.py`` measures it side by side and compares the
results). The cost is that a process keeps the peak of its heap until it exits (the
study's workers peaked at the same 0.97 GB either way).

:func:`tune` applies the policy to this process (glibc ``mallopt``) and
:func:`environment` returns it as the environment variables glibc reads when a process
starts (``MALLOC_ARENA_MAX``, ``MALLOC_MMAP_MAX_``, ``MALLOC_TRIM_THRESHOLD_``), for the
processes the application starts: the local Dask workers (:mod:`cable_robot.app.cluster`).
The ``cable-robot`` command tunes itself; a script that calls the solvers directly can call
:func:`tune` first. A variable the user has set is left as it is (and the matching
``mallopt`` is not made), and ``CABLE_ROBOT_ALLOCATOR=system`` turns the policy off. Other
C libraries (musl, macOS) are left alone.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import platform
import threading

from ..errors import ParameterError

#: ``CABLE_ROBOT_ALLOCATOR``: ``system`` leaves the allocator as it is; unset or ``reuse``, the policy.
POLICY_ENV = "CABLE_ROBOT_ALLOCATOR"

#: glibc's ``mallopt`` parameters and the values of the policy: one arena (so the worker
#: threads of a Dask worker share the main heap, which has no 64 MB cap per heap), no mmap
#: (every request from the heap), and no trimming below 2 GiB of free memory at its top.
M_TRIM_THRESHOLD, M_MMAP_MAX, M_ARENA_MAX = -1, -4, -8
TRIM_THRESHOLD = 2**31 - 1

#: (environment variable glibc reads at start, mallopt parameter, value).
SETTINGS = (("MALLOC_ARENA_MAX", M_ARENA_MAX, 1),
            ("MALLOC_MMAP_MAX_", M_MMAP_MAX, 0),
            ("MALLOC_TRIM_THRESHOLD_", M_TRIM_THRESHOLD, TRIM_THRESHOLD))

_LOCK = threading.Lock()
_APPLIED: "AllocatorPolicy | None" = None


@dataclasses.dataclass(frozen=True)
class AllocatorPolicy:
    """What :func:`tune` did to this process.

    Attributes:
        active: Whether any setting was applied.
        applied: The environment names of the settings applied by ``mallopt``.
        reason: Why nothing (or not everything) was applied, or ``""``.
    """

    active: bool
    applied: tuple[str, ...]
    reason: str = ""


def _enabled() -> bool:
    """Whether the policy is on (``CABLE_ROBOT_ALLOCATOR`` unset, empty or ``reuse``).

    Raises:
        ParameterError: Any other value than ``reuse`` or ``system``.
    """
    raw = os.environ.get(POLICY_ENV, "").strip().lower()
    if raw not in ("", "reuse", "system"):
        raise ParameterError(f"{POLICY_ENV} must be 'reuse' (keep and reuse freed memory, the default) or 'system' "
                             f"(glibc's own policy), got {raw!r}; unset it for the default", value=raw,
                             name=POLICY_ENV)
    return raw != "system"


def _glibc() -> bool:
    return platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"


def environment() -> dict[str, str]:
    """The policy as environment variables for a process about to start: empty when it is
    off (``CABLE_ROBOT_ALLOCATOR=system``) or not glibc; without the variables the user has set.

    Raises:
        ParameterError: ``CABLE_ROBOT_ALLOCATOR`` is neither ``reuse`` nor ``system``.
    """
    if not (_enabled() and _glibc()):
        return {}
    return {name: str(value) for name, _, value in SETTINGS if name not in os.environ}


def tune() -> AllocatorPolicy:
    """Apply the policy to this process by glibc ``mallopt`` (once; later calls return the
    first call's outcome). Settings whose environment variable the user has set are skipped
    (glibc already read it at start).

    Raises:
        ParameterError: ``CABLE_ROBOT_ALLOCATOR`` is neither ``reuse`` nor ``system``.
    """
    global _APPLIED
    with _LOCK:
        if _APPLIED is not None:
            return _APPLIED
        if not _enabled():
            _APPLIED = AllocatorPolicy(False, (), f"{POLICY_ENV}=system")
        elif not _glibc():
            _APPLIED = AllocatorPolicy(False, (), "not glibc: the C library's allocator is left alone")
        else:
            try:
                mallopt = ctypes.CDLL(None).mallopt
            except (OSError, AttributeError) as exc:  # pragma: no cover - glibc always has it
                _APPLIED = AllocatorPolicy(False, (), f"no mallopt ({exc})")
            else:
                mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
                applied = tuple(name for name, param, value in SETTINGS
                                if name not in os.environ and mallopt(param, value) == 1)
                skipped = [name for name, _, _ in SETTINGS if name in os.environ]
                _APPLIED = AllocatorPolicy(bool(applied), applied,
                                           f"set by the user: {', '.join(skipped)}" if skipped else "")
        return _APPLIED
