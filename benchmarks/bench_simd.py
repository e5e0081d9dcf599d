"""The Hamiltonians evaluated four nodes at once (codegen/simd.py) against node by node, side by side.

Two measurements, each with ``CABLE_ROBOT_SIMD=on`` (the default: the vectorised library) and
``off`` (the CasADi externals of the scalar code), alternated ``--repeat`` times:

- ``evaluation``: in this process, the right-hand side and the Jacobian of the flexible
  (K = 20 N m/rad) `rest` Hamiltonian at the 2 x 2,529 nodes and midpoints of the converged
  13 kg path, through :class:`cable_robot.solvers.evaluator.MeshEvaluator` as the solver calls
  them [us per node], and whether both give the same bits;
- ``solve``: in fresh child processes, the 13 kg K = 20 `rest` TPBVP from the rigid seed (the
  paper's path): the wall time, the node evaluations and a digest of every result array.

    python -P benchmarks/bench_simd.py [--repeat 3] [--json]

A first run compiles both libraries (about a minute).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

from cable_robot.app.argtypes import int_at_least

#: What a child runs: the 13 kg path, then one JSON line.
CHILD = r"""
import hashlib, json, time
import numpy as np
import cable_robot
from cable_robot.solvers.tpbvp import TPBVPSolver
from threadpoolctl import threadpool_limits
solver = TPBVPSolver(cable_robot.load_robot(), "flexible")
with threadpool_limits(1):
    t0 = time.perf_counter()
    res = solver.solve(13.0, 20.0)
    wall = time.perf_counter() - t0
h = hashlib.sha256()
for a in (res.t, res.x, res.psi, res.tau):
    h.update(np.ascontiguousarray(a, dtype=float).tobytes())
print(json.dumps({"wall_s": wall, "status": res.status.name, "nodes": int(res.t.size),
                  "node_evaluations": int(res.stats["node_evaluations"]), "digest": h.hexdigest(),
                  "vectorized": bool(solver.evaluator._kernels)}))
"""

MODES = ("on", "off")


def _child(mode: str) -> dict:
    env = dict(os.environ, CABLE_ROBOT_SIMD=mode, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-P", "-c", CHILD], env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"the SIMD={mode} child failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _evaluation(repeat: int, say) -> dict:
    """Per-node times of the mapped evaluations, both libraries in this process."""
    import numpy as np
    from threadpoolctl import threadpool_limits

    import cable_robot
    from cable_robot.solvers.evaluator import MeshEvaluator
    from cable_robot.solvers.tpbvp import TPBVPSolver

    robot = cable_robot.load_robot()
    solver = TPBVPSolver(robot, "flexible")
    res = solver.solve(13.0, 20.0)
    _, _, params = robot.boundary_states("flexible", 13.0, 20.0)
    p = solver._params(params, 1.0, 0.0)
    y = np.vstack([res.x, res.psi])
    y = np.hstack([y, 0.5 * (y[:, 1:] + y[:, :-1])])  # the nodes and the midpoints, as a Newton matrix needs
    evaluators = {}
    for mode in MODES:
        os.environ["CABLE_ROBOT_SIMD"] = mode
        evaluators[mode] = MeshEvaluator(solver.system, "c")
    os.environ.pop("CABLE_ROBOT_SIMD", None)
    times: dict[str, dict[str, list[float]]] = {m: {"rhs": [], "jac": []} for m in MODES}
    values = {}
    with threadpool_limits(1):
        for k in range(repeat):
            for mode in (MODES if k % 2 == 0 else MODES[::-1]):
                ev = evaluators[mode]
                for which, f in (("rhs", ev.fun), ("jac", ev.fun_jac)):
                    t0 = time.perf_counter()
                    out = f(None, y, p)
                    times[mode][which].append((time.perf_counter() - t0) / y.shape[1] * 1e6)
                    values[(mode, which)] = np.array(out)
    rows = {m: {f"{w}_us_per_node": statistics.median(v) for w, v in t.items()} for m, t in times.items()}
    for m in MODES:
        rows[m]["vectorized"] = bool(evaluators[m]._kernels)
    identical = all(np.array_equal(values[("on", w)], values[("off", w)]) for w in ("rhs", "jac"))
    say(f"evaluation at {y.shape[1]} nodes: " + ", ".join(
        f"{m}: rhs {r['rhs_us_per_node']:.2f} us, jac {r['jac_us_per_node']:.2f} us" for m, r in rows.items()))
    return {"nodes": int(y.shape[1]), "modes": rows, "identical": identical,
            "ratio_rhs": rows["on"]["rhs_us_per_node"] / rows["off"]["rhs_us_per_node"],
            "ratio_jac": rows["on"]["jac_us_per_node"] / rows["off"]["jac_us_per_node"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int_at_least(1, "runs"), default=3, help="alternated runs of each mode (default 3)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args(argv)
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    evaluation = _evaluation(args.repeat, say)
    runs: dict[str, list[dict]] = {m: [] for m in MODES}
    for k in range(args.repeat):
        for mode in (MODES if k % 2 == 0 else MODES[::-1]):
            r = _child(mode)
            runs[mode].append(r)
            say(f"solve {k + 1} SIMD {mode}: {r['wall_s']:.2f} s ({r['status']}, {r['nodes']} nodes)")
    solve = {m: {"wall_s": statistics.median(r["wall_s"] for r in rs), "wall_s_runs": [r["wall_s"] for r in rs],
                 "node_evaluations": rs[0]["node_evaluations"], "status": rs[0]["status"],
                 "vectorized": rs[0]["vectorized"]} for m, rs in runs.items()}
    digests = {(r["digest"], r["node_evaluations"]) for rs in runs.values() for r in rs}
    out = {"evaluation": evaluation, "solve": solve, "ratio_solve": solve["on"]["wall_s"] / solve["off"]["wall_s"],
           "identical_results": len(digests) == 1 and evaluation["identical"]}
    if args.json:
        print(json.dumps(out))
    else:
        e = evaluation
        print(f"evaluation ({e['nodes']} nodes): rhs {e['modes']['on']['rhs_us_per_node']:.2f} against "
              f"{e['modes']['off']['rhs_us_per_node']:.2f} us per node ({e['ratio_rhs']:.2f}x), jac "
              f"{e['modes']['on']['jac_us_per_node']:.2f} against {e['modes']['off']['jac_us_per_node']:.2f} us "
              f"({e['ratio_jac']:.2f}x)")
        print(f"13 kg solve: {solve['on']['wall_s']:.2f} s against {solve['off']['wall_s']:.2f} s "
              f"({out['ratio_solve']:.2f}x); identical results: {out['identical_results']}")
    return 0 if out["identical_results"] else 1


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    sys.exit(run_script("bench_simd.py", main))
