"""What a warm start costs before the first solve: the TPBVP solvers of the bundled robot.

Run with the package installed and its cache warm (any earlier ``cable-robot solve``):
``python benchmarks/bench_startup.py [--repeat 3] [--json]``. Each measurement is a new
Python process (nothing memoised) that loads the bundled robot and constructs the rigid
and the flexible :class:`cable_robot.solvers.tpbvp.TPBVPSolver`, on a private copy of
the cache, in two ways, alternated:

- ``generate``: the index files ``generated/*.source`` removed first, so each solver
  generates its Hamiltonian's C again to find the cached library (what every process did
  before the index);
- ``index``: the index names the cached C, so nothing is generated;

and, in one process, ``again``: the same two solvers constructed a second time (the
Hamiltonians and loaded libraries are kept per model and process).

Reported: the CPU seconds of the constructions (minimum over ``--repeat``), the ratio
generate / index, and whether any run compiled (none may: the libraries are cached).
The machine's other load moves the seconds; compare the ways of one run.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = """
import json, time
import cable_robot
from cable_robot.solvers.tpbvp import TPBVPSolver
said = []
robot = cable_robot.load_robot(progress=said.append)
out = {}
for label in ("first", "again"):
    t = time.process_time()
    for kind in ("rigid", "flexible"):
        TPBVPSolver(robot, kind, progress=said.append)
    out[label] = time.process_time() - t
out["compiled"] = any("compiling" in m for m in said)
print(json.dumps(out))
"""


def _run(cache: Path) -> dict:
    env = {**__import__("os").environ, "CABLE_ROBOT_CACHE": str(cache)}
    proc = subprocess.run([sys.executable, "-P", "-c", CHILD], capture_output=True, text=True, env=env, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each way (default 3)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat must be >= 1, got {args.repeat}")
    from cable_robot.codegen.compiler import cache_dir

    src = cache_dir()
    with tempfile.TemporaryDirectory(prefix="bench-startup-") as tmp:
        cache = Path(tmp) / "cache"
        shutil.copytree(src, cache, ignore=shutil.ignore_patterns("*.lock", "*.corrupt*"))
        _run(cache)  # make sure everything is built and indexed in the copy
        runs: dict[str, list] = {"generate": [], "index": []}
        for _ in range(args.repeat):
            for f in (cache / "generated").glob("*.source"):
                f.unlink()
            runs["generate"].append(_run(cache))
            runs["index"].append(_run(cache))
    gen = min(r["first"] for r in runs["generate"])
    idx = min(r["first"] for r in runs["index"])
    again = min(r["again"] for r in runs["index"])
    out = {"generate_cpu_s": round(gen, 3), "index_cpu_s": round(idx, 3), "again_cpu_s": round(again, 3),
           "ratio_generate_over_index": round(gen / idx, 2) if idx > 0 else None,
           "compiled": any(r["compiled"] for rs in runs.values() for r in rs), "repeat": args.repeat}
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    from cable_robot.app.exitcodes import run_script

    raise SystemExit(run_script("bench_startup.py", main))
