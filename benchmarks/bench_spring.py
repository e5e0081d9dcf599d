"""A stiff drive's direct NLP in motor coordinates against spring coordinates, side by side.

For each stiffness K, the flexible `rest` max-payload NLP (tension bounds on, N intervals,
the graded grid of a stiff drive) is solved with ``coordinates="motor"`` (the model's states,
with the motor angle and speed) and ``coordinates="spring"`` (the spring torque and its
scaled rate, docs/model.md §4.2), alternated ``--repeat`` times in one process, and once
for the rigid model, the K -> infinity limit. It reports per K and coordinates IPOPT's
status and iterations, the wall time (median), the DLCC, and its distance from the rigid
DLCC; and the ratios motor / spring of the iterations and the times.

    python -P benchmarks/bench_spring.py [--stiffness 200,1000,10000] [--N 40] [--repeat 1] [--json]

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
    with threadpool_limits(1):
        t0 = time.perf_counter()
        rigid = solve_direct(robot, "rigid", problem="max_payload", N=args.N, require_tension=True)
        say(f"rigid: {rigid.payload:.4f} kg ({rigid.status.name}, {time.perf_counter() - t0:.1f} s)")
        for K in Ks:
            walls: dict[str, list[float]] = {"motor": [], "spring": []}
            last = {}
            solve_direct(robot, "flexible", problem="max_payload", stiffness=K, N=4, require_tension=True,
                         coordinates="spring", ipopt_options={"max_iter": 1})  # compiles/loads the code first
            for _ in range(args.repeat):
                for coords in ("motor", "spring"):
                    t0 = time.perf_counter()
                    res = solve_direct(robot, "flexible", problem="max_payload", stiffness=K, N=args.N,
                                       require_tension=True, coordinates=coords)
                    walls[coords].append(time.perf_counter() - t0)
                    last[coords] = res
                    say(f"K = {K:g}, {coords}: {res.payload:.4f} kg ({res.status.name}, "
                        f"{res.stats['iterations']} iterations, {walls[coords][-1]:.1f} s)")
            for coords, res in last.items():
                rows.append({"stiffness": K, "coordinates": coords, "status": res.status.name,
                             "success": bool(res.success), "iterations": int(res.stats["iterations"]),
                             "intervals": int(res.stats["intervals"]), "wall_s": statistics.median(walls[coords]),
                             "wall_s_runs": walls[coords], "dlcc_kg": float(res.payload),
                             "relative_to_rigid": float(res.payload) / float(rigid.payload) - 1.0})
    ratios = {}
    for K in Ks:
        m, s = (next(r for r in rows if r["stiffness"] == K and r["coordinates"] == c) for c in ("motor", "spring"))
        ratios[f"{K:g}"] = {"iterations": m["iterations"] / s["iterations"], "wall": m["wall_s"] / s["wall_s"]}
    out = {"N": args.N, "repeat": args.repeat, "rigid_dlcc_kg": float(rigid.payload), "rows": rows,
           "motor_over_spring": ratios}
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        print(f"rigid DLCC {rigid.payload:.4f} kg (N = {args.N}, tension required)")
        print(f"{'K':>8} {'coordinates':<11} {'status':<12} {'iter':>5} {'wall [s]':>9} {'DLCC':>9} {'vs rigid':>9}")
        for r in rows:
            print(f"{r['stiffness']:>8g} {r['coordinates']:<11} {r['status']:<12} {r['iterations']:>5} "
                  f"{r['wall_s']:>9.1f} {r['dlcc_kg']:>9.4f} {100 * r['relative_to_rigid']:>+8.3f}%")
        for K, q in ratios.items():
            print(f"K = {K}: motor / spring {q['iterations']:.1f}x the iterations, {q['wall']:.1f}x the time")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
