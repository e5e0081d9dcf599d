"""Writing a study to disk (cable_robot/report.py): files, figures, atomicity."""

import json

import matplotlib.image as mpimg
import numpy as np
import pytest

from cable_robot.app.study.report import write_study
from cable_robot.solvers.result import load_result


@pytest.fixture(scope="module")
def written(small_study, tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    return out, write_study(small_study, out)


def test_summary_lists_every_file(written):
    out, files = written
    s = json.loads((out / "summary.json").read_text())
    listed = [p for group in s["files"].values() for p in group]
    assert listed and all((out / p).is_file() for p in listed)
    assert (out / "table.txt").read_text().startswith("DLCC on default_robot")
    assert not [p for p in out.rglob(".*")]  # no temporary files left behind


def test_figures_are_real_pngs(written):
    out, files = written
    names = {p.name for p in files["figures"]}
    for stem in ("fig3_torques_13kg", "fig4_paths_xyz", "fig6_torques_dlcc_rigid", "fig8_tensions_dlcc_rigid",
                 "fig9_verification", "capacity"):
        assert f"{stem}.png" in names
    for p in files["figures"]:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(p)
        assert img.shape[0] > 300 and img.shape[1] > 500
        assert np.std(img[..., :3]) > 0.05, f"{p.name} looks blank"


def test_saved_paths_load_back(written, small_study):
    out, files = written
    rest = load_result(out / "paths" / "dlcc_rigid_rest.json")
    best = small_study.row("rigid", "rest").indirect.best
    np.testing.assert_array_equal(rest.tau, best.tau)
    assert rest.payload == best.payload
