"""How far the two methods reach over stiffness and duration: the DLCC grid of the sweep engine.

Run with the package installed::

    python benchmarks/bench_reach.py [--stiffness 2,5,20,50,200,1000,10000,rigid] [--tf 0.6,1,1.5]
                                     [--boundary rest] [--refine-direct] [--out DIR] [--json]

Every point is computed by the sweep engine (:func:`cable_robot.app.sweep.run.run_sweep`,
the study's settings: the direct max-payload NLP, then the indirect TPBVP bisection seeded
next to it, cable tensions required) on a local Dask cluster, one worker per core. It
reports per point the indirect DLCC and its bracket, the direct DLCC, their relative
difference, the sweep's status (``ok`` / ``disagree`` / ``unconverged`` / ``failed``), the
indirect search's tries and final mesh, and the work and wall time; then, per duration and
method, how far the stiffest drive's DLCC lies from the rigid one (it should tend to it as K
grows: the check of a stiff drive's value against the model's K -> infinity limit). With
``--refine-direct`` the direct DLCC of each point is refined in N (a flexible drive's finer
grids bracketed by minimum-effort NLPs, docs/commands.md), a reference that N = 40 is not for
short moves; that takes minutes per flexible point. With ``--out`` the points are kept (a
rerun skips those done), so a long grid can be run in parts. Statuses and values are decided by convergence criteria and work counts,
not by time: the same on every machine; only the wall times are this machine's.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time


def _row(r: dict) -> dict:
    keep = ("model", "stiffness", "tf", "boundary", "status", "indirect_kg", "indirect_upper_kg", "direct_kg",
            "relative_difference", "indirect_status", "indirect_tries", "indirect_nodes", "direct_status",
            "indirect_min_tension_N", "static_capacity_kg", "direct_N", "direct_last_change", "wall_s", "error")
    return {k: r.get(k) for k in keep}


def _finite(v):
    return v if not (isinstance(v, float) and not math.isfinite(v)) else None


def main(argv=None) -> int:
    from cable_robot.app.robot_spec import RobotSpec
    from cable_robot.app.sweep.points import grid, parse_boundaries, parse_durations, parse_stiffnesses
    from cable_robot.app.sweep.run import run_sweep
    from cable_robot.app.sweep.worker import SweepSettings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stiffness", default="2,5,20,50,200,1000,10000,rigid", help="K [N m/rad] list, or 'rigid'")
    ap.add_argument("--tf", default="0.6,1,1.5", help="durations [s]")
    ap.add_argument("--boundary", default="rest", help="rest, hold or both")
    ap.add_argument("--robot", default=None, help="robot TOML (default: the bundled one)")
    ap.add_argument("--workers", type=int, default=None, help="Dask workers (default: one per core)")
    ap.add_argument("--refine-direct", action="store_true",
                    help="refine each direct DLCC in N until it changes by < 0.1 %% (slow for flexible drives)")
    ap.add_argument("--out", default=None, help="keep the points here (a rerun skips those done)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    points = grid([RobotSpec.read(args.robot)], parse_stiffnesses(args.stiffness), parse_durations(args.tf),
                  parse_boundaries(args.boundary))
    t0 = time.perf_counter()
    res = run_sweep(points, settings=SweepSettings(refine_direct=args.refine_direct), out=args.out,
                    workers=args.workers,
                    say=lambda m: print(m, file=sys.stderr, flush=True))
    wall = time.perf_counter() - t0
    rows = sorted((_row(r) for r in res.table.to_pylist()),
                  key=lambda r: (r["boundary"], r["tf"], r["stiffness"] is None, r["stiffness"] or 0.0))
    limits = {}
    for tf in sorted({r["tf"] for r in rows}):
        same = [r for r in rows if r["tf"] == tf and r["boundary"] == "rest"]
        rigid = next((r for r in same if r["stiffness"] is None), None)
        for method in ("indirect", "direct"):  # each method's stiffest value against its own rigid one
            key = f"{method}_kg"
            stiff = max((r for r in same if r["stiffness"] is not None and r[key] is not None),
                        key=lambda r: r["stiffness"], default=None)
            if rigid and stiff and rigid[key]:
                limits.setdefault(str(tf), {})[method] = {
                    "stiffness": stiff["stiffness"], "value_kg": stiff[key], "rigid_kg": rigid[key],
                    "relative_to_rigid": stiff[key] / rigid[key] - 1.0}
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "disagree", "unconverged", "failed")}
    out = {"points": len(points), "done": len(rows), "statuses": counts, "all_ok": counts["ok"] == len(points),
           "stiffest_against_rigid": limits, "wall_s": wall, "interrupted": res.interrupted,
           "rows": [{k: _finite(v) for k, v in r.items()} for r in rows]}
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        print(f"{'K':>8} {'tf':>5} {'boundary':<8} {'indirect':>9} {'direct':>9} {'diff':>8} {'status':<11} "
              f"{'tries':>5} {'nodes':>6} {'wall':>7}")
        for r in rows:
            k = "rigid" if r["stiffness"] is None else f"{r['stiffness']:g}"
            ind = "-" if r["indirect_kg"] is None else f"{r['indirect_kg']:.3f}"
            dire = "-" if r["direct_kg"] is None else f"{r['direct_kg']:.3f}"
            diff = "-" if r["relative_difference"] is None else f"{100 * r['relative_difference']:+.2f}%"
            print(f"{k:>8} {r['tf']:>5g} {r['boundary']:<8} {ind:>9} {dire:>9} {diff:>8} {r['status']:<11} "
                  f"{r['indirect_tries'] or 0:>5} {r['indirect_nodes'] or 0:>6} {r['wall_s'] or 0:>6.0f}s")
        for tf, both in limits.items():
            for method, lim in both.items():
                print(f"tf = {tf} s, {method}: K = {lim['stiffness']:g} carries {lim['value_kg']:.3f} kg, "
                      f"{100 * lim['relative_to_rigid']:+.2f}% of the rigid {lim['rigid_kg']:.3f} kg")
        print(f"{counts}; {len(rows)} of {len(points)} points in {wall:.0f} s")
    return 0 if out["all_ok"] else 1


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_reach.py", main))
