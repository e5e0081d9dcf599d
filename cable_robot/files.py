"""What a path given by a user is, in words: so that an error says what it found instead
of a file (a directory, a device, a FIFO), not just "does not exist".

Reading a character device (``/dev/zero``) or a FIFO would block or never end, so every
command that reads a user's file checks it here first.
"""

from __future__ import annotations

import os
import stat

#: :func:`path_kind` of a path that does not exist.
MISSING = "missing"

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


def path_kind(path: str | os.PathLike) -> str | None:
    """What ``path`` is, if not a regular file.

    Args:
        path: Any path (a symbolic link is followed).

    Returns:
        None for a regular file (or a link to one); otherwise :data:`MISSING`, ``"a broken
        symbolic link"``, ``"a directory"``, ``"a character device"``, ``"a block device"``,
        ``"a FIFO (named pipe)"``, ``"a socket"``, or ``"not accessible (<reason>)"``.
    """
    try:
        mode = os.stat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return "a broken symbolic link" if os.path.islink(path) else MISSING
    except OSError as exc:  # permission denied on a parent, a loop of links, a name too long
        return f"not accessible ({exc.strerror or exc})"
    if stat.S_ISREG(mode):
        return None
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def is_regular_file(path: str | os.PathLike) -> bool:
    """True if ``path`` is a regular file (or a link to one): safe to read to the end."""
    return path_kind(path) is None


def describe(path: str | os.PathLike) -> str:
    """``"does not exist"``, ``"is a directory"``, ``"is a FIFO (named pipe)"``, ... for a
    path that is no regular file (``"is a regular file"`` for one)."""
    kind = path_kind(path)
    if kind is None:
        return "is a regular file"
    return "does not exist" if kind == MISSING else f"is {kind}, not a regular file"


__all__ = ["MISSING", "describe", "is_regular_file", "path_kind"]
