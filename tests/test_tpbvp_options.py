"""Options of the indirect method (solvers/tpbvp_options.py): validation, derived widths, caps."""

from __future__ import annotations

import dataclasses
import math

import pytest

from cable_robot.errors import ParameterError
from cable_robot.solvers.bvp.budget import Meter
from cable_robot.solvers.tpbvp_options import DEFAULT_MAX_EVALUATIONS, TPBVPOptions


def test_the_final_clip_widths_of_rest_and_hold():
    o = TPBVPOptions()
    assert o.epsilon == 0.0 and o.final_width("rest") == 0.0 and o.final_width("hold") == 0.05
    smooth = TPBVPOptions(smoothing=(1.0, 0.2), hold_epsilon=None)
    assert smooth.epsilon == 0.2 and smooth.final_width("hold") == 0.2  # None: hold ends at epsilon too
    assert TPBVPOptions(smoothing=(1, 0), hold_epsilon=0).final_width("hold") == 0.0
    off = TPBVPOptions(smoothing=(1.0, 0.2), bounds=False)
    assert off.final_width("rest") == off.final_width("hold") == 0.0  # no motor line, nothing to clip
    assert type(TPBVPOptions(smoothing=(1, 0)).epsilon) is float


def test_a_stiff_drive_ends_at_the_stiff_width_and_its_schedule_stops_there():
    o = TPBVPOptions()
    assert o.stiff_width("rest") == 0.01 and o.stiff_width("hold") == 0.05  # hold's own width is wider
    assert o.stiff_smoothing() == (1.0, 0.3, 0.1, 0.03, 0.01)
    assert TPBVPOptions(stiff_epsilon=0.2).stiff_smoothing() == (1.0, 0.3, 0.2)
    assert TPBVPOptions(stiff_epsilon=0.0).stiff_smoothing() == TPBVPOptions().smoothing
    assert TPBVPOptions(bounds=False).stiff_width("rest") == 0.0  # no motor line, nothing to clip


def test_the_final_barrier_is_the_last_stage():
    assert TPBVPOptions().barrier_final == (0.01, 0.1)
    got = TPBVPOptions(barrier=(5, 2), barrier_relax=(2, 1)).barrier_final
    assert got == (2.0, 1.0) and all(type(v) is float for v in got)


@pytest.mark.parametrize("max_nodes, warm_nodes, limit", [(20_000, 800, 1600), (1000, 800, 1000), (700, None, 700)])
def test_a_warm_start_is_thinned_to_twice_warm_nodes_within_the_node_cap(max_nodes, warm_nodes, limit):
    assert TPBVPOptions(max_nodes=max_nodes, warm_nodes=warm_nodes).warm_limit() == limit


def test_each_meter_is_a_fresh_account_with_the_options_caps_or_the_arguments():
    o = TPBVPOptions(max_evaluations=5000, time_limit=3.0)
    a, b = o.meter(), o.meter()
    assert isinstance(a, Meter) and a is not b
    assert (a.max_evaluations, a.time_limit, a.evaluations) == (5000, 3.0, 0)
    a.charge(10)
    assert b.evaluations == 0
    c = o.meter(max_evaluations=12.0, time_limit=1)
    assert (c.max_evaluations, c.time_limit) == (12, 1.0) and type(c.max_evaluations) is int
    d = TPBVPOptions().meter()
    assert d.max_evaluations == DEFAULT_MAX_EVALUATIONS and d.time_limit is None


@pytest.mark.parametrize("name, value", [
    ("bvp", "matlab"),
    ("max_nodes", 1),
    ("max_nodes", 2000.0),
    ("smoothing", ()),
    ("smoothing", (0.1, 1.0)),  # increasing
    ("smoothing", (1.0, -0.1)),
    ("smoothing", (1.0, math.nan)),
    ("hold_epsilon", -0.01),
    ("barrier", (math.inf, 0.1, 0.01)),
    ("barrier_relax", (1.0, 0.3, 0.0)),
    ("barrier_cap", math.inf),
    ("tension_tol", math.nan),
    ("time_limit", 0.0),
    ("max_evaluations", -5),
    ("max_evaluations", True),  # a bool is no work cap
    ("max_nodes", True),
    ("smoothing", 1.0),  # one number, not a schedule
    ("barrier", 0.1),
    ("tol", -1e-4), ("tol", math.nan), ("bc_tol", 0.0), ("accuracy", math.inf), ("bound_tol", "1e-6"),
    ("initial_nodes", 1), ("barrier_tighten", -1), ("barrier_tighten", 1.5),
    ("backend", "gpu"), ("costate", "adjoint"),
    ("drive_damping", -0.5), ("drive_damping", math.inf), ("drive_damping", True), ("drive_damping", "1"),
    ("stiff_epsilon", -0.01), ("stiff_epsilon", math.nan),
    ("duration_rungs", -1), ("duration_rungs", 2.0), ("duration_growth", 1.0), ("duration_growth", math.inf),
])
def test_a_bad_option_is_a_parameter_error_naming_it_and_its_value(name, value):
    with pytest.raises(ParameterError) as info:
        TPBVPOptions(**{name: value})
    err = info.value
    assert isinstance(err, ValueError) and err.name == name
    assert str(err).startswith(f"{name} must") and (repr(value) in str(err) or str(value) in str(err)), str(err)
    assert err.value == value or (isinstance(value, float) and math.isnan(value) and math.isnan(err.value))


def test_the_barrier_schedules_must_have_one_entry_per_stage():
    with pytest.raises(ParameterError, match="got 3 and 2") as info:
        TPBVPOptions(barrier_relax=(1.0, 0.1))
    assert info.value.value == ((1.0, 0.1, 0.01), (1.0, 0.1)) and info.value.name == "barrier_relax"


def test_options_are_frozen_and_a_replacement_is_validated_again():
    o = TPBVPOptions()
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.tol = 1e-3
    assert dataclasses.replace(o, smoothing=(0.3, 0.0)).smoothing == (0.3, 0.0)
    with pytest.raises(ParameterError, match="smoothing"):
        dataclasses.replace(o, smoothing=(0.0, 0.3))
