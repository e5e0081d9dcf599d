"""``cable-robot mintime``: the shortest duration of the task's move at a payload, by the
indirect bisection on tf and by the direct NLP with tf free (:mod:`cable_robot.solvers.min_time`)."""

from __future__ import annotations

import math
import sys

from ..atomic import dumps
from . import exitcodes
from .command_support import begin, combined, deferred, record, rerun_path, save, warn
from .figures import save_figure


def mintime_data(indirect, direct) -> dict:
    """What ``mintime --json`` prints and mintime.json holds: each method's summary, the
    minimum time of the certified method (indirect, else direct), their relative difference
    and whether they agree (:func:`agree`)."""
    out = {"indirect": indirect.summary() if indirect is not None else None,
           "direct": direct.summary() if direct is not None else None}
    both = indirect is not None and direct is not None and indirect.success and direct.success
    out["relative_difference"] = (direct.tf - indirect.tf) / indirect.tf if both else None
    out["agree"] = agree(indirect, direct) if both else None
    main = indirect if indirect is not None and indirect.success else direct
    out["tf_s"] = main.tf if main is not None and main.success else None
    out["method"] = main.method if main is not None else None
    best = main.best if main is not None and main.success else None
    out["verified"] = bool(best.verified) if best is not None else None
    out["min_tension_N"] = float(best.min_tension) if best is not None else None
    return out


#: Largest relative distance [-] of the direct minimum time from the indirect bracket for the
#: two to agree (as the DLCC's, :data:`cable_robot.app.sweep.worker.AGREEMENT`).
AGREEMENT = 0.01


def agree(indirect, direct) -> bool:
    """The direct minimum time lies within :data:`AGREEMENT` of the indirect bisection's final
    bracket [lower, tf] (the minimum time is in it; it is as wide as ``--tol``)."""
    lower = indirect.tf if math.isnan(indirect.lower) else indirect.lower
    return lower * (1 - AGREEMENT) <= direct.tf <= indirect.tf * (1 + AGREEMENT)


def _print(indirect, direct, data: dict) -> None:
    for res in (indirect, direct):
        if res is None:
            continue
        name = "indirect (bisection on tf)" if res.method == "bisect" else "direct (tf free in the NLP)"
        if res.success:
            extra = f", {res.lower:.4g} s infeasible" if not math.isnan(res.lower) else ""
            print(f"minimum time, {name}: {res.tf:.4g} s at {res.payload:g} kg{extra} ({res.model}"
                  f"{'' if res.stiffness is None else f' K={res.stiffness:g}'}, {res.boundary})")
        else:
            print(f"minimum time, {name}: none ({res.message})")
        for t in res.tries:
            print(f"  tf = {t.tf:8.4f} s  {'ok ' if t.feasible else 'no '} {t.status:<18} {t.nodes:>5} nodes "
                  f"{t.evaluations:>10,} node evaluations")
    if data["relative_difference"] is not None:
        verdict = (f"they agree: within {100 * AGREEMENT:g}% of the indirect bracket" if data["agree"] else
                   f"they disagree: more than {100 * AGREEMENT:g}% outside the indirect bracket")
        print(f"direct vs indirect: {100 * data['relative_difference']:+.2f}% ({verdict})")


def fig_mintime(indirect, direct, robot_name: str):
    """The motor torques of the minimum-time paths against their motor lines (None if neither
    method has a path): at the minimum time the torques ride the line on long arcs.

    Args:
        indirect: The bisection's :class:`~cable_robot.solvers.min_time.MinTimeResult` (or None).
        direct: The NLP's (or None).
        robot_name: For the title.

    Returns:
        The ``matplotlib.figure.Figure``, or None.
    """
    from .figures import fig_torques_by_model

    paths = {}
    for res, name in ((indirect, "indirect"), (direct, "direct")):
        if res is not None and res.success and res.best is not None:
            paths[f"{name}, tf = {res.tf:.4g} s"] = res.best
    if not paths:
        return None
    first = next(iter(paths.values()))
    model = first.model + ("" if first.stiffness is None else f" K={first.stiffness:g}")
    return fig_torques_by_model(paths, f"{robot_name}: the minimum-time move at {first.payload:g} kg ({model}, "
                                       f"{first.boundary}): torques and the motor line")


def cmd_mintime(args) -> int:
    from ..solvers.min_time import direct_min_time, direct_seeder, min_time
    from ..solvers.tpbvp import TPBVPOptions

    say, robot = begin(args)
    tension = args.tension == "on"
    indirect = direct = None
    if args.method in ("direct", "both"):  # first: its path seeds the bisection's failed tries
        say(f"cable-robot: direct NLP with tf free for {args.payload:g} kg ({args.model}, N = {args.intervals}) ...")
        direct = direct_min_time(robot, args.model, args.payload, stiffness=args.stiffness, boundary=args.boundary,
                                 N=args.intervals, require_tension=tension, progress=say)
    if args.method in ("bisect", "both"):
        say(f"cable-robot: bisection on tf for {args.payload:g} kg ({args.model}) ...")
        seed = (direct_seeder(robot, args.model, args.payload, direct.best, stiffness=args.stiffness,
                              boundary=args.boundary, N=args.intervals, require_tension=tension, progress=say)
                if direct is not None and direct.success else None)
        indirect = min_time(robot, args.model, args.payload, stiffness=args.stiffness, boundary=args.boundary,
                            tol=args.tol, progress=say, seed=seed,
                            options=TPBVPOptions(max_evaluations=args.max_evaluations, time_limit=args.time_limit,
                                                 tension=tension))
    if direct is not None and indirect is not None and indirect.success:
        # the NLP is not convex: once more from the indirect path, and the shorter optimum stands
        # (rigid at 13 kg with tensions: 0.6716 s from the task's duration, 0.6649 s from it)
        say("cable-robot: direct NLP with tf free again, from the indirect path ...")
        again = direct_min_time(robot.with_duration(indirect.tf), args.model, args.payload, stiffness=args.stiffness,
                                boundary=args.boundary, N=args.intervals, require_tension=tension, progress=say,
                                guess=indirect.best)
        if again.success and (not direct.success or again.tf < direct.tf):
            direct = again
    data = mintime_data(indirect, direct)
    if args.json:
        print(dumps(data))
    else:
        _print(indirect, direct, data)
    sys.stdout.flush()  # printed before it is saved
    main = indirect if indirect is not None and indirect.success else direct
    unsaved = None
    if args.out is not None:
        from ..atomic import write_json_atomic

        def write():
            if main is not None and main.best is not None:
                main.best.save(args.out, stem="mintime_path")
            write_json_atomic(args.out / "mintime.json", data)
            if not args.no_figures:
                fig = fig_mintime(indirect, direct, robot.name)
                if fig is not None:
                    save_figure(fig, args.out / "figures" / "mintime_torques.png")

        unsaved = deferred(lambda: save(f"the minimum time into {args.out}", write))
        if unsaved is None:
            say(f"cable-robot: wrote {args.out / 'mintime.json'}")
    if main is not None and main.best is not None:
        from .recording import record_trajectory

        unsaved = combined(unsaved, deferred(lambda: record(say, "the path at the minimum time", lambda p:
                                                            record_trajectory(robot.with_duration(main.tf), main.best,
                                                                              p), rerun_path(args, "mintime.rrd"))))
    ok = main is not None and main.success
    if ok:  # a torque-only minimum time whose path makes a cable push says so
        from .diagnosis import tension_warnings

        warn("mintime", tension_warnings(args.model, data["min_tension_N"]))
    if not ok:
        print(f"cable-robot mintime: {main.message if main is not None else 'nothing solved'}", file=sys.stderr)
    if unsaved is not None:
        raise unsaved
    return exitcodes.OK if ok else exitcodes.FAILED
