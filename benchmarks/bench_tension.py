"""The cost of a tension-constrained TPBVP solve against an unconstrained one, side by side.

For each stiffness, the 13 kg flexible `rest` solve (seeded by the same rigid solution) is
run with the tension bounds off (the torque-only definition) and on (the default: the
relaxed log barrier of docs/model.md section 4.1), alternated ``--repeat`` times in one
process. It reports wall times, their ratio, the work in node evaluations (the same on
every machine), the mesh sizes, the smallest tension and the effort of both paths.

    python benchmarks/bench_tension.py [--stiffness 20,5] [--payload 13] [--repeat 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stiffness", default="20,5", help="K of the flexible drives [N m/rad], comma-separated")
    ap.add_argument("--payload", type=float, default=13.0, help="payload [kg]")
    ap.add_argument("--repeat", type=int, default=3, help="alternated runs of each variant")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args(argv)
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))

    from cable_robot.codegen.loader import load_robot
    from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver

    robot = load_robot(progress=say)
    rigid = TPBVPSolver(robot, "rigid").solve(args.payload)
    solvers = {name: TPBVPSolver(robot, "flexible", TPBVPOptions(tension=on)) for name, on in
               (("unconstrained", False), ("tension", True))}
    rows = []
    for K in (float(k) for k in args.stiffness.split(",")):
        for name, s in solvers.items():  # warm up: compile, build the maps
            s.solve(args.payload, K, guess=rigid)
        times = {name: [] for name in solvers}
        last = {}
        for _ in range(args.repeat):
            for name, s in solvers.items():
                t0 = time.perf_counter()
                res = s.solve(args.payload, K, guess=rigid)
                times[name].append(time.perf_counter() - t0)
                last[name] = res
                say(f"K={K:g} {name}: {times[name][-1]:.2f} s, {res.status.name}, min T {res.min_tension:.3f} N")
        row = {"stiffness": K, "payload_kg": args.payload}
        for name, res in last.items():
            row[name] = {"wall_s_median": statistics.median(times[name]), "wall_s": times[name],
                         "node_evaluations": res.stats["node_evaluations"], "nodes": int(res.t.size),
                         "success": res.success, "status": res.status.name, "min_tension_N": res.min_tension,
                         "effort": res.cost, "barrier_mu": res.stats["tension"]["barrier_mu"]}
        row["time_ratio_tension_over_unconstrained"] = (row["tension"]["wall_s_median"]
                                                        / row["unconstrained"]["wall_s_median"])
        row["work_ratio_tension_over_unconstrained"] = (row["tension"]["node_evaluations"]
                                                        / row["unconstrained"]["node_evaluations"])
        rows.append(row)
    out = {"benchmark": "tension", "repeat": args.repeat, "rows": rows}
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        for r in rows:
            u, t = r["unconstrained"], r["tension"]
            print(f"K = {r['stiffness']:g}, {r['payload_kg']:g} kg: unconstrained {u['wall_s_median']:.2f} s "
                  f"({u['node_evaluations']:,} node evaluations, min T {u['min_tension_N']:.2f} N), tension "
                  f"{t['wall_s_median']:.2f} s ({t['node_evaluations']:,}, min T {t['min_tension_N']:.3f} N): "
                  f"{r['time_ratio_tension_over_unconstrained']:.2f}x the time, "
                  f"{r['work_ratio_tension_over_unconstrained']:.2f}x the work")
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_tension.py", main))
