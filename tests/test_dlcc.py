"""Payload searches (docs/model.md section 6) on small, coarse cases."""

import dataclasses
import types

import numpy as np
import pytest

from cable_robot.solvers.dlcc import DLCCStatus, dlcc
from cable_robot.solvers.result import SolveStatus
from cable_robot.solvers.tpbvp import TPBVPOptions, TPBVPSolver

FAST = TPBVPOptions(max_nodes=1500, smoothing=(0.0,))


#: The search of ``rigid_bisect``, with the adaptive work cap on.
SEARCH = dict(method="bisect", m0=18.0, step=3.0, tol=0.5, options=FAST, adaptive_limit=4.0, min_evaluations=20_000)


@pytest.fixture(scope="module")
def rigid_bisect(robot):
    return dlcc(robot, "rigid", **SEARCH)


def test_bisect_brackets_the_limit(rigid_bisect):
    res = rigid_bisect
    assert res.success, res.message
    assert res.upper - res.dlcc <= 0.5 + 1e-9
    assert res.best is not None and res.best.success and res.best.payload == res.dlcc
    feasible = [t.payload for t in res.tries if t.feasible]
    infeasible = [t.payload for t in res.tries if not t.feasible]
    assert max(feasible) == res.dlcc and min(infeasible) == res.upper
    assert all(t.message for t in res.tries if not t.feasible)  # every failure says why
    # the limit is a torque limit: the best path saturates a motor
    assert res.best.peak_torque_ratio > 0.99


def test_rest_capacity_exceeds_static_capacity(robot, rigid_bisect):
    """docs/model.md 5: a `rest` optimum may start the load falling, so it can exceed statics."""
    assert rigid_bisect.dlcc > robot.static_capacity()


def test_increment_matches_bisect_to_its_step(robot, rigid_bisect):
    # Near the limit a try is decided by the node cap, and the cap bites differently
    # depending on the warm start's mesh, so feasibility is not exactly monotone in the
    # payload: with max_nodes = 1500 the bisection rejects 22.9 kg while the increments
    # (from a coarser mesh) still carry 23.5 kg. The two searches agree to within the
    # increment step plus the bisection tolerance.
    res = dlcc(robot, "rigid", method="increment", m0=rigid_bisect.dlcc - 1.0, step=1.0, options=FAST)
    assert res.success
    assert abs(res.dlcc - rigid_bisect.dlcc) <= 1.0 + 0.5 + 1e-9
    # the paper's rule: every try up to the first failure is feasible, and the DLCC is the last of them
    assert [t.feasible for t in res.tries] == [True] * (len(res.tries) - 1) + [False]
    assert res.dlcc == res.tries[-2].payload and res.upper == res.tries[-1].payload == res.dlcc + 1.0
    assert res.tries[-1].status not in ("SUCCESS", "TENSION_VIOLATED", "STATIC_CAPACITY")


def test_a_failed_start_halves_the_payload_until_a_try_holds(start_13):
    """tf = 0.6 s on the bundled robot: 13 kg is beyond the capacity (7.0 kg, direct). The
    search tries 6.5 kg, then climbs and bisects from there as from any start."""
    from cable_robot.solvers.dlcc import PayloadSearch

    solver = _Threshold(start_13, 7.04, SolveStatus.TOLERANCE_NOT_MET)
    res = PayloadSearch(solver, None, "rest").run(13.0, step=1.0, tol=0.1)
    assert [t.payload for t in res.tries[:3]] == [13.0, 6.5, 7.5]
    assert solver.calls[1] == (6.5, None)  # the descent solves from the solver's own start
    assert res.success and res.dlcc <= 7.04 < res.upper and res.upper - res.dlcc <= 0.1 + 1e-9


def test_a_hint_below_the_start_is_where_the_search_starts(start_13):
    """With the direct DLCC (7.0 kg) below the 13 kg start, the first try is the jump's payload,
    hint - max(2 tol, 0.5 % hint), seeded by hint_seed; 13 kg is never tried."""
    from cable_robot.solvers.dlcc import PayloadSearch

    solver = _Threshold(start_13, 6.95, SolveStatus.TOLERANCE_NOT_MET)
    seeds = []
    res = PayloadSearch(solver, None, "rest").run(13.0, tol=0.1, hint=7.0,
                                                  hint_seed=lambda m: seeds.append(m) or start_13)
    assert seeds == [pytest.approx(6.8)] and 13.0 not in [t.payload for t in res.tries]
    assert [t.payload for t in res.tries] == pytest.approx([6.8, 6.9, 7.0])
    assert res.success and res.dlcc == pytest.approx(6.9) and res.upper == pytest.approx(7.0)


def test_a_start_with_no_feasible_payload_below_it_is_reported(start_13):
    from cable_robot.solvers.dlcc import DESCENT_HALVINGS, PayloadSearch

    res = PayloadSearch(_Threshold(start_13, 0.5, SolveStatus.TOLERANCE_NOT_MET), None, "rest").run(13.0)
    assert res.status is DLCCStatus.START_INFEASIBLE and not res.success
    assert [t.payload for t in res.tries] == [13.0 / 2**k for k in range(DESCENT_HALVINGS + 1)]
    assert "already infeasible" in res.message and "down to 0.812 kg" in res.message
    assert "start lower" not in res.message and "too short" in res.message  # it did start lower
    assert res.upper == min(t.payload for t in res.tries)  # the smallest failed payload, not the start



def test_a_start_that_fails_below_the_hint_blames_the_method_not_the_duration(start_13):
    """A hinted search whose every payload fails down to below the hint's jump: the hint's source
    carries more, so the advice names the indirect method (and its source), not a short move."""
    from cable_robot.solvers.dlcc import PayloadSearch

    res = PayloadSearch(_Threshold(start_13, 0.001, SolveStatus.TOLERANCE_NOT_MET), None, "rest").run(
        13.0, tol=0.1, hint=7.0, hint_source="the direct method (N = 40)")
    assert res.status is DLCCStatus.START_INFEASIBLE and min(t.payload for t in res.tries) < 6.8
    assert "too short" not in res.message and "the indirect method does not converge" in res.message
    assert "the direct method (N = 40) carries 7 kg" in res.message
    assert "drive mode" not in res.message  # a rigid solver: no mode to name
    # without a source the hint is named as such; without a hint, the short move is the guess
    plain = PayloadSearch(_Threshold(start_13, 0.001, SolveStatus.TOLERANCE_NOT_MET), None, "rest").run(
        13.0, tol=0.1, hint=7.0)
    assert "the hint carries 7 kg" in plain.message


def test_start_advice_names_the_drive_mode_and_keeps_the_other_causes_first():
    from cable_robot.solvers.dlcc import start_advice
    from cable_robot.solvers.drive_mode import drive_mode

    mode = drive_mode("flexible", 10_000.0, [1e-3] * 6, 0.6, None)
    hint = (6.979, 0.2, "the direct method (N = 40)")
    text = start_advice("TOLERANCE_NOT_MET", descended=True, pushed=False, lowest=0.22,
                        hint=hint, mode=mode)
    assert f"{mode.fastest:.4g} rad/s" in text and f"{mode.phase:.4g} rad over the move" in text
    assert "the direct method (N = 40) carries 6.979 kg" in text
    # the caps, a start not descended from, and a lowest failure above the jump keep their advice
    assert "--max-nodes" in start_advice("MAX_NODES", descended=True, pushed=False, lowest=0.22, hint=hint, mode=mode)
    assert start_advice("TOLERANCE_NOT_MET", descended=False, pushed=False, lowest=6.9,
                        hint=hint) == "start lower"
    assert "too short" in start_advice("TOLERANCE_NOT_MET", descended=True, pushed=False,
                                       lowest=6.85, hint=hint)
    rigid = start_advice("TOLERANCE_NOT_MET", descended=True, pushed=False, lowest=0.22,
                         hint=(23.855, 0.7, "the rigid model"), mode=mode)
    assert "the rigid model carries 23.86 kg" in rigid and rigid.count("rigid model") == 2  # no second rigid clause
    assert "out of reach at any payload" in start_advice("TENSION_VIOLATED", descended=True, pushed=True,
                                                         lowest=0.22, hint=hint, mode=mode)


def test_bad_arguments(robot):
    with pytest.raises(ValueError, match="method"):
        dlcc(robot, "rigid", method="golden")


def test_require_tension_keeps_a_min_tension_and_costs_capacity(robot):
    """docs/model.md 3: the rigid 13 kg optimum keeps its cables above 15 N; with a min_tension
    of 20 N the rigid search solves with the torque as a state (its tension depends on the
    torque), keeps every cable above 20 N and carries less than the torque-only definition."""
    drives = robot.drives.with_tension_bounds(20.0)
    strict = dataclasses.replace(robot, config=dataclasses.replace(robot.config, drives=drives), _models=robot._models)
    free = TPBVPSolver(strict, "rigid", dataclasses.replace(FAST, tension=False)).solve(13.0)
    assert free.success and free.min_tension < 20.0
    res = dlcc(strict, "rigid", m0=22.0, step=1.0, tol=0.5, require_tension=True, options=FAST)
    assert res.success and res.best.torque_state is not None
    assert res.best.min_tension >= 20.0 and res.best.stats["tension"]["min_slack_replay_N"] >= 0.0
    assert 22.0 <= res.dlcc < 23.855  # the torque-only rigid DLCC of the 1 s move (docs/model.md §6)


def test_a_direct_seed_lands_the_hint_jump_with_less_work(robot):
    """The jump seeded by the direct minimum-effort path (multiplier costates) converges with
    less work than the same jump continued in payload from the 13 kg start."""
    from cable_robot.solvers.direct import seeder, solve_direct

    start = TPBVPSolver(robot, "rigid").solve(13.0)
    d = solve_direct(robot, "rigid", problem="max_payload", N=20)
    seeds = []
    seed = seeder(robot, "rigid", d)
    opts = dataclasses.replace(FAST, max_evaluations=60_000)
    res = dlcc(robot, "rigid", m0=13.0, tol=1.0, start=start, hint=d.payload, options=opts,
               hint_seed=lambda m: seeds.append(m) or seed(m))
    assert seeds == [pytest.approx(d.payload - 2.0)]  # asked once, for the jump (margin 2 tol)
    jump = res.tries[1]
    assert jump.feasible and jump.payload == pytest.approx(seeds[0])
    # the same jump continued in payload from the 13 kg start, as without a seed
    plain = TPBVPSolver(robot, "rigid", opts).solve_continued(seeds[0], guess=start, max_solves=6)
    assert plain.success and jump.evaluations < plain.stats["node_evaluations"]
    assert res.success and res.dlcc <= d.payload + 1.0


def test_bad_hint_and_start(robot):
    start = TPBVPSolver(robot, "rigid").solve(13.0)
    with pytest.raises(ValueError, match="hint"):
        dlcc(robot, "rigid", method="increment", hint=20.0)
    with pytest.raises(ValueError, match="start"):
        dlcc(robot, "rigid", m0=14.0, start=start)
    with pytest.raises(ValueError, match="adaptive_limit"):
        dlcc(robot, "rigid", adaptive_limit=0.5)
    with pytest.raises(ValueError, match="min_evaluations"):
        dlcc(robot, "rigid", min_evaluations=0)
    for bad in ({"tol": 0.0}, {"tol": -1.0}, {"step": 0.0}, {"tol": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            dlcc(robot, "rigid", **bad)
    other_k = dataclasses.replace(start, model="flexible", stiffness=5.0)
    with pytest.raises(ValueError, match="stiffness"):
        dlcc(robot, "flexible", 20.0, m0=13.0, start=other_k)


def test_the_result_does_not_depend_on_machine_speed(robot, rigid_bisect, monkeypatch):
    """The same search on a machine 1000 times slower gives the same tries and the same DLCC.

    Every clock the solvers read runs 1000 times fast, as on a machine 1000 times slower,
    and the safety-net clock of cable_robot.solvers.bvp.budget is slowed the same way again. Only the
    work counts (node evaluations, nodes, convergence) decide, so nothing may change.
    """
    import time

    from cable_robot.solvers.bvp.budget import CLOCK_SCALE_ENV

    real_cpu, real_wall = time.process_time, time.perf_counter
    monkeypatch.setattr(time, "process_time", lambda: 1000.0 * real_cpu())
    monkeypatch.setattr(time, "perf_counter", lambda: 1000.0 * real_wall())
    monkeypatch.setenv(CLOCK_SCALE_ENV, "1000")
    slow = dlcc(robot, "rigid", **SEARCH)
    assert [t.outcome() for t in slow.tries] == [t.outcome() for t in rigid_bisect.tries]
    assert (slow.dlcc, slow.upper, slow.status, slow.message) == (
        rigid_bisect.dlcc, rigid_bisect.upper, rigid_bisect.status, rigid_bisect.message)
    np.testing.assert_array_equal(slow.best.tau, rigid_bisect.best.tau)
    # the adaptive work cap was in force after the first feasible try
    assert all(t.max_evaluations is not None for t in rigid_bisect.tries[1:])
    assert any(t.cpu_time_s > 0 for t in slow.tries)


def test_a_try_at_the_time_limit_stops_the_search_and_says_so(robot):
    """The time limit is a safety net: a try that reaches it is never counted as infeasible."""
    start = TPBVPSolver(robot, "rigid").solve(13.0)
    res = dlcc(robot, "rigid", m0=13.0, tol=0.5, start=start,
               options=dataclasses.replace(FAST, time_limit=1e-9))
    assert res.status is DLCCStatus.TIME_LIMIT and not res.success
    assert res.dlcc == 13.0 and np.isnan(res.upper)  # a lower bound, no bracket
    assert [t.status for t in res.tries] == ["SUCCESS", SolveStatus.TIME_LIMIT.name]
    assert "at least 13 kg" in res.message and "time_limit" in res.message
    assert res.summary()["search_status"] == "TIME_LIMIT"


def test_the_work_cap_decides_like_the_node_cap(robot):
    """A try past the work cap is infeasible (deterministic), and the search brackets on it."""
    start = TPBVPSolver(robot, "rigid").solve(13.0)
    res = dlcc(robot, "rigid", m0=13.0, step=8.0, tol=4.0, start=start,
               options=dataclasses.replace(FAST, max_evaluations=2000))
    assert res.status is DLCCStatus.BRACKETED and res.success
    assert res.tries[1].status == SolveStatus.WORK_LIMIT.name and not res.tries[1].feasible
    assert res.tries[1].evaluations > 2000 and "max_evaluations" in res.message


def test_hold_payloads_above_the_static_capacity_are_rejected_unsolved(robot):
    """13 kg holds; the next step, 19 kg, lies above the static capacity (18.63 kg): no TPBVP."""
    cap = robot.static_capacity()
    res = dlcc(robot, "rigid", boundary="hold", method="bisect", m0=13.0, step=6.0, tol=10.0, options=FAST)
    assert 13.0 < cap < 19.0
    assert [t.payload for t in res.tries] == [13.0, 19.0] and res.tries[0].feasible
    above = res.tries[1]
    assert (above.status, above.feasible, above.nodes, above.evaluations) == ("STATIC_CAPACITY", False, 0, 0)
    assert "static capacity" in above.message and res.success and res.upper == 19.0


def test_a_hold_start_above_the_static_capacity_is_reported(robot):
    """m0 above the static capacity: one unsolved try, and the message says why (no crash)."""
    res = dlcc(robot, "rigid", boundary="hold", m0=20.0, options=FAST)
    assert not res.success and res.status is DLCCStatus.START_INFEASIBLE and res.best is None
    assert [t.status for t in res.tries] == ["STATIC_CAPACITY"] and "static capacity" in res.message


def test_a_start_stopped_by_the_node_cap_says_which_cap(robot):
    res = dlcc(robot, "rigid", m0=13.0, options=dataclasses.replace(FAST, max_nodes=60))
    assert res.status is DLCCStatus.START_INFEASIBLE and res.tries[0].status == "MAX_NODES"
    assert res.upper == 13.0  # no descent after a node cap: the one try
    assert "--max-nodes" in res.message and "start lower" not in res.message


def test_a_start_stopped_by_the_work_cap_descends_and_the_capped_bracket_says_so(start_13):
    """A work-capped try proves no infeasibility, and a lighter payload may be the easier
    solve: the search descends from it; a bracket whose upper end is capped names the cap."""
    from cable_robot.solvers.dlcc import PayloadSearch

    solver = _Threshold(start_13, 7.04, SolveStatus.WORK_LIMIT)
    res = PayloadSearch(solver, None, "rest").run(13.0, step=1.0, tol=0.1)
    assert [t.payload for t in res.tries[:3]] == [13.0, 6.5, 7.5]
    assert res.success and res.status is DLCCStatus.BRACKETED and res.dlcc <= 7.04 < res.upper
    assert "that try stopped at a cap, which proves no infeasibility" in res.message
    assert "--max-evaluations" in res.message


def _interrupt_on_call(solver, n: int, monkeypatch):
    """Make the ``n``-th ``solver.solve`` call raise KeyboardInterrupt (Ctrl-C mid-try)."""
    calls = []
    real = solver.solve

    def solve(*args, **kwargs):
        calls.append(args[0])
        if len(calls) == n:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(solver, "solve", solve)
    return calls


def test_an_interrupted_search_keeps_its_finished_tries(robot, monkeypatch):
    """Ctrl-C in the 2nd try: a partial result with the 1st try and its path, not an exception."""
    solver = TPBVPSolver(robot, "rigid", FAST)
    start = solver.solve(13.0)
    _interrupt_on_call(solver, 1, monkeypatch)
    res = dlcc(robot, "rigid", m0=13.0, step=3.0, start=start, solver=solver, partial_on_interrupt=True)
    assert res.status is DLCCStatus.INTERRUPTED and not res.success
    assert [t.payload for t in res.tries] == [13.0] and res.dlcc == 13.0 and res.best.payload == 13.0
    assert np.isnan(res.upper) and "partial result" in res.message and "at least 13 kg" in res.message
    assert "during the try at 16 kg" in res.message
    assert res.summary()["search_status"] == "INTERRUPTED"
    # without partial_on_interrupt the interrupt propagates (a study must stop, not go on)
    _interrupt_on_call(solver, 1, monkeypatch)
    with pytest.raises(KeyboardInterrupt):
        dlcc(robot, "rigid", m0=13.0, step=3.0, start=start, solver=solver)


def test_an_interrupt_between_tries_keeps_the_bracket(robot):
    """Ctrl-C right after a try is judged (in the progress sink): that try counts."""
    solver = TPBVPSolver(robot, "rigid", FAST)
    start = solver.solve(13.0)

    def progress(msg):
        if "try 2" in msg:
            raise KeyboardInterrupt

    res = dlcc(robot, "rigid", m0=13.0, step=3.0, start=start, solver=solver, progress=progress,
               partial_on_interrupt=True)
    assert res.status is DLCCStatus.INTERRUPTED and [t.payload for t in res.tries] == [13.0, 16.0]
    assert res.tries[1].feasible and res.dlcc == 16.0 and res.best.payload == 16.0
    assert "between tries" in res.message and "after 2 finished tries" in res.message


def test_an_interrupt_a_library_turned_into_another_error_keeps_the_partial_result(robot, monkeypatch):
    """NumPy turns a Ctrl-C inside CasADi's ``DM.__array__`` into a SystemError: with the stop
    flag set, that error is the interrupt (partial result); without it, it is a real error."""
    solver = TPBVPSolver(robot, "rigid", FAST)
    start = solver.solve(13.0)
    signalled = []

    def solve(*args, **kwargs):
        signalled.append(1)  # the signal handler ran, then the library re-raised as its own error
        raise SystemError("<function DM.__array__> returned a result with an exception set")

    monkeypatch.setattr(solver, "solve", solve)
    res = dlcc(robot, "rigid", m0=13.0, step=3.0, start=start, solver=solver, partial_on_interrupt=True,
               stop=lambda: bool(signalled))
    assert res.status is DLCCStatus.INTERRUPTED and res.dlcc == 13.0 and "during the try at 16 kg" in res.message
    signalled.clear()
    with pytest.raises(SystemError):  # no signal: the error is the solver's, and it propagates
        dlcc(robot, "rigid", m0=13.0, step=3.0, start=start, solver=solver, partial_on_interrupt=True,
             stop=lambda: False)


def test_a_stop_request_ends_the_search_before_the_next_try(robot):
    """An interrupt some library swallowed leaves only the CLI's flag: the search stops at the
    next try with the partial result, instead of running on."""
    asked = []
    res = dlcc(robot, "rigid", m0=20.0, step=1.0, tol=0.5, options=FAST, partial_on_interrupt=True,
               stop=lambda: asked.append(1) or len(asked) > 2)
    assert res.status is DLCCStatus.INTERRUPTED and len(res.tries) == 2 and res.dlcc == 21.0
    assert "between tries" in res.message


class _Threshold:
    """A stand-in for a TPBVP solver whose payloads are feasible up to ``capacity`` [kg]:
    it returns ``start`` relabelled, so the search's logic is checked exactly, in no time.
    Its infeasible tries end with ``failure``: a cap, or (TOLERANCE_NOT_MET) a solve that does
    not converge, as a move too short for the start payload does."""

    def __init__(self, start, capacity: float, failure: SolveStatus = SolveStatus.WORK_LIMIT):
        self.kind, self.robot, self.start, self.capacity = start.model, None, start, capacity
        self.options, self.failure, self.calls = TPBVPOptions(), failure, []
        self.fallbacks = []  # the ``fallback`` keyword of every solve

    def work_scale(self, stiffness=None):
        return 1.0  # a soft drive's work cap

    def solve(self, payload, stiffness=None, boundary="rest", guess=None, **caps):
        self.calls.append((float(payload), None if guess is None else float(guess.payload)))
        self.fallbacks.append(caps.get("fallback"))
        ok = payload <= self.capacity
        return dataclasses.replace(self.start, payload=float(payload), success=ok,
                                   status=SolveStatus.SUCCESS if ok else self.failure,
                                   message="ok" if ok else str(self.failure.name))

    def solve_continued(self, payload, stiffness=None, boundary="rest", guess=None, **caps):
        return self.solve(payload, stiffness, boundary, guess)


@pytest.fixture(scope="module")
def start_13(robot):
    return TPBVPSolver(robot, "rigid", FAST).solve(13.0)


def _search(start, capacity, hint, tol=0.1):
    from cable_robot.solvers.dlcc import PayloadSearch

    return PayloadSearch(_Threshold(start, capacity), None, "rest").run(13.0, tol=tol, start=start, hint=hint)


def test_a_good_hint_climbs_in_steps_of_tol_to_one_infeasible_try(start_13):
    """From hint - margin the search steps up by tol: the first infeasible payload ends it
    (an infeasible try near the capacity runs to a cap, so it is the costly kind)."""
    res = _search(start_13, capacity=23.87, hint=23.9)  # margin max(2 tol, 0.5% hint) = 0.2
    pay = [t.payload for t in res.tries]
    assert pay == pytest.approx([13.0, 23.7, 23.8, 23.9])
    assert [t.feasible for t in res.tries] == [True, True, True, False]
    assert res.success and res.dlcc == pytest.approx(23.8) and res.upper == pytest.approx(23.9)


def test_far_above_the_hint_the_climb_doubles_its_step(start_13):
    """Past hint + margin each feasible step doubles the next, then bisection closes the bracket."""
    res = _search(start_13, capacity=26.0, hint=23.0)
    pay = np.array([t.payload for t in res.tries])
    climb = np.diff(pay[1:next(i for i, t in enumerate(res.tries) if not t.feasible) + 1])
    assert climb == pytest.approx([0.1, 0.1, 0.1, 0.1, 0.2, 0.4, 0.8, 1.6])  # 22.8 -> 26.2
    assert res.success and res.dlcc <= 26.0 < res.upper and res.upper - res.dlcc <= 0.1 + 1e-9
    assert sum(not t.feasible for t in res.tries) <= 4  # bisecting 1.6 kg to 0.1 kg


def test_a_wide_margin_is_climbed_in_doubling_steps_up_to_a_quarter_of_it(start_13):
    """A stiff drive's jump lands 3 % below the direct value: from there the step doubles after
    every feasible try, up to margin / 4, instead of climbing the margin in steps of tol (31
    tries of 0.01 kg at K = 200 N m/rad, tf = 0.8 s); bisection then closes the bracket to tol."""
    from cable_robot.solvers.dlcc import PayloadSearch

    solver = _Threshold(start_13, capacity=19.33)
    res = PayloadSearch(solver, None, "rest").run(13.0, tol=0.01, start=start_13, hint=19.72, hint_margin=0.6)
    pay = np.array([t.payload for t in res.tries])
    up = np.diff(pay[1:next(i for i, t in enumerate(res.tries) if not t.feasible) + 1])
    assert up == pytest.approx([0.01, 0.02, 0.04, 0.08, 0.15][:up.size])  # capped at 0.6 / 4
    assert res.success and res.dlcc <= 19.33 < res.upper and res.upper - res.dlcc <= 0.01 + 1e-9
    # was 1 + 30 climbing tries of 0.01 kg; the hint lies 2 % above the capacity, so the closed
    # bracket is probed above twice (PROBE_GAP), each probe infeasible
    from cable_robot.solvers.dlcc import PROBES

    probes = res.tries[-PROBES:]
    assert [t.feasible for t in probes] == [False] * PROBES and all(t.payload > res.upper for t in probes)
    assert len(res.tries) <= 12 + PROBES


def test_the_hint_jump_gets_the_solvers_whole_work_cap(start_13):
    """The adaptive cap follows the work of the feasible tries so far, here the start's; the
    jump next to the hint is far from it, so it gets the solver's own cap (at K = 200 a
    16k-evaluation start capped the jump at 158k, and the search fell back to 1 kg steps).
    The climb after it is capped adaptively again."""
    from cable_robot.solvers.dlcc import PayloadSearch

    solver = _Threshold(start_13, capacity=23.87)
    caps = []
    real = solver.solve
    solver.solve = lambda payload, *a, **k: caps.append((payload, k.get("max_evaluations"))) or real(payload, *a, **k)
    # without a seed the jump is a continued solve: half the cap per solve, 1.5 caps in all
    solver.solve_continued = lambda payload, *a, **k: caps.append((payload, k.get("work_budget"))) or real(payload, *a)
    res = PayloadSearch(solver, None, "rest", adaptive_limit=2.0, min_evaluations=1).run(
        13.0, tol=0.1, start=start_13, hint=23.9)
    work = int(start_13.stats["node_evaluations"])
    full = TPBVPOptions().max_evaluations
    assert full is not None and 3 * work < full
    assert caps[0] == (pytest.approx(23.7), int(1.5 * full))
    assert [c for _, c in caps[1:]] == [2 * work] * (len(caps) - 1) and len(caps) == 3
    assert res.success and res.dlcc == pytest.approx(23.8)
    assert [t.max_evaluations for t in res.tries[1:]] == [full, 2 * work, 2 * work]


def test_the_start_is_judged_not_solved_again(start_13):
    solver = _Threshold(start_13, capacity=23.87)
    calls = []
    real = solver.solve
    solver.solve = lambda payload, *a, **k: calls.append(payload) or real(payload, *a, **k)
    from cable_robot.solvers.dlcc import PayloadSearch

    res = PayloadSearch(solver, None, "rest").run(13.0, tol=0.5, start=start_13, hint=23.0)
    assert res.tries[0].payload == 13.0 and res.tries[0].feasible and 13.0 not in calls
    assert res.tries[1].payload == pytest.approx(23.0 - 1.0)  # hint - max(2 tol, 0.5% hint)
    assert res.success and res.upper - res.dlcc <= 0.5 + 1e-9


def test_a_failed_hint_jump_is_no_bracket_end(start_13):
    """A jump that fails says nothing about the payload (a far warm start that does not
    converge): it must not cap the search below what the increments from m0 reach."""
    res = _search(start_13, capacity=20.5, hint=23.0, tol=0.5)
    assert not res.tries[1].feasible and res.tries[1].payload == pytest.approx(22.0)
    assert [t.payload for t in res.tries[2:4]] == [14.0, 15.0]  # the increments go on from m0
    assert res.success and res.dlcc <= 20.5 < res.upper and res.upper - res.dlcc <= 0.5 + 1e-9


class _FarJumpsCap(_Threshold):
    """Feasible up to ``capacity``, but a warm start from more than ``reach`` kg below runs out
    of work (status WORK_LIMIT), as a far jump near the capacity does; with ``far`` =
    TOLERANCE_NOT_MET it stalls instead, as do the warm tries of a short flexible move."""

    def __init__(self, start, capacity: float, reach: float, far: SolveStatus = SolveStatus.WORK_LIMIT):
        super().__init__(start, capacity)
        self.reach, self.far = reach, far

    def solve(self, payload, stiffness=None, boundary="rest", guess=None, **caps):
        if guess is not None and payload - guess.payload > self.reach + 1e-12:
            self.calls.append((float(payload), float(guess.payload)))
            return dataclasses.replace(self.start, payload=float(payload), success=False,
                                       status=self.far, message=f"{self.far.name}: too far a jump")
        return super().solve(payload, stiffness, boundary, guess)


class _Fold(_Threshold):
    """Feasible up to ``capacity``, but the chain of warm starts from the start follows a branch
    of extremals that ends at ``fold``: above it a try warm-started on that branch fails. A
    solve from the solver's own start (no guess) lands on the other branch, whose warm starts
    reach the capacity (the rigid model at tf = 0.8 s: 15.69 kg against 19.4 kg)."""

    def __init__(self, start, capacity: float, fold: float):
        super().__init__(start, capacity, failure=SolveStatus.TOLERANCE_NOT_MET)
        self.fold = fold

    def solve(self, payload, stiffness=None, boundary="rest", guess=None, **caps):
        self.calls.append((float(payload), None if guess is None else float(guess.payload)))
        other = guess is None or guess.stats.get("branch") == 2
        ok = payload <= self.capacity and (other or payload <= self.fold)
        return dataclasses.replace(self.start, payload=float(payload), success=ok,
                                   status=SolveStatus.SUCCESS if ok else self.failure, message="ok" if ok else "fold",
                                   stats=dict(self.start.stats, branch=2 if other else 1))


def test_a_warm_try_that_fails_below_the_hint_is_solved_once_more_cold(start_13):
    """Below the hint's jump payload the direct method carries the load, so a rigid try that
    fails from its warm start is solved again from the solver's own start, and the search
    climbs on from that branch to the capacity. Above the jump payload a failed try stays
    failed; without a hint, for a flexible model, or after a failed first try, nothing is
    retried."""
    from cable_robot.solvers.dlcc import PayloadSearch

    solver = _Fold(start_13, capacity=19.45, fold=15.7)
    res = PayloadSearch(solver, None, "rest").run(13.0, step=1.0, tol=0.1, start=start_13, hint=19.7)
    assert res.success and 19.35 <= res.dlcc <= 19.45 < res.upper, res.tries
    cold = [p for p, g in solver.calls if g is None]
    assert cold == [16.0], solver.calls  # 16 kg failed from 15 kg, then held from the quintic
    assert [t.feasible for t in res.tries if t.payload == 16.0] == [False, True]
    assert all(p < 19.5 for p in cold)  # 19.5 = hint - margin: nothing above it is retried
    plain = PayloadSearch(_Fold(start_13, capacity=19.45, fold=15.7), None, "rest").run(
        13.0, step=1.0, tol=0.1, start=start_13)
    assert plain.success and 15.6 <= plain.dlcc <= 15.7 < plain.upper  # the fold, without a hint
    # a flexible model's own start (its rigid path, lifted) is no retry worth its cost
    flexible = dataclasses.replace(start_13, model="flexible", stiffness=20.0)
    soft = _Fold(flexible, capacity=19.45, fold=15.7)
    res = PayloadSearch(soft, 20.0, "rest").run(13.0, step=1.0, tol=0.1, start=flexible, hint=19.7)
    assert all(g is not None for _, g in soft.calls) and res.dlcc <= 15.7
    # a first try that failed says the solver's own start does not reach this move: no retry
    failed = dataclasses.replace(start_13, payload=14.0, success=False, status=SolveStatus.TOLERANCE_NOT_MET)
    solver = _Fold(start_13, capacity=19.45, fold=15.7)
    first = PayloadSearch(solver, None, "rest")
    first._judge(failed, 0.0, 0.0, None)  # the search's first try, infeasible
    assert not first.tries[0].feasible
    assert first._try_below(16.0, start_13, 19.5).success is False and all(g is not None for _, g in solver.calls)


def test_a_flexible_warm_try_that_fails_below_the_hint_is_solved_once_more_from_the_hints_seed(start_13):
    """A flexible model's retry below the hint's jump starts from the hint's seed there (the
    direct minimum-effort path), not from its own start: at tf = 0.6 s and K = 20 N m/rad the
    warm tries from 4.986 kg failed at every payload up to 5.986 kg, the seeded one held there
    and the search reached 6.361 kg. Above the jump payload nothing is retried."""
    from cable_robot.solvers.dlcc import PayloadSearch

    flexible = dataclasses.replace(start_13, model="flexible", stiffness=20.0)
    soft = _Fold(flexible, capacity=19.45, fold=15.7)
    seeds = []

    def seed(m):
        seeds.append(float(m))
        return dataclasses.replace(flexible, payload=float(m), stats=dict(flexible.stats, branch=2))

    res = PayloadSearch(soft, 20.0, "rest").run(13.0, step=1.0, tol=0.1, start=flexible, hint=19.7, hint_seed=seed)
    assert seeds == pytest.approx([19.5, 16.0])  # the jump's seed, then the retry's at 16 kg
    assert [t.feasible for t in res.tries if t.payload == 16.0] == [False, True]
    assert res.success and 19.35 <= res.dlcc <= 19.45 < res.upper, res.tries
    assert all(g is not None for _, g in soft.calls)  # never from the solver's own start
    # without the seed the warm chain stops at the fold, as before
    plain = PayloadSearch(_Fold(flexible, capacity=19.45, fold=15.7), 20.0, "rest").run(
        13.0, step=1.0, tol=0.1, start=flexible, hint=19.7)
    assert plain.dlcc <= 15.7


class _Window(_Threshold):
    """Feasible from ``floor`` to ``capacity`` [kg]: below ``floor`` a cable goes slack (a short
    move's lighter payloads keep the cables less taut), above ``capacity`` the motors give out."""

    def __init__(self, start, capacity: float, floor: float):
        super().__init__(start, capacity, failure=SolveStatus.TENSION_VIOLATED)
        self.floor = floor
        self.system = types.SimpleNamespace(tension_barrier=True)  # the flexible model's: T is a state function

    def solve(self, payload, stiffness=None, boundary="rest", guess=None, **caps):
        res = super().solve(payload, stiffness, boundary, guess, **caps)
        if payload < self.floor:
            res = dataclasses.replace(res, success=False, status=SolveStatus.TENSION_VIOLATED, message="slack")
        return res


def test_a_failed_start_at_a_hint_below_it_descends_in_small_steps_from_the_hints_seeds(start_13):
    """A short move: the hint (7.1 kg) is below the task's 13 kg, so the search starts at the
    jump (6.9 kg). When that fails it steps down by HINTED_DESCENT, each try seeded by the hint's
    seed there, not by halving: halving lands below the window where the cables stay taut."""
    from cable_robot.solvers.dlcc import HINTED_DESCENT, PayloadSearch

    solver = _Window(start_13, capacity=6.5, floor=5.0)
    seeds = []

    def seed(m):
        seeds.append(m)
        return dataclasses.replace(start_13, payload=float(m))

    res = PayloadSearch(solver, None, "rest").run(13.0, tol=0.1, hint=7.1, hint_seed=seed)
    pay = [t.payload for t in res.tries]
    assert pay[:2] == pytest.approx([6.9, 6.9 * HINTED_DESCENT])  # 5.865 kg: inside the window
    assert seeds[:2] == pytest.approx(pay[:2]) and solver.calls[1][1] == pytest.approx(pay[1])
    assert res.success and 6.4 <= res.dlcc <= 6.5 < res.upper
    halved = PayloadSearch(_Window(start_13, capacity=6.5, floor=5.0), None, "rest").run(13.0, tol=0.1, hint=7.1)
    assert halved.status.name == "START_INFEASIBLE"  # no seeds: halving from 6.9 kg, all below 5 kg
    # a capacity below every hinted step: after them the descent halves (from 3.60 kg to 1.80 kg)
    low = PayloadSearch(_Window(start_13, capacity=2.0, floor=1.0), None, "rest").run(
        13.0, tol=0.1, hint=7.1, hint_seed=seed)
    pay = [t.payload for t in low.tries]
    assert pay[:6] == pytest.approx([6.9 * HINTED_DESCENT**k for k in range(5)] + [0.5 * 6.9 * HINTED_DESCENT**4])
    assert low.success and 1.9 <= low.dlcc <= 2.0 < low.upper


def test_a_capped_upper_end_is_tried_again_from_the_bracket(start_13):
    """A 1 kg step that stops at the work cap is no proof of infeasibility: once the bisection
    has closed on it, the upper end is tried again from the nearest feasible payload, and the
    search climbs on from there to the same DLCC a close start finds."""
    from cable_robot.solvers.dlcc import PayloadSearch

    far = PayloadSearch(_FarJumpsCap(start_13, capacity=15.6, reach=0.5), None, "rest").run(
        13.0, step=1.0, tol=0.1, start=start_13)
    assert far.success and 15.5 <= far.dlcc <= 15.6 + 1e-9, far.tries
    # 14 kg failed from 13 kg, then converged from 13.94 kg; the climb went on above it
    fourteen = [t for t in far.tries if t.payload == 14.0]
    assert [t.feasible for t in fourteen] == [False, True]
    assert any(t.feasible and t.payload > 15.0 for t in far.tries)
    # a truly infeasible upper end is tried once more and no further
    capped = [t for t in far.tries if not t.feasible and t.payload == far.upper]
    assert 1 <= len(capped) <= 2


def test_a_stalled_upper_end_tried_from_farther_away_is_tried_again_from_the_bracket(start_13):
    """K = 20 N m/rad at tf = 0.6 s: the bracket closed at [6.549, 6.611] kg, 6.611 kg having
    stalled (TOLERANCE_NOT_MET) from 6.486 kg, never from 6.549 kg, where a chain of close warm
    starts carried 6.975 kg. A failed upper end tried only from farther away than the bracket's
    feasible end is tried once more from it, whatever its status, and the search goes on."""
    from cable_robot.solvers.dlcc import PayloadSearch

    start = dataclasses.replace(start_13, payload=6.0)
    solver = _FarJumpsCap(start, capacity=7.0, reach=0.12, far=SolveStatus.TOLERANCE_NOT_MET)
    res = PayloadSearch(solver, None, "rest").run(6.0, step=0.2, tol=0.1, start=start)
    assert res.success and res.dlcc == pytest.approx(7.0) and res.upper == pytest.approx(7.1), res.tries
    # 6.2 kg stalled from 6.0 kg, the bisection held 6.1 kg, then 6.2 kg held from it
    assert np.allclose(solver.calls[:3], [(6.2, 6.0), (6.1, 6.0), (6.2, 6.1)])
    # the last upper end failed from the bracket's end itself: no retry
    assert [t.payload for t in res.tries].count(pytest.approx(7.1)) == 1
    # every try from a neighbour's path of this model is one stage: no smoothing fallback
    assert solver.fallbacks and not any(solver.fallbacks)
    # a failure at the static capacity is never retried
    held = _FarJumpsCap(start, capacity=7.0, reach=0.12)
    held.robot = types.SimpleNamespace(static_capacity=lambda: 6.15)
    hold = PayloadSearch(held, None, "hold")
    out = hold.run(6.0, step=0.2, tol=0.1, start=dataclasses.replace(start, boundary="hold"))
    assert [t.status for t in out.tries if t.payload == pytest.approx(6.2)] == ["STATIC_CAPACITY"]


def test_a_stiff_drives_search_narrows_its_bracket_further(start_13):
    """A stiff drive's warm tries reach only short steps near the capacity (K = 1,000 N m/rad:
    0.1 kg from the jump diverged, 0.05 kg steps carried 0.6 kg further): its bisection narrows
    the bracket to tol / STIFF_TOL_DIVISOR and its climb steps stay within twice that. A soft
    drive's search is unchanged."""
    from cable_robot.solvers.dlcc import STIFF_TOL_DIVISOR, PayloadSearch

    start = dataclasses.replace(start_13, model="flexible", stiffness=1000.0)
    widths = {}
    for stiff in (True, False):
        solver = _Threshold(start, capacity=15.63)
        solver.mode_at = lambda K, stiff=stiff: types.SimpleNamespace(stiff=stiff)
        said = []
        res = PayloadSearch(solver, 1000.0, "rest", progress=said.append).run(
            13.0, tol=0.1, start=start, hint=15.8, hint_margin=0.474)
        assert res.success and res.dlcc <= 15.63 < res.upper, res.tries
        widths[stiff] = res.upper - res.dlcc
        steps = np.diff([t.payload for t in res.tries[1:] if t.feasible])  # the climb from the jump
        assert any("a stiff drive" in m for m in said) == stiff
        if stiff:
            assert np.all(steps <= 2 * 0.1 / STIFF_TOL_DIVISOR + 1e-9)
    assert widths[True] <= 0.1 / STIFF_TOL_DIVISOR + 1e-9 < widths[False] <= 0.1 + 1e-9


def test_a_bracket_that_closes_below_the_hints_jump_narrows_and_climbs_on(start_13):
    """K = 20 N m/rad at tf = 0.6 s: the warm tries reach only short steps near the capacity,
    so the bracket closed at [6.736, 6.819] kg, below the hint's jump at 6.995 kg, while a chain
    of steps halved to 0.0125 kg carried 6.975 kg. A bracket whose failed end lies below the
    jump narrows to tol / SHORT_TOL_DIVISOR, once, and the retry rule climbs on from its
    midpoints. Without a hint, or when the capacity is at the jump, nothing changes."""
    from cable_robot.solvers.dlcc import SHORT_TOL_DIVISOR, PayloadSearch

    start = dataclasses.replace(start_13, model="flexible", stiffness=20.0, payload=6.0)
    fine = 0.1 / SHORT_TOL_DIVISOR

    def search(hint, capacity=7.0, margin=0.1, seed=None):
        solver = _FarJumpsCap(start, capacity=capacity, reach=0.03, far=SolveStatus.TOLERANCE_NOT_MET)
        said = []
        res = PayloadSearch(solver, 20.0, "rest", progress=said.append).run(
            6.0, step=0.1, tol=0.1, start=start, hint=hint, hint_margin=None if hint is None else margin,
            hint_seed=seed)
        return res, said

    res, said = search(hint=7.2)  # the jump to 7.1 kg fails, and so does every 0.1 kg step
    assert res.success and 7.0 - fine - 1e-9 <= res.dlcc <= 7.0 < res.upper <= res.dlcc + fine + 1e-9, res.tries
    assert sum("closed below the hint's jump" in m for m in said) == 1  # once
    steps = np.diff(sorted({t.payload for t in res.tries if t.feasible}))
    assert np.all(steps <= 2 * fine + 1e-9)  # no climb step above twice the narrowed bracket
    plain, said = search(hint=None)  # without a hint the first failed step ends it, as before
    assert plain.dlcc == pytest.approx(6.0) and plain.upper == pytest.approx(6.1)
    assert not any("closed below" in m for m in said)
    # a jump that holds (from the hint's seed there), the capacity just above it: the bracket
    # closes at tol above the jump, as before
    near, said = search(hint=7.3, capacity=7.25, seed=lambda m: dataclasses.replace(start, payload=m))
    assert near.dlcc == pytest.approx(7.2) and near.upper == pytest.approx(7.3), near.tries
    assert not any("closed below" in m for m in said)


def test_after_a_retried_end_holds_the_search_remembers_the_failures_above_it(start_13):
    """The climb's first failure (15 kg, capped from 13 kg) stays the bracket's upper end after
    the bisection's capped 14 kg holds on its retry: the next try is the midpoint 14.5 kg, not
    a new climb from 14 kg in steps of tol that passes 15 kg again."""
    from cable_robot.solvers.dlcc import PayloadSearch

    res = PayloadSearch(_FarJumpsCap(start_13, capacity=15.6, reach=0.5), None, "rest").run(
        13.0, step=2.0, tol=0.1, start=start_13)
    assert res.success and 15.5 <= res.dlcc <= 15.6 + 1e-9 < res.upper, res.tries
    pay = [t.payload for t in res.tries]
    retry = [i for i, t in enumerate(res.tries) if t.payload == 14.0 and t.feasible][0]
    assert pay[1:3] == [15.0, 14.0] and pay[retry + 1] == pytest.approx(14.5)
    assert [t.feasible for t in res.tries if t.payload == 15.0] == [False, True]  # retried from 14.94 kg
    assert not any(14.0 < m < 14.5 for m in pay)  # no climb in tol steps between them
    assert len(res.tries) == 20  # 25 when the climb forgot 15 kg and went on from 14 kg in 0.1 kg steps


class _Erratic(_Threshold):
    """A stand-in whose tries also fail at the payloads ``spurious`` below its capacity, as a
    warm try near a short move's capacity diverges or not by the payload's last digits."""

    def __init__(self, start, capacity: float, spurious: tuple[float, ...]):
        super().__init__(start, capacity, failure=SolveStatus.TOLERANCE_NOT_MET)
        self.spurious = spurious

    def solve(self, payload, stiffness=None, boundary="rest", guess=None, **caps):
        res = super().solve(payload, stiffness, boundary, guess, **caps)
        if any(abs(payload - m) < 1e-9 for m in self.spurious):
            return dataclasses.replace(res, success=False, status=SolveStatus.TOLERANCE_NOT_MET, message="diverging")
        return res


def test_a_bracket_closed_below_the_hint_is_probed_above_and_the_search_goes_on(start_13):
    """A bracket whose failed end lies more than PROBE_GAP below the hint is probed above it
    (from its feasible end): a probe that holds reopens the search, which then brackets the
    capacity past every spurious failure; at the capacity the probes fail and the search
    ends. A bracket that closes within PROBE_GAP of the hint is not probed."""
    from cable_robot.solvers.dlcc import PROBE_GAP, PROBES, PayloadSearch

    spurious = (23.5, 23.25)  # payloads the bisection meets, failing below the capacity
    solver = _Erratic(start_13, capacity=23.85, spurious=spurious)
    said: list[str] = []
    res = PayloadSearch(solver, None, "rest", progress=said.append).run(13.0, tol=0.1, start=start_13, hint=24.2)
    tried = [(round(t.payload, 4), t.feasible) for t in res.tries]
    assert res.success and 23.85 - 0.025 - 1e-9 <= res.dlcc <= 23.85 < res.upper, tried
    assert all((m, False) in tried for m in spurious), tried
    # each spurious failure closed a bracket, and the probe above it held
    for m in spurious:
        probe = next(i for i, line in enumerate(said) if "closed" in line and f"{m:.4g}] kg" in line)
        assert "feasible" in said[probe + 1] and "infeasible" not in said[probe + 1], said[probe:probe + 2]
    # the capacity is closer than PROBE_GAP below the hint's 24.2 kg: its last tries are failed probes
    assert [ok for _, ok in tried[-PROBES:]] == [False] * PROBES and all(m > res.upper for m, _ in tried[-PROBES:])
    # the same search, the hint within PROBE_GAP of the capacity and no spurious failure: no probe
    near = PayloadSearch(_Threshold(start_13, capacity=23.85), None, "rest").run(13.0, tol=0.1, start=start_13,
                                                                                  hint=23.9)
    assert near.upper > 23.9 * (1 - PROBE_GAP) and not any(t.payload > near.upper + 1e-9 for t in near.tries)
