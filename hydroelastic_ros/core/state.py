"""
State and outputs of the coupled rigid–elastic stepper (doc/design.md §4).

Plain frozen records shared by the Python stepper (:mod:`.stepper`), the compiled stepper
(:mod:`.fast`) and the driver (:mod:`.runner`); this module imports nothing but numpy, so
none of them has to import another to name the state.

Conventions (doc/design.md §2): ``p`` is the position of ``base_link`` in ``world`` (ENU, m);
``q = [x, y, z, w]`` the unit quaternion body → world; ``nu = [u, v, w, p, q, r]`` the body
velocity in ``base_link`` (FLU); ``eta``, ``eta_dot`` the wet elastic modal coordinates and
rates of the retained modes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ['State', 'Outputs', 'STATE_FIELDS', 'state_row_width']

# the array fields of State, in the order of a packed row [p, q, nu, eta, eta_dot]
STATE_FIELDS = ('p', 'q', 'nu', 'eta', 'eta_dot')


@dataclass(frozen=True)
class State:
    """Full state after ``step`` integration steps (time t = t0 + step·dt)."""

    step: int
    p: np.ndarray        # (3,) world
    q: np.ndarray        # (4,) [x, y, z, w]
    nu: np.ndarray       # (6,) body velocity [u, v, w, p, q, r]
    eta: np.ndarray      # (k,)
    eta_dot: np.ndarray  # (k,)


@dataclass(frozen=True)
class Outputs:
    """What one state exposes to the outside world."""

    p: np.ndarray
    q: np.ndarray
    nu: np.ndarray
    eta: np.ndarray
    eta_dot: np.ndarray
    generalized_force: np.ndarray
    tip_deflection: np.ndarray   # (3,) body frame, m: (u, v, w) at the tip station


def state_row_width(n_modes: int) -> int:
    """Length of a packed state row ``[p, q, nu, eta, eta_dot]``: 13 + 2k."""
    return 13 + 2 * int(n_modes)
