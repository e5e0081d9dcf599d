"""Continuation in payload (solvers/continuation.py), on a solver whose outcomes are known:
a warm start converges when the payload jumps by at most 2 kg, up to a limit."""

import dataclasses

from cable_robot.solvers.continuation import solve_continued
from cable_robot.solvers.result import SolveStatus


@dataclasses.dataclass(frozen=True)
class Outcome:
    """The fields of a TrajectoryResult that the continuation reads."""

    payload: float
    success: bool
    status: SolveStatus
    message: str
    stats: dict
    model: str = "rigid"
    stiffness: float | None = None


class Solver:
    kind = "rigid"
    robot = type("R", (), {"drives": type("D", (), {"array": staticmethod(lambda name: [1.0])})()})()

    def __init__(self, reach: float = 2.0, limit: float = 100.0, time_out: tuple | None = None):
        self.reach, self.limit, self.time_out, self.calls = reach, limit, time_out, []
        self.progress = lambda msg: None

    def solve(self, payload, stiffness=None, boundary="rest", guess=None, *, max_evaluations=None, time_limit=None):
        self.calls.append(payload)
        if self.time_out is not None and self.time_out[0] < payload < self.time_out[1]:
            return Outcome(payload, False, SolveStatus.TIME_LIMIT, "time limit", {"node_evaluations": 7})
        ok = guess is not None and abs(payload - guess.payload) <= self.reach and payload <= self.limit
        return Outcome(payload, ok, SolveStatus.SUCCESS if ok else SolveStatus.TOLERANCE_NOT_MET,
                       "ok" if ok else "diverged", {"node_evaluations": 10})


START = Outcome(10.0, True, SolveStatus.SUCCESS, "ok", {"node_evaluations": 0})


def test_a_jump_that_converges_is_returned_as_it_is():
    s = Solver()
    res = solve_continued(s, 11.5, guess=START)
    assert res.success and s.calls == [11.5] and "continuation_path" not in res.stats


def test_a_failed_jump_is_walked_in_steps_that_halve_and_grow():
    s = Solver()
    res = solve_continued(s, 16.0, guess=START, max_solves=20)
    assert res.success and res.payload == 16.0
    path = res.stats["continuation_path"]
    done = [START.payload] + [m for m, _, ok in path if ok]
    assert all(b - a <= 2.0 + 1e-9 for a, b in zip(done, done[1:]))  # every accepted step within reach
    assert res.stats["node_evaluations"] == 10 * len(s.calls)  # the whole continuation's work
    assert res.stats["continuation_solves"] == len(s.calls)


def test_a_continuation_that_stalls_says_where():
    s = Solver(limit=13.0)
    res = solve_continued(s, 16.0, guess=START, max_solves=30)
    assert not res.success and res.payload == 16.0 and res.status is SolveStatus.TOLERANCE_NOT_MET
    assert "continuation from m_p=10 kg stalled at m_p=" in res.message
    reached = float(res.message.split("stalled at m_p=")[1].split(" kg")[0])
    assert 12.0 < reached <= 13.0


def test_a_time_limit_ends_the_continuation_at_once():
    """The jump to 16 kg fails (too far); the first step, to 13 kg, reaches the time limit:
    the continuation stops there, and the result says TIME_LIMIT (a machine-dependent outcome)."""
    s = Solver(time_out=(11.0, 15.0))
    res = solve_continued(s, 16.0, guess=START, max_solves=30)
    assert not res.success and res.status is SolveStatus.TIME_LIMIT
    assert s.calls == [16.0, 13.0]


def test_no_guess_means_no_continuation():
    s = Solver()
    res = solve_continued(s, 16.0, guess=None)
    assert not res.success and s.calls == [16.0]
