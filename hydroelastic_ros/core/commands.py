"""
Command policy shared by the node and the replay, so that both treat inputs the same way.

* A wrench with any NaN or Inf component is **rejected**: the previously held command stays
  in force (and is still subject to the timeout). Counted as ``rejected_nonfinite``.
* A wrench whose ``frame_id`` is neither empty nor the body frame is **rejected**
  (``rejected_frame``): commands are body-frame wrenches at the thrust point.
* Finite components beyond ``max_force_n`` / ``max_torque_nm`` are **clamped** to the limit,
  component by component, and the command is applied (``clamped``).
* A command older than ``command_timeout_s`` (in step time: the effective time of the last
  accepted command) falls back to zero wrench until a new command arrives (``timeouts``
  counts the transitions into the timed-out state).
* Commands take effect at the first step boundary t_k = t0 + k·dt at or after their time
  (zero-order hold); several commands before one boundary: the last one wins.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from math import isfinite

import numpy as np

ACCEPTED, CLAMPED, REJECTED_NONFINITE, REJECTED_FRAME = 'accepted', 'clamped', 'nonfinite', 'frame'


@dataclass
class CommandStats:
    received: int = 0
    accepted: int = 0
    clamped: int = 0
    rejected_nonfinite: int = 0
    rejected_frame: int = 0
    timeouts: int = 0

    @property
    def rejected(self) -> int:
        return self.rejected_nonfinite + self.rejected_frame

    def as_dict(self) -> dict[str, int]:
        return {'received': self.received, 'accepted': self.accepted, 'clamped': self.clamped,
                'rejected_nonfinite': self.rejected_nonfinite,
                'rejected_frame': self.rejected_frame, 'timeouts': self.timeouts}


@dataclass
class CommandPolicy:
    """Validates wrench commands and holds the current one (see module docstring)."""

    max_force_n: float
    max_torque_nm: float
    body_frame: str = 'base_link'
    command_timeout_s: float = 0.5
    stats: CommandStats = field(default_factory=CommandStats)
    _held: np.ndarray = field(default_factory=lambda: np.zeros(6))
    _held_time: float | None = None
    _timed_out: bool = True

    def copy(self) -> 'CommandPolicy':
        """Return an independent policy, as ``copy.deepcopy`` would, for a fraction of its cost."""
        c = copy.copy(self)
        c.stats = replace(self.stats)
        c._held = self._held.copy()
        return c

    def check(self, frame_id: str, wrench) -> tuple[str, np.ndarray | None]:
        """Classify one command and count it; returns (status, wrench to apply or None)."""
        status, w = self.classify(frame_id, wrench)
        self.count(status)
        return status, w

    def count(self, status: str) -> None:
        """Count one command classified as ``status`` (:meth:`check` is classify and count)."""
        stats = self.stats
        stats.received += 1
        if status == REJECTED_FRAME:
            stats.rejected_frame += 1
        elif status == REJECTED_NONFINITE:
            stats.rejected_nonfinite += 1
        else:
            stats.accepted += 1
            if status == CLAMPED:
                stats.clamped += 1

    def classify(self, frame_id: str, wrench) -> tuple[str, np.ndarray | None]:
        """Return what :meth:`check` does, (status, wrench to apply or None), uncounted."""
        w = np.array(wrench, dtype=float).reshape(6)
        if frame_id not in ('', self.body_frame):
            return REJECTED_FRAME, None
        vals = w.tolist()     # on the six floats, not numpy: a replay checks every command
        if not all(map(isfinite, vals)):
            return REJECTED_NONFINITE, None
        fl, tl = self.max_force_n, self.max_torque_nm
        if max(map(abs, vals[:3])) > fl or max(map(abs, vals[3:])) > tl:
            lim = np.array([fl] * 3 + [tl] * 3)
            return CLAMPED, np.clip(w, -lim, lim)
        return ACCEPTED, w

    def hold(self, wrench: np.ndarray, t: float) -> None:
        """Hold an accepted wrench from step time ``t``."""
        self._held = np.array(wrench, dtype=float)
        self._held_time = t
        self._timed_out = False

    def effective(self, t: float) -> np.ndarray:
        """Return the wrench in force over the step starting at step time ``t``."""
        if self._held_time is None:
            return np.zeros(6)
        if t - self._held_time > self.command_timeout_s + 1e-12:
            if not self._timed_out:
                self._timed_out = True
                self.stats.timeouts += 1
            return np.zeros(6)
        return self._held

    def age(self, t: float) -> float | None:
        """Age of the held command at step time t (None before the first command)."""
        return None if self._held_time is None else t - self._held_time

    @property
    def timed_out(self) -> bool:
        return self._timed_out and self._held_time is not None

    def reset(self) -> None:
        self._held = np.zeros(6)
        self._held_time = None
        self._timed_out = True
