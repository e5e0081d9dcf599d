"""The 6 x 6 solve of the platform accelerations: LDL^T against CasADi's QR-based ``solve``.

Run with the package installed: ``python benchmarks/bench_solve6.py [--kinds rigid,flexible]
[--nodes 2000] [--repeat 20] [--json]``. The drive models solve (D + J^T M J) Xdd = b by
:func:`cable_robot.drives.spd_solve`, an unpivoted LDL^T (the matrix is symmetric
positive definite). Here the same `rest` Hamiltonians of the bundled robot (the parametric
ones the solver uses) are built twice, once with ``spd_solve`` and once with
``casadi.solve`` in its place, one after the other in this process, and for each:

- ``rhs_instructions``, ``jac_instructions``: SX instructions of the right-hand side and
  of its Jacobian (the code the compiler gets grows with them);
- ``compile_s``: the -O1 compile wall time, in a fresh temporary cache;
- ``rhs_ms``, ``jac_ms``: one call mapped over ``--nodes`` nodes (minimum of ``--repeat``,
  the two variants' calls alternated);
- ``max_rel_difference``: the largest difference of the two variants' rhs and Jacobian
  values on the same inputs, relative to the largest value.

The ratios are QR / LDL^T. The machine's other load moves the seconds; compare the
variants of one run.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _variant(kind: str, qr: bool, nodes: int, tmp: Path) -> dict:
    """Build and compile one variant; its mapped functions and inputs for the timing."""
    import casadi as ca

    import cable_robot
    from cable_robot import drives
    from cable_robot.codegen.hamiltonian_c import compile_functions
    from cable_robot.solvers.hamiltonian import build_hamiltonian

    real = drives.spd_solve
    if qr:
        drives.spd_solve = lambda A, b: ca.solve(A, b)
    try:
        robot = cable_robot.load_robot(progress=lambda m: None)  # a fresh robot: models built anew
        system = build_hamiltonian(robot.parametric_drive_model(kind))
    finally:
        drives.spd_solve = real
    t0 = time.perf_counter()
    rhs, jac = compile_functions([system.rhs, system.jac], f"bench_{kind}_{'qr' if qr else 'ldl'}", cache=tmp,
                                 progress=lambda m: None)
    compile_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    y = rng.normal(scale=0.01, size=(system.ny, nodes))
    y[:6] += np.array(robot.task.x0)[:, None]
    _, _, params = robot.boundary_states(kind, 13.0, 20.0)
    p = system.layout.pack(**params, theta=robot.theta())
    maps = {name: f.map(f"{f.name()}_map", "serial", nodes, [1], []) for name, f in (("rhs", rhs), ("jac", jac))}
    return {"info": {"rhs_instructions": system.rhs.n_instructions(), "jac_instructions": system.jac.n_instructions(),
                     "compile_s": compile_s},
            "maps": maps, "y": y, "p": p}


def _time(variants: dict, repeat: int) -> None:
    """Time the mapped calls, the variants alternated call by call so that drift cancels."""
    times = {(v, name): [] for v in variants for name in ("rhs", "jac")}
    for _ in range(repeat):
        for v, var in variants.items():
            for name, fm in var["maps"].items():
                t = time.perf_counter()
                fm(var["y"], var["p"])
                times[(v, name)].append(time.perf_counter() - t)
    for (v, name), ts in times.items():
        variants[v]["info"][f"{name}_ms"] = 1e3 * min(ts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default="rigid,flexible", help="drive models, comma-separated")
    ap.add_argument("--nodes", type=int, default=2000, help="mesh nodes of one mapped evaluation")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    bad = [k for k in kinds if k not in ("rigid", "flexible")]
    if bad or args.nodes < 1 or args.repeat < 1:
        ap.error(f"--kinds takes rigid and flexible, --nodes and --repeat >= 1 (got {args.kinds!r}, "
                 f"{args.nodes}, {args.repeat})")
    res: dict = {"nodes": args.nodes}
    for kind in kinds:
        with tempfile.TemporaryDirectory(prefix="bench-solve6-") as tmp:
            variants = {v: _variant(kind, v == "qr", args.nodes, Path(tmp)) for v in ("ldl", "qr")}
            _time(variants, args.repeat)
            values = {v: {name: np.array(fm(var["y"], var["p"])) for name, fm in var["maps"].items()}
                      for v, var in variants.items()}
        diff = max(float(np.max(np.abs(values["ldl"][k] - values["qr"][k])) / np.max(np.abs(values["qr"][k])))
                   for k in ("rhs", "jac"))
        ldl, qr = variants["ldl"]["info"], variants["qr"]["info"]
        res[kind] = {"ldl": ldl, "qr": qr, "max_rel_difference": diff,
                     "qr_over_ldl": {k: qr[k] / ldl[k] for k in ldl if ldl[k] > 0}}
        print(f"{kind}: {res[kind]}", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(res, allow_nan=False))
    else:
        for kind in kinds:
            r = res[kind]
            print(f"{kind:8s} " + ", ".join(f"{k} {v:.2f}x" for k, v in r["qr_over_ldl"].items())
                  + f" (QR / LDL^T); max rel difference {r['max_rel_difference']:.1e}")
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_solve6.py", main))
