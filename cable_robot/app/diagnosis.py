"""Diagnoses of infeasible ``cable-robot solve`` requests, from the static capacity.

The static capacity (:meth:`cable_robot.robot.Robot.static_capacity`, 18.63 kg on the
bundled robot) is the largest payload the motors can hold at rest at the task's ends. A
`hold` path must hold the load at both ends, so no `hold` payload above it is feasible:
it is refused without a solve. A `rest` path may carry a little more (the rigid `rest`
DLCC is 22.9 kg), so a failed `rest` solve above it gets a hint, not a verdict.
"""

from __future__ import annotations

import math


def hold_infeasible(model: str, payload: float, capacity: float) -> str:
    """Why a `hold` payload above the static capacity has no trajectory (the solve's message)."""
    return (f"{payload:g} kg exceeds the static capacity {capacity:.4g} kg by {payload - capacity:.3g} kg: the "
            "motors cannot hold the load at the ends, so no `hold` trajectory exists (docs/model.md section 5); "
            f"not solved. The `hold` DLCC is at most {capacity:.4g} kg: `cable-robot dlcc --model {model} "
            "--boundary hold`")


def _kg(value: float) -> str:
    """A mass for a message: 4 significant digits, whole kilograms with separators above 10 t."""
    return f"{value:.4g}" if abs(value) < 1e4 else f"{value:,.0f}"


def capacity_hint(model: str, boundary: str, payload: float, capacity: float) -> str | None:
    """A hint for a failed solve: None unless a `rest` payload is above the static capacity."""
    if boundary != "rest" or not math.isfinite(capacity) or not payload > capacity:
        return None
    return (f"{_kg(payload)} kg is {_kg(payload - capacity)} kg above the static capacity {capacity:.4g} kg (the most "
            "the motors can hold at rest at the ends): the payload is likely beyond the capacity; find it with "
            f"`cable-robot dlcc --model {model}`")


def tension_warnings(model: str, min_tension: float | None) -> list[str]:
    """What a converged torque-only path (``--tension off``) with a cable tension below 0 [N]
    should tell its user (else nothing).

    The motor bounds (the pull-only bound on the torque included) do not keep the tension
    of the flexible model, which goes through the spring, >= 0; the tension bounds do.
    """
    if min_tension is None or not min_tension < 0:
        return []
    return [f"the cable tension of this {model} path falls to {min_tension:.3g} N: a cable would have to push; the "
            f"torque bounds do not keep it >= 0 (`--tension on`, the default, requires it)"]
