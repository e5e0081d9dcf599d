"""Generated C on four nodes at once (codegen/simd.py): the scalar code's numbers, bit for bit."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cable_robot.codegen import hamiltonian_c as hc
from cable_robot.codegen import simd
from cable_robot.errors import BuildError, ParameterError


def _every_statement() -> list[ca.Function]:
    """Functions whose generated code has every kind of statement the rewrite knows."""
    y, p = ca.SX.sym("y", 5), ca.SX.sym("p", 3)
    a, b, c = y[0], y[1], y[2]
    out = ca.vertcat(
        a * b + 2.5 * c - b / (1.5 + a * a), -a, 3.0 / (2.0 + b * b),
        ca.if_else(a < b, c, 0), ca.if_else(a <= p[0], 1.0, 2.0), ca.if_else(a == b, 4.0, c),
        ca.if_else(ca.logic_and(a > 0, b > 0), a, b), ca.if_else(ca.logic_or(a > 0, b < 0), p[1], c),
        ca.if_else(ca.logic_not(a > c), 1.0, -1.0), a != b,
        ca.fmax(a, b), ca.fmin(b, c), ca.sin(a) * ca.cos(a), ca.sqrt(1.0 + b * b), ca.exp(a), ca.log(2.0 + c),
        ca.tan(0.5 * a), ca.atan(b), ca.tanh(c), ca.fabs(b - c), ca.floor(3 * a), ca.ceil(3 * b),
        ca.power(2.0 + a, 1.5), ca.atan2(a, b), ca.fmod(3 * a, 1.0 + b * b), ca.sign(b), ca.sinh(a), ca.cosh(b),
        ca.asin(0.5 * ca.tanh(a)), ca.acos(0.5 * ca.tanh(b)), ca.erf(a), 7.0, p[2] * y[3] - y[4])
    f = ca.Function("every_rhs", [y, p], [out], ["y", "p"], ["out"])
    jac = ca.Function("every_jac", [y, p], [ca.jacobian(out, y)], ["y", "p"], ["d"])
    return [f, jac]


@pytest.fixture(scope="module")
def kernels(tmp_path_factory):
    functions = _every_statement()
    cache = tmp_path_factory.mktemp("simd-cache")
    return functions, hc.compile_functions(functions, "every", cache=cache, progress=lambda m: None,
                                           vectorized=True)


@pytest.mark.parametrize("m", [1, 3, 4, 7, 9])
def test_every_lane_is_the_virtual_machines_number_bit_for_bit(kernels, m):
    functions, compiled = kernels
    rng = np.random.default_rng(m)
    y = rng.uniform(-1.0, 1.0, (5, m))
    y[1, ::2] = y[0, ::2]  # equal operands: the == and != lanes, and fmax / fmin of ties
    p = rng.uniform(-1.0, 1.0, 3)
    for f, kernel in zip(functions, compiled):
        assert isinstance(kernel, simd.NodeKernel)
        dense = np.asarray(ca.densify(f.map(m)(y, p)))  # (rows, columns * m)
        rows, cols = kernel.shape
        assert np.array_equal(kernel(y, p), dense.reshape(rows, m, cols).transpose(1, 0, 2), equal_nan=True), f.name()


def test_every_lane_is_the_scalar_codes_number_bit_for_bit(kernels, tmp_path):
    """The same Functions compiled node by node (CasADi externals) give the same bits."""
    functions, compiled = kernels
    scalar = hc.compile_functions(functions, "every", cache=tmp_path, progress=lambda m: None)
    rng = np.random.default_rng(5)
    m = 13
    y, p = rng.uniform(-2.0, 2.0, (5, m)), rng.uniform(-2.0, 2.0, 3)
    for ext, kernel in zip(scalar, compiled):
        dense = np.asarray(ca.densify(ext.map(m)(y, p)))
        rows, cols = kernel.shape
        assert np.array_equal(kernel(y, p), dense.reshape(rows, m, cols).transpose(1, 0, 2), equal_nan=True)


def test_the_kernel_refuses_inputs_of_the_wrong_size(kernels):
    _, (rhs, _) = kernels
    with pytest.raises(ParameterError, match="y must have 5 rows"):
        rhs(np.zeros((4, 3)), np.zeros(3))
    with pytest.raises(ParameterError, match="p must have 3 entries"):
        rhs(np.zeros((5, 3)), np.zeros(2))


def test_a_statement_it_does_not_know_is_refused_not_guessed():
    with pytest.raises(simd.UnsupportedCode, match="does not know"):
        simd._statement("a1=casadi_erfinv(a0);")
    with pytest.raises(simd.UnsupportedCode):
        simd._statement("w[3]=a1;")
    assert issubclass(simd.UnsupportedCode, BuildError)
    x = ca.SX.sym("x", 2)
    two_outputs = ca.Function("two", [x], [x, 2 * x])
    with pytest.raises(simd.UnsupportedCode, match="outputs"):
        simd.check_shape(two_outputs)
    X = ca.SX.sym("X", 2, 2)
    matrix_input = ca.Function("mat", [X], [ca.trace(X)])
    with pytest.raises(simd.UnsupportedCode, match="dense column"):
        simd.check_shape(matrix_input)


def test_generated_code_the_rewrite_cannot_read_compiles_node_by_node(monkeypatch, robot):
    """compiled_functions keeps the scalar library where the rewrite gives up (a drive model
    with an operation it lacks), and says so."""
    from cable_robot.solvers.hamiltonian import build_hamiltonian, build_hold_hamiltonian

    calls, said = [], []

    def library(owner, build, name, *, vectorized=False, **kwargs):
        calls.append(vectorized)
        if vectorized:
            raise simd.UnsupportedCode("a statement the SIMD rewrite does not know: 'a1=casadi_erfinv(a0);'")
        return ["rhs", "jac"]

    monkeypatch.setattr(hc, "compiled_library", library)
    system = build_hamiltonian(robot.parametric_drive_model("rigid"))
    assert hc.compiled_functions(system, progress=said.append) == ("rhs", "jac")
    assert calls == [True, False]
    assert any("node by node" in m and "erfinv" in m for m in said)
    calls.clear()
    hold = build_hold_hamiltonian(robot.parametric_drive_model("rigid"))
    monkeypatch.setenv(hc.SIMD_ENV, "rest")  # the `hold` systems node by node
    assert hc.compiled_functions(hold, progress=said.append) == ("rhs", "jac")
    assert calls == [False]
    calls.clear()
    monkeypatch.setenv(hc.SIMD_ENV, "off")
    assert hc.compiled_functions(system, progress=said.append) == ("rhs", "jac")
    assert calls == [False]


def test_the_mesh_evaluator_runs_the_hamiltonian_four_nodes_at_once(robot):
    from cable_robot.solvers.evaluator import MeshEvaluator
    from cable_robot.solvers.tpbvp import TPBVPSolver

    solver = TPBVPSolver(robot, "rigid")
    ev = MeshEvaluator(solver.system, "c")
    assert set(ev._kernels) == {"rhs", "jac"}
    vm = MeshEvaluator(solver.system, "vm")
    _, _, params = robot.boundary_states("rigid", 13.0)
    p = solver._params(params, 1.0, 0.0)
    y = np.random.default_rng(2).uniform(-1.0, 1.0, (solver.system.ny, 11))
    np.testing.assert_array_equal(ev.fun(None, y, p), vm.fun(None, y, p))
    np.testing.assert_array_equal(ev.fun_jac(None, y, p), vm.fun_jac(None, y, p))


def test_a_mode_it_does_not_know_is_refused(monkeypatch):
    monkeypatch.setenv(hc.SIMD_ENV, "maybe")
    with pytest.raises(ParameterError, match="'on'.*'rest'.*'off'.*got 'maybe'"):
        hc.simd_mode()
    for raw, mode in (("", "on"), ("ON", "on"), (" rest ", "rest"), ("off", "off")):
        monkeypatch.setenv(hc.SIMD_ENV, raw)
        assert hc.simd_mode() == mode
    assert not hc.simd_enabled(hot=True)  # off
    monkeypatch.setenv(hc.SIMD_ENV, "rest")
    assert hc.simd_enabled(hot=True) and not hc.simd_enabled(hot=False)


def test_the_vectorised_code_clears_the_upper_avx_halves_before_it_calls_libm(tmp_path):
    """GCC puts ``vzeroupper`` before a call only with its expensive optimizations (from -O2 on);
    the prelude's pragma turns them on at -O1 too. Without it the right-hand side of the flexible
    Hamiltonian ran 6x slower, calling ``sqrt`` and ``fmax`` with dirty AVX registers."""
    import shutil
    import subprocess

    from cable_robot.codegen.toolchain import x86_avx

    assert '#pragma GCC optimize ("expensive-optimizations")' in simd.SIMD_PRELUDE
    assert "!defined(__clang__)" in simd.SIMD_PRELUDE.split("#pragma")[0]
    if not x86_avx() or shutil.which("objdump") is None:
        pytest.skip("needs an x86-64 CPU with AVX and objdump")
    y = ca.SX.sym("y", 3)
    f = ca.Function("libm_rhs", [y], [ca.vertcat(ca.sqrt(1.0 + y[0] * y[0]) * y[1], ca.fmax(y[1], y[2]))])
    hc.compile_functions([f], "libm", cache=tmp_path, progress=lambda m: None, vectorized=True)
    (lib,) = tmp_path.glob("libm_x4-*.so")
    asm = subprocess.run(["objdump", "-d", str(lib)], capture_output=True, text=True, check=True).stdout
    body = asm.split("<libm_rhs_nodes>:", 1)[1].split("\n\n", 1)[0]  # the rewritten function inlined
    assert "call" in body and "vzeroupper" in body
