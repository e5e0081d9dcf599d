"""Time one flexible TPBVP: the paper's pipeline, the mapped VM, generated C, the native solver.

Usage (from the repository root)::

    python benchmarks/bench_tpbvp.py            # table (+ profile of (c))
    python benchmarks/bench_tpbvp.py --json     # one JSON object
    python benchmarks/bench_tpbvp.py --quick    # skip the slow way (a)

The problem: the default robot, payload 13 kg, flexible drives with K = 20 N m/rad,
``rest`` boundary conditions, the exact clip of the torques to the motor line (docs/model.md
sections 2-5, paper Eqs. 5-18). Every way starts from the same warm start, built as the
solver builds it: the rigid 13 kg problem is solved with
``TPBVPSolver(robot, "rigid")``, the flexible guess is
``cable_robot.solvers.guesses.flexible_from_rigid(robot, rigid, params)`` re-meshed by
``guesses.coarse``; the parameter vector is ``solver._params(params, 1.0, 0.0)`` (bounds on,
exact clip). Each way then calls ``scipy.integrate.solve_bvp`` directly with the same
``bc``, analytic ``bc_jac``, ``tol``, ``bc_tol`` and ``max_nodes`` (``TPBVPOptions()``):

(a) the paper's pipeline: the symbolic right-hand side evaluated by an interpreter, node
    by node: ``fun`` loops over the mesh nodes in Python and calls ``system.rhs`` (the SX
    Function, CasADi virtual machine) once per node; no ``fun_jac``, so solve_bvp
    estimates the ODE Jacobian by forward differences (ny extra calls of ``fun`` per
    estimate, two estimates per Newton Jacobian: nodes and mid-points);
(b) the CasADi VM mapped over the mesh, with the analytic (AD) Jacobian:
    ``MeshEvaluator(system, "vm").fun / .fun_jac``;
(c) the generated C, mapped, analytic Jacobian: ``MeshEvaluator(system, "c")``;
(c warm) (c) again, started from (c)'s own converged solution re-meshed coarse by
    ``guesses.coarse`` (what a warm-started flexible solve costs, e.g. the next payload
    of a load-capacity sweep). For information also (c warm, full mesh): started from
    (c)'s converged mesh itself.

(d) the native collocation solver (:mod:`cable_robot.solvers.bvp.collocation`, block LU, the
    default back end of the TPBVP) on the generated C, from the same start, with the
    same tol, bc_tol and max_nodes;
(d warm) the native solver at 13 kg started from the converged 12 kg solution, prepared
    as the TPBVP solver prepares a same-model warm start (``guesses.thin`` to
    ``TPBVPOptions.warm_nodes``: 2,549 -> 638 nodes): what one step of a payload search
    costs; run 5 times (the same iterates each time), the median reported with every time.
    For information also (d warm, full mesh): from all of the 12 kg nodes;
(d 20k) the native solver started from (d)'s solution on a uniform 20,000-node mesh
    (node removal off): the memory and time of a solve at that size.

Every way runs with one BLAS thread (``threadpoolctl``), as the solvers do.

Wall clock is :func:`time.perf_counter` around the ``solve_bvp`` call only (compilation,
the rigid solve and the guess are reported separately). Calls are counted by thin
wrappers: ``rhs`` calls / node evaluations of ``fun``, ``jac`` calls of ``fun_jac`` (for
(a): forward-difference Jacobian estimates, counted by wrapping
``scipy.integrate._bvp.estimate_fun_jac`` for the duration of the run; the ``fun`` calls
made inside them are reported as "of which FD"). "eval" is the time spent inside
``fun``/``fun_jac`` (incl. the FD estimates for (a)); the rest of the wall time is
solve_bvp itself (global Jacobian assembly, sparse LU, residuals, re-meshing).

Agreement: all ways must report the same solve_bvp status, and their solutions
interpolated onto a common grid (``sol.sol(t)``, 201 points) must agree with (c):
states to ``X_TOL`` = 1e-3 in the norm max_i max_t |dx_i(t)| / max(1, max_t |x_i(t)|)
(relative, with a unit floor for rows near zero such as angles and speeds); torques
(the optimal control evaluated from the interpolated states and costates) to
``TAU_TOL`` = 1e-2 of max |tau|. solve_bvp's tol = 1e-4 bounds the relative collocation
residual, not the error, and two runs end on different meshes, so differences of a few
1e-4 in x are expected; costates (hence torques) are less accurate than states.

Way (a) is slow (minutes). Before running it the script times one ``fun`` evaluation and
one forward-difference Jacobian estimate on the initial mesh and projects (a)'s total
from (c)'s trace (the node counts of every ``fun``/``fun_jac`` call of (c), plus (c)'s
solve_bvp-internal time). If the projection exceeds 15 minutes (a) is capped at
``--a-time-limit`` (600 s): ``fun`` raises after the limit and (a) is reported as
"> 600 s (timed out)". Otherwise a safety cap of max(1800 s, 3 x projection) applies.
With ``--quick`` (a) is not solved at all: only its projection is reported (marked
"projected"), and the cProfile of (c) and the timing of the Eq. 18 accuracy check
(``solver._accuracy``, which ``TPBVPSolver.solve`` runs after every solve_bvp) are skipped.

Targets (issues): the native solver (d) at least 30x faster than (a); (c warm) under 1 s; the
warm native solve from the 12 kg neighbour (d warm) at most 0.3 s (issue 31; it was 1 s);
20,000 nodes without MemoryError.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import json
import os
import platform
import pstats
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import cable_robot  # installed: pip install .

import casadi as ca
import numpy as np
import scipy
import scipy.integrate._bvp as _bvp
from scipy.integrate import solve_bvp

from cable_robot.atomic import dumps as strict_dumps
from cable_robot.codegen.hamiltonian_c import default_flags
from cable_robot.solvers.evaluator import MeshEvaluator
from cable_robot.solvers.bvp.scipy_backend import endpoint_conditions
from cable_robot.solvers.guesses import coarse, flexible_from_rigid, thin
from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver
from cable_robot.solvers.bvp.native import end_conditions
from cable_robot.solvers.bvp.collocation import CollocationOptions, solve_collocation
from threadpoolctl import threadpool_limits

PAYLOAD = 13.0
STIFFNESS = 20.0
TARGET_SPEEDUP = 30.0
TARGET_WARM_S = 1.0
#: The warm native solve's target [s] (issue 31: "the warm flexible solve from 12 kg at most 0.3 s").
TARGET_WARM_NATIVE_S = 0.3
#: Runs of the warm native solve; its row reports their median and every wall time.
WARM_RUNS = 5
X_TOL = 1e-3
TAU_TOL = 1e-2
N_COMMON = 201
PROJECTION_CAP_S = 15 * 60.0
A_TIME_LIMIT_S = 600.0


class _TimeLimit(Exception):
    """Raised inside (a)'s fun once its time limit has passed."""


class Traced:
    """Wrap ``fun`` / ``fun_jac``: count calls and node evaluations, accumulate time."""

    def __init__(self, fun, fun_jac=None) -> None:
        self._fun, self._fun_jac = fun, fun_jac
        self.rhs_calls = self.rhs_nodes = 0
        self.fd_rhs_calls = 0
        self.jac_calls = self.jac_nodes = 0
        self.rhs_time = self.jac_time = 0.0
        self.rhs_trace: list[int] = []
        self.jac_trace: list[int] = []
        self.in_fd = False

    def fun(self, t, y):
        t0 = time.perf_counter()
        out = self._fun(t, y)
        m = y.shape[1]
        self.rhs_nodes += m
        if self.in_fd:  # time counted by the FD estimate
            self.fd_rhs_calls += 1
        else:
            self.rhs_calls += 1
            self.rhs_trace.append(m)
            self.rhs_time += time.perf_counter() - t0
        return out

    @property
    def fun_jac(self):
        if self._fun_jac is None:
            return None

        def fun_jac(t, y):
            t0 = time.perf_counter()
            out = self._fun_jac(t, y)
            self.jac_calls += 1
            self.jac_nodes += y.shape[1]
            self.jac_trace.append(y.shape[1])
            self.jac_time += time.perf_counter() - t0
            return out

        return fun_jac

    @property
    def eval_time(self) -> float:
        return self.rhs_time + self.jac_time

    def counts(self) -> dict:
        return {"rhs_calls": self.rhs_calls, "fd_rhs_calls": self.fd_rhs_calls,
                "rhs_node_evals": self.rhs_nodes, "jac_calls": self.jac_calls,
                "jac_node_evals": self.jac_nodes, "rhs_time_s": self.rhs_time,
                "jac_time_s": self.jac_time, "eval_time_s": self.eval_time}


@contextlib.contextmanager
def _count_fd(tracer: Traced):
    """Count solve_bvp's forward-difference Jacobian estimates (module-global lookup)."""
    orig = _bvp.estimate_fun_jac

    def estimate_fun_jac(fun, x, y, p, f0=None):
        t0 = time.perf_counter()
        tracer.in_fd = True
        try:
            return orig(fun, x, y, p, f0)
        finally:
            tracer.in_fd = False
            tracer.jac_calls += 1
            tracer.jac_nodes += y.shape[1]
            tracer.jac_trace.append(y.shape[1])
            tracer.jac_time += time.perf_counter() - t0

    _bvp.estimate_fun_jac = estimate_fun_jac
    try:
        yield
    finally:
        _bvp.estimate_fun_jac = orig


class NodeLoopFun:
    """(a): ``system.rhs`` (SX Function, CasADi VM) called once per node from Python."""

    def __init__(self, system, p: np.ndarray) -> None:
        self.rhs = system.rhs
        self.p = ca.DM(p)  # converted once (favours (a) slightly)
        self.ny = system.ny
        self.deadline: float | None = None

    def __call__(self, t, y):
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise _TimeLimit
        out = np.empty((self.ny, y.shape[1]))
        for k in range(y.shape[1]):
            out[:, k] = np.asarray(self.rhs(y[:, k], self.p)).ravel()
        return out


# ---------------------------------------------------------------------- setup
def setup() -> dict:
    """Robot, rigid solve, flexible warm start, parameters, boundary conditions."""
    timings = {}
    t0 = time.perf_counter()
    robot = cable_robot.load_robot()
    timings["load_robot_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    rigid_solver = TPBVPSolver(robot, "rigid")
    timings["build_rigid_solver_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    rigid = rigid_solver.solve(PAYLOAD)
    timings["rigid_solve_s"] = time.perf_counter() - t0
    if not rigid.success:
        raise RuntimeError(f"rigid {PAYLOAD} kg solve failed: {rigid.message}")
    t0 = time.perf_counter()
    solver = TPBVPSolver(robot, "flexible")  # builds the Hamiltonian, compiles/loads the C
    timings["build_flexible_solver_s"] = time.perf_counter() - t0
    x0, xf, params = robot.boundary_states("flexible", PAYLOAD, STIFFNESS)
    t, y = flexible_from_rigid(robot, rigid, params)
    t, y = coarse(t, y, TPBVPOptions().initial_nodes)
    p = solver._params(params, 1.0, 0.0)
    o = TPBVPOptions()
    nx, ny = solver.nx, 2 * solver.nx
    bc, bc_jac = endpoint_conditions(x0, xf)

    t0 = time.perf_counter()
    evaluators = {"vm": MeshEvaluator(solver.system, "vm").at(p), "c": MeshEvaluator(solver.system, "c").at(p)}
    timings["build_evaluators_s"] = time.perf_counter() - t0
    if evaluators["c"].backend != "c":
        print("warning: no C compiler, (c) falls back to the VM", file=sys.stderr)
    return {"robot": robot, "solver": solver, "rigid": rigid, "t": t, "y": y, "p": p, "params": params, "x0": x0,
            "xf": xf, "bc": bc, "bc_jac": bc_jac, "options": o, "evaluators": evaluators,
            "timings": timings, "nx": nx, "ny": ny}


def _solve(S: dict, tracer: Traced, t, y):
    o = S["options"]
    t0 = time.perf_counter()
    sol = solve_bvp(tracer.fun, S["bc"], t, y, fun_jac=tracer.fun_jac, bc_jac=S["bc_jac"],
                    tol=o.tol, bc_tol=o.bc_tol, max_nodes=o.max_nodes)
    return sol, time.perf_counter() - t0


def _row(way: str, sol, wall: float, tracer: Traced, **extra) -> dict:
    row = {"way": way, "wall_s": wall, "status": int(sol.status) if sol is not None else None,
           "message": str(sol.message) if sol is not None else extra.get("message", ""),
           "nodes": int(sol.x.size) if sol is not None else None,
           "iterations": int(sol.niter) if sol is not None else None,
           "max_rms_residual": float(np.max(sol.rms_residuals)) if sol is not None else None}
    row.update(tracer.counts())
    row["solve_bvp_internal_s"] = wall - tracer.eval_time
    row.update(extra)
    return row


# ---------------------------------------------------------------------- the native solver (d)
def _solve_native(S: dict, t, y, **options):
    """solve_collocation on the generated C at 13 kg, with the TPBVP's tolerances and the same BCs.

    Returns (solution, wall time [s], the Traced wrapper that counted its calls).
    """
    o = S["options"]
    ev = S["evaluators"]["c"]
    tracer = Traced(ev.fun, ev.fun_jac)
    copts = CollocationOptions(tol=o.tol, bc_tol=o.bc_tol, max_nodes=options.pop("max_nodes", o.max_nodes), **options)
    t0 = time.perf_counter()
    sol = solve_collocation(tracer.fun, tracer.fun_jac, end_conditions(S["x0"], S["ny"]),
                            end_conditions(S["xf"], S["ny"]), t, y, copts)
    return sol, time.perf_counter() - t0, tracer


def run_native(S: dict, log) -> tuple[list[dict], dict, dict]:
    """(d) the native solver from the same start; (d warm) from the converged 12 kg neighbour;
    (d 20k) one solve on a 20,000-node mesh (no removal), for time and memory."""
    rows, sols, extra = [], {}, {}
    sol, wall, tr = _solve_native(S, S["t"], S["y"])
    rows.append(_row("(d) native collocation, generated C", sol, wall, tr, passes=sol.passes,
                     factorizations=sol.factorizations, nodes_added=sol.nodes_added,
                     nodes_removed=sol.nodes_removed))
    sols["d"] = sol
    log(f"(d): {wall:.2f} s, {sol.message} ({sol.x.size} nodes)")
    # the neighbour: the 12 kg solution of the TPBVP solver (native back end), then 13 kg from it
    neighbour = S["solver"].solve(PAYLOAD - 1.0, STIFFNESS)
    extra["neighbour"] = {"payload_kg": PAYLOAD - 1.0, "status": neighbour.status.name,
                          "nodes": int(neighbour.t.size)}
    y12 = np.vstack([neighbour.x, neighbour.psi])
    t_w, y_w = thin(neighbour.t, y12, S["options"].warm_limit())  # what TPBVPSolver.solve starts from
    # the same solve WARM_RUNS times (deterministic: the same iterates each time); a run is a
    # second long, where this machine's speed scatters by 10-30 %, so the row is the median
    runs = [_solve_native(S, t_w, y_w) for _ in range(WARM_RUNS)]
    walls = [r[1] for r in runs]
    solw, trw = runs[0][0], runs[0][2]
    wallw = float(np.median(walls))
    rows.append(_row("(d warm) from the converged 12 kg neighbour", solw, wallw, trw, passes=solw.passes,
                     factorizations=solw.factorizations, nodes_added=solw.nodes_added,
                     nodes_removed=solw.nodes_removed, start_nodes=int(t_w.size), wall_s_runs=walls))
    sols["d_warm"] = solw
    log(f"(d warm): median {wallw:.2f} s of {' '.join(f'{w:.2f}' for w in walls)} s, from {t_w.size} of the "
        f"neighbour's {neighbour.t.size} nodes, {solw.message} ({solw.x.size} nodes)")
    solf, wallf, trf = _solve_native(S, neighbour.t, y12)
    rows.append(_row("(d warm, full mesh) [info]", solf, wallf, trf, passes=solf.passes,
                     factorizations=solf.factorizations, nodes_added=solf.nodes_added,
                     nodes_removed=solf.nodes_removed, start_nodes=int(neighbour.t.size)))
    sols["d_warm_full"] = solf
    log(f"(d warm, full mesh): {wallf:.2f} s from all {neighbour.t.size} nodes ({solf.x.size} nodes)")
    # 20,000 nodes: (d)'s solution on a uniform 20,000-node mesh, one converging solve, no removal
    t20 = np.linspace(S["t"][0], S["t"][-1], 20_000)
    try:
        sol20, wall20, _ = _solve_native(S, t20, sol.sol(t20), remove_ratio=0.0, max_nodes=40_000)
        extra["nodes_20000"] = {"wall_s": wall20, "status": int(sol20.status), "nodes": int(sol20.x.size),
                                "memory_error": False,
                                # what BlockLU holds: per interval the (na + n) x n pivot block and the n x n coupling
                                "factor_bytes": 19_999 * ((S["nx"] + S["ny"]) * S["ny"] + S["ny"] ** 2) * 8,
                                # the process's peak resident memory so far (Linux: kB), the 20k solve's
                                # peak unless an earlier way used more
                                "peak_rss_bytes_after": _peak_rss_bytes()}
    except MemoryError:
        extra["nodes_20000"] = {"memory_error": True}
    log(f"(d 20k): {extra['nodes_20000']}")
    return rows, sols, extra


def _peak_rss_bytes() -> int | None:
    """The process's peak resident set size [bytes] (None where ``resource`` is missing)."""
    try:
        import resource
    except ImportError:
        return None
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


# ---------------------------------------------------------------------- projection of (a)
def project_a(S: dict, trace_c: Traced, internal_c: float) -> dict:
    """Time one node-loop fun and one FD Jacobian on the initial mesh; project (a)."""
    fun = NodeLoopFun(S["solver"].system, S["p"])
    t, y = S["t"], S["y"]
    m = t.size
    fun(t, y)  # warm-up
    t0 = time.perf_counter()
    f0 = fun(t, y)
    t_fun = time.perf_counter() - t0
    t0 = time.perf_counter()
    _bvp.estimate_fun_jac(lambda x, yy, _: fun(x, yy), t, y, np.empty(0), f0)
    t_jac = time.perf_counter() - t0
    rhs_node, jac_node = t_fun / m, t_jac / m
    # (c)'s trace, with (a)'s per-node costs; FD adds ny fun calls per Jacobian estimate.
    projected = (sum(trace_c.rhs_trace) * rhs_node + sum(trace_c.jac_trace) * jac_node
                 + internal_c)
    return {"initial_nodes": m, "fun_eval_s": t_fun, "fd_jacobian_s": t_jac,
            "rhs_per_node_us": rhs_node * 1e6, "fd_jac_per_node_us": jac_node * 1e6,
            "c_rhs_node_evals": sum(trace_c.rhs_trace), "c_jac_node_evals": sum(trace_c.jac_trace),
            "projected_s": projected}


def run_a(S: dict, time_limit: float | None) -> dict:
    fun = NodeLoopFun(S["solver"].system, S["p"])
    tracer = Traced(fun)
    t0 = time.perf_counter()
    fun.deadline = None if time_limit is None else t0 + time_limit
    try:
        with _count_fd(tracer):
            sol, wall = _solve(S, tracer, S["t"], S["y"])
    except _TimeLimit:
        wall = time.perf_counter() - t0
        return {"row": _row("(a) paper: node loop, FD jac", None, wall, tracer, timed_out=True,
                            time_limit_s=time_limit, message=f"timed out after {time_limit:g} s"),
                "sol": None}
    return {"row": _row("(a) paper: node loop, FD jac", sol, wall, tracer, timed_out=False,
                        time_limit_s=time_limit), "sol": sol}


# ---------------------------------------------------------------------- agreement
def compare(S: dict, sols: dict, ref: str) -> dict:
    """States and torques of each solution vs ``ref`` on a common grid."""
    nx = S["nx"]
    ev = S["evaluators"]["c"]
    tc = np.linspace(S["t"][0], S["t"][-1], N_COMMON)
    Yr = sols[ref].sol(tc)
    xr, taur = Yr[:nx], ev.control(Yr)["tau"]
    xscale = np.maximum(1.0, np.max(np.abs(xr), axis=1))[:, None]
    tauscale = max(1.0, float(np.max(np.abs(taur))))
    out = {}
    for way, sol in sols.items():
        if way == ref:
            continue
        Y = sol.sol(tc)
        ex = float(np.max(np.abs(Y[:nx] - xr) / xscale))
        et = float(np.max(np.abs(ev.control(Y)["tau"] - taur)) / tauscale)
        out[way] = {"x_rel_err": ex, "tau_rel_err": et, "same_status": int(sol.status) == int(sols[ref].status),
                    "ok": ex <= X_TOL and et <= TAU_TOL and int(sol.status) == int(sols[ref].status)}
    return out


# ---------------------------------------------------------------------- profile of (c)
_GROUPS = (  # (label, predicate on a pstats key (file, line, name)), cumulative time
    ("solve_bvp total", lambda f, n: f.endswith("_bvp.py") and n == "solve_bvp"),
    ("  our fun (MeshEvaluator.fun)", lambda f, n: f.endswith("evaluator.py") and n == "fun"),
    ("  our fun_jac (MeshEvaluator.fun_jac)", lambda f, n: f.endswith("evaluator.py") and n == "fun_jac"),
    ("    CasADi Function call (C / VM work)", lambda f, n: "Function_call" in n),
    ("    DM -> numpy conversion (DM.full)", lambda f, n: f.endswith("casadi.py") and n == "full"),
    ("    Function.map (building maps)", lambda f, n: "Function_map" in n),
    ("  construct_global_jac (sparse assembly)", lambda f, n: n == "construct_global_jac"),
    ("  splu (sparse LU factorization)", lambda f, n: n == "splu"),
    ("  SuperLU.solve", lambda f, n: "of 'SuperLU' objects" in n),
    ("  collocation_fun", lambda f, n: n == "collocation_fun"),
    ("  estimate_rms_residuals", lambda f, n: n == "estimate_rms_residuals"),
    ("  modify_mesh / create_spline", lambda f, n: n in ("modify_mesh", "create_spline")),
)


def profile_c(S: dict, top: int = 12) -> dict:
    """cProfile of one (c) solve from the common warm start."""
    ev = MeshEvaluator(S["solver"].system, "c").at(S["p"])
    o = S["options"]
    pr = cProfile.Profile()
    pr.enable()
    sol = solve_bvp(ev.fun, S["bc"], S["t"], S["y"], fun_jac=ev.fun_jac, bc_jac=S["bc_jac"],
                    tol=o.tol, bc_tol=o.bc_tol, max_nodes=o.max_nodes)
    pr.disable()
    st = pstats.Stats(pr)
    total = None
    groups = []
    for label, pred in _GROUPS:
        ct = sum(v[3] for k, v in st.stats.items() if pred(k[0], k[2]))
        nc = sum(v[1] for k, v in st.stats.items() if pred(k[0], k[2]))
        if total is None:
            total = ct
        groups.append({"what": label, "calls": nc, "cumtime_s": ct})
    rows = sorted(st.stats.items(), key=lambda kv: kv[1][3], reverse=True)[:top]
    top_rows = [{"function": f"{Path(k[0]).name}:{k[1]}({k[2]})" if k[0] != "~" else k[2],
                 "ncalls": v[1], "tottime_s": v[2], "cumtime_s": v[3]} for k, v in rows]
    by_tottime = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    tot_rows = [{"function": f"{Path(k[0]).name}:{k[1]}({k[2]})" if k[0] != "~" else k[2],
                 "ncalls": v[1], "tottime_s": v[2], "cumtime_s": v[3]} for k, v in by_tottime]
    return {"status": int(sol.status), "nodes": int(sol.x.size), "total_s": total, "groups": groups,
            "top_cumtime": top_rows, "top_tottime": tot_rows}


# ---------------------------------------------------------------------- main
def run(quick: bool = False, a_time_limit: float = A_TIME_LIMIT_S, profile: bool = True,
        log=lambda msg: None) -> dict:
    S = setup()
    log(f"setup: {json.dumps({k: round(v, 3) for k, v in S['timings'].items()})}")
    rows, sols = [], {}

    # (c) first: its trace drives (a)'s projection.
    tr_c = Traced(S["evaluators"]["c"].fun, S["evaluators"]["c"].fun_jac)
    sol_c, wall_c = _solve(S, tr_c, S["t"], S["y"])
    rows.append(_row("(c) generated C, mapped, AD jac", sol_c, wall_c, tr_c))
    sols["c"] = sol_c
    log(f"(c): {wall_c:.2f} s, {sol_c.message}")

    # (c warm): from (c)'s solution re-meshed coarse, and (info) from its full mesh.
    tw, yw = coarse(sol_c.x, sol_c.y, TPBVPOptions().initial_nodes)
    tr_w = Traced(S["evaluators"]["c"].fun, S["evaluators"]["c"].fun_jac)
    sol_w, wall_w = _solve(S, tr_w, tw, yw)
    rows.append(_row("(c warm) from (c), re-meshed coarse", sol_w, wall_w, tr_w))
    sols["c_warm"] = sol_w
    tr_wf = Traced(S["evaluators"]["c"].fun, S["evaluators"]["c"].fun_jac)
    sol_wf, wall_wf = _solve(S, tr_wf, sol_c.x, sol_c.y)
    rows.append(_row("(c warm, full mesh) [info]", sol_wf, wall_wf, tr_wf))
    log(f"(c warm): {wall_w:.2f} s; full mesh {wall_wf:.2f} s")

    # (b)
    tr_b = Traced(S["evaluators"]["vm"].fun, S["evaluators"]["vm"].fun_jac)
    sol_b, wall_b = _solve(S, tr_b, S["t"], S["y"])
    rows.insert(0, _row("(b) CasADi VM, mapped, AD jac", sol_b, wall_b, tr_b))
    sols["b"] = sol_b
    log(f"(b): {wall_b:.2f} s, {sol_b.message}")

    # (a): projection first, then the run (capped) unless --quick.
    proj = project_a(S, tr_c, wall_c - tr_c.eval_time)
    log(f"(a) projection: fun on {proj['initial_nodes']} nodes {proj['fun_eval_s']:.3f} s, "
        f"FD Jacobian {proj['fd_jacobian_s']:.3f} s -> projected {proj['projected_s']:.0f} s")
    if quick:
        a = {"row": {"way": "(a) paper: node loop, FD jac", "wall_s": proj["projected_s"],
                     "projected": True, "status": None, "nodes": None, "iterations": None,
                     "message": "not run (--quick); wall time is the projection"}, "sol": None}
    else:
        limit = a_time_limit if proj["projected_s"] > PROJECTION_CAP_S else max(1800.0, 3 * proj["projected_s"])
        log(f"(a): running with a time limit of {limit:.0f} s ...")
        a = run_a(S, limit)
        log(f"(a): {a['row']['wall_s']:.1f} s, {a['row']['message']}")
    rows.insert(0, a["row"])
    if a["sol"] is not None:
        sols["a"] = a["sol"]

    # (d): the native solver
    rows_d, sols_d, extra_d = run_native(S, log)
    rows.extend(rows_d)
    sols.update(sols_d)

    # ratios, agreement, targets
    wall_a = a["row"]["wall_s"]
    a_lower_bound = bool(a["row"].get("timed_out") or a["row"].get("projected"))
    for r in rows:
        r["ratio_a_over_this"] = wall_a / r["wall_s"]
    agreement = compare(S, sols, "c")
    speedup = wall_a / wall_c
    need_c = wall_a / TARGET_SPEEDUP
    targets = {
        "speedup_c_vs_a": {"target": f">= {TARGET_SPEEDUP:g}x", "value": speedup,
                           "a_is": "projected" if a["row"].get("projected") else
                           ("lower bound (timed out)" if a["row"].get("timed_out") else "measured"),
                           "met": (speedup >= TARGET_SPEEDUP) if not a["row"].get("projected") else None,
                           "c_needed_s": need_c, "missed_by_factor": max(1.0, wall_c / need_c)},
        "warm_flexible_solve": {"target": f"< {TARGET_WARM_S:g} s", "value": wall_w,
                                "met": wall_w < TARGET_WARM_S,
                                "missed_by_factor": max(1.0, wall_w / TARGET_WARM_S)},
        "speedup_native_vs_a": {"target": f">= {TARGET_SPEEDUP:g}x", "value": wall_a / rows_d[0]["wall_s"],
                                "a_is": "projected" if a["row"].get("projected") else
                                ("lower bound (timed out)" if a["row"].get("timed_out") else "measured"),
                                "met": (wall_a / rows_d[0]["wall_s"] >= TARGET_SPEEDUP)
                                if not a["row"].get("projected") else None},
        "speedup_native_vs_c": {"value": wall_c / rows_d[0]["wall_s"]},
        "warm_native_solve_from_12kg": {"target": f"<= {TARGET_WARM_NATIVE_S:g} s", "value": rows_d[1]["wall_s"],
                                        "met": rows_d[1]["wall_s"] <= TARGET_WARM_NATIVE_S,
                                        "missed_by_factor": max(1.0, rows_d[1]["wall_s"] / TARGET_WARM_NATIVE_S)},
        "native_20000_nodes": {"target": "no MemoryError", **extra_d["nodes_20000"],
                               "met": not extra_d["nodes_20000"].get("memory_error", True)},
    }
    if a["row"].get("timed_out"):  # a lower bound: meets the target, or undecided
        targets["speedup_c_vs_a"]["met"] = True if speedup >= TARGET_SPEEDUP else None
    bound = {"c_internal_s": wall_c - tr_c.eval_time,
             "max_ratio_with_free_fun": wall_a / max(wall_c - tr_c.eval_time, 1e-12)}
    out = {
        "problem": {"payload_kg": PAYLOAD, "stiffness_Nm_per_rad": STIFFNESS, "model": "flexible",
                    "ny": S["ny"], "tol": S["options"].tol, "bc_tol": S["options"].bc_tol,
                    "max_nodes": S["options"].max_nodes, "initial_nodes": int(S["t"].size),
                    "rigid_nodes": int(S["rigid"].t.size)},
        "versions": {"python": platform.python_version(), "numpy": np.__version__,
                     "scipy": scipy.__version__, "casadi": ca.__version__,
                     "cflags": " ".join(default_flags()),
                     "machine": platform.machine(), "cpus": os.cpu_count()},
        "setup": S["timings"], "projection_a": proj, "a_lower_bound": a_lower_bound,
        "a_mark": "~" if a["row"].get("projected") else (">" if a_lower_bound else ""), "rows": rows,
        "agreement": {"reference": "c", "x_tol": X_TOL, "tau_tol": TAU_TOL, "grid_points": N_COMMON,
                      "ways": agreement, "all_ok": all(v["ok"] for v in agreement.values())},
        "targets": targets, "c_bound": bound, "native": extra_d,
    }
    if not quick:  # TPBVPSolver.solve also runs this after solve_bvp (in every solve)
        log("timing the Eq. 18 accuracy check of (c)'s solution ...")
        t0 = time.perf_counter()
        solver, ev = S["solver"], S["evaluators"]["c"]  # an EvaluatorAt: parameters bound
        tau = ev.control(sol_c.y)["tau"]
        # scipy's result names its interpolant ``sol``; the solver reads ``interpolant``
        mesh_sol = SimpleNamespace(x=sol_c.x, y=sol_c.y, interpolant=sol_c.sol)
        acc, _replay = solver._accuracy(sol_c.x, tau, solver._midpoint_torques(mesh_sol, ev.p, ev.evaluator),
                                        S["x0"], S["xf"], S["params"])
        acc = float(acc)
        out["accuracy_check"] = {"wall_s": time.perf_counter() - t0, "accuracy": acc}
    if profile and not quick:
        log("profiling (c) ...")
        out["profile_c"] = profile_c(S)
    return out


def _fmt_wall(r: dict) -> str:
    if r.get("projected"):
        return f"~{r['wall_s']:.0f} (proj.)"
    if r.get("timed_out"):
        return f"> {r['time_limit_s']:.0f} (timed out)"
    return f"{r['wall_s']:.2f}"


def print_report(res: dict) -> None:
    pr = res["problem"]
    print(f"Flexible TPBVP, default robot, m_p = {pr['payload_kg']:g} kg, K = {pr['stiffness_Nm_per_rad']:g} "
          f"N m/rad, ny = {pr['ny']}, solve_bvp tol = {pr['tol']:g}, bc_tol = {pr['bc_tol']:g}, "
          f"max_nodes = {pr['max_nodes']}, warm start: rigid solution ({pr['rigid_nodes']} nodes) "
          f"-> {pr['initial_nodes']} nodes")
    v = res["versions"]
    print(f"python {v['python']}, numpy {v['numpy']}, scipy {v['scipy']}, casadi {v['casadi']}, "
          f"CFLAGS {v['cflags']}, {v['machine']} x{v['cpus']}")
    s = res["setup"]
    print(f"setup (not timed below): load robot {s['load_robot_s']:.2f} s, rigid solver {s['build_rigid_solver_s']:.2f} s, "
          f"rigid 13 kg solve {s['rigid_solve_s']:.2f} s, flexible solver (Hamiltonian + C) "
          f"{s['build_flexible_solver_s']:.2f} s, evaluators {s['build_evaluators_s']:.2f} s")
    pj = res["projection_a"]
    print(f"(a) projection: one node-loop fun on {pj['initial_nodes']} nodes {pj['fun_eval_s'] * 1e3:.1f} ms "
          f"({pj['rhs_per_node_us']:.0f} us/node), one FD Jacobian {pj['fd_jacobian_s']:.2f} s "
          f"({pj['fd_jac_per_node_us'] * 1e-3:.2f} ms/node); with (c)'s trace ({pj['c_rhs_node_evals']} rhs + "
          f"{pj['c_jac_node_evals']} jac node evaluations) -> projected {pj['projected_s']:.0f} s "
          f"({pj['projected_s'] / 60:.1f} min)")
    print()
    hdr = (f"{'way':<38} {'wall [s]':>18} {'status':>6} {'nodes':>6} {'iter':>5} {'rhs calls':>10} "
           f"{'(FD)':>7} {'jac calls':>9} {'node evals':>11} {'eval [s]':>9} {'bvp [s]':>8} {'(a)/this':>9}")
    print(hdr)
    print("-" * len(hdr))
    for r in res["rows"]:
        if r.get("projected"):
            print(f"{r['way']:<38} {_fmt_wall(r):>18} {'-':>6} {'-':>6} {'-':>5} {'-':>10} {'-':>7} {'-':>9} "
                  f"{'-':>11} {'-':>9} {'-':>8} {'1':>9}")
            continue
        st = "-" if r["status"] is None else str(r["status"])
        nodes = "-" if r["nodes"] is None else str(r["nodes"])
        it = "-" if r["iterations"] is None else str(r["iterations"])
        mark = "" if r["way"].startswith("(a)") else res["a_mark"]
        ratio = f"{mark}{r['ratio_a_over_this']:.1f}"
        print(f"{r['way']:<38} {_fmt_wall(r):>18} {st:>6} {nodes:>6} {it:>5} {r['rhs_calls']:>10} "
              f"{r['fd_rhs_calls']:>7} {r['jac_calls']:>9} {r['rhs_node_evals'] + r['jac_node_evals']:>11} "
              f"{r['eval_time_s']:>9.2f} {r['solve_bvp_internal_s']:>8.2f} {ratio:>9}")
    print("  status: solve_bvp's (0 = converged); rhs calls: fun calls outside FD, (FD): fun calls inside "
          "the FD Jacobian estimates; jac calls: fun_jac calls, for (a) FD estimates; node evals: rhs + jac "
          "nodes; eval: time in fun/fun_jac; bvp: wall - eval (solve_bvp itself)")
    print()
    ag = res["agreement"]
    print(f"agreement with (c) on {ag['grid_points']} points (x: max |dx| / max(1, max|x|) per row <= {ag['x_tol']:g}; "
          f"tau: max |dtau| / max|tau| <= {ag['tau_tol']:g}; same status):")
    for way, a in ag["ways"].items():
        print(f"  {way:<8} x {a['x_rel_err']:.2e}  tau {a['tau_rel_err']:.2e}  same status {a['same_status']}  "
              f"-> {'OK' if a['ok'] else 'MISMATCH'}")
    if "a" not in ag["ways"]:
        print("  (a)      not compared (not run or timed out)")
    print()
    t1, t2 = res["targets"]["speedup_c_vs_a"], res["targets"]["warm_flexible_solve"]
    met1 = {True: "MET", False: "NOT MET", None: f"undecided ((a) {t1['a_is']})"}[t1["met"]]
    print(f"target 1: (c) {t1['target']} faster than (a): {t1['value']:.1f}x ((a) {t1['a_is']}) -> {met1}"
          + ("" if t1["met"] else f"; (c) would need <= {t1['c_needed_s']:.2f} s, "
             f"missed by a factor {t1['missed_by_factor']:.2f}"))
    print(f"target 2: warm flexible 13 kg solve {t2['target']}: {t2['value']:.2f} s -> "
          f"{'MET' if t2['met'] else 'NOT MET'}" + ("" if t2["met"] else f", missed by a factor {t2['missed_by_factor']:.1f}"))
    t3 = res["targets"]["warm_native_solve_from_12kg"]
    print(f"target 3: warm native 13 kg solve from 12 kg {t3['target']}: {t3['value']:.2f} s -> "
          f"{'MET' if t3['met'] else 'NOT MET'}" + ("" if t3["met"] else f", missed by a factor {t3['missed_by_factor']:.1f}"))
    b = res["c_bound"]
    print(f"bound: solve_bvp's own time in (c) is {b['c_internal_s']:.2f} s, so even with free fun/fun_jac "
          f"the ratio (a)/(c) is at most {b['max_ratio_with_free_fun']:.1f}x")
    if "accuracy_check" in res:
        a = res["accuracy_check"]
        print(f"not in the table: TPBVPSolver.solve() also runs the Eq. 18 accuracy check (open-loop replay) "
              f"after solve_bvp: {a['wall_s']:.2f} s on (c)'s solution (accuracy {a['accuracy']:.2e})")
    if "profile_c" in res:
        P = res["profile_c"]
        print()
        print(f"cProfile of one (c) solve (status {P['status']}, {P['nodes']} nodes, {P['total_s']:.2f} s under the "
              f"profiler), grouped by cumulative time:")
        for g in P["groups"]:
            print(f"  {g['what']:<44} {g['calls']:>6} calls {g['cumtime_s']:>8.2f} s "
                  f"{100 * g['cumtime_s'] / P['total_s']:>5.1f} %")
        print("top by cumtime:")
        print(f"  {'ncalls':>7} {'tottime':>8} {'cumtime':>8}  function")
        for r in P["top_cumtime"]:
            print(f"  {r['ncalls']:>7} {r['tottime_s']:>8.3f} {r['cumtime_s']:>8.3f}  {r['function']}")
        print("top by tottime:")
        print(f"  {'ncalls':>7} {'tottime':>8} {'cumtime':>8}  function")
        for r in P["top_tottime"]:
            print(f"  {r['ncalls']:>7} {r['tottime_s']:>8.3f} {r['cumtime_s']:>8.3f}  {r['function']}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    ap.add_argument("--quick", action="store_true", help="do not solve (a) (report its projection); no profile")
    ap.add_argument("--a-time-limit", type=float, default=A_TIME_LIMIT_S,
                    help=f"time cap of (a) [s] when its projection exceeds {PROJECTION_CAP_S / 60:g} min")
    ap.add_argument("--no-profile", action="store_true", help="skip the cProfile of (c)")
    args = ap.parse_args(argv)
    from cable_robot.app import allocator

    allocator.tune()  # the allocator policy the command runs with (cable_robot/app/allocator.py)
    with threadpool_limits(limits=1):  # every way with one BLAS thread, as the solvers run
        res = run(quick=args.quick, a_time_limit=args.a_time_limit, profile=not args.no_profile,
                  log=lambda msg: print(msg, file=sys.stderr, flush=True))
    if args.json:
        print(strict_dumps(res, indent=1))
    else:
        print_report(res)
    return 0 if res["agreement"]["all_ok"] else 1


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_tpbvp.py", main))
