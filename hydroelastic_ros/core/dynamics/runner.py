"""
Fixed-step driver shared by the live node and the offline replay.

Time is integer nanoseconds. Step k starts at t_k = t0 + k·dt_ns (dt_ns = 1e9 / rate must be
a whole number of nanoseconds). A command stamped t (receipt time live, log time in a
recording) takes effect at the first step boundary at or after it,
k_e = ⌈(t − t0) / dt_ns⌉, and is held from there (zero-order hold); the live node records it
with log time t_{k_e}, so that a replay reproduces the live run step for step.
Outputs are produced at every *output step*: every ``steps_per_publish``-th step, starting
with step 0, and, when the runner is built with ``publish_on_command=True``, also every step at
which an accepted command takes effect (:meth:`Runner.is_output_step`). The node's path
(:meth:`Runner.advance_to`, :meth:`Runner.emit_current`) and the replay's
(:meth:`Runner.advance_states`, :meth:`Runner.collect_outputs`) emit the same output steps,
each once, with the same numbers. A command stamped at a step whose output was already emitted
takes effect at the next boundary (:meth:`Runner.effect_time`); the live node records it so.

Resets. The runner counts *epochs*: a run starts in epoch 0, and every reset starts a new one
at a known time :attr:`Runner.epoch_t_ns`; every output stamped at or after it belongs to the
new epoch, every earlier one to the old.

* :meth:`Runner.reset` (the node's ``~/reset``) puts the initial state at the first step
  boundary whose output has not been emitted yet, and counts steps from there (the time origin
  moves there). Pending and held commands are dropped. A replay does not reproduce it.
* Diverged state, the one policy shared by the node and the replay: when the state of a
  publish step is not finite, or finite but beyond :class:`DivergenceBounds` (the
  integration diverged), nothing of it is emitted; the state is replaced by the initial state
  at that same step, the held command is dropped (zero wrench until the next command) and
  commands already scheduled for later steps stay. The reset is counted
  (:attr:`Runner.nonfinite_resets`) and listed in :attr:`Runner.events` (reason
  ``'nonfinite'``). Because the check runs at publish steps, which the node and the replay both
  pass, a replay of a live recording resets at the same step and stays equal to it.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from .commands import CommandPolicy, timed_out
from .config import step_ns
from .fast import advance_record, BlockStepper, record_rows
from .state import Outputs, row_layout, State, state_row_width
from .stepping import SteppingModel


@dataclass(frozen=True)
class Collected:
    """
    Outputs of the output steps of one :meth:`Runner.advance_collect` call, as arrays.

    One row per output step, the fields of :class:`~.stepper.Outputs`.
    """

    steps: np.ndarray               # (m,) int64 step indices
    t_ns: np.ndarray                # (m,) int64 step times
    p: np.ndarray                   # (m, 3)
    q: np.ndarray                   # (m, 4)
    nu: np.ndarray                  # (m, 6)
    eta: np.ndarray                 # (m, k)
    eta_dot: np.ndarray             # (m, k)
    generalized_force: np.ndarray   # (m, k)
    tip_deflection: np.ndarray      # (m, 3)
    wrench: np.ndarray | None = None  # (m, 6) the command held over the next step

    def __len__(self) -> int:
        return int(self.steps.shape[0])

    @staticmethod
    def concatenate(parts: list['Collected'], n_modes: int) -> 'Collected':
        if not parts:
            z = np.zeros((0, 3))
            zk = np.zeros((0, n_modes))
            return Collected(np.zeros(0, np.int64), np.zeros(0, np.int64), z, np.zeros((0, 4)),
                             np.zeros((0, 6)), zk, zk.copy(), zk.copy(), z.copy(),
                             np.zeros((0, 6)))
        if len(parts) == 1:
            return parts[0]
        wrench = (np.concatenate([c.wrench for c in parts])
                  if all(c.wrench is not None for c in parts) else None)
        return Collected(*(np.concatenate([getattr(c, f) for c in parts])
                           for f in ('steps', 't_ns', 'p', 'q', 'nu', 'eta', 'eta_dot',
                                     'generalized_force', 'tip_deflection')), wrench)


EVENTS_KEPT = 1000      # the last resets listed in Runner.events (all are counted)


@dataclass(frozen=True)
class ResetEvent:
    """
    A reset: the new epoch's number, its start time (ns) and why.

    The reason is ``'request'`` or ``'nonfinite'``.
    """

    epoch: int
    t_ns: int
    reason: str


#: The speed of sound in water (m/s): a body faster than it is outside the incompressible
#: potential flow that every load of the model comes from.
SPEED_OF_SOUND_WATER_M_S = 1500.0


@dataclass(frozen=True)
class DivergenceBounds:
    """
    The bounds beyond which a finite state counts as diverged (the runner resets it).

    A state is diverged when a number is not finite, when its speed |ν₁| exceeds
    ``speed_m_s`` (:data:`SPEED_OF_SOUND_WATER_M_S`), or when one modal amplitude alone moves
    the tip station by more than ``deflection_m``, the body length: |η_k| max_i |t_ik| > L
    with t the stepper's ``tip_rows`` (a mode that does not move the tip station, such as
    torsion, is not bounded by it). No run the model describes reaches either: its fluid is
    incompressible and its beam linear. A diverging integration passes them within a few
    steps of leaving its stability bound (the velocity stages' coupling carries a diverging
    rotation into ν₁): under the demo vehicle's 80.5 kN m roll torque, the publish step
    before the first non-finite number had a speed of 1e154 m/s and a tip deflection of
    3e21 m. The angular rate is not bounded: a fast spin is resolved exactly (the attitude
    update is an exact exponential; tested at 10 rad per step).

    The tests compare numbers, never sums, so one state (the node) and a window of rows (the
    replay) are judged alike, bit for bit.
    """

    deflection_m: float
    speed_m_s: float = SPEED_OF_SOUND_WATER_M_S

    @classmethod
    def of(cls, stepper) -> 'DivergenceBounds':
        """Return the bounds of ``stepper``'s body (its length from its beam stations)."""
        x = np.asarray(stepper.station_x, dtype=float)
        return cls(deflection_m=float(x[-1] - x[0]))

    def amplitude_limits(self, tip_rows: np.ndarray) -> np.ndarray:
        """Return |η_k| beyond which mode k alone moves the tip station more than the bound."""
        reach = np.max(np.abs(np.asarray(tip_rows, dtype=float)), axis=0, initial=0.0)
        with np.errstate(divide='ignore'):
            return np.where(reach > 0.0, self.deflection_m / reach, np.inf)

    def diverged_rows(self, rows: np.ndarray, limits: np.ndarray) -> np.ndarray:
        """Tell, for each state row (:class:`~.state.RowLayout`), whether it is diverged."""
        rows = np.asarray(rows, dtype=float)
        lay = row_layout(limits.size)
        i = lay.nu.start
        with np.errstate(over='ignore', invalid='ignore'):
            u, v, w = rows[:, i], rows[:, i + 1], rows[:, i + 2]
            fast = u * u + v * v + w * w > self.speed_m_s * self.speed_m_s
            far = np.abs(rows[:, lay.eta]) > limits
        if np.isfinite(rows).all() and not fast.any() and not far.any():
            return np.zeros(rows.shape[0], dtype=bool)     # the usual case, in three scans
        return ~np.isfinite(rows).all(axis=1) | fast | far.any(axis=1)

    def diverged(self, state: State, limits: np.ndarray) -> bool:
        """Tell whether ``state`` is diverged: :meth:`diverged_rows` for one state, in floats."""
        if not state_is_finite(state):
            return True
        u, v, w = state.nu[:3].tolist()
        if u * u + v * v + w * w > self.speed_m_s * self.speed_m_s:   # inf on overflow
            return True
        return any(abs(e) > lim for e, lim in zip(state.eta.tolist(), limits.tolist()))


def state_is_finite(state: State) -> bool:
    """Tell whether every number of the state (pose, velocity, modal coordinates) is finite."""
    base = state.p.base
    if (base is not None and state.eta_dot.base is base and state.q.base is base
            and state.nu.base is base and state.eta.base is base
            and base.size == state_row_width(state.eta.size)):
        # the views of one buffer of exactly these numbers (the compiled stepper's states)
        return bool(np.isfinite(base).all())
    return bool(np.isfinite(np.concatenate((state.p, state.q, state.nu, state.eta,
                                            state.eta_dot))).all())


@dataclass(frozen=True)
class Applied:
    """A command as it took effect."""

    step: int
    t_ns: int
    status: str
    wrench: np.ndarray | None


class _Deferred:
    """
    Stretches planned by :meth:`Runner.advance_states` while deferred, stepped in one C call.

    Each stretch gets its own buffer: its recorded rows, then its end state. The rows and
    the end :class:`State` handed out while planning are views of those buffers, filled by
    :meth:`run` (:meth:`.fast.BlockStepper.run_ops`).
    """

    def __init__(self, fastp: BlockStepper, start: State,
                 diverged: Callable[[np.ndarray], np.ndarray]) -> None:
        self.fastp = fastp
        self.start = start
        self.diverged = diverged
        self.layout = row_layout(fastp.k)
        self.width = self.layout.width
        self.ns: list[int] = []
        self.firsts: list[int] = []
        self.wrenches: list[np.ndarray] = []
        self.outs: list[np.ndarray] = []

    def record(self, state: State, wrench, n: int, first: int, stride: int
               ) -> tuple[State, np.ndarray]:
        """Plan one ``advance_record`` call; return views of the buffer to be filled."""
        m = record_rows(n, first, stride)
        buf = np.empty((m + 1, self.width))
        self.ns.append(n)
        self.firsts.append(max(first, 0))
        self.wrenches.append(wrench)
        self.outs.append(buf)
        return self.layout.state(buf[m], state.step + n), buf[:m]

    def row(self, state: State) -> np.ndarray | None:
        """
        Return the (1, width) buffer row behind a planned end state (None: not one).

        Also for the window's start state when it ends the window planned before (whose
        numbers may still be being computed in another thread: only the view is taken).
        """
        if self.outs and state.p.base is self.outs[-1]:
            return self.outs[-1][-1:]
        if state is self.start:
            base = state.p.base
            if isinstance(base, np.ndarray) and base.ndim == 2 and base.shape[1] == self.width:
                return base[-1:]
        return None

    def run(self, stride: int) -> bool:
        """Step every planned stretch; tell whether none of their states is diverged."""
        if not self.ns:
            return True
        done = self.fastp.run_ops(self.start, self.ns, self.firsts, stride, self.wrenches,
                                  self.outs)
        # the C call stops at a non-finite number; a finite state beyond the bounds is
        # found here (one test of all the window's rows), and the caller then steps the
        # exact way too
        if done != len(self.ns):
            return False
        rows = self.outs[0] if len(self.outs) == 1 else np.concatenate(self.outs)
        return not self.diverged(rows).any()


class Runner:
    """
    Steps a stepper through time with held commands and an output cadence.

    The stepper is a :class:`~.stepping.SteppingModel` (a :class:`~.stepper.Stepper`; an
    :class:`~..exit.exit_stepper.ExitStepper` through :class:`~..exit.exit_stepper.ExitRunner`).
    """

    def __init__(self, stepper: SteppingModel, *, t0_ns: int = 0,
                 publish_on_command: bool = False):
        cfg = stepper.config
        self.publish_on_command = bool(publish_on_command)
        self._command_step = -1          # the last step at which a command took effect
        self.stepper = stepper
        self.dt_ns = step_ns(cfg.integration_rate_hz)
        self.spp = cfg.steps_per_publish
        self.t0_ns = int(t0_ns)
        self.policy = CommandPolicy(max_force_n=cfg.max_force_n, max_torque_nm=cfg.max_torque_nm,
                                    body_frame=cfg.body_frame,
                                    command_timeout_s=cfg.command_timeout_s)
        self.state: State = stepper.initial_state()
        self._pending: deque[tuple[int, np.ndarray]] = deque()
        self.peak_tip = 0.0
        self._emitted = -1
        self.epoch = 0
        self.epoch_t_ns = self.t0_ns
        self.nonfinite_resets = 0
        self.events: deque[ResetEvent] = deque(maxlen=EVENTS_KEPT)
        self._deferred: _Deferred | None = None
        self.bounds = DivergenceBounds.of(stepper)
        self._limits_of = self._amplitude_limits = None
        if not state_is_finite(self.state):
            raise ValueError('the initial state is not finite: the basis or the parameters '
                             'give a non-finite static equilibrium')
        if self.diverged(self.state):
            raise ValueError(f'the initial state is beyond the divergence bounds (speed '
                             f'{self.bounds.speed_m_s:g} m/s, modal tip deflection '
                             f'{self.bounds.deflection_m:g} m)')

    def set_command_limits(self, *, max_force_n: float | None = None,
                           max_torque_nm: float | None = None,
                           command_timeout_s: float | None = None) -> None:
        """
        Set the command clamps and timeout (the node's parameter change, between two steps).

        :meth:`.commands.CommandPolicy.set_limits` (None: unchanged): from the next command
        checked and the next step on; the held command stays, timing out by the new timeout.
        """
        self.policy.set_limits(max_force_n=max_force_n, max_torque_nm=max_torque_nm,
                               command_timeout_s=command_timeout_s)

    def modal_amplitude_limits(self) -> np.ndarray:
        """
        Return |η_k| beyond which a state is diverged, at the stepper's current tip station.

        With :attr:`bounds`' ``speed_m_s``, what a stepper outside the runner (the live node's
        native stepping thread) must compare to apply the same policy.
        """
        tip = self.stepper.tip_rows
        if tip is not self._limits_of:          # computed again after set_tip_station
            self._limits_of, self._amplitude_limits = tip, self.bounds.amplitude_limits(tip)
        return self._amplitude_limits

    def divergence_limits(self) -> tuple[float, np.ndarray]:
        """
        Return (the squared speed bound, :meth:`modal_amplitude_limits`) as the C tests them.

        A state is diverged when it is not finite, when (u u + v v) + w w exceeds the first
        (the float of :meth:`DivergenceBounds.diverged`'s right-hand side) or when some
        |η_k| exceeds the k-th of the second: the native stepping thread's test
        (``hydro_block_tick``), the same comparisons as :meth:`diverged`.
        """
        speed = self.bounds.speed_m_s
        return speed * speed, self.modal_amplitude_limits()

    def diverged(self, state: State) -> bool:
        """Tell whether ``state`` is non-finite or beyond :attr:`bounds` (the policy's test)."""
        return self.bounds.diverged(state, self.modal_amplitude_limits())

    def _diverged_rows(self, rows: np.ndarray) -> np.ndarray:
        return self.bounds.diverged_rows(rows, self.modal_amplitude_limits())

    # ----------------------------------------------------------------- time
    def t_of(self, k: int) -> int:
        return self.t0_ns + k * self.dt_ns

    def step_at_or_after(self, t_ns: int) -> int:
        return max(-(-(int(t_ns) - self.t0_ns) // self.dt_ns), 0)

    def steps_due(self, now_ns: int) -> int:
        """Index of the last step boundary at or before ``now_ns``."""
        return max((int(now_ns) - self.t0_ns) // self.dt_ns, 0)

    # ----------------------------------------------------------------- output steps
    @property
    def emitted_step(self) -> int:
        """Return the last step whose output was emitted in this epoch (-1: none yet)."""
        return self._emitted

    def is_output_step(self, k: int) -> bool:
        """
        Tell whether step ``k`` has an output: a publish step, or a command step.

        A command step is a step at which an accepted command takes effect, when the runner
        publishes on commands. This is the one rule of the node and the replay.
        """
        if k % self.spp == 0:
            return True
        return self.publish_on_command and (
            k == self._command_step or bool(self._pending and self._pending[0][0] == k))

    def next_output_step(self) -> int:
        """Return the first output step at or after the current step not yet emitted."""
        k = self.state.step
        if k == self._emitted:
            k += 1
        nxt = -(-k // self.spp) * self.spp
        if self.publish_on_command and self._pending:
            nxt = min(nxt, max(self._pending[0][0], k))
        return nxt

    def effect_time(self, t_ns: int, emitted: int | None = None) -> int:
        """
        Return the time from which a command received at ``t_ns`` can take effect.

        That is ``t_ns`` itself, unless the output of its step boundary was already emitted
        with the previous command: then the command takes effect at the next boundary (just
        after the last emitted step), and the live node records it with that time.
        ``emitted``: the last step emitted, when it was emitted elsewhere (the live node's
        native stepping thread); default the runner's own.
        """
        emitted = self._emitted if emitted is None else int(emitted)
        if self.step_at_or_after(t_ns) <= emitted:
            return self.t_of(emitted) + 1
        return int(t_ns)

    # ----------------------------------------------------------------- inputs
    def submit(self, frame_id: str, wrench, t_ns: int) -> Applied:
        """
        Validate a command received at ``t_ns`` and schedule it for its step boundary.

        Never earlier than the next step still to be computed.
        """
        status, w = self.policy.check(frame_id, wrench)
        k = max(self.step_at_or_after(t_ns), self.state.step)
        if w is not None:
            self._pending.append((k, w))
        return Applied(step=k, t_ns=self.t_of(k), status=status, wrench=w)

    def _apply_pending(self, k: int) -> None:
        t = (k * self.dt_ns) * 1e-9
        while self._pending and self._pending[0][0] <= k:
            _, w = self._pending.popleft()
            self.policy.hold(w, t)
            self._command_step = k

    def current_wrench(self) -> np.ndarray:
        k = self.state.step
        self._apply_pending(k)
        return self.policy.effective((k * self.dt_ns) * 1e-9)

    # ----------------------------------------------------------------- stepping
    def outputs(self) -> Outputs:
        return self.stepper.outputs(self.state, self.current_wrench())

    def advance_to(self, k_end: int,
                   on_output: Callable[[int, int, Outputs], None] | None = None) -> int:
        """
        Step until ``state.step == k_end``; return the number of steps taken.

        Before leaving each output step k, its output is passed to
        ``on_output(k, t_ns, outputs)`` (once per step). The output of a step therefore
        reflects every command that takes effect at or before it, provided those were
        submitted before the step is left.
        """
        n = 0
        while self.state.step < k_end:
            if on_output is not None:
                self.emit_current(on_output)
            k = self.state.step
            w = self.current_wrench()
            # the held wrench is constant up to the next event: publish step, pending
            # command, command timeout or the end
            stop = min(k_end, (k // self.spp + 1) * self.spp)
            if self._pending:
                stop = min(stop, max(self._pending[0][0], k + 1))
            k_to = self._timeout_step()
            if k_to is not None and k_to > k:
                stop = min(stop, k_to)
            self.state = self.stepper.advance(self.state, w, stop - k)
            n += stop - k
        return n

    def advance_collect(self, k_end: int) -> Collected:
        """
        Run :meth:`advance_to` ``(k_end, on_output)``, returning the outputs as arrays.

        Instead of passing them to a callback: the same steps, the same numbers (bit for bit), the
        same emission rule (each publish step in [current, k_end) not yet emitted, with the
        generalized force of the wrench held over the next step) and the same peak tip
        deflection bookkeeping. Each stretch with one held wrench (up to the next pending
        command, command timeout or ``k_end``) is one call of the compiled stepper.

        Equivalent to ``collect_outputs(advance_states(k_end))``; a caller that submits
        commands between stretches (the replay) can call :meth:`advance_states` per command
        and :meth:`collect_outputs` once for many stretches (fewer, larger numpy calls).
        """
        return self.collect_outputs(self.advance_states(k_end))

    def advance_states(self, k_end: int) -> list:
        """
        Step until ``state.step == k_end``; return the states of the output steps.

        Those not yet emitted in [current, k_end), as opaque stretches for
        :meth:`collect_outputs` (which must see every stretch once; until then
        :attr:`peak_tip` lags).
        """
        spp = self.spp
        out = []
        defer = self._deferred
        while self.state.step < k_end:
            k = self.state.step
            due = k != self._emitted and self.is_output_step(k)
            if due and defer is None and self.diverged(self.state):
                # the divergence policy, before this step's commands apply (as emit_current)
                self._nonfinite_reset(k)
            extra = due and k % spp != 0      # a command step off the publish grid
            w = self.current_wrench()
            if extra:                        # a command step: its output, from the state
                s0 = self.state
                row = defer.row(s0) if defer is not None else None
                if row is None:
                    row = row_layout(s0.eta.size).pack(s0)[None]
                out.append((k, row, np.asarray(w, dtype=float)))
                self._emitted = k
            stop = k_end
            if self._pending:
                stop = min(stop, max(self._pending[0][0], k + 1))
            k_to = self._timeout_step()
            if k_to is not None and k_to > k:
                stop = min(stop, k_to)
            first = -(-k // spp) * spp
            if first == k and k == self._emitted:
                first += spp
            if defer is not None:
                end, rows = defer.record(self.state, w, stop - k, first - k, spp)
            else:
                end, rows = advance_record(self.stepper, self.state, w, stop - k, first - k,
                                           spp)
            k_bad = None
            if defer is None:                                   # the divergence policy
                bad = self._diverged_rows(rows)
                if bad.any():
                    j = int(np.argmax(bad))
                    rows = rows[:j]
                    k_bad = first + spp * j
            m = rows.shape[0]
            if m:
                self._emitted = first + spp * (m - 1)
                out.append((first, rows, w))
            if k_bad is not None:
                self._nonfinite_reset(k_bad)
            else:
                self.state = end
        return out

    # ----------------------------------------------------------------- deferred stepping
    def can_defer(self) -> bool:
        """Tell whether :meth:`defer` is available (the compiled stepper runs)."""
        return isinstance(self.stepper.compiled, BlockStepper)

    @property
    def deferred(self) -> bool:
        """Tell whether :meth:`advance_states` is planning instead of stepping."""
        return self._deferred is not None

    def defer(self) -> None:
        """
        Plan the stretches of :meth:`advance_states` from now on, and step them at :meth:`settle`.

        The replay's batch: a window of many commands is stepped by one C call, with the GIL
        released throughout. While deferred, the rows and the state that
        :meth:`advance_states` returns and leaves are views of buffers that :meth:`settle`
        fills; only their shapes and step numbers may be read before that. The non-finite
        policy cannot run while planning: :meth:`settle` reports a non-finite number instead,
        and the caller goes back to a :meth:`snapshot` and steps the same calls the exact way.
        """
        if not self.can_defer():
            raise RuntimeError('deferred stepping needs the compiled stepper')
        self._deferred = _Deferred(self.stepper.compiled, self.state, self._diverged_rows)

    def settle(self) -> bool:
        """
        Step what :meth:`defer` planned (nothing if not deferred) and stop deferring.

        Returns False if a recorded or an end state is not finite: the runner's state is then
        meaningless, and the caller must :meth:`restore` the snapshot taken before
        :meth:`defer`.
        """
        d = self.detach()
        return True if d is None else d.run(self.spp)

    def detach(self) -> '_Deferred | None':
        """
        Stop deferring and return the planned window unstepped (None if not deferred).

        Its ``run(stride)`` (the runner's ``spp``) is :meth:`settle`'s work, and may run in
        another thread while the next window is planned: the plan reads no number of the
        states it chains from, only their step numbers (the replay's pipeline).
        """
        d, self._deferred = self._deferred, None
        return d

    def snapshot(self) -> tuple:
        """Return everything :meth:`restore` needs to come back to this point."""
        return (self.state, deque(self._pending), self._emitted, self._command_step,
                self.policy.copy(), self.peak_tip, self.t0_ns, self.epoch,
                self.epoch_t_ns, self.nonfinite_resets, deque(self.events))

    def restore(self, snap: tuple) -> None:
        """Go back to a :meth:`snapshot` (stops deferring)."""
        self._deferred = None
        (self.state, pending, self._emitted, self._command_step, policy, self.peak_tip,
         self.t0_ns, self.epoch, self.epoch_t_ns, self.nonfinite_resets, events) = snap
        self._pending = deque(pending)
        self.policy = policy.copy()
        self.events = deque(events, maxlen=EVENTS_KEPT)

    def collect_outputs(self, stretches: list) -> Collected:
        """:class:`Collected` outputs of stretches from :meth:`advance_states` (in order)."""
        st = self.stepper
        k_modes = st.n_modes
        if not stretches:
            return Collected.concatenate([], k_modes)
        spp = self.spp
        steps = np.concatenate([first + spp * np.arange(r.shape[0], dtype=np.int64)
                                for first, r, _ in stretches])
        rows = stretches[0][1] if len(stretches) == 1 else \
            np.concatenate([r for _, r, _ in stretches])
        W = np.repeat(np.array([w for _, _, w in stretches]),
                      [r.shape[0] for _, r, _ in stretches], axis=0)
        gen, tip = self._batch_outputs(rows, W)
        with np.errstate(invalid='ignore'):
            peaks = np.max(np.abs(tip), axis=1)
        peaks = peaks[~np.isnan(peaks)]
        if peaks.size:
            top = float(peaks.max())
            if top > self.peak_tip:
                self.peak_tip = top
        lay = row_layout(k_modes)
        return Collected(steps, self.t0_ns + steps * self.dt_ns, rows[:, lay.p], rows[:, lay.q],
                         rows[:, lay.nu], rows[:, lay.eta], rows[:, lay.eta_dot], gen, tip, W)

    def _batch_outputs(self, rows: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Return (generalized_force, tip_deflection) of the recorded states ``rows``.

        With the wrenches ``W`` held: the one formula of :meth:`.stepper.Stepper.output_loads`.
        """
        lay = row_layout(self.stepper.n_modes)
        return self.stepper.output_loads(rows[:, lay.q], rows[:, lay.eta], W)

    def _timeout_step(self) -> int | None:
        """First step whose start time is past the command timeout (None if not held)."""
        held = self.policy.held_since
        return None if held is None else self.timeout_step_after(held)

    def timeout_step_after(self, held_time: float) -> int:
        """First step whose start time is past the timeout of a command held from ``held_time``."""
        timeout = self.policy.command_timeout_s
        # the smallest k whose step time is past the timeout: the float test of
        # CommandPolicy.effective (commands.timed_out), from an estimate
        k = int((held_time + timeout) * 1e9 // self.dt_ns)
        while not timed_out((k * self.dt_ns) * 1e-9 - held_time, timeout):
            k += 1
        while k > 0 and timed_out(((k - 1) * self.dt_ns) * 1e-9 - held_time, timeout):
            k -= 1
        return k

    @property
    def has_pending(self) -> bool:
        """Tell whether a submitted command has not taken effect yet."""
        return bool(self._pending)

    def timeout_step(self) -> int | None:
        """Return the first step past the held command's timeout (None: none to come)."""
        return self._timeout_step()

    def adopt(self, state: State, emitted_step: int) -> None:
        """
        Take a state stepped elsewhere, with the held wrench, and the last step emitted.

        The live node's native stepping thread (ros/native_step.py) steps from the
        runner's state with no command pending and stops before the command timeout, so
        nothing of the runner's but the state and the emitted step moves on the way.
        """
        self.state = state
        if emitted_step > self._emitted:
            self._emitted = int(emitted_step)

    def adopt_command(self, k: int, wrench: np.ndarray, applied: bool) -> None:
        """
        Take a command given elsewhere at step ``k`` (already checked and counted).

        ``applied``: it took effect there (the runner's state is at or past ``k``), so it
        is the held command from step ``k``; else it is pending, as after :meth:`submit`.
        """
        if applied:
            self.policy.hold(wrench, (k * self.dt_ns) * 1e-9)
            self._command_step = int(k)
        else:
            self._pending.append((int(k), wrench))

    def note_peak(self, tip: float) -> None:
        """Take the largest tip deflection of outputs emitted elsewhere into the peak."""
        if tip > self.peak_tip:
            self.peak_tip = tip

    def emit_current(self, on_output: Callable[[int, int, Outputs], None]) -> bool:
        """Emit the current step's output if it is an output step not yet emitted."""
        k = self.state.step
        if k == self._emitted or not self.is_output_step(k):
            return False
        if self.diverged(self.state):     # the divergence policy (module docstring)
            self._nonfinite_reset(k)
        self._emitted = k
        out = self.outputs()
        tip = max(abs(x) for x in out.tip_deflection.tolist())
        if tip > self.peak_tip:
            self.peak_tip = tip
        on_output(k, self.t_of(k), out)
        return True

    def reset(self) -> int:
        """
        Go back to the initial state (a new epoch, see the module docstring).

        The new epoch starts at the first step boundary whose output was not emitted yet, so
        that its first output is stamped after every output of the old one; step counting
        restarts there. Pending and held commands are dropped. Returns the epoch's start time
        (ns).
        """
        k = self.state.step
        t_new = self.t_of(k) + (self.dt_ns if k == self._emitted else 0)
        self.t0_ns = t_new
        self.state = self.stepper.initial_state()
        self._pending.clear()
        self.policy.reset()
        self.peak_tip = 0.0
        self._emitted = -1
        self._command_step = -1
        self._new_epoch(t_new, 'request')
        return t_new

    def _nonfinite_reset(self, k: int) -> None:
        """Put the initial state at step ``k``, drop the held command, keep later commands."""
        self.state = replace(self.stepper.initial_state(), step=int(k))
        self.policy.reset()
        self.nonfinite_resets += 1
        self._new_epoch(self.t_of(k), 'nonfinite')

    def _new_epoch(self, t_ns: int, reason: str) -> None:
        self.epoch += 1
        self.epoch_t_ns = int(t_ns)
        self.events.append(ResetEvent(self.epoch, int(t_ns), reason))
