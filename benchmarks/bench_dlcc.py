"""DLCC wall time per model: paper increments vs bracket-and-bisect vs the direct NLP.

Run from the repository root: ``python benchmarks/bench_dlcc.py [--models rigid,20,5]
[--boundary rest] [--json]``. All three methods run in one process on the default robot;
the ratios are printed against the paper's increment search. The indirect searches start
at ``--m0`` with ``--step`` increments; bisection stops at ``--tol``. ``bisect+hint`` is
what ``cable-robot paper`` does: the direct DLCC brackets the bisection, with per-try
work caps in node evaluations (its wall time includes the direct solve).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

from cable_robot import load_robot
from cable_robot.atomic import dumps as strict_dumps
from cable_robot.solvers.direct import solve_direct
from cable_robot.solvers.dlcc import dlcc
from cable_robot.solvers.tpbvp import DEFAULT_MAX_EVALUATIONS, TPBVPOptions


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="rigid", help="comma list of rigid and/or stiffness values")
    ap.add_argument("--boundary", default="rest", choices=("rest", "hold"))
    ap.add_argument("--m0", type=float, default=20.0)
    ap.add_argument("--step", type=float, default=1.0)
    ap.add_argument("--tol", type=float, default=0.05)
    ap.add_argument("--max-nodes", type=int, default=5000)
    ap.add_argument("--intervals", type=int, default=40)
    ap.add_argument("--max-evaluations", type=int, default=DEFAULT_MAX_EVALUATIONS,
                    help="per-try work cap of bisect+hint [node evaluations] (the study's default)")
    ap.add_argument("--adaptive", type=float, default=10.0, help="adaptive per-try work cap of bisect+hint")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    robot = load_robot(progress=lambda m: print(m, file=sys.stderr))
    rows = []
    for spec in args.models.split(","):
        kind, K = ("rigid", None) if spec == "rigid" else ("flexible", float(spec))
        label = "rigid" if K is None else f"K={K:g}"
        opts = TPBVPOptions(max_nodes=args.max_nodes)
        row = {"model": label}
        for method in ("increment", "bisect"):
            t0 = time.perf_counter()
            res = dlcc(robot, kind, K, args.boundary, method=method, m0=args.m0, step=args.step, tol=args.tol,
                       options=opts, progress=lambda m: print(m, file=sys.stderr))
            row[method] = {"dlcc_kg": res.dlcc, "upper_kg": res.upper, "tries": len(res.tries),
                           "wall_s": time.perf_counter() - t0, "success": res.success}
        t0 = time.perf_counter()
        d = solve_direct(robot, kind, problem="max_payload", payload=args.m0, stiffness=K,
                         boundary=args.boundary, N=args.intervals)
        row["direct"] = {"dlcc_kg": d.payload, "wall_s": time.perf_counter() - t0, "success": d.success,
                         "status": d.status.name}
        # what `cable-robot paper` does: the direct value brackets the bisection (wall includes the NLP)
        t0 = time.perf_counter()
        res = dlcc(robot, kind, K, args.boundary, method="bisect", m0=args.m0, tol=args.tol,
                   options=dataclasses.replace(opts, max_evaluations=args.max_evaluations), hint=d.payload,
                   adaptive_limit=args.adaptive, progress=lambda m: print(m, file=sys.stderr))
        row["bisect+hint"] = {"dlcc_kg": res.dlcc, "upper_kg": res.upper, "tries": len(res.tries),
                              "wall_s": time.perf_counter() - t0 + row["direct"]["wall_s"],
                              "success": res.success}
        rows.append(row)
    if args.json:
        print(strict_dumps({"boundary": args.boundary, "rows": rows}))  # NaN (no bracket end) -> null
        return 0
    print(f"DLCC on {robot.name}, boundary {args.boundary}, m0 {args.m0} kg, step {args.step} kg, "
          f"bisection tol {args.tol} kg, max_nodes {args.max_nodes}, direct N = {args.intervals}")
    print(f"{'model':<8} {'method':<12} {'DLCC [kg]':>10} {'tries':>6} {'wall [s]':>9} {'increment/this':>15}")
    for row in rows:
        base = row["increment"]["wall_s"]
        for method in ("increment", "bisect", "direct", "bisect+hint"):
            r = row[method]
            tries = r.get("tries", "-")
            print(f"{row['model']:<8} {method:<12} {r['dlcc_kg']:>10.3f} {tries!s:>6} {r['wall_s']:>9.1f} "
                  f"{base / r['wall_s']:>15.2f}" + ("" if r["success"] else "  (not converged)"))
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_dlcc.py", main))
