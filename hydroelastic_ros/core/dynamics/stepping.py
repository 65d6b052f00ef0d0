"""
What the runner, the node, the replay and the encoders use of a stepper: :class:`SteppingModel`.

Two steppers implement it: :class:`.stepper.Stepper` (a body in the water) and
:class:`..exit.exit_stepper.ExitStepper` (a basis family: water exit and entry). The node builds
one or the other and hands it to the same runner (:func:`..exit.exit_stepper.make_runner`), the
same output sink and the same encoders; the replay does the same with the recording's basis.
``test/core/dynamics/test_stepping.py`` checks that both satisfy the protocol.

Members only one of them has, and who uses them:

* ``output_loads`` (the outputs of stacked rows): :meth:`.runner.Runner._batch_outputs`;
  an ExitStepper's runner (:class:`..exit.exit_stepper.ExitRunner`) uses its ``output_rows``;
* ``output_matrix`` (the output matrices as one vector for C): the native loop, which runs
  only with a :class:`.stepper.Stepper`;
* ``load_terms`` (each load term's resultant): the debug wrenches, refused on a family.

Core layer: numpy only.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .config import RunConfig
from .state import Outputs, State

__all__ = ['SteppingModel', 'configure']


@runtime_checkable
class SteppingModel(Protocol):
    """
    A stepper as the runner, the node, the replay and the encoders use it.

    Attributes
    ----------
    config : RunConfig
        The run configuration, with the body-derived defaults resolved; assigning one (a
        parameter change) resolves them again.
    dt : float
        The step (s).
    n_modes : int
        The number of elastic modal coordinates k of a state.
    mode_names : tuple of str
        Their names (the ``modal_state`` joint names).
    station_x : numpy.ndarray
        The beam stations (body x, m): the body's length for the divergence bounds.
    thrust_x, tip_x : float
        The thrust point and the tip-deflection station (body x, m).
    tip_rows : numpy.ndarray
        (3, k): the tip deflection of each mode (the divergence bounds, the outputs).
    omega : numpy.ndarray
        The modal angular frequencies (rad/s) the step must resolve (the node's aliasing
        warning).
    basis : object
        The basis (or basis family) the stepper was built from.
    compiled : fast.BlockStepper or None
        The compiled path, None when the Python loop runs (always for the water-exit stepper).

    """

    config: RunConfig
    dt: float
    n_modes: int
    mode_names: tuple
    station_x: np.ndarray
    thrust_x: float
    tip_x: float
    tip_rows: np.ndarray
    omega: np.ndarray
    basis: object
    compiled: object

    def initial_state(self) -> State:
        """Return the state at step 0 (the configured pose and velocity)."""

    def step(self, state: State, wrench: np.ndarray) -> State:
        """Advance one step with ``wrench`` held (body frame, thrust point)."""

    def advance(self, state: State, wrench: np.ndarray, n: int) -> State:
        """Advance ``n`` steps with ``wrench`` held (the numbers of n calls of step)."""

    def outputs(self, state: State, wrench: np.ndarray) -> Outputs:
        """Return the outputs of ``state`` with ``wrench`` held over the next step."""

    def set_tip_station(self, x_tip: float) -> None:
        """Move the tip-deflection station (body x, m); the state is unaffected."""


def configure(stepper: SteppingModel, cfg: RunConfig) -> RunConfig:
    """
    Give ``stepper`` the run configuration ``cfg``; return it as the stepper resolved it.

    The node's hook for a parameter change (between two steps) and for the stations it
    resolves at start-up: the stepper resolves the body-derived defaults again (a
    ``max_force_n`` / ``max_torque_nm`` of 0, :func:`.config.resolve_body_limits`), and the
    configuration returned holds the clamps that apply.
    """
    stepper.config = cfg
    return stepper.config
