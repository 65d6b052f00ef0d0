"""
The native stepper: a C thread that steps, encodes and publishes between two commands.

The live node's ``--tick publish`` spends most of a tick's CPU on waking the interpreter
after a 4 ms sleep, not on the work (doc/realtime.md). Between two events, every publish
step does the same thing: step to the publish step with the held wrench, compute the
outputs, fill the CDR templates of the subscribed topics and publish them. :class:`NativeStepper`
hands that to a C thread (``gen_*`` in ``_outbox.c``): it steps a ``hydro_block`` of its own
buffers (:class:`~hydroelastic_ros.core.fast.OwnBlock`) with the compiled stepper's
``hydro_block_tick``, copies the stamp and the float64 fields into each topic's template
(:meth:`~hydroelastic_ros.io.cdr_fast.OutputEncoder.native_plan`) and publishes with
``rcl_publish_serialized_message`` on rclpy's ``Publisher.handle.pointer``.

The Python thread arms it from the runner's state at an emitted step, and takes over again
at the next event: a command, a parameter change, ``~/reset``, the diagnostics snapshot, the
command timeout (``k_limit``: the thread stops before a publish step at or past it), a
non-finite state (not published), or its ring of rows filling up. :meth:`stop` stops it
between two steps; the state it reached becomes the runner's. The rows it published
(:meth:`drain`: step, wall time, state and outputs) are the Python thread's bookkeeping:
statistics, stress, the recording. The same stepper, the same coefficients and a split of
the steps that does not matter give the same bits as the Python path
(``test/ros/test_native_step.py``).

``NativeStepper(dry=True)`` publishes nothing and keeps the messages (:meth:`capture`);
``fast=True`` in :meth:`arm` does not sleep (the tests).
"""
from __future__ import annotations

import ctypes
import glob
import importlib.machinery
import os

import numpy as np

from ..core.fast import OwnBlock

__all__ = ['NativeStepper', 'open_native_stepper', 'RING_ROWS']

RING_ROWS = 4096          # 16 s at 250 Hz: the Python thread drains every quarter second
_NAME = '_outbox'
_sigs_set = False
_lib: ctypes.CDLL | None = None


def _load() -> ctypes.CDLL:
    """Load the compiled ``_outbox`` library next to this file, once (OSError: not there)."""
    global _lib
    if _lib is not None:
        return _lib
    here = os.path.dirname(os.path.abspath(__file__))
    paths = [os.path.join(here, _NAME + s) for s in importlib.machinery.EXTENSION_SUFFIXES]
    paths = [p for p in paths if os.path.isfile(p)] or \
        sorted(glob.glob(os.path.join(here, _NAME + '*.so')))
    if not paths:
        raise OSError(f'compiled {_NAME} library not found next to native_step.py')
    _lib = ctypes.CDLL(paths[0])
    return _lib


def _library():
    global _sigs_set
    lib = _load()
    if not _sigs_set:
        vp, i64, c_int = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int
        p64 = ctypes.POINTER(i64)
        lib.gen_create.argtypes, lib.gen_create.restype = [c_int, c_int], vp
        lib.gen_arm.argtypes = [vp, vp, vp, vp, vp, vp, i64, i64, i64, i64, i64, i64, i64, c_int,
                                c_int, ctypes.POINTER(vp), ctypes.POINTER(ctypes.c_char_p),
                                ctypes.POINTER(ctypes.c_size_t), p64, p64,
                                ctypes.POINTER(c_int), p64]
        lib.gen_arm.restype = c_int
        lib.gen_stop.argtypes, lib.gen_stop.restype = [vp, p64], None
        lib.gen_command.argtypes = [vp, i64, vp, c_int, ctypes.c_double, p64]
        lib.gen_command.restype = i64
        lib.gen_drain.argtypes = [vp, vp, vp, vp, c_int]
        lib.gen_drain.restype = c_int
        lib.gen_status.argtypes, lib.gen_status.restype = [vp, p64], None
        lib.gen_capture.argtypes = [vp, vp, ctypes.c_size_t]
        lib.gen_capture.restype = ctypes.c_size_t
        lib.gen_destroy.argtypes, lib.gen_destroy.restype = [vp], None
        lib.gen_intake.argtypes, lib.gen_intake.restype = [vp, vp, vp, vp], c_int
        lib.gen_policy.argtypes = [vp, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_double,
                                   ctypes.c_double, ctypes.c_double, c_int]
        lib.gen_policy.restype = c_int
        lib.gen_offer_message.argtypes = [vp, ctypes.c_char_p, ctypes.c_size_t, i64]
        lib.gen_offer_message.restype = None
        lib.gen_wait.argtypes, lib.gen_wait.restype = [vp, i64], c_int
        lib.gen_ring.argtypes, lib.gen_ring.restype = [vp], None
        lib.gen_next.argtypes = [vp, c_int, vp, ctypes.c_size_t, p64, vp]
        lib.gen_next.restype = i64
        _sigs_set = True
    return lib


class NativeStepper:
    """The C stepping and publishing thread of one stepper (see the module docstring)."""

    def __init__(self, stepper, *, ring: int = RING_ROWS, dry: bool = False) -> None:
        fastp = getattr(stepper, '_fast', None)
        if fastp is None or not fastp.has_outputs:
            raise OSError('the compiled stepper with outputs is not available')
        self._lib = _library()
        self.stepper = stepper
        self.own = OwnBlock(fastp)
        self.k = k = fastp.k
        self.width = 13 + 2 * k
        self.n_flat = self.width + k + 3
        self._flat = np.zeros(self.n_flat)
        self.ring = int(ring)
        self._h = self._lib.gen_create(self.ring, 1 if dry else 0)
        if not self._h:
            raise OSError('the native stepping thread could not start' + (
                '' if dry else ' (rcl_publish_serialized_message not found in librcl.so)'))
        self.armed = False
        self.topics: tuple[str, ...] = ()
        self._keep: tuple = ()
        self._steps = np.zeros(self.ring, dtype=np.int64)
        self._walls = np.zeros(self.ring, dtype=np.int64)
        self._rows = np.zeros((self.ring, self.n_flat))
        self._cmd_w = (ctypes.c_double * 6)()           # gen_command's arguments
        self._cmd_w_ref = ctypes.addressof(self._cmd_w)
        self._cmd_kpub = ctypes.c_int64()
        self._cmd_kpub_ref = ctypes.byref(self._cmd_kpub)
        self.intake_on = False
        self._msg = ctypes.create_string_buffer(4096)        # gen_next's arguments
        self._meta = (ctypes.c_int64 * 4)()
        self._msg_w = (ctypes.c_double * 6)()

    def arm(self, state, wrench, *, t0_ns: int, dt_ns: int, spp: int, k_limit: int | None,
            plan, pubs, fast: bool = False) -> None:
        """
        Start stepping from ``state`` (at an emitted step) with ``wrench`` held.

        ``plan``: :meth:`~hydroelastic_ros.io.cdr_fast.OutputEncoder.native_plan` of the
        topics to publish, ``pubs`` their rcl publisher addresses (any value when dry).
        ``k_limit``: the thread stops before a publish step at or past it (None: never).
        """
        if self.armed:
            raise RuntimeError('native stepper: already running')
        self.own.load(state, wrench, self.stepper.config.current_velocity)
        n = len(plan)
        templates = [t for _, t, _, _, _ in plan]
        fields = [x for *_, triples in plan for tr in triples for x in tr]
        keep = (
            (ctypes.c_void_p * max(n, 1))(*pubs),
            (ctypes.c_char_p * max(n, 1))(*templates),
            (ctypes.c_size_t * max(n, 1))(*[len(t) for t in templates]),
            (ctypes.c_int64 * max(n, 1))(*[p[2] for p in plan]),
            (ctypes.c_int64 * max(n, 1))(*[p[3] for p in plan]),
            (ctypes.c_int * max(n, 1))(*[len(p[4]) for p in plan]),
            (ctypes.c_int64 * max(len(fields), 1))(*fields))
        rows = self.stepper.output_matrix
        rc = self._lib.gen_arm(
            self._h, self.own.address, self.own.tick_address, self.own.w.ctypes.data,
            rows.ctypes.data,
            self._flat.ctypes.data, self.width, self.n_flat, int(state.step), int(spp),
            int(t0_ns), int(dt_ns), -1 if k_limit is None else int(k_limit),
            1 if fast else 0, n, *keep)
        if rc != 0:
            raise RuntimeError(f'native stepper: arm refused ({rc})')
        self._keep = (keep, templates, rows)      # alive while the thread reads them
        self.topics = tuple(p[0] for p in plan)
        self.armed = True

    def command(self, t_ns: int, wrench, publish: bool, timeout_s: float
                ) -> tuple[int, int] | None:
        """
        Hand a checked command received at ``t_ns`` to the running thread.

        Returns (its step, the last step published before it), or None when the thread
        cannot take it (not running, a command still to apply, or past the held command's
        timeout): the Python thread then takes over. With ``publish`` its step is published
        at once. The step limit becomes its timeout step, computed in C with the float test
        of ``Runner.timeout_step_after`` (core/runner.py).
        """
        self._cmd_w[:] = wrench.tolist() if hasattr(wrench, 'tolist') else wrench
        k = self._lib.gen_command(self._h, int(t_ns), self._cmd_w_ref, 1 if publish else 0,
                                  float(timeout_s), self._cmd_kpub_ref)
        return None if k < 0 else (int(k), int(self._cmd_kpub.value))

    def intake(self, sub_ptr: int, guard_ptr: int, context_ptr: int) -> bool:
        """
        Let the thread take the commands itself from an rcl subscription (True: it does).

        ``sub_ptr``: an ``rcl_subscription_t`` no executor waits on (``_rclpy.Subscription``
        ``.pointer``); ``guard_ptr``: an ``rcl_guard_condition_t`` of the context
        ``context_ptr``, which wakes it. Each command it can take (:meth:`policy`) goes to the
        step at once and is logged (:meth:`taken`); every other message goes to the Python
        thread (:meth:`forwarded`, :meth:`wait`).
        """
        self.intake_on = self._lib.gen_intake(self._h, sub_ptr, guard_ptr, context_ptr) == 0
        return self.intake_on

    def policy(self, body_frame: str, max_force_n: float, max_torque_nm: float,
               timeout_s: float, publish: bool) -> bool:
        """Set what the thread takes itself (CommandPolicy's rules); False: it takes none."""
        frame = body_frame.encode('utf-8')
        return self._lib.gen_policy(self._h, frame, len(frame), float(max_force_n),
                                    float(max_torque_nm), float(timeout_s),
                                    1 if publish else 0) == 0

    def offer(self, data: bytes, t_ns: int) -> None:
        """Offer a serialized cmd_wrench received at ``t_ns``, as the intake does."""
        self._lib.gen_offer_message(self._h, data, len(data), int(t_ns))

    def wait(self, until_ns: int | None) -> int:
        """
        Sleep until ``until_ns`` (time.time_ns; None: no limit) or an event (GIL released).

        Returns 1 (:meth:`wake`) | 2 (messages passed on) | 4 (the thread stopped itself).
        """
        return self._lib.gen_wait(self._h, -1 if until_ns is None else int(until_ns))

    def wake(self) -> None:
        """Wake :meth:`wait` (any thread; a wake-up before the wait is kept)."""
        self._lib.gen_ring(self._h)

    def _next(self, which: int):
        while True:
            n = self._lib.gen_next(self._h, which, self._msg, len(self._msg), self._meta,
                                   self._msg_w)
            if n >= -1:
                break
            self._msg = ctypes.create_string_buffer(-n - 2)
        if n < 0:
            return None
        m = self._meta
        return self._msg.raw[:n], int(m[0]), int(m[1]), int(m[2]), int(m[3]), list(self._msg_w)

    def taken(self) -> list[tuple[bytes, int, int, int, int, list]]:
        """
        Take the log of the commands the thread took, in order.

        Each: (bytes, receipt ns, step, last step published before it, 0 accepted or 1
        clamped, the wrench applied).
        """
        out = []
        while (m := self._next(0)) is not None:
            out.append(m)
        return out

    def forwarded(self) -> list[tuple[bytes, int]]:
        """Take the messages passed on to the Python thread: (bytes, receipt ns), in order."""
        out = []
        while (m := self._next(1)) is not None:
            out.append(m[:2])
        return out

    def stop(self) -> tuple[int, int, bool]:
        """Stop after the step in progress: (last step published, its state's step, NaN)."""
        out = (ctypes.c_int64 * 3)()
        self._lib.gen_stop(self._h, out)
        self.armed = False
        return int(out[0]), int(out[1]), bool(out[2])

    def state(self, step: int):
        """Return the state the thread reached (after :meth:`stop`), as fresh arrays."""
        return self.own.state(step)

    def drain(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Take the (steps, wall ns, flat rows) published since the last call, in order."""
        n = self._lib.gen_drain(self._h, self._steps.ctypes.data, self._walls.ctypes.data,
                                self._rows.ctypes.data, self.ring)
        return self._steps[:n].copy(), self._walls[:n].copy(), self._rows[:n].copy()

    def status(self) -> dict:
        """
        Return armed, idle (stopped by itself), rows waiting, failed publishes, max work, limit.

        And of the intake: commands taken in all, messages passed on and dropped (its queue
        full), rcl errors, on (1) or off.
        """
        out = (ctypes.c_int64 * 10)()
        self._lib.gen_status(self._h, out)
        return dict(zip(('armed', 'idle', 'rows', 'errors', 'max_work_ns', 'k_limit',
                         'taken', 'dropped', 'intake_errors', 'intake'), list(out)))

    def capture(self) -> bytes:
        """Dry: the messages published since the last call, back to back."""
        buf = ctypes.create_string_buffer(1 << 22)
        n = self._lib.gen_capture(self._h, buf, len(buf))
        return buf.raw[:n]

    def close(self) -> None:
        """Stop and free the thread (idempotent)."""
        if self._h:
            self._lib.gen_destroy(self._h)
            self._h = None
            self.armed = False

    def __del__(self):
        self.close()


def open_native_stepper(stepper) -> tuple[NativeStepper | None, str]:
    """Return (a NativeStepper publishing through rcl, '') or (None, the reason it cannot)."""
    try:
        return NativeStepper(stepper), ''
    except OSError as exc:
        return None, str(exc)
