"""The direct DLCC of one grid by bisection of minimum-effort NLPs (solvers/direct_bisection.py),
against the max-payload NLP it replaces on the finer grids of a flexible drive."""

import dataclasses

import pytest

from cable_robot.errors import ParameterError
from cable_robot.solvers import direct
from cable_robot.solvers.dlcc_result import direct_dlcc
from cable_robot.solvers.direct import max_payload_refined, solve_direct
from cable_robot.solvers.direct_bisection import max_payload_bisected


@pytest.fixture(scope="module")
def coarse(robot):
    """The rigid `rest` max-payload optimum on 8 intervals (the start of a finer grid)."""
    return solve_direct(robot, "rigid", problem="max_payload", N=8)


def test_the_bracket_holds_the_max_payload_nlps_optimum(robot, coarse):
    """On a grid where the max-payload NLP converges (rigid, 12 intervals), the bisection's
    bracket holds its optimum: the lower end is a converged minimum-effort NLP, the upper
    end one that IPOPT found infeasible, and the bracket is as narrow as asked."""
    nlp = solve_direct(robot, "rigid", problem="max_payload", N=12, guess=coarse)
    assert nlp.success, nlp.message
    said = []
    res = max_payload_bisected(robot, "rigid", start=coarse, N=12, resolution=5e-3, progress=said.append)
    lo, hi = res.stats["dlcc_bracket_kg"]
    assert res.success and res.payload == lo and res.stats["N"] == 12
    assert lo - 1e-6 <= nlp.payload <= hi + 1e-6, (lo, nlp.payload, hi)
    assert hi - lo <= 5e-3 * coarse.payload + 1e-12
    tries = res.stats["bisection"]
    assert tries[0]["payload_kg"] == pytest.approx(coarse.payload)
    assert {t["payload_kg"]: t["feasible"] for t in tries}[lo] is True
    assert {t["payload_kg"]: t["feasible"] for t in tries}[hi] is False
    assert res.stats["iterations"] == sum(t["iterations"] for t in tries)
    assert len(said) == len(tries) and all("N = 12" in m for m in said)
    # as a DLCC result: the bracket's upper end is its upper
    d = direct_dlcc(res)
    assert d.success and d.dlcc == lo and d.upper == hi


def test_a_flexible_drives_refined_grids_are_bisected(robot, coarse, monkeypatch):
    """``refined_by="auto"``: the grids after the first are bracketed by bisection for a
    flexible drive (its max-payload NLP crawled there), solved by the NLP for the rigid
    model; the history says which, with the bracket. A flexible refinement ends once the
    value settles, its replay unverified (the undamped drive mode); a rigid one needs both."""
    calls = []
    gain = {"kg": 0.1}  # what each bisected grid adds to the coarser grid's value

    def fake_nlp(robot_, kind, **kw):
        calls.append(("nlp", kw["N"]))
        return dataclasses.replace(coarse, model=kind, payload=23.0 + kw["N"] / 1000,
                                   stats=dict(coarse.stats, N=kw["N"]))

    def fake_bisected(robot_, kind, *, start, N, **kw):
        calls.append(("bisection", N, kw["resolution"]))
        m = start.payload + gain["kg"]
        return dataclasses.replace(start, payload=m, stats=dict(start.stats, N=N, dlcc_method="bisection",
                                                                dlcc_bracket_kg=(m, m + 0.01)))

    monkeypatch.setattr(direct, "solve_direct", fake_nlp)
    monkeypatch.setattr(direct, "max_payload_bisected", fake_bisected)
    flex = max_payload_refined(robot, "flexible", stiffness=20.0, N=8, max_N=32, rel_tol=2e-3)
    assert calls == [("nlp", 8), ("bisection", 16, 1e-3), ("bisection", 32, 1e-3)]
    hist = flex.stats["refinement"]
    assert [h["method"] for h in hist] == ["nlp", "bisection", "bisection"]
    assert hist[1]["bracket_kg"] == pytest.approx((23.108, 23.118))
    assert not flex.verified and not flex.stats["converged_in_N"]  # +0.43 % a grid: not settled
    calls.clear()
    gain["kg"] = 0.001  # +0.004 %: settled after one bisected grid, though not verified
    flex = max_payload_refined(robot, "flexible", stiffness=20.0, N=8, max_N=32, rel_tol=2e-3)
    assert calls == [("nlp", 8), ("bisection", 16, 1e-3)] and flex.stats["converged_in_N"]
    calls.clear()
    max_payload_refined(robot, "rigid", N=8, max_N=16, rel_tol=2e-3)
    assert [c[0] for c in calls] == ["nlp", "nlp"]
    calls.clear()
    max_payload_refined(robot, "flexible", stiffness=20.0, N=8, max_N=16, rel_tol=2e-3, refined_by="nlp")
    assert [c[0] for c in calls] == ["nlp", "nlp"]


def test_a_stop_request_ends_the_bisection_and_the_refinement_at_the_next_nlp(robot, coarse, monkeypatch):
    """IPOPT turns a Ctrl-C into a failed solve, which the bisection would count as an
    infeasible payload and go on from (a Ctrl-C 20 s into ``dlcc --method direct --refine``
    took 247 s to end): the stop flag is polled after every NLP instead."""
    res = max_payload_bisected(robot, "rigid", start=coarse, N=12, resolution=5e-3, stop=lambda: True)
    assert res.stats["interrupted"] and len(res.stats["bisection"]) == 1
    assert res.success and res.stats["dlcc_bracket_kg"] == (coarse.payload, None)  # the one payload tried held
    grids = []

    def fake_nlp(robot_, kind, **kw):
        grids.append(kw["N"])
        return dataclasses.replace(coarse, stats=dict(coarse.stats, N=kw["N"]))

    monkeypatch.setattr(direct, "solve_direct", fake_nlp)
    out = max_payload_refined(robot, "rigid", N=8, max_N=64, stop=lambda: len(grids) >= 2)
    assert grids == [8, 16] and out.stats["interrupted"] and out.stats["N"] == 8  # N = 16 unfinished
    assert [h["N"] for h in out.stats["refinement"]] == [8]


@pytest.mark.parametrize("kwargs", [{"resolution": 0.0}, {"resolution": -1e-3}])
def test_bad_arguments(robot, coarse, kwargs):
    with pytest.raises(ParameterError, match="resolution"):
        max_payload_bisected(robot, "rigid", start=coarse, N=12, **kwargs)
    with pytest.raises(ParameterError, match="positive payload"):
        max_payload_bisected(robot, "rigid", start=dataclasses.replace(coarse, payload=0.0), N=12)
    with pytest.raises(ParameterError, match="refined_by"):
        max_payload_refined(robot, "rigid", N=8, refined_by="newton")
