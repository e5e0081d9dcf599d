"""``cable-robot sweep`` (cable_robot/app/sweep/command.py) without a solve: its options,
the misuse it refuses (status 2, one line, before any robot is built or compiled), an
``OUT`` that belongs to other settings or another driver, and, with the sweep itself
replaced by a stand-in, what the command prints, writes and exits with for each outcome.
(Bad lists, a missing robot, ``--workers 0`` and an ``--out`` that is a file:
tests/test_sweep.py; real sweeps: tests/test_sweep.py.)"""

from __future__ import annotations

from pathlib import Path

import pytest

from cable_robot.app import exitcodes
from cable_robot.app.cli import main
from cable_robot.app.robot_spec import RobotSpec
from cable_robot.app.sweep.points import grid
from cable_robot.app.sweep.run import SweepResult
from cable_robot.app.sweep.store import PointStore, to_table
from cable_robot.app.sweep.worker import SweepSettings, point_fields
from cable_robot.config import default_robot_path

from test_faults import one_line, strict_loads  # noqa: E402 - the one definition of both checks

SCHEDULER = ["--scheduler", "tcp://127.0.0.1:9"]  # no local cluster, so no compile; the stand-in never connects


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the default --out is ./sweep


@pytest.fixture
def no_robot(monkeypatch):
    """Fail the test if the command builds a robot or compiles anything."""
    import cable_robot.app.sweep.command as command
    import cable_robot.codegen.loader as loader

    def load_robot(*args, **kwargs):
        raise AssertionError("a robot was built")

    def precompile_for(*args, **kwargs):
        raise AssertionError("something was compiled")

    monkeypatch.setattr(loader, "load_robot", load_robot)
    monkeypatch.setattr(command, "precompile_for", precompile_for)


@pytest.fixture
def no_sweep(monkeypatch):
    import cable_robot.app.sweep.run as run

    def run_sweep(*args, **kwargs):
        raise AssertionError("the sweep started")

    monkeypatch.setattr(run, "run_sweep", run_sweep)


@pytest.fixture
def stand_in(monkeypatch):
    """``stand_in(status=..., **result_fields)``: run_sweep replaced by one that records its
    arguments and returns a row of that status per point (or of ``statuses``, in order)."""
    import cable_robot.app.sweep.run as run

    seen: dict = {}

    def arm(status: str = "ok", statuses=None, **fields):
        def run_sweep(points, executor=None, **kwargs):
            seen.update(points=points, executor=executor, **kwargs)
            st = statuses or [status] * len(points)
            records = [point_fields(p) | {"status": s, "indirect_kg": 20.0, "direct_kg": 20.1, "wall_s": 1.0}
                       for p, s in zip(points, st)]
            res = dict(table=to_table(records), total=len(points), computed=len(points), skipped=0,
                       failed=sum(s == "failed" for s in st), interrupted=False, wall_time_s=0.5, out=kwargs["out"])
            return SweepResult(**(res | fields))

        monkeypatch.setattr(run, "run_sweep", run_sweep)
        return seen

    return arm


# ---------------------------------------------------------------------------------- misuse
@pytest.mark.parametrize("args, words", [
    (["--tol", "0"], ("--tol", "'0'", "> 0")),
    (["--intervals", "3"], ("--intervals", "'3'", ">= 4")),
    (["--max-nodes", "1"], ("--max-nodes", "'1'", ">= 2")),
    (["--max-evaluations", "0"], ("--max-evaluations", "'0'", ">= 1")),
    (["--time-limit", "-1"], ("--time-limit", "'-1'", "> 0")),
    (["--workers", "two"], ("--workers", "'two'")),
    (["--bvp", "fast"], ("--bvp", "invalid choice", "'fast'")),
    (["--tension", "maybe"], ("--tension", "invalid choice", "'maybe'")),
    (["--rerun", "s.rrd", "--no-rerun"], ("--no-rerun", "not allowed with", "--rerun")),
    (["--boundary", ""], ("--boundary", "empty entries")),
    (["--tf", "-1"], ("--tf", "'-1'", "> 0 [s]")),
    (["--stiffness", "rigid,inf"], ("--stiffness", "'inf'", "'rigid'")),
    (["--robot", str(default_robot_path()), str(default_robot_path())], ("same robot twice", "default_robot-")),
    (["--bogus"], ("unrecognized arguments: --bogus", "cable-robot sweep --help")),
])
def test_misuse_exits_2_in_one_line_before_anything_starts(capsys, tmp_path, no_robot, no_sweep, args, words):
    assert main(["sweep", "--quiet", *args]) == exitcodes.USAGE
    cap = capsys.readouterr()
    line = one_line(cap.err)
    assert line.startswith("cable-robot sweep: error: ") and cap.out == ""
    assert all(w in line for w in words), line
    assert list(tmp_path.iterdir()) == []  # no --out directory, no recording


def test_a_robot_file_without_a_duration_is_refused_naming_the_file(capsys, tmp_path, no_robot, no_sweep):
    text = default_robot_path().read_text()
    (tmp_path / "r.urdf").write_text(default_robot_path().with_suffix(".urdf").read_text())
    (tmp_path / "r.toml").write_text(text.replace('"default_robot.urdf"', '"r.urdf"').replace("tf = 1.0", ""))
    assert main(["sweep", "--quiet", "--robot", "r.toml"]) == exitcodes.USAGE
    line = one_line(capsys.readouterr().err)
    assert f"{tmp_path / 'r.toml'}: [task] needs tf" in line


def test_an_out_of_other_settings_is_refused_before_any_compile(capsys, tmp_path, no_robot, no_sweep):
    """Points of other settings are not mixed in: the rerun is refused, saying which setting
    differs and how to go on, and the directory's manifest is kept."""
    out = tmp_path / "s"
    first = PointStore(out, SweepSettings(tol=1.0))
    first.add({"key": "a", "robot": "r", "robot_id": "r-1", "robot_file": "/r.toml", "model": "rigid",
               "stiffness": None, "tf": 1.0, "boundary": "rest", "status": "ok", "attempt": 1,
               "settings": SweepSettings(tol=1.0).fingerprint()})
    first.close()
    manifest = (out / "sweep.json").read_text()
    assert main(["sweep", "--quiet", "--out", str(out), "--tol", "0.5"]) == exitcodes.USAGE
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"cable-robot sweep: error: {out} holds sweep points computed with other settings")
    assert "tol 1.0 there, 0.5 now" in line and "give a new --out" in line
    assert (out / "sweep.json").read_text() == manifest


def test_a_second_driver_on_the_same_out_is_refused(capsys, tmp_path, no_robot, no_sweep):
    out = tmp_path / "s"
    first = PointStore(out, SweepSettings())
    try:
        assert main(["sweep", "--quiet", "--out", str(out)]) == exitcodes.USAGE
    finally:
        first.close()
    line = one_line(capsys.readouterr().err)
    assert line == (f"cable-robot sweep: error: another sweep is writing into {out}; wait for it to finish, or "
                    "give a new --out")


# ---------------------------------------------------------------------------------- options
def test_the_options_make_the_grid_and_the_settings_of_the_sweep(capsys, tmp_path, no_robot, stand_in):
    seen = stand_in()
    out = tmp_path / "o"
    rc = main(["sweep", *SCHEDULER, "--stiffness", "5,rigid,5", "--tf", "1,2", "--boundary", "both", "--tol", "0.5",
               "--intervals", "30", "--max-nodes", "500", "--max-evaluations", "1000", "--time-limit", "9",
               "--bvp", "scipy", "--tension", "off", "--refine-direct", "--retry-failed", "--out", str(out),
               "--no-figures", "--no-rerun", "--json", "--quiet"])
    cap = capsys.readouterr()
    assert rc == exitcodes.OK and cap.err == ""
    assert seen["settings"] == SweepSettings(tol=0.5, intervals=30, refine_direct=True, max_nodes=500, bvp="scipy",
                                             max_evaluations=1000, time_limit=9.0, tension=False)
    spec = RobotSpec.read()
    assert seen["points"] == grid([spec], (5.0, None), (1.0, 2.0), ("rest", "hold"))
    assert (seen["executor"], seen["out"], seen["retry_failed"], seen["progress"]) == (SCHEDULER[1], out, True, False)
    summary = strict_loads(cap.out)
    assert summary["points"] == 8 and len(summary["rows"]) == 8 and summary["out"] == str(out)
    assert (out / "table.txt").read_text().splitlines()[2].startswith("default_robot")
    assert not (out / "figures").exists() and not list(tmp_path.rglob("*.rrd"))


def test_a_local_sweep_compiles_what_its_points_need_unless_all_are_done(capsys, tmp_path, monkeypatch, stand_in):
    import cable_robot.app.sweep.command as command
    import cable_robot.codegen.loader as loader

    compiles, loads = [], []
    monkeypatch.setattr(loader, "load_robot", lambda path, progress=None: loads.append(path) or f"robot:{path}")
    monkeypatch.setattr(command, "precompile_for",
                        lambda robot, kinds, boundaries, say, direct=False, spring=False: compiles.append(
                            (robot, set(kinds), set(boundaries), direct, spring)))
    seen = stand_in()
    argv = ["sweep", "--stiffness", "rigid", "--tf", "1", "--boundary", "hold", "--workers", "1", "--no-figures",
            "--no-rerun", "--out", "s"]
    assert main(argv) == exitcodes.OK
    err = capsys.readouterr().err
    assert "cable-robot sweep: 1 point (1 robot) on a local Dask cluster of 1 worker; results go to s/" in err
    spec = RobotSpec.read()
    assert loads == [spec.path] and compiles == [(f"robot:{spec.path}", {"rigid"}, {"hold"}, True, False)]
    assert seen["workers"] == 1 and seen["executor"] is None
    store = PointStore(tmp_path / "s", seen["settings"])  # the point is done: the rerun compiles nothing
    for p in seen["points"]:
        store.add(point_fields(p) | {"status": "ok", "settings": seen["settings"].fingerprint()})
    store.close()
    assert main(argv + ["--quiet"]) == exitcodes.OK and len(compiles) == 1


def test_a_coarse_grid_warns_also_when_quiet(capsys, no_robot, stand_in):
    stand_in()
    assert main(["sweep", *SCHEDULER, "--stiffness", "rigid", "--boundary", "rest", "--intervals", "10",
                 "--no-figures", "--no-rerun", "--quiet"]) == exitcodes.OK
    line = one_line(capsys.readouterr().err)
    assert line.startswith("cable-robot sweep: warning: --intervals 10 under-resolves the direct DLCC")


# ---------------------------------------------------------------------------------- outcomes
BASE = ["sweep", *SCHEDULER, "--stiffness", "rigid", "--tf", "1,2", "--boundary", "rest", "--quiet"]


def test_points_that_did_not_converge_exit_1_with_the_table_written(capsys, tmp_path, no_robot, stand_in):
    stand_in(statuses=["ok", "unconverged"])
    assert main([*BASE, "--out", "s", "--no-figures", "--no-rerun"]) == exitcodes.FAILED
    cap = capsys.readouterr()
    assert "unconverged" in cap.out and "ok" in cap.out
    assert one_line(cap.err) == ("cable-robot sweep: 1 of 2 points did not converge, failed, or gave two DLCC more "
                                 "than 1% apart; see the table")
    assert (tmp_path / "s" / "table.txt").read_text() == cap.out


def test_a_sweep_stopped_early_exits_1_and_says_how_to_go_on(capsys, tmp_path, no_robot, stand_in):
    stand_in(aborted="CommClosedError: scheduler lost")
    assert main([*BASE, "--out", "s"]) == exitcodes.FAILED
    cap = capsys.readouterr()
    assert "rigid" in cap.out
    assert one_line(cap.err) == ("cable-robot sweep: stopped early: CommClosedError: scheduler lost; rerun the "
                                 "same command to go on")
    assert not (tmp_path / "s" / "table.txt").exists() and not list(tmp_path.rglob("*.rrd"))


def test_an_interrupted_sweep_exits_130_and_reports_an_unsaved_table(capsys, tmp_path, no_robot, stand_in):
    stand_in(interrupted=True, not_saved="cannot write s/points.parquet: [Errno 28] No space left on device")
    assert main([*BASE, "--out", "s", "--json"]) == exitcodes.INTERRUPTED
    cap = capsys.readouterr()
    assert strict_loads(cap.out)["interrupted"] is True
    assert one_line(cap.err) == ("cable-robot sweep: error: cannot write s/points.parquet: [Errno 28] No space left "
                                 "on device; the results are printed above")
    assert not (tmp_path / "s" / "table.txt").exists()


def test_a_table_that_could_not_be_stored_exits_3_after_printing_it(capsys, tmp_path, no_robot, stand_in):
    stand_in(not_saved="cannot write s/points.parquet: [Errno 13] Permission denied")
    assert main([*BASE, "--out", "s"]) == exitcodes.NOT_SAVED
    cap = capsys.readouterr()
    assert cap.out.startswith("robot") and "rigid" in cap.out
    assert one_line(cap.err) == ("cable-robot sweep: error: cannot write s/points.parquet: [Errno 13] Permission "
                                 "denied; the results are printed above")
    assert not (tmp_path / "s" / "table.txt").exists()


def test_a_failed_table_write_exits_3_after_the_verdict_and_skips_the_rest(capsys, tmp_path, monkeypatch, no_robot,
                                                                           stand_in):
    import cable_robot.app.sweep.command as command
    import cable_robot.app.sweep.report as report

    def deny(path, text):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(command, "write_text_atomic", deny)
    monkeypatch.setattr(report, "write_figures", lambda *a, **k: pytest.fail("figures written after a failed write"))
    monkeypatch.setattr(report, "record_sweep", lambda *a, **k: pytest.fail("recorded after a failed write"))
    stand_in(statuses=["ok", "failed"])
    assert main([*BASE, "--out", "s"]) == exitcodes.NOT_SAVED
    cap = capsys.readouterr()
    assert "failed" in cap.out
    verdict, error = cap.err.strip().splitlines()  # the verdict first, then what could not be written
    assert verdict.startswith("cable-robot sweep: 1 of 2 points did not converge")
    assert error.startswith("cable-robot sweep: error: could not write the sweep's table into s (")
    assert "Permission denied" in error and error.endswith("; the results are printed above")


def test_the_recording_goes_where_asked_and_its_failure_exits_3(capsys, tmp_path, monkeypatch, no_robot, stand_in):
    import cable_robot.app.sweep.report as report

    written = []
    monkeypatch.setattr(report, "record_sweep", lambda records, out, path, say=None: written.append(path) or path)
    stand_in()
    assert main([*BASE, "--out", "s", "--no-figures"]) == exitcodes.OK  # default: sweep.rrd in --out
    assert main([*BASE, "--out", "s", "--no-figures", "--rerun", "elsewhere.rrd"]) == exitcodes.OK
    assert written == [Path("s") / "sweep.rrd", Path("elsewhere.rrd")]
    capsys.readouterr()

    def broken(records, out, path, say=None):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report, "record_sweep", broken)
    assert main([*BASE, "--out", "s", "--no-figures", "--rerun", "r.rrd"]) == exitcodes.NOT_SAVED
    cap = capsys.readouterr()
    assert "rigid" in cap.out and (tmp_path / "s" / "table.txt").is_file()
    line = one_line(cap.err)
    assert line.startswith("cable-robot sweep: error: could not write the rerun recording r.rrd (")
    assert "No space left on device" in line and "--no-rerun" in line
