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

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

__all__ = ['State', 'Outputs', 'STATE_FIELDS', 'OUTPUT_FIELDS', 'RowLayout', 'row_layout',
           'state_row_width']

# the array fields of State, in the order of a packed row [p, q, nu, eta, eta_dot]
STATE_FIELDS = ('p', 'q', 'nu', 'eta', 'eta_dot')
# the array fields of Outputs, in the order of a flat output row: the state row, then
# [generalized_force, tip_deflection]
OUTPUT_FIELDS = STATE_FIELDS + ('generalized_force', 'tip_deflection')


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


@dataclass(frozen=True)
class RowLayout:
    """
    The packed rows of k modes: the one codec of a state row and of a flat output row.

    A *state row* is ``[p 3, q 4, nu 6, eta k, eta_dot k]`` (:attr:`width` = 13 + 2k
    doubles): what the compiled stepper steps in place and records, the replay's windows
    and the runner's divergence test read. A *flat output row* is the state row followed by
    ``[generalized_force k, tip_deflection 3]`` (:attr:`output_width` = 16 + 3k): what the
    native loop publishes from and hands back. Each field's slice (``layout.p``, ...,
    ``layout.tip_deflection``) indexes a row, or the columns of stacked rows
    (``rows[:, layout.eta]``); :meth:`state` and :meth:`outputs` give views of a row,
    :meth:`pack` and :meth:`pack_outputs` build one.
    """

    k: int
    p: slice = field(init=False, repr=False)
    q: slice = field(init=False, repr=False)
    nu: slice = field(init=False, repr=False)
    eta: slice = field(init=False, repr=False)
    eta_dot: slice = field(init=False, repr=False)
    generalized_force: slice = field(init=False, repr=False)
    tip_deflection: slice = field(init=False, repr=False)
    width: int = field(init=False, repr=False)
    output_width: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        k = int(self.k)
        if k < 0:
            raise ValueError(f'number of modes: {k}, expected >= 0')
        at = 0
        for name, n in zip(OUTPUT_FIELDS, (3, 4, 6, k, k, k, 3)):
            object.__setattr__(self, name, slice(at, at + n))
            at += n
            if name == 'eta_dot':
                object.__setattr__(self, 'width', at)
        object.__setattr__(self, 'k', k)
        object.__setattr__(self, 'output_width', at)

    def sizes(self) -> dict[str, int]:
        """Return the number of doubles of each field of a flat output row, in order."""
        return {name: getattr(self, name).stop - getattr(self, name).start
                for name in OUTPUT_FIELDS}

    def state(self, row: np.ndarray, step: int) -> State:
        """Return the :class:`State` at ``step`` whose arrays are views of a state row."""
        return State(step=step, p=row[self.p], q=row[self.q], nu=row[self.nu],
                     eta=row[self.eta], eta_dot=row[self.eta_dot])

    def outputs(self, row: np.ndarray) -> Outputs:
        """Return the :class:`Outputs` whose arrays are views of a flat output row."""
        return Outputs(p=row[self.p], q=row[self.q], nu=row[self.nu], eta=row[self.eta],
                       eta_dot=row[self.eta_dot],
                       generalized_force=row[self.generalized_force],
                       tip_deflection=row[self.tip_deflection])

    def pack(self, state) -> np.ndarray:
        """Return the state row of ``state`` (a new array)."""
        return np.concatenate([state.p, state.q, state.nu, state.eta, state.eta_dot])

    def pack_outputs(self, out) -> np.ndarray:
        """Return the flat output row of ``out`` (a new array)."""
        return np.concatenate([out.p, out.q, out.nu, out.eta, out.eta_dot,
                               out.generalized_force, out.tip_deflection])

    def store(self, row: np.ndarray, state) -> None:
        """Write ``state`` into the state row ``row`` in place."""
        row[self.p], row[self.q], row[self.nu] = state.p, state.q, state.nu
        row[self.eta], row[self.eta_dot] = state.eta, state.eta_dot


@lru_cache(maxsize=None)
def row_layout(n_modes: int) -> RowLayout:
    """Return the :class:`RowLayout` of ``n_modes`` modes (one shared instance per k)."""
    return RowLayout(int(n_modes))


def state_row_width(n_modes: int) -> int:
    """Length of a packed state row ``[p, q, nu, eta, eta_dot]``: 13 + 2k."""
    return row_layout(n_modes).width
