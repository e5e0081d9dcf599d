"""Atomic file output: write to a temporary file beside the target, then ``os.replace``.

A reader sees either the old file or the complete new one, never a half-written file,
and a failed write leaves nothing behind. Files get the usual permissions (0666 less the
umask), not the 0600 of :func:`tempfile.mkstemp`.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import SerialisationError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path; on a clean exit it replaces ``path``, on an error it is removed.

    Nest two of them to commit a pair in order: the inner one is committed first.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_set(paths) -> Iterator[list[Path]]:
    """Yield temporary paths for a set of files that are committed together.

    On a clean exit each temporary replaces its target, in the given order (put the file
    that names the others, a manifest, last). If a replacement fails, the targets replaced
    before it get their old contents back, so a reader never finds a new file beside a
    stale one; on an error in the body nothing is replaced. Temporaries are removed either
    way.

    Args:
        paths: The target files.
    """
    targets = [Path(p) for p in paths]
    temps: list[Path] = []
    try:
        for path in targets:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            os.close(fd)
            temps.append(Path(tmp))
        yield list(temps)
        mode = 0o666 & ~_umask()
        for tmp in temps:
            os.chmod(tmp, mode)
        _commit(targets, temps)
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)


def _commit(targets: list[Path], temps: list[Path]) -> None:
    """Replace each target by its temporary; undo the ones done if one fails."""
    done: list[tuple[Path, Path | None]] = []  # (target, backup of its old contents or None)
    backup = None
    try:
        for path, tmp in zip(targets, temps):
            backup = None
            if path.is_file():  # keep the old contents under a second name (a hard link: no copy)
                backup = path.with_name(f".{path.name}.{os.getpid()}.old")
                backup.unlink(missing_ok=True)
                os.link(path, backup)
            os.replace(tmp, path)
            done.append((path, backup))
            backup = None
    except BaseException:
        if backup is not None:
            backup.unlink(missing_ok=True)
        for path, old in reversed(done):
            if old is not None:
                os.replace(old, path)
            else:
                path.unlink(missing_ok=True)
        raise
    for _, old in done:
        if old is not None:
            old.unlink(missing_ok=True)


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    return write_bytes_atomic(path, text.encode())


def json_default(obj):
    """``json.dumps`` fallback for NumPy scalars and arrays."""
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise SerialisationError(f"{type(obj).__name__} is not JSON serialisable", value=obj)


def strict(obj):
    """``obj`` made strict-JSON-safe: NaN and +-inf become None (JSON has no such numbers),
    NumPy scalars and arrays become Python numbers and lists, tuples become lists."""
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(data, *, indent: int | None = None) -> str:
    """One strict JSON text of ``data`` (see :func:`strict`; never NaN or Infinity)."""
    return json.dumps(strict(data), indent=indent, default=json_default, allow_nan=False)


def write_json_atomic(path: str | Path, data, *, indent: int | None = 2) -> Path:
    """Serialise ``data`` as strict JSON first (so nothing is written if it fails), then write
    atomically."""
    return write_text_atomic(path, dumps(data, indent=indent))
