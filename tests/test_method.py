"""One interface for both methods (solvers/method.py): same protocol, same result types."""

import numpy as np
import pytest

from cable_robot.errors import ParameterError
from cable_robot.solvers.dlcc_result import DLCCResult, DLCCStatus
from cable_robot.solvers.method import DirectSolver, IndirectSolver, TrajectoryMethod
from cable_robot.solvers.result import TrajectoryResult, load_result
from cable_robot.solvers.tpbvp import TPBVPOptions


def test_both_methods_implement_the_protocol_and_return_one_result_type(robot):
    methods = [IndirectSolver(robot, "rigid"), DirectSolver(robot, "rigid", N=30)]
    results = []
    for m in methods:
        assert isinstance(m, TrajectoryMethod)
        r = m.solve(13.0)
        assert isinstance(r, TrajectoryResult) and r.success, r.message
        results.append(r)
    ind, dire = results
    assert (ind.method, dire.method) == ("indirect", "direct")
    assert set(ind.summary()) == set(dire.summary())  # the same fields, for the report and the CLI
    assert abs(ind.cost - dire.cost) < 1e-3 * ind.cost
    # the same torque interpolant answers the same question for both
    s = np.linspace(0.0, robot.task.tf, 57)
    assert np.max(np.abs(ind.torque().at(s) - dire.torque().at(s))) < 0.05


def test_direct_solver_bad_arguments(robot):
    for kwargs in ({"kind": "stiff"}, {"kind": "rigid", "N": 0}, {"kind": "rigid", "N": 2.5}):
        with pytest.raises(ParameterError):
            DirectSolver(robot, **kwargs)


def test_both_methods_maximise_the_payload_through_the_protocol(robot, tmp_path):
    """``max_payload`` of either method: one DLCC result type, whose ``best`` is the path at the
    DLCC. The indirect bisection (tolerance 0.5 kg) lands below the direct optimum (the NLP's
    payload is a decision variable; the work-capped TPBVP gives a lower bound) and within 5 %."""
    ind = IndirectSolver(robot, "rigid", TPBVPOptions(max_nodes=1500, smoothing=(0.0,)), m0=20.0, step=2.0, tol=0.5)
    dire = DirectSolver(robot, "rigid", N=20)
    got = [m.max_payload() for m in (ind, dire)]
    assert all(isinstance(r, DLCCResult) and r.success for r in got), [r.message for r in got]
    a, b = got
    assert a.status is DLCCStatus.BRACKETED and a.best.payload == a.dlcc and a.tries
    assert a.upper - a.dlcc <= 0.5 + 1e-9 and "infeasible" in a.message
    assert b.status is DLCCStatus.OPTIMUM and b.tries == () and b.best.stats["problem"] == "max_payload"
    assert 20.0 < b.dlcc < 30.0 and b.dlcc == b.best.payload
    assert a.dlcc <= b.dlcc + 0.5 and a.dlcc > 0.95 * b.dlcc, (a.dlcc, b.dlcc)
    assert set(a.best.summary()) == set(b.best.summary())
    assert set(b.summary()) >= set(a.summary())  # the direct one adds its NLP's numbers
    back = load_result(a.best.save(tmp_path))
    assert back.payload == a.dlcc and isinstance(back, TrajectoryResult)


def test_an_infeasible_start_is_a_failed_result_not_an_exception(robot):
    # a start stopped by the node cap is not halved (the cap, not the payload, is the problem)
    r = IndirectSolver(robot, "rigid", TPBVPOptions(max_nodes=40, smoothing=(0.0,)), m0=40.0).max_payload()
    assert isinstance(r, DLCCResult) and not r.success and r.status is DLCCStatus.START_INFEASIBLE
    assert r.best is None and "starting payload 40 kg is already infeasible" in r.message
    assert len(r.tries) == 1 and "raise the node cap" in r.message  # what to do about it


@pytest.mark.parametrize("kwargs, name", [({"m0": -1.0}, "m0"), ({"m0": True}, "m0"), ({"tol": 0.0}, "tol"),
                                          ({"step": float("nan")}, "step"), ({"search": "golden"}, "search")])
def test_indirect_solver_bad_arguments_name_themselves(robot, kwargs, name):
    with pytest.raises(ParameterError) as exc:
        IndirectSolver(robot, "rigid", **kwargs)
    assert exc.value.name == name and str(exc.value).startswith(f"{name} must")


def _direct(model="rigid", boundary="rest", require_tension=True) -> DLCCResult:
    return DLCCResult(method="direct", model=model, stiffness=None, boundary=boundary, dlcc=23.0, upper=float("nan"),
                      success=True, message="stand-in", tries=(), best=None, wall_time_s=0.0,
                      status=DLCCStatus.OPTIMUM, require_tension=require_tension)


@pytest.mark.parametrize("direct, kwargs, words", [
    (_direct(require_tension=False), {}, "torque-only DLCC of the rigid model"),
    (_direct(model="flexible"), {}, "flexible model"),
    (_direct(boundary="hold"), {}, "(hold)"),
    (_direct(), {"search": "increment"}, "needs search='bisect'"),
])
def test_a_direct_dlcc_of_another_problem_is_refused_before_any_solve(robot, monkeypatch, direct, kwargs, words):
    """The indirect search brackets around the direct value of its own problem only: another
    model, boundary or tension definition (or the increment search, which takes no hint) is
    a ParameterError naming ``direct``, raised before a TPBVP is solved."""
    from cable_robot.solvers.tpbvp import TPBVPSolver

    def solve(*args, **kw):
        raise AssertionError("solved before the arguments were checked")

    monkeypatch.setattr(TPBVPSolver, "solve", solve)
    with pytest.raises(ParameterError) as exc:
        IndirectSolver(robot, "rigid", **kwargs).max_payload(direct=direct)
    assert exc.value.name == "direct" and words in str(exc.value), str(exc.value)


def test_a_stiff_drive_jumps_further_below_the_direct_value_from_the_rigid_path(robot):
    """docs/model.md §4.2: the direct N = 40 value of a stiff drive does not replay and lies
    about 2 % above the TPBVP's reach, and the jump from its path failed; the jump goes 3 %
    below it from the rigid TPBVP's path at that payload."""
    import types

    search = IndirectSolver(robot, "flexible", tol=0.1)
    direct = types.SimpleNamespace(dlcc=23.8)  # the rule reads the value only
    assert search.hint_margin(direct, "rest", 20.0) == pytest.approx(0.015 * 23.8)  # K = 20: not stiff
    assert search.hint_margin(direct, "rest", 200.0) == pytest.approx(0.03 * 23.8)
    assert search.hint_margin(direct, "hold", 200.0) is None
    said = []
    seed = search._rigid_seed(said.append)(13.0)
    assert seed.model == "rigid" and seed.success and seed.payload == 13.0
    assert said == ["[flexible rest] rigid seed at 13 kg: SUCCESS"]


def test_a_very_stiff_drive_is_seeded_through_softer_ones(robot, monkeypatch):
    """K = 10,000 N m/rad at tf = 1 s (its mode swings 3,536 rad, above LIFT_PHASE): the rigid
    path lifted to it stalled at 23.135 kg, so the seed is the K = 1,000 solution there (1,118
    rad), solved from the rigid path; K = 100,000 goes through 1,000 and 10,000. K = 200 (500
    rad) takes the rigid path itself. (The flexible solves are stubbed: the rule is checked.)"""
    import dataclasses

    from cable_robot.solvers.method import LIFT_PHASE

    search = IndirectSolver(robot, "flexible", tol=0.1)
    assert search._tpbvp.mode_at(10_000.0).phase > LIFT_PHASE >= search._tpbvp.mode_at(1_000.0).phase
    calls = []

    def solve(payload, stiffness=None, boundary="rest", guess=None, **kw):
        calls.append((payload, stiffness, guess.model, guess.stiffness))
        return dataclasses.replace(guess, model="flexible", stiffness=stiffness)

    monkeypatch.setattr(search._tpbvp, "solve", solve)
    said = []
    seed = search._rigid_seed(said.append, stiffness=10_000.0)(13.0)
    assert calls == [(13.0, 1_000.0, "rigid", None)] and seed.stiffness == 1_000.0
    assert said[-1] == "[flexible rest] seed at 13 kg through K = 1000 N m/rad: SUCCESS"
    calls.clear()
    search._rigid_seed(None, stiffness=100_000.0)(13.0)
    assert [(k, was) for _, k, _, was in calls] == [(1_000.0, None), (10_000.0, 1_000.0)]
    calls.clear()
    assert search._rigid_seed(None, stiffness=200.0)(13.0).model == "rigid" and not calls


def test_a_stiff_drive_without_a_direct_value_takes_the_rigid_dlcc_as_its_hint(robot, monkeypatch):
    """The rigid model is the limit K -> infinity: a stiff drive's search jumps to 3 % below its
    DLCC from the rigid path; a soft drive's search has no such hint."""
    import types

    import cable_robot.solvers.method as method

    calls = []

    def fake_dlcc(robot_, kind, stiffness, boundary, **kwargs):
        calls.append((kind, stiffness, kwargs))
        return types.SimpleNamespace(success=True, dlcc=23.855) if kind == "rigid" else "flexible search"

    monkeypatch.setattr(method, "dlcc", fake_dlcc)
    search = IndirectSolver(robot, "flexible", tol=0.1)
    assert search.max_payload(200.0) == "flexible search"
    (rigid_kind, _, rigid_kwargs), (kind, K, kwargs) = calls
    assert rigid_kind == "rigid" and "hint" not in rigid_kwargs and kind == "flexible" and K == 200.0
    assert kwargs["hint"] == 23.855 and kwargs["hint_margin"] == pytest.approx(0.03 * 23.855)
    assert callable(kwargs["hint_seed"])
    calls.clear()
    assert search.max_payload(20.0) == "flexible search"  # K = 20 at tf = 1 s: not stiff
    assert len(calls) == 1 and "hint" not in calls[0][2]


def test_a_tension_bounded_direct_dlcc_starts_from_the_torque_only_optimum(robot, monkeypatch):
    """Without a guess, DirectSolver.max_payload with the tension bounds solves the torque-only
    NLP first: at tf = 1 s its optimum keeps every cable taut and is returned as the bounded
    one; at 0.6 s a cable goes slack there, and the bounded NLP starts from that optimum."""
    import cable_robot.solvers.method as method

    calls = []
    real = method.solve_direct

    def spy(*args, **kwargs):
        res = real(*args, **kwargs)
        calls.append((kwargs["require_tension"], kwargs.get("guess"), res))
        return res

    monkeypatch.setattr(method, "solve_direct", spy)
    taut = DirectSolver(robot, "rigid", N=12).max_payload()
    assert [c[0] for c in calls] == [False] and taut.require_tension and taut.details["tension_inactive"]
    assert taut.dlcc == calls[0][2].payload and calls[0][2].stats["tension"]["min_slack_N"] > 0
    calls.clear()
    short = DirectSolver(robot.with_task(tf=0.6), "rigid", N=12).max_payload()
    assert [c[0] for c in calls] == [False, True] and calls[1][1] is calls[0][2]
    assert calls[0][2].stats["tension"]["min_slack_N"] < -1.0  # slack cables at the torque-only optimum
    assert short.success and short.require_tension and short.dlcc < calls[0][2].payload
    assert short.best.stats["tension"]["min_slack_N"] > -1e-5 and "tension_inactive" not in short.details
    calls.clear()
    DirectSolver(robot.with_task(tf=0.6), "rigid", N=12).max_payload(guess=short.best)
    assert [c[0] for c in calls] == [True]  # a caller's guess is used as it is
