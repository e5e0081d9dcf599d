"""The open-loop replay (Eq. 18): mesh-aligned Dormand-Prince in CasADi against solve_ivp's DOP853.

Run with the package installed: ``python benchmarks/bench_replay.py [--repeat 3] [--json]``.
Every TPBVP try and every direct solve replays its torques open loop to certify Eq. 18
(:func:`cable_robot.solvers.replay.replay`). This solves three paths of the bundled robot
at 13 kg (rigid `rest`, rigid `hold`, flexible K = 20 N m/rad `rest`) and replays each:

- ``new``: :func:`~cable_robot.solvers.replay.replay`, Dormand-Prince 5(4) with whole
  substeps per mesh interval, one CasADi ``mapaccum`` call per pass, local tolerance 1e-7;
- ``old``: the replay this replaced, ``solve_ivp(method="DOP853", rtol=1e-10, atol=1e-10)``
  with the torque interpolant called from Python, stepping across the mesh nodes;
- ``reference``: DOP853 at rtol = atol = 1e-12 run interval by interval (never across a
  node where the torque's slope jumps), once, untimed.

It prints, per path: the wall time of each (minimum of ``--repeat``, the two calls
alternated), ``old_over_new``, the right-hand-side evaluations, and each one's largest
terminal-state distance from the reference. Compare the two of one run; the machine's
other load moves the seconds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def _old(model, x0, params, t, tau, tau_mid):
    from cable_robot.solvers.replay import TorqueInterpolant
    from cable_robot.solvers.simulate import simulate

    torque = TorqueInterpolant(t, tau, tau_mid)
    return simulate(model, np.asarray(x0, float)[:model.nx], lambda s, x: torque(s), params, (t[0], t[-1]),
                    method="DOP853", rtol=1e-10, atol=1e-10)


def _reference(model, x0, params, t, tau, tau_mid) -> np.ndarray:
    from scipy.integrate import solve_ivp

    from cable_robot.solvers.replay import TorqueInterpolant

    torque = TorqueInterpolant(t, tau, tau_mid)
    p = [np.asarray(params[k], float) for k in ("m_p", "K", "beta0", "q0")]
    x = np.asarray(x0, float)[:model.nx]
    for a, b in zip(t[:-1], t[1:]):
        sol = solve_ivp(lambda s, y: np.asarray(model.ode(y, torque(min(s, b - 1e-15)), *p)).ravel(), (a, b), x,
                        method="DOP853", rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
    return x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed calls of each replay (their minimum is kept)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat must be >= 1, got {args.repeat}")
    import cable_robot
    from cable_robot.solvers.replay import replay
    from cable_robot.solvers.tpbvp import TPBVPSolver

    robot = cable_robot.load_robot(progress=lambda m: None)
    rigid, flexible = TPBVPSolver(robot, "rigid"), TPBVPSolver(robot, "flexible")
    rest = rigid.solve(13.0)
    paths = {"rigid_rest": (rigid, rest), "rigid_hold": (rigid, rigid.solve(13.0, None, "hold", guess=rest)),
             "flexible_K20_rest": (flexible, flexible.solve(13.0, 20.0, guess=rest))}
    res: dict = {}
    for name, (solver, path) in paths.items():
        K = robot.drives.array("stiffness") if path.stiffness is None else path.stiffness
        x0, _, params = robot.boundary_states(path.model, path.payload, K)
        args_ = (solver.model, x0, params, path.t, path.tau, path.tau_mid)
        ref = _reference(*args_)
        best = {"new": np.inf, "old": np.inf}
        out = {}
        for _ in range(args.repeat):
            for way, fun in (("new", replay), ("old", _old)):
                t0 = time.perf_counter()
                out[way] = fun(*args_)
                best[way] = min(best[way], time.perf_counter() - t0)
        res[name] = {"nodes": int(path.t.size), "old_over_new": best["old"] / best["new"],
                     **{way: {"wall_s": best[way], "nfev": out[way].nfev, "success": out[way].success,
                              "terminal_error_vs_reference": float(np.max(np.abs(out[way].x[:, -1] - ref)))}
                        for way in ("new", "old")}}
        print(f"{name}: {res[name]}", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps(res, allow_nan=False))
    else:
        for name, r in res.items():
            print(f"{name:18s} {r['nodes']:5d} nodes: new {r['new']['wall_s']:.3f} s, old {r['old']['wall_s']:.3f} s "
                  f"({r['old_over_new']:.1f}x); off the reference: new {r['new']['terminal_error_vs_reference']:.1e}, "
                  f"old {r['old']['terminal_error_vs_reference']:.1e}")
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_replay.py", main))
