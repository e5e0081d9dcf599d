"""Range checks of the numeric options at parse time (cable_robot/app/argtypes.py)."""

import argparse
import types

import pytest

from cable_robot.app.argtypes import (COARSE_INTERVALS, check_dlcc_options, float_above, int_at_least, intervals,
                                      nonneg_float, positive_float, resolution_warnings)
from cable_robot.errors import ParameterError


@pytest.mark.parametrize("convert, good, bad", [
    (positive_float("[kg]"), {"1": 1.0, "0.5": 0.5, "1e3": 1000.0}, ["0", "-1", "nan", "inf", "x", ""]),
    (nonneg_float(), {"0": 0.0, "2.5": 2.5}, ["-0.1", "nan", "-inf"]),
    (float_above(4.0, inclusive=True), {"4": 4.0}, ["3.99"]),
    (int_at_least(2, "nodes"), {"2": 2, "20000": 20000}, ["1", "2.5", "two", "-3"]),
])
def test_a_converter_takes_its_range_and_names_the_rule_otherwise(convert, good, bad):
    for text, value in good.items():
        assert convert(text) == value
    for text in bad:
        with pytest.raises(argparse.ArgumentTypeError, match=f"got {text!r}"):
            convert(text)


def test_the_messages_say_the_rule_with_its_unit():
    with pytest.raises(argparse.ArgumentTypeError, match=r"a finite number > 0 \[kg\]"):
        positive_float("[kg]")("0")
    with pytest.raises(argparse.ArgumentTypeError, match=r"an integer >= 2 \(nodes\)"):
        int_at_least(2, "nodes")("1")


def test_a_coarse_direct_grid_is_warned_about_and_a_fine_one_is_not():
    assert resolution_warnings(COARSE_INTERVALS) == [] and intervals("40") == 40
    (w,) = resolution_warnings(COARSE_INTERVALS - 1)
    assert f"--intervals {COARSE_INTERVALS - 1} under-resolves" in w and "--intervals 40" in w


def _dlcc(**kw):
    base = dict(method="bisect", refine=False, from_direct=False, climb=False, m0=None, step=None, tol=None)
    return types.SimpleNamespace(**{**base, **kw})


@pytest.mark.parametrize("args, name", [(_dlcc(refine=True, climb=True), "refine"),
                                        (_dlcc(method="increment", refine=True), "refine"),
                                        (_dlcc(method="increment", from_direct=True), "from_direct"),
                                        (_dlcc(method="increment", climb=True), "climb"),
                                        (_dlcc(climb=True, from_direct=True), "climb"),
                                        (_dlcc(method="direct", tol=0.1), "method")])
def test_dlcc_options_the_method_does_not_take_are_refused(args, name):
    with pytest.raises(ParameterError) as exc:
        check_dlcc_options(args)
    assert exc.value.name == name


def test_dlcc_options_that_fit_pass_and_say_whether_the_direct_nlp_runs():
    # the bisection starts from the direct DLCC unless told to climb; increment never solves the NLP
    for args, direct in ((_dlcc(), True), (_dlcc(refine=True), True), (_dlcc(method="direct", refine=True), True),
                         (_dlcc(from_direct=True, refine=True, tol=0.1), True), (_dlcc(climb=True, m0=13.0), False),
                         (_dlcc(method="increment", step=2.0), False)):
        assert check_dlcc_options(args) is direct
