"""The direct NLP and the replay with generated C against CasADi's virtual machine, side by side.

For each case (model, boundary, tension bounds on or off), the max-payload NLP at N
intervals is solved from the same 13 kg indirect path with ``backend="c"`` (the compiled
node function and its derivatives, codegen/node_c.py) and ``backend="vm"``, alternated
``--repeat`` times in one process. It reports wall times and their ratio, IPOPT's
iterations, the time IPOPT spent in the constraint Jacobian and the Lagrangian's Hessian,
and the payloads (which must agree). Then the open-loop replay of the 13 kg path, with the
compiled Dormand-Prince step against the virtual machine's.

    python benchmarks/bench_direct.py [--cases rigid:rest:on,flexible:rest:off] [--N 40] [--repeat 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np


def _ipopt_times(fn):
    """Run ``fn`` and return (its result, IPOPT's wall times in jac_g and hess_l) by wrapping Opti.solve."""
    import casadi as ca

    seen = {}
    orig = ca.Opti.solve

    def solve(self):
        sol = orig(self)
        st = sol.stats()
        seen.update(jac_g_s=st.get("t_wall_nlp_jac_g"), hess_l_s=st.get("t_wall_nlp_hess_l"))
        return sol

    ca.Opti.solve = solve
    try:
        return fn(), seen
    finally:
        ca.Opti.solve = orig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="rigid:rest:on,flexible:rest:off,flexible:rest:on,flexible:hold:on",
                    help="kind:boundary:tension, comma-separated")
    ap.add_argument("--stiffness", type=float, default=20.0, help="K of the flexible drives [N m/rad]")
    ap.add_argument("--N", type=int, default=40, help="collocation intervals")
    ap.add_argument("--repeat", type=int, default=3, help="alternated runs of each backend")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args(argv)
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))

    from threadpoolctl import threadpool_limits

    from cable_robot.codegen.loader import load_robot
    from cable_robot.solvers.direct import solve_direct
    from cable_robot.solvers.replay import compiled_step, replay
    from cable_robot.solvers.tpbvp import TPBVPSolver

    robot = load_robot(progress=say)
    K = args.stiffness
    out = {"N": args.N, "stiffness": K, "repeat": args.repeat, "cases": [], "replay": []}
    with threadpool_limits(limits=1):
        paths = {}
        for case in args.cases.split(","):
            kind, boundary, tension = case.split(":")
            if (kind, boundary) not in paths:
                paths[kind, boundary] = TPBVPSolver(robot, kind).solve(13.0, K, boundary)
            guess = paths[kind, boundary]
            kw = dict(problem="max_payload", payload=13.0, stiffness=K, boundary=boundary, N=args.N,
                      guess=guess, require_tension=tension == "on")
            for backend in ("c", "vm"):  # warm up: compile, build the maps
                solve_direct(robot, kind, backend=backend, **kw)
            runs = {"c": [], "vm": []}
            last = {}
            for _ in range(args.repeat):
                for backend in ("c", "vm"):
                    t0 = time.perf_counter()
                    res, ipopt = _ipopt_times(lambda: solve_direct(robot, kind, backend=backend, **kw))
                    runs[backend].append(time.perf_counter() - t0)
                    last[backend] = (res, ipopt)
                    say(f"{case} {backend}: {runs[backend][-1]:.2f} s, {res.payload:.6f} kg, "
                        f"{res.stats['iterations']} iterations")
            row = {"case": case}
            for backend, (res, ipopt) in last.items():
                row[backend] = {"wall_s_median": statistics.median(runs[backend]), "wall_s": runs[backend],
                                "iterations": res.stats["iterations"], "payload_kg": res.payload,
                                "success": res.success, **ipopt}
            row["time_ratio_vm_over_c"] = row["vm"]["wall_s_median"] / row["c"]["wall_s_median"]
            row["payload_difference_kg"] = abs(row["vm"]["payload_kg"] - row["c"]["payload_kg"])
            out["cases"].append(row)
        for (kind, boundary), path in paths.items():
            model = robot.drive_model(kind)
            x0, _, params = robot.boundary_states(kind, 13.0, np.full(robot.n, K))
            step = compiled_step(robot.parametric_drive_model(kind), robot.theta())
            times = {"c": [], "vm": []}
            for _ in range(args.repeat + 1):  # the first of each builds its maps: dropped
                for backend, s in (("c", step), ("vm", None)):
                    t0 = time.perf_counter()
                    rep = replay(model, x0, params, path.t, path.tau, path.tau_mid, step=s)
                    times[backend].append(time.perf_counter() - t0)
            c, vm = (statistics.median(times[b][1:]) for b in ("c", "vm"))
            out["replay"].append({"kind": kind, "boundary": boundary, "substeps": int(rep.t.size - 1),
                                  "c_s": c, "vm_s": vm, "time_ratio_vm_over_c": vm / c})
            say(f"replay {kind} {boundary}: c {c:.3f} s, vm {vm:.3f} s")
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        for row in out["cases"]:
            print(f"{row['case']:<22} c {row['c']['wall_s_median']:6.2f} s  vm {row['vm']['wall_s_median']:6.2f} s  "
                  f"x{row['time_ratio_vm_over_c']:.2f}  payloads {row['c']['payload_kg']:.6f} / "
                  f"{row['vm']['payload_kg']:.6f} kg")
        for row in out["replay"]:
            print(f"replay {row['kind']} {row['boundary']:<5} c {row['c_s']:.3f} s  vm {row['vm_s']:.3f} s  "
                  f"x{row['time_ratio_vm_over_c']:.2f}")
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_direct.py", main))
