"""Time one evaluation of the flexible state equation and of its Jacobian w.r.t. x.

Usage (from the repository root)::

    python benchmarks/bench_model.py            # table
    python benchmarks/bench_model.py --json     # one JSON object

Compares, on the default robot (docs/model.md section 7), the CasADi SX virtual machine
(called with NumPy arrays, with prebuilt DM arguments, and through
``Function.buffer()`` which skips argument conversion) with the NumPy/Pinocchio
reference of :mod:`cable_robot.reference` (docs/model.md section 2, paper Eqs. 5-9). The
reference has no analytic Jacobian, so its Jacobian is central differences,
2 x 24 evaluations of the state equation. Before timing, both must give the same xdot
(to 1e-9, scaled by max(1, |xdot|)) and a consistent Jacobian.

Each entry is timed with :mod:`timeit` (``repeat`` runs of an auto-ranged number of
calls); the table shows the minimum and the median time per call in microseconds and
the ratio reference / this implementation of the minima.

Then (unless ``--no-generated``) the flexible `rest` Hamiltonian as generated C, once
specialised to the robot and once parametric (the robot's numbers as runtime inputs, one
library per topology), mapped over 2000 nodes: the times per call and their ratio.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
import timeit

import cable_robot  # installed: pip install .

import casadi as ca
import numpy as np

from cable_robot.reference import NumericReference

FD_STEP = 1e-5


def _state(robot, payload: float, stiffness: float, seed: int = 0):
    """A generic flexible state near the task start: moving platform, springs near equilibrium."""
    rng = np.random.default_rng(seed)
    x0, _, p = robot.boundary_states("flexible", payload, stiffness)
    n = robot.n
    x = x0.copy()
    x[:6] += rng.uniform(-0.05, 0.05, 6)
    x[6:12] = rng.uniform(-1.0, 1.0, 6)
    x[12:12 + n] += rng.normal(0.0, 0.02, n)
    x[12 + n:] = rng.uniform(-1.0, 1.0, n)
    tau = robot.holding_torques(robot.task.x0, payload)
    return x, tau, p


def _time(fn, repeat: int) -> dict:
    timer = timeit.Timer(fn)
    number, _ = timer.autorange()
    runs = [t / number * 1e6 for t in timer.repeat(repeat=repeat, number=number)]
    return {"min_us": min(runs), "median_us": statistics.median(runs), "number": number, "repeat": repeat}


def run(repeat: int = 7, payload: float = 13.0, stiffness: float = 20.0) -> dict:
    """Check agreement, then time the CasADi and reference evaluations.

    Returns:
        ``{"robot", "state", "versions", "ode": {...}, "jacobian": {...}, "ratios": {...}}``
        with times in microseconds per call.
    """
    robot = cable_robot.load_robot()
    model = robot.drive_model("flexible")
    ref = NumericReference(robot)
    x, tau, p = _state(robot, payload, stiffness)
    rest = (tau, p["m_p"], p["K"], p["beta0"], p["q0"])
    nx = model.nx

    # CasADi: the SX Function and its x-Jacobian as another SX Function
    ode = model.ode
    syms = [ca.SX.sym(name, ode.size_in(i)) for i, name in enumerate(ode.name_in())]
    jac_sparse = ca.jacobian(ode(*syms), syms[0])
    # dense output, like the reference's finite differences (a buffer writes nonzeros only)
    jac = ca.Function("flexible_ode_jac_x", syms, [ca.densify(jac_sparse)])
    args_np = (x, *rest)
    args_dm = [ca.DM(np.asarray(a, dtype=float)) for a in args_np]

    def buffered(fun, args, out_shape):
        buf, evaluate = fun.buffer()
        ins = [np.ascontiguousarray(np.asarray(a, dtype=float).ravel()) for a in args]
        out = np.zeros(out_shape, order="F")  # CasADi stores column-major
        for i, a in enumerate(ins):
            buf.set_arg(i, memoryview(a))
        buf.set_res(0, memoryview(out.reshape(-1, order="F")))
        return evaluate, out, (buf, ins)  # keep buf and inputs alive

    ode_eval, ode_out, _keep1 = buffered(ode, args_np, (nx,))
    jac_eval, jac_out, _keep2 = buffered(jac, args_np, (nx, nx))

    def ref_ode(z=x):
        return ref.flexible_ode(z, *rest)

    def ref_jac():
        cols = np.empty((nx, nx))
        for k in range(nx):
            e = np.zeros(nx)
            e[k] = FD_STEP
            cols[:, k] = (ref_ode(x + e) - ref_ode(x - e)) / (2 * FD_STEP)
        return cols

    # ---- agreement before timing --------------------------------------------------------
    xd_ca = ode(*args_np).full().ravel()
    xd_ref = ref_ode()
    ode_eval()
    scaled = np.abs(xd_ca - xd_ref) / np.maximum(1.0, np.abs(xd_ref))
    assert scaled.max() <= 1e-9, f"CasADi and reference xdot differ: scaled error {scaled.max():.3e}"
    assert np.array_equal(ode_out, xd_ca), "buffered CasADi call differs from the plain call"
    J_ca = jac(*args_np).full()
    J_ref = ref_jac()
    jac_eval()
    assert np.array_equal(jac_out, J_ca), "buffered CasADi Jacobian differs from the plain call"
    # central differences with h = 1e-5: error ~ h^2 f''' + eps f / h, about 1e-9 of a row's scale
    row = np.maximum(1.0, np.abs(J_ca).max(axis=1))[:, None]
    jac_err = float(np.max(np.abs(J_ca - J_ref) / row))
    assert jac_err <= 1e-6, f"CasADi Jacobian and reference differences differ: {jac_err:.3e}"

    # ---- timing ---------------------------------------------------------------------------
    times = {
        "ode": {
            "casadi_numpy": _time(lambda: ode(*args_np), repeat),
            "casadi_dm": _time(lambda: ode(*args_dm), repeat),
            "casadi_buffer": _time(ode_eval, repeat),
            "reference": _time(ref_ode, repeat),
        },
        "jacobian": {
            "casadi_numpy": _time(lambda: jac(*args_np), repeat),
            "casadi_dm": _time(lambda: jac(*args_dm), repeat),
            "casadi_buffer": _time(jac_eval, repeat),
            "reference_fd": _time(ref_jac, repeat),
        },
    }
    ratios = {}
    for what, ref_key in (("ode", "reference"), ("jacobian", "reference_fd")):
        ref_t = times[what][ref_key]["min_us"]
        ratios[what] = {k: ref_t / v["min_us"] for k, v in times[what].items() if k != ref_key}
    return {
        "robot": robot.name,
        "state": {"nx": nx, "payload_kg": float(payload), "stiffness_Nm_per_rad": float(stiffness),
                  "x": x.tolist(), "tau": np.asarray(tau).tolist()},
        "checks": {"xdot_max_scaled_error": float(scaled.max()), "jacobian_max_row_scaled_error": jac_err},
        "fd_step": FD_STEP,
        "reference_fd_evaluations": 2 * nx,
        "casadi_sx_instructions": {"ode": ode.n_instructions(), "jacobian": jac.n_instructions()},
        "jacobian_structural_nonzeros": int(jac_sparse.nnz()),
        "versions": {"python": platform.python_version(), "casadi": ca.__version__, "numpy": np.__version__,
                     "pinocchio": __import__("pinocchio").__version__},
        "times_us": times,
        "ratios_reference_over": ratios,
    }


def generated_c(robot, payload: float, stiffness: float, nodes: int = 2000, repeat: int = 7) -> dict:
    """The flexible `rest` Hamiltonian as generated C: specialised to the robot (its numbers
    folded into the code) against parametric (the numbers in p, one library per topology).

    Both are compiled (or found in the cache) at the default flags, mapped over ``nodes``
    mesh nodes, and timed call by call, the two builds alternated (``2 repeat`` calls
    each, the minimum kept). Their outputs must agree to 1e-9 (scaled).
    """
    from cable_robot.codegen.hamiltonian_c import compile_functions
    from cable_robot.solvers.hamiltonian import build_hamiltonian

    rng = np.random.default_rng(0)
    out = {}
    values = {}
    calls = {}
    for label, model in (("specialised", robot.drive_model("flexible")),
                         ("parametric", robot.parametric_drive_model("flexible"))):
        system = build_hamiltonian(model)
        rhs, jac = compile_functions([system.rhs, system.jac], f"bench_model_{label}",
                                     progress=lambda m: print(m, file=sys.stderr))
        y = rng.normal(scale=0.01, size=(system.ny, nodes)) if not values else values["y"]
        if not values:
            y[:6] += np.array(robot.task.x0)[:, None]
            values["y"] = y
        theta = robot.theta() if model.n_theta else None
        p = system.layout.pack(**robot.flexible_parameters(payload, stiffness), theta=theta)
        for name, f in (("rhs", rhs), ("jac", jac)):
            fm = f.map(f"{f.name()}_map", "serial", nodes, [1], [])
            values.setdefault(name, []).append(np.asarray(fm(y, p)))
            calls[(label, name)] = (fm, y, p)
    # the two builds' calls alternated, so that the machine's drift hits both alike
    times: dict = {key: [] for key in calls}
    for _ in range(2 * repeat):
        for key, (fm, y, p) in calls.items():
            t = time.perf_counter()
            fm(y, p)
            times[key].append(time.perf_counter() - t)
    for (label, name), ts in times.items():
        out.setdefault(label, {})[f"{name}_ms"] = 1e3 * min(ts)
    for name in ("rhs", "jac"):
        a, b = values[name]
        err = float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(a))))
        assert err <= 1e-9, f"specialised and parametric {name} differ: scaled error {err:.3e}"
    out["nodes"] = nodes
    out["ratio_parametric_over_specialised"] = {k: out["parametric"][k] / out["specialised"][k]
                                                for k in ("rhs_ms", "jac_ms")}
    return out


def _table(res: dict) -> str:
    lines = [f"flexible model of {res['robot']}: nx = {res['state']['nx']}, m_p = {res['state']['payload_kg']} kg, "
             f"K = {res['state']['stiffness_Nm_per_rad']} N m/rad",
             f"xdot agreement (scaled): {res['checks']['xdot_max_scaled_error']:.1e}; Jacobian vs "
             f"central differences (h = {res['fd_step']:g}, row-scaled): "
             f"{res['checks']['jacobian_max_row_scaled_error']:.1e}",
             "",
             f"{'quantity':<10} {'implementation':<34} {'min [us]':>10} {'median [us]':>12} {'ref/this':>9}"]
    labels = {"casadi_numpy": "CasADi SX VM, numpy args",
              "casadi_dm": "CasADi SX VM, DM args",
              "casadi_buffer": "CasADi SX VM, Function.buffer()",
              "reference": "NumPy/Pinocchio reference",
              "reference_fd": f"reference, central FD ({res['reference_fd_evaluations']} evals)"}
    for what in ("ode", "jacobian"):
        for key, t in res["times_us"][what].items():
            ratio = res["ratios_reference_over"][what].get(key)
            rtxt = f"{ratio:9.1f}" if ratio is not None else f"{'1.0':>9}"
            lines.append(f"{what:<10} {labels[key]:<34} {t['min_us']:10.2f} {t['median_us']:12.2f} {rtxt}")
    v = res["versions"]
    lines.append("")
    lines.append(f"python {v['python']}, casadi {v['casadi']}, numpy {v['numpy']}, pinocchio {v['pinocchio']}; "
                 f"SX instructions: ode {res['casadi_sx_instructions']['ode']}, "
                 f"jacobian {res['casadi_sx_instructions']['jacobian']}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    parser.add_argument("--repeat", type=int, default=7, help="timeit repeats per entry (default 7)")
    parser.add_argument("--payload", type=float, default=13.0, help="payload m_p [kg] (default 13)")
    parser.add_argument("--stiffness", type=float, default=20.0, help="stiffness K [N m/rad] (default 20)")
    parser.add_argument("--no-generated", action="store_true",
                        help="skip the generated-C comparison (specialised vs parametric; compiles twice "
                             "on a cold cache)")
    args = parser.parse_args(argv)
    res = run(repeat=args.repeat, payload=args.payload, stiffness=args.stiffness)
    if not args.no_generated:
        res["generated_c"] = generated_c(cable_robot.load_robot(progress=lambda m: None), args.payload,
                                         args.stiffness)
    text = _table(res)
    if "generated_c" in res:
        g = res["generated_c"]
        text += (f"\n\ngenerated C, flexible rest Hamiltonian over {g['nodes']} nodes: specialised rhs "
                 f"{g['specialised']['rhs_ms']:.2f} ms, jac {g['specialised']['jac_ms']:.1f} ms; parametric rhs "
                 f"{g['parametric']['rhs_ms']:.2f} ms, jac {g['parametric']['jac_ms']:.1f} ms; parametric / "
                 f"specialised: rhs {g['ratio_parametric_over_specialised']['rhs_ms']:.2f}x, jac "
                 f"{g['ratio_parametric_over_specialised']['jac_ms']:.2f}x")
    print(json.dumps(res) if args.json else text)
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_model.py", main))
