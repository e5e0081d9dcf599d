"""``cable-robot info`` (cable_robot/app/info.py): :func:`info_data` against the robot's own
kinematics and statics at the task's end poses, the payload it is given, and the text and
strict-JSON reports of :func:`cmd_info`. (Cable count, platform mass and holding torques
of the JSON report: tests/test_cli.py.)"""

from __future__ import annotations

import json

import numpy as np
import pytest

from cable_robot.app.cli import main
from cable_robot.app.info import info_data


def strict_loads(text: str):
    """``json.loads`` that rejects NaN, Infinity and -Infinity."""
    def bad(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=bad)


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


@pytest.mark.parametrize("payload", [0.0, 7.5])
def test_the_ends_are_the_robots_statics_for_the_given_payload(robot, payload):
    d = info_data(robot, payload)
    r, tau_s = robot.drives.array("pulley_radius"), robot.drives.array("stall_torque")
    assert d["payload_kg"] == payload and list(d["ends"]) == ["x0", "xf"]
    for label, X in (("x0", robot.task.x0), ("xf", robot.task.xf)):
        e = d["ends"][label]
        T = robot.static_tensions(X, payload)
        assert e["pose"] == list(X)
        np.testing.assert_allclose(e["cable_lengths_m"], robot.cable_lengths(X), rtol=0, atol=0)
        np.testing.assert_allclose(e["static_tensions_N"], T, rtol=0, atol=0)
        np.testing.assert_allclose(e["torque_over_stall"], r * T / tau_s, rtol=1e-15)
    heavier = info_data(robot, payload + 5.0)["ends"]["xf"]["static_tensions_N"]
    assert np.all(np.array(heavier) > np.array(d["ends"]["xf"]["static_tensions_N"]))


def test_every_cable_and_drive_parameter_is_listed(robot):
    d = info_data(robot, robot.task.payload)
    n = robot.n
    assert [c["index"] for c in d["cables"]] == list(range(n))
    np.testing.assert_array_equal([c["base_anchor_m"] for c in d["cables"]], robot.structure.base_anchor_positions)
    np.testing.assert_array_equal([c["platform_anchor_m"] for c in d["cables"]],
                                  robot.structure.platform_anchor_positions)
    assert set(d["drives"]) == set(robot.drives.FIELDS + robot.drives.OPTIONAL)
    assert all(len(v) == n for v in d["drives"].values())
    assert [c["stall_torque_Nm"] for c in d["cables"]] == d["drives"]["stall_torque"]
    assert [c["pulley_radius_m"] for c in d["cables"]] == d["drives"]["pulley_radius"]
    assert d["task"] == {"x0": list(robot.task.x0), "xf": list(robot.task.xf), "tf_s": robot.task.tf}
    assert d["robot"] == robot.name and d["urdf"] == str(robot.config.urdf)


def test_the_json_report_is_strict_and_takes_the_tasks_payload_by_default(robot, capsys):
    assert main(["info", "--json", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""  # --quiet
    d = strict_loads(cap.out)
    assert d["payload_kg"] == robot.task.payload == 13.0
    # an unbounded max_tension (inf) is null, not Infinity
    assert np.isinf(robot.drives.array("max_tension")).all() and d["drives"]["max_tension"] == [None] * robot.n
    assert main(["info", "--json", "--quiet", "--payload", "0"]) == 0
    empty = strict_loads(capsys.readouterr().out)
    assert empty["payload_kg"] == 0.0
    assert np.all(np.array(empty["ends"]["x0"]["static_tensions_N"]) < np.array(d["ends"]["x0"]["static_tensions_N"]))


def test_the_text_report_has_a_row_per_cable_and_end(robot, capsys):
    assert main(["info", "--quiet", "--payload", "2.5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    n, m = robot.n, robot.structure.platform_mass
    assert lines[0] == f"robot {robot.name}  ({robot.config.urdf})"
    assert lines[1] == f"  cables {n}, platform mass {m:.3f} kg, payload 2.500 kg, total {m + 2.5:.3f} kg"
    # header 4 lines, a line per cable, then per end: a title, a header and a line per cable
    assert len(lines) == 4 + n + 2 * (2 + n)
    assert lines[4 + n].startswith(f"  at x0 = {list(robot.task.x0)}")
    assert lines[4 + n + 2 + n].startswith(f"  at xf = {list(robot.task.xf)}")
    T = robot.static_tensions(robot.task.xf, 2.5)
    rows = lines[-n:]
    for i, row in enumerate(rows):
        cols = row.split()
        assert int(cols[0]) == i and cols[2] == f"{T[i]:.2f}"
