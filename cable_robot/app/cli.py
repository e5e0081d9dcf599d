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

import numpy as np

from ..atomic import dumps
from ..errors import CableRobotError, ParameterError


def _progress(quiet: bool):
    if quiet:
        return lambda msg: None
    return lambda msg: print(msg, file=sys.stderr, flush=True)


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


def _rerun_path(args, default_name: str) -> Path | None:
    if args.no_rerun:
        return None
    if args.rerun is not None:
        return args.rerun
    out = getattr(args, "out", None)
    return (out if out is not None else Path(".")) / default_name


def _add_caps(p: argparse.ArgumentParser) -> None:
    from ..solvers.tpbvp import DEFAULT_MAX_EVALUATIONS

    p.add_argument("--max-evaluations", type=int, default=DEFAULT_MAX_EVALUATIONS, metavar="N",
                   help="work cap per TPBVP try, in node evaluations of the Hamiltonian right-hand side "
                        "and Jacobian (default: %(default)s); the same on every machine, so the result is too")
    p.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                   help="safety-net CPU-time limit per TPBVP try [s] (default: none). A try that reaches "
                        "it stops the search, which then reports a lower bound; it depends on the machine")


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
    p.add_argument("--bvp", choices=("native", "scipy"), default="native",
                   help="collocation solver of the TPBVP: the native block-structured one (default) or "
                        "scipy's solve_bvp (the reference)")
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
    p.add_argument("--bvp", choices=("native", "scipy"), default="native",
                   help="collocation solver of the TPBVP: the native block-structured one (default) or "
                        "scipy's solve_bvp (the reference)")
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


def _record(say, what: str, fn, path: Path | None):
    """Write a recording with ``fn(path)``; a failure is reported, never fatal to the result."""
    if path is None:
        return None
    try:
        written = fn(path)
    except Exception as exc:  # noqa: BLE001 - the solve's own result is already safe on disk
        print(f"cable-robot: could not write the rerun recording {path}: {exc}", file=sys.stderr)
        return None
    say(f"cable-robot: wrote the rerun recording {written} ({what}); open it with: cable-robot view {written}")
    return written


def _check_out(out: Path | None) -> None:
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
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ParameterError(f"--out {out}: {probe} is not writable; choose a directory you can write to",
                             value=str(out), name="--out")


def _save(cmd: str, what: str, fn) -> bool:
    """Run ``fn()`` to write results; a failure gets one line on stderr and False (the results
    were printed before)."""
    try:
        fn()
    except OSError as exc:
        print(f"cable-robot {cmd}: error: could not write {what} ({exc}); the results are printed above",
              file=sys.stderr)
        return False
    return True


def _has_display() -> bool:
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _cmd_view(args) -> int:
    import shutil
    import subprocess

    from .recording import read_recording

    path = args.file
    if not path.is_file():
        print(f"cable-robot view: error: no such file {path}; write one with `cable-robot paper` or "
              "`cable-robot solve ...` (recordings are on by default)", file=sys.stderr)
        return 2
    try:
        entities = read_recording(path)
    except Exception as exc:  # noqa: BLE001 - rerun's reader raises several types
        print(f"cable-robot view: error: {path} is not a readable rerun recording ({exc})", file=sys.stderr)
        return 2
    roots = sorted({e.split("/torque/")[0] for e in entities if "/torque/" in e})
    print(f"{path}: {len(entities)} entities; trajectories:")
    for r in roots:
        print(f"  {r}")
    viewer = shutil.which("rerun")
    if args.print_only:
        return 0
    if viewer and _has_display():
        subprocess.Popen([viewer, str(path)])
        print(f"started the rerun viewer on {path}")
        return 0
    why = "no display here" if viewer else "the rerun viewer is not on PATH"
    print(f"cannot open a viewer ({why}). On a machine with a screen: `pip install rerun-sdk` and run "
          f"`rerun {path.name}`, or drag the file into https://rerun.io/viewer (the web viewer).")
    return 0


def _node_cap(args) -> dict:
    """``{"max_nodes": N}`` if --max-nodes was given, else nothing (the solver's default)."""
    return {} if args.max_nodes is None else {"max_nodes": args.max_nodes}


def _cmd_paper(args) -> int:
    from .report import write_study
    from ..codegen.loader import load_robot
    from .study import StudyConfig, run_study

    say = _progress(args.quiet)
    try:
        cfg = StudyConfig(tol=args.tol, stiffnesses=tuple(args.stiffness), intervals=args.intervals,
                          max_evaluations=args.max_evaluations,
                          time_limit=args.time_limit, bvp=args.bvp, refine_direct=args.refine_direct,
                          **_node_cap(args), tension_rows=args.tension,
                          verify=not args.no_verify,
                          boundaries=("rest", "hold") if args.boundary == "both" else (args.boundary,))
    except ValueError as exc:
        print(f"cable-robot paper: error: {exc}", file=sys.stderr)
        return 2
    _check_out(args.out)
    robot = load_robot(args.robot, progress=say)
    say(f"cable-robot paper: the paper's study on {robot.name}; results go to {args.out}/")
    study = run_study(robot, cfg, progress=None if args.quiet else say, jobs=max(1, args.jobs))
    print(dumps(study.summary()) if args.json else study.table(), flush=True)  # printed before it is saved
    written: dict = {}
    if not _save("paper", f"the study into {args.out}",
                 lambda: written.update(write_study(study, args.out, figures=not args.no_figures))):
        return 2
    from .recording import record_study

    _record(say, "every path of the study", lambda p: record_study(robot, study, p), _rerun_path(args, "paper.rrd"))
    say(f"cable-robot paper: wrote {args.out / 'summary.json'}, {len(written['paths'])} trajectories and "
        f"{len(written['figures'])} figures")
    if not study.checks["all_converged"]:
        print("cable-robot paper: some solves did not converge; see summary.json", file=sys.stderr)
        return 1
    return 0


def _cmd_dlcc(args) -> int:
    from ..codegen.loader import load_robot
    from ..solvers.dlcc import dlcc
    from ..solvers.tpbvp import TPBVPOptions

    say = _progress(args.quiet)
    _check_out(args.out)
    robot = load_robot(args.robot, progress=say)
    from ..atomic import write_json_atomic

    if args.method == "direct":
        from ..solvers.direct import max_payload_refined, solve_direct

        say(f"cable-robot: direct max-payload NLP ({args.model}, {args.boundary}) with IPOPT ...")
        if args.refine:
            d = max_payload_refined(robot, args.model, stiffness=args.stiffness, boundary=args.boundary,
                                    require_tension=args.require_tension, N=args.intervals, progress=say)
        else:
            d = solve_direct(robot, args.model, problem="max_payload", stiffness=args.stiffness,
                             boundary=args.boundary, require_tension=args.require_tension, N=args.intervals)
        upper = np.asarray(robot.drive_model(d.model).bounds.map(d.t.size)(d.x, 1.0)[0])
        out = {"method": "direct", "model": d.model, "stiffness": d.stiffness, "boundary": d.boundary,
               "dlcc_kg": d.payload, "payload_kg": d.payload, "success": d.success, "status": d.status,
               "message": d.message, "cost": d.cost, "accuracy": None, "max_residual": None,
               "peak_torque_ratio": float(np.max(d.tau / upper)), "min_tension_N": float(np.min(d.tension)),
               "solve_time_s": d.stats["wall_time_s"], "intervals": d.stats["N"],
               "iterations": d.stats["iterations"], "refinement": d.stats.get("refinement"),
               "last_change": d.stats.get("last_change")}
        print(dumps(out) if args.json else
              f"DLCC (direct, {d.model}, {d.boundary}): {d.payload:.4g} kg ({d.message}, N = {d.stats['N']})",
              flush=True)
        if args.out is not None:
            if not _save("dlcc", f"{args.out / 'dlcc.json'}", lambda: write_json_atomic(args.out / "dlcc.json", out)):
                return 2
            say(f"cable-robot: wrote {args.out / 'dlcc.json'} (the direct method writes no path file and no "
                "recording yet: its result has no costates)")
        return 0 if d.success else 1
    res = dlcc(robot, args.model, args.stiffness, args.boundary, method=args.method, m0=args.m0,
               step=args.step, tol=args.tol,
               options=TPBVPOptions(max_evaluations=args.max_evaluations, time_limit=args.time_limit,
                                    bvp=args.bvp, **_node_cap(args)),
               require_tension=args.require_tension, progress=say)
    out = res.summary()
    out["payload_kg"] = res.dlcc
    best = res.best.summary() if res.best is not None else {}
    out["status"] = best.get("status", "NO_FEASIBLE_PAYLOAD")
    for k in ("accuracy", "max_residual", "peak_torque_ratio", "min_tension_N", "solve_time_s"):
        out[k] = best.get(k)
    if args.json:
        print(dumps(out), flush=True)
    else:
        print(f"DLCC ({res.method}, {res.model}{'' if res.stiffness is None else f' K={res.stiffness:g}'}, "
              f"{res.boundary}): {res.dlcc:.4g} kg; {res.upper:.4g} kg infeasible; {len(res.tries)} tries "
              f"in {res.wall_time_s:.1f} s")
        for t in res.tries:
            print(f"  {t.payload:8.4f} kg  {'ok ' if t.feasible else 'no '} {t.status:<18} {t.nodes:>5} nodes "
                  f"{t.evaluations:>10,} node evaluations {t.wall_time_s:6.1f} s  {'' if t.feasible else t.message}")
    sys.stdout.flush()
    if args.out is not None:  # after printing: a failed write loses nothing

        def write():
            if res.best is not None:
                res.best.save(args.out, stem="dlcc_path")
            write_json_atomic(args.out / "dlcc.json", out)

        if not _save("dlcc", f"the search into {args.out}", write):
            return 2
    if res.best is not None:
        from .recording import record_trajectory

        _record(say, "the path at the DLCC", lambda p: record_trajectory(robot, res.best, p),
                _rerun_path(args, "dlcc.rrd"))
    if not res.success:
        print(f"cable-robot dlcc: {res.message}", file=sys.stderr)
        return 1
    return 0


def _cmd_solve(args) -> int:
    from ..codegen.loader import load_robot
    from ..solvers.tpbvp import TPBVPOptions, TPBVPSolver

    say = _progress(args.quiet)
    _check_out(args.out)
    robot = load_robot(args.robot, progress=say)
    options = TPBVPOptions(backend=args.backend, costate=args.costate)
    solver = TPBVPSolver(robot, args.model, options, progress=say)
    say(f"cable-robot: solving the {args.model} TPBVP for {args.payload:g} kg on {robot.name} ...")
    result = solver.solve(args.payload, stiffness=args.stiffness, boundary=args.boundary)
    s = result.summary()
    keys = ("model", "stiffness", "payload_kg", "boundary", "success", "accuracy", "max_residual",
            "peak_torque_ratio", "min_tension_N", "solve_time_s")
    if args.json:
        print(dumps({k: s[k] for k in keys} | {"status": s["status"], "message": s["message"]}))
    else:
        for k in keys + ("status", "message"):
            print(f"{k:>18}: {s[k]}")
    sys.stdout.flush()
    if args.out is not None:  # after printing: a failed write loses nothing
        if not _save("solve", f"the result into {args.out}", lambda: result.save(args.out)):
            return 2
        say(f"cable-robot: wrote {args.out / 'result.json'} and {args.out / 'result.npz'}")
    from .recording import record_trajectory

    _record(say, "the trajectory", lambda p: record_trajectory(robot, result, p), _rerun_path(args, "solve.rrd"))
    if not result.success:
        print(f"cable-robot solve: not converged ({result.status.name}): {result.message}", file=sys.stderr)
        return 1
    return 0


def info_data(robot, payload: float) -> dict:
    """Everything ``cable-robot info`` reports, as a JSON-serialisable dict."""
    task = robot.task
    r = robot.drives.array("pulley_radius")
    tau_s = robot.drives.array("stall_torque")
    a = robot.structure.base_anchor_positions
    c = robot.structure.platform_anchor_positions
    ends = {}
    for label, X in (("x0", task.x0), ("xf", task.xf)):
        T = robot.static_tensions(X, payload)
        ends[label] = {"pose": list(X), "cable_lengths_m": robot.cable_lengths(X).tolist(),
                       "static_tensions_N": T.tolist(), "holding_torques_Nm": (r * T).tolist(),
                       "torque_over_stall": (r * T / tau_s).tolist()}
    return {
        "robot": robot.name,
        "urdf": str(robot.config.urdf),
        "n_cables": robot.n,
        "platform_mass_kg": robot.structure.platform_mass,
        "payload_kg": payload,
        "task": {"x0": list(task.x0), "xf": list(task.xf), "tf_s": task.tf},
        "cables": [{"index": i, "base_anchor_m": a[i].tolist(), "platform_anchor_m": c[i].tolist(),
                    "pulley_radius_m": float(r[i]), "stall_torque_Nm": float(tau_s[i])}
                   for i in range(robot.n)],
        "drives": {f: list(getattr(robot.drives, f)) for f in robot.drives.FIELDS},
        "ends": ends,
    }


def _print_info(d: dict) -> None:
    print(f"robot {d['robot']}  ({d['urdf']})")
    print(f"  cables {d['n_cables']}, platform mass {d['platform_mass_kg']:.3f} kg, "
          f"payload {d['payload_kg']:.3f} kg, total {d['platform_mass_kg'] + d['payload_kg']:.3f} kg")
    t = d["task"]
    print(f"  task  X0 = {t['x0']}  ->  Xf = {t['xf']}  in {t['tf_s']} s")
    print("  cable  base anchor [m]              platform anchor [m]          r [m]  tau_s [N m]")
    for cab in d["cables"]:
        fa = " ".join(f"{v:7.3f}" for v in cab["base_anchor_m"])
        fc = " ".join(f"{v:7.3f}" for v in cab["platform_anchor_m"])
        print(f"  {cab['index']:>5}  {fa}      {fc}      {cab['pulley_radius_m']:.3f}  {cab['stall_torque_Nm']:.3f}")
    for label, e in d["ends"].items():
        print(f"  at {label} = {e['pose']}:")
        print("  cable  length [m]  T_s [N]  holding torque [N m]  torque/stall")
        for i in range(d["n_cables"]):
            print(f"  {i:>5}  {e['cable_lengths_m'][i]:10.4f}  {e['static_tensions_N'][i]:7.2f}"
                  f"  {e['holding_torques_Nm'][i]:20.4f}  {e['torque_over_stall'][i]:12.3f}")


def _cmd_info(args) -> int:
    from ..codegen.loader import load_robot

    robot = load_robot(args.robot, progress=_progress(args.quiet))
    payload = robot.task.payload if args.payload is None else args.payload
    d = info_data(robot, payload)
    if args.json:
        print(dumps(d))
    else:
        _print_info(d)
    return 0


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
