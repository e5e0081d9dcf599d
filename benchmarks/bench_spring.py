"""A flexible drive's direct NLP in motor coordinates against spring coordinates, side by side.

For each stiffness K, the flexible `rest` max-payload NLP (or with ``--problem minimum_time``
the minimum-time NLP at ``--payload``; tension bounds on, N intervals, the graded grid of a
stiff drive) is solved with ``coordinates="motor"`` (the model's states,
with the motor angle and speed) and ``coordinates="spring"`` (the spring torque and its
scaled rate, docs/model.md §4.2), alternated ``--repeat`` times in one process, and once
for the rigid model, the K -> infinity limit. It reports per K and coordinates IPOPT's
status and iterations, the wall time (median), the DLCC (or the minimum time), and its
distance from the rigid one; and the ratios motor / spring of the iterations and the times.

    python -P benchmarks/bench_spring.py [--stiffness 200,1000,10000] [--N 40] [--repeat 1] [--json]
    python -P benchmarks/bench_spring.py --problem minimum_time --payload 13 --stiffness 5,20 --json

The motor coordinates at K = 10,000 N m/rad stop at IPOPT's 500 iterations (about 150 s).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stiffness", default="200,1000,10000", help="K list [N m/rad]")
    ap.add_argument("--N", type=int, default=40, help="collocation intervals (of the middle's spacing)")
    ap.add_argument("--repeat", type=int, default=1, help="alternated runs of each coordinates")
    ap.add_argument("--problem", choices=("max_payload", "minimum_time"), default="max_payload",
                    help="the NLP: the DLCC (default) or the minimum time at --payload")
    ap.add_argument("--payload", type=float, default=13.0, help="payload of --problem minimum_time [kg]")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits

    import cable_robot
    from cable_robot.solvers.direct import solve_direct

    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    robot = cable_robot.load_robot()
    Ks = [float(k) for k in args.stiffness.split(",")]
    rows = []
    timed = args.problem == "minimum_time"
    what = {"problem": args.problem, "payload": args.payload} if timed else {"problem": args.problem}
    unit = "s" if timed else "kg"

    def value(res) -> float:
        """The NLP's answer: the minimum time [s] or the DLCC [kg]."""
        return float(res.stats["tf_s"]) if timed else float(res.payload)

    with threadpool_limits(1):
        t0 = time.perf_counter()
        rigid = solve_direct(robot, "rigid", N=args.N, require_tension=True, **what)
        say(f"rigid: {value(rigid):.4f} {unit} ({rigid.status.name}, {time.perf_counter() - t0:.1f} s)")
        for K in Ks:
            walls: dict[str, list[float]] = {"motor": [], "spring": []}
            last = {}
            solve_direct(robot, "flexible", problem="max_payload", stiffness=K, N=4, require_tension=True,
                         coordinates="spring", ipopt_options={"max_iter": 1})  # compiles/loads the code first
            for _ in range(args.repeat):
                for coords in ("motor", "spring"):
                    t0 = time.perf_counter()
                    res = solve_direct(robot, "flexible", stiffness=K, N=args.N, require_tension=True,
                                       coordinates=coords, **what)
                    walls[coords].append(time.perf_counter() - t0)
                    last[coords] = res
                    say(f"K = {K:g}, {coords}: {value(res):.4f} {unit} ({res.status.name}, "
                        f"{res.stats['iterations']} iterations, {walls[coords][-1]:.1f} s)")
            for coords, res in last.items():
                rows.append({"stiffness": K, "coordinates": coords, "status": res.status.name,
                             "success": bool(res.success), "iterations": int(res.stats["iterations"]),
                             "intervals": int(res.stats["intervals"]), "wall_s": statistics.median(walls[coords]),
                             "wall_s_runs": walls[coords], ("tf_s" if timed else "dlcc_kg"): value(res),
                             "relative_to_rigid": value(res) / value(rigid) - 1.0})
    ratios = {}
    for K in Ks:
        m, s = (next(r for r in rows if r["stiffness"] == K and r["coordinates"] == c) for c in ("motor", "spring"))
        ratios[f"{K:g}"] = {"iterations": m["iterations"] / s["iterations"], "wall": m["wall_s"] / s["wall_s"]}
    key = "tf_s" if timed else "dlcc_kg"
    out = {"N": args.N, "repeat": args.repeat, "problem": args.problem, "payload_kg": args.payload if timed else None,
           f"rigid_{key}": value(rigid), "rows": rows, "motor_over_spring": ratios}
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        name = f"minimum time at {args.payload:g} kg" if timed else "DLCC"
        print(f"rigid {name} {value(rigid):.4f} {unit} (N = {args.N}, tension required)")
        print(f"{'K':>8} {'coordinates':<11} {'status':<12} {'iter':>5} {'wall [s]':>9} {key:>9} {'vs rigid':>9}")
        for r in rows:
            print(f"{r['stiffness']:>8g} {r['coordinates']:<11} {r['status']:<12} {r['iterations']:>5} "
                  f"{r['wall_s']:>9.1f} {r[key]:>9.4f} {100 * r['relative_to_rigid']:>+8.3f}%")
        for K, q in ratios.items():
            print(f"K = {K}: motor / spring {q['iterations']:.1f}x the iterations, {q['wall']:.1f}x the time")
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_spring.py", main))
