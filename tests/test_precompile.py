"""Compiles before the work: distinct systems once each, concurrently, and Ctrl-C kills them."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest

from cable_robot.codegen import children, hamiltonian_c
from cable_robot.solvers.precompile import precompile


def test_distinct_systems_compile_concurrently_once_each(robot, monkeypatch):
    seen, active, peak = [], [0], [0]
    lock = threading.Lock()

    def fake(system, *, cache=None, progress=None):
        with lock:
            seen.append((system.model.kind, system.boundary))
            active[0] += 1
            peak[0] = max(peak[0], active[0])
        time.sleep(0.3)
        with lock:
            active[0] -= 1
        return None

    monkeypatch.setattr(hamiltonian_c, "compiled_functions", fake)
    n = precompile(robot, [("rigid", "rest"), ("flexible", "hold"), ("rigid", "rest"), ("flexible", "rest")], jobs=2)
    assert n == 3 and sorted(seen) == [("flexible", "hold"), ("flexible", "rest"), ("rigid", "rest")]
    assert peak[0] == 2  # two at once


def test_a_failed_compile_is_raised(robot, monkeypatch):
    from cable_robot.errors import BuildError

    def fail(system, *, cache=None, progress=None):
        raise BuildError("Compiling hamiltonian failed")

    monkeypatch.setattr(hamiltonian_c, "compiled_functions", fail)
    with pytest.raises(BuildError, match="failed"):
        precompile(robot, [("rigid", "rest")])


def test_kill_children_ends_a_child_another_thread_waits_for():
    started = threading.Event()
    result: dict = {}

    def run():
        try:
            children.run_child([sys.executable, "-c", "import time; time.sleep(60)"],
                                on_start=lambda p: (result.update(pid=p.pid), started.set()))
        except BaseException as exc:  # noqa: BLE001 - reported to the test
            result["exc"] = exc
        result["done"] = time.monotonic()

    t = threading.Thread(target=run)
    t0 = time.monotonic()
    t.start()
    assert started.wait(10)
    children.kill_children()
    t.join(10)
    assert not t.is_alive() and result["done"] - t0 < 10
    assert subprocess.run(["kill", "-0", str(result["pid"])], capture_output=True).returncode != 0  # gone


@pytest.mark.parametrize("by_kind, expected", [
    (False, ["H rigid", "H flexible", "node rigid", "node flexible", "step rigid", "step flexible"]),
    (True, ["H rigid", "node rigid", "step rigid", "H flexible", "node flexible", "step flexible"])])
def test_the_compiles_start_largest_first_or_kind_by_kind(robot, monkeypatch, by_kind, expected):
    import cable_robot.codegen.node_c as node_c
    import cable_robot.solvers.replay as replay

    started = []
    monkeypatch.setattr(hamiltonian_c, "compiled_functions",
                        lambda system, **kw: started.append(f"H {system.model.kind}"))
    monkeypatch.setattr(node_c, "compiled_node_function", lambda model, **kw: started.append(f"node {model.kind}"))
    monkeypatch.setattr(replay, "compiled_step", lambda model, theta, **kw: started.append(f"step {model.kind}"))
    precompile(robot, [("rigid", "rest"), ("flexible", "rest")], jobs=1, direct=True, by_kind=by_kind)
    assert started == expected


def test_a_stiff_sweep_also_compiles_the_spring_coordinates_node(robot, monkeypatch):
    """``spring``: the flexible node function in spring coordinates (a stiff drive's direct NLP), once."""
    import cable_robot.codegen.node_c as node_c
    import cable_robot.solvers.replay as replay

    started = []
    monkeypatch.setattr(hamiltonian_c, "compiled_functions", lambda system, **kw: None)
    monkeypatch.setattr(node_c, "compiled_node_function",
                        lambda model, spring=False, **kw: started.append((model.kind, spring)))
    monkeypatch.setattr(replay, "compiled_step", lambda model, theta, **kw: None)
    precompile(robot, [("rigid", "rest"), ("flexible", "rest")], jobs=1, direct=True, spring=True)
    assert started == [("rigid", False), ("flexible", False), ("flexible", True)]
    started.clear()
    precompile(robot, [("rigid", "rest")], jobs=1, direct=True, spring=True)  # no flexible variant: none
    assert started == [("rigid", False)]
