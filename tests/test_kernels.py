"""The hand-written C kernels (solvers/bvp/kernels.py): compiled once, cached, healed, optional."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from cable_robot.solvers.bvp import kernels
from cable_robot.errors import CompilerNotFoundError
from cable_robot.solvers.bvp.blocklu import BlockLU


def _staircase(rng, n=5, na=2, m=30):
    h = 1.0 / m
    A = -np.eye(n) - h * rng.normal(size=(m - 1, n, n))
    C = np.eye(n) - h * rng.normal(size=(m - 1, n, n))
    lu = BlockLU(np.eye(n)[:na], A, C, np.eye(n)[na:])
    b = rng.normal(size=m * n)
    return lu, (b[:na], b[na:na + (m - 1) * n].reshape(m - 1, n), b[na + (m - 1) * n:])


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """An empty cache and nothing loaded in this process."""
    monkeypatch.setattr(kernels, "_LOADED", {})
    monkeypatch.setenv("CABLE_ROBOT_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_the_sweeps_compile_once_into_the_cache_and_are_reused(fresh):
    said: list[str] = []
    first = kernels.block_sweeps(fresh, progress=said.append)
    assert first is not None and first.path.parent == fresh and first.path.is_file()
    assert any("compiling newton_kernels" in m for m in said)
    assert kernels.block_sweeps(fresh) is first  # once per process
    # a new process finds it cached: no compile
    code = ("import sys; from cable_robot.solvers.bvp import kernels; "
            "s = kernels.block_sweeps(progress=lambda m: print(m, file=sys.stderr)); print(s.path)")
    proc = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True,
                          env={**__import__("os").environ, "CABLE_ROBOT_CACHE": str(fresh)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(first.path) and "compiling" not in proc.stderr


def test_the_compiled_sweeps_give_the_lapack_loops_numbers(fresh):
    lu, args = _staircase(np.random.default_rng(3))
    sweeps = kernels.block_sweeps(fresh, progress=lambda m: None)
    g, e = sweeps.forward(lu._lu, lu._piv, args[0], np.ascontiguousarray(args[1]))
    assert g.shape == (lu.m - 1, lu.n) and e.shape == (lu.na,)
    np.testing.assert_allclose(lu.solve(*args), lu.solve_lapack(*args), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(args[0], _staircase(np.random.default_rng(3))[1][0])  # ra is not overwritten


def test_a_corrupt_cached_library_is_moved_aside_and_rebuilt(fresh, capfd):
    path = kernels.block_sweeps(fresh, progress=lambda m: None).path
    head = path.read_bytes()[:100]
    path.unlink()  # a new inode: this process has the old one mapped
    path.write_bytes(head)  # truncated: its record no longer matches
    kernels._LOADED.clear()
    again = kernels.block_sweeps(fresh, progress=lambda m: None)
    assert again.path == path and path.stat().st_size > 100
    assert list(fresh.glob(f"{path.name}.corrupt-*")), "the damaged file is kept aside"
    assert "corrupt" in capfd.readouterr().err
    lu, args = _staircase(np.random.default_rng(4))
    np.testing.assert_allclose(lu.solve(*args), lu.solve_lapack(*args), rtol=0, atol=1e-12)


def test_without_a_compiler_the_block_solve_falls_back_to_the_lapack_loop(fresh, monkeypatch):
    def no_compiler(*args, **kwargs):
        raise CompilerNotFoundError("No C compiler found (cc).")

    monkeypatch.setattr(kernels, "compile_cached", no_compiler)
    with pytest.warns(RuntimeWarning, match="falls back to a loop of LAPACK calls"):
        assert kernels.block_sweeps() is None
    lu, args = _staircase(np.random.default_rng(5))
    np.testing.assert_array_equal(lu.solve(*args), lu.solve_lapack(*args))


@pytest.mark.skipif(not kernels.x86_avx(), reason="an x86-64 CPU with AVX")
def test_the_avx_build_computes_the_plain_builds_numbers_bit_for_bit(tmp_path):
    """AVX_FLAGS vectorise the sweeps and the blocks wider, with the same operations in the
    same order: the factors and the solution of a flexible-sized Newton matrix are identical."""
    from cable_robot.codegen.compiler import compile_cached

    rng = np.random.default_rng(11)
    n, na, m = 48, 24, 200
    J = rng.normal(size=(m, n, n)) * (rng.random((n, n)) < 0.25)
    Jm = rng.normal(size=(m - 1, n, n)) * (J[0] != 0)
    from cable_robot.solvers.bvp.collocation_system import sparsity_pattern

    pattern = sparsity_pattern(J, Jm)
    h = np.full(m - 1, 1.0 / m)
    Ba = np.eye(n)[:na]
    r, ra = rng.normal(size=(m - 1, n)), rng.normal(size=na)
    out = []
    for flags in (kernels.AVX_FLAGS, ("-O3",)):
        spec = dataclasses.replace(kernels.kernel_spec(avx=True), flags=flags)
        lib = kernels._load(compile_cached(spec, cache=tmp_path, progress=lambda msg: None))
        lu, piv, F, E = lib.factor_jacobians(Ba, J, Jm, h, pattern)
        g, e = lib.forward(lu, piv, ra, r)
        out.append((lu, piv, F, E, g, e, lib.backward(lu, F, g, np.ones(n))))
    assert kernels.kernel_spec(avx=True).flags == kernels.AVX_FLAGS
    assert kernels.kernel_spec(avx=False).flags == kernels.PLAIN_FLAGS
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


def test_the_blocks_formed_in_place_give_the_copied_blocks_factors_bit_for_bit(fresh):
    """blocklu_factor_jacobians forms each interval's blocks straight into the rows of its
    factors (column-major, factored in place); blocklu_factor copies blocks formed row-major
    by the same collocation_block. The factors, the carried rows and a solve are identical."""
    import ctypes

    from cable_robot.solvers.bvp.collocation_system import sparsity_pattern

    rng = np.random.default_rng(12)
    n, na, m = 48, 24, 60
    J = rng.normal(size=(m, n, n)) * (rng.random((n, n)) < 0.25)
    Jm = rng.normal(size=(m - 1, n, n)) * (J[0] != 0)
    h = rng.uniform(0.5, 1.5, m - 1) / m
    ptr, cols = sparsity_pattern(J, Jm)
    lib = kernels.block_sweeps(fresh, progress=lambda msg: None)
    block = lib._lib.collocation_block
    block.argtypes = [ctypes.c_long] + [ctypes.c_void_p] * 3 + [ctypes.c_double] + [ctypes.c_void_p] * 4 \
        + [ctypes.c_long] * 2
    block.restype = None
    A, C = np.empty((m - 1, n, n)), np.empty((m - 1, n, n))
    for i in range(m - 1):  # row-major: entry (r, q) at r * n + q
        block(n, J[i].ctypes.data, J[i + 1].ctypes.data, Jm[i].ctypes.data, h[i], ptr.ctypes.data,
              cols.ctypes.data, A[i].ctypes.data, C[i].ctypes.data, n, 1)
    Ba = np.eye(n)[:na] + 0.1 * rng.normal(size=(na, n))
    copied = lib.factor(Ba, A, C)
    in_place = lib.factor_jacobians(Ba, J, Jm, h, (ptr, cols))
    for a, b in zip(copied, in_place):
        np.testing.assert_array_equal(a, b)
    r, ra = rng.normal(size=(m - 1, n)), rng.normal(size=na)
    np.testing.assert_array_equal(lib.forward(copied[0], copied[1], ra, r)[0],
                                  lib.forward(in_place[0], in_place[1], ra, r)[0])
