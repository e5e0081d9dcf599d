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
    view    Open a rerun recording; without a screen, list it and say how to open it.

``solve``, ``dlcc`` and ``paper`` write a rerun recording (.rrd) by default
(``--no-rerun`` turns it off; see :mod:`cable_robot.app.recording`).

Progress goes to stderr (silenced by ``--quiet``); ``--json`` prints one strict JSON
object on stdout (no NaN or Infinity). Results are printed before they are saved to
``--out``: an ``--out`` that is a file or not writable is refused before the work starts,
and a write that fails afterwards gets one line on stderr and exit status 2, with the
results already on stdout. Errors from bad input exit with status 2 and a message saying
what to fix.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Sequence

from ..errors import CableRobotError
from .commands import _cmd_dlcc, _cmd_info, _cmd_paper, _cmd_solve, _cmd_view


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

    p.add_argument("--max-evaluations", type=int, default=DEFAULT_MAX_EVALUATIONS, metavar="N",
                   help="work cap per TPBVP try, in node evaluations of the Hamiltonian right-hand side "
                        "and Jacobian (default: %(default)s); the same on every machine, so the result is too")
    p.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                   help="safety-net CPU-time limit per TPBVP try [s] (default: none). A try that reaches "
                        "it stops the search, which then reports a lower bound; it depends on the machine")


def _add_bvp(p) -> None:
    p.add_argument("--bvp", choices=("native", "scipy"), default="native",
                   help="collocation solver of the TPBVP: the native block-structured one (default, "
                        "docs/solver.md) or scipy's solve_bvp (the reference)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cable-robot``."""
    parser = argparse.ArgumentParser(prog="cable-robot", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="print the robot's cables, masses and static tensions/torques")
    _add_common(p)
    p.add_argument("--payload", type=float, default=None, help="payload [kg]; default: the task's")
    p = sub.add_parser("solve", help="optimal trajectory for one payload (indirect method, TPBVP)")
    _add_common(p)
    p.add_argument("--model", choices=("rigid", "flexible"), required=True)
    p.add_argument("--stiffness", type=float, default=None, help="K [N m/rad] (flexible); default: robot file")
    p.add_argument("--payload", type=float, required=True, help="payload [kg]")
    p.add_argument("--boundary", choices=("rest", "hold"), default="rest")
    p.add_argument("--out", type=Path, default=None, help="directory to save result.npz / result.json")
    p.add_argument("--backend", choices=("c", "vm"), default="c",
                   help="generated C (default) or the CasADi virtual machine")
    p.add_argument("--costate", choices=("minimized", "paper"), default="minimized",
                   help="differentiate H* (default) or H at fixed tau (the paper)")
    _add_bvp(p)
    _add_rerun(p, "solve.rrd")
    p = sub.add_parser("dlcc", help="dynamic load carrying capacity (payload search over TPBVPs)")
    _add_common(p)
    p.add_argument("--model", choices=("rigid", "flexible"), required=True)
    p.add_argument("--stiffness", type=float, default=None, help="K [N m/rad] (flexible)")
    p.add_argument("--method", choices=("increment", "bisect", "direct"), default="bisect")
    p.add_argument("--boundary", choices=("rest", "hold"), default="rest")
    p.add_argument("--m0", type=float, default=None, help="starting payload [kg]; default: the task's")
    p.add_argument("--step", type=float, default=1.0, help="payload increment [kg]")
    p.add_argument("--tol", type=float, default=0.01, help="bisection tolerance [kg]")
    p.add_argument("--max-nodes", type=int, default=None, help="node cap per TPBVP try (default: the "
                   "solver's, 20000)")
    _add_bvp(p)
    _add_caps(p)
    p.add_argument("--require-tension", action="store_true", help="also require T >= 0 along the path")
    p.add_argument("--intervals", type=int, default=40, help="collocation intervals (direct method)")
    p.add_argument("--refine", action="store_true",
                   help="direct method: double the intervals, warm-started, until the DLCC changes by < 0.1%%")
    p.add_argument("--out", type=Path, default=None, help="directory for dlcc.json and the best path")
    _add_rerun(p, "dlcc.rrd")
    p = sub.add_parser("paper", help="the paper's study: 13 kg paths, DLCC table (indirect vs direct), "
                                     "verification, figures")
    _add_common(p)
    p.add_argument("--out", type=Path, default=Path("paper-study"),
                   help="output directory for summary.json, table.txt, paths/ and figures/ (default: %(default)s)")
    p.add_argument("--tol", type=float, default=0.1, help="bisection tolerance of the indirect DLCC [kg]")
    p.add_argument("--intervals", type=int, default=40, help="collocation intervals of the direct method")
    p.add_argument("--refine-direct", action="store_true",
                   help="double the direct grid, warm-started, until the DLCC changes by < 0.1%% (slow)")
    p.add_argument("--max-nodes", type=int, default=None, help="node cap per TPBVP try (default: the "
                   "solver's, 20000)")
    _add_bvp(p)
    _add_caps(p)
    p.add_argument("--boundary", choices=("rest", "hold", "both"), default="both",
                   help="capacity definition(s) to compute (default: both)")
    p.add_argument("--stiffness", type=float, nargs="*", default=[20.0, 5.0],
                   help="K of the flexible models [N m/rad] (default: 20 5, the paper's); none: rigid only")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="worker processes for the capacity searches (default: %(default)s)")
    p.add_argument("--no-figures", action="store_true", help="do not write the PNG figures")
    p.add_argument("--no-verify", action="store_true", help="skip the verification at 8.65 kg (and Fig. 9)")
    p.add_argument("--tension", action="store_true",
                   help="also compute the direct DLCC with T >= 0 imposed (rest; about 1.5 min per flexible model)")
    _add_rerun(p, "paper.rrd")
    p = sub.add_parser("view", help="open a rerun recording (.rrd) in the viewer, or say how to")
    p.add_argument("file", type=Path, help="the .rrd file")
    p.add_argument("--print", dest="print_only", action="store_true",
                   help="only list the recording's entities; do not start the viewer")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``cable-robot``; returns the exit status.

    Args:
        argv: Arguments without the program name; ``sys.argv[1:]`` when None.
    """
    args = build_parser().parse_args(argv)
    handlers = {"info": _cmd_info, "solve": _cmd_solve, "dlcc": _cmd_dlcc, "paper": _cmd_paper,
                "view": _cmd_view}
    try:
        return handlers[args.command](args)
    except CableRobotError as exc:
        print(f"cable-robot {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
