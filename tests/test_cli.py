"""The ``cable-robot`` console script (called through ``main(argv)``)."""

import json

import numpy as np

from cable_robot.cli import main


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


def test_solve_not_converged_exits_nonzero(capsys):
    # 200 kg needs about ten times the stall torque just to hold: the TPBVP cannot converge
    rc = main(["solve", "--model", "rigid", "--payload", "200", "--quiet"])
    assert rc == 1
    assert "not converged" in capsys.readouterr().err


def test_solve_hold_json(capsys):
    assert main(["solve", "--model", "rigid", "--payload", "13", "--boundary", "hold", "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["boundary"] == "hold" and d["success"] is True


def test_dlcc_json(capsys, tmp_path):
    rc = main(["dlcc", "--model", "rigid", "--method", "bisect", "--m0", "20", "--step", "4",
               "--tol", "1.0", "--max-nodes", "1500", "--json", "--quiet", "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["success"] is True
    assert 20.0 <= d["dlcc_kg"] < d["upper_kg"] <= d["dlcc_kg"] + 1.0
    assert d["peak_torque_ratio"] > 0.99 and "accuracy" in d
    assert (tmp_path / "dlcc.json").exists() and (tmp_path / "dlcc_path.npz").exists()


def test_dlcc_direct_json(capsys):
    assert main(["dlcc", "--model", "rigid", "--method", "direct", "--intervals", "20", "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["method"] == "direct" and d["success"] is True and 20.0 < d["dlcc_kg"] < 30.0
