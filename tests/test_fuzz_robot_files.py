"""Fuzzed robot files (the edges issue): mutants of the bundled URDF and TOML.

Elements deleted, links swapped or renamed, numbers replaced by NaN, inf, negative, huge,
empty or non-numeric text, TOML values of the wrong type. Each mutant must load
(``cable-robot info`` exits 0 with strict JSON) or be refused with exit status 2 and one
line on stderr, within a time bound: never a traceback, a hang or a crash. The default
run is short and reproducible (a fixed seed: ``derandomize``, no example database); the
``slow`` run goes wide (2,000 examples).
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import tempfile
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from cable_robot.app.cli import main  # noqa: E402
from cable_robot.config import default_robot_path, robot_files  # noqa: E402

#: Longest a mutant may take to load or be refused [s]: a bound against hangs only (a valid
#: mutant runs the Pinocchio bridge once, about a second), far above any honest run.
TIME_BOUND_S = 120

_TOML, _, _URDF = robot_files(default_robot_path())
URDF_TEXT, TOML_TEXT = _URDF.read_text(), _TOML.read_text()
URDF_ELEMENTS = len(list(ET.fromstring(URDF_TEXT).iter())) - 1

#: Replacement texts of a URDF attribute.
BAD_TEXT = ["nan", "inf", "-inf", "-1", "0", "-0.5", "1e300", "-1e300", "", " ", "abc", "1 2", "1 2 3 4", "0 0 0",
            "1e-300", "NaN NaN NaN", "platform", "base"]
#: Replacement values of a TOML key.
BAD_VALUES = [math.nan, math.inf, -math.inf, -1.0, 0, 0.0, 1e300, -1e300, 1e-300, "", "abc", [], [1.0] * 5,
              [1.0] * 7, [1.0, "x"], True, {"a": 1}, 3, [[1.0]]]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_text(data: dict) -> str:
    """TOML of the robot file's shape: top-level keys, then tables of keys."""
    top = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = [f"\n[{k}]\n" + "\n".join(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
              for k, v in data.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n" + "\n".join(tables) + "\n"


@st.composite
def urdf_mutants(draw) -> str:
    root = ET.fromstring(URDF_TEXT)
    for _ in range(draw(st.integers(1, 3))):
        elements = [(parent, child) for parent in root.iter() for child in parent]
        parent, el = elements[draw(st.integers(0, len(elements) - 1))]
        op = draw(st.sampled_from(["delete", "attribute", "swap", "rename", "duplicate"]))
        if op == "delete":
            parent.remove(el)
        elif op == "attribute" and el.attrib:
            el.set(draw(st.sampled_from(sorted(el.attrib))), draw(st.sampled_from(BAD_TEXT)))
        elif op == "swap":  # a joint's parent and child links, or two links' names
            joints = root.findall("joint")
            j = joints[draw(st.integers(0, len(joints) - 1))]
            p, c = j.find("parent"), j.find("child")
            if p is not None and c is not None:
                a, b = p.get("link"), c.get("link")
                p.set("link", b or ""), c.set("link", a or "")
        elif op == "rename":
            links = root.findall("link")
            link = links[draw(st.integers(0, len(links) - 1))]
            link.set("name", draw(st.sampled_from(["world", "base", "platform", "payload", "base_anchor_0",
                                                   "platform_anchor_9", "x", ""])))
        elif op == "duplicate":
            parent.append(el)
    return ET.tostring(root, encoding="unicode")


@st.composite
def toml_mutants(draw) -> str:
    data = tomllib.loads(TOML_TEXT)
    for _ in range(draw(st.integers(1, 3))):
        paths = [(k,) for k in data] + [(k, kk) for k, v in data.items() if isinstance(v, dict) for kk in v]
        path = paths[draw(st.integers(0, len(paths) - 1))]
        holder = data if len(path) == 1 else data[path[0]]
        if draw(st.booleans()):
            del holder[path[-1]]
        else:
            holder[path[-1]] = draw(st.sampled_from(BAD_VALUES))
    return toml_text(data)


@st.composite
def robot_mutants(draw) -> tuple[str, str]:
    which = draw(st.sampled_from(["urdf", "toml", "both"]))
    urdf = draw(urdf_mutants()) if which != "toml" else URDF_TEXT
    toml = draw(toml_mutants()) if which != "urdf" else TOML_TEXT
    return urdf, toml


class _Hang(Exception):
    pass


@contextlib.contextmanager
def _time_bound(seconds: int):
    def expire(*_):
        raise _Hang(f"no answer in {seconds} s")

    old = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def check_mutant(urdf: str, toml: str, capsys) -> None:
    """Load one mutant with ``cable-robot info --json``: exit 0 with strict JSON, or 2 in one line."""
    with tempfile.TemporaryDirectory(prefix="fuzz-") as tmp:
        (Path(tmp) / "default_robot.urdf").write_text(urdf)
        (Path(tmp) / "robot.toml").write_text(toml)
        capsys.readouterr()
        with _time_bound(TIME_BOUND_S):
            rc = main(["info", "--robot", str(Path(tmp) / "robot.toml"), "--json", "--quiet"])
        out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out, err
    if rc == 0:
        json.loads(out, parse_constant=lambda t: (_ for _ in ()).throw(ValueError(t)))
    else:
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and lines[0].startswith("cable-robot info: error: "), (rc, err)


COMMON = dict(deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@settings(max_examples=40, **COMMON)
@given(robot_mutants())
def test_a_mutated_robot_loads_or_is_refused_in_one_line(capsys, mutant):
    check_mutant(*mutant, capsys)


@pytest.mark.slow
@settings(max_examples=2000, **COMMON)
@given(robot_mutants())
def test_two_thousand_mutated_robots_load_or_are_refused_in_one_line(capsys, mutant):
    check_mutant(*mutant, capsys)


def test_the_unmutated_files_load(capsys):
    """The harness itself: the bundled files, written back by it, load (exit 0)."""
    check_mutant(URDF_TEXT, toml_text(tomllib.loads(TOML_TEXT)), capsys)
