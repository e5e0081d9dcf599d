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
