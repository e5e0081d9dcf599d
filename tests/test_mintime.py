"""``cable-robot mintime`` (cable_robot.app.mintime) on the point mass."""

from __future__ import annotations

import json
import math

from cable_robot.app.cli import main
from cable_robot.config import bundled_robot_path

PM = str(bundled_robot_path("point_mass_robot"))


def _strict(text: str):
    return json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))


def test_mintime_prints_both_methods_and_saves_them(point_mass_robot, tmp_path, capsys):
    out = tmp_path / "mt"
    rc = main(["mintime", "--robot", PM, "--model", "rigid", "--payload", "9", "--tension", "off", "--tol", "0.01",
               "--json", "--quiet", "--out", str(out), "--no-rerun"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    d = _strict(cap.out)
    assert d["method"] == "bisect" and d["indirect"]["search_status"] == "BRACKETED"
    assert d["direct"]["search_status"] == "OPTIMUM" and abs(d["relative_difference"]) < 0.01
    assert d["tf_s"] == d["indirect"]["tf_s"] and d["indirect"]["lower_s"] < d["tf_s"] < 1.0
    assert d["verified"] is True and not math.isnan(d["min_tension_N"])
    assert _strict((out / "mintime.json").read_text()) == d
    assert (out / "mintime_path.json").is_file() and (out / "mintime_path.npz").is_file()
    assert d["agree"] is True  # the direct time within 1% of the bisection's bracket
    assert (out / "figures" / "mintime_torques.png").stat().st_size > 20_000


def test_the_figure_has_both_paths_per_motor_against_the_line(point_mass_robot):
    from cable_robot.app.mintime import fig_mintime
    from cable_robot.solvers.min_time import direct_min_time, min_time
    from cable_robot.solvers.tpbvp import TPBVPOptions

    ind = min_time(point_mass_robot, "rigid", 9.0, tol=0.02, options=TPBVPOptions(tension=False))
    direct = direct_min_time(point_mass_robot.with_duration(ind.tf), "rigid", 9.0, require_tension=False,
                             guess=ind.best, N=20)
    fig = fig_mintime(ind, direct, "point_mass_robot")
    panels = [a for a in fig.axes if a.get_visible()]
    assert len(panels) == point_mass_robot.n
    labels = [ln.get_label() for ln in panels[0].get_lines()]
    assert labels[0].startswith("indirect, tf = ") and labels[1].startswith("direct, tf = ")
    assert any(lb.startswith("U+ (indirect") for lb in labels)
    assert fig_mintime(None, None, "x") is None


def test_mintime_text_report(point_mass_robot, capsys):
    rc = main(["mintime", "--robot", PM, "--model", "rigid", "--payload", "9", "--tension", "off", "--method",
               "direct", "--quiet", "--no-rerun"])
    text = capsys.readouterr().out
    assert rc == 0 and text.startswith("minimum time, direct (tf free in the NLP): ")


def test_mintime_misuse_exits_2_in_one_line(capsys):
    assert main(["mintime", "--model", "rigid", "--payload", "9", "--stiffness", "20", "--no-rerun"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--stiffness" in err and len(err.splitlines()) == 1
    assert main(["mintime", "--model", "rigid", "--payload", "-1"]) == 2


def test_a_torque_only_minimum_time_whose_cable_pushes_says_so(point_mass_robot, capsys, monkeypatch):
    """With --tension off the motor bounds do not keep the tension >= 0: a path whose cable
    would push is returned (exit 0) with one warning line, as solve does."""
    import dataclasses

    import cable_robot.solvers.min_time as mt

    real = mt.min_time

    def pushing(*args, **kwargs):  # the real bisection, its path's tensions lowered by 5 N
        res = real(*args, **kwargs)
        return dataclasses.replace(res, best=dataclasses.replace(res.best, tension=res.best.tension - 5.0))

    monkeypatch.setattr(mt, "min_time", pushing)
    rc = main(["mintime", "--robot", PM, "--model", "rigid", "--payload", "9", "--tension", "off", "--tol", "0.02",
               "--method", "bisect", "--quiet", "--no-rerun"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 0 and len(err) == 1
    assert err[0].startswith("cable-robot mintime: warning: the cable tension of this rigid path falls to -")
