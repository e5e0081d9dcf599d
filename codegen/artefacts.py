"""Verified, self-healing cache artefacts.

Every artefact in the cache of :mod:`cable_robot.codegen.compiler` (the compiled bridge,
compiled Hamiltonian libraries, per-URDF CasADi models) has a JSON *sidecar*
``<artefact>.json``, written atomically *after* the artefact (:func:`install`), holding
``sha256``, ``size`` [bytes], ``compiler``, ``compiler_version``, the build ``inputs`` and
the build time. :func:`verify` re-hashes the artefact (once per process for each
(path, inode, size, mtime)) and compares; an artefact without a readable sidecar counts
as corrupt, so a truncated shared library is never dlopen'ed. A corrupt artefact is moved
aside by :func:`quarantine` to ``<name>.corrupt-<UTC time>`` and rebuilt by its owner,
which reports it in one line with :func:`notice` (always on stderr: a warning, not
progress, so ``--quiet`` does not hide it). Installing and quarantining hold an
``fcntl`` lock on ``<dir>/.lock``, so a reader never quarantines an artefact whose
sidecar another process is still writing. Building one holds :func:`build_lock`, a lock
of that artefact alone: processes sharing a cache (study or sweep workers, two
terminals, a cluster's workers on a shared filesystem) compile it once, and the others
wait for it, then use it.

Nothing is written while every artefact is present and valid. When something must be
written, :func:`writable_root` picks the place: the cache itself, else (read-only or
uncreatable) the per-user temporary cache ``<tmp>/cable_robot-<uid>``, with a one-line
warning.

Children (compiler, bridge, smoke tests) run through
:func:`cable_robot.codegen.children.run_child` in a session of their own.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import shutil
import stat
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Iterator, TypeVar

from ..atomic import write_json_atomic
from ..errors import BuildError
from .children import one_line, run_child

T = TypeVar("T")

_HASHES: dict[tuple, str] = {}
_WARNED: set[str] = set()


def notice(message: str) -> None:
    """Print a one-line warning or healing report on stderr."""
    print(message, file=sys.stderr, flush=True)


def sha256_file(path: Path) -> str:
    """SHA-256 of a file, memoised per process by (path, inode, size, mtime)."""
    st = os.stat(path)
    key = (str(path), st.st_ino, st.st_size, st.st_mtime_ns)
    got = _HASHES.get(key)
    if got is None:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        got = _HASHES[key] = h.hexdigest()
    return got


def sidecar(path: Path) -> Path:
    """The sidecar ``<artefact>.json`` of an artefact."""
    return path.with_name(path.name + ".json")


def read_record(path: Path) -> dict | None:
    """The sidecar record of an artefact, None if missing or unreadable."""
    try:
        rec = json.loads(sidecar(path).read_text())
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def verify(path: Path) -> str | None:
    """Check an existing artefact against its sidecar.

    Returns:
        None if it is intact, else the reason it is not (e.g. ``"sha256 mismatch"``).
    """
    try:
        rec = json.loads(sidecar(path).read_text())
    except FileNotFoundError:
        return "no checksum record"
    except (OSError, ValueError) as exc:
        return f"unreadable checksum record: {one_line(exc)}"
    if not isinstance(rec, dict) or not isinstance(rec.get("sha256"), str):
        return "malformed checksum record"
    try:
        size = path.stat().st_size
        if size != rec.get("size"):
            return f"size {size} B, recorded {rec.get('size')} B"
        if sha256_file(path) != rec["sha256"]:
            return "sha256 mismatch"
    except OSError as exc:
        return f"unreadable: {one_line(exc)}"
    return None


@contextlib.contextmanager
def cache_lock(directory: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``directory/.lock`` (raises OSError if it cannot be made)."""
    fd = os.open(directory / ".lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


@contextlib.contextmanager
def build_lock(target: Path, say: Callable[[str], None]) -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``<dir>/.<artefact>.build.lock`` while ``target`` is built.

    If another process holds it, say so once and wait (a Ctrl-C still ends the wait). The
    caller checks the artefact again once it holds the lock: the other process has
    usually just built it.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(target.parent / f".{target.name}.build.lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            say(f"cable-robot: another process is compiling {target.name}; waiting for it")
            t0 = time.monotonic()
            fcntl.flock(fd, fcntl.LOCK_EX)
            say(f"cable-robot: waited {time.monotonic() - t0:.1f} s for {target.name}")
        yield
    finally:
        os.close(fd)


def install(src: Path, target: Path, **record: object) -> Path:
    """Move ``src`` to ``target`` atomically, then write the sidecar (sha256, size, ``record``).

    ``src`` may be on another file system; it is then copied next to ``target`` first and
    left where it is (the caller's temporary build folder removes it).
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    with cache_lock(target.parent):
        try:
            os.replace(src, target)
        except OSError as exc:
            if exc.errno != errno.EXDEV:
                raise
            fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
            os.close(fd)
            try:
                shutil.copyfile(src, tmp)
                os.chmod(tmp, stat.S_IMODE(os.stat(src).st_mode))
                os.replace(tmp, target)
            finally:
                Path(tmp).unlink(missing_ok=True)
        rec = {"sha256": sha256_file(target), "size": target.stat().st_size, **record,
               "built": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        write_json_atomic(sidecar(target), rec)
    return target


def quarantine(path: Path, *, recheck: bool = True) -> Path | None:
    """Move a corrupt artefact (and its sidecar) aside to ``<name>.corrupt-<UTC time>``.

    Args:
        path: The artefact.
        recheck: Verify again under the lock first; if another process has just
            installed it, leave it.

    Returns:
        The new path, or None if the artefact turned out intact (or is gone).

    Raises:
        OSError: The directory is not writable.
    """
    with cache_lock(path.parent):
        if not path.exists() or (recheck and verify(path) is None):
            return None
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        dest = path.with_name(f"{path.name}.corrupt-{stamp}")
        os.replace(path, dest)
        if sidecar(path).exists():
            os.replace(sidecar(path), sidecar(dest))
    return dest


def fallback_cache() -> Path:
    """The per-user temporary cache ``<tmp>/cable_robot-<uid>`` (created 0700, owner checked)."""
    path = Path(tempfile.gettempdir()) / f"cable_robot-{os.getuid()}"
    why = None
    try:
        path.mkdir(mode=0o700, exist_ok=True)
        st = path.lstat()
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o022:
            why = f"{path} is not a private directory of this user"
    except OSError as exc:
        why = one_line(exc)
    if why is not None:
        raise BuildError(f"Neither the cache nor the temporary cache {path} is usable ({why}). "
                         "Set CABLE_ROBOT_CACHE to a writable directory.", value=str(path))
    return path


def writable(directory: Path) -> bool:
    """Whether files can be created in ``directory`` (made if missing); probes by creating one."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=directory)
        os.close(fd)
        os.unlink(probe)
    except OSError:
        return False
    return True


def writable_root(cache: Path, sub: str = "") -> Path:
    """``cache`` if ``cache/sub`` is writable, else the temporary cache (warned once per process)."""
    if writable(cache / sub if sub else cache):
        return cache
    fb = fallback_cache()
    if fb.resolve() == Path(cache).resolve():
        raise BuildError(f"The temporary cache {fb} is not writable. Set CABLE_ROBOT_CACHE to a writable "
                         "directory.", value=str(fb))
    if str(cache) not in _WARNED:
        _WARNED.add(str(cache))
        notice(f"cable-robot: warning: cache {cache} is not writable; using the temporary cache {fb}")
    return fb


def heal_on_load_failure(obtain: Callable[[Path | None], Path], use: Callable[[Path], T], what: str) -> T:
    """Use a (verified) artefact in-process; if that fails for any reason, treat it as corrupt.

    Args:
        obtain: Returns the artefact, building it if missing, in the given cache root
            (None: the usual cache).
        use: Loads the artefact (e.g. ``casadi.external``); any Exception means corrupt.
        what: Description for the messages (e.g. ``"compiled Hamiltonian"``).

    Raises:
        BuildError: The rebuilt artefact does not load either.
    """
    path = obtain(None)
    try:
        return use(path)
    except Exception as exc:  # noqa: BLE001 - any load failure counts as corruption
        reason = f"load failed: {one_line(exc)}"
    try:
        moved, root = quarantine(path, recheck=False), None
    except OSError:  # read-only cache: rebuild in the temporary cache
        moved, root = None, fallback_cache()
    new = obtain(root)
    try:
        out = use(new)
    except Exception as exc:  # noqa: BLE001
        raise BuildError(f"The rebuilt {what} {new} does not load either ({one_line(exc)}). The compiler or "
                         f"the installed casadi is broken: reinstall them (pip install --force-reinstall casadi) "
                         f"and delete {new.parent} to start afresh.", value=str(new)) from exc
    where = f"moved to {moved.name} and rebuilt" if moved else f"rebuilt in {new.parent}"
    notice(f"cable-robot: cached {what} {path.name} was corrupt ({reason}); {where}")
    return out
