"""Compile time against run time of the generated code, per optimisation level.

Run with the package installed: ``python benchmarks/bench_compile.py [--levels O1,default,O2]
[--vectorized] [--no-bridge] [--json]``. A level is an optimisation level (``O2``: the flag ``-O2``),
``default``, the flags the package picks for this CPU for code the solvers spend their time
in (:func:`cable_robot.codegen.hamiltonian_c.default_flags`; the bridge then builds at its own
default), or ``light``, its flags for code they call less (``default_flags(hot=False)``: the
`hold` Hamiltonians and the direct node functions). For each level, in a fresh temporary cache, one after the other in this process:

- the flexible `rest` Hamiltonian of the bundled robot (docs/model.md section 4; the
  parametric one, as the solvers compile it): the compile wall time, and the time of one call
  of its right-hand side and of its Jacobian mapped over ``--nodes`` points of the converged
  13 kg K = 20 path (with the parameters of its solve), called through ``Function.buffer()`` as the solver
  calls them (minimum of ``--repeat`` calls, the levels' calls
  alternated after every build is done, so that drift hits them alike), and the largest
  difference of their values from the -O1 build's on the same inputs
  (``max_abs_difference_vs_O1``; 0 means bit for bit the same numbers). With ``--vectorized``
  the four-node library the solvers load (:mod:`cable_robot.codegen.simd`), called through
  its :class:`~cable_robot.codegen.simd.NodeKernel` s as the mesh evaluator calls them: the
  right-hand side and the Jacobian can respond to a level differently (at -O1 without the
  ``vzeroupper`` pass the vectorised right-hand side ran 6x slower while its Jacobian did
  not);
- the Pinocchio-CasADi bridge (C++): the compile wall time, and the time of one run on the
  bundled URDF (the bridge runs once per URDF, so its speed barely matters).

The ratios are against -O1 (or, without it, the first level). The machine's other load moves the
numbers; compare the levels of one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _hamiltonian(level: str, robot, nodes: int, tmp: Path, vectorized: bool = False) -> dict:
    """Compile the flexible `rest` Hamiltonian at one level; its compile time and its calls
    (mapped Functions, or the vectorised library's kernels)."""
    from cable_robot.codegen import hamiltonian_c
    from cable_robot.solvers.hamiltonian import build_hamiltonian

    system = build_hamiltonian(robot.parametric_drive_model("flexible"))  # as the solvers build it
    old = os.environ.pop("CABLE_ROBOT_CFLAGS", None)
    os.environ["CABLE_ROBOT_CFLAGS"] = " ".join(_flags(level))
    try:
        t0 = time.perf_counter()
        rhs, jac = hamiltonian_c.compile_functions([system.rhs, system.jac], f"bench_{level}", cache=tmp / level,
                                                   progress=lambda m: None, vectorized=vectorized)
        compile_s = time.perf_counter() - t0
    finally:
        if old is None:
            os.environ.pop("CABLE_ROBOT_CFLAGS", None)
        else:
            os.environ["CABLE_ROBOT_CFLAGS"] = old
    y, p = _inputs(robot, nodes)
    if vectorized:
        calls = {name: _kernel_call(k, y, p) for name, k in (("rhs", rhs), ("jac", jac))}
    else:
        calls = {name: _buffered(f.map(f"{f.name()}_map", "serial", nodes, [1], []), y, p)
                 for name, f in (("rhs", rhs), ("jac", jac))}
    return {"compile_s": compile_s, "flags": " ".join(_flags(level)), "calls": calls}


def _kernel_call(kernel, y: np.ndarray, p: np.ndarray):
    """A call of a vectorised kernel on every node, as the mesh evaluator makes it: (trigger,
    the values of the last call, what must stay alive)."""
    last: dict = {}

    def trigger() -> None:
        last["out"] = kernel(y, p)

    return trigger, lambda: np.ravel(last["out"]), (y, p)


_INPUTS: dict = {}


def _inputs(robot, nodes: int):
    """The converged 13 kg K = 20 `rest` path (states and costates at ``nodes`` times) and the
    parameters of its solve: the values the solver evaluates the code at (computed once)."""
    if nodes not in _INPUTS:
        from cable_robot.solvers.tpbvp import TPBVPSolver

        solver = TPBVPSolver(robot, "flexible")
        res = solver.solve(13.0, 20.0)
        if not res.success:
            raise RuntimeError(f"the 13 kg path did not converge: {res.message}")
        t = np.linspace(res.t[0], res.t[-1], nodes)
        y = np.vstack([np.array([np.interp(t, res.t, row) for row in res.x]),
                       np.array([np.interp(t, res.t, row) for row in res.psi])])
        _, _, params = robot.boundary_states("flexible", 13.0, 20.0)
        _INPUTS[nodes] = (y, solver._params(params, 1.0, 0.0))
    return _INPUTS[nodes]


def _flags(level: str) -> tuple[str, ...]:
    """The compiler flags of a level (``default`` and ``light``: the package's own for hot and
    for other code, whatever the environment says)."""
    if level not in ("default", "light"):
        return (f"-{level}",)
    from cable_robot.codegen.hamiltonian_c import default_flags

    saved = os.environ.pop("CABLE_ROBOT_CFLAGS", None)
    try:
        return default_flags(hot=level == "default")
    finally:
        if saved is not None:
            os.environ["CABLE_ROBOT_CFLAGS"] = saved


def _buffered(fm, y: np.ndarray, p: np.ndarray):
    """A call of the mapped Function fm through ``Function.buffer()`` (NumPy arrays bound once,
    no DM conversion, as the solver's evaluator calls it): (trigger, the values of the last
    call, what must stay alive while it is called: the buffer and the inputs)."""
    buf, trigger = fm.buffer()
    args = [np.asfortranarray(y).ravel(order="F").copy(), np.array(p, dtype=float)]
    for k, a in enumerate(args):
        buf.set_arg(k, memoryview(a))
    out = np.zeros(fm.sparsity_out(0).nnz())
    buf.set_res(0, memoryview(out))
    return trigger, lambda: out, (buf, args)


def _time_alternated(builds: dict, repeat: int) -> dict:
    """The calls of every level, alternated call by call (the machine's drift hits all
    alike); the minimum per call [ms] and the values of the first call."""
    times = {(lv, name): [] for lv in builds for name in ("rhs", "jac")}
    calls = {(lv, name): call for lv, b in builds.items() for name, call in b["calls"].items()}
    values = {}
    for (lv, name), (trigger, out, _) in calls.items():
        trigger()
        values.setdefault(lv, {})[name] = np.array(out(), copy=True)
    for _ in range(repeat):
        for key, (trigger, _, _) in calls.items():
            t = time.perf_counter()
            trigger()
            times[key].append(time.perf_counter() - t)
    for (lv, name), ts in times.items():
        builds[lv][f"{name}_ms"] = 1e3 * min(ts)
    return values


def _bridge(level: str, robot) -> dict:
    from cable_robot.codegen.compiler import compile_cached
    from cable_robot.codegen.dynamics import bridge_spec

    spec = bridge_spec() if level in ("default", "light") else dataclasses.replace(bridge_spec(), flags=(f"-{level}", "-w"))
    with tempfile.TemporaryDirectory(prefix="bench-bridge-") as cache:
        t0 = time.perf_counter()
        exe = compile_cached(spec, cache=Path(cache), progress=lambda m: None, check=lambda p: None)
        compile_s = time.perf_counter() - t0
        s, c = robot.structure, robot.config
        frames = [*s.base_anchors, *s.platform_anchors, c.payload_frame, c.platform_frame]
        out = Path(cache) / "model.casadi"
        t0 = time.perf_counter()
        subprocess.run([str(exe), str(c.urdf), str(out), c.base_frame, c.payload_frame, *frames], check=True,
                       capture_output=True)
        run_s = time.perf_counter() - t0
    return {"compile_s": compile_s, "run_s": run_s}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", default="O1,default,O2", help="optimisation levels (or 'default'), comma-separated")
    ap.add_argument("--nodes", type=int, default=2000, help="mesh nodes of one mapped evaluation")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--vectorized", action="store_true",
                    help="the four-node library the solvers load, called through its kernels")
    ap.add_argument("--no-bridge", action="store_true", help="skip the bridge (its compiles take minutes)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    from cable_robot import load_robot

    robot = load_robot(progress=lambda m: print(m, file=sys.stderr))
    levels = [lv.strip().lstrip("-") for lv in args.levels.split(",") if lv.strip()]
    res: dict = {"nodes": args.nodes, "vectorized": args.vectorized, "hamiltonian": {}, "bridge": {}}
    with tempfile.TemporaryDirectory(prefix="bench-compile-") as tmp:
        builds = {}
        for lv in levels:
            builds[lv] = _hamiltonian(lv, robot, args.nodes, Path(tmp), args.vectorized)
            print(f"hamiltonian -{lv}: compiled in {builds[lv]['compile_s']:.1f} s", file=sys.stderr, flush=True)
            if not args.no_bridge:
                res["bridge"][lv] = _bridge(lv, robot)
                print(f"bridge -{lv}: {res['bridge'][lv]}", file=sys.stderr, flush=True)
        values = _time_alternated(builds, args.repeat)
    for lv, b in builds.items():
        res["hamiltonian"][lv] = {k: v for k, v in b.items() if k != "calls"}
    base = "O1" if "O1" in values else levels[0]  # the reference build: -O1, else the first level
    res["reference"] = base
    for lv, v in values.items():  # the same inputs through every build: are the numbers the same?
        res["hamiltonian"][lv][f"max_abs_difference_vs_{base}"] = max(
            float(np.max(np.abs(v[k] - values[base][k]))) for k in v)
    for part in ("hamiltonian", "bridge"):
        ref = res[part].get(base)
        if ref:
            for lv, r in res[part].items():
                r[f"vs_{base}"] = {k: r[k] / ref[k] for k in r if k in ref and isinstance(r[k], float) and ref[k] > 0}
    if args.json:
        print(json.dumps(res, allow_nan=False))
    else:
        for part in ("hamiltonian", "bridge"):
            for lv, r in res[part].items():
                print(f"{part:12s} -{lv}: " + ", ".join(f"{k} {v:.3g}" for k, v in r.items() if isinstance(v, float))
                      + f"  (vs -{base}: " + ", ".join(f"{k} {v:.2f}x" for k, v in r.get(f"vs_{base}", {}).items())
                      + ")")
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_compile.py", main))
