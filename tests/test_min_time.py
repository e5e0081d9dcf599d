"""Minimum-time moves (cable_robot.solvers.min_time): the bisection on tf against a stand-in
solver whose threshold is known, and both methods on the point mass."""

from __future__ import annotations

import numpy as np
import pytest

from cable_robot import ParameterError
from cable_robot.solvers.min_time import MinTimeStatus, direct_min_time, min_time
from cable_robot.solvers.result import SolveStatus, TrajectoryResult
from cable_robot.solvers.tpbvp import TPBVPOptions


def _stand_in(threshold: float, calls: list):
    """A 'solver' whose move is feasible exactly when tf >= threshold [s]."""
    def solve(tf, guess, limit):
        calls.append((tf, None if guess is None else float(guess.t[-1]), limit))
        ok = tf >= threshold
        z = np.zeros((6, 3))
        return TrajectoryResult(model="rigid", payload=1.0, stiffness=None, boundary="rest",
                                t=np.linspace(0, tf, 3), x=np.zeros((12, 3)), psi=np.zeros((12, 3)), tau=z,
                                tau_mid=z[:, :2], upper=z + 1, lower=z, tension=z + 1.0, cable_lengths=z,
                                motor_speed=z, success=ok,
                                status=SolveStatus.SUCCESS if ok else SolveStatus.TOLERANCE_NOT_MET,
                                message="" if ok else "diverged", accuracy=0.0, max_residual=0.0, cost=0.0,
                                stats={"node_evaluations": 1000})
    return solve


@pytest.mark.parametrize("threshold", [0.7234, 1.37, 0.2])
def test_the_bisection_brackets_a_known_threshold(robot, threshold):
    """From a start above or below it, the result is the shortest feasible duration found, within
    tol above the threshold, with an infeasible one within tol below."""
    calls = []
    res = min_time(robot, "rigid", 13.0, tol=0.002, solve=_stand_in(threshold, calls))
    assert res.success and res.status is MinTimeStatus.BRACKETED
    assert threshold <= res.tf <= threshold + 0.002 and res.lower < threshold and res.tf - res.lower <= 0.002
    assert [t.tf for t in res.tries] == [c[0] for c in calls]
    feasible = [t.tf for t in res.tries if t.feasible]
    assert all(t.feasible == (t.tf >= threshold) for t in res.tries)  # monotone, as the stand-in
    assert res.tf == min(feasible) and res.best.t[-1] == pytest.approx(res.tf)
    # every try after the first feasible one is warm-started from the nearest feasible path
    firsts = next(i for i, t in enumerate(res.tries) if t.feasible)
    assert all(c[1] is not None for c in calls[firsts + 1:])


def test_a_failed_try_is_solved_once_more_from_the_seed(robot):
    """Feasible from 0.7 s, but from a neighbour or the quintic only from 0.75 s (a soft drive
    near its minimum time): a seed at the failed duration (the direct minimum-effort path there)
    carries the bisection down to 0.7 s; without seeds it stops at 0.75 s."""
    import dataclasses

    base = _stand_in(0.7, [])

    def solve(tf, guess, limit):
        res = base(tf, guess, limit)
        seeded = guess is not None and guess.stats.get("seed")
        if res.success and tf < 0.75 and not seeded:
            return dataclasses.replace(res, success=False, status=SolveStatus.TOLERANCE_NOT_MET, message="stalled")
        return res

    seeds, starts = [], []

    def seed(tf):
        seeds.append(tf)
        return dataclasses.replace(base(tf, None, None), stats={"seed": True, "node_evaluations": 1})

    def logged(tf, guess, limit):
        starts.append((tf, bool(guess is not None and guess.stats.get("seed"))))
        return solve(tf, guess, limit)

    res = min_time(robot, "rigid", 13.0, tol=0.002, solve=logged, seed=seed)
    assert res.success and 0.7 <= res.tf <= 0.702 and res.lower < 0.7
    assert seeds and all(t < 0.75 for t in seeds)  # only tries below the neighbours' reach are seeded
    # after a try that only its seed made feasible, the next starts from its seed: one solve, not two
    by_try = [[s for t, s in starts if t == tr.tf] for tr in res.tries]
    needed = [i for i, (tr, st) in enumerate(zip(res.tries, by_try)) if tr.feasible and st == [False, True]]
    assert needed and all(by_try[i + 1][0] for i in needed if i + 1 < len(by_try))
    assert any(st == [True] for st in by_try)
    plain = min_time(robot, "rigid", 13.0, tol=0.002, solve=solve)
    assert plain.success and 0.75 <= plain.tf <= 0.752


def test_a_second_seed_is_asked_for_only_when_the_first_fails(robot):
    """A seed callable may give several starts (direct_seeder: from the stretched minimum, then
    from the NLP's default guess), computed lazily: below 0.75 s only the second serves here, so
    each such try asks for both; a try its neighbour solves asks for none."""
    import dataclasses

    base = _stand_in(0.7, [])
    asked = []

    def solve(tf, guess, limit):
        res = base(tf, guess, limit)
        good = guess is not None and guess.stats.get("seed") == "second"
        if res.success and tf < 0.75 and not good:
            return dataclasses.replace(res, success=False, status=SolveStatus.TOLERANCE_NOT_MET, message="stalled")
        return res

    def seed(tf):
        for which in ("first", "second"):
            asked.append((tf, which))
            yield dataclasses.replace(base(tf, None, None), stats={"seed": which, "node_evaluations": 1})

    res = min_time(robot, "rigid", 13.0, tol=0.002, solve=solve, seed=seed)
    assert res.success and 0.7 <= res.tf <= 0.702
    feasible_below = [t.tf for t in res.tries if t.feasible and t.tf < 0.75]
    assert feasible_below and all((tf, "second") in asked for tf in feasible_below)
    assert not any(tf >= 0.75 for tf, _ in asked)


def test_no_feasible_duration_is_named(robot):
    res = min_time(robot, "rigid", 13.0, solve=_stand_in(1e9, []))
    assert not res.success and res.status is MinTimeStatus.NO_FEASIBLE_DURATION and np.isnan(res.tf)
    assert "static capacity" in res.message


def test_the_work_cap_follows_the_feasible_tries(robot):
    calls = []
    min_time(robot, "rigid", 13.0, solve=_stand_in(0.7, calls), options=TPBVPOptions(max_evaluations=500_000))
    assert calls[0][2] == 500_000  # nothing feasible yet: the options' cap
    assert all(c[2] == 100_000 for c in calls[1:])  # then 10 x 1000, at least min_evaluations


@pytest.mark.parametrize("kw", [{"tol": 0.0}, {"payload": -1.0}, {"tf0": 0.0}, {"tf0": float("nan")}])
def test_bad_arguments_are_parameter_errors(robot, kw):
    args = {"payload": 13.0, **kw}
    with pytest.raises(ParameterError):
        min_time(robot, "rigid", args.pop("payload"), solve=_stand_in(1.0, []), **args)


def test_both_methods_agree_on_the_point_mass(point_mass_robot):
    """Rigid, torque-only (with the tensions required, tests/test_mintime.py has the default robot):
    the bisection and the NLP with tf free within 1 %; and the inverse of the DLCC: at the 1 s
    move's DLCC (14.46 kg, tests/test_cable_count.py) the minimum time is 1 s; and the seeds
    the direct minimum gives the bisection (direct_seeder)."""
    opts = TPBVPOptions(tension=False)
    ind = min_time(point_mass_robot, "rigid", 9.0, tol=0.005, options=opts)
    direct = direct_min_time(point_mass_robot.with_duration(ind.tf), "rigid", 9.0, require_tension=False,
                             guess=ind.best)
    assert ind.success and direct.success and ind.best.verified
    assert direct.tf == pytest.approx(ind.tf, rel=0.01)
    assert ind.tf < 1.0  # 9 kg is well under the 1 s capacity
    at_dlcc = direct_min_time(point_mass_robot, "rigid", 14.46, require_tension=False)
    assert at_dlcc.tf == pytest.approx(1.0, abs=0.01)
    # direct_seeder: above the direct minimum, the direct minimum-effort path of that duration
    # (last node at tf, costates from its multipliers), which the TPBVP at tf solves from;
    # below it none (no path exists there for the NLP)
    from cable_robot.solvers.min_time import direct_seeder
    from cable_robot.solvers.tpbvp import TPBVPSolver

    seed = direct_seeder(point_mass_robot, "rigid", 9.0, direct.best, require_tension=False)
    assert list(seed(0.9 * direct.tf)) == []
    tf = 1.1 * direct.tf
    s = next(iter(seed(tf)), None)  # the first (from the stretched minimum); the second only if asked
    assert s is not None and s.method == "direct" and s.t[-1] == pytest.approx(tf) and np.any(s.psi != 0)
    assert TPBVPSolver(point_mass_robot.with_duration(tf), "rigid", opts).solve(9.0, guess=s).success

