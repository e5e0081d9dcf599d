"""Caps on the work of one solve: a deterministic work cap and a safety-net clock.

Whether a payload counts as carried must not depend on how fast or how loaded the
machine is. So the cap that ends a hopeless TPBVP try is counted in *node evaluations*:
the number of mesh nodes at which the Hamiltonian right-hand side or its Jacobian is
evaluated, summed over every call of the solve. The count is the same on every machine
for the same inputs, and it grows like the solve's cost (the collocation Jacobian, its
factorisation and the residuals are all linear in the mesh size per Newton step).

A CPU-time limit remains as a user's safety net only. It is off by default; a solve that
reaches it reports ``TIME_LIMIT``, and a payload search stops there and says so rather
than counting the payload as infeasible (:mod:`cable_robot.solvers.dlcc`).

:func:`cpu_time` is the clock of those limits. The environment variable
``CABLE_ROBOT_CLOCK_SCALE`` (default 1) multiplies it, which makes this machine look that
many times slower to every time limit: the tests use it to show that the results do not
depend on machine speed.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time

from ...errors import ParameterError

CLOCK_SCALE_ENV = "CABLE_ROBOT_CLOCK_SCALE"


def clock_scale() -> float:
    """The factor ``CABLE_ROBOT_CLOCK_SCALE`` applies to :func:`cpu_time` (1 when unset).

    Raises:
        ParameterError: The variable is set to something other than a positive finite number.
    """
    raw = os.environ.get(CLOCK_SCALE_ENV, "").strip()
    if not raw:
        return 1.0
    try:
        scale = float(raw)
    except ValueError:
        scale = float("nan")
    if not (math.isfinite(scale) and scale > 0):
        raise ParameterError(f"{CLOCK_SCALE_ENV} must be a positive number (a slow-down factor for the "
                             f"time limits), got {raw!r}; unset it for real time", value=raw, name=CLOCK_SCALE_ENV)
    return scale


def cpu_time() -> float:
    """CPU time of this process [s] (``time.process_time``), times :func:`clock_scale`."""
    return time.process_time() * clock_scale()


class WorkLimitReached(Exception):
    """Raised inside a solve when its node evaluations pass the work cap."""


class TimeLimitReached(Exception):
    """Raised inside a solve when the safety-net CPU-time limit has passed."""


@dataclasses.dataclass
class Meter:
    """The account of one solve (created per solve, never shared between solves).

    Attributes:
        max_evaluations: Work cap [node evaluations]; None: no cap.
        time_limit: Safety-net CPU-time limit [s] from the meter's creation; None: none.
        evaluations: Node evaluations charged so far.
        started: :func:`cpu_time` at creation [s].
    """

    max_evaluations: int | None = None
    time_limit: float | None = None
    evaluations: int = 0
    started: float = dataclasses.field(default_factory=cpu_time)

    def charge(self, nodes: int) -> None:
        """Account for one evaluation at ``nodes`` mesh nodes, then enforce the caps.

        Raises:
            WorkLimitReached: The work cap is passed.
            TimeLimitReached: The time limit is passed.
        """
        self.evaluations += int(nodes)
        self.check()

    def passed(self) -> str | None:
        """Which cap has been passed: ``"work"`` (checked first: it is deterministic), ``"time"``,
        or None."""
        if self.max_evaluations is not None and self.evaluations > self.max_evaluations:
            return "work"
        if self.time_limit is not None and cpu_time() - self.started > self.time_limit:
            return "time"
        return None

    def check(self) -> None:
        """Raise if a cap has been passed (see :meth:`charge`)."""
        cap = self.passed()
        if cap == "work":
            raise WorkLimitReached
        if cap == "time":
            raise TimeLimitReached

    @property
    def exhausted(self) -> bool:
        """Whether a cap has been passed (without raising)."""
        return self.passed() is not None

    @property
    def timed_out(self) -> bool:
        """Whether the time limit has passed."""
        return self.time_limit is not None and cpu_time() - self.started > self.time_limit

    def cpu_seconds(self) -> float:
        """CPU time since creation, on the :func:`cpu_time` clock [s]."""
        return cpu_time() - self.started


def charged(fun, meter: Meter):
    """``fun(t, y)`` that first charges ``meter`` with the node count of y (shape (n, m))."""

    def wrapped(t, y):
        meter.charge(y.shape[1])
        return fun(t, y)

    return wrapped
