"""The project's single entry point for compiling C/C++ code, with a verified on-disk cache.

Everything the package compiles (the Pinocchio-CasADi bridge of docs/model.md section 2,
and generated C for the Hamiltonian systems of docs/model.md section 4) goes through
:func:`compile_cached`. It never builds shell strings: the compiler is run with an
argument list, in a session of its own, and killed with its children (``cc1``...) if the
build is interrupted (:func:`cable_robot.codegen.children.run_child`). A build happens in
a private temporary directory and the finished artefact is moved into place with an atomic
:func:`os.replace`, followed by its sidecar record.

The toolchain (the cache location and compiler discovery) is :mod:`.toolchain`; its names
are re-exported here. Cache location: ``$CABLE_ROBOT_CACHE`` if set, else ``$XDG_CACHE_HOME/cable_robot``,
else ``~/.cache/cable_robot``; if it cannot be created, or an artefact is missing and it
is not writable, the per-user temporary cache ``<tmp>/cable_robot-<uid>`` is used, with a
one-line warning. A read-only cache that holds valid artefacts is used as is.

Cache key and compiler: the key (the ``<key>`` of ``<name>-<key><suffix>``) covers the
sources, the spec (kind, language, directories, libraries, defines, flags) and the
installed pin, casadi and Python versions, but *not* the compiler, so a complete cache
works with no compiler installed. The compiler's path and version string are recorded
in the artefact's sidecar ``<artefact>.json`` (with its sha256 and size); when a compiler
is present and its version differs from the recorded one, the artefact is rebuilt in
place (if the cache is writable; else it is used as is). An artefact of the previous
layout (key with the compiler version, no sidecar) is adopted once, after the same
child-process check as a new build, so an upgrade does not recompile everything.

Verification (:mod:`cable_robot.codegen.artefacts`): each artefact is checked against
its sidecar's sha256 when it is returned (hashed once per process); a corrupt one
(truncated, garbage, no sidecar) is moved aside to ``<name>.corrupt-<time>``, rebuilt
once and reported in one line on stderr. A new build passes a check in a child process
first (a shared library is dlopen'ed there, or the caller's ``check`` runs), so a library
that crashes when loaded never reaches the cache or the calling process; if the rebuild
fails its check, :class:`BuildError` says so.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable

from ..atomic import write_text_atomic
from ..errors import BuildError, CompilerNotFoundError, ParameterError
from .artefacts import build_lock, install, notice, quarantine, read_record, sidecar, verify, writable_root
from .children import DLOPEN_TEST, describe_exit, kill_children, one_line, run_child, smoke_test
from .toolchain import INSTALL_HINT, cache_dir, current_compiler, find_compiler, machine_id, package_version

#: Optimisation flags for generated code. -O1 keeps compile times of large generated
#: expression graphs reasonable; -O2/-O3 gain little on straight-line CasADi code.
DEFAULT_OPT_FLAGS: tuple[str, ...] = ("-O1",)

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
        headers: Headers the sources include (not compiled; part of the cache key).

    Several sources are compiled to objects in parallel, one compiler per source, then linked.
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
    headers: tuple[Path, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in ("shared", "executable"):
            raise ParameterError(f"BuildSpec.kind must be 'shared' or 'executable', got {self.kind!r}", value=self.kind,
                                 name="kind")
        if self.language not in ("c", "c++"):
            raise ParameterError(f"BuildSpec.language must be 'c' or 'c++', got {self.language!r}",
                                 value=self.language, name="language")
        for src in (*self.sources, *self.headers):
            if not Path(src).is_file():
                raise BuildError(f"BuildSpec source {src} does not exist", value=str(src), name="sources")


def _key_inputs(spec: BuildSpec) -> dict:
    """What the cache key covers besides the source bytes (recorded in the sidecar too)."""
    return {
        "spec": [spec.kind, spec.language, [str(p) for p in spec.include_dirs],
                 [str(p) for p in spec.library_dirs], list(spec.libraries), list(spec.defines),
                 list(spec.flags)],
        "pin": package_version("pin"),
        "casadi": package_version("casadi"),
        "python": list(sys.version_info[:2]),
    }


def _cache_key(spec: BuildSpec, compiler: str | None = None) -> str:
    """16 hex digits of the sha256 of the sources and :func:`_key_inputs`.

    Args:
        spec: What to build.
        compiler: Ignored: the compiler is not part of the key (see the module docstring).
    """
    h = hashlib.sha256()
    for src in (*spec.sources, *spec.headers):
        h.update(Path(src).read_bytes())
    h.update(json.dumps(_key_inputs(spec), sort_keys=True).encode())
    return h.hexdigest()[:16]


def _state(target: Path, version: str | None) -> tuple[str, str | None]:
    """``("ok" | "stale" | "corrupt" | "missing", reason)`` of a cached artefact."""
    if not target.exists():
        return "missing", None
    reason = verify(target)
    if reason is not None:
        return "corrupt", reason
    recorded = (read_record(target) or {}).get("compiler_version")
    if version is not None and recorded != version:
        return "stale", f"built with {recorded!r}, the compiler is now {version!r}"
    return "ok", None


def compile_cached(spec: BuildSpec, *, cache: Path | None = None, progress=None,
                   check: Callable[[Path], str | None] | None = None) -> Path:
    """Compile ``spec`` once and return the verified cached artefact.

    Args:
        spec: What to build.
        cache: Cache directory; defaults to :func:`cache_dir`.
        progress: Callable taking a message string, called before a (slow) build;
            defaults to printing on stderr. Corruption reports and cache warnings always
            go to stderr.
        check: Test of a freshly built artefact, given its path: returns None if it is
            fine, else the reason; it must not load the artefact in this process. Default:
            dlopen a shared library in a child process; none for an executable.

    Returns:
        Path of the compiled shared library or executable inside the cache (or inside the
        temporary cache if the cache is not writable and lacks it).

    Raises:
        CompilerNotFoundError: No compiler is installed and the artefact is not cached.
        BuildError: The compiler failed (the message holds the tail of its output), or
            the fresh build fails its check.
    """
    say = progress if progress is not None else (lambda msg: print(msg, file=sys.stderr, flush=True))
    cache = Path(cache) if cache is not None else cache_dir()
    suffix = ".so" if spec.kind == "shared" else ""
    name = f"{spec.name}-{_cache_key(spec)}{suffix}"
    compiler, version = current_compiler(spec.language)
    target = cache / name
    state, reason = _state(target, version)
    if state == "ok":
        state, reason = _tested(spec, target, check)
        if state == "ok":
            return target
    report = None
    root = writable_root(cache)
    if root != cache:  # read-only (or uncreatable) cache
        if state == "stale":
            tested, why = _tested(spec, target, check)
            if tested == "ok":
                return target  # valid, only built by another compiler, and it passes here: use it as is
            state, reason = tested, why
        if state == "corrupt":
            report = f"cached {name} in {cache} is corrupt ({reason}); the cache is not writable, so"
        target = root / name
        state, reason = _state(target, version)
        if state == "ok":
            state, reason = _tested(spec, target, check)
        if state == "ok":
            if report:
                notice(f"cable-robot: {report} the copy in {root} is used")
            return target
    if compiler is None:
        why = "missing" if state == "missing" else f"corrupt ({reason})"
        try:
            find_compiler(spec.language)
            msg = f"The {spec.language} compiler does not run. {INSTALL_HINT}"
        except CompilerNotFoundError as exc:
            msg = str(exc)
        raise CompilerNotFoundError(f"{msg} It is needed because {name} is {why} in the cache {root}.",
                                    value=str(target))
    with build_lock(target, say):
        # decided once under the lock: another process may have built or healed it meanwhile
        state, reason = _state(target, version)
        intact = state != "corrupt"  # its checksum matches (a failed test is no checksum fault)
        if state == "ok":
            state, reason = _tested(spec, target, check)
            if state == "ok":
                return target  # another process built it while this one waited
        return _repair_or_build(spec, compiler, version, target, check, say, root, cache, report,
                                (state, reason), intact)


def tested_stamp(target: Path) -> Path:
    """``<artefact>.tested-<machine>``: the sha256 of the artefact that passed its test in a
    child process on this machine (:func:`~.toolchain.machine_id`)."""
    return target.with_name(f"{target.name}.tested-{machine_id()}")


def _tested(spec: BuildSpec, target: Path, check: Callable[[Path], str | None] | None) -> tuple[str, str | None]:
    """An intact artefact, tested in a child process once per machine before this process
    loads it: ``("ok", None)``, or ``("corrupt", why)`` when the test fails (a library whose
    code dies with SIGILL here, or whose record was forged to match).

    The pass is stamped with the artefact's sha256, so an artefact replaced under the same
    name is tested again; where the stamp cannot be written, the test runs every time.
    """
    rec = read_record(target) or {}
    stamp = tested_stamp(target)
    try:
        if stamp.read_text().strip() == rec.get("sha256"):
            return "ok", None
    except OSError:
        pass
    why = _check(spec, target, check)
    if why is not None:
        return "corrupt", f"it fails its test in a child process on this machine: {why}"
    _stamp_tested(target, rec.get("sha256"))
    return "ok", None


def _stamp_tested(target: Path, sha: str | None) -> None:
    """Record that ``target`` (of ``sha``) passed its test here; a read-only cache records nothing."""
    if sha:
        try:
            write_text_atomic(tested_stamp(target), sha + "\n")
        except OSError:
            pass


def _repair_or_build(spec: BuildSpec, compiler: str, version: str | None, target: Path,
                     check: Callable[[Path], str | None] | None, say, root: Path, cache: Path,
                     report: str | None, found: tuple[str, str | None], intact: bool) -> Path:
    """Under the artefact's build lock: quarantine a corrupt one, adopt a legacy one, or build.

    ``found`` is the artefact's ``(state, reason)`` as the caller decided it under the lock
    (checksum, then the test in a child), and ``intact`` whether its checksum matched.
    """
    name = target.name
    state, reason = found
    if state == "corrupt":
        try:
            # an intact file that fails its test: no recheck of its checksum (that matches)
            moved = quarantine(target, recheck=not intact)
        except OSError as exc:
            raise BuildError(f"Cannot move the corrupt {target} aside ({one_line(exc)}). Delete it by hand.",
                             value=str(target)) from exc
        if moved is None and _state(target, version)[0] == "ok":
            return target  # another process has just rebuilt it
        report = f"cached {name} was corrupt ({reason}); moved to {moved.name if moved else '(gone)'}, rebuilding"
    elif state == "stale":
        say(f"cable-robot: {name} was {reason}; rebuilding")
    elif state == "missing" and _adopt_legacy(spec, compiler, version, target, check, say):
        return target
    if report:  # say why before the (possibly minutes long) build
        notice(f"cable-robot: {report}{'' if root == cache else ' in ' + str(root)}")
    return _build(spec, compiler, version, target, check, say)


def _check(spec: BuildSpec, path: Path, check: Callable[[Path], str | None] | None) -> str | None:
    """Run ``check`` (default: dlopen a shared library in a child process) on a new artefact."""
    if check is None:
        return smoke_test(DLOPEN_TEST, str(path)) if spec.kind == "shared" else None
    return check(path)


def _adopt_legacy(spec: BuildSpec, compiler: str, version: str | None, target: Path,
                  check: Callable[[Path], str | None] | None, say) -> bool:
    """Adopt an artefact of the previous cache layout (key with the compiler version, no sidecar).

    It is copied, checked in a child process like a new build, and installed under the
    new name with a sidecar; the old file is left alone. Returns whether it was adopted.
    """
    h = hashlib.sha256()
    for src in spec.sources:
        h.update(Path(src).read_bytes())
    payload = {**_key_inputs(spec), "compiler": version, "python": sys.version_info[:2]}
    h.update(json.dumps(payload, sort_keys=True).encode())
    legacy = target.with_name(f"{spec.name}-{h.hexdigest()[:16]}{target.suffix}")
    if legacy == target or not legacy.is_file() or sidecar(legacy).exists():
        return False
    with tempfile.TemporaryDirectory(prefix=f".adopt-{spec.name}-", dir=target.parent) as tmp:
        copy = Path(tmp) / target.name
        shutil.copy2(legacy, copy)
        if _check(spec, copy, check) is not None:
            return False
        install(copy, target, compiler=compiler, compiler_version=version, adopted_from=legacy.name,
                inputs={"sources": [str(s) for s in spec.sources], **_key_inputs(spec)})
        _stamp_tested(target, (read_record(target) or {}).get("sha256"))
    say(f"cable-robot: reusing {legacy.name} of the previous cache layout as {target.name}")
    return True


def _run_compiler(args: list[str], compiler: str, name: str, out: Path) -> None:
    """Run one compiler command that must write ``out``; a failure is a BuildError with its output."""
    try:
        proc = run_child(args)
    except OSError as exc:
        raise CompilerNotFoundError(f"Compiler {compiler!r} does not run: {exc}. {INSTALL_HINT}") from exc
    if proc.returncode != 0 or not out.is_file():
        tail = (proc.stderr or proc.stdout)[-4000:]
        raise BuildError(f"Compiling {name} failed ({describe_exit(proc).split(':')[0]}).\n"
                         f"Command: {args}\nCompiler output (tail):\n{tail}")


def _compile(spec: BuildSpec, compiler: str, out: Path, tmp: Path) -> None:
    """Compile and link ``spec`` into ``out``: one command for one source; for several, one
    compiler per source in parallel (threads waiting on child processes), then the link."""
    common: list[str] = [compiler, *spec.flags]
    if spec.language == "c++":
        common.append("-std=c++17")
    if spec.kind == "shared":
        common.append("-fPIC")
    common += [f"-D{d}" for d in spec.defines]
    common += [f"-I{p}" for p in spec.include_dirs]
    link = ["-shared"] if spec.kind == "shared" else []
    link += [f"-L{p}" for p in spec.library_dirs]
    link += [f"-Wl,-rpath,{p}" for p in spec.library_dirs]
    link += [f"-l{lib}" for lib in spec.libraries]
    if len(spec.sources) == 1:
        _run_compiler([*common, str(spec.sources[0]), "-o", str(out), *link], compiler, spec.name, out)
        return
    objects = [tmp / f"{i}-{Path(src).stem}.o" for i, src in enumerate(spec.sources)]
    with ThreadPoolExecutor(len(objects), thread_name_prefix=f"compile-{spec.name}") as pool:
        futures = [pool.submit(_run_compiler, [*common, "-c", str(src), "-o", str(obj)], compiler, spec.name, obj)
                   for src, obj in zip(spec.sources, objects)]
        try:
            for f in futures:
                f.result()
        except BaseException:  # a failed source, or Ctrl-C: stop the other compilers now
            # until every thread is done: a thread that starts its compiler after one
            # kill_children() would otherwise run it to the end while the pool waits
            while not all(f.done() for f in futures):
                kill_children()
                time.sleep(0.05)
            raise
    _run_compiler([compiler, *spec.flags, *[str(o) for o in objects], "-o", str(out), *link], compiler, spec.name,
                  out)


def _build(spec: BuildSpec, compiler: str, version: str | None, target: Path,
           check: Callable[[Path], str | None] | None, say) -> Path:
    """Compile ``spec`` into a temporary directory beside ``target``, check it, install it."""
    with tempfile.TemporaryDirectory(prefix=f".build-{spec.name}-", dir=target.parent) as tmp:
        out = Path(tmp) / target.name
        last = last_build_seconds(target.parent, spec.name)
        expect = f"; it took {last:.0f} s last time" if last is not None else ""
        parts = f" ({len(spec.sources)} sources in parallel)" if len(spec.sources) > 1 else ""
        say(f"cable-robot: compiling {spec.name}{parts} with {Path(compiler).name} (cached in {target.parent}"
            f"{expect}) ...")
        t0 = time.perf_counter()
        _compile(spec, compiler, out, Path(tmp))
        why = _check(spec, out, check)
        if why is not None:
            raise BuildError(f"The freshly compiled {target.name} fails its load test in a child process ({why}). "
                             f"The compiler ({compiler}) or the libraries it links against are broken: reinstall "
                             "them (e.g. `pip install --force-reinstall pin casadi`) and run again.",
                             value=str(target))
        inputs = {"sources": [str(s) for s in (*spec.sources, *spec.headers)], **_key_inputs(spec)}
        seconds = round(time.perf_counter() - t0, 2)
        try:
            install(out, target, compiler=compiler, compiler_version=version, inputs=inputs, build_seconds=seconds)
            _stamp_tested(target, (read_record(target) or {}).get("sha256"))  # it passed its test just now
        except OSError as exc:
            raise BuildError(f"Cannot write {target} into the cache ({one_line(exc)}). Free some space or set "
                             "CABLE_ROBOT_CACHE to a writable directory.", value=str(target)) from exc
        say(f"cable-robot: compiled {spec.name} in {seconds:.1f} s")
    return target


def last_build_seconds(directory: Path, name: str) -> float | None:
    """How long the newest recorded build of an artefact called ``name`` took [s], if known.

    Read from the sidecars (``build_seconds``) of ``<name>-*`` in ``directory``, whatever
    their key: the last compile of the same kind of code predicts the next one.
    """
    best = None
    for rec_path in Path(directory).glob(f"{name}-*.json"):
        rec = read_record(rec_path.with_name(rec_path.name[:-len(".json")]))
        secs = rec.get("build_seconds") if rec is not None else None
        if isinstance(secs, (int, float)):
            mtime = rec_path.stat().st_mtime
            if best is None or mtime > best[0]:
                best = (mtime, float(secs))
    return None if best is None else best[1]
