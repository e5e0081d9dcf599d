"""The scripts under benchmarks/ still fit the package they measure.

They are not run by the suite (each takes seconds to minutes), so a package change can
break one unseen: ``bench_blocklu.py`` imported ``cable_robot.solvers.blocklu`` for months
after the module moved to ``cable_robot.solvers.bvp``. Here every name a script imports
from the package must exist, and every script must build its command line and offer
``--json`` (docs/performance.md: every claim is a ratio one of them measures).
"""

from __future__ import annotations

import ast
import contextlib
import importlib
import importlib.util
import io
from pathlib import Path

import pytest

BENCHMARKS = sorted((Path(__file__).resolve().parents[1] / "benchmarks").glob("bench_*.py"))


def _package_imports(path: Path) -> list[tuple[int, str, str | None]]:
    """(line, module, name or None) of every import of the package in the script, wherever it stands."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "cable_robot":
            out += [(node.lineno, node.module, a.name) for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name, None) for a in node.names if a.name.split(".")[0] == "cable_robot"]
    return out


def test_there_are_benchmarks():
    assert len(BENCHMARKS) >= 10


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.name)
def test_every_package_name_a_benchmark_imports_exists(path):
    missing = []
    for line, module, name in _package_imports(path):
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            missing.append(f"line {line}: {module} ({exc})")
            continue
        if name is not None and name != "*" and not hasattr(mod, name):
            try:  # a submodule not imported by its package
                importlib.import_module(f"{module}.{name}")
            except ImportError:
                missing.append(f"line {line}: {module}.{name}")
    assert not missing, f"{path.name} imports what the package no longer has: {missing}"


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.name)
def test_every_benchmark_builds_its_command_line_and_offers_json(path):
    spec = importlib.util.spec_from_file_location(f"_bench_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # the scripts guard their work with __name__ == "__main__"
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as stop:
        module.main(["--help"])
    assert stop.value.code == 0
    assert "--json" in out.getvalue(), f"{path.name} has no --json"


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.name)
def test_every_benchmark_reports_a_bad_argument_in_one_line(path):
    """Run as a script, each goes through run_script: a ParameterError is one line, exit 2."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    guard = [n for n in tree.body if isinstance(n, ast.If) and "__main__" in ast.unparse(n.test)]
    assert guard, f"{path.name} has no __main__ guard"
    calls = [c for c in ast.walk(guard[0]) if isinstance(c, ast.Call) and getattr(c.func, "id", None) == "run_script"]
    assert calls and ast.literal_eval(calls[0].args[0]) == path.name, path.name


def test_run_script_turns_the_package_errors_into_one_line_and_keeps_defects(capsys):
    from cable_robot.app.exitcodes import INTERRUPTED, USAGE, run_script
    from cable_robot.errors import ParameterError

    def bad(argv):
        raise ParameterError(f"--tol must be > 0 [kg], got {argv[0]!r}", value=argv[0], name="tol")

    assert run_script("bench_x.py", bad, ["0"]) == USAGE
    assert capsys.readouterr().err == "bench_x.py: error: --tol must be > 0 [kg], got '0'\n"

    def stop(argv):
        raise KeyboardInterrupt

    assert run_script("bench_x.py", stop, []) == INTERRUPTED
    assert run_script("bench_x.py", lambda argv: 0, []) == 0

    def defect(argv):
        raise ZeroDivisionError("float division by zero")

    with pytest.raises(ZeroDivisionError):
        run_script("bench_x.py", defect, [])


def test_bench_blocklu_refuses_a_block_count_below_two():
    spec = importlib.util.spec_from_file_location("_bench_blocklu_counts", BENCHMARKS[0].parent / "bench_blocklu.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    from cable_robot.errors import ParameterError

    assert module._counts("2400, 20000") == [2400, 20000]
    for bad in ("0", "2400,1", "x", "2400,"):
        with pytest.raises(ParameterError, match="--blocks"):
            module._counts(bad)
