"""Generated C for the Hamiltonian system (docs/model.md section 4), compiled and loaded.

CasADi's code generator writes the right-hand side and its Jacobian as plain C, always
into a private temporary directory outside the cache. A copy named
``<cache>/generated/<name>-<sha256 prefix>.c`` is kept for inspection: it is written only
if it is missing and the cache is writable, and a cached copy whose bytes differ from the
fresh code (truncated, edited) is moved aside and rewritten; the compiler is always given
code identical to the fresh code, so a damaged copy can neither hide a valid library nor
be compiled. The C goes through the single compile function
:func:`cable_robot.codegen.compiler.compile_cached` (cache keyed by the code, the flags and
the pin/casadi/Python versions). A small index file beside the copy,
``<name>-<fingerprint>.source``, names the C that the serialised Functions generate, so a
warm start loads the cached library without generating the code again (about 2 s per
Hamiltonian). The code takes the robot's numbers as inputs (the ``theta`` block of the parameter vector, :func:`cable_robot.drives.build_parametric_drive_model`),
so robots of one topology generate the same code and share one library. A library is
loaded in a child process and evaluated there against the Functions it was generated from
(the CasADi virtual machine, on seeded sample inputs, :data:`.children.EXTERNAL_VM_TEST`):
a new one before it enters the cache, a cached one once per machine before a process
loads it (:func:`cable_robot.codegen.compiler.compile_cached`). A cached one is also
hash-checked, and a load that fails anyway counts as corrupt (moved aside, rebuilt once). Flags: :func:`default_flags` (``$CABLE_ROBOT_CFLAGS`` overrides, e.g.
``"-O1"``).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import sys
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from ..atomic import write_bytes_atomic, write_text_atomic
from ..errors import BuildError, CompilerNotFoundError, ParameterError
from .artefacts import heal_on_load_failure, notice, quarantine, sha256_file, writable
from .children import EXTERNAL_VM_TEST, smoke_test
from .compiler import BuildSpec, cache_dir, compile_cached
from .toolchain import x86_avx
from .simd import LANES, SIMD_VM_TEST, VERSION, UnsupportedCode, check_shape, load_kernels, vectorized_source

#: Flags of the generated code where the CPU has AVX: -O2 with AVX's three-operand
#: instructions, without contraction to fused multiply-adds, so that the numbers are bit
#: for bit those of -O1 (``benchmarks/bench_compile.py``). They depend on the machine only,
#: not on the compiler, so that a complete cache needs no compiler to be found.
AVX_FLAGS: tuple[str, ...] = ("-O2", "-ffp-contract=off", "-mavx")

#: Flags of the generated code that the solvers call less (``hot=False`` in
#: :func:`default_flags`: the `hold` Hamiltonians and the direct node functions) where the CPU
#: has AVX: -O1 with AVX, the same numbers bit for bit, compiled in a third less time for a
#: tenth more time per call. Measured side by side on one core (GCC 12, 2026-12-25): compile
#: 26.0 s against 33.3 s (flexible `hold` Hamiltonian), 25.1 against 37.3 s (rigid `hold`),
#: 24.9 against 33.6 s (flexible node function), 20.3 against 40.7 s (rigid); the flexible
#: `rest` Jacobian over 2,000 nodes 211 ms against 190 ms, its right-hand side the same.
LIGHT_AVX_FLAGS: tuple[str, ...] = ("-O1", "-ffp-contract=off", "-mavx")

#: First lines of every generated file: GCC (8 or later) skips the passes whose compile
#: time grows worst on CasADi's one long basic block, for no speed: partial redundancy
#: elimination and code hoisting (30 of the 54 s of -O2 on the flexible Hamiltonian), and the
#: RTL dead store elimination (13 % of -O1's time by ``-ftime-report``: the flexible `rest`
#: Hamiltonian 26.2 s against 33.0 s, the flexible node function 27.9 against 31.4, the
#: rigid `hold` Hamiltonian 32.6 against 39.6, one compile at a time, GCC 12, 2026-12-25,
#: with the same machine code instruction for instruction: the pass finds nothing to delete
#: in CasADi's code). Other compilers ignore it.
PRELUDE = ("/* cable_robot: GCC's partial redundancy elimination, code hoisting and RTL dead store\n"
           "   elimination cost most of the compile time of this straight-line code, for no speed */\n"
           "#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 8\n"
           "#pragma GCC optimize (\"no-tree-pre\", \"no-code-hoisting\", \"no-dse\")\n"
           "#endif\n")


def default_flags(avx: bool | None = None, *, hot: bool = True) -> tuple[str, ...]:
    """Compiler flags of the generated C: ``$CABLE_ROBOT_CFLAGS`` if set, else on an x86-64 CPU
    with AVX :data:`AVX_FLAGS` (``hot``: code the solvers spend their time in, the `rest`
    Hamiltonians and the replay steps) or :data:`LIGHT_AVX_FLAGS` (the rest), else ``-O1``.

    On the flexible Hamiltonian (``benchmarks/bench_compile.py``, GCC 12, one AMD EPYC
    core) they evaluate the right-hand side in 0.84x and its Jacobian in 0.80x the time of
    -O1, with the same numbers; with :data:`PRELUDE` the compile takes 20 s against 18 s
    (-O2 without it: 54 s). The gain is AVX at -O2: -O2 alone, or -O1 with AVX, gained nothing.
    The flags are part of the cache key, so a machine without AVX builds (and caches) its
    own library.

    Args:
        avx: Whether the CPU has AVX (None: ask this machine).
        hot: Whether the code is called in the solvers' inner loops (-O2) or less (-O1): a
            cold start compiles the latter in a third less time, for the same numbers.
    """
    env = os.environ.get("CABLE_ROBOT_CFLAGS")
    if env is not None:
        return tuple(shlex.split(env))
    if not (x86_avx() if avx is None else avx):
        return ("-O1",)
    return AVX_FLAGS if hot else LIGHT_AVX_FLAGS


_CODEGEN_OPTIONS = {"with_header": False, "casadi_real": "double"}


def _fingerprint(functions: list[ca.Function], name: str, salt: str = "") -> str:
    """What the generated code is a function of: the serialised Functions (their exact
    expression graphs), the generator's options, :data:`PRELUDE`, the CasADi version and
    ``salt`` (the version of a rewrite of the generated code, :data:`cable_robot.codegen.simd.VERSION`).

    Serialising (0.3-0.5 s for a Hamiltonian and its Jacobian) is about 5 times cheaper
    than generating the C (about 2 s), so a cached library is found without generating.
    """
    h = hashlib.sha256(f"{name}\0{ca.__version__}\0{sorted(_CODEGEN_OPTIONS.items())}\0{PRELUDE}\0{salt}".encode())
    for f in functions:
        h.update(b"\0")
        h.update(f.serialize().encode())
    return h.hexdigest()


def _indexed_source(index: Path, name: str) -> Path | None:
    """The cached C copy that ``index`` names, if it is intact (its content hash matches the
    prefix in its name, ``<name>-<sha256 prefix>.c``); None otherwise."""
    try:
        src = index.parent / index.read_text().strip()
        if not (src.name.startswith(f"{name}-") and src.suffix == ".c" and src.is_file()):
            return None
        return src if sha256_file(src)[:16] == src.stem[len(name) + 1:] else None
    except (OSError, UnicodeDecodeError):
        return None


def _generate(functions: list[ca.Function], name: str, directory: Path) -> Path:
    """Write the C code of ``functions`` to ``directory/<name>-<sha256 prefix>.c``."""
    cg = ca.CodeGenerator(f"{name}.c", dict(_CODEGEN_OPTIONS))
    for f in functions:
        cg.add(f)
    cg.generate(str(directory) + os.sep)
    src = directory / f"{name}.c"
    src.write_text(PRELUDE + src.read_text())
    out = directory / f"{name}-{sha256_file(src)[:16]}.c"
    os.replace(src, out)
    return out


def _vectorize(fresh: Path, functions: list[ca.Function], name: str, directory: Path) -> Path:
    """The SIMD C (:func:`cable_robot.codegen.simd.vectorized_source`) of the scalar C ``fresh``
    of ``functions``, written to ``directory/<name>-<sha256 prefix>.c`` after :data:`PRELUDE`.

    Raises:
        UnsupportedCode: The scalar code has what the rewrite does not know.
    """
    code = PRELUDE + vectorized_source(fresh.read_text(), functions)
    tmp = directory / f"{name}.c"
    tmp.write_text(code)
    out = directory / f"{name}-{sha256_file(tmp)[:16]}.c"
    os.replace(tmp, out)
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
                      progress=None, what: str = "compiled Hamiltonian", hot: bool = True,
                      vectorized: bool = False) -> list:
    """Generate, compile (cached, verified) and load ``functions`` as CasADi externals, or
    (``vectorized``) as :class:`~cable_robot.codegen.simd.NodeKernel` s that evaluate each at four
    mesh nodes at once (:mod:`cable_robot.codegen.simd`; the library is ``<name>_x4``).

    ``what`` names the library in the message of a load that fails; ``hot`` picks its flags
    (:func:`default_flags`; a vectorised library gets the light ones either way).

    Raises:
        CompilerNotFoundError: No C compiler and no cached library.
        BuildError: Compilation failed, or the rebuilt library does not load either.
        UnsupportedCode: ``vectorized``, and the generated code has what the rewrite does not know.
    """
    cache = Path(cache) if cache is not None else cache_dir()
    # vectorised code at the light flags, hot or not: its Jacobian took 26.3 us per node at
    # -O1 against 27.5 us at -O2 (the flexible `rest` Hamiltonian), and compiled in 24-31 s
    # against 42 s, with the same numbers; the right-hand side is as fast as at -O2 only with
    # the pragma of SIMD_PRELUDE (``vzeroupper`` before the libm calls)
    flags = default_flags(hot=hot and not vectorized)
    names = [f.name() for f in functions]
    lib_name = f"{name}_x{LANES}" if vectorized else name
    if vectorized:
        for f in functions:
            check_shape(f)
        if "-ffp-contract=off" not in flags:  # every lane's numbers are the scalar code's
            flags = tuple(flags) + ("-ffp-contract=off",)
    # the index maps the Functions' fingerprint to the C they generate, so that a warm start
    # skips the generation; the C it names is hash-checked, and anything amiss regenerates
    index = cache / "generated" / f"{lib_name}-{_fingerprint(functions, name, VERSION if vectorized else '')[:16]}.source"
    with tempfile.TemporaryDirectory(prefix="cable_robot-gen-") as tmp:
        src = _indexed_source(index, lib_name)
        if src is None:
            fresh = _generate(functions, name, Path(tmp))
            if vectorized:
                fresh = _vectorize(fresh, functions, lib_name, Path(tmp))
            src = _keep_copy(fresh, cache / "generated") or fresh
            if src is not fresh and writable(index.parent):
                try:
                    write_text_atomic(index, src.name + "\n")
                except OSError:  # a read-only cache: generate again next time
                    pass
        spec = BuildSpec(name=lib_name, sources=(src,), kind="shared", language="c", flags=flags)

        def check(lib: Path) -> str | None:
            # in a child: loaded, and evaluated against the Functions it was generated from
            with tempfile.TemporaryDirectory(prefix="cable_robot-ref-") as ref:
                for f in functions:
                    f.save(str(Path(ref) / f"{f.name()}.casadi"))
                return smoke_test(SIMD_VM_TEST if vectorized else EXTERNAL_VM_TEST, str(lib), ref, *names)

        def obtain(root: Path | None) -> Path:
            return compile_cached(spec, cache=root or cache, progress=progress, check=check)

        def load(lib: Path) -> list:
            return load_kernels(lib, functions) if vectorized else [ca.external(n, str(lib)) for n in names]

        return heal_on_load_failure(obtain, load, what)


#: Libraries loaded in this process (:func:`compiled_library`): (name, id(owner), cache, vectorised) -> (owner,
#: Functions, or None where there was no compiler).
_LIBRARIES: dict = {}


def compiled_library(owner, build, name: str, *, what: str, cache: Path | None = None,
                     progress=None, hot: bool = True, vectorized: bool = False) -> list | None:
    """The compiled Functions ``build()`` returns, loaded once per ``owner``, name, cache and process.

    Args:
        owner: The object the Functions are built from (a drive model); it is kept alive
            with them, so its id is not reused.
        build: ``() -> [Function, ...]``, called only when the library is not loaded yet.
        name: The library's base name.
        what: What it is, for messages (``"compiled direct node function"``).
        cache, progress, hot, vectorized: As for :func:`compile_functions` (progress default: stderr).

    Returns:
        The externals (the kernels, ``vectorized``), or None (with a warning) when there is no
        compiler and no cached library: the caller falls back to the CasADi virtual machine.

    Raises:
        BuildError: Compilation failed, or the rebuilt library does not load either.
    """
    key = (name, id(owner), str(Path(cache) if cache is not None else cache_dir()), vectorized)
    hit = _LIBRARIES.get(key)
    if hit is not None and hit[0] is owner:
        return hit[1]
    say = progress or (lambda m: print(m, file=sys.stderr, flush=True))
    try:
        funcs = compile_functions(build(), name, cache=cache, progress=say, what=what, hot=hot, vectorized=vectorized)
    except CompilerNotFoundError as exc:
        warnings.warn(f"{exc} The {what} falls back to the CasADi virtual machine (slower).", RuntimeWarning)
        funcs = None
    _LIBRARIES[key] = (owner, funcs)
    return funcs


#: ``CABLE_ROBOT_SIMD``: ``on`` (default) vectorises every Hamiltonian, ``rest`` only the `rest`
#: ones (the `hold` ones node by node at the light flags: 25-26 s of compile against 35.6 and
#: 37.6 s), ``off`` none (the scalar externals, for comparisons: ``benchmarks/bench_simd.py``).
SIMD_ENV = "CABLE_ROBOT_SIMD"


def simd_mode() -> str:
    """``"on"`` (also when unset or empty), ``"rest"`` or ``"off"`` (:data:`SIMD_ENV`).

    Raises:
        ParameterError: Any other value.
    """
    raw = os.environ.get(SIMD_ENV, "").strip().lower() or "on"
    if raw not in ("on", "rest", "off"):
        raise ParameterError(f"{SIMD_ENV} must be 'on' (every Hamiltonian four nodes at once, the default), 'rest' "
                             f"(the `rest` ones only) or 'off' (node by node), got {raw!r}; unset it for the default",
                             value=raw, name=SIMD_ENV)
    return raw


def simd_enabled(hot: bool = True) -> bool:
    """Whether a `rest` (``hot``) or `hold` system is evaluated four nodes at once (:data:`SIMD_ENV`)."""
    mode = simd_mode()
    return mode == "on" or (mode == "rest" and hot)


def compiled_functions(system, *, cache: Path | None = None, progress=None, vectorized: bool | None = None):
    """Compiled (rhs, jac) of a Hamiltonian system, or None (with a warning) without a compiler.

    ``vectorized`` (None: :func:`simd_enabled`, by default True):
    :class:`~cable_robot.codegen.simd.NodeKernel` s that evaluate four nodes at once with the
    scalar code's numbers (:mod:`cable_robot.codegen.simd`); where the rewrite does not know
    the generated code (a drive model with an operation it lacks), the CasADi externals of the
    scalar code instead, with a progress line saying so.

    Loaded once per system, cache directory and process (:func:`compiled_library`): a
    second solver of the same system reuses the loaded library. Without a compile, a
    ``progress`` sink hears that the cached library serves every robot of the topology.
    """
    name = f"hamiltonian_{system.model.kind}_{system.boundary}_{system.costate}"
    said: list[str] = []

    def watch(msg: str) -> None:
        said.append(msg)
        (progress or (lambda m: print(m, file=sys.stderr, flush=True)))(msg)

    # the `rest` systems carry the payload searches; the `hold` ones carry the torque-state stage
    # of every tension-bounded `rest` try and the `hold` searches (the study with them node by
    # node: 43.0-45.7 s in four runs, against 38.9-43.8 s in three vectorised, in noisy hours)
    hot = system.boundary == "rest"

    def library(simd: bool):
        return compiled_library(system, lambda: [system.rhs, system.jac], name, what="compiled Hamiltonian",
                                cache=cache, progress=watch, hot=hot, vectorized=simd)

    try:
        funcs = library(simd_enabled(hot) if vectorized is None else vectorized)
    except UnsupportedCode as exc:
        watch(f"cable-robot: {name}: evaluated node by node ({exc})")
        funcs = library(False)
    if funcs is None:
        return None
    if progress is not None and system.model.n_theta and not any("compiling" in m for m in said):
        progress(f"cable-robot: {name}: no compile, the cached library serves every robot of this topology")
    return funcs[0], funcs[1]
