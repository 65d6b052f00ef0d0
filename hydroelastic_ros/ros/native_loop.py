"""
The native loop: the Python loop with a C thread that steps and publishes between events.

With the wall clock, between two events a C thread (:mod:`.native_step`) steps the model,
encodes the subscribed outputs and publishes them through rcl, with no Python. The Python
thread of :class:`~.loop.PythonLoop` arms it after a tick (:meth:`NativeLoop.arm`), books
what it published every 0.25 s (statistics, stress, the recording, and the station topics
and markers, published from its rows a moment after their steps: :meth:`NativeLoop.wake`),
and takes it back (:meth:`NativeLoop.take`) for every other event: a command it cannot take,
a parameter change, ``~/reset``, the diagnostics snapshot, the command timeout, a non-finite
state, or an exit topic taken.

Commands. The C thread takes ``cmd_wrench`` itself (its own rcl subscription, which no
executor waits on) and applies each command it can (accepted or clamped by the policy) at
once; every other message goes to the Python thread, which sleeps in the C thread's wait.
Where that subscription cannot be opened, the executor's callback takes the commands and
hands each valid one to the running C thread (:meth:`NativeLoop.hand_over`). Either way the
command takes effect at the step the Python loop would give it, is recorded as it records
it, and the runner adopts it when the Python thread takes over.

:func:`open_native` opens it, or returns the reason it cannot (the node then runs the Python
loop): :func:`.native_step.open_native_loop` is where the library, its layout and rclpy's
private handles are checked.
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.qos import QoSProfile

from .loop import PythonLoop
from .native_step import open_native_loop
from ..core.dynamics.state import row_layout
from ..io.encoding.cdr_fast import decode_wrench
from ..io.encoding.structural_msgs import TF_TOPIC

__all__ = ['NativeLoop', 'open_native']

BOOK_NS = 250_000_000   # the Python thread books the C thread's rows this often
LAG_NS = 1_000_000      # ... and a station or marker step's this long after its time
COMMAND_QOS_DEPTH = 100


def open_native(node, stepper, sink, *, sim_time: bool, publish_on_command: bool,
                intake: bool = True) -> tuple[NativeLoop | None, str]:
    """Return (the native loop of ``node``, '') or (None, why the Python loop runs)."""
    gen, why = open_native_loop(node, stepper, sink.native_topics, intake=intake,
                                command_topic='cmd_wrench',
                                command_qos=QoSProfile(depth=COMMAND_QOS_DEPTH))
    if gen is None:
        return None, why
    return NativeLoop(node, stepper, sink, gen, sim_time=sim_time,
                      publish_on_command=publish_on_command), ''


class NativeLoop(PythonLoop):
    """The Python loop and the C thread ``gen`` of one node (see the module docstring)."""

    kind = 'native'

    def __init__(self, node, stepper, sink, gen, **kw):
        super().__init__(node, stepper, sink, **kw)
        self.gen = gen
        self.intake = gen.intake_on
        self.intake_reason = gen.intake_reason
        self._tf_plan = (sink.structural.tf_encoder.native_plan()
                         if TF_TOPIC in sink.struct_pub else None)
        self._wrenches: list = []       # (from step, wrench) it holds, in order
        self._plans: dict = {}          # topics -> OutputEncoder.native_plan
        self._unbooked = None           # rows drained, booked after the next publish
        self._commands: list = []       # (step, wrench) given to it, not adopted yet
        self._limit: int | None = None  # the step it stops before (timeout)
        self.native_publishes = 0       # output steps it published
        self._layout = row_layout(stepper.n_modes)     # of its flat rows
        sink.before_count = self._before_count

    # ------------------------------------------------------------ the loop interface
    @property
    def armed(self) -> bool:
        return self.gen.armed

    def ring(self) -> None:
        if self.intake:               # the Python thread sleeps in the C thread's wait
            self.gen.wake()
        else:
            super().ring()

    def sleep(self, deadline: int) -> None:
        if not self.intake:
            super().sleep(deadline)
            return
        # woken by the C thread too: the commands it passes on
        if self.gen.wait(deadline) & 2:
            for raw, t in self.gen.forwarded():
                self.put_slot(raw, t, t)

    def close(self) -> None:
        """Stop and free the C thread and release the rcl entities it held (idempotent)."""
        self.gen.close()

    def commands_dropped(self) -> int:
        """Return the messages the C thread could not pass on (its queue to Python full)."""
        return self.gen.status()['dropped'] if self.intake else 0

    def status_values(self) -> list[tuple[str, str]]:
        st = self.gen.status()
        out = [('native_publishes', str(self.native_publishes)),
               ('native_publish_errors', str(st['errors']))]
        if self.intake:
            out += [('native_commands', str(st['taken'])),
                    ('intake_dropped', str(st['dropped'])),
                    ('intake_errors', str(st['intake_errors']))]
        return out

    # ------------------------------------------------------------ arming and waking
    def _topics(self) -> tuple[str, ...] | None:
        """
        Return the output topics to publish natively now; None if another one is taken.

        ``/tf`` is one of them (its transform is p and q). The station topics and the markers
        do not count: the Python thread publishes them from the C thread's rows, just after
        their steps (:meth:`_next_wake`).
        """
        sink = self.sink
        names = sink.encoder.topics + ((TF_TOPIC,) if self._tf_plan is not None else ())
        sub = sink.subscribed
        stations, markers = sink.booked_topics
        if any(v and n not in names and n not in stations and n not in markers
               for n, v in sub.items()):
            return None          # an exit topic is taken
        return tuple(n for n in names if sub.get(n, False))

    def _live_structural(self) -> tuple[bool, bool]:
        """Return whether a station topic and whether the markers have a subscriber."""
        sub = self.sink.subscribed
        stations, markers = self.sink.booked_topics
        return (any(sub.get(n, False) for n in stations),
                any(sub.get(n, False) for n in markers))

    def arm(self, deadline: int) -> int:
        """
        After a Python tick: hand the steps to the next event to the C thread if it can.

        It can when the current step's output is emitted, no command is pending, the state
        is not diverged (:meth:`~hydroelastic_ros.core.dynamics.runner.Runner.diverged`) and only
        the output topics are taken; it stops before the publish step
        at or after the command timeout, which the Python thread then takes at its time.
        Returns when the Python thread wakes next.
        """
        r = self.runner
        if self._unbooked is not None:    # with the wrenches they were stepped with
            self._book()
        if r is None or r.state.step != r.emitted_step or r.has_pending or \
                r.diverged(r.state):
            return deadline
        topics = self._topics()
        if topics is None:
            return deadline
        k_to = r.timeout_step()
        nxt = (r.state.step // r.spp + 1) * r.spp
        if k_to is not None and k_to <= nxt:
            return deadline
        plan = self._plans.get(topics)
        if plan is None:
            plan = self._plans[topics] = self.sink.encoder.native_plan(topics) + (
                [self._tf_plan] if TF_TOPIC in topics else [])
        w = r.current_wrench()
        g = self.gen
        if self.intake:
            pol = r.policy
            g.policy(pol.body_frame, pol.max_force_n, pol.max_torque_nm,
                     pol.command_timeout_s, self.publish_on_command)
        g.arm(r.state, w, t0_ns=r.t0_ns, dt_ns=r.dt_ns, spp=r.spp, k_limit=k_to,
              limits=r.divergence_limits(), plan=plan,
              pubs=[g.publishers[n] for n in topics])
        self._wrenches = [(r.state.step, w)]
        self._limit = k_to
        return self._next_wake()

    def _next_wake(self) -> int:
        """
        When the Python thread wakes next while the C thread steps.

        Every 0.25 s to book its rows; just after the next station or marker step if such a
        topic is taken (it publishes them from the rows); at the timeout's publish step.
        """
        wake = time.time_ns() + BOOK_NS
        stations, markers = self._live_structural()
        r = self.runner
        if stations or markers:
            o = self.sink.structural.outputs
            spp = r.spp
            k = (max(self.sink.emitted_step, r.state.step) // spp + 1) * spp
            t_max = wake - LAG_NS
            while r.t_of(k) < t_max:
                if (stations and o.is_structural_step(k)) or (markers and o.is_marker_step(k)):
                    wake = r.t_of(k) + LAG_NS
                    break
                k += spp
        k_to = self._limit
        if k_to is not None:                 # the Python thread takes the timeout's step
            wake = min(wake, r.t_of(-(-k_to // r.spp) * r.spp))
        return wake

    def wake(self) -> int | None:
        """
        Wake the Python thread while the C thread steps (under the lock).

        Books the rows published; takes the steps back (returns None: tick now) for a
        command, a change of the topics taken, the C thread stopped by itself (the timeout
        step, a non-finite state), else returns when to wake next.
        """
        g = self.gen
        if self.slot is not None:       # a command: its output first, the rows after it
            self.take(book=False)
            return None
        if g.status()['idle'] or self._topics() != g.topics:
            self.take()
            return None
        self._book()
        return self._next_wake()

    def take(self, book: bool = True) -> None:
        """
        Stop the C thread (under the lock): its state becomes the runner's, its rows booked.

        ``book=False``: the rows are booked by the next output step, right after it is
        published (a command's output goes first; on two cores the work right after a
        publish delays its delivery, doc/realtime.md), and in order before its own.
        """
        g = self.gen
        if not g.armed:
            self._book()                 # rows left from a stop without booking
            return
        if self._unbooked is not None:   # rows of an earlier stop, never overwritten
            self._book()
        last, at, _ = g.stop()
        self._unbooked = g.drain()
        self._book_commands()
        if book:
            self._book()
        r = self.runner
        if at > r.state.step:
            self.steps_total += at - r.state.step
            r.adopt(g.state(at), last)
        for k, w in self._commands:      # in order; applied if the state got there
            r.adopt_command(k, w, applied=k <= r.state.step)
        self._commands.clear()

    # ------------------------------------------------------------ booking its rows
    def _before_count(self) -> None:
        if self._unbooked is not None:   # the C thread's rows before a Python output step
            self._book()

    def _book(self) -> None:
        """Book the rows the C thread published: statistics, stress, the recording."""
        g = self.gen
        if self._unbooked is not None:
            steps, walls, rows = self._unbooked
            self._unbooked = None
        else:
            steps, walls, rows = g.drain()
        # after the rows: a command applied at a step drained is in the log by now
        self._book_commands()
        n = steps.size
        if not n:
            return
        r = self.runner
        self.ticks += n
        self.native_publishes += n
        ws = self._wrenches
        book_row = self.sink.book_row
        for i in range(n):
            step = int(steps[i])
            while len(ws) > 1 and ws[1][0] <= step:      # the wrench held over the step
                ws.pop(0)
            book_row(step, r.t_of(step), int(walls[i]), rows[i], ws[0][1])
        r.note_peak(float(np.abs(rows[:, self._layout.tip_deflection]).max()))
        work = g.status()['max_work_ns'] * 1e-9
        if work > self.tick_work_max_s:
            self.tick_work_max_s = work

    def _book_commands(self) -> None:
        """Book the commands the C thread took itself (the intake), in order."""
        if not self.intake:
            return
        g = self.gen
        for raw, now, k, k_pub, code, w in g.taken():
            # no decoding again: only a rejected frame's warning names the frame, and the C
            # thread takes no such command
            self._booked(raw, now, now, '', np.array(w), k, k_pub, g.status_name(code))

    def _booked(self, raw: bytes, now: int, wall: int, frame_id: str, w: np.ndarray,
                k: int, k_pub: int, status: str) -> None:
        """
        Book a command the C thread took at step ``k`` (``k_pub``: the last step published).

        Counted, recorded and timed as the slot path does; the runner adopts it when the
        Python thread takes over (:meth:`take`).
        """
        r = self.runner
        self._limit = r.timeout_step_after((k * r.dt_ns) * 1e-9)
        r.policy.count(status)
        self._commands.append((k, w))
        self._wrenches.append((k, w))
        t_k = r.t_of(k)
        self.sink.record_command(raw, t_k, r.effect_time(now, k_pub))   # as the slot's
        self.sink.pending_latency.append((t_k, wall))
        self.warn_command(status, frame_id)

    def hand_over(self, raw: bytes, now: int, wall: int) -> bool:
        """
        Hand a valid command to the running C thread (the executor thread; False: it cannot).

        The C thread takes it at the first step boundary after its receipt that is after
        the last step it published, as :meth:`take_command` would, and publishes that step
        at once with ``publish_on_command``. It is checked, counted and recorded here; the
        runner adopts it when the Python thread takes over (:meth:`take`). A command the C
        thread cannot take (a malformed or rejected one, one after the held command's
        timeout, one before it applied the last) goes to the slot.
        """
        if not self.gen.armed:
            return False
        fast = decode_wrench(raw)        # the fast decoder only: anything else to the slot
        if fast is None:
            return False
        frame_id, wrench, _ = fast
        with self.lock:
            g, r = self.gen, self.runner
            if not g.armed or self.slot is not None:
                return False
            status, w = r.policy.classify(frame_id, wrench)
            if w is None:
                return False
            got = g.command(now, w, self.publish_on_command, r.policy.command_timeout_s)
            if got is None:
                return False
            self._booked(raw, now, wall, frame_id, w, *got, status)
        return True
