"""The exception hierarchy (cable_robot/errors.py) and its use across the package."""

from __future__ import annotations

import ast
import builtins
import pickle

import pytest

import cable_robot.errors as E
from cable_robot.names import Boundary, DriveKind, boundary, drive_kind
from test_layers import package_modules

#: Errors about bad input: each raise must carry the offending value.
BAD_INPUT = {"ParameterError", "RobotDescriptionError", "PoseError", "SingularPoseError", "NegativeTensionError"}
#: Builtins a module may still raise: protocol errors that Python itself expects.
PROTOCOL = {"AttributeError", "SystemExit", "KeyboardInterrupt"}  # module __getattr__; the CLI's exit status; SIGTERM as an interrupt


def test_bad_input_errors_are_value_errors_and_carry_the_value():
    for cls in (E.ParameterError, E.RobotDescriptionError, E.PoseError, E.SingularPoseError, E.NegativeTensionError):
        assert issubclass(cls, E.CableRobotError) and issubclass(cls, ValueError)
        exc = cls("tol must be > 0, got 0", value=0.0, name="tol")
        assert (exc.value, exc.name, str(exc)) == (0.0, "tol", "tol must be > 0, got 0")
    assert issubclass(E.NotFoundError, KeyError) and str(E.NotFoundError("no row 'x'")) == "no row 'x'"
    assert issubclass(E.SerialisationError, TypeError) and issubclass(E.MissingDependencyError, ImportError)
    assert issubclass(E.CompilerNotFoundError, E.BuildError) and not issubclass(E.BuildError, ValueError)


def test_errors_survive_pickling_across_processes():
    """Study workers send exceptions back through pickle: the message must survive."""
    exc = pickle.loads(pickle.dumps(E.ParameterError("bad K", value=-1.0, name="K")))
    assert isinstance(exc, E.ParameterError) and str(exc) == "bad K"


def _raises(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
            func = node.exc.func
            name = func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else None
            yield node, name, node.exc


def test_every_deliberate_raise_is_in_the_hierarchy_with_its_value():
    hierarchy = {n for n, v in vars(E).items() if isinstance(v, type) and issubclass(v, E.CableRobotError)}
    bad = []
    for mod, path in package_modules().items():
        for node, name, call in _raises(ast.parse(path.read_text())):
            where = f"{mod}:{node.lineno} raises {name}"
            if name in hierarchy:
                if name in BAD_INPUT and not any(k.arg == "value" for k in call.keywords):
                    bad.append(where + " without value=")
            elif name in PROTOCOL or name in (None, "cls"):
                continue
            elif hasattr(builtins, name or ""):
                bad.append(where + ", a builtin outside the hierarchy")
    assert not bad, "\n".join(bad)


def test_the_raise_check_can_fail():
    tree = ast.parse("def f(x):\n    raise ValueError(f'bad {x}')\n")
    assert [name for _, name, _ in _raises(tree)] == ["ValueError"]


@pytest.mark.parametrize("parse, cls, good", [(drive_kind, DriveKind, "flexible"), (boundary, Boundary, "hold")])
def test_names_are_validated_once_with_the_allowed_values(parse, cls, good):
    assert parse(good) is cls(good) and parse(cls(good)) is cls(good) and parse(good) == good
    with pytest.raises(E.ParameterError, match="must be one of") as exc:
        parse("nonsense")
    assert exc.value.value == "nonsense" and all(m.value in str(exc.value) for m in cls)
    with pytest.raises(E.ParameterError):
        parse(None)
