"""Hand-written C kernels of the solvers, compiled once through the one compile function.

They serve the collocation Newton matrix and are built into one library: the block LU
factorisation and the two sweeps of a solve (``blocklu_sweeps.c``, used by
:class:`cable_robot.solvers.bvp.blocklu.BlockLU`), the interval blocks from the sparse node and
midpoint Jacobians, formed inside the factorisation, and the interpolation of Jacobians
onto a refined mesh (``collocation_blocks.c``, the latter used by
:class:`cable_robot.solvers.bvp.collocation_system.CollocationSystem`). The library is compiled by
:func:`cable_robot.codegen.compiler.compile_cached` (about a second, cached and verified like
every artefact, with a build lock) and loaded with :mod:`ctypes`; a library that fails to load counts as corrupt and is rebuilt once
(:func:`cable_robot.codegen.artefacts.heal_on_load_failure`). It replaces numba, whose
just-in-time compile cost a cold start about 12 s and every process about 0.7 s of import.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import threading
import warnings
from pathlib import Path

import numpy as np

from ...errors import CompilerNotFoundError
from ...codegen.artefacts import heal_on_load_failure
from ...codegen.compiler import BuildSpec, cache_dir, compile_cached
from ...codegen.toolchain import x86_avx

#: Source of the block LU sweeps.
SWEEPS_SOURCE = Path(__file__).with_name("blocklu_sweeps.c")
#: Source of the interval blocks of the Newton matrix.
BLOCKS_SOURCE = Path(__file__).with_name("collocation_blocks.c")

#: Compiler flags of the kernels on an x86-64 CPU with AVX: the same arithmetic as ``-O3`` alone
#: (AVX has no fused multiply-add, and contraction is off anyway), in 256-bit vectors: the
#: backward sweep of a 2,529-interval solve took 7.8 ms against 10.5 ms, with the same factors
#: and solutions bit for bit (``tests/test_kernels.py``).
AVX_FLAGS = ("-O3", "-ffp-contract=off", "-mavx")
#: Elsewhere: no AVX, and no contraction (so an FMA machine computes what x86-64 does).
PLAIN_FLAGS = ("-O3", "-ffp-contract=off")

_LOCK = threading.Lock()
_LOADED: dict[str, "BlockSweeps | None"] = {}


def _pointer(a: np.ndarray) -> ctypes.c_void_p:
    return ctypes.c_void_p(a.ctypes.data)


@dataclasses.dataclass(frozen=True)
class BlockSweeps:
    """The compiled kernels (``blocklu_sweeps.c``, ``collocation_blocks.c``) of one loaded library.

    Attributes:
        path: The cached shared library.
    """

    path: Path
    _lib: ctypes.CDLL = dataclasses.field(repr=False)

    def factor(self, Ba: np.ndarray, A: np.ndarray, C: np.ndarray):
        """Block LU factors of the staircase matrix without its last block (``blocklu_factor``).

        Args:
            Ba: (na, n) conditions at a.
            A, C: (k, n, n) interval blocks.

        Returns:
            (lu (k, n, na + n), piv (k, n) int32 0-based, F (k, n, n), E (na, n)): the
            column-major factors of every block (``blocklu_sweeps.c``), and the rows carried
            out of the last block; or ``(i,)`` if block ``i`` has a zero pivot.
        """
        A, C = np.ascontiguousarray(A, dtype=float), np.ascontiguousarray(C, dtype=float)
        return self._factor("blocklu_factor", Ba, A.shape[0], A.shape[1], (_pointer(A), _pointer(C)))

    def factor_jacobians(self, Ba: np.ndarray, J: np.ndarray, Jm: np.ndarray, h: np.ndarray,
                         pattern: tuple[np.ndarray, np.ndarray]):
        """:meth:`factor` of a collocation Newton matrix given by its node and midpoint
        Jacobians (``blocklu_factor_jacobians``): each interval's blocks are formed
        (``collocation_block``, as :func:`cable_robot.solvers.bvp.collocation_system.interval_blocks_dense`
        forms them all) just before their step, never all at once.

        Args:
            Ba: (na, n) conditions at a.
            J: (k + 1, n, n) C-contiguous node Jacobians.
            Jm: (k, n, n) C-contiguous midpoint Jacobians.
            h: (k,) interval lengths.
            pattern: (row pointers (n + 1,), columns) int64 of the CSR pattern that holds
                every nonzero of J and Jm at every node.

        Returns:
            As :meth:`factor`.
        """
        n = J.shape[1]
        ptr, cols = pattern
        h = np.ascontiguousarray(h, dtype=float)
        return self._factor("blocklu_factor_jacobians", Ba, Jm.shape[0], n,
                            (_pointer(J), _pointer(Jm), _pointer(h), _pointer(ptr), _pointer(cols)))

    def _factor(self, name: str, Ba: np.ndarray, k: int, n: int, inputs: tuple):
        """Call the factorisation ``name`` (k blocks of n) with the pointers ``inputs`` after
        Ba, then its outputs, workspaces and LAPACK's routines (the caller holds the arrays
        ``inputs`` point into)."""
        Ba = np.ascontiguousarray(Ba, dtype=float)
        na = Ba.shape[0]
        rows = na + n
        lu, piv, F = np.empty((k, n, rows)), np.empty((k, n), dtype=np.int32), np.empty((k, n, n))
        E = np.empty((n, na))  # column-major na x n
        M, Z, ipiv = np.empty(rows * n), np.empty(rows * n), np.empty(n, dtype=np.int32)
        dgetrf, dtrsm, dgemm = _lapack_pointers()
        bad = getattr(self._lib, name)(k, n, na, _pointer(Ba), *inputs, _pointer(lu), _pointer(piv), _pointer(F),
                                       _pointer(E), _pointer(M), _pointer(Z), _pointer(ipiv),
                                       dgetrf, dtrsm, dgemm)
        if bad:
            return (bad - 1,)
        return lu, piv, F, E.T.copy()

    def forward(self, lu: np.ndarray, piv: np.ndarray, e: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward sweep. lu (k, n, na + n) column-major blocks, piv (k, n) int32 0-based, e (na,), r (k, n).

        Returns:
            (g (k, n), e (na,)): the substituted interval rows and the rows carried out of
            the last block.
        """
        k, n, rows = lu.shape
        e = np.array(e, dtype=float)  # a copy: the kernel overwrites it
        g = np.empty((k, n))
        w = np.empty(rows)
        self._lib.blocklu_forward(k, rows, n, _pointer(lu), _pointer(piv), _pointer(e), _pointer(r), _pointer(g),
                                  _pointer(w))
        return g, e

    def backward(self, lu: np.ndarray, F: np.ndarray, g: np.ndarray, y_last: np.ndarray) -> np.ndarray:
        """Backward sweep y_i = U_i^{-1} (g_i - F_i y_{i+1}) (column-major lu and F). Returns y (k + 1, n)."""
        k, n, rows = lu.shape
        y = np.empty((k + 1, n))
        y[k] = y_last
        v = np.empty(n)
        self._lib.blocklu_backward(k, rows, n, _pointer(lu), _pointer(F), _pointer(g), _pointer(y), _pointer(v))
        return y


    def interpolate(self, J: np.ndarray, Jm: np.ndarray | None, idx: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Jacobians at points inside the intervals of an earlier mesh (``jacobian_interpolate``).

        Args:
            J: That mesh's node Jacobians, C-contiguous (m, n, n).
            Jm: Its midpoint Jacobians, C-contiguous (m - 1, n, n), or None (linear).
            idx: The old interval of each point (k,).
            s: Each point's fraction of its interval, in [0, 1] (k,).

        Returns:
            (k, n, n): the quadratic through J_i, Jm_i and J_{i+1} at s (linear without Jm).
        """
        n = J.shape[1]
        idx, s = np.ascontiguousarray(idx, dtype=np.int64), np.ascontiguousarray(s, dtype=float)
        out = np.empty((idx.size, n, n))
        self._lib.jacobian_interpolate(idx.size, n * n, _pointer(J), None if Jm is None else _pointer(Jm),
                                       _pointer(idx), _pointer(s), _pointer(out))
        return out


def _capsule_pointer(module, name: str) -> int:
    """The address of the C function ``name`` that a Cython module exports in ``__pyx_capi__``."""
    capsule = module.__pyx_capi__[name]
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype, get_pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    return get_pointer(capsule, get_name(capsule))


@functools.lru_cache(maxsize=1)
def _lapack_pointers() -> tuple[ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]:
    """scipy's dgetrf, dtrsm and dgemm (``scipy.linalg.cython_lapack`` / ``cython_blas``), as
    function pointers for ``blocklu_factor``: the LAPACK the rest of the solver uses."""
    from scipy.linalg import cython_blas, cython_lapack

    return (ctypes.c_void_p(_capsule_pointer(cython_lapack, "dgetrf")),
            ctypes.c_void_p(_capsule_pointer(cython_blas, "dtrsm")),
            ctypes.c_void_p(_capsule_pointer(cython_blas, "dgemm")))


def _load(path: Path) -> BlockSweeps:
    lib = ctypes.CDLL(str(path))
    long_, ptr = ctypes.c_long, ctypes.c_void_p
    lib.blocklu_factor.argtypes = [long_, long_, long_, *[ptr] * 13]
    lib.blocklu_factor.restype = long_
    lib.blocklu_factor_jacobians.argtypes = [long_, long_, long_, *[ptr] * 16]
    lib.blocklu_factor_jacobians.restype = long_
    lib.blocklu_forward.argtypes = [long_, long_, long_, ptr, ptr, ptr, ptr, ptr, ptr]
    lib.blocklu_forward.restype = None
    lib.blocklu_backward.argtypes = [long_, long_, long_, ptr, ptr, ptr, ptr, ptr]
    lib.blocklu_backward.restype = None
    lib.jacobian_interpolate.argtypes = [long_, long_, ptr, ptr, ptr, ptr, ptr]
    lib.jacobian_interpolate.restype = None
    return BlockSweeps(path=path, _lib=lib)


def kernel_spec(avx: bool | None = None) -> BuildSpec:
    """The build of the kernels' library: :data:`AVX_FLAGS` where the CPU has AVX (None: ask
    this machine, :func:`cable_robot.codegen.toolchain.x86_avx`), else :data:`PLAIN_FLAGS`.
    The flags are part of the cache key."""
    flags = AVX_FLAGS if (x86_avx() if avx is None else avx) else PLAIN_FLAGS
    return BuildSpec(name="newton_kernels", sources=(SWEEPS_SOURCE, BLOCKS_SOURCE), kind="shared", language="c",
                     flags=flags)


def block_sweeps(cache: Path | None = None, progress=None) -> BlockSweeps | None:
    """The compiled kernels of the Newton matrix, compiled into ``cache`` on first use (once per process).

    Args:
        cache: Cache directory (default :func:`cable_robot.codegen.compiler.cache_dir`).
        progress: Message sink of a compile (default: stderr).

    Returns:
        The loaded kernels, or None (with a warning) when there is no C compiler and no
        cached library: the caller then uses its LAPACK loop.

    Raises:
        BuildError: The compiler failed, or the rebuilt library does not load either.
    """
    root = Path(cache) if cache is not None else cache_dir()
    with _LOCK:
        if str(root) in _LOADED:
            return _LOADED[str(root)]
        spec = kernel_spec()
        try:
            sweeps = heal_on_load_failure(lambda r: compile_cached(spec, cache=r or root, progress=progress), _load,
                                          "block LU sweeps")
        except CompilerNotFoundError as exc:
            warnings.warn(f"{exc} The block solve falls back to a loop of LAPACK calls and the interval "
                          "blocks to dense NumPy products (slower).", RuntimeWarning)
            sweeps = None
        _LOADED[str(root)] = sweeps
        return sweeps
