"""The drive mode of a flexible drive and the stiff-drive treatment (solvers/drive_mode.py, docs/model.md §4.2)."""

from __future__ import annotations

import numpy as np
import pytest

from cable_robot.solvers.drive_mode import MAX_PHASE_STEP, MAX_WORK_SCALE, STIFF_PHASE, drive_mode, graded_nodes
from cable_robot.solvers.guesses import graded

JM = np.full(6, 8e-4)


def test_the_rigid_model_has_no_mode_and_no_damping():
    mode = drive_mode("rigid", 1e4, JM, 1.0, None)
    assert not mode.stiff and mode.zeta == 0.0 and not mode.weights.any() and not mode.omega.any()


@pytest.mark.parametrize("K, tf, stiff", [(5.0, 1.0, False), (20.0, 1.0, False), (20.0, 1.5, True),
                                          (50.0, 0.6, False), (200.0, 1.0, True), (1e4, 0.6, True)])
def test_a_drive_is_stiff_when_its_mode_swings_more_than_the_phase_in_the_move(K, tf, stiff):
    mode = drive_mode("flexible", K, JM, tf, None)
    np.testing.assert_allclose(mode.omega, np.sqrt(K / 8e-4))
    assert mode.stiff is stiff and bool(mode.omega.max() * tf > STIFF_PHASE) is stiff
    # automatic damping: critical for a stiff drive, none (the paper's minimum effort) otherwise
    assert mode.zeta == (1.0 if stiff else 0.0)
    np.testing.assert_allclose(mode.weights, 4.0 * mode.zeta**2 * JM * K)


def test_an_explicit_damping_ratio_overrides_the_rule_and_scales_the_weights_by_its_square():
    K = np.array([100.0, 200.0, 300.0, 400.0, 500.0, 600.0])
    mode = drive_mode("flexible", K, JM, 1.0, 0.5)
    assert mode.zeta == 0.5
    np.testing.assert_allclose(mode.weights, JM * K)  # 4 (1/2)^2 j' K
    assert drive_mode("flexible", 1e4, JM, 1.0, 0.0).weights.sum() == 0.0
    d = mode.as_dict()
    assert d == {"omega_rad_s": pytest.approx(np.sqrt(600.0 / 8e-4)), "stiff": True, "damping_ratio": 0.5,
                 "work_scale": MAX_WORK_SCALE}  # 866 rad / 200 rad, capped


@pytest.mark.parametrize("K, scale", [(20.0, 1.0), (60.0, np.sqrt(60 / 8e-4) / 200), (100.0, np.sqrt(100 / 8e-4) / 200), (200.0, 2.5), (400.0, np.sqrt(400 / 8e-4) / 200),
                                      (1000.0, MAX_WORK_SCALE),
                                      (1e4, MAX_WORK_SCALE)])
def test_a_stiff_drives_work_cap_grows_with_its_phase_up_to_a_limit(K, scale):
    mode = drive_mode("flexible", K, JM, 1.0, None)
    assert mode.work_scale == pytest.approx(scale)  # a soft drive's is 1: its phase is below 200 rad
    assert drive_mode("rigid", K, JM, 1.0, None).work_scale == 1.0


@pytest.mark.parametrize("omega", [60.0, 500.0, 3535.5])
def test_the_graded_mesh_resolves_the_mode_at_both_ends_and_keeps_the_uniform_spacing_between(omega):
    tf, nodes = 1.0, 51
    t = graded_nodes(tf, nodes, omega)
    h = np.diff(t)
    assert t[0] == 0.0 and t[-1] == tf and np.all(h > 0)
    assert h[0] == pytest.approx(0.3 / omega) and h[-1] == pytest.approx(0.3 / omega)
    assert h.max() <= min(tf / (nodes - 1), MAX_PHASE_STEP / omega) * (1 + 1e-9)
    ratios = h[1:] / h[:-1]
    assert np.all((ratios < 1.4 + 1e-9) & (ratios > 1 / 1.4 - 1e-9))  # no jump in spacing anywhere
    np.testing.assert_allclose(t, tf - t[::-1], atol=1e-12)  # the same grading at both ends
    # the middle at omega h <= 2, a few graded intervals at each end
    middle = max(nodes, int(np.ceil(omega * tf / MAX_PHASE_STEP)) + 1)
    assert middle < t.size < middle + 2 * np.log(MAX_PHASE_STEP / 0.3) / np.log(1.4) + 6


def test_a_guess_is_interpolated_onto_the_graded_mesh():
    t = np.linspace(0.0, 2.0, 11)
    y = np.vstack([t, t**2])
    tg, yg = graded(t, y, 21, 1000.0)
    assert tg[0] == 0.0 and tg[-1] == 2.0 and tg.size > 21
    np.testing.assert_allclose(yg[0], tg)
    np.testing.assert_allclose(yg[1], np.interp(tg, t, t**2))
