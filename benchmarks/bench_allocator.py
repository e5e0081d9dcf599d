"""The allocator policy (cable_robot.app.allocator) against glibc's defaults, side by side.

Each run is a fresh child process that does one workload with ``CABLE_ROBOT_ALLOCATOR=system``
(glibc's defaults: arrays above 32 MB mapped on allocation and unmapped on free) or
``reuse`` (the policy the ``cable-robot`` command and its local workers run with: freed
memory kept in the heap and reused), the two alternated ``--repeat`` times. It reports per
policy the median wall time and the child's own user and system CPU time, the ratios
reuse / system, and whether the two computed the same numbers bit for bit (a SHA-256 of
every result array).

Workloads (``--workload``):

- ``solve``: the flexible K = 20 N m/rad `rest` TPBVP at 13 kg from the rigid seed (the
  paper's path; about 6 s);
- ``search``: the K = 20 `rest` DLCC search of the paper's study (direct NLP, then the
  indirect bisection at tol 0.1 kg; about 40 s).

    python -P benchmarks/bench_allocator.py [--workload solve] [--repeat 3] [--json]

The compiled libraries come from the cache (a first run compiles them in the first child).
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

#: What a child runs: the workload, then one JSON line (its CPU times and the results' digest).
CHILD = r"""
import hashlib, json, resource, sys, time
import numpy as np
from cable_robot.app import allocator
policy = allocator.tune()
import cable_robot
from cable_robot.solvers.tpbvp import TPBVPSolver
robot = cable_robot.load_robot()
digest = hashlib.sha256()
def add(res):
    for a in (res.t, res.x, res.psi, res.tau):
        digest.update(np.ascontiguousarray(a, dtype=float).tobytes())
t0 = time.perf_counter()
if sys.argv[1] == "solve":
    res = TPBVPSolver(robot, "flexible").solve(13.0, 20.0)
    add(res)
    value = {"status": res.status.name, "nodes": int(res.t.size)}
else:  # the command as a user runs it (its main tunes the allocator unless the policy is "system")
    import contextlib, io
    from cable_robot.app.cli import main
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        main(["dlcc", "--model", "flexible", "--stiffness", "20", "--tol", "0.1", "--no-rerun", "--quiet", "--json"])
    def strip(o):
        if isinstance(o, dict):
            return {k: strip(v) for k, v in o.items() if not any(s in k for s in ("wall", "cpu_time", "time_s"))}
        return [strip(v) for v in o] if isinstance(o, list) else o
    out = json.loads(buf.getvalue())
    digest.update(json.dumps(strip(out), sort_keys=True).encode())
    value = {"dlcc_kg": out.get("dlcc_kg"), "status": out.get("search_status")}
wall = time.perf_counter() - t0
ru = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"wall_s": wall, "user_s": ru.ru_utime, "sys_s": ru.ru_stime, "max_rss_kB": ru.ru_maxrss,
                  "digest": digest.hexdigest(), "policy_active": policy.active, **value}))
"""

POLICIES = ("system", "reuse")


def _child(workload: str, policy: str) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    env["CABLE_ROBOT_ALLOCATOR"] = policy
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    proc = subprocess.run([sys.executable, "-P", "-c", CHILD, workload], env=env, capture_output=True, text=True,
                          check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"the {policy} child failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workload", choices=("solve", "search"), default="solve", help="what each child does")
    ap.add_argument("--repeat", type=int_at_least(1, "runs"), default=3, help="alternated runs of each policy (default 3)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args(argv)
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    _child(args.workload, "reuse")  # compiles or loads the libraries, so that no measured run does
    runs: dict[str, list[dict]] = {p: [] for p in POLICIES}
    t0 = time.perf_counter()
    for k in range(args.repeat):
        for policy in (POLICIES if k % 2 == 0 else POLICIES[::-1]):
            r = _child(args.workload, policy)
            runs[policy].append(r)
            say(f"run {k + 1} {policy}: wall {r['wall_s']:.2f} s, user {r['user_s']:.2f} s, sys {r['sys_s']:.2f} s")
    rows = {}
    for policy, rs in runs.items():
        rows[policy] = {key: statistics.median(r[key] for r in rs) for key in ("wall_s", "user_s", "sys_s",
                                                                             "max_rss_kB")}
        rows[policy]["wall_s_runs"] = [r["wall_s"] for r in rs]
        rows[policy]["policy_active"] = all(r["policy_active"] for r in rs) if policy == "reuse" else False
    digests = {r["digest"] for rs in runs.values() for r in rs}
    out = {"workload": args.workload, "repeat": args.repeat, "policies": rows,
           "ratio_wall": rows["reuse"]["wall_s"] / rows["system"]["wall_s"],
           "ratio_cpu": (rows["reuse"]["user_s"] + rows["reuse"]["sys_s"])
           / (rows["system"]["user_s"] + rows["system"]["sys_s"]),
           "identical_results": len(digests) == 1,
           "bench_wall_s": time.perf_counter() - t0,
           "first_run": {k: v for k, v in runs["system"][0].items() if k not in ("wall_s", "user_s", "sys_s")}}
    if args.json:
        print(json.dumps(out))
    else:
        for policy, row in rows.items():
            print(f"{policy:7s} wall {row['wall_s']:7.2f} s  user {row['user_s']:7.2f} s  sys {row['sys_s']:6.2f} s  "
                  f"peak RSS {row['max_rss_kB'] / 1024:7.0f} MB")
        print(f"reuse / system: wall {out['ratio_wall']:.3f}, CPU {out['ratio_cpu']:.3f}; identical results: "
              f"{out['identical_results']}")
    return 0 if out["identical_results"] else 1


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    sys.exit(run_script("bench_allocator.py", main))
