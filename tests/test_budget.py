"""The work account of one solve and the safety-net clock (solvers/bvp/budget.py)."""

import time

import pytest

from cable_robot.errors import ParameterError
from cable_robot.solvers.bvp.budget import CLOCK_SCALE_ENV, Meter, TimeLimitReached, WorkLimitReached, clock_scale, cpu_time


def test_meter_counts_nodes_and_stops_past_the_cap():
    m = Meter(max_evaluations=100)
    m.charge(60)
    m.charge(40)  # exactly at the cap is still allowed
    assert m.evaluations == 100 and not m.exhausted
    with pytest.raises(WorkLimitReached):
        m.charge(1)
    assert m.exhausted and not m.timed_out


def test_meter_without_caps_never_stops():
    m = Meter()
    for _ in range(1000):
        m.charge(10_000)
    assert m.evaluations == 10_000_000 and not m.exhausted


def test_time_limit_uses_the_scaled_clock(monkeypatch):
    m = Meter(time_limit=5.0)
    assert not m.timed_out
    monkeypatch.setenv(CLOCK_SCALE_ENV, "1e12")  # a machine 10^12 times slower: 5 s pass at once
    assert m.timed_out and m.exhausted
    with pytest.raises(TimeLimitReached):
        m.charge(1)


def test_work_cap_takes_precedence_over_the_time_limit(monkeypatch):
    """With both caps passed, the deterministic one is reported."""
    m = Meter(max_evaluations=1, time_limit=1e-12)
    monkeypatch.setenv(CLOCK_SCALE_ENV, "1e12")
    with pytest.raises(WorkLimitReached):
        m.charge(2)


def test_clock_scale(monkeypatch):
    monkeypatch.delenv(CLOCK_SCALE_ENV, raising=False)
    assert clock_scale() == 1.0
    monkeypatch.setenv(CLOCK_SCALE_ENV, "4")
    t0, c = time.process_time(), cpu_time()
    assert c >= 4 * t0 - 1e-9 and c <= 4 * time.process_time() + 1e-9


@pytest.mark.parametrize("raw", ["0", "-2", "nan", "inf", "fast"])
def test_bad_clock_scale_is_a_parameter_error(monkeypatch, raw):
    monkeypatch.setenv(CLOCK_SCALE_ENV, raw)
    with pytest.raises(ParameterError, match=CLOCK_SCALE_ENV) as exc:
        clock_scale()
    assert isinstance(exc.value, ValueError) and repr(raw) in str(exc.value)
