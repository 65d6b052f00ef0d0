"""
The live node's outputs computed ahead, in batches, and published at their deadlines.

Why (doc/realtime.md, "Lookahead"). On this class of machine a tick that steps, evaluates
and encodes one output costs several times its hot-loop figure after a 4 ms sleep: every
wake-up starts with cold caches. The replay's batched path (:meth:`Runner.advance_states`,
:meth:`Runner.collect_outputs`, :meth:`OutputEncoder.encode_many`,
:meth:`StructuralTopics.encode`) computes many output steps for the cost of a few. So the
node computes the next ``n_outputs`` output steps in one batch, and each deadline's wake-up
only hands the bytes ready for it to ``Publisher.publish``.

The future is only known until the next input. A command, a parameter change, a reset and
the diagnostics snapshot therefore first :meth:`rewind` to the last *published* output:
back to the latest snapshot at or before it (the base, a :meth:`Runner.snapshot` at a point
where every output computed was published, or one of the marks a batch takes every
``mark_outputs`` output steps), the commands submitted since then submitted again, and the
runner stepped to just after the last published step. That reproduces the published steps
bit for bit (the stepper is deterministic, and stepping one stretch in one call or in
several gives the same bits: the replay's tests), and leaves the runner exactly where the
per-tick path would be, with the same ``emitted_step``. So a command takes effect at the first step
boundary at or after its receipt, as before, and the outputs, the recording and the replay
do not change. What was computed beyond the last published step is dropped.

Nothing here touches rclpy: the node publishes what :meth:`pop_due` returns.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..core.runner import Applied, Runner
from ..core.state import State

__all__ = ['Batch', 'Lookahead']


@dataclass
class Batch:
    """The encoded outputs of one batch of output steps, one row per step."""

    steps: list[int]
    t_ns: list[int]
    outputs: dict[str, np.ndarray]       # topic → (N, L) CDR bytes (io.cdr_fast)
    extra: list[list[tuple[str, object, int]]]   # per row: (topic, datas, j) of its others
    tips: list[float]                   # per row: max |tip deflection| (NaN-free)
    stress: dict[int, np.ndarray]       # row → station stress (n_load,), Pa
    rows: object                        # the Collected arrays (debug wrenches)
    fractions: list[float] | None = None   # per row: wetted fraction (a basis family)

    def message(self, datas, j: int) -> bytes:
        """Return message ``j`` of a topic's datas: (N, L) uint8 or a list of bytes."""
        return datas[j].tobytes() if isinstance(datas, np.ndarray) else datas[j]


class Lookahead:
    """
    Output steps of one :class:`Runner`, computed ahead (see the module docstring).

    Entries are ``(step, t_ns, batch, row)`` in step order. The caller holds the node's
    stepping lock for every call.
    """

    def __init__(self, runner: Runner, encoder, structural, exit_topics=None,
                 n_outputs: int = 16, mark_outputs: int = 4) -> None:
        if n_outputs < 1 or mark_outputs < 1:
            raise ValueError(f'n_outputs, mark_outputs: expected >= 1, got {n_outputs}, '
                             f'{mark_outputs}')
        self.runner = runner
        self.encoder = encoder
        self.structural = structural
        self.exit_topics = exit_topics
        self.n_outputs = int(n_outputs)
        self.mark_outputs = int(mark_outputs)
        # snapshots inside the batches since the base: (step, emitted step, commands
        # submitted since the base at the time, snapshot)
        self.marks: list[tuple[int, int, int, tuple]] = []
        self.queue: deque[tuple[int, int, Batch, int]] = deque()
        self.base = runner.snapshot()
        self.since_base: list[tuple[str, object, int]] = []
        self.published_step = runner.emitted_step    # the last step handed out
        self.last: tuple | None = None                # the last entry handed out
        self.steps_computed = 0           # integration steps, recomputation included
        # every step's state of the batches (Runner.step_rows): (first step, rows) chunks
        self._chunks: list = []
        if runner.can_defer():
            runner.step_rows = []

    # ------------------------------------------------------------------ inputs
    def submit(self, frame_id: str, wrench, t_ns: int) -> Applied:
        """Submit a command (after :meth:`rewind`); it is submitted again by later rewinds."""
        applied = self.runner.submit(frame_id, wrench, t_ns)
        self.since_base.append((frame_id, wrench, int(t_ns)))
        return applied

    def rewind(self) -> None:
        """
        Bring the runner back to just after the last published output step, exactly.

        Drops every entry not yet handed out. Afterwards the base is here and the runner's
        ``emitted_step`` is the last published step.
        """
        r = self.runner
        self.queue.clear()
        self._chunks = []
        target = self.published_step + 1
        if not self.since_base and r.emitted_step == self.published_step and \
                r.state.step == target:
            self.rebase()
            return
        snap, n_in = self.base, 0
        for step, emitted, n, mark in reversed(self.marks):
            if emitted <= self.published_step and step <= target:
                snap, n_in = mark, n
                break
        r.restore(snap)
        for frame_id, wrench, t_ns in self.since_base[n_in:]:
            r.submit(frame_id, wrench, t_ns)
        if r.state.step < target:
            k0 = r.state.step
            r.advance_states(target)        # outputs not wanted: they were published
            self.steps_computed += r.state.step - k0
        self.rebase()

    def rebase(self) -> None:
        """Take the base here (the caller has published everything computed so far)."""
        self.base = self.runner.snapshot()
        self.since_base = []
        self.marks = []

    # ------------------------------------------------------------------ computing
    def fill(self, k_end: int | None = None, want=None, interrupt=None) -> int:
        """
        Compute output steps up to ``k_end`` (default: ``n_outputs`` publish steps ahead).

        ``want`` (topic → bool, None: all) leaves out the structural topics nobody takes.
        Returns the number of entries added. ``interrupt`` (a callable) is asked between the
        stretches and before the encoding: if true, the batch is abandoned, nothing is
        queued and -1 is returned (a command waits: it rewinds anyway). Exceptions of the
        stepper propagate; the caller then rewinds (the entries of this call are not queued).
        """
        r = self.runner
        if not self.queue and r.emitted_step == self.published_step:
            self.rebase()                    # everything computed was handed out
        if r.step_rows is not None:
            self._chunks = self._chunks[-8:]
            r.step_rows = self._chunks
        # only the latest mark at or before the published step can still serve a rewind
        keep = 0
        for j, (step, emitted, _, _) in enumerate(self.marks):
            if emitted <= self.published_step and step <= self.published_step + 1:
                keep = j
        del self.marks[:keep]
        k = r.state.step
        if k_end is None:
            k_end = -(-k // r.spp) * r.spp + (self.n_outputs - 1) * r.spp + 1
        if k_end <= k:
            return 0
        stretches = []
        spp = r.spp
        while True:
            # a mark just after every mark_outputs-th publish step (a rewind then steps at
            # most that far again)
            k_mark = -(-r.state.step // spp) * spp + (self.mark_outputs - 1) * spp + 1
            if k_mark >= k_end:
                stretches += r.advance_states(k_end)
                break
            stretches += r.advance_states(k_mark)
            self.marks.append((r.state.step, r.emitted_step, len(self.since_base),
                               r.snapshot()))
            if interrupt is not None and interrupt():
                self.steps_computed += r.state.step - k
                return -1
        self.steps_computed += r.state.step - k
        if interrupt is not None and interrupt():
            return -1
        if not stretches:
            return 0
        c = r.collect_outputs(stretches)
        n = len(c)
        enc = self.encoder.encode_many(c.t_ns, c.p, c.q, c.nu, c.eta, c.eta_dot,
                                       c.generalized_force, c.tip_deflection)
        blocks = self.structural.encode(c.steps, c.t_ns, c.p, c.q, c.nu, c.eta, c.eta_dot,
                                        c.wrench, want=want, track=False)
        extra: list[list] = [[] for _ in range(n)]
        stress: dict[int, np.ndarray] = {}
        t_list = c.t_ns.tolist()
        for blk in blocks:
            rows = (range(n) if blk.t_ns.shape[0] == n
                    else np.searchsorted(c.t_ns, blk.t_ns).tolist())
            for j, i in enumerate(rows):
                for topic, datas in zip(blk.topics, blk.datas):
                    extra[i].append((topic, datas, j))
                if blk.stress is not None:
                    stress[i] = blk.stress[j]
        fractions = None
        if self.exit_topics is not None:
            fractions = []
            names, datas = self.exit_topics.encode_rows(c.p, c.q, fractions)
            for i in range(n):
                for topic, d in zip(names, datas):
                    extra[i].append((topic, d, i))
        with np.errstate(invalid='ignore'):
            tips = np.max(np.abs(c.tip_deflection), axis=1)
        tips = np.where(np.isnan(tips), 0.0, tips).tolist()
        batch = Batch(c.steps.tolist(), t_list, enc, extra, tips, stress, c, fractions)
        q = self.queue
        for i, k_i in enumerate(batch.steps):
            q.append((k_i, t_list[i], batch, i))
        return n

    # ------------------------------------------------------------------ handing out
    def next_time(self) -> int | None:
        """Return the time of the next entry (None: nothing computed ahead)."""
        return self.queue[0][1] if self.queue else None

    def pop_due(self, k_limit: int):
        """Hand out the entries of steps <= ``k_limit``, in order."""
        q = self.queue
        while q and q[0][0] <= k_limit:
            e = q.popleft()
            self.published_step = e[0]
            self.last = e
            yield e

    def state_at(self, k: int):
        """
        Return the state at step ``k`` as computed with the entries (None: not kept).

        For a step after the last published one and up to the next entry: every step's
        state of a batch is kept (:attr:`Runner.step_rows`), so a command's step needs no
        stepping (ros/node.py, ``_command_first``). Only for the compiled stepper.
        """
        r = self.runner
        last, q = self.last, self.queue
        if last is None or not q or r.step_rows is None or last[0] != self.published_step:
            return None
        k0, k1 = last[0], q[0][0]
        if not k0 < k <= k1:
            return None
        ev = r.events
        if ev and ev[-1].t_ns > r.t_of(k0):     # an epoch starts on the way: not here
            return None
        n = r.stepper.n_modes
        for k_first, rows in reversed(self._chunks):
            if k_first <= k < k_first + rows.shape[0]:
                row = rows[k - k_first]
                return State(k, row[0:3], row[3:7], row[7:13], row[13:13 + n], row[13 + n:])
        if k == k1:
            _, _, b1, i1 = q[0]
            c = b1.rows
            return State(k, c.p[i1], c.q[i1], c.nu[i1], c.eta[i1], c.eta_dot[i1])
        return None

    def caught_up(self) -> None:
        """Note that the caller published the runner's outputs itself, up to its last one."""
        self.queue.clear()
        self.published_step = self.runner.emitted_step
        self.last = None

    def restarted(self) -> None:
        """Note that the runner went back to the initial state (a reset): nothing published."""
        self.caught_up()
        self._chunks = []       # their step numbers are the old epoch's
        self.rebase()
