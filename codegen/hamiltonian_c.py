"""Generated C for the Hamiltonian system (docs/model.md section 4), compiled and loaded.

CasADi's code generator writes the right-hand side and its Jacobian as plain C, always
into a private temporary directory outside the cache. A copy named
``<cache>/generated/<name>-<sha256 prefix>.c`` is kept for inspection: it is written only
if it is missing and the cache is writable, and a cached copy whose bytes differ from the
fresh code (truncated, edited) is moved aside and rewritten; the compiler is always given
code identical to the fresh code, so a damaged copy can neither hide a valid library nor
be compiled. The C goes through the single compile function
:func:`cable_robot.codegen.compiler.compile_cached` (cache keyed by the code, the flags and
the pin/casadi/Python versions). The code takes the robot's numbers as inputs (the
``theta`` block of the parameter vector, :func:`cable_robot.drives.build_parametric_drive_model`),
so robots of one topology generate the same code and share one library. A new library is loaded and evaluated once on zeros in a
child process before it enters the cache; a cached one is hash-checked before
``casadi.external`` loads it here, and a load that fails anyway counts as corrupt (moved
aside, rebuilt once). Flags: ``-O1`` by default (``$CABLE_ROBOT_CFLAGS`` overrides, e.g.
``"-O2 -march=native"``): on CasADi's straight-line code -O2/-O3 cost much more compile
time for little speed.
"""

from __future__ import annotations

import os
import shlex
import sys
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from ..atomic import write_bytes_atomic
from ..errors import BuildError, CompilerNotFoundError
from .artefacts import EXTERNAL_TEST, heal_on_load_failure, notice, quarantine, sha256_file, smoke_test, writable
from .compiler import BuildSpec, cache_dir, compile_cached


def _generate(functions: list[ca.Function], name: str, directory: Path) -> Path:
    """Write the C code of ``functions`` to ``directory/<name>-<sha256 prefix>.c``."""
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double"})
    for f in functions:
        cg.add(f)
    cg.generate(str(directory) + os.sep)
    src = directory / f"{name}.c"
    out = directory / f"{name}-{sha256_file(src)[:16]}.c"
    os.replace(src, out)
    return out


def _keep_copy(fresh: Path, directory: Path) -> Path | None:
    """The cached copy of the fresh code in ``directory`` (written or healed if needed and possible).

    Returns:
        The cached copy, or None if the cache lacks a valid one and cannot be written.
    """
    target = directory / fresh.name
    digest = sha256_file(fresh)
    if target.exists():
        try:
            if sha256_file(target) == digest:
                return target
        except OSError:
            pass
        rel = f"{directory.name}/{target.name}"
        if not writable(directory):
            notice(f"cable-robot: cached {rel} is corrupt (content does not match its hash); the cache is not "
                   "writable, so it is left as is and the fresh code is compiled")
            return None
        try:
            moved = quarantine(target, recheck=False)
            write_bytes_atomic(target, fresh.read_bytes())
        except OSError:
            return None
        notice(f"cable-robot: cached {rel} was corrupt (content does not match its hash); moved to "
               f"{moved.name if moved else '(gone)'} and rewritten")
        return target
    if not writable(directory):
        return None
    try:
        return write_bytes_atomic(target, fresh.read_bytes())
    except OSError:
        return None


def generate_c(functions: list[ca.Function], name: str, directory: Path) -> Path:
    """Generate the C code of ``functions`` and return its copy in ``directory``.

    The code is generated in a temporary directory; the file ``<name>-<sha256 prefix>.c``
    in ``directory`` is written (atomically) only if it is missing or differs.

    Raises:
        BuildError: ``directory`` lacks the file and is not writable.
    """
    with tempfile.TemporaryDirectory(prefix="cable_robot-gen-") as tmp:
        kept = _keep_copy(_generate(functions, name, Path(tmp)), Path(directory))
    if kept is None:
        raise BuildError(f"Cannot write generated C into {directory}: not writable", value=str(directory))
    return kept


def compile_functions(functions: list[ca.Function], name: str, *, cache: Path | None = None,
                      progress=None) -> list[ca.Function]:
    """Generate, compile (cached, verified) and load ``functions`` as CasADi externals.

    Raises:
        CompilerNotFoundError: No C compiler and no cached library.
        BuildError: Compilation failed, or the rebuilt library does not load either.
    """
    cache = Path(cache) if cache is not None else cache_dir()
    flags = tuple(shlex.split(os.environ.get("CABLE_ROBOT_CFLAGS", "-O1")))
    names = [f.name() for f in functions]
    with tempfile.TemporaryDirectory(prefix="cable_robot-gen-") as tmp:
        fresh = _generate(functions, name, Path(tmp))
        src = _keep_copy(fresh, cache / "generated") or fresh
        spec = BuildSpec(name=name, sources=(src,), kind="shared", language="c", flags=flags)

        def check(lib: Path) -> str | None:
            return smoke_test(EXTERNAL_TEST, str(lib), *names)

        def obtain(root: Path | None) -> Path:
            return compile_cached(spec, cache=root or cache, progress=progress, check=check)

        return heal_on_load_failure(obtain, lambda lib: [ca.external(n, str(lib)) for n in names],
                                    "compiled Hamiltonian")


def compiled_functions(system, *, cache: Path | None = None, progress=None):
    """Compiled (rhs, jac) of a Hamiltonian system, or None (with a warning) without a compiler."""
    name = f"hamiltonian_{system.model.kind}_{system.boundary}_{system.costate}"
    said: list[str] = []

    def watch(msg: str) -> None:
        said.append(msg)
        (progress or (lambda m: print(m, file=sys.stderr, flush=True)))(msg)

    try:
        rhs, jac = compile_functions([system.rhs, system.jac], name, cache=cache, progress=watch)
    except CompilerNotFoundError as exc:
        warnings.warn(f"{exc} Falling back to the CasADi virtual machine (slower).", RuntimeWarning)
        return None
    if progress is not None and system.model.n_theta and not any("compiling" in m for m in said):
        progress(f"cable-robot: {name}: no compile, the cached library serves every robot of this topology")
    return rhs, jac
