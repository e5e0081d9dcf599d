"""``cable-robot design``: misuse, and a certified run on a one-parameter space, whose
optimised robot loads as it is and whose recording reads back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cable_robot.app.cli import main
from cable_robot.config import default_robot_path


@pytest.fixture()
def radius_file(tmp_path) -> Path:
    f = tmp_path / "radius.toml"
    f.write_text(f'robot = "{default_robot_path()}"\nkind = "circle"\n[base]\nradius = [0.8, 1.2]\n')
    return f


def test_design_misuse_exits_2_in_one_line(radius_file, tmp_path, capsys):
    assert main(["design", str(radius_file), "--optimiser", "newton", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--optimiser" in err and "newton" in err and len(err.splitlines()) == 1
    assert main(["design", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert "does not exist" in err and len(err.splitlines()) == 1
    bad = tmp_path / "bad.toml"
    bad.write_text(f'robot = "{default_robot_path()}"\n[base]\nradius = [1.2, 0.8]\n')
    assert main(["design", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "lower < upper" in capsys.readouterr().err


@pytest.mark.parametrize("extra, match", [
    (["--stiffness", "5"], "--stiffness 5 applies to --model flexible"),
    (["--name", "../escaped"], "--name '../escaped'"),
    (["--scheduler", "tcp://localhost:1"], "--scheduler applies to --optimiser cmaes with --evaluate sweep"),
    (["--optimiser", "cmaes", "--workers", "2"], "--workers applies to --optimiser cmaes with --evaluate sweep"),
    (["--optimiser", "gradient,gradient"], "--optimiser takes"),
])
def test_an_option_that_does_not_apply_is_refused_before_any_work(radius_file, tmp_path, capsys, extra, match):
    assert main(["design", str(radius_file), "--out", str(tmp_path / "o"), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_the_gradient_nlp_on_a_redundant_robot_says_to_use_cmaes(tmp_path, capsys):
    from cable_robot.config import bundled_robot_path

    f = tmp_path / "pm.toml"
    f.write_text(f'robot = "{bundled_robot_path("point_mass_robot")}"\n[base]\nradius = [0.8, 1.2]\n')
    assert main(["design", str(f), "--optimiser", "gradient,cmaes", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "4 cables for 3 coordinates" in err and "use --optimiser cmaes" in err and len(err.splitlines()) == 1


def test_design_run_writes_a_robot_that_loads_and_a_recording_that_reads_back(robot, radius_file, tmp_path, capsys):
    import cable_robot
    from cable_robot.app.recording import read_recording

    out = tmp_path / "run"
    rc = main(["design", str(radius_file), "--intervals", "12", "--tol", "0.5", "--out", str(out), "--json",
               "--quiet", "--name", "small_base"])
    printed = json.loads(capsys.readouterr().out)
    assert rc == 0, printed["message"]
    assert printed["success"] and printed["chosen"] == "gradient"
    after, before = printed["after"], printed["before"]
    assert after["parameters"]["base.radius"] == pytest.approx(0.8, abs=1e-6)
    assert after["direct_kg"] > before["direct_kg"]
    assert after["certificate"] == before["certificate"] == "ok"
    assert after["indirect_kg"] > before["indirect_kg"]
    saved = json.loads((out / "design.json").read_text())
    assert saved["after"]["parameters"] == after["parameters"] and saved["robot_file"].endswith("small_base.toml")
    optimised = cable_robot.load_robot(out / "small_base.toml")
    assert optimised.name == "small_base"
    np.testing.assert_allclose(optimised.structure.base_anchor_positions, after["base_anchors"], atol=1e-9)
    np.testing.assert_allclose(optimised.structure.platform_anchor_positions,
                               robot.structure.platform_anchor_positions, atol=1e-12)
    history = json.loads((out / "history.json").read_text())["gradient"]
    assert history[0]["stage"] == "start" and history[-1]["stage"] == "optimum"
    for name in ("design_geometry.png", "design_history.png"):
        assert (out / "figures" / name).stat().st_size > 10_000
    rec = read_recording(out / "design.rrd")
    assert any("cable" in k or "platform" in k for k in rec)
