"""Hand-written C kernels of the solvers, compiled once through the one compile function.

Today there is one: the two sweeps of a solve with the block LU factors of a collocation
Newton matrix (``blocklu_sweeps.c``, used by :class:`cable_robot.solvers.blocklu.BlockLU`).
It is compiled by :func:`cable_robot.codegen.compiler.compile_cached` (about a second,
cached and verified like every artefact, with a build lock) and loaded with
:mod:`ctypes`; a library that fails to load counts as corrupt and is rebuilt once
(:func:`cable_robot.codegen.artefacts.heal_on_load_failure`). It replaces numba, whose
just-in-time compile cost a cold start about 12 s and every process about 0.7 s of import.
"""

from __future__ import annotations

import ctypes
import dataclasses
import threading
import warnings
from pathlib import Path

import numpy as np

from ..errors import CompilerNotFoundError
from .artefacts import heal_on_load_failure
from .compiler import BuildSpec, cache_dir, compile_cached

#: Source of the block LU sweeps.
SWEEPS_SOURCE = Path(__file__).with_name("blocklu_sweeps.c")

_LOCK = threading.Lock()
_LOADED: dict[str, "BlockSweeps | None"] = {}


def _pointer(a: np.ndarray) -> ctypes.c_void_p:
    return ctypes.c_void_p(a.ctypes.data)


@dataclasses.dataclass(frozen=True)
class BlockSweeps:
    """The compiled sweeps (``blocklu_sweeps.c``) of one loaded library.

    Attributes:
        path: The cached shared library.
    """

    path: Path
    _lib: ctypes.CDLL = dataclasses.field(repr=False)

    def forward(self, lu: np.ndarray, piv: np.ndarray, e: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward sweep. lu (k, na + n, n), piv (k, n) int32 0-based, e (na,), r (k, n).

        Returns:
            (g (k, n), e (na,)): the substituted interval rows and the rows carried out of
            the last block.
        """
        k, rows, n = lu.shape
        e = np.array(e, dtype=float)  # a copy: the kernel overwrites it
        g = np.empty((k, n))
        w = np.empty(rows)
        self._lib.blocklu_forward(k, rows, n, _pointer(lu), _pointer(piv), _pointer(e), _pointer(r), _pointer(g),
                                  _pointer(w))
        return g, e

    def backward(self, lu: np.ndarray, F: np.ndarray, g: np.ndarray, y_last: np.ndarray) -> np.ndarray:
        """Backward sweep y_i = U_i^{-1} (g_i - F_i y_{i+1}). Returns y (k + 1, n)."""
        k, rows, n = lu.shape
        y = np.empty((k + 1, n))
        y[k] = y_last
        v = np.empty(n)
        self._lib.blocklu_backward(k, rows, n, _pointer(lu), _pointer(F), _pointer(g), _pointer(y), _pointer(v))
        return y


def _load(path: Path) -> BlockSweeps:
    lib = ctypes.CDLL(str(path))
    long_, ptr = ctypes.c_long, ctypes.c_void_p
    lib.blocklu_forward.argtypes = [long_, long_, long_, ptr, ptr, ptr, ptr, ptr, ptr]
    lib.blocklu_forward.restype = None
    lib.blocklu_backward.argtypes = [long_, long_, long_, ptr, ptr, ptr, ptr, ptr]
    lib.blocklu_backward.restype = None
    return BlockSweeps(path=path, _lib=lib)


def block_sweeps(cache: Path | None = None, progress=None) -> BlockSweeps | None:
    """The compiled block LU sweeps, compiled into ``cache`` on first use (once per process).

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
        spec = BuildSpec(name="blocklu_sweeps", sources=(SWEEPS_SOURCE,), kind="shared", language="c",
                         flags=("-O2",))
        try:
            sweeps = heal_on_load_failure(lambda r: compile_cached(spec, cache=r or root, progress=progress), _load,
                                          "block LU sweeps")
        except CompilerNotFoundError as exc:
            warnings.warn(f"{exc} The block solve falls back to a loop of LAPACK calls (slower).", RuntimeWarning)
            sweeps = None
        _LOADED[str(root)] = sweeps
        return sweeps
