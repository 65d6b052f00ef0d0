"""Stepper and ExitStepper share the declared interface of core/dynamics/stepping.py."""
from __future__ import annotations

import inspect

from hydroelastic_ros.core.dynamics import fast
from hydroelastic_ros.core.dynamics.config import RunConfig, validate
from hydroelastic_ros.core.dynamics.stepper import Stepper
from hydroelastic_ros.core.dynamics.stepping import SteppingModel
from hydroelastic_ros.core.exit.exit_stepper import ExitStepper
from hydroelastic_ros.io.files.basis import load_basis
from hydroelastic_ros.io.files.paths import CASE_A, shipped
import pytest

# members ExitStepper does not have (none: it declares every member, compiled = None)
EXIT_MISSING: set = set()


def members() -> set[str]:
    """Every member the protocol lists: its annotated attributes and its methods."""
    methods = {n for n, v in vars(SteppingModel).items()
               if inspect.isfunction(v) and not n.startswith('_')}
    return set(SteppingModel.__annotations__) | methods


@pytest.fixture(scope='module')
def stepper():
    return Stepper(load_basis(shipped(CASE_A)), validate({}))


@pytest.fixture(scope='module')
def exit_stepper(paper_family):
    return ExitStepper(paper_family, RunConfig(initial_position=(0.0, 0.0, -5.0)))


def test_the_protocol_lists_what_the_callers_use():
    assert members() == {'config', 'dt', 'n_modes', 'mode_names', 'station_x', 'thrust_x',
                         'tip_x', 'tip_rows', 'omega', 'basis', 'compiled', 'initial_state',
                         'step', 'advance', 'outputs', 'set_tip_station'}


def test_stepper_satisfies_it(stepper):
    assert isinstance(stepper, SteppingModel)
    missing = sorted(m for m in members() if not hasattr(stepper, m))
    assert missing == []
    for name in ('initial_state', 'step', 'advance', 'outputs', 'set_tip_station'):
        assert callable(getattr(stepper, name))


def test_exit_stepper_has_every_member_but_the_known_missing(exit_stepper):
    missing = {m for m in members() if not hasattr(exit_stepper, m)}
    assert missing == EXIT_MISSING, missing       # a member gained or lost shows here
    assert exit_stepper.compiled is None             # it runs in Python
    for name in ('initial_state', 'step', 'advance', 'outputs', 'set_tip_station'):
        assert callable(getattr(exit_stepper, name))


def test_exit_stepper_satisfies_it(exit_stepper):
    assert isinstance(exit_stepper, SteppingModel)


def test_compiled_is_the_block_stepper_or_none(stepper, monkeypatch):
    assert isinstance(stepper.compiled, fast.BlockStepper) == fast.available()
    monkeypatch.setenv(fast.ENV_DISABLE, '1')
    st = Stepper(stepper.basis, validate({}))
    assert st.compiled is None
