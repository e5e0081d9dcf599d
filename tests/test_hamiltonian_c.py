"""The compiler flags and prelude of the generated Hamiltonian C (codegen/hamiltonian_c.py).

That these flags give the same numbers as -O1, bit for bit, is measured by
``benchmarks/bench_compile.py --levels O1,default`` (``max_abs_difference_vs_O1``): two
builds of the flexible Hamiltonian take about a minute, too long for the default suite.
The suite checks the choice of flags, the prelude on a small Function, and (in
tests/test_evaluator.py) that the library built with them agrees with the CasADi virtual
machine.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cable_robot.codegen import hamiltonian_c as hc


@pytest.fixture(autouse=True)
def _no_override(monkeypatch):
    monkeypatch.delenv("CABLE_ROBOT_CFLAGS", raising=False)


def test_an_avx_cpu_gets_o2_with_avx_and_without_fused_multiply_adds():
    flags = hc.default_flags(avx=True)
    assert flags == hc.AVX_FLAGS == ("-O2", "-ffp-contract=off", "-mavx")
    assert "-mfma" not in flags and "-march=native" not in flags  # the roundings of -O1


def test_code_called_less_gets_o1_with_avx_and_the_same_roundings():
    """The `hold` Hamiltonians and the direct node functions (hot=False): a third less compile
    time; -O1 with AVX and without contraction, so their numbers are those of -O2 and -O1."""
    assert hc.default_flags(avx=True, hot=False) == hc.LIGHT_AVX_FLAGS == ("-O1", "-ffp-contract=off", "-mavx")
    assert hc.default_flags(avx=True, hot=True) == hc.AVX_FLAGS


def test_other_cpus_keep_o1():
    assert hc.default_flags(avx=False) == hc.default_flags(avx=False, hot=False) == ("-O1",)


def test_the_flags_do_not_ask_the_compiler(monkeypatch):
    """A complete cache must be found on a machine with no compiler (tests/test_cache_faults.py),
    so the flags, part of the cache key, depend on the CPU only."""
    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.setenv("CC", "/nonexistent/cc")
    assert hc.default_flags() in (("-O1",), hc.AVX_FLAGS)
    assert hc.default_flags(hot=False) in (("-O1",), hc.LIGHT_AVX_FLAGS)


def test_the_environment_overrides_the_choice(monkeypatch):
    monkeypatch.setenv("CABLE_ROBOT_CFLAGS", "-O0 -g")
    assert hc.default_flags(avx=True) == hc.default_flags(avx=True, hot=False) == ("-O0", "-g")


def test_generated_code_starts_with_the_gcc_prelude(tmp_path):
    x = ca.SX.sym("x", 2)
    f = ca.Function("tiny_rhs", [x], [x * x])
    src = hc._generate([f], "tiny", tmp_path).read_text()
    assert src.startswith(hc.PRELUDE)
    assert '#pragma GCC optimize ("no-tree-pre", "no-code-hoisting", "no-dse")' in src
    assert "__clang__" in src.splitlines()[2]  # clang, which defines __GNUC__ too, skips the pragma


def test_the_rest_systems_are_hot_and_the_hold_systems_and_node_functions_are_not(robot, tmp_path, monkeypatch):
    """Which flags each library is compiled with (hot: :data:`AVX_FLAGS`; else
    :data:`LIGHT_AVX_FLAGS`): the payload searches run on the `rest` systems."""
    from cable_robot.codegen import node_c
    from cable_robot.solvers.hamiltonian import build_hamiltonian, build_hold_hamiltonian

    seen = {}

    def compile_functions(functions, name, *, hot=True, **kwargs):
        seen[name] = hot
        return list(functions)

    monkeypatch.setattr(hc, "compile_functions", compile_functions)
    model = robot.parametric_drive_model("rigid")
    hc.compiled_functions(build_hamiltonian(model), cache=tmp_path, progress=lambda m: None)
    hc.compiled_functions(build_hold_hamiltonian(model), cache=tmp_path, progress=lambda m: None)
    node_c.compiled_node_function(model, cache=tmp_path, progress=lambda m: None)
    assert seen == {"hamiltonian_rigid_rest_minimized": True, "hamiltonian_rigid_hold_minimized": False,
                    "direct_node_rigid": False}


def test_the_compiled_rest_hamiltonian_is_the_vm_bit_for_bit_on_a_converged_path(robot):
    """The `rest` library (-O2 with AVX, no contraction) gives the virtual machine's numbers
    exactly at the nodes of a converged path, four nodes at once (tests/test_simd.py holds the
    vectorised code to the scalar code's numbers)."""
    from cable_robot.solvers.tpbvp import TPBVPSolver

    solver = TPBVPSolver(robot, "rigid")
    res = solver.solve(13.0)
    assert res.success
    y = np.vstack([res.x, res.psi])
    _, _, params = robot.boundary_states("rigid", 13.0)
    p = solver._params(params, 1.0, 0.0)
    from cable_robot.codegen.simd import NodeKernel

    rhs, jac = hc.compiled_functions(solver.system, progress=lambda m: None)
    assert isinstance(rhs, NodeKernel) and isinstance(jac, NodeKernel)
    n = y.shape[1]
    for kernel, vm in ((rhs, solver.system.rhs), (jac, solver.system.jac)):
        dense = np.asarray(ca.densify(vm.map(n)(y, p)))  # (rows, columns * n)
        rows, cols = kernel.shape
        assert np.array_equal(kernel(y, p), dense.reshape(rows, n, cols).transpose(1, 0, 2))

