"""The sweep's points: list parsing, the grid, keys, and robot files that travel to workers."""

from __future__ import annotations

import dataclasses
import pickle

import pytest

from cable_robot.app.robot_spec import RobotSpec
from cable_robot.app.sweep.points import (SweepPoint, grid, parse_boundaries, parse_durations,
                                          parse_stiffnesses)
from cable_robot.config import bundled_robot_path, robot_files
from cable_robot.errors import ParameterError


def test_lists_parse_with_rigid_and_drop_duplicates():
    assert parse_stiffnesses("2, 5,rigid,5,RIGID") == (2.0, 5.0, None)
    assert parse_durations("0.5,1,2") == (0.5, 1.0, 2.0)
    assert parse_durations("0.5:2:0.25") == (0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0)
    assert parse_durations("1, 0.6:1.2:0.3") == (1.0, 0.6, 0.9, 1.2)  # a range's values meet written ones
    assert parse_boundaries("rest,hold,rest") == ("rest", "hold")
    assert parse_boundaries("both") == parse_boundaries("Hold,REST,both") [::-1] == ("rest", "hold")


@pytest.mark.parametrize("fn, text, words", [
    (parse_stiffnesses, "5,-2", ("--stiffness", "'-2'", "> 0", "'rigid'")),
    (parse_stiffnesses, "5,,rigid", ("--stiffness", "empty")),
    (parse_stiffnesses, "stiff", ("--stiffness", "'stiff'")),
    (parse_durations, "1,0", ("--tf", "'0'", "[s]")),
    (parse_durations, "1,nan", ("--tf", "'nan'")),
    (parse_durations, "2:0.5:0.25", ("--tf", "start < stop")),
    (parse_durations, "0.5:2", ("--tf", "start:stop:step")),
    (parse_durations, "0.5:2:0", ("--tf", "'0'")),
    (parse_durations, "0.1:100:0.001", ("--tf", "at most 200")),
    (parse_boundaries, "rest,held", ("--boundary", "'held'", "'rest'", "'hold'")),
])
def test_bad_lists_are_parameter_errors_naming_the_value(fn, text, words):
    with pytest.raises(ParameterError) as exc:
        fn(text)
    assert isinstance(exc.value, ValueError)
    for w in words:
        assert w in str(exc.value)


def test_grid_is_the_cartesian_product_in_order():
    a, b = RobotSpec.read(), RobotSpec.read(bundled_robot_path("wide_robot"))
    pts = grid([a, b], (20.0, None), (1.0, 2.0), ("rest", "hold"))
    assert len(pts) == 16 and len({p.key for p in pts}) == 16
    assert [p.model for p in pts[:8:2]] == ["K=20", "K=20", "rigid", "rigid"]
    assert {p.robot.name for p in pts} == {"default_robot", "wide_robot"}
    assert pts[0].key == f"{a.ident}/K=20/tf=1/rest" and pts[0].kind == "flexible" and pts[4].kind == "rigid"
    # no duration: each robot's own task duration
    assert {p.tf for p in grid([a], (None,), None, ("rest",))} == {a.tf} == {1.0}


def test_grid_refuses_empty_axes_and_the_same_robot_twice():
    a = RobotSpec.read()
    with pytest.raises(ParameterError, match="stiffness axis is empty"):
        grid([a], (), (1.0,), ("rest",))
    with pytest.raises(ParameterError, match="same robot twice"):
        grid([a, RobotSpec.read()], (None,), (1.0,), ("rest",))


def test_points_check_their_values():
    a = RobotSpec.read()
    with pytest.raises(ParameterError, match="stiffness"):
        SweepPoint(a, -1.0, 1.0, "rest")
    with pytest.raises(ParameterError, match="tf"):
        SweepPoint(a, None, 0.0, "rest")
    with pytest.raises(ParameterError, match="boundary"):
        SweepPoint(a, None, 1.0, "held")


def test_soft_drives_rank_first():
    a = RobotSpec.read()
    ranks = [SweepPoint(a, k, 1.0, b).cost_rank for k, b in ((5.0, "rest"), (5.0, "hold"), (200.0, "rest"),
                                                            (None, "rest"), (None, "hold"))]
    assert ranks == sorted(ranks, reverse=True)


def test_a_point_knows_whether_its_drive_is_stiff(robot):
    """omega tf > 200 rad (docs/model.md §4.2; omega = sqrt(K / j'), j' = 8e-4 kg m^2 on the bundled robot)."""
    a = RobotSpec.read()
    assert not SweepPoint(a, None, 1.0, "rest").stiff(robot)
    assert not SweepPoint(a, 20.0, 1.0, "rest").stiff(robot)  # 158 rad
    assert SweepPoint(a, 200.0, 1.0, "rest").stiff(robot)  # 500 rad
    assert not SweepPoint(a, 200.0, 0.3, "rest").stiff(robot)  # 150 rad


def test_the_key_follows_the_robot_contents(tmp_path):
    src = bundled_robot_path("default_robot")
    toml, _, urdf = robot_files(src)
    (tmp_path / urdf.name).write_text(urdf.read_text())
    (tmp_path / toml.name).write_text(toml.read_text())
    same = RobotSpec.read(tmp_path / toml.name)
    assert same.digest == RobotSpec.read(src).digest  # a copy is the same robot
    (tmp_path / toml.name).write_text(toml.read_text().replace("stall_torque = 2.84", "stall_torque = 3.0"))
    assert RobotSpec.read(tmp_path / toml.name).digest != same.digest


def test_a_spec_loads_where_its_file_is_missing(tmp_path):
    """A worker on another machine: the texts are written to a temporary copy."""
    spec = RobotSpec.read()
    assert spec.local_path() == RobotSpec.read().local_path() == robot_files(bundled_robot_path("default_robot"))[0]
    remote = pickle.loads(pickle.dumps(dataclasses.replace(spec, path=str(tmp_path / "elsewhere" / "r.toml"))))
    copy = remote.local_path()
    assert copy != spec.local_path() and copy.is_file()
    toml, _, urdf = robot_files(copy)
    assert urdf.parent == copy.parent and urdf.read_text() == spec.urdf_text
    assert RobotSpec.read(copy).tf == spec.tf


def test_goals_and_a_start_name_their_points():
    spec = RobotSpec.read(None)
    goals = [(0.1, 0.1, 1.8, 0, 0, 0), (0.0, 0.2, 1.5, 0, 0, 0)]
    pts = grid([spec], [None], [1.0], ["rest"], goals, start=(0.0, 0.0, 1.6, 0, 0, 0))
    assert [p.goal for p in pts] == [tuple(float(v) for v in g) for g in goals]
    assert pts[0].key.endswith("/rest/start=0,0,1.6,0,0,0/goal=0.1,0.1,1.8,0,0,0")
    assert len({p.key for p in pts}) == 2 and "," not in pts[0].slug and "=" not in pts[0].slug
    assert grid([spec], [None], [1.0], ["rest"])[0].goal is None  # a sweep keeps the task's poses
    assert pickle.loads(pickle.dumps(pts[0])) == pts[0]
    for bad in ((0.1, float("nan")), ("a", 1), ()):
        with pytest.raises(ParameterError, match="goal must be a pose of finite numbers"):
            SweepPoint(spec, None, 1.0, "rest", goal=bad)
