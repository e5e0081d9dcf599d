"""Exit statuses of ``cable-robot`` (docs/commands.md, "Exit status"), in one place.

=====  ====================================================================================
 0     success
 1     computed, but did not converge / infeasible (the answer says why)
 2     misuse or bad input: one line on stderr naming what to fix, never a traceback
 3     the results were computed and printed, but could not be written (``--out``)
 130   interrupted (Ctrl-C / SIGINT or SIGTERM); a ``dlcc`` search prints what it found
=====  ====================================================================================
"""

from __future__ import annotations

from ..errors import CableRobotError

#: Success.
OK = 0
#: Did not converge, or the request is infeasible.
FAILED = 1
#: Misuse or bad input.
USAGE = 2
#: Results printed but not written.
NOT_SAVED = 3
#: Interrupted by SIGINT or SIGTERM (128 + SIGINT, the shell's convention).
INTERRUPTED = 130


class ResultsNotSaved(CableRobotError):
    """The results were printed, but writing them failed; :func:`cable_robot.app.cli.main`
    prints the message as one line and exits with :data:`NOT_SAVED`.

    Args:
        message: What could not be written, where, and why.
    """


def run_script(name: str, main, argv=None) -> int:
    """``main(argv)`` of a script (the benchmarks) with the package's errors as one line.

    A :class:`~cable_robot.errors.CableRobotError` (a bad argument is a ``ParameterError``)
    is printed as ``name: error: ...`` and gives :data:`USAGE`, an interrupt one line and
    :data:`INTERRUPTED`; anything else is a defect and keeps its traceback.

    Args:
        name: The script's name, the prefix of the line.
        main: Its ``main(argv) -> int``.
        argv: Its arguments (None: ``sys.argv[1:]``).

    Returns:
        The exit status.
    """
    import sys

    try:
        return main(argv)
    except CableRobotError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return USAGE
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return INTERRUPTED
