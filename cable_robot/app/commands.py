"""What the ``cable-robot`` subcommands do (:mod:`cable_robot.app.cli` parses their arguments).

One ``_cmd_<name>(args) -> exit status`` per subcommand, and the helpers they share:
progress on stderr, the ``--out`` check before the work, saving after the results are
printed, and writing rerun recordings.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from ..atomic import dumps
from ..errors import ParameterError


def _progress(quiet: bool):
    if quiet:
        return lambda msg: None
    return lambda msg: print(msg, file=sys.stderr, flush=True)


def _rerun_path(args, default_name: str) -> Path | None:
    if args.no_rerun:
        return None
    if args.rerun is not None:
        return args.rerun
    out = getattr(args, "out", None)
    return (out if out is not None else Path(".")) / default_name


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


def _begin(args):
    """What a solving command starts with: its progress sink, the ``--out`` check, the robot."""
    from ..codegen.loader import load_robot

    say = _progress(args.quiet)
    _check_out(args.out)
    return say, load_robot(args.robot, progress=say)


def _cmd_dlcc(args) -> int:
    from ..solvers.dlcc import dlcc
    from ..solvers.tpbvp import TPBVPOptions

    if args.refine and args.method != "direct":
        raise ParameterError(f"--refine refines the direct method's grid; it needs --method direct, got --method "
                             f"{args.method}", value=args.method, name="refine")
    say, robot = _begin(args)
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
    from ..solvers.tpbvp import TPBVPOptions, TPBVPSolver

    say, robot = _begin(args)
    options = TPBVPOptions(backend=args.backend, costate=args.costate, bvp=args.bvp)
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
