"""The project's single entry point for compiling C/C++ code, with an on-disk cache.

Everything the package compiles (the Pinocchio-CasADi bridge of docs/model.md section 2,
and generated C for the Hamiltonian systems of docs/model.md section 4) goes through
:func:`compile_cached`. It never builds shell strings: the compiler is run with an
argument list. A build happens in a private temporary directory inside the cache and
the finished artefact is moved into place with an atomic :func:`os.replace`, so two
processes building at once, or a build that is interrupted, never leave a half-written
or corrupt file in the cache.

Cache location: ``$CABLE_ROBOT_CACHE`` if set, else ``$XDG_CACHE_HOME/cable_robot``,
else ``~/.cache/cable_robot``. The cache key covers the sources, the flags, the
compiler's version string and the installed pin and casadi versions, so another
version of any of them triggers a rebuild.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

from ..errors import BuildError, CompilerNotFoundError, ParameterError

#: Optimisation flags for generated code. -O1 keeps compile times of large generated
#: expression graphs reasonable; -O2/-O3 gain little on straight-line CasADi code.
DEFAULT_OPT_FLAGS: tuple[str, ...] = ("-O1",)

_INSTALL_HINT = (
    "Install a C/C++ compiler, e.g. `sudo apt install g++` (Debian/Ubuntu), "
    "`sudo dnf install gcc-c++` (Fedora) or `conda install -c conda-forge cxx-compiler`, "
    "or point the CXX / CC environment variable at one."
)


def cache_dir() -> Path:
    """Return the cache directory, creating it if needed.

    Returns:
        ``$CABLE_ROBOT_CACHE``, else ``$XDG_CACHE_HOME/cable_robot``, else
        ``~/.cache/cable_robot``.
    """
    env = os.environ.get("CABLE_ROBOT_CACHE")
    if env:
        path = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        path = (Path(xdg) if xdg else Path.home() / ".cache") / "cable_robot"
    path.mkdir(parents=True, exist_ok=True)
    return path


def find_compiler(language: str = "c++") -> str:
    """Locate a compiler.

    Args:
        language: ``"c++"`` (uses ``$CXX``, then g++, c++, clang++) or ``"c"`` (``$CC``,
            then gcc, cc, clang).

    Returns:
        The absolute path of the compiler executable.

    Raises:
        CompilerNotFoundError: No compiler was found; the message says what to install.
    """
    if language == "c++":
        env, candidates = os.environ.get("CXX"), ("g++", "c++", "clang++")
    elif language == "c":
        env, candidates = os.environ.get("CC"), ("gcc", "cc", "clang")
    else:
        raise ParameterError(f"language must be 'c' or 'c++', got {language!r}", value=language, name="language")
    for name in ((env,) if env else ()) + candidates:
        found = shutil.which(name)
        if found:
            return found
    tried = ", ".join(((env,) if env else ()) + candidates)
    raise CompilerNotFoundError(f"No {language} compiler found (tried {tried}). {_INSTALL_HINT}")


def _compiler_version(compiler: str) -> str:
    try:
        out = subprocess.run([compiler, "--version"], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:  # pragma: no cover - broken toolchain
        raise CompilerNotFoundError(f"Compiler {compiler!r} does not run: {exc}. {_INSTALL_HINT}") from exc
    return out.stdout.strip().splitlines()[0] if out.stdout.strip() else compiler


def _package_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "absent"


@dataclasses.dataclass(frozen=True)
class BuildSpec:
    """What to compile and how.

    Attributes:
        name: Artefact base name (the cached file is ``<name>-<key><suffix>``).
        sources: Source files to compile.
        kind: ``"shared"`` for a shared library, ``"executable"`` for a program.
        language: ``"c"`` or ``"c++"``.
        include_dirs: ``-I`` directories.
        library_dirs: ``-L`` directories, also added as run paths.
        libraries: ``-l`` libraries.
        defines: Preprocessor definitions, ``NAME`` or ``NAME=VALUE``.
        flags: Extra compiler flags (optimisation flags go here).
    """

    name: str
    sources: tuple[Path, ...]
    kind: str = "shared"
    language: str = "c"
    include_dirs: tuple[Path, ...] = ()
    library_dirs: tuple[Path, ...] = ()
    libraries: tuple[str, ...] = ()
    defines: tuple[str, ...] = ()
    flags: tuple[str, ...] = DEFAULT_OPT_FLAGS

    def __post_init__(self) -> None:
        if self.kind not in ("shared", "executable"):
            raise ParameterError(f"BuildSpec.kind must be 'shared' or 'executable', got {self.kind!r}", value=self.kind,
                                 name="kind")
        if self.language not in ("c", "c++"):
            raise ParameterError(f"BuildSpec.language must be 'c' or 'c++', got {self.language!r}",
                                 value=self.language, name="language")
        for src in self.sources:
            if not Path(src).is_file():
                raise BuildError(f"BuildSpec source {src} does not exist", value=str(src), name="sources")


def _cache_key(spec: BuildSpec, compiler: str) -> str:
    h = hashlib.sha256()
    for src in spec.sources:
        h.update(Path(src).read_bytes())
    payload = {
        "spec": [spec.kind, spec.language, [str(p) for p in spec.include_dirs],
                 [str(p) for p in spec.library_dirs], list(spec.libraries), list(spec.defines),
                 list(spec.flags)],
        "compiler": _compiler_version(compiler),
        "pin": _package_version("pin"),
        "casadi": _package_version("casadi"),
        "python": sys.version_info[:2],
    }
    h.update(json.dumps(payload, sort_keys=True).encode())
    return h.hexdigest()[:16]


def compile_cached(spec: BuildSpec, *, cache: Path | None = None, progress=None) -> Path:
    """Compile ``spec`` once and return the cached artefact.

    Args:
        spec: What to build.
        cache: Cache directory; defaults to :func:`cache_dir`.
        progress: Callable taking a message string, called before a (slow) build;
            defaults to printing on stderr.

    Returns:
        Path of the compiled shared library or executable inside the cache.

    Raises:
        CompilerNotFoundError: No compiler is installed.
        BuildError: The compiler failed; the message holds the tail of its output.
    """
    compiler = find_compiler(spec.language)
    cache = Path(cache) if cache is not None else cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    suffix = ".so" if spec.kind == "shared" else ""
    target = cache / f"{spec.name}-{_cache_key(spec, compiler)}{suffix}"
    if target.exists():
        return target
    say = progress if progress is not None else (lambda msg: print(msg, file=sys.stderr, flush=True))
    args: list[str] = [compiler]
    args += list(spec.flags)
    if spec.language == "c++":
        args.append("-std=c++17")
    if spec.kind == "shared":
        args += ["-shared", "-fPIC"]
    args += [f"-D{d}" for d in spec.defines]
    args += [f"-I{p}" for p in spec.include_dirs]
    args += [str(s) for s in spec.sources]
    with tempfile.TemporaryDirectory(prefix=f".build-{spec.name}-", dir=cache) as tmp:
        out = Path(tmp) / target.name
        args += ["-o", str(out)]
        args += [f"-L{p}" for p in spec.library_dirs]
        args += [f"-Wl,-rpath,{p}" for p in spec.library_dirs]
        args += [f"-l{lib}" for lib in spec.libraries]
        say(f"cable-robot: compiling {spec.name} with {Path(compiler).name} (cached in {cache}) ...")
        t0 = time.perf_counter()
        proc = subprocess.run(args, capture_output=True, text=True)
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout)[-4000:]
            raise BuildError(f"Compiling {spec.name} failed (exit {proc.returncode}).\n"
                             f"Command: {args}\nCompiler output (tail):\n{tail}")
        os.replace(out, target)  # atomic within one file system
        say(f"cable-robot: compiled {spec.name} in {time.perf_counter() - t0:.1f} s")
    return target
