"""The ``cable-robot`` console script (called through ``main(argv)``)."""

import json

import numpy as np
import pytest

from cable_robot.app.cli import main

SOLVE_KEYS = ("model", "stiffness", "payload_kg", "boundary", "success", "accuracy", "max_residual",
              "peak_torque_ratio", "min_tension_N", "solve_time_s", "status", "message")


def _strict(text: str):
    """``json.loads`` that rejects NaN and Infinity."""
    return json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(f"non-strict JSON: {c}")))


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    """Run every command in a fresh directory: recordings go to the current directory by default."""
    monkeypatch.chdir(tmp_path)


def test_info_json(capsys):
    assert main(["info", "--json", "--quiet"]) == 0
    out = capsys.readouterr().out
    d = json.loads(out)
    assert d["n_cables"] == 6
    assert abs(d["platform_mass_kg"] - 2700 * np.sqrt(3) * 0.3**2 * 0.01) < 1e-6
    for end in ("x0", "xf"):
        T = np.array(d["ends"][end]["static_tensions_N"])
        assert np.all(T > 0)
        np.testing.assert_allclose(d["ends"][end]["holding_torques_Nm"], 0.05 * T, rtol=1e-12)


def test_info_text_and_other_robot(capsys):
    from cable_robot.config import bundled_robot_path

    assert main(["info", "--quiet", "--robot", str(bundled_robot_path("wide_robot"))]) == 0
    out = capsys.readouterr().out
    assert "wide_robot" in out and "holding torque" in out


def test_bad_robot_path_exits_2(capsys, tmp_path):
    assert main(["info", "--quiet", "--robot", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err


def test_negative_payload_exits_2(capsys):
    assert main(["info", "--quiet", "--payload", "-1"]) == 2
    assert "payload" in capsys.readouterr().err


def test_solve_rigid_json(capsys, tmp_path):
    assert main(["solve", "--model", "rigid", "--payload", "13", "--json", "--quiet", "--out", str(tmp_path)]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("model", "stiffness", "payload_kg", "boundary", "success", "accuracy", "max_residual",
                "peak_torque_ratio", "min_tension_N", "solve_time_s"):
        assert key in d
    assert d["success"] is True and d["accuracy"] <= 1e-6 and 0 < d["peak_torque_ratio"] <= 1
    assert (tmp_path / "result.json").exists() and (tmp_path / "result.npz").exists()


def test_solve_warns_when_a_cable_would_push(capsys):
    """With the torque-only definition (--tension off), the 13 kg flexible optimum rings the
    drive springs and pushes on a cable (about -11 N): the path is returned (exit 0) and one
    warning line says so, also with --quiet."""
    assert main(["solve", "--model", "flexible", "--payload", "13", "--json", "--quiet", "--no-rerun",
                 "--tension", "off"]) == 0
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert d["success"] is True and d["min_tension_N"] < 0
    # K = 20 at tf = 1 s is not a stiff drive: the paper's minimum effort, no damping (docs/model.md §4.2)
    assert d["drive_mode"] == {"omega_rad_s": pytest.approx(158.11, abs=0.01), "stiff": False, "damping_ratio": 0.0,
                               "work_scale": 1.0}
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "warning: the cable tension" in lines[0] and f"{d['min_tension_N']:.3g} N" in lines[0]
    assert main(["solve", "--model", "rigid", "--payload", "13", "--quiet", "--no-rerun"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_solve_not_converged_exits_nonzero(capsys):
    # 200 kg needs about ten times the stall torque just to hold: the TPBVP cannot converge
    rc = main(["solve", "--model", "rigid", "--payload", "200", "--quiet"])
    assert rc == 1
    assert "not converged" in capsys.readouterr().err


def test_a_move_too_short_fails_fast_with_a_hint_and_no_diverged_numbers(capsys):
    """tf = 0.05 s needs some 200 times the stall torque: the solve fails in a few seconds,
    the hint names the duration, and the diverged iterate's numbers (tensions of -1e10 N)
    are kept under last_iterate, never where a result's are."""
    rc = main(["solve", "--model", "rigid", "--payload", "13", "--tf", "0.05", "--json"])
    out, err = capsys.readouterr()
    d = _strict(out)
    assert rc == 1 and d["success"] is False and d["status"] in ("SINGULAR_JACOBIAN", "TOLERANCE_NOT_MET")
    assert "too short for the motors" in d["hint"] and "tf = 0.05 s" in d["hint"] and "--tf" in d["hint"]
    assert d["min_tension_N"] is None and d["peak_torque_ratio"] is None and d["max_residual"] is None
    assert d["tension"]["min_slack_mesh_N"] is None and d["tension"]["min_tension_replay_N"] is None
    assert set(d["tension"]["last_iterate"]) == {"min_slack_mesh_N", "min_slack_replay_N", "min_tension_replay_N"}
    assert d["last_iterate"]["min_tension_N"] is not None
    assert "not converged" in err and "too short" in err
    assert f"solve.rrd (the last iterate, {d['status']}: no result)" in err  # its recording says what it holds


def test_solve_hold_json(capsys):
    assert main(["solve", "--model", "rigid", "--payload", "13", "--boundary", "hold", "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["boundary"] == "hold" and d["success"] is True


def test_dlcc_json(capsys, tmp_path):
    rc = main(["dlcc", "--model", "rigid", "--method", "bisect", "--climb", "--m0", "20", "--step", "4",
               "--tol", "1.0", "--max-nodes", "1500", "--json", "--quiet", "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["success"] is True
    assert 20.0 <= d["dlcc_kg"] < d["upper_kg"] <= d["dlcc_kg"] + 1.0
    assert d["peak_torque_ratio"] > 0.99 and "accuracy" in d
    assert all(k in d for k in SOLVE_KEYS) and d["payload_kg"] == d["dlcc_kg"]
    assert (tmp_path / "dlcc.json").exists() and (tmp_path / "dlcc_path.npz").exists()
    assert (tmp_path / "dlcc.rrd").is_file()


def test_dlcc_direct_json(capsys):
    assert main(["dlcc", "--model", "rigid", "--method", "direct", "--intervals", "20", "--json", "--quiet",
                 "--no-rerun"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["method"] == "direct" and d["success"] is True and 20.0 < d["dlcc_kg"] < 30.0
    assert all(k in d for k in SOLVE_KEYS) and d["peak_torque_ratio"] > 0.99


def test_solve_writes_a_recording_unless_told_not_to(capsys, tmp_path):
    from cable_robot.app.recording import read_recording

    assert main(["solve", "--model", "rigid", "--payload", "13", "--quiet"]) == 0
    ent = read_recording(tmp_path / "solve.rrd")
    assert "/rest/rigid/13_00kg/torque/motor_1/tau" in ent
    (tmp_path / "solve.rrd").unlink()
    assert main(["solve", "--model", "rigid", "--payload", "13", "--quiet", "--no-rerun"]) == 0
    assert not list(tmp_path.glob("*.rrd"))
    assert main(["solve", "--model", "rigid", "--payload", "13", "--quiet", "--rerun", "sub/x.rrd"]) == 0
    assert (tmp_path / "sub" / "x.rrd").is_file()


def test_solve_progress_on_stderr_and_quiet(capsys):
    assert main(["solve", "--model", "rigid", "--payload", "13", "--no-rerun"]) == 0
    err = capsys.readouterr().err
    assert "solving the rigid TPBVP for 13 kg" in err
    assert main(["solve", "--model", "rigid", "--payload", "13", "--no-rerun", "--quiet", "--json"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and json.loads(cap.out)["success"] is True


def test_paper_command(capsys, tmp_path, small_study, monkeypatch):
    """The paper command: its options reach the study's configuration, and the session's small
    study (computed once, tests/conftest.py) is printed, written, recorded and viewable."""
    import cable_robot.app.study.run as study_mod

    seen = {}

    def run_study(robot, cfg, *, progress=None, jobs=1, executor=None):
        seen.update(cfg=cfg, jobs=jobs)
        return small_study

    monkeypatch.setattr(study_mod, "run_study", run_study)
    out = tmp_path / "study"
    rc = main(["paper", "--out", str(out), "--stiffness", "--boundary", "rest", "--tol", "1.0",
               "--intervals", "16", "--max-evaluations", "150000", "--jobs", "1", "--no-verify", "--json", "--quiet"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    cfg = seen["cfg"]
    assert (cfg.stiffnesses, cfg.boundaries, cfg.tol, cfg.intervals, cfg.max_evaluations, cfg.verify, cfg.time_limit) \
        == ((), ("rest",), 1.0, 16, 150000, False, None) and seen["jobs"] == 1
    d = _strict(cap.out)  # printed before it was saved; strict JSON (no NaN/Infinity), on disk too
    assert d == {k: v for k, v in _strict((out / "summary.json").read_text()).items() if k != "files"}
    assert [(r["model"], r["boundary"]) for r in d["dlcc"]] == [("rigid", "rest"), ("rigid", "hold")]
    row = d["dlcc"][0]
    assert row["indirect_success"] and row["direct_success"] and row["paper_kg"] == 22.9
    assert row["indirect_status"] == "BRACKETED" and row["search"]["tries"][0]["evaluations"] > 0
    assert (out / "table.txt").read_text().startswith("DLCC on default_robot")
    assert (out / "paper.rrd").is_file() and (out / "figures" / "fig6_torques_dlcc_rigid.png").stat().st_size > 10000
    # and it can be viewed (headless here: the command lists it and says how to open it)
    assert main(["view", str(out / "paper.rrd"), "--print"]) == 0
    assert "/paper/dlcc/rest/rigid" in capsys.readouterr().out


@pytest.mark.parametrize("argv, match", [
    (["dlcc", "--model", "rigid", "--tol", "0"], "--tol"),
    (["dlcc", "--model", "rigid", "--tol", "-1"], "--tol"),
    (["dlcc", "--model", "rigid", "--step", "0"], "--step"),
    (["dlcc", "--model", "rigid", "--max-evaluations", "0"], "--max-evaluations"),
    (["dlcc", "--model", "rigid", "--time-limit", "-5"], "--time-limit"),
    (["paper", "--tol", "0", "--no-rerun"], "--tol"),
    (["paper", "--max-evaluations", "-1", "--no-rerun"], "--max-evaluations"),
    (["dlcc", "--model", "rigid", "--max-nodes", "0", "--no-rerun"], "--max-nodes"),
    (["solve", "--model", "rigid", "--payload", "13", "--tf", "0", "--no-rerun"], "--tf"),
    (["dlcc", "--model", "rigid", "--tf", "-1", "--no-rerun"], "--tf"),
    (["paper", "--max-nodes", "1", "--no-rerun"], "--max-nodes"),
    (["dlcc", "--model", "rigid", "--refine", "--climb", "--no-rerun"], "--method direct"),
    (["dlcc", "--model", "rigid", "--method", "direct", "--tol", "0.1", "--no-rerun"], "--tol"),
    (["dlcc", "--model", "rigid", "--method", "direct", "--m0", "3", "--step", "2", "--no-rerun"], "--m0 --step"),
])
def test_misuse_exits_2_with_one_line(capsys, argv, match):
    assert main(argv + ["--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0] and "Traceback" not in err[0], err


def test_view_rejects_missing_and_corrupt_files(capsys, tmp_path):
    assert main(["view", str(tmp_path / "none.rrd")]) == 2
    assert "none.rrd does not exist: a recording is an .rrd file" in capsys.readouterr().err
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"not a recording")
    assert main(["view", str(bad)]) == 2
    assert "not a readable rerun recording" in capsys.readouterr().err


def test_view_without_display_says_how_to_open(capsys, tmp_path, monkeypatch):
    assert main(["solve", "--model", "rigid", "--payload", "13", "--quiet"]) == 0
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    capsys.readouterr()
    assert main(["view", "solve.rrd"]) == 0
    out = capsys.readouterr().out
    assert "/rest/rigid/13_00kg" in out and "rerun" in out and "cannot open a viewer" in out


def test_an_unknown_option_points_at_the_subcommand_help(capsys):
    assert main(["info", "--bogus"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["cable-robot info: error: unrecognized arguments: --bogus (see cable-robot info --help)"]


def test_an_unwritable_out_is_refused_before_the_work(capsys, tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    for argv in (["solve", "--model", "rigid", "--payload", "13"], ["dlcc", "--model", "rigid"], ["paper"]):
        assert main(argv + ["--out", str(f), "--quiet", "--no-rerun"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "existing file" in err[0], err


def test_a_failed_write_after_the_solve_keeps_the_printed_result(capsys, tmp_path, monkeypatch):
    """--out that breaks only at write time: the result is on stdout, one line says what failed."""
    import cable_robot.solvers.result as result_mod

    def fail(self, directory, stem="result", extra=None):
        raise PermissionError(13, "Permission denied", str(directory))

    monkeypatch.setattr(result_mod.TrajectoryResult, "save", fail)
    rc = main(["solve", "--model", "rigid", "--payload", "13", "--json", "--quiet", "--no-rerun",
               "--out", str(tmp_path / "o")])
    cap = capsys.readouterr()
    assert rc == 3 and json.loads(cap.out)["success"] is True
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and "could not write" in err[0] and "printed above" in err[0]


def test_direct_dlcc_writes_its_json(capsys, tmp_path):
    rc = main(["dlcc", "--model", "rigid", "--method", "direct", "--intervals", "12", "--json", "--quiet",
               "--out", str(tmp_path)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert json.loads(cap.out) == json.loads((tmp_path / "dlcc.json").read_text())
    # the direct path is saved and recorded like the indirect one
    assert (tmp_path / "dlcc_path.npz").is_file() and (tmp_path / "dlcc.rrd").is_file()


def test_dlcc_jumps_next_to_the_direct_optimum_by_default(capsys):
    rc = main(["dlcc", "--model", "rigid", "--intervals", "20", "--tol", "0.2", "--json",
               "--no-rerun", "--max-evaluations", "40000", "--max-nodes", "1500"])
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert rc == 0 and d["success"] is True, cap.err
    assert "seed at" in cap.err and "[direct rigid" in cap.err and "direct max-payload NLP" in cap.err
    assert d["tries"][1]["feasible"] and d["tries"][1]["payload"] > 22.0  # the seeded jump, not 1 kg steps
    assert d["upper_kg"] - d["dlcc_kg"] <= 0.2 + 1e-9 and len(d["tries"]) <= 7
    check = d["direct"]  # the direct value the search started from, and the cross-check
    assert check["success"] and check["status"] == "OPTIMUM" and check["dlcc_kg"] > 22.0
    assert check["relative_difference"] == pytest.approx((check["dlcc_kg"] - d["dlcc_kg"]) / check["dlcc_kg"])
    assert "cable-robot: direct DLCC" in cap.err
