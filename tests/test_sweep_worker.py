"""The verdict of a computed sweep point (cable_robot.app.sweep.worker.outcome)."""

from __future__ import annotations

import pytest

from cable_robot.app.sweep.worker import AGREEMENT, outcome


def _summary(rel=0.004, indirect=True, direct=True, ind=21.938, upper=None) -> dict:
    upper = ind + 0.1 if upper is None else upper
    return {"indirect_kg": ind, "indirect_upper_kg": upper, "direct_kg": None if rel is None else ind * (1 + rel),
            "indirect_success": indirect, "indirect_status": "SUCCESS" if indirect else "WORK_LIMIT",
            "indirect_message": None if indirect else "work cap reached",
            "direct_success": direct, "direct_status": "SUCCESS" if direct else "Infeasible_Problem_Detected",
            "direct_message": None, "relative_difference": rel}


def test_two_converged_methods_that_agree_are_ok():
    assert outcome(_summary(0.0054)) == ("ok", None)
    assert outcome(_summary(-AGREEMENT)) == ("ok", None)


def test_the_bracket_of_a_coarse_search_is_not_a_disagreement():
    """--tol 1: the bisection ends at [17.629, 18.629] kg for a direct 18.629 kg (+5.67%)."""
    assert outcome(_summary(18.629 / 17.629 - 1, ind=17.629, upper=18.629)) == ("ok", None)
    assert outcome(_summary(19.0 / 17.629 - 1, ind=17.629, upper=18.629))[0] == "disagree"


@pytest.mark.parametrize("rel", [0.0859, -0.02])
def test_two_converged_methods_more_than_one_percent_apart_disagree(rel):
    """The K = 200 rest point of the bundled robot: indirect 21.938 kg (tol 0.1 kg), direct
    23.821 kg (+8.59%), both converged, was marked ok."""
    status, why = outcome(_summary(rel))
    assert status == "disagree" and f"{100 * rel:+.2f}%" in why and "--max-evaluations" in why


def test_a_method_that_did_not_converge_is_named():
    status, why = outcome(_summary(0.3, indirect=False))
    assert status == "unconverged" and why == "indirect: WORK_LIMIT (work cap reached)"
    status, why = outcome(_summary(None, direct=False))
    assert status == "unconverged" and why.startswith("direct: Infeasible_Problem_Detected")


def test_a_search_starts_from_the_task_payload_unless_a_cable_is_slack_at_it():
    import types

    from cable_robot.app.sweep.worker import start_payload
    from cable_robot.errors import NegativeTensionError

    class Robot:
        task = types.SimpleNamespace(payload=13.0, x0=(0.0,), xf=(1.0,))

        def __init__(self, slack):
            self.slack = slack

        def with_task(self, **changes):
            if self.slack:
                raise NegativeTensionError("cable 1 slack")
            return self

        def static_capacity(self, poses):
            return 10.0

    assert start_payload(Robot(False), goal=(2.0,)) == 13.0  # above the static capacity: a rest move may carry it
    assert start_payload(Robot(True), goal=(2.0,)) == 5.0
