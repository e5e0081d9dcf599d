"""The helpers every ``cable-robot`` command shares (:mod:`.commands`, :mod:`.info`, :mod:`.sweep.command`).

Progress on stderr, the checks before the work (the ``--out`` directory), saving after
the results are printed (a failed write is exit status 3, after the verdict), rerun
recordings, warnings, and the compiles a command needs before its work starts.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from ..errors import ParameterError
from . import exitcodes

__all__ = ["check_out", "deferred", "node_cap", "precompile_for", "progress", "record", "rerun_path", "save", "warn"]


def progress(quiet: bool):
    if quiet:
        return lambda msg: None
    return lambda msg: print(msg, file=sys.stderr, flush=True)


def rerun_path(args, default_name: str) -> Path | None:
    if args.no_rerun:
        return None
    if args.rerun is not None:
        return args.rerun
    out = getattr(args, "out", None)
    return (out if out is not None else Path(".")) / default_name


def record(say, what: str, fn, path: Path | None):
    """Write a recording with ``fn(path)`` (None: none) after the results are printed.

    Raises:
        ResultsNotSaved: The recording failed (exit status 3; the results are printed).
    """
    if path is None:
        return None
    try:
        written = fn(path)
    except Exception as exc:  # noqa: BLE001 - the recorder raises several types; the results are printed
        raise exitcodes.ResultsNotSaved(f"could not write the rerun recording {path} ({exc}); the results are "
                                        "printed above (--rerun FILE names another file, --no-rerun skips it)") from exc
    if written is None:  # nothing to record
        return None
    say(f"cable-robot: wrote the rerun recording {written} ({what}); open it with: cable-robot view {written}")
    return written


def deferred(write) -> exitcodes.ResultsNotSaved | None:
    """Run ``write()``; return its failure instead of raising it, so that the command can give
    its verdict first (the caller raises it at the end: exit status 3)."""
    try:
        write()
    except exitcodes.ResultsNotSaved as exc:
        return exc
    return None


def combined(*failures: exitcodes.ResultsNotSaved | None) -> exitcodes.ResultsNotSaved | None:
    """The failed writes of one command as one :class:`~.exitcodes.ResultsNotSaved` (one line:
    every write that failed, in order), or None if none failed."""
    failed = [f for f in failures if f is not None]
    if not failed:
        return None
    if len(failed) == 1:
        return failed[0]
    first, *rest = (str(f).replace("; the results are printed above", "") for f in failed)
    return exitcodes.ResultsNotSaved("; and ".join([first, *rest]) + "; the results are printed above")


def check_out(out: Path | None) -> None:
    """Check, before the work starts, that ``--out`` can be a results directory.

    Raises:
        ParameterError: It is an existing file, or lies under an unwritable directory
            (:func:`main` turns it into one line and exit status 2).
    """
    if out is None:
        return
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out} is an existing file, not a directory; name a directory (it is "
                             "created if missing)", value=str(out), name="--out")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ParameterError(f"--out {out}: {probe} is an existing file, so no directory can be made under it; "
                             "name a directory elsewhere", value=str(out), name="--out")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ParameterError(f"--out {out}: {probe} is not writable; choose a directory you can write to",
                             value=str(out), name="--out")
    try:  # access() says yes to root everywhere (/proc, /sys): make and remove a directory there
        os.rmdir(tempfile.mkdtemp(prefix=".cable-robot-probe-", dir=probe))
    except OSError as exc:
        raise ParameterError(f"--out {out}: nothing can be created in {probe} ({exc.strerror or exc}); choose a "
                             "directory you can write to", value=str(out), name="--out") from exc


def save(what: str, fn) -> None:
    """Run ``fn()`` to write results that were printed before.

    Raises:
        ResultsNotSaved: The write failed; :func:`cable_robot.app.cli.main` prints the path
            and the reason in one line and exits with status 3.
    """
    try:
        fn()
    except OSError as exc:
        raise exitcodes.ResultsNotSaved(f"could not write {what} ({exc}); the results are printed "
                                        "above") from exc


def warn(cmd: str, warnings: list[str]) -> list[str]:
    """Print each warning as one line on stderr (also with ``--quiet``); returns them."""
    for w in warnings:
        print(f"cable-robot {cmd}: warning: {w}", file=sys.stderr, flush=True)
    return warnings


def node_cap(args) -> dict:
    """``{"max_nodes": N}`` if --max-nodes was given, else nothing (the solver's default)."""
    return {} if args.max_nodes is None else {"max_nodes": args.max_nodes}


def precompile_for(robot, kinds, boundaries, say, direct: bool = False, spring: bool = False) -> None:
    """Compile the libraries the command needs, one per core, before the work starts: the
    Hamiltonians (`hold` searches start from a `rest` path, so `rest` is always among them),
    the replay steps and, with ``direct``, the direct method's node functions (with ``spring``
    also the one of a stiff drive, in spring coordinates)."""
    from ..solvers.precompile import precompile

    variants = [(k, b) for k in dict.fromkeys(kinds) for b in dict.fromkeys(("rest", *boundaries))]
    precompile(robot, variants, progress=say, direct=direct, spring=spring)


def begin(args):
    """What a solving command starts with: its progress sink, the ``--out`` check, the robot
    (at ``--tf`` where the command has one and it is given).

    Raises:
        ParameterError: ``--stiffness`` with ``--model rigid`` (the rigid model has no spring).
    """
    from ..codegen.loader import load_robot
    from ..errors import ParameterError

    if getattr(args, "model", None) == "rigid" and getattr(args, "stiffness", None) is not None:
        raise ParameterError(f"--stiffness '{args.stiffness:g}' sets K of the flexible model's drives; the rigid "
                             "model has none: drop it, or use --model flexible", value=args.stiffness,
                             name="--stiffness")
    say = progress(args.quiet)
    check_out(args.out)
    robot = load_robot(args.robot, progress=say)
    return say, robot if getattr(args, "tf", None) is None else robot.with_duration(args.tf)
