"""The import contract: one-way layers model <- codegen <- solvers <- app.

Every ``import`` and ``from ... import`` in the package's source (module level or inside
functions) is read with :mod:`ast`, resolved to an absolute module name, and checked
against the layer order. The package façade ``cable_robot/__init__.py`` re-exports
``load_robot`` lazily and is exempt. The contract is also checked to be able to fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import cable_robot

#: Layer of each subpackage; the top-level modules of ``cable_robot`` are the model (0).
LAYERS = {"cable_robot.design": 0, "cable_robot.codegen": 1, "cable_robot.solvers": 2, "cable_robot.app": 3}
NAMES = {0: "model", 1: "codegen", 2: "solvers", 3: "app"}


def layer(module: str) -> int | None:
    """Layer of a ``cable_robot`` module, None for a module outside the package."""
    if module != "cable_robot" and not module.startswith("cable_robot."):
        return None
    for pkg, k in LAYERS.items():
        if module == pkg or module.startswith(pkg + "."):
            return k
    return 0


#: Packages: a module of one of them resolves ``from . import`` against it (its own name for
#: an ``__init__``).
PACKAGES: set[str] = set()


def package_modules() -> dict[str, Path]:
    """Installed module name -> source file, for every module of the package and its subpackages."""
    root = Path(cable_robot.__file__).resolve().parent
    out = {}
    for pkg in ["cable_robot", *LAYERS]:
        mod = __import__(pkg, fromlist=["_"])
        base = Path(mod.__file__).resolve().parent
        for f in sorted(base.rglob("*.py")):
            if f.parent != base and pkg == "cable_robot":  # app/ is a layer of its own, listed in LAYERS
                continue
            parts = [pkg, *f.relative_to(base).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
                PACKAGES.add(".".join(parts))
            out[".".join(parts)] = f
    assert out and root.is_dir()
    return out


def imports_of(module: str, source: str) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in ``source`` of ``module``."""
    package = module if module in ["cable_robot", *LAYERS, *PACKAGES] else module.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            if node.module is None:  # from . import x: x is a module of that package
                found += [(node.lineno, f"{target}.{a.name}") for a in node.names]
            else:
                found.append((node.lineno, target))
    return found


def violations(module: str, source: str) -> list[str]:
    """The imports of ``module`` that reach a higher layer."""
    own = layer(module)
    bad = []
    for line, target in imports_of(module, source):
        k = layer(target)
        if k is not None and k > own:
            bad.append(f"{module}:{line} ({NAMES[own]}) imports {target} ({NAMES[k]})")
    return bad


def test_every_layer_imports_only_the_layers_below_it():
    mods = package_modules()
    assert {"cable_robot.robot", "cable_robot.codegen.loader", "cable_robot.solvers.tpbvp",
            "cable_robot.solvers.bvp.collocation", "cable_robot.app.cli"} <= set(mods)
    bad = [v for m, f in mods.items() if m != "cable_robot" for v in violations(m, f.read_text())]
    assert not bad, "layer order model <- codegen <- solvers <- app broken:\n" + "\n".join(bad)


def test_the_package_imports_nothing_from_the_old_top_level_names():
    """codegen and solvers are installed as cable_robot.codegen / cable_robot.solvers only."""
    for m, f in package_modules().items():
        for line, target in imports_of(m, f.read_text()):
            assert target.split(".")[0] not in ("solvers", "codegen"), f"{m}:{line} imports {target}"


@pytest.mark.parametrize("module, line", [
    ("cable_robot.solvers.tpbvp", "from cable_robot.app.cli import main"),
    ("cable_robot.solvers.dlcc", "    from ..app.study import run_study"),
    ("cable_robot.robot", "from .codegen.loader import load_robot"),
    ("cable_robot.codegen.compiler", "from ..solvers import result"),
])
def test_the_contract_catches_an_upward_import(module, line):
    source = package_modules()[module].read_text()
    if line.startswith(" "):
        source += "\n\ndef _f():\n" + line + "\n"
    else:
        source += "\n" + line + "\n"
    assert violations(module, source), line


def test_model_import_does_not_pull_in_code_generation():
    import subprocess
    import sys

    code = ("import sys, cable_robot, cable_robot.robot, cable_robot.drives, cable_robot.statics; "
            "print(sorted(m for m in sys.modules if m.startswith('cable_robot.') and "
            "m.split('.')[1] in ('codegen', 'solvers', 'app')))")
    out = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
