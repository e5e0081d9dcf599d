"""The tension-barrier stages of the indirect method (solvers/tension_stages.py).

:class:`TensionStages` is a mixin of the TPBVP solver; here it is mixed into a stand-in
host whose back end replays a script of outcomes and whose cable tension is the first
state, so each decision (no barrier, the final barrier first, the whole schedule, the
tightening of delta, a cap) is seen without a robot or a real solve.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from cable_robot.solvers.bvp.budget import Meter
from cable_robot.solvers.bvp.outcome import BVPOutcome, BVPStatus
from cable_robot.solvers.guesses import thin
from cable_robot.solvers.tension_stages import NO_BARRIER, STRONG_BARRIER, TensionStages
from cable_robot.solvers.tpbvp_options import TPBVPOptions

OK, NOT_MET, WORK = BVPStatus.SUCCESS, BVPStatus.TOLERANCE_NOT_MET, BVPStatus.WORK_LIMIT
PARAMS = {"m_p": 13.0, "K": 20.0, "beta0": 0.0, "q0": 0.0}
FINAL = TPBVPOptions().barrier_final  # (0.01, 0.1)


def _sol(lowest: float, tag: float, status=OK, nodes: int = 9) -> BVPOutcome:
    """An outcome whose one cable tension (state 0) dips to ``lowest`` [N]; ``tag`` (state 1)
    tells which solution a stage started from."""
    y = np.vstack([np.linspace(lowest + 5.0, lowest, nodes), np.full(nodes, tag)])
    return BVPOutcome(x=np.linspace(0.0, 1.0, nodes), y=y, status=status, message=f"run {tag:g}", niter=3,
                      rms_residuals=np.zeros(nodes - 1))


class Host(TensionStages):
    """The solver's side of the mixin: one cable with bounds [0, 100] N, tension = state 0."""

    def __init__(self, script=(), *, barrier_on=True, **options):
        self.options = TPBVPOptions(**options)
        self.robot = types.SimpleNamespace(n=1, drives=types.SimpleNamespace(
            array=lambda key: np.array([0.0 if key == "min_tension" else 100.0])))
        self.nx = 1
        self.said = []
        self.progress = self.said.append
        self.model = types.SimpleNamespace(tension=types.SimpleNamespace(map=lambda m: lambda x, tau, *a: x + tau))
        self.system = types.SimpleNamespace(tension_barrier=barrier_on)
        self.ev = types.SimpleNamespace(control=lambda y, p: {"tau": np.zeros((1, y.shape[1]))})
        self.script = list(script)
        self.runs = []  # (barrier, tag of the starting solution, starting nodes)

    def _machinery(self, boundary):
        return self.system, self.ev

    def _params(self, params, bounds_on, smoothing, barrier=NO_BARRIER):
        return {"barrier": barrier, "bounds_on": bounds_on, "smoothing": smoothing}

    def _width(self, boundary, params):
        return self.options.final_width(boundary)  # a soft drive's: the options' final width

    def _warm(self, t, y, params):
        return thin(t, y, self.options.warm_limit())  # a soft drive's: thinned

    def _bvp(self, t, y, x0, xf, p, ev, meter, params):
        self.runs.append((p["barrier"], float(y[1, 0]), t.size))
        return self.script.pop(0)

    def stages(self, sol, barrier=NO_BARRIER, meter=None):
        self.stats = {"newton_iterations": 0, "continuation_steps": 0, "stages": []}
        return self._tension_stages(sol, None, None, PARAMS, barrier, boundary="rest", stats=self.stats,
                                    label="rigid", payload=13.0, meter=meter or Meter())


@pytest.mark.parametrize("host, sol", [
    (Host(tension=False), _sol(-5.0, 0)),  # tensions reported, not required
    (Host(barrier_on=False), _sol(-5.0, 0)),  # a mixed constraint: checked on the result only
    (Host(), _sol(-5.0, 0, status=NOT_MET)),
    (Host(), _sol(0.2, 0)),  # slack 0.2 N >= the final delta 0.1 N: the bounds are inactive
], ids=["not required", "no barrier in the system", "not converged", "bounds inactive"])
def test_a_solution_the_barrier_need_not_touch_is_returned_as_it_is(host, sol):
    assert host.stages(sol) == (sol, NO_BARRIER, True)
    assert host.runs == [] and host.said == []


def test_a_path_that_leaves_its_bounds_is_solved_with_the_final_barrier_straight_away():
    start = _sol(-0.5, 0)
    host = Host([_sol(0.3, 1)])
    sol, barrier, completed = host.stages(start)
    assert (sol.y[1, 0], barrier, completed) == (1.0, FINAL, True)
    assert host.runs == [(FINAL, 0.0, 9)]
    assert host.stats["stages"] == [{"bounds_on": 1.0, "smoothing": 0.0, "barrier_mu": 0.01, "barrier_delta": 0.1,
                                     "status": 0, "nodes": 9, "iterations": 3}]
    assert host.stats["continuation_steps"] == 1 and host.stats["newton_iterations"] == 3
    assert host.said == ["[rigid m_p=13 kg] a tension leaves its bounds by 0.5 N: on through the tension barrier",
                         "[rigid m_p=13 kg] stage barrier mu=0.01 delta=0.1 N: run 1 (9 nodes, 3 iterations)"]


def test_if_the_final_barrier_fails_the_whole_schedule_runs_from_the_unconstrained_path():
    host = Host([_sol(-1.0, 1, status=NOT_MET), _sol(0.5, 2), _sol(0.4, 3), _sol(0.2, 4)])
    sol, barrier, completed = host.stages(_sol(-1.0, 0))
    assert (sol.y[1, 0], barrier, completed) == (4.0, (0.01, 0.1), True)
    # each stage warm-starts the next; the schedule starts again from the path, not the failed run
    assert [(b, tag) for b, tag, _ in host.runs] == [(FINAL, 0.0), ((1.0, 1.0), 0.0), ((0.1, 0.3), 2.0),
                                                     ((0.01, 0.1), 3.0)]
    assert [s["status"] for s in host.stats["stages"]] == [3, 0, 0, 0] and host.stats["continuation_steps"] == 4


def test_a_capped_final_barrier_does_not_go_on_to_the_schedule():
    host = Host([_sol(-1.0, 1, status=WORK)])
    sol, barrier, _ = host.stages(_sol(-1.0, 0))
    assert sol.status is WORK and barrier == FINAL and len(host.runs) == 1


def test_an_exhausted_meter_stops_before_a_stage_and_the_solve_is_not_complete():
    meter = Meter(max_evaluations=10, evaluations=11)
    start = _sol(-1.0, 0)
    assert Host([_sol(0.5, 1)]).stages(start, meter=meter) == (start, NO_BARRIER, False)


def test_a_barrier_solution_below_its_bound_is_tightened_by_tenfold_smaller_delta():
    host = Host([_sol(-0.05, 1), _sol(0.01, 2)])
    sol, barrier, completed = host.stages(_sol(-0.2, 0), barrier=FINAL)  # warm-started with the barrier on
    assert sol.y[1, 0] == 2.0 and completed
    assert barrier == pytest.approx((0.01, 0.001))
    assert [b for b, _, _ in host.runs] == [pytest.approx((0.01, 0.01)), pytest.approx((0.01, 0.001))]
    assert "tension 0.2 N below its bound: barrier mu=0.01 delta=0.01 N" in host.said[0]


def test_tightening_stops_after_barrier_tighten_stages():
    """Two tightened stages (barrier_tighten = 2) still dip below the bound: one stage of the
    stronger barrier follows, from the last of them, and is kept because it dips less."""
    host = Host([_sol(-0.1, 1), _sol(-0.05, 2), _sol(-0.01, 3)], barrier_tighten=2)
    sol, barrier, completed = host.stages(_sol(-0.2, 0), barrier=FINAL)
    assert [r[0] for r in host.runs] == [pytest.approx((0.01, 0.01)), pytest.approx((0.01, 0.001)), STRONG_BARRIER]
    assert host.runs[2][1] == 2.0 and sol.y[1, 0] == 3.0 and completed and barrier == STRONG_BARRIER


@pytest.mark.parametrize("status, completed", [(NOT_MET, True), (WORK, False)])
def test_a_failed_tightening_keeps_the_converged_solution(status, completed):
    """A tightened stage that fails leaves the converged solution; the stronger barrier's stage
    after it (none after a cap) is kept only if it converges with a larger slack."""
    start = _sol(-0.2, 0)
    host = Host([_sol(-0.1, 1, status=status), _sol(-0.3, 2)])
    sol, barrier, done = host.stages(start, barrier=FINAL)
    assert sol is start and barrier == FINAL and done == completed
    assert len(host.runs) == (2 if status == NOT_MET else 1)


def test_the_stronger_barrier_keeps_a_tension_the_tightening_could_not():
    """K = 50 at tf = 0.6 s, 6.0 kg: the tightened stage did not converge and the path kept a
    cable 0.235 N below its bound; the stronger barrier's stage from it converged inside."""
    start = _sol(-0.235, 0)
    host = Host([_sol(-0.1, 1, status=NOT_MET), _sol(0.096, 2)])
    sol, barrier, completed = host.stages(start, barrier=FINAL)
    assert sol.y[1, 0] == 2.0 and barrier == STRONG_BARRIER and completed
    assert host.runs[1][:2] == (STRONG_BARRIER, 0.0)  # from the converged solution
    assert any("stronger barrier" in line for line in host.said)


def test_a_stage_starts_from_the_solution_thinned_like_a_warm_start():
    host = Host([_sol(0.3, 1)], warm_nodes=10)  # thinned while above 10 nodes (warm_limit 20)
    host.stages(_sol(-1.0, 0, nodes=101))
    assert host.runs[0][2] == 8  # 101 -> 51 -> 26 -> 14 -> 8 nodes


@pytest.mark.parametrize("guess, barrier", [
    (None, NO_BARRIER),
    (types.SimpleNamespace(method="direct", stats={"tension": {"required": True}}), FINAL),
    (types.SimpleNamespace(method="direct", stats={"tension": {"required": False}}), NO_BARRIER),
    (types.SimpleNamespace(method="indirect", stats={"tension": {"barrier_mu": 0.1, "barrier_delta": 0.03}}),
     (0.1, 0.03)),
    (types.SimpleNamespace(method="indirect", stats={"tension": {"barrier_mu": 0.0, "barrier_delta": None}}),
     NO_BARRIER),
    (types.SimpleNamespace(method="indirect", stats={}), NO_BARRIER),
])
def test_a_warm_start_continues_with_the_barrier_it_was_solved_with(guess, barrier):
    assert Host()._guess_barrier(guess) == barrier
