"""The paper study (solvers/study.py) on a cut-down configuration: rigid only, coarse tolerance."""

import json

import numpy as np
import pytest

from cable_robot.app.study.run import PAPER_DLCC_KG, StudyConfig


def test_rows_cover_every_boundary_and_model(small_study):
    assert [(r.model, r.boundary) for r in small_study.rows] == [("rigid", "rest"), ("rigid", "hold")]
    assert set(small_study.paths) == {"rigid"} and small_study.paths["rigid"].success
    assert small_study.paths["rigid"].payload == 13.0


def test_hold_capacity_is_below_rest_and_static(small_study, robot):
    rest, hold = small_study.row("rigid", "rest"), small_study.row("rigid", "hold")
    cap = robot.static_capacity()
    assert hold.static_capacity == pytest.approx(cap)
    for method in ("indirect", "direct"):
        h = hold.indirect.dlcc if method == "indirect" else hold.direct.dlcc
        r = rest.indirect.dlcc if method == "indirect" else rest.direct.dlcc
        assert h <= r, method
        assert h <= cap + 1e-6, method
    # rest can exceed statics (docs/model.md 5): the load may start falling
    assert rest.direct.dlcc > cap
    checks = small_study.checks
    assert checks["hold_le_rest_indirect"] and checks["hold_le_rest_direct"] and checks["hold_le_static_capacity"]


def test_indirect_and_direct_agree_to_the_bisection_tolerance(small_study):
    tol = small_study.config.tol
    for r in small_study.rows:
        assert r.indirect.success and r.direct.success, (r.indirect.message, r.direct.message)
        assert r.indirect.upper - r.indirect.dlcc <= tol + 1e-9
    # rest: the two methods solve the same problem; the direct optimum lies in or near the bracket
    rest = small_study.row("rigid", "rest")
    assert abs(rest.relative_difference) <= (tol + 0.01 * rest.direct.dlcc) / rest.indirect.dlcc
    # hold: the indirect formulation makes the torque a smooth state with a rate penalty, which
    # is more restrictive than the direct one (torques free between the held ends): not above it
    hold = small_study.row("rigid", "hold")
    assert hold.indirect.dlcc <= hold.direct.dlcc + tol


def test_hold_search_rejects_payloads_above_statics_without_solving(small_study):
    tries = small_study.row("rigid", "hold").indirect.tries
    cap = small_study.row("rigid", "hold").static_capacity
    above = [t for t in tries if t.payload > cap]
    # this search climbs in steps of 0.25 kg from 0.5 kg below the direct value, which is the
    # static capacity to IPOPT's tolerance (8e-8 kg above it at N = 24): its last try lands
    # above the cap. Should another configuration change that, choose one whose search does.
    assert above, f"no try above the static capacity {cap} kg: {[t.payload for t in tries]}"
    assert all(t.status == "STATIC_CAPACITY" and t.nodes == 0 and t.evaluations == 0 and not t.feasible
               for t in above)
    assert all(t.status != "STATIC_CAPACITY" for t in tries if t.payload <= cap)


def test_verification_agrees_with_inverse_dynamics(small_study):
    v = small_study.verification
    assert small_study.verification_path.success
    assert small_study.verification_path.stiffness == 20.0 and small_study.verification_path.payload == 8.65
    assert v.max_diff < 1e-2 * np.max(np.abs(v.tau_oc))
    assert v.terminal_pose_error < 1e-4


def test_table_and_summary(small_study):
    text = small_study.table()
    assert "rigid   rest" in text and "rigid   hold" in text
    assert f"{PAPER_DLCC_KG['rigid']:g}" in text and "verification at 8.65 kg" in text
    s = json.loads(json.dumps(small_study.summary()))  # plain JSON, no numpy types
    assert {"paths", "dlcc", "verification", "checks", "timings_s"} <= set(s)
    assert s["dlcc"][0]["paper_kg"] == 22.9 and s["dlcc"][1]["paper_kg"] is None
    assert all(t["message"] for row in s["dlcc"] for t in row["search"]["tries"] if not t["feasible"])


def test_the_study_requires_taut_cables_and_says_so(small_study):
    """The default definition is tension-feasible: every row's indirect path keeps T >= T_min on
    its mesh and replay, the direct cross-check is the tension-constrained NLP, the torque-only
    direct value sits beside it, and the paper's own check is among the checks."""
    assert small_study.config.tension
    assert small_study.checks["tensions_positive_at_dlcc"]
    for r in small_study.rows:
        s = r.summary()
        assert s["tension_definition"] == "tension" and r.same_direct is r.direct_tension
        assert r.direct_tension.require_tension and not r.direct.require_tension
        assert r.direct_tension.best.stats["tension"]["required"] or s["direct_tension_tension_inactive"]
        assert r.direct_tension.best.min_tension >= -1e-6
        assert r.direct_tension.dlcc <= r.direct.dlcc + 1e-6  # more constraints carry no more
        best = r.indirect.best
        assert best.stats["tension"]["required"] and best.stats["tension"]["min_slack_replay_N"] >= 0
    assert "torque-only direct" in small_study.table() and "cables taut" in small_study.table()


@pytest.mark.parametrize("kwargs, match", [
    ({"payload": 0.0}, "payload"), ({"stiffnesses": (20.0, -1.0)}, "stiffnesses"),
    ({"boundaries": ("rest", "free")}, "boundaries"), ({"tol": 0.0}, "tol"), ({"time_limit": -1.0}, "time_limit"),
    ({"max_evaluations": 0}, "max_evaluations"),
])
def test_bad_config_raises_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StudyConfig(**kwargs)


def test_worker_processes_give_the_serial_result(robot, small_study):
    """jobs > 1 (the CLI's default) runs the jobs in spawned processes and pickles the results back."""
    from cable_robot.app.study.run import run_study

    # `hold` only: its tries above the static capacity need no solve, so the row is cheap
    cfg = StudyConfig(stiffnesses=(), boundaries=("hold",), tol=1.0, intervals=24, max_evaluations=200_000,
                      adaptive_limit=4.0, min_evaluations=80_000, verify=False)
    par = run_study(robot, cfg, jobs=2)
    assert par.verification is None and par.verification_path is None
    row, ref = par.row("rigid", "hold"), small_study.row("rigid", "hold")
    assert row.direct.dlcc == pytest.approx(ref.direct.dlcc, abs=1e-6)  # the same NLP
    assert row.indirect.success and abs(row.indirect.dlcc - ref.indirect.dlcc) <= 1.0 + 0.25 + 1e-9
    np.testing.assert_array_equal(par.paths["rigid"].tau, small_study.paths["rigid"].tau)
    assert "verification" not in par.table()


def test_a_hold_job_waits_for_its_rest_path_while_other_work_can_run():
    """The study's scheduler starts a `hold` job once its model's `rest` job has solved the 13 kg
    path (which the `hold` job then starts from), unless nothing else can run; a model with no
    `rest` job blocks nothing."""
    from cable_robot.app.study.run import _next_job

    work = [("capacity", "K=20", "flexible", 20.0, "rest"), ("capacity", "K=5", "flexible", 5.0, "rest"),
            ("capacity", "K=20", "flexible", 20.0, "hold"), ("capacity", "K=5", "flexible", 5.0, "hold"),
            ("capacity", "rigid", "rigid", None, "hold"), ("verify",)]
    pending = list(enumerate(work))
    assert [_next_job(pending, work, {})[0] for _ in range(2)] == [0, 1]
    # K = 5 finished first: its hold job goes before K = 20's, whose path is not known yet
    assert _next_job(pending, work, {"K=5": "path"})[0] == 3
    assert _next_job(pending, work, {"K=5": "path"})[0] == 4  # rigid has no rest job: nothing to wait for
    assert _next_job(pending, work, {"K=5": "path"})[0] == 5
    assert _next_job(pending, work, {"K=5": "path"})[0] == 2  # only it is left: it solves the path itself
    assert pending == []


def test_models_put_rigid_first():
    assert StudyConfig().models == (("rigid", "rigid", None), ("K=20", "flexible", 20.0), ("K=5", "flexible", 5.0))


@pytest.mark.slow
def test_full_paper_study(robot):
    """The whole study with its defaults (about 10 minutes on 2 cores): ``pytest -m slow``."""
    from cable_robot.app.study.run import run_study

    study = run_study(robot, StudyConfig(), jobs=2)
    c = study.checks
    assert c["all_converged"] and c["hold_le_rest_direct"] and c["hold_le_static_capacity"]
    assert c["indirect_direct_within_1pct_rigid_rest"]
    for r in study.rows:  # every indirect value is certified by a converged TPBVP: never above the NLP
        assert r.indirect.dlcc <= r.same_direct.dlcc + study.config.tol
    assert c["tensions_positive_at_dlcc"]
    assert study.verification.max_diff < 1e-3
