"""
Run-time parameters (core/dynamics/config.py).

Property tests of check_value / validate, the shared checks (step_ns, check_station) and the
body-derived command clamps.
"""
from __future__ import annotations

import array
import math

from hydroelastic_ros.core.dynamics.config import (body_limits, check_station, check_value,
                                                   FORCE_BODY_WEIGHTS, RunConfig, SPEC_BY_NAME,
                                                   SPECS, STANDARD_GRAVITY, step_ns, validate)
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import CASE_A, shipped
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

# anything a parameter file, a command line or a set-parameters call could hand over
scalars = (st.none() | st.booleans() | st.integers() | st.integers(-10**400, 10**400)
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=20)
           | st.binary(max_size=8))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=8)
                      | st.tuples(inner, inner, inner)
                      | st.dictionaries(st.text(max_size=5), inner, max_size=3), max_leaves=12)
arrays = st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8).flatmap(
    lambda xs: st.sampled_from([array.array('d', xs), np.array(xs, dtype=float), xs,
                                tuple(xs)]))

_TYPES = {'double': float, 'int': int, 'bool': bool, 'string': str, 'double_array': tuple,
          'string_array': tuple}


def _in_range(spec, x) -> bool:
    lo = -math.inf if spec.low is None else spec.low
    hi = math.inf if spec.high is None else spec.high
    return math.isfinite(x) and lo <= x <= hi


def _check_contract(spec, value) -> None:
    """Either the declared type inside the declared range, or a ValueError naming it."""
    try:
        out = check_value(spec, value)
    except ValueError as exc:
        assert str(exc).startswith(spec.name), str(exc)
        assert len(str(exc)) < 400
        return
    if out is None:
        assert spec.default is None and value is None
        return
    assert type(out) is _TYPES[spec.kind], (spec.name, value, out)
    if spec.kind in ('double', 'int'):
        assert _in_range(spec, out)
    elif spec.kind == 'double_array':
        assert all(type(x) is float and _in_range(spec, x) for x in out)
        assert spec.length is None or len(out) == spec.length


@settings(database=None, deadline=None, max_examples=300)
@given(spec=st.sampled_from(SPECS), value=values)
def test_check_value_validates_or_raises_value_error_naming_the_parameter(spec, value):
    _check_contract(spec, value)


@settings(database=None, deadline=None, max_examples=200)
@given(spec=st.sampled_from([s for s in SPECS if s.kind == 'double_array']), value=arrays)
def test_double_arrays_of_any_sequence_type(spec, value):
    _check_contract(spec, value)


@settings(database=None, deadline=None, max_examples=200)
@given(spec=st.sampled_from([s for s in SPECS if s.kind in ('double', 'int')]),
       x=st.floats(-2e9, 2e9))
def test_numbers_inside_the_range_pass_outside_fail(spec, x):
    value = int(x) if spec.kind == 'int' else x
    try:
        out = check_value(spec, value)
    except ValueError as exc:
        assert str(exc).startswith(spec.name)
        assert not _in_range(spec, value)
    else:
        assert out == value and _in_range(spec, value)


@settings(database=None, deadline=None, max_examples=300)
@given(mapping=st.dictionaries(st.sampled_from([s.name for s in SPECS]) | st.text(max_size=8),
                               values, max_size=4))
def test_validate_returns_a_config_or_raises_value_error(mapping):
    try:
        cfg = validate(mapping)
    except ValueError as exc:
        first = str(exc).split(':')[0].split('[')[0]        # 'name' or 'name[i]'
        assert first in mapping or first in ('integration_rate_hz', 'publish_rate_hz') or \
            any(first == repr(k)[:len(first)] for k in mapping), str(exc)
        return
    assert isinstance(cfg, RunConfig)
    assert validate(cfg.as_dict()) == cfg                  # what a recording stores


def test_rclpy_array_value_is_accepted():
    """An rclpy set-parameters callback is handed a DOUBLE_ARRAY as array('d', ...)."""
    spec = SPEC_BY_NAME['initial_position']
    assert check_value(spec, array.array('d', [1.0, 2.0, -3.0])) == (1.0, 2.0, -3.0)


def test_long_values_are_cut_in_messages():
    with pytest.raises(ValueError) as exc:
        check_value(SPEC_BY_NAME['world_frame'], 'x ' * 10_000)
    assert len(str(exc.value)) < 200


@pytest.mark.parametrize('rate, ns', [(1000.0, 1_000_000), (4000.0, 250_000),
                                      (20000.0, 50_000), (1e9, 1)])
def test_step_ns_whole_nanoseconds(rate, ns):
    assert step_ns(rate) == ns


@pytest.mark.parametrize('rate', [3000.0, 7.0, 3e9, math.inf])
def test_step_ns_refuses_fractional_nanoseconds(rate):
    with pytest.raises(ValueError, match='integration_rate_hz'):
        step_ns(rate)
    if math.isfinite(rate) and rate <= 20000.0:
        with pytest.raises(ValueError, match='integration_rate_hz'):
            validate({'integration_rate_hz': rate, 'publish_rate_hz': 1.0})


def test_check_station_inside_clips_outside_raises():
    x = np.linspace(-1.0, 2.0, 7)
    assert check_station('tip_station_x', 0.3, x) == 0.3
    assert check_station('tip_station_x', 2.0 + 5e-10, x) == 2.0
    with pytest.raises(ValueError, match=r'thrust_point_x: -1.1 m is outside the body'):
        check_station('thrust_point_x', -1.1, x)


@pytest.fixture(scope='module')
def basis():
    return load_basis(shipped(CASE_A))


def test_default_clamps_are_derived_from_the_body(basis):
    """0 = derived: 4 m g₀ and that force times the body length, resolved by the Stepper."""
    assert SPEC_BY_NAME['max_force_n'].default == 0.0
    assert 'derived from the body' in SPEC_BY_NAME['max_force_n'].description
    st_ = Stepper(basis, validate({'gravity_mps2': 0.0}))
    length = basis.nodes_x[-1] - basis.nodes_x[0]
    force = FORCE_BODY_WEIGHTS * basis.mass_kg * STANDARD_GRAVITY
    assert st_.config.max_force_n == pytest.approx(force, rel=1e-15)
    assert st_.config.max_torque_nm == pytest.approx(force * length, rel=1e-15)
    limits = (st_.config.max_force_n, st_.config.max_torque_nm)
    assert body_limits(basis.mass_kg, length) == limits
    # the paper body: 612.5 kg, 3.30 m → 24.0 kN and 79.3 kN m
    assert st_.config.max_force_n == pytest.approx(24_026.0, rel=1e-4)
    # explicit values are kept; re-assigning a config (the node does) resolves again
    st_ = Stepper(basis, validate({'max_force_n': 500.0}))
    assert st_.config.max_force_n == 500.0
    assert st_.config.max_torque_nm == pytest.approx(force * length)
    st_.config = validate({'max_torque_nm': 7.0})
    assert st_.config.max_force_n == pytest.approx(force) and st_.config.max_torque_nm == 7.0


def test_current_velocity_is_checked_in_one_line():
    from hydroelastic_ros.core.dynamics.config import SPEC_BY_NAME, validate
    spec = SPEC_BY_NAME['current_velocity']
    assert not spec.read_only and spec.length == 3 and spec.default == [0.0, 0.0, 0.0]
    assert validate({'current_velocity': [0.5, -1.0, 0.0]}).current_velocity == (0.5, -1.0, 0.0)
    assert validate({}).current_velocity == (0.0, 0.0, 0.0)
    for bad, word in (([float('nan'), 0, 0], 'finite'), ([15.0, 15.0, 0.0], 'exceeds'),
                      ([0.0, 0.0], '3 numbers'), ([25.0, 0, 0], 'out of range')):
        with pytest.raises(ValueError, match=word) as err:
            validate({'current_velocity': bad})
        msg = str(err.value)
        assert msg.startswith('current_velocity') and '\n' not in msg
