"""Generated C for the Hamiltonian system (docs/model.md section 4), compiled and loaded.

CasADi's code generator writes the right-hand side and its Jacobian as plain C; the
file goes through the single compile function :func:`cable_robot.codegen.compiler.compile_cached`
(cache keyed by the generated source, the flags, the compiler and the pin/casadi
versions) and is loaded with ``casadi.external``. Flags: ``-O1`` by default
(``$CABLE_ROBOT_CFLAGS`` overrides, e.g. ``"-O2 -march=native"``): on CasADi's
straight-line code -O2/-O3 cost much more compile time for little speed.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from ..errors import CompilerNotFoundError
from .compiler import BuildSpec, cache_dir, compile_cached


def generate_c(functions: list[ca.Function], name: str, directory: Path) -> Path:
    """Write C code for ``functions`` into ``directory`` atomically; return the file.

    The file name carries a hash of the code, so equal code is written once.
    """
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory, prefix=".gen-") as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double"})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        src = Path(tmp) / f"{name}.c"
        digest = hashlib.sha256(src.read_bytes()).hexdigest()[:16]
        target = directory / f"{name}-{digest}.c"
        if not target.exists():
            os.replace(src, target)
    return target


def compile_functions(functions: list[ca.Function], name: str, *, cache: Path | None = None,
                      progress=None) -> list[ca.Function]:
    """Generate, compile (cached) and load ``functions`` as CasADi externals.

    Raises:
        CompilerNotFoundError: No C compiler.
        BuildError: Compilation failed.
    """
    cache = Path(cache) if cache is not None else cache_dir()
    src = generate_c(functions, name, cache / "generated")
    flags = tuple(shlex.split(os.environ.get("CABLE_ROBOT_CFLAGS", "-O1")))
    lib = compile_cached(BuildSpec(name=name, sources=(src,), kind="shared", language="c", flags=flags),
                         cache=cache, progress=progress)
    return [ca.external(f.name(), str(lib)) for f in functions]


def compiled_functions(system, *, cache: Path | None = None, progress=None):
    """Compiled (rhs, jac) of a Hamiltonian system, or None (with a warning) without a compiler."""
    name = f"hamiltonian_{system.model.kind}_{system.boundary}_{system.costate}"
    try:
        rhs, jac = compile_functions([system.rhs, system.jac], name, cache=cache, progress=progress)
    except CompilerNotFoundError as exc:
        warnings.warn(f"{exc} Falling back to the CasADi virtual machine (slower).", RuntimeWarning)
        return None
    return rhs, jac
