"""Diagnoses of infeasible ``cable-robot solve`` requests, from the static capacity.

The static capacity (:meth:`cable_robot.robot.Robot.static_capacity`, 18.63 kg on the
bundled robot) is the largest payload the motors can hold at rest at the task's ends. A
`hold` path must hold the load at both ends, so no `hold` payload above it is feasible:
it is refused without a solve. A `rest` path may carry a little more (the rigid `rest`
DLCC is 22.9 kg), so a failed `rest` solve above it gets a hint, not a verdict.
"""

from __future__ import annotations

import math
import shlex


def dlcc_command(model: str, boundary: str = "rest", *, robot=None, stiffness: float | None = None,
                 tf: float | None = None) -> str:
    """The `cable-robot dlcc` command line of the same robot, model, K, duration and boundary as
    the request a hint is for (only the options that request set)."""
    parts = ["cable-robot dlcc", f"--model {model}"]
    if robot is not None:
        parts.append(f"--robot {shlex.quote(str(robot))}")
    if stiffness is not None and model != "rigid":
        parts.append(f"--stiffness {stiffness:g}")
    if tf is not None:
        parts.append(f"--tf {tf:g}")
    if boundary != "rest":
        parts.append(f"--boundary {boundary}")
    return " ".join(parts)


def hold_infeasible(model: str, payload: float, capacity: float, command: str | None = None) -> str:
    """Why a `hold` payload above the static capacity has no trajectory (the solve's message);
    ``command``: the `dlcc` command line to suggest (default: :func:`dlcc_command` of ``model``)."""
    command = command or dlcc_command(model, "hold")
    return (f"{payload:g} kg exceeds the static capacity {capacity:.4g} kg by {payload - capacity:.3g} kg: the "
            "motors cannot hold the load at the ends, so no `hold` trajectory exists (docs/model.md section 5); "
            f"not solved. The `hold` DLCC is at most {capacity:.4g} kg: `{command}`")


def _kg(value: float) -> str:
    """A mass for a message: 4 significant digits, whole kilograms with separators above 10 t."""
    return f"{value:.4g}" if abs(value) < 1e4 else f"{value:,.0f}"


def capacity_hint(model: str, boundary: str, payload: float, capacity: float, command: str | None = None) -> str | None:
    """A hint for a failed solve: None unless a `rest` payload is above the static capacity;
    ``command``: the `dlcc` command line to suggest (default: :func:`dlcc_command` of ``model``)."""
    if boundary != "rest" or not math.isfinite(capacity) or not payload > capacity:
        return None
    return (f"{_kg(payload)} kg is {_kg(payload - capacity)} kg above the static capacity {capacity:.4g} kg (the most "
            "the motors can hold at rest at the ends): the payload is likely beyond the capacity; find it with "
            f"`{command or dlcc_command(model)}`")


#: A tension this far below 0 [N] or less is a solver's tolerance, not a pushing cable: a direct
#: path solved with the tension bounds ends within IPOPT's tolerance of them (-6.5e-7 N at
#: K = 1,000 N m/rad), and a TPBVP path passes its check within ``TPBVPOptions.tension_tol``.
TENSION_NOISE = 1e-4


def tension_warnings(model: str, min_tension: float | None) -> list[str]:
    """What a converged torque-only path (``--tension off``) with a cable tension below 0 [N]
    (by more than :data:`TENSION_NOISE`) should tell its user (else nothing).

    The motor bounds (the pull-only bound on the torque included) do not keep the tension
    of the flexible model, which goes through the spring, >= 0; the tension bounds do.
    """
    if min_tension is None or not min_tension < -TENSION_NOISE:
        return []
    return [f"the cable tension of this {model} path falls to {min_tension:.3g} N: a cable would have to push; the "
            f"torque bounds do not keep it >= 0 (`--tension on`, the default, requires it)"]


#: A smooth path's demand above which a failed solve is blamed on the duration: the optimum
#: can share the load among the motors better than a quintic, but not by this much.
DEMAND_LIMIT = 2.0


def smooth_move_demand(robot, payload: float, samples: int = 101) -> tuple[float, float]:
    """What the smooth rest-to-rest move (the quintic of :func:`cable_robot.solvers.guesses.quintic_guess`)
    over the task's duration asks of rigid drives, by numeric inverse dynamics:
    (peak |tau| / tau_s, peak |drum speed| / omega_m) over the motors and ``samples`` instants.

    Args:
        robot: The robot.
        payload: m_p [kg].
        samples: Instants over [0, tf].

    Returns:
        The two ratios [-]: above 1, the quintic exceeds the stall torque or the no-load speed.
    """
    import numpy as np

    from ..reference import NumericReference
    from ..solvers.guesses import quintic_guess
    from ..solvers.verify import drive_torques

    task, m = robot.task, robot.kinematics.nx
    t = np.linspace(0.0, task.tf, samples)
    x0, xf = np.asarray(task.x0, float), np.asarray(task.xf, float)
    path = quintic_guess(x0, xf, m, t, task.tf)
    X, Xd = path[:m], path[m:2 * m]
    s = t / task.tf
    Xdd = (xf[:m] - x0[:m])[:, None] * (60 * s - 180 * s**2 + 120 * s**3) / task.tf**2
    ref = NumericReference(robot)
    tau = drive_torques(ref, payload, X, Xd, Xdd)
    betad = np.column_stack([-(ref.jacobian(X[:, k]) @ Xd[:, k]) / ref.r for k in range(samples)])
    torque = float(np.max(np.abs(tau) / robot.drives.array("stall_torque")[:, None]))
    speed = float(np.max(np.abs(betad) / robot.drives.array("no_load_speed")[:, None]))
    return torque, speed


def continuation_hint(stats: dict, tf: float, command: str = "cable-robot dlcc") -> str | None:
    """A hint for a failed ``rest`` solve whose duration continuation (docs/model.md §6) converged
    at another duration but not at the move's own ``tf`` [s] (else None): it names the duration
    nearest to tf that the payload was carried over (or converged at), so the user can take it.

    Args:
        stats: The failed result's ``stats`` (``stats["duration_continuation"]``: the durations
            tried [s] and their statuses).
        tf: The move's duration [s].
        command: The `cable-robot dlcc` command line of the request (:func:`dlcc_command`).
    """
    from ..solvers.result import CONVERGED

    converged = {status.name for status in CONVERGED}
    tried = [d for d in (stats or {}).get("duration_continuation") or ()
             if d.get("status") in converged and not math.isclose(float(d["tf_s"]), tf)]
    if not tried:
        return None
    near = min(tried, key=lambda d: abs(math.log(float(d["tf_s"]) / tf)))
    carried = near["status"] == "SUCCESS"
    longer = float(near["tf_s"]) > tf
    return (f"the same payload {'is carried' if carried else 'converges'} over tf = {float(near['tf_s']):.3g} s "
            f"(the duration continuation{'' if carried else ', ' + near['status']}), but the continuation from it "
            f"to tf = {tf:g} s did not converge: "
            + ("the move is likely too short for these drives at this payload; lengthen it (--tf, or [task] tf) "
               f"or find the capacity at this duration ({command})" if longer else
               "a shorter move was solved; lengthening this one may make it harder still, so try a lighter payload "
               f"({command})"))


def duration_hint(robot, payload: float) -> str | None:
    """A hint for a failed solve whose move is too short for the motors (else None): when the
    smooth move over tf needs more than :data:`DEMAND_LIMIT` times the stall torque or the
    no-load speed (:func:`smooth_move_demand`). It advises a lighter payload only if the move
    without one is within that limit."""
    try:
        torque, speed = smooth_move_demand(robot, payload)
    except Exception:  # noqa: BLE001 - a hint must never hide the solver's own answer
        return None
    if not (torque > DEMAND_LIMIT or speed > DEMAND_LIMIT):
        return None
    tf = robot.task.tf
    need = " and ".join(what for what, ok in ((f"{torque:.3g} times the stall torque tau_s", torque > DEMAND_LIMIT),
                                              (f"{speed:.3g} times the no-load speed omega_m", speed > DEMAND_LIMIT))
                        if ok)
    # the speed does not depend on the payload, and the platform's own inertia stays: with no
    # payload the demand can still be out of reach, and then a lighter payload cannot help
    try:
        empty = max(smooth_move_demand(robot, 0.0)) if payload > 0 else max(torque, speed)
    except Exception:  # noqa: BLE001
        empty = 0.0
    lighter = (f"; even with no payload it needs {empty:.3g} times the motor line, so a lighter payload does not help"
               if empty > DEMAND_LIMIT else " or lower the payload")
    return (f"the move is likely too short for the motors: a smooth rest-to-rest path over tf = {tf:g} s needs "
            f"{need} (the motor line, docs/model.md section 3); lengthen the move (--tf, or [task] tf; "
            f"inertial torques fall as 1/tf^2){lighter}")
