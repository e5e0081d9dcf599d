"""The toolchain: where the cache is, which compiler builds, and the versions a build depends on.

:func:`cache_dir` is the one place the cache directory is chosen (``$CABLE_ROBOT_CACHE``,
else ``$XDG_CACHE_HOME/cable_robot``, else ``~/.cache/cable_robot``, else the per-user
temporary cache). :func:`find_compiler` finds a C or C++ compiler (``$CC`` / ``$CXX``
first) or says what to install. Used by :mod:`.compiler`, which re-exports these names.
"""

from __future__ import annotations

import functools
import os
import platform
import shutil
import subprocess
from importlib import metadata
from pathlib import Path

from ..errors import CompilerNotFoundError, ParameterError
from .artefacts import fallback_cache, notice
from .children import one_line

INSTALL_HINT = (
    "Install a C/C++ compiler, e.g. `sudo apt install g++` (Debian/Ubuntu), "
    "`sudo dnf install gcc-c++` (Fedora) or `conda install -c conda-forge cxx-compiler`, "
    "or point the CXX / CC environment variable at one."
)


def cache_dir() -> Path:
    """Return the cache directory, creating it if needed.

    Returns:
        ``$CABLE_ROBOT_CACHE``, else ``$XDG_CACHE_HOME/cable_robot``, else
        ``~/.cache/cable_robot``; if that cannot be created, the per-user temporary
        cache (with a one-line warning on stderr). An existing read-only directory is
        returned as is.
    """
    env = os.environ.get("CABLE_ROBOT_CACHE")
    if env:
        path = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        path = (Path(xdg) if xdg else Path.home() / ".cache") / "cable_robot"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fb = fallback_cache()
        notice(f"cable-robot: warning: cannot create the cache {path} ({one_line(exc)}); "
               f"using the temporary cache {fb}")
        return fb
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
    raise CompilerNotFoundError(f"No {language} compiler found (tried {tried}). {INSTALL_HINT}")


@functools.lru_cache(maxsize=None)
def compiler_version(compiler: str) -> str:
    """First line of ``compiler --version`` (memoised per process).

    Raises:
        CompilerNotFoundError: The compiler does not run.
    """
    try:
        out = subprocess.run([compiler, "--version"], capture_output=True, text=True, check=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as exc:  # pragma: no cover - broken toolchain
        raise CompilerNotFoundError(f"Compiler {compiler!r} does not run: {exc}. {INSTALL_HINT}") from exc
    return out.stdout.strip().splitlines()[0] if out.stdout.strip() else compiler


def current_compiler(language: str) -> tuple[str | None, str | None]:
    """(path, version) of the compiler for ``language``, or (None, None) if there is none that runs."""
    try:
        compiler = find_compiler(language)
        return compiler, compiler_version(compiler)
    except CompilerNotFoundError:
        return None, None


@functools.lru_cache(maxsize=None)
def machine_id() -> str:
    """Which machine this is, for code that runs here or not: hostname, architecture, the
    CPU's instruction-set flags (a library built with AVX on one machine dies with SIGILL
    on one without) and the Python and CasADi versions (16 hex digits of their sha256)."""
    import hashlib
    import platform
    import sys

    flags = ""
    try:
        with open("/proc/cpuinfo") as fh:
            flags = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith(("flags", "Features"))), "")
    except OSError:
        pass
    text = "\n".join([platform.node(), platform.machine(), flags, ".".join(map(str, sys.version_info[:2])),
                      package_version("casadi")])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def package_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "absent"


def x86_avx() -> bool:
    """Whether this is an x86-64 machine whose kernel reports AVX (Linux's /proc/cpuinfo)."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return "avx" in line.split(":", 1)[1].split()
    except OSError:
        pass
    return False
