"""How a finished TPBVP solve is judged: the quantities it is judged on, and the rule.

:class:`cable_robot.solvers.tpbvp.TPBVPSolver` first derives what a solution implies (its
torques against their bounds, the Eq. 18 accuracy of their replay, the tension slack on
the mesh and on the replay, the `hold` end torques), collected in :class:`Checks`; then
:func:`classify` turns the back end's outcome and those checks into one
:class:`~cable_robot.solvers.result.SolveStatus` and its message. The rule is the
certificate of docs/model.md §6: a converged run, a homotopy that finished, the accuracy
ε, admissible torques, the tension bounds (when required) and, for `hold`, the holding
torques at both ends, checked in that order.
"""

from __future__ import annotations

import dataclasses

from .bvp.budget import Meter
from .bvp.outcome import BVPOutcome
from .result import SolveStatus


@dataclasses.dataclass(frozen=True)
class Checks:
    """What a solve is judged on.

    Attributes:
        completed: The homotopy ran to its last stage (a cap can stop it between stages).
        accuracy: Eq. 18, 1/2 |x(tf) - xf|^2 of the replayed torques (inf if not replayed).
        bound_violation: Largest excess of a torque over its bounds [N m] (>= 0).
        slack_mesh: Smallest tension slack on the mesh [N] (negative: outside the bounds).
        slack_replay: The same on the replayed path [N] (nan if not replayed).
        min_tension_mesh: Smallest tension on the mesh [N].
        hold_gap: Largest difference of the applied from the holding torque at the ends [N m]
            (0 for `rest`).
        barrier_mu: The tension barrier's weight the solve ended with (0: none).
    """

    completed: bool
    accuracy: float
    bound_violation: float
    slack_mesh: float
    slack_replay: float
    min_tension_mesh: float
    hold_gap: float = 0.0
    barrier_mu: float = 0.0

    @property
    def tension_slack(self) -> float:
        """The smaller slack of the mesh and the replay (the mesh's where there is no replay) [N]."""
        return min(self.slack_mesh, self.slack_replay if self.slack_replay == self.slack_replay else self.slack_mesh)


def classify(run: BVPOutcome, checks: Checks, options, meter: Meter) -> tuple[SolveStatus, str]:
    """The status and message of a solve whose last back-end run is ``run``.

    Args:
        run: The last BVP run of the solve.
        checks: What the solution implies (:class:`Checks`).
        options: The solve's :class:`~cable_robot.solvers.tpbvp_options.TPBVPOptions`
            (``accuracy``, ``bound_tol``, ``tension``, ``tension_tol``).
        meter: The solve's work account (which cap stopped an unfinished homotopy).
    """
    status, message = run.status.solve_status, str(run.message)
    if status is not SolveStatus.SUCCESS:
        return status, message
    o = options
    if not checks.completed:  # a cap stopped the homotopy between stages
        if meter.passed() == "time":
            return SolveStatus.TIME_LIMIT, (f"time limit {meter.time_limit:g} s reached (the safety net time_limit; "
                                            "raise or remove it)")
        return SolveStatus.WORK_LIMIT, f"work cap of {meter.max_evaluations} node evaluations reached (max_evaluations)"
    if not checks.accuracy <= o.accuracy:
        return SolveStatus.ACCURACY_NOT_MET, f"Eq. 18 accuracy {checks.accuracy:.3g} > epsilon {o.accuracy:.3g}"
    if checks.bound_violation > o.bound_tol:
        return SolveStatus.BOUNDS_VIOLATED, f"torques leave their bounds by {checks.bound_violation:.3g} N m"
    if o.tension and checks.tension_slack < -o.tension_tol:
        where = "on the mesh" if checks.slack_mesh < -o.tension_tol else "on the replayed path"
        mu = checks.barrier_mu
        return SolveStatus.TENSION_VIOLATED, (
            f"a cable tension leaves its bounds by {-checks.tension_slack:.3g} N {where} (min tension "
            f"{checks.min_tension_mesh:.3g} N on the mesh; tension bounds required, "
            f"{'barrier mu=' + format(mu, 'g') if mu > 0 else 'no barrier'})")
    if checks.hold_gap > o.bound_tol:
        return SolveStatus.BOUNDS_VIOLATED, (
            f"the motors cannot hold the load at the ends (applied torque differs from the holding torque by "
            f"{checks.hold_gap:.3g} N m): the payload exceeds the static capacity")
    return status, message
