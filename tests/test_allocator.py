"""The allocator policy (cable_robot.app.allocator): what it sets, where, and that it changes no number."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from cable_robot.app import allocator, cli, cluster

glibc = pytest.mark.skipif(not allocator._glibc(), reason="the policy applies to glibc only")

#: A child that tunes (or not, by CABLE_ROBOT_ALLOCATOR) and reports where a 96 MB array went:
#: glibc's mallinfo2 counts the bytes of mmapped chunks (hblkhd).
_WHERE = r"""
import ctypes, json
import numpy as np
from cable_robot.app import allocator
policy = allocator.tune()
class MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL(None)
libc.mallinfo2.restype = MallInfo2
before = libc.mallinfo2().hblkhd
a = np.ones(12 * 2**20)  # 96 MB, far above glibc's largest mmap threshold (32 MB)
after = libc.mallinfo2().hblkhd
print(json.dumps({"mapped": after - before, "arena": libc.mallinfo2().arena, "active": policy.active,
                  "applied": policy.applied}))
"""


def _child(code: str, policy: str, *args: str) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    env["CABLE_ROBOT_ALLOCATOR"] = policy
    proc = subprocess.run([sys.executable, "-P", "-c", code, *args], env=env, capture_output=True, text=True,
                          timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@glibc
def test_the_environment_carries_the_policy_but_not_over_what_the_user_set(monkeypatch):
    for name, _, _ in allocator.SETTINGS:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.delenv(allocator.POLICY_ENV, raising=False)
    assert allocator.environment() == {"MALLOC_ARENA_MAX": "1", "MALLOC_MMAP_MAX_": "0",
                                       "MALLOC_TRIM_THRESHOLD_": str(2**31 - 1)}
    monkeypatch.setenv("MALLOC_ARENA_MAX", "4")
    assert "MALLOC_ARENA_MAX" not in allocator.environment()
    monkeypatch.setenv(allocator.POLICY_ENV, "system")
    assert allocator.environment() == {}


@glibc
def test_the_local_workers_start_with_the_policy(monkeypatch):
    for name, _, _ in allocator.SETTINGS:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.delenv(allocator.POLICY_ENV, raising=False)
    env = cluster.worker_environment()
    assert env["OPENBLAS_NUM_THREADS"] == "1" and env["MALLOC_MMAP_MAX_"] == "0"
    monkeypatch.setenv(allocator.POLICY_ENV, "system")
    assert "MALLOC_MMAP_MAX_" not in cluster.worker_environment()


@glibc
def test_tune_keeps_a_large_array_in_the_heap_and_system_maps_it():
    tuned = _child(_WHERE, "reuse")
    assert tuned["active"] and set(tuned["applied"]) == {name for name, _, _ in allocator.SETTINGS}
    assert tuned["mapped"] < 2**20, tuned  # from the heap, not a fresh mapping
    assert tuned["arena"] >= 96 * 2**20  # ... which has grown to hold it
    default = _child(_WHERE, "system")
    assert not default["active"] and default["applied"] == []
    assert default["mapped"] >= 96 * 2**20, default


def test_tune_is_applied_once_and_says_why_not(monkeypatch):
    monkeypatch.setattr(allocator, "_APPLIED", None)
    monkeypatch.setenv(allocator.POLICY_ENV, "system")
    first = allocator.tune()
    assert not first.active and first.applied == () and "system" in first.reason
    monkeypatch.delenv(allocator.POLICY_ENV)
    assert allocator.tune() is first  # once per process: the first call's outcome


def test_the_command_tunes_its_process(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(allocator, "tune", lambda: calls.append(1))
    assert cli.main(["view", str(tmp_path / "missing.rrd")]) != 0
    assert calls == [1]
    calls.clear()
    assert cli.main(["no-such-command"]) == 2  # a usage error ends before any work: nothing tuned
    assert calls == []


_SOLVE = r"""
import hashlib, json
import numpy as np
from cable_robot.app import allocator
allocator.tune()
from cable_robot.solvers.bvp.blocklu import BlockLU
# the solver's largest arrays: block LU factors of a flexible-sized staircase (n = 48, 2,500
# blocks, about 115 MB), made three times so that the later ones reuse the memory of the first
rng = np.random.default_rng(7)
n, na, m = 48, 24, 2500
A = -np.eye(n) - rng.normal(size=(m - 1, n, n)) / m
C = np.eye(n) - rng.normal(size=(m - 1, n, n)) / m
b = rng.normal(size=(m + 1) * n)
h = hashlib.sha256()
for _ in range(3):
    lu = BlockLU(np.eye(n)[:na], A, C, np.eye(n)[na:])
    h.update(lu.solve(b[:na], b[na:na + (m - 1) * n].reshape(m - 1, n), b[na + (m - 1) * n:m * n]).tobytes())
    del lu
print(json.dumps({"digest": h.hexdigest(), "status": "SUCCESS"}))
"""


@glibc
def test_the_policy_changes_no_number(cable_robot_cache):
    tuned, default = _child(_SOLVE, "reuse"), _child(_SOLVE, "system")
    assert tuned["status"] == "SUCCESS"
    assert tuned == default


def test_a_policy_value_it_does_not_know_is_one_line_and_exit_2(monkeypatch, capsys):
    monkeypatch.setattr(allocator, "_APPLIED", None)
    monkeypatch.setenv(allocator.POLICY_ENV, "maybe")
    with pytest.raises(ValueError, match="'reuse'.*'system'.*got 'maybe'"):
        allocator.environment()
    assert cli.main(["info"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "CABLE_ROBOT_ALLOCATOR" in err[0] and "maybe" in err[0], err
