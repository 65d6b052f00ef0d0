"""
The node's stepping loop: the Python loop, and the interface the native loop extends.

Step k is due at t_k on the node clock (wall time, or /clock with ``use_sim_time``). A
dedicated stepping thread (:class:`PythonLoop`) sleeps to absolute deadlines: the time of the
next output step (:meth:`~..core.dynamics.runner.Runner.next_output_step`), or, with sim time,
until the next /clock message, which drives each step. At each wake-up it takes the command in the
slot, advances the runner to ``steps_due(now)`` (a late wake-up catches up: nothing drifts)
and hands each output step to the :class:`~.outputs.OutputSink`.

:class:`~.native_loop.NativeLoop` is the same loop with a C thread that steps and publishes
between two events; the Python thread arms it after a tick (:meth:`PythonLoop.arm`), books
its rows when it wakes (:meth:`PythonLoop.wake`) and takes it back (:meth:`PythonLoop.take`)
for every event it handles itself. Here those three do nothing.

Commands. The executor's callback (:meth:`PythonLoop.on_command`) puts a command with its
receipt time into a single latest-wins slot, and the stepping thread takes it before
stepping: it takes effect at the first step boundary at or after its receipt (after the
last step published: :meth:`~..core.dynamics.runner.Runner.effect_time`), and is recorded with log
time = that step's time and publish time = receipt time, so that ``hydroelastic_replay``
reproduces the live run step for step. With ``publish_on_command`` the output of that step
is published at once. Every command is counted once, under the reason it got.

Everything that must land between two steps (a parameter change, ``~/reset``, the
diagnostics snapshot, shutdown) runs inside :meth:`PythonLoop.paused`: the stepping lock is
held and the native loop's C thread is stopped, its state the runner's.
"""
from __future__ import annotations

from contextlib import contextmanager
import threading
import time

from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message

from ..core.dynamics.runner import Runner
from ..core.exit.exit_stepper import make_runner
from ..io.encoding.cdr_fast import decode_wrench
from ..io.errors import HydroelasticError
from ..io.files.params import NODE_NAME
from ..io.recording.metadata import run_metadata

__all__ = ['decode_command', 'PythonLoop']

FLUSH_PERIOD_S = 0.25
WARN_PERIOD_S = 1.0
JOIN_TIMEOUT_S = 5.0
# the publish periods one tick steps at most while it holds the stepping lock: a late wake-up
# catches up in ticks of this many, so that a stepper slower than real time (or a long stall)
# never keeps the lock from a parameter change, a reset or shutdown for longer
CATCHUP_PERIODS = 16
THREAD_NAME = 'hydroelastic_stepping'


def decode_command(raw: bytes) -> tuple[str, tuple] | None:
    """Return (frame_id, wrench) of a serialized WrenchStamped (None: malformed)."""
    fast = decode_wrench(raw)
    if fast is not None:
        return fast[0], fast[1]
    try:
        msg = deserialize_message(raw, WrenchStamped)
    except Exception:  # noqa: B902 - a malformed message is dropped, not fatal
        return None
    f, m = msg.wrench.force, msg.wrench.torque
    return msg.header.frame_id, (f.x, f.y, f.z, m.x, m.y, m.z)


class PythonLoop:
    """
    The stepping thread of one node (see the module docstring).

    ``node`` gives the clock, the logger and the run's identity; ``sink`` takes the outputs.
    """

    kind = 'python'

    def __init__(self, node, stepper, sink, *, sim_time: bool, publish_on_command: bool):
        self.node = node
        self.log = node.get_logger()
        self.stepper = stepper
        self.sink = sink
        self.sim_time = sim_time
        self.publish_on_command = publish_on_command
        # the stepping lock: held by the stepping thread for a whole tick, taken by paused()
        self.lock = threading.Lock()
        self.runner: Runner | None = None
        self.t0_ns: int | None = None
        self.sim_now_ns: int | None = None
        self.spp = stepper.config.steps_per_publish
        self.tick_period_ns = int(round(1e9 / stepper.config.publish_rate_hz))
        # statistics
        self.steps_total = 0
        self.ticks = 0
        self.tick_overruns = 0       # tick work longer than the tick period
        self.step_overruns = 0       # ticks with more steps due than expected (catch-up)
        self.tick_work_max_s = 0.0   # longest tick (stepping + publishing) in the window
        self.nonfinite_before = 0    # non-finite resets of runners replaced by a restart
        self.nonfinite_seen = 0      # non-finite resets already logged
        self.tick_errors = 0
        self.clock_restarts = 0      # /clock went backwards: a new run from the initial state
        self.error_in_window = False
        # the command slot (latest wins) and the stepping thread's wake-up
        self._slot_lock = threading.Lock()
        self.slot: tuple[bytes, int, int] | None = None   # (raw, receipt node time, wall)
        self.commands_superseded = 0     # valid, replaced in the slot before it was taken
        # malformed or rejected commands replaced in the slot: counted under their reason
        self.superseded_rejected = {'nonfinite': 0, 'frame': 0, 'malformed': 0}
        self.commands_malformed = 0      # undecodable, taken from the slot
        # the doorbell: a lock held while nobody rings; the stepping thread sleeps in
        # acquire(timeout=...) until the deadline or a release (a C-level binary semaphore)
        self._bell = threading.Lock()
        self._bell.acquire()
        self._stop = threading.Event()
        self.fatal: HydroelasticError | None = None        # raised by main()
        self.thread = threading.Thread(target=self._run, name=THREAD_NAME, daemon=True)

    # ------------------------------------------------------------ the loop interface
    def start(self) -> None:
        """Start the clock (wall time) and the stepping thread."""
        if not self.sim_time:
            self.restart(self.node.get_clock().now().nanoseconds)
        self.thread.start()

    def arm(self, deadline: int) -> int:
        """After a Python tick: hand the steps to the next event on (here: none)."""
        return deadline

    def wake(self) -> int | None:
        """Wake with the steps handed on: the next wake-up, or None to take over and tick."""
        return None

    def take(self) -> None:
        """Take the steps handed on back, between two steps (here: nothing to take)."""

    @property
    def armed(self) -> bool:
        """Whether another thread steps now (here: never)."""
        return False

    def sleep(self, deadline: int) -> None:
        """Sleep to ``deadline`` (wall ns), or until rung."""
        wait = (deadline - time.time_ns()) * 1e-9
        if wait > 0:
            self._bell.acquire(timeout=wait)

    def ring(self) -> None:
        """Wake the stepping thread (any thread may call it)."""
        try:
            self._bell.release()
        except RuntimeError:     # already rung
            pass

    @contextmanager
    def paused(self, resume: bool = False):
        """
        Hold the loop between two steps (the C thread stopped); it steps on afterwards.

        ``resume``: the C thread, if it was stepping, is armed again before the lock is
        released (when nothing else is due), not by the stepping thread's next wake-up.
        """
        with self.lock:
            stepping = self.armed
            self.take()
            yield self.runner
            if resume and stepping and self.slot is None:
                self.arm(0)
        self.ring()

    def stop(self) -> None:
        """Stop the stepping thread and wait for it (idempotent)."""
        self._stop.set()
        self.ring()
        if self.thread.is_alive() and self.thread is not threading.current_thread():
            self.thread.join(JOIN_TIMEOUT_S)

    def close(self) -> None:
        """After :meth:`stop`: release what the loop holds (here: nothing)."""

    # ------------------------------------------------------------ time and epochs
    def restart(self, t0_ns: int) -> None:
        """Start a run (a new runner) at ``t0_ns``: at start-up and when /clock restarts."""
        cfg = self.stepper.config
        if self.runner is not None:
            self.nonfinite_before += self.runner.nonfinite_resets
        r = self.runner = make_runner(self.stepper, t0_ns=t0_ns,
                                      publish_on_command=self.publish_on_command)
        self.sink.dt_publish_ns = r.spp * r.dt_ns
        self.sink.new_epoch()
        self.nonfinite_seen = self.nonfinite_before
        self.t0_ns = int(t0_ns)
        node = self.node
        self.sink.record_start(run_metadata(
            t0_ns=self.t0_ns, source=NODE_NAME, basis_file=str(cfg.basis_file),
            basis_sha256=node.basis.sha256, parameters=cfg.as_dict(),
            publish_on_command=self.publish_on_command, node=node.get_fully_qualified_name(),
            clock='sim' if self.sim_time else 'wall'))

    def on_clock(self, t_ns: int) -> None:
        """Take the time of a /clock message as the node clock's (sim time)."""
        self.sim_now_ns = t_ns
        self.ring()

    def now_ns(self) -> int | None:
        """
        Return the node clock's time: the last /clock message, or the system time.

        Without sim time the node clock (RCL_ROS_TIME) is the system time, CLOCK_REALTIME,
        which ``time.time_ns`` reads for a fiftieth of the cost of ``Clock.now``.
        """
        if self.sim_time:
            return self.sim_now_ns
        return time.time_ns()

    def reset(self, reason: str) -> int:
        """Start a new epoch from the initial state (in :meth:`paused`); its start time."""
        t = self.runner.reset()
        self._take_slot()             # a command not taken yet is pending: dropped too
        self.sink.new_epoch()
        self.sink.record_reset(t, self.runner.epoch, reason)   # a replay does not redo it
        return t

    # ------------------------------------------------------------ the stepping thread
    def _run(self) -> None:
        """Tick, then sleep to the next deadline (or /clock message), until stopped."""
        next_flush = time.monotonic() + FLUSH_PERIOD_S
        try:
            while not self._stop.is_set():
                with self.lock:
                    deadline = None
                    if self.armed:
                        deadline = self.wake()      # None: taken back
                    if deadline is None:
                        deadline = self._tick()
                        if deadline is not None:
                            deadline = self.arm(deadline)
                    if time.monotonic() >= next_flush:
                        next_flush = time.monotonic() + FLUSH_PERIOD_S
                        self.sink.flush()
                # a ring after the tick took the slot leaves the bell open: no lost wake-up
                if deadline is None:                 # /clock: woken by the next message
                    self._bell.acquire(timeout=0.1)
                    continue
                self.sleep(deadline)
        except HydroelasticError as exc:   # the recording can no longer be written
            self.fatal = exc

    def _tick(self) -> int | None:
        """Take the command, step to now and publish; the next deadline (None: /clock)."""
        now_ns = self.now_ns()
        if now_ns is None:
            return None
        if self.runner is None:
            self.restart(now_ns)
        r = self.runner
        w0 = time.perf_counter()
        slot = self._take_slot()
        k = r.steps_due(now_ns)
        if slot is not None:
            k_cmd = self.take_command(*slot)
            if k_cmd is not None and r.publish_on_command and not self.sim_time:
                # the command's step is computed at once, up to one step ahead of the clock:
                # its inputs are all known (a command received later takes effect at the next
                # boundary, Runner.effect_time), so its output is published without waiting
                k = max(k, k_cmd)
        if not self.sim_time:       # the rest at once, in the next tick (the same bits)
            k = min(k, r.state.step + CATCHUP_PERIODS * self.spp)
        n = k - r.state.step
        if n < 0 and not self.sim_time:
            # ahead of the wall clock by the steps of commands computed early (each command
            # takes effect after the last step published, Runner.effect_time): wait for it
            n, k = 0, r.state.step
        if n < 0:   # /clock went backwards (the simulation restarted): start over from here
            self.clock_restarts += 1
            self.log.warn('/clock went backwards; resetting to the initial state')
            self.restart(now_ns)
            return None
        emit = self.emit
        try:
            r.advance_to(k, emit)
            r.emit_current(emit)
        except (ValueError, ArithmeticError) as exc:   # a stepper that refuses its state
            self._step_failed(exc)
        self.ticks += 1
        self.steps_total += n
        if self.nonfinite_before + r.nonfinite_resets != self.nonfinite_seen:
            self._note_nonfinite()
        self.tick_done(w0, n > self.spp, k)
        if self.sim_time:
            return None
        r = self.runner
        return r.t_of(max(r.next_output_step(), r.state.step + 1))

    def emit(self, k: int, t_ns: int, out, wrench=None) -> None:
        """Hand the runner's output step ``k`` to the sink, with the wrench held over it."""
        self.sink.emit(k, t_ns, out, self.runner.current_wrench() if wrench is None
                       else wrench)

    def tick_done(self, w0: float, caught_up: bool, k: int) -> None:
        """
        Count a tick's work and overruns and warn of a command timeout.

        ``caught_up``: the tick stepped more than one period's steps (a late wake-up); ``k``:
        the step whose time the command's age is read at.
        """
        work = time.perf_counter() - w0
        if work > self.tick_work_max_s:
            self.tick_work_max_s = work
        if not self.sim_time:
            if caught_up:
                self.step_overruns += 1
            if work * 1e9 > self.tick_period_ns:
                self.tick_overruns += 1
        r = self.runner
        if r.policy.timed_out:
            age = r.policy.age(k * r.dt_ns * 1e-9)
            self.log.warn(f'no command for {age:.3f} s (> command_timeout_s '
                          f'{r.policy.command_timeout_s:g} s): holding zero wrench',
                          throttle_duration_sec=WARN_PERIOD_S)

    def _step_failed(self, exc: Exception) -> None:
        """Count, log (throttled) and reset after a stepper that refused its state."""
        self.tick_errors += 1
        self.error_in_window = True
        self.log.error(f'step failed ({exc}); reset to the initial state',
                       throttle_duration_sec=WARN_PERIOD_S)
        self.reset('error')

    def _note_nonfinite(self) -> None:
        """Log, diagnose and record the runner's non-finite resets since the last tick."""
        r = self.runner
        total = self.nonfinite_before + r.nonfinite_resets
        if total == self.nonfinite_seen:
            return
        self.nonfinite_seen = total
        self.error_in_window = True
        self.log.error(f'the state went non-finite; reset to the initial state at '
                       f'{r.epoch_t_ns} ns (nothing non-finite was published; {total} so far)',
                       throttle_duration_sec=WARN_PERIOD_S)
        self.sink.record_reset(r.epoch_t_ns, r.epoch, 'nonfinite')

    # ------------------------------------------------------------ commands
    def on_command(self, raw: bytes) -> None:
        """Put a command into the slot and wake the stepping thread (the cmd_wrench callback)."""
        now = self.now_ns()
        wall = time.time_ns()
        if now is None:
            self.log.warn('command before the first /clock message: dropped',
                          throttle_duration_sec=WARN_PERIOD_S)
            return
        if self.hand_over(raw, now, wall):
            return
        self.put_slot(raw, now, wall)
        self.ring()

    def hand_over(self, raw: bytes, now: int, wall: int) -> bool:
        """Give a command to another thread that steps now (here: none; False)."""
        return False

    def put_slot(self, raw: bytes, now: int, wall: int) -> None:
        """
        Put a command received at ``now`` (node clock) into the slot: the latest wins.

        A command it replaces is counted once: as superseded if it was valid, else under the
        reason it would have been rejected for (it would have changed nothing).
        """
        with self._slot_lock:
            old, self.slot = self.slot, (raw, now, wall)
            if old is not None:
                why = self._rejection(old[0])
                if why is None:
                    self.commands_superseded += 1
                else:
                    self.superseded_rejected[why] += 1

    def _rejection(self, raw: bytes) -> str | None:
        """Return why the policy would reject a command ('malformed', ...; None: valid)."""
        got = decode_command(raw)
        if got is None:
            return 'malformed'
        r = self.runner
        if r is None:
            return None
        status, w = r.policy.classify(*got)
        return status if w is None else None

    def _take_slot(self) -> tuple[bytes, int, int] | None:
        with self._slot_lock:
            slot, self.slot = self.slot, None
        return slot

    def take_command(self, raw: bytes, now: int, wall: int) -> int | None:
        """
        Validate and schedule a command from the slot (stepping thread, under the lock).

        Returns the step at which it takes effect (None: rejected or malformed).
        """
        got = decode_command(raw)
        if got is None:
            self.commands_malformed += 1
            self.log.warn(f'malformed cmd_wrench message dropped; {self.commands_malformed} '
                          'so far', throttle_duration_sec=WARN_PERIOD_S)
            return None
        frame_id, wrench = got
        r = self.runner
        # a step whose output is already published keeps the previous command: this one
        # takes effect at the next boundary (and is recorded so)
        now = r.effect_time(now)
        applied = r.submit(frame_id, wrench, now)
        self.sink.record_command(raw, applied.t_ns, now)
        if applied.wrench is not None:
            self.sink.pending_latency.append((applied.t_ns, wall))
        self.warn_command(applied.status, frame_id)
        return applied.step if applied.wrench is not None else None

    def warn_command(self, status: str, frame_id: str) -> None:
        """Log (throttled) a rejected or clamped command."""
        pol = self.runner.policy
        st = pol.stats
        if status == 'nonfinite':
            self.log.warn('cmd_wrench with NaN/Inf rejected (previous command held); '
                          f'{st.rejected_nonfinite} so far', throttle_duration_sec=WARN_PERIOD_S)
        elif status == 'frame':
            self.log.warn(f'cmd_wrench in frame {frame_id!r} rejected: expected '
                          f'{pol.body_frame!r} or empty; {st.rejected_frame} so far',
                          throttle_duration_sec=WARN_PERIOD_S)
        elif status == 'clamped':
            self.log.warn(f'cmd_wrench beyond max_force_n {pol.max_force_n:g} N / '
                          f'max_torque_nm {pol.max_torque_nm:g} N m clamped; {st.clamped} so '
                          'far', throttle_duration_sec=WARN_PERIOD_S)

    # ------------------------------------------------------------ diagnostics
    def command_counts(self) -> dict[str, int]:
        """Return every command received, once, under the reason it got."""
        st = self.runner.policy.stats
        sup = self.superseded_rejected
        counts = {'commands_superseded': self.commands_superseded,
                  'commands_accepted': st.accepted, 'commands_clamped': st.clamped,
                  'commands_rejected_nonfinite': st.rejected_nonfinite + sup['nonfinite'],
                  'commands_rejected_frame': st.rejected_frame + sup['frame'],
                  'commands_malformed': self.commands_malformed + sup['malformed'],
                  'commands_dropped': self.commands_dropped()}
        # policy.stats.received counts what the policy classified: accepted, clamped and
        # rejected; the rest were never classified
        counts['commands_received'] = (st.received + self.commands_superseded
                                       + self.commands_malformed + sum(sup.values())
                                       + counts['commands_dropped'])
        return counts

    def commands_dropped(self) -> int:
        """Return the commands lost on the way to the stepping thread (here: none)."""
        return 0

    def status_values(self) -> list[tuple[str, str]]:
        """Return the loop's own /diagnostics values (here: none beyond the common ones)."""
        return []
