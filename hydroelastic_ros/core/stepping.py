"""
What the runner, the node, the replay and the encoders use of a stepper.

Two steppers implement it: :class:`.stepper.Stepper` (a body in the water) and
:class:`.exit_stepper.ExitStepper` (a basis family: water exit and entry).

Core layer: numpy only.
"""
from __future__ import annotations

__all__ = ['compiled_of']


def compiled_of(stepper):
    """
    Return the compiled path of ``stepper`` (its ``compiled`` attribute), or None.

    :attr:`.stepper.Stepper.compiled` is the :class:`.fast.BlockStepper` of a stepper whose
    coefficients the C stepper runs, None when the Python loop runs. A stepper that declares
    no compiled path (:class:`.exit_stepper.ExitStepper` does not declare the attribute)
    has none.
    """
    return getattr(stepper, 'compiled', None)
