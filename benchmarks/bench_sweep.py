"""Wall time of one 8-point sweep on a local Dask cluster of 1 worker against 2 workers.

Run with the package installed: ``python benchmarks/bench_sweep.py [--json]``. The points
are the bundled robot's rigid model at four durations (``--tf``), `rest` and `hold`, with
the coarse settings of the sweep tests (``--tol 1 --intervals 16``, a 200k-evaluation work
cap), so that the run takes minutes, not hours. Both runs compute the same points in
memory (no output directory), one after the other in this process, each on a cluster of
its own whose start-up and robot loading are included. It prints both wall times, the
ratio and the largest difference between the two runs' DLCC values (0 when the work is
split without changing any result).
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv=None) -> int:
    from cable_robot.app.robot_spec import RobotSpec
    from cable_robot.app.sweep.run import run_sweep
    from cable_robot.app.sweep.points import grid, parse_durations
    from cable_robot.app.sweep.worker import SweepSettings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tf", default="1,1.25,1.5,2", help="durations [s] (with rest and hold: 2 points each)")
    ap.add_argument("--tol", type=float, default=1.0)
    ap.add_argument("--intervals", type=int, default=16)
    ap.add_argument("--max-evaluations", type=int, default=200_000)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    points = grid([RobotSpec.read()], (None,), parse_durations(args.tf), ("rest", "hold"))
    settings = SweepSettings(tol=args.tol, intervals=args.intervals, max_evaluations=args.max_evaluations)
    runs = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        res = run_sweep(points, settings=settings, workers=workers,
                        say=lambda m: print(m, file=sys.stderr, flush=True))
        wall = time.perf_counter() - t0
        rows = {r["key"]: r for r in res.table.to_pylist()}
        runs[workers] = {"wall_s": wall, "failed": res.failed, "rows": rows}
        print(f"{workers} worker(s): {len(points)} points in {wall:.1f} s", file=sys.stderr, flush=True)
    diffs = [abs((runs[1]["rows"][k][c] or 0.0) - (runs[2]["rows"][k][c] or 0.0))
             for k in runs[1]["rows"] for c in ("indirect_kg", "direct_kg")]
    out = {"points": len(points), "wall_1_worker_s": runs[1]["wall_s"], "wall_2_workers_s": runs[2]["wall_s"],
           "speedup": runs[1]["wall_s"] / runs[2]["wall_s"], "failed": [runs[1]["failed"], runs[2]["failed"]],
           "max_dlcc_difference_kg": max(diffs),
           "sum_point_wall_s": [sum(r["wall_s"] or 0.0 for r in runs[w]["rows"].values()) for w in (1, 2)]}
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        print(f"8-point sweep: 1 worker {out['wall_1_worker_s']:.1f} s, 2 workers {out['wall_2_workers_s']:.1f} s, "
              f"speedup {out['speedup']:.2f}x; largest DLCC difference {out['max_dlcc_difference_kg']:.3g} kg")
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_sweep.py", main))
