"""What the ``cable-robot`` subcommands do (:mod:`cable_robot.app.cli` parses their arguments).

One ``cmd_<name>(args) -> exit status`` per subcommand (:mod:`cable_robot.app.exitcodes`;
``info`` is in :mod:`cable_robot.app.info`, ``sweep`` in :mod:`cable_robot.app.sweep.command`),
with the checks of their own (the direct grid, a `hold` payload above the static
capacity). The helpers every command shares are :mod:`cable_robot.app.command_support`.
"""

from __future__ import annotations

import dataclasses
import math
import sys

from ..atomic import dumps
from . import exitcodes
from .argtypes import check_dlcc_options, resolution_warnings
from .command_support import begin, check_out, combined, deferred, node_cap, precompile_for, progress, record, rerun_path, save, warn


def cmd_paper(args) -> int:
    from .study.report import platform_positions, write_study
    from ..codegen.loader import load_robot
    from .study.run import StudyConfig, run_study

    say = progress(args.quiet)
    try:
        cfg = StudyConfig(tol=args.tol, stiffnesses=tuple(args.stiffness), intervals=args.intervals,
                          max_evaluations=args.max_evaluations,
                          time_limit=args.time_limit, bvp=args.bvp, refine_direct=args.refine_direct,
                          **node_cap(args), tension=args.tension == "on", tension_rows=args.direct_tension,
                          verify=not args.no_verify,
                          boundaries=("rest", "hold") if args.boundary == "both" else (args.boundary,))
    except ValueError as exc:
        print(f"cable-robot paper: error: {exc}", file=sys.stderr)
        return exitcodes.USAGE
    check_out(args.out)
    warn("paper", resolution_warnings(args.intervals))
    robot = load_robot(args.robot, progress=say)
    cfg = cfg.for_robot(robot)
    say(f"cable-robot paper: the paper's study on {robot.name}; results go to {args.out}/")
    precompile_for(robot, [kind for _, kind, _ in cfg.models] + (["flexible"] if cfg.verify else []), cfg.boundaries, say,
                direct=True)
    study = run_study(robot, cfg, progress=None if args.quiet else say, jobs=max(1, args.jobs),
                      executor=args.scheduler)
    print(dumps(study.summary()) if args.json else study.table(), flush=True)  # printed before it is saved
    written: dict = {}
    from .recording import record_study

    unsaved = deferred(lambda: save(f"the study into {args.out}", lambda: written.update(
        write_study(study, args.out, figures=not args.no_figures, position=platform_positions(robot)))))
    if unsaved is None:
        say(f"cable-robot paper: wrote {args.out / 'summary.json'}, {len(written['paths'])} trajectories and "
            f"{len(written['figures'])} figures")
    unsaved = combined(unsaved, deferred(lambda: record(say, "every path of the study", lambda p: record_study(
        robot, study, p), rerun_path(args, "paper.rrd"))))
    if not study.checks["all_converged"]:
        print("cable-robot paper: some solves did not converge; see summary.json", file=sys.stderr)
    if unsaved is not None:
        raise unsaved
    return exitcodes.OK if study.checks["all_converged"] else exitcodes.FAILED


def _direct_optimum(args, robot, say):
    """The direct DLCC of ``dlcc``: its max-payload NLP (refined with ``--refine``)."""
    from ..solvers.method import DirectSolver

    say(f"cable-robot: direct max-payload NLP ({args.model}, {args.boundary}, N = {args.intervals}) with IPOPT ...")
    method = DirectSolver(robot, args.model, N=args.intervals, require_tension=args.tension == "on")
    stop = getattr(args, "stop_requested", lambda: False)
    optimum = method.max_payload(args.stiffness, args.boundary, refine=args.refine, progress=say, stop=stop)
    if stop():
        grids = optimum.details.get("refinement") or []
        if args.method == "direct" and args.refine and optimum.success and grids:
            # a refinement stops at the next NLP (solvers.direct.max_payload_refined): the grids
            # solved before it stand, as a partial result
            from ..solvers.dlcc import DLCCStatus

            return dataclasses.replace(
                optimum, success=False, status=DLCCStatus.INTERRUPTED,
                message=f"partial result: interrupted during the grid after N = {grids[-1]['N']}; the direct DLCC "
                        f"on N = {grids[-1]['N']} intervals is {optimum.dlcc:.4g} kg")
        # IPOPT swallows a Ctrl-C (status NonIpopt_Exception_Thrown) and returns its unfinished
        # iterate: that is no DLCC to print or save, so the command ends as interrupted
        raise KeyboardInterrupt
    return optimum


def _direct_check(d, res) -> dict | None:
    """The direct DLCC an indirect search started from, and how far the two are apart (None
    for a ``--climb`` search, which solves no NLP): the cross-check of the two methods."""
    if d is None:
        return None
    found = res.dlcc is not None and math.isfinite(res.dlcc)
    diff = (d.dlcc - res.dlcc) / d.dlcc if d.success and found and d.dlcc else None
    return {"dlcc_kg": d.dlcc if d.success else None, "success": bool(d.success), "status": d.status.name,
            "message": d.message, "relative_difference": diff}


def cmd_dlcc(args) -> int:
    from ..solvers.dlcc import DLCCStatus
    from ..solvers.method import IndirectSolver
    from ..solvers.tpbvp import TPBVPOptions

    uses_direct = check_dlcc_options(args)
    step, tol = (1.0 if args.step is None else args.step), (0.01 if args.tol is None else args.tol)
    args.warnings = warn("dlcc", resolution_warnings(args.intervals)) if uses_direct else []
    say, robot = begin(args)
    from ..atomic import write_json_atomic

    d = _direct_optimum(args, robot, say) if uses_direct else None
    if args.method == "direct":
        res = d
    else:
        if d is not None and not d.success:
            say(f"cable-robot: the direct method failed ({d.message}); the search climbs from m0 without it")
        elif d is not None:
            say(f"cable-robot: direct DLCC {d.dlcc:.4g} kg ({d.status.name}); the indirect search brackets around it")
        method = IndirectSolver(robot, args.model, TPBVPOptions(max_evaluations=args.max_evaluations,
                                                                time_limit=args.time_limit, bvp=args.bvp,
                                                                **node_cap(args)),
                                m0=args.m0, step=step, tol=tol, require_tension=args.tension == "on",
                                search=args.method)
        res = method.max_payload(args.stiffness, args.boundary, direct=d, progress=say, partial_on_interrupt=True,
                                 stop=getattr(args, "stop_requested", None))
    # one output path for both methods: print, then save, then record
    interrupted = res.status is DLCCStatus.INTERRUPTED
    out = _dlcc_summary(res, args.warnings)
    if args.method != "direct":
        out["direct"] = _direct_check(d, res)
    out["hint"] = None
    if res.status is DLCCStatus.START_INFEASIBLE:
        from .diagnosis import duration_hint

        out["hint"] = duration_hint(robot, res.tries[0].payload if res.tries else robot.task.payload)
    if args.json:
        print(dumps(out), flush=True)
    else:
        _print_dlcc(res)
        check = out.get("direct")
        if check is not None:
            print(f"  direct NLP (N = {args.intervals}): "
                  + (f"{check['dlcc_kg']:.4g} kg" if check["success"] else f"failed ({check['message']})")
                  + ("" if check["relative_difference"] is None
                     else f"; the indirect DLCC is {100 * check['relative_difference']:.2f} % below it"))
    sys.stdout.flush()
    unsaved = None
    if args.out is not None:  # after printing: a failed write loses nothing

        def write():
            if res.best is not None:
                res.best.save(args.out, stem="dlcc_path")
            write_json_atomic(args.out / "dlcc.json", out)

        unsaved = deferred(lambda: save(f"the DLCC into {args.out}", write))
        if unsaved is None and not interrupted:
            say(f"cable-robot: wrote {args.out / 'dlcc.json'}"
                + (f" and the path at the DLCC {args.out / 'dlcc_path.json'} (.npz)" if res.best is not None else ""))
    if interrupted:  # no recording: the user asked to stop
        saved = f"; saved to {args.out / 'dlcc.json'}" if args.out is not None and unsaved is None else ""
        print(f"cable-robot dlcc: interrupted: {res.message} (printed above{saved})", file=sys.stderr)
        if unsaved is not None:
            raise unsaved
        return exitcodes.INTERRUPTED
    if res.best is not None:
        from .recording import record_trajectory

        unsaved = combined(unsaved, deferred(lambda: record(say, "the path at the DLCC", lambda p: record_trajectory(
            robot, res.best, p), rerun_path(args, "dlcc.rrd"))))
    if not res.success:
        print(f"cable-robot dlcc: {res.message}" + (f"; hint: {out['hint']}" if out["hint"] else ""),
              file=sys.stderr)
    if unsaved is not None:
        raise unsaved
    return exitcodes.OK if res.success else exitcodes.FAILED


def _dlcc_summary(res, warnings: list[str]) -> dict:
    """What ``dlcc --json`` prints and dlcc.json holds: the search, and the solve at the DLCC."""
    from ..solvers.dlcc import DLCCStatus

    out = res.summary()
    out["payload_kg"] = res.dlcc
    best = res.best.summary() if res.best is not None else {}
    out["status"] = best.get("status", res.details.get("nlp_status", "NO_FEASIBLE_PAYLOAD"))
    for k in ("accuracy", "max_residual", "peak_torque_ratio", "min_tension_N", "verified", "solve_time_s"):
        out[k] = best.get(k)
    out["tension"] = (res.best.stats.get("tension") if res.best is not None else None)
    out["incomplete"] = res.status is DLCCStatus.INTERRUPTED
    out["warnings"] = list(warnings)
    return out


def _print_dlcc(res) -> None:
    if res.method == "direct":
        d, det = res.best, res.details
        found = f"{res.dlcc:.4g} kg" if math.isfinite(res.dlcc) else "none"
        replay = (f"Eq. 18 accuracy of the replayed torques {d.accuracy:.3g}: {'verified' if d.verified else 'NOT verified'}"
                  if d is not None else "no path")
        print(f"DLCC (direct, {res.model}{'' if res.stiffness is None else f' K={res.stiffness:g}'}, {res.boundary}, "
              f"{res.tension_definition}): {found} ({res.message}, N = {det.get('intervals')}, {replay})")
        return
    found = f"{res.dlcc:.4g} kg" if math.isfinite(res.dlcc) else "no feasible payload"
    above = f"{res.upper:.4g} kg infeasible" if math.isfinite(res.upper) else "no infeasible payload found"
    print(f"DLCC ({res.method}, {res.model}{'' if res.stiffness is None else f' K={res.stiffness:g}'}, "
          f"{res.boundary}): {found}; {above}; {len(res.tries)} tries "
          f"in {res.wall_time_s:.1f} s" + (" (interrupted: partial)" if res.status.name == "INTERRUPTED" else ""))
    for t in res.tries:
        print(f"  {t.payload:8.4f} kg  {'ok ' if t.feasible else 'no '} {t.status:<18} {t.nodes:>5} nodes "
              f"{t.evaluations:>10,} node evaluations {t.wall_time_s:6.1f} s  {'' if t.feasible else t.message}")


_SOLVE_KEYS = ("model", "stiffness", "payload_kg", "boundary", "success", "accuracy", "max_residual",
               "peak_torque_ratio", "min_tension_N", "tension_definition", "tension", "drive_mode", "verified",
               "solve_time_s", "status", "message", "hint", "last_iterate")


def _print_solve(args, s: dict) -> None:
    if args.json:
        print(dumps({k: s.get(k) for k in _SOLVE_KEYS}))
    else:
        for k in _SOLVE_KEYS:
            if k != "hint" or s.get(k):
                print(f"{k:>18}: {s.get(k)}")
    sys.stdout.flush()


def _above_static_capacity(args, robot, cap: float) -> int:
    """A `hold` payload the motors cannot hold at the ends: say so without solving (status 1)."""
    from .diagnosis import hold_infeasible

    K = None if args.model == "rigid" else float(
        args.stiffness if args.stiffness is not None else robot.drives.array("stiffness")[0])
    msg = hold_infeasible(args.model, args.payload, cap, _dlcc_command(args))
    _print_solve(args, {"model": args.model, "stiffness": K, "payload_kg": args.payload, "boundary": "hold",
                        "success": False, "status": "STATIC_CAPACITY", "message": msg})
    print(f"cable-robot solve: infeasible (STATIC_CAPACITY): {msg}", file=sys.stderr)
    return exitcodes.FAILED


def _dlcc_command(args) -> str:
    """The `dlcc` command of the same robot, model, K, duration and boundary as a `solve` request."""
    from .diagnosis import dlcc_command

    return dlcc_command(args.model, args.boundary, robot=args.robot, stiffness=args.stiffness,
                        tf=getattr(args, "tf", None))


def cmd_solve(args) -> int:
    from ..solvers.tpbvp import TPBVPOptions, TPBVPSolver

    from .diagnosis import capacity_hint, continuation_hint, duration_hint, tension_warnings

    say, robot = begin(args)
    cap = robot.static_capacity()
    if args.boundary == "hold" and args.payload > cap:
        return _above_static_capacity(args, robot, cap)
    options = TPBVPOptions(backend=args.backend, costate=args.costate, bvp=args.bvp, tension=args.tension == "on",
                           **node_cap(args))
    solver = TPBVPSolver(robot, args.model, options, progress=say)
    say(f"cable-robot: solving the {args.model} TPBVP for {args.payload:g} kg on {robot.name} ...")
    result = solver.solve(args.payload, stiffness=args.stiffness, boundary=args.boundary)
    s = result.summary()
    s["tension"] = result.stats.get("tension")  # the bounds, the barrier and the slack on mesh and replay
    s["drive_mode"] = result.stats.get("drive_mode")  # stiff or not, its damping and what it cost (docs/model.md §4.2)
    s["hint"] = None if result.success else (capacity_hint(args.model, args.boundary, args.payload, cap,
                                                           _dlcc_command(args))
                                             or continuation_hint(result.stats, robot.task.tf, _dlcc_command(args))
                                             or duration_hint(robot, args.payload))
    _print_solve(args, s)
    warn("solve", tension_warnings(args.model, s.get("min_tension_N")) if result.success else [])
    from .recording import record_trajectory

    unsaved = None
    if args.out is not None:  # after printing: a failed write loses nothing
        unsaved = deferred(lambda: save(f"the result into {args.out}", lambda: result.save(args.out, extra={"hint": s["hint"]})))
        if unsaved is None:
            say(f"cable-robot: wrote {args.out / 'result.json'} and {args.out / 'result.npz'}")
    # the recording too when the files failed: every failure is reported, in one line
    what = "the trajectory" if result.success else f"the last iterate, {result.status.name}: no result"
    unsaved = combined(unsaved, deferred(lambda: record(say, what, lambda p: record_trajectory(
        robot, result, p), rerun_path(args, "solve.rrd"))))
    if not result.success:
        why = f"{result.message.rstrip('.')}; hint: {s['hint']}" if s["hint"] else result.message
        print(f"cable-robot solve: not converged ({result.status.name}): {why}", file=sys.stderr)
    if unsaved is not None:
        raise unsaved
    return exitcodes.OK if result.success else exitcodes.FAILED
