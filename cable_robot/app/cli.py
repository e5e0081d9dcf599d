"""The ``cable-robot`` command line.

Subcommands:
    info    Load a robot and print its cables, masses, and the static tensions and
            holding torques at the task endpoints (docs/model.md sections 5, 7).
    solve   Optimal trajectory for one payload by the indirect method (TPBVP,
            docs/model.md sections 4-5, paper Eqs. 10-18).
    dlcc    Dynamic load carrying capacity by repeated TPBVP solves (docs/model.md section 6,
            paper Fig. 2b): the paper's increments, or increments then bisection,
            or the direct max-payload NLP.
    paper   The paper's study on the bundled robot: the 13 kg paths, the DLCC of the
            rigid, K = 20 and K = 5 models (rest and hold, indirect vs direct), the
            verification at 8.65 kg, a table beside the paper's numbers, summary.json
            and PNG figures like the paper's Figs. 3-9.
    sweep   The DLCC over robots x drive stiffness x move duration x boundary, as tasks
            on a Dask cluster (local, or ``--scheduler``), resumable, with a progress bar,
            a parquet table, figures and a recording (:mod:`cable_robot.app.sweep.run`).
    frontier The payload-duration frontier: the DLCC against tf per model on the sweep engine
            (:mod:`cable_robot.app.frontier`).
    workspace Capacity maps: the DLCC from the start pose to every goal of a grid, and the
            static capacity, on the sweep engine (:mod:`cable_robot.app.workspace`).
    mintime The shortest duration of the task's move at a payload: a bisection on tf over
            TPBVPs (indirect) and the NLP with tf free (direct), :mod:`cable_robot.app.mintime`.
    design  The anchor geometry that carries the most: a gradient NLP and CMA-ES over a
            design space, certified by both methods (:mod:`cable_robot.app.design`).
    view    Open a rerun recording; without a screen, list it and say how to open it.

``solve``, ``dlcc``, ``mintime`` and ``paper`` write a rerun recording (.rrd) by default
(``--no-rerun`` turns it off; see :mod:`cable_robot.app.recording`).

Progress goes to stderr (silenced by ``--quiet``); ``--json`` prints one strict JSON
object on stdout (no NaN or Infinity). Results are printed before they are saved to
``--out``: an ``--out`` that is a file or not writable is refused before the work starts,
and a write that fails afterwards gets one line on stderr and exit status 3, with the
results already on stdout. Errors from bad input (every numeric option is range-checked
when it is parsed, before the robot is built) exit with status 2 and one line saying what
to fix; Ctrl-C or SIGTERM ends with one line and status 130 (a ``dlcc`` search first
prints and saves the tries it finished). The statuses are in :mod:`cable_robot.app.exitcodes`.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Sequence

from ..errors import CableRobotError
from . import allocator, argtypes, exitcodes
from .argtypes import DEFAULT_INTERVALS, int_at_least, intervals, nonneg_float, positive_float
from .commands import cmd_dlcc, cmd_paper, cmd_solve
from .mintime import cmd_mintime
from .view import cmd_view
from .info import cmd_info
from .frontier import add_parser as add_frontier_parser, cmd_frontier
from .workspace.command import add_parser as add_workspace_parser, cmd_workspace
from .design.command import add_parser as add_design_parser, cmd_design
from .sweep.command import add_engine_options, add_parser as add_sweep_parser, cmd_sweep

_KG, _STIFF = "[kg]", "[N m/rad]"


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block) and exit status 2."""

    def error(self, message: str):
        if message.endswith("expected one argument"):  # e.g. --x -0.3:0.3, read as an option
            message += "; a value that starts with '-' goes after '=', e.g. --x=-0.3:0.3"
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(exitcodes.USAGE)

    def parse_args(self, args=None, namespace=None):
        """As argparse's, but an unknown option after a subcommand points at that subcommand's help."""
        ns, extras = self.parse_known_args(args, namespace)
        if extras:
            command = getattr(ns, "command", None)
            prog = f"{self.prog} {command}" if command else self.prog
            print(f"{prog}: error: unrecognized arguments: {' '.join(extras)} (see {prog} --help)", file=sys.stderr)
            raise SystemExit(exitcodes.USAGE)
        return ns


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", type=Path, default=None,
                   help="robot .toml (or .urdf with a .toml beside it); default: the bundled robot")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress messages on stderr")


def _add_rerun(p: argparse.ArgumentParser, default_name: str) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--rerun", type=Path, default=None, metavar="FILE.rrd",
                   help=f"rerun recording to write (default: {default_name} in --out, else in the current directory)")
    g.add_argument("--no-rerun", action="store_true", help="do not write a rerun recording")


def _add_caps(p: argparse.ArgumentParser) -> None:
    from ..solvers.tpbvp import DEFAULT_MAX_EVALUATIONS

    p.add_argument("--max-evaluations", type=int_at_least(1, "node evaluations"), default=DEFAULT_MAX_EVALUATIONS,
                   metavar="N",
                   help="work cap per TPBVP try, in node evaluations of the Hamiltonian right-hand side "
                        "and Jacobian (default: %(default)s); the same on every machine, so the result is too")
    p.add_argument("--time-limit", type=positive_float("[s]"), default=None, metavar="SECONDS",
                   help="safety-net CPU-time limit per TPBVP try [s] (default: none). A try that reaches "
                        "it stops the search, which then reports a lower bound; it depends on the machine")


def _add_tension(p) -> None:
    p.add_argument("--tension", choices=("on", "off"), default="on",
                   help="on (default): a path counts only if every cable tension stays within its bounds "
                        "([drives] min_tension, default 0 N, and max_tension), on the mesh and on the replayed "
                        "path; off: the torque-only definition of the paper's table (tensions reported only)")


def _add_duration(p) -> None:
    p.add_argument("--tf", type=positive_float("[s]"), default=None, metavar="SECONDS",
                   help="move duration [s]; default: the robot file's [task] tf")


def _add_bvp(p) -> None:
    p.add_argument("--bvp", choices=("native", "scipy"), default="native",
                   help="collocation solver of the TPBVP: the native block-structured one (default, "
                        "docs/solver.md) or scipy's solve_bvp (the reference)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cable-robot``."""
    parser = _Parser(prog="cable-robot", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print the robot's cables, masses and static tensions/torques")
    _add_common(p)
    p.add_argument("--payload", type=nonneg_float(_KG), default=None, help="payload [kg]; default: the task's")
    p = sub.add_parser("solve", help="optimal trajectory for one payload (indirect method, TPBVP)")
    _add_common(p)
    p.add_argument("--model", choices=("rigid", "flexible"), required=True)
    p.add_argument("--stiffness", type=positive_float(_STIFF), default=None,
                   help="K [N m/rad] (flexible); default: robot file")
    p.add_argument("--payload", type=nonneg_float(_KG), required=True, help="payload [kg]")
    p.add_argument("--boundary", choices=("rest", "hold"), default="rest")
    _add_duration(p)
    p.add_argument("--out", type=Path, default=None, help="directory to save result.npz / result.json")
    p.add_argument("--backend", choices=("c", "vm"), default="c",
                   help="generated C (default) or the CasADi virtual machine")
    p.add_argument("--costate", choices=("minimized", "paper"), default="minimized",
                   help="differentiate H* (default) or H at fixed tau (the paper)")
    p.add_argument("--max-nodes", type=int_at_least(2, "mesh nodes"), default=None,
                   help="node cap of the collocation mesh (default: the solver's, 20000)")
    _add_bvp(p)
    _add_tension(p)
    _add_rerun(p, "solve.rrd")
    p = sub.add_parser("dlcc", help="dynamic load carrying capacity (payload search over TPBVPs)")
    _add_common(p)
    p.add_argument("--model", choices=("rigid", "flexible"), required=True)
    p.add_argument("--stiffness", type=positive_float(_STIFF), default=None, help="K [N m/rad] (flexible)")
    p.add_argument("--method", choices=("increment", "bisect", "direct"), default="bisect")
    p.add_argument("--boundary", choices=("rest", "hold"), default="rest")
    _add_duration(p)
    p.add_argument("--m0", type=positive_float(_KG), default=None, help="starting payload [kg]; default: the task's")
    p.add_argument("--step", type=positive_float(_KG), default=None, help="payload increment [kg] (default 1)")
    p.add_argument("--tol", type=positive_float(_KG), default=None, help="bisection tolerance [kg] (default 0.01)")
    p.add_argument("--max-nodes", type=int_at_least(2, "mesh nodes"), default=None,
                   help="node cap per TPBVP try (default: the "
                   "solver's, 20000)")
    _add_bvp(p)
    _add_caps(p)
    _add_tension(p)
    p.add_argument("--intervals", type=intervals, default=DEFAULT_INTERVALS,
                   help="collocation intervals (direct method, >= 4; below 20 under-resolved)")
    p.add_argument("--refine", action="store_true",
                   help="direct method: double the intervals, warm-started, until the DLCC changes by < 0.1%%")
    p.add_argument("--from-direct", action="store_true",
                   help="bisect (the default way it starts): solve the direct NLP first, then jump next to its "
                        "DLCC, the TPBVP seeded by the direct path there (states and multiplier costates)")
    p.add_argument("--climb", action="store_true",
                   help="bisect: climb from --m0 in --step increments without the direct NLP (slower; a short "
                        "move of a flexible drive may find no payload this way)")
    p.add_argument("--out", type=Path, default=None, help="directory for dlcc.json and the best path")
    _add_rerun(p, "dlcc.rrd")
    p = sub.add_parser("mintime", help="shortest duration of the task's move at a payload (indirect bisection "
                                       "on tf and direct NLP with tf free)")
    _add_common(p)
    p.add_argument("--model", choices=("rigid", "flexible"), required=True)
    p.add_argument("--stiffness", type=positive_float(_STIFF), default=None, help="K [N m/rad] (flexible)")
    p.add_argument("--payload", type=nonneg_float(_KG), required=True, help="payload [kg]")
    p.add_argument("--method", choices=("both", "bisect", "direct"), default="both",
                   help="both (default): the indirect bisection, then the direct NLP started at its result; "
                        "or one of them")
    p.add_argument("--boundary", choices=("rest", "hold"), default="rest")
    p.add_argument("--tf", type=positive_float("[s]"), default=None, metavar="SECONDS",
                   help="first duration tried [s]; default: the robot file's [task] tf")
    p.add_argument("--tol", type=positive_float("[s]"), default=0.005,
                   help="width of the bisection's final bracket [s] (default %(default)s)")
    p.add_argument("--intervals", type=intervals, default=DEFAULT_INTERVALS,
                   help="collocation intervals (direct method, >= 4; below 20 under-resolved)")
    _add_caps(p)
    _add_tension(p)
    p.add_argument("--out", type=Path, default=None,
                   help="directory for mintime.json, the path and figures/mintime_torques.png")
    p.add_argument("--no-figures", action="store_true", help="do not write the figure into --out")
    _add_rerun(p, "mintime.rrd")
    p = sub.add_parser("paper", help="the paper's study: 13 kg paths, DLCC table (indirect vs direct), "
                                     "verification, figures")
    _add_common(p)
    p.add_argument("--out", type=Path, default=Path("paper-study"),
                   help="output directory for summary.json, table.txt, paths/ and figures/ (default: %(default)s)")
    p.add_argument("--tol", type=positive_float(_KG), default=0.1, help="bisection tolerance of the indirect DLCC [kg]")
    p.add_argument("--intervals", type=intervals, default=DEFAULT_INTERVALS,
                   help="collocation intervals of the direct method (>= 4; below 20 under-resolved)")
    p.add_argument("--refine-direct", action="store_true",
                   help="double the direct grid, warm-started, until the DLCC changes by < 0.1%% (slow)")
    p.add_argument("--max-nodes", type=int_at_least(2, "mesh nodes"), default=None,
                   help="node cap per TPBVP try (default: the "
                   "solver's, 20000)")
    _add_bvp(p)
    _add_caps(p)
    p.add_argument("--boundary", choices=("rest", "hold", "both"), default="both",
                   help="capacity definition(s) to compute (default: both)")
    p.add_argument("--stiffness", type=positive_float(_STIFF), nargs="*", default=[20.0, 5.0],
                   help="K of the flexible models [N m/rad] (default: 20 5, the paper's); none: rigid only")
    p.add_argument("--jobs", type=int_at_least(1, "processes"), default=min(2, os.cpu_count() or 1),
                   help="worker processes of the local Dask cluster for the capacity searches "
                        "(default: %(default)s; 1: in this process)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the capacity searches on this running Dask cluster instead")
    p.add_argument("--no-figures", action="store_true", help="do not write the PNG figures")
    p.add_argument("--no-verify", action="store_true", help="skip the verification at 8.65 kg (and Fig. 9)")
    _add_tension(p)
    p.add_argument("--direct-tension", action="store_true",
                   help="also compute the direct DLCC with T >= 0 imposed (rest; minutes per flexible model)")
    _add_rerun(p, "paper.rrd")
    add_sweep_parser(sub, _add_caps, _add_bvp, _add_rerun, argtypes, _add_tension)
    add_frontier_parser(sub, lambda p: add_engine_options(p, _add_caps, _add_bvp, _add_rerun, argtypes, _add_tension))
    add_workspace_parser(sub, lambda p: add_engine_options(p, _add_caps, _add_bvp, _add_rerun, argtypes, _add_tension,
                                                           recording_file="workspace.rrd"), argtypes)
    add_design_parser(sub, _add_rerun, _add_tension, argtypes)
    p = sub.add_parser("view", help="open a rerun recording (.rrd) in the viewer, or say how to")
    p.add_argument("file", type=Path, help="the .rrd file")
    p.add_argument("--print", dest="print_only", action="store_true",
                   help="only list the recording's entities; do not start the viewer")
    p.add_argument("--web", action="store_true",
                   help="serve rerun's web viewer and the recording on this machine (for a browser here or over "
                        "SSH); prints the address, serves until Ctrl-C")
    p.add_argument("--port", type=argtypes.port, default=None,
                   help="HTTP port of --web (default: a free one)")
    return parser


class _Signals:
    """While a command runs: SIGINT and SIGTERM raise :class:`KeyboardInterrupt` and are
    remembered, so that an interrupt some library swallows (IPOPT turns Ctrl-C into a
    failed solve) still ends the command with status 130."""

    NUMS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: int | None = None
        self._old: dict = {}

    def _handler(self, signum, frame):
        self.received = signum
        raise KeyboardInterrupt(signal.Signals(signum).name)

    def __enter__(self) -> "_Signals":
        if threading.current_thread() is threading.main_thread():  # signal.signal works there only
            self._old = {n: signal.signal(n, self._handler) for n in self.NUMS}
        return self

    def __exit__(self, *exc) -> None:
        for n, old in self._old.items():
            signal.signal(n, old if old is not None else signal.SIG_DFL)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``cable-robot``; returns the exit status (:mod:`cable_robot.app.exitcodes`).

    Bad input ends in one line on stderr and status 2; results that were printed but could
    not be written, status 3; SIGINT or SIGTERM (turned into :class:`KeyboardInterrupt`
    while the command runs; the previous handlers are restored on return), one line and
    status 130.

    Args:
        argv: Arguments without the program name; ``sys.argv[1:]`` when None.
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error, already reported in one line
        return exc.code if isinstance(exc.code, int) else exitcodes.USAGE
    try:
        allocator.tune()  # freed memory is reused, not mapped again (cable_robot.app.allocator)
    except CableRobotError as exc:  # a bad CABLE_ROBOT_ALLOCATOR: one line, before any work
        print(f"cable-robot {args.command}: error: {exc}", file=sys.stderr)
        return exitcodes.USAGE
    handlers = {"info": cmd_info, "solve": cmd_solve, "dlcc": cmd_dlcc, "paper": cmd_paper,
                "sweep": cmd_sweep, "view": cmd_view, "mintime": cmd_mintime, "frontier": cmd_frontier,
                "workspace": cmd_workspace, "design": cmd_design}
    rc = _run(handlers[args.command], args)
    if rc == exitcodes.INTERRUPTED:
        _forget_unhandled_interrupt()
    return rc


def _forget_unhandled_interrupt() -> None:
    """Clear CPython's mark of an uncaught KeyboardInterrupt.

    CPython (seen on 3.11) marks a KeyboardInterrupt that leaves code run by ``exec`` or
    ``eval`` of a string, as dataclasses and named tuples build their methods during
    imports, even when a caller catches it later; ``python -m cable_robot.app.cli`` then
    ends killed by SIGINT instead of with status 130 (a Ctrl-C during the import of Dask
    did that). Each such run of a string clears the mark first, so one more does.
    """
    exec("pass", {})  # noqa: S102 - a constant string, run for its side effect above


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush of a closed pipe
    raises nothing (the recipe of Python's signal documentation for SIGPIPE)."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no real stdout (captured): nothing to flush
        pass


def _run(handler, args) -> int:
    """``handler(args)`` with the errors and interrupts of :func:`main` turned into statuses."""
    interrupted = f"cable-robot {args.command}: interrupted"
    with _Signals() as signals:
        args.stop_requested = lambda: signals.received is not None  # what a swallowed interrupt leaves
        try:
            rc = handler(args)
        except exitcodes.ResultsNotSaved as exc:  # before its base class, CableRobotError
            print(f"cable-robot {args.command}: error: {exc}", file=sys.stderr)
            return exitcodes.NOT_SAVED
        except CableRobotError as exc:
            if signals.received is not None:  # e.g. a cluster that could not start because of it
                print(interrupted, file=sys.stderr)
                return exitcodes.INTERRUPTED
            print(f"cable-robot {args.command}: error: {exc}", file=sys.stderr)
            return exitcodes.USAGE
        except KeyboardInterrupt:
            print(interrupted, file=sys.stderr)
            return exitcodes.INTERRUPTED
        except BrokenPipeError:  # the reader of stdout went away (`cable-robot info | head`): stop quietly
            _silence_stdout()
            return exitcodes.OK
        except Exception:
            if signals.received is None:
                raise
            print(interrupted, file=sys.stderr)  # an interrupt a library turned into its own error
            return exitcodes.INTERRUPTED
        if signals.received is not None and rc != exitcodes.INTERRUPTED:  # an interrupt a library swallowed
            print(interrupted, file=sys.stderr)
            return exitcodes.INTERRUPTED
        return rc


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
