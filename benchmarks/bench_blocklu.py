"""The block LU of the collocation Newton matrix: factor, and a solve by the two ways.

Run with the package installed: ``python benchmarks/bench_blocklu.py [--blocks 2400,20000]
[--repeat 5] [--json]``. On a collocation-like staircase of n = 48 (the flexible
Hamiltonian system, 24 boundary conditions at each end; A ~ -I, C ~ I) with m blocks, one
BLAS thread, in this process:

- ``factor_s``: one :class:`cable_robot.solvers.bvp.blocklu.BlockLU` factorisation;
- ``solve_c_ms``: one :meth:`BlockLU.solve` (the compiled C sweeps, ``solvers/bvp/blocklu_sweeps.c``);
- ``solve_lapack_ms``: one :meth:`BlockLU.solve_lapack` (the same sweeps as a Python loop of
  LAPACK calls, the reference and the fallback without a compiler);
- ``speedup``: solve_lapack / solve_c, both the minimum of ``--repeat`` calls, alternated;
- ``max_abs_difference``: between the two solutions;
- ``factor_bytes``: memory of the factors.

A Newton iteration of the native solver factors once per Jacobian and solves once per
line-search trial, so both numbers matter. The machine's other load moves them; compare
the ways of one run.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

from cable_robot.app.argtypes import int_at_least


def _case(m: int, repeat: int, n: int = 48, na: int = 24) -> dict:
    from cable_robot.solvers.bvp.blocklu import BlockLU

    rng = np.random.default_rng(m)
    h = 1.0 / m
    A = -np.eye(n) - h * rng.normal(size=(m - 1, n, n))
    C = np.eye(n) - h * rng.normal(size=(m - 1, n, n))
    t0 = time.perf_counter()
    lu = BlockLU(np.eye(n)[:na], A, C, np.eye(n)[na:])
    factor_s = time.perf_counter() - t0
    b = rng.normal(size=m * n)
    args = (b[:na], b[na:na + (m - 1) * n].reshape(m - 1, n), b[na + (m - 1) * n:])
    fast, ref = lu.solve(*args), lu.solve_lapack(*args)  # warm-up (and the kernel's compile, if any)
    times = {"c": [], "lapack": []}
    for _ in range(repeat):
        for way, f in (("c", lu.solve), ("lapack", lu.solve_lapack)):
            t = time.perf_counter()
            f(*args)
            times[way].append(time.perf_counter() - t)
    c, la = min(times["c"]), min(times["lapack"])
    return {"blocks": m, "factor_s": factor_s, "solve_c_ms": 1e3 * c, "solve_lapack_ms": 1e3 * la,
            "speedup": la / c, "max_abs_difference": float(np.max(np.abs(fast - ref))),
            "factor_bytes": int(lu.nbytes)}


def _counts(text: str) -> list[int]:
    """The block counts of ``--blocks``, each a whole number >= 2."""
    from cable_robot.errors import ParameterError

    out = []
    for item in (m.strip() for m in text.split(",")):
        try:
            m = int(item)
        except ValueError:
            m = 0
        if m < 2:
            raise ParameterError(f"--blocks: each entry must be a whole number of blocks >= 2, got {item!r}",
                                 value=item, name="blocks")
        out.append(m)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--blocks", default="2400,20000", help="comma-separated block counts (default 2400,20000)")
    ap.add_argument("--repeat", type=int_at_least(1, "calls"), default=5, help="calls per way; the minimum is reported (default 5)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = ap.parse_args(argv)
    from cable_robot.solvers.bvp.kernels import block_sweeps
    from cable_robot.solvers.bvp import blocklu  # noqa: F401 - loads LAPACK before the thread limit is set

    if block_sweeps() is None:
        print("warning: no C compiler: solve falls back to the LAPACK loop, the ratio is 1", file=sys.stderr)
    with threadpool_limits(1):
        rows = [_case(m, args.repeat) for m in _counts(args.blocks)]
    if args.json:
        print(json.dumps({"n": 48, "rows": rows}, allow_nan=False))
    else:
        for r in rows:
            print(f"{r['blocks']:6d} blocks: factor {r['factor_s']:.3f} s, solve C {r['solve_c_ms']:.1f} ms, "
                  f"LAPACK loop {r['solve_lapack_ms']:.1f} ms ({r['speedup']:.1f}x), "
                  f"max diff {r['max_abs_difference']:.1e}, factors {r['factor_bytes'] / 2**20:.0f} MiB")
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_blocklu.py", main))
