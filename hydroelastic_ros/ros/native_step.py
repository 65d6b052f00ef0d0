"""
The native loop: a C thread that steps, encodes and publishes between two commands.

The live node's Python loop spends most of a tick's CPU on waking the interpreter after a
4 ms sleep, not on the work (doc/realtime.md). Between two events, every publish step does
the same thing: step to the publish step with the held wrench, compute the outputs, fill the
CDR templates of the subscribed topics and publish them. :class:`NativeStepper` hands that
to a C thread (``gen_*`` in ``_native_loop.c``): it steps a ``hydro_block`` of its own
buffers (:class:`~hydroelastic_ros.core.dynamics.fast.OwnBlock`) with the compiled stepper's
``hydro_block_tick``, copies the stamp and the float64 fields into each topic's template
(:meth:`~hydroelastic_ros.io.encoding.cdr_fast.OutputEncoder.native_plan`) and publishes with
``rcl_publish_serialized_message``.

The Python thread arms it from the runner's state at an emitted step, and takes over again
at the next event: a command, a parameter change, ``~/reset``, the diagnostics snapshot, the
command timeout (``k_limit``: the thread stops before a publish step at or past it), a
diverged state (not finite or beyond the runner's divergence bounds; not published: the
Python thread resets it at that step, as the replay does), or its ring of rows filling up.
:meth:`stop` stops it between two steps; the state it reached becomes the runner's. The
rows it published (:meth:`drain`: step, wall time, state and outputs) are the Python
thread's bookkeeping: statistics, stress, the recording. The same stepper, the same
coefficients and a split of the steps that does not matter give the same bits as the Python
path (``test/ros/test_native_step.py``).

Its contract with rcl and rclpy (:func:`open_native_loop`, the only place that touches
rclpy's private API):

* ``_native_loop`` is compiled against the rcl headers and linked to rcl (setup.py). Its
  argument structs, the command status codes and the timeout test come from the generated
  ``core/dynamics/_blockstep_layout.h``; the values it was compiled with (``native_layout``) are
  checked against :mod:`~hydroelastic_ros.core.dynamics.block_layout` when it loads, and a library
  that differs is refused (the node runs the Python loop).
* Each rcl entity the thread uses (the node, its context, the publishers it publishes on and
  the intake's subscription and guard condition) is held through rclpy's in-use guard
  (``Destroyable.__enter__``) from the opening until :meth:`NativeStepper.close` has
  stopped the thread. rclpy then defers the destruction of each: ``destroy_publisher`` and
  ``destroy_node`` return at once, the entity stays valid for the thread, and it is
  destroyed when the guard is released; using it from Python in between raises
  ``InvalidHandle``.
* Anything missing or refused on the way (the library, its layout, a private attribute, a
  changed signature) is a reason string, and the node runs the Python loop (or, for the
  intake alone, takes the commands in the executor).

``NativeStepper(dry=True)`` publishes nothing and keeps the messages (:meth:`capture`);
``fast=True`` in :meth:`arm` does not sleep (the tests).
"""
from __future__ import annotations

import ctypes
import glob
import importlib.machinery
import os
import threading

import numpy as np

from ..core.dynamics.block_layout import ctypes_struct
from ..core.dynamics.commands import COMMAND_STATUSES
from ..core.dynamics.fast import check_layout, LayoutError, OwnBlock

__all__ = ['NativeStepper', 'open_native_loop', 'RING_ROWS']

RING_ROWS = 4096          # 16 s at 250 Hz: the Python thread drains every quarter second
_NAME = '_native_loop'
_ArmArgs = ctypes_struct('hydro_arm_args')
_Status = ctypes_struct('hydro_loop_status')
_STATUS_FIELDS = tuple(f for f, _ in _Status._fields_)
_load_lock = threading.Lock()
_lib: ctypes.CDLL | None = None
_lib_error: str | None = None


def library_path() -> str | None:
    """Path of the compiled ``_native_loop`` library next to this file, or None."""
    here = os.path.dirname(os.path.abspath(__file__))
    paths = [os.path.join(here, _NAME + s) for s in importlib.machinery.EXTENSION_SUFFIXES]
    paths = [p for p in paths if os.path.isfile(p)] or \
        sorted(glob.glob(os.path.join(here, _NAME + '*.so')))
    return paths[0] if paths else None


def _library() -> ctypes.CDLL:
    """Load and check the compiled ``_native_loop`` library, once (OSError: not usable)."""
    global _lib, _lib_error
    with _load_lock:
        if _lib is not None:
            return _lib
        if _lib_error is None:
            try:
                _lib = _open(library_path())
            except (OSError, AttributeError, LayoutError) as exc:
                _lib_error = str(exc)
        if _lib is None:
            raise OSError(_lib_error)
        return _lib


def _open(path: str | None) -> ctypes.CDLL:
    if path is None:
        raise OSError(f'compiled {_NAME} library not found next to native_step.py (it is '
                      'built only where the rcl headers are found: setup.py)')
    try:
        lib = ctypes.CDLL(path)
        check_layout(lib, symbol='native_layout')
    except (OSError, LayoutError) as exc:
        raise OSError(f'{path}: {exc}') from exc
    vp, i64, c_int = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int
    p64 = ctypes.POINTER(i64)
    sigs = {
        'gen_create': ([c_int, c_int], vp),
        'gen_arm': ([vp, ctypes.POINTER(_ArmArgs)], c_int),
        'gen_stop': ([vp, p64], None),
        'gen_command': ([vp, i64, vp, c_int, ctypes.c_double, p64], i64),
        'gen_drain': ([vp, vp, vp, vp, c_int], c_int),
        'gen_status': ([vp, ctypes.POINTER(_Status)], None),
        'gen_capture': ([vp, vp, ctypes.c_size_t], ctypes.c_size_t),
        'gen_destroy': ([vp], None),
        'gen_intake': ([vp, vp, vp, vp], c_int),
        'gen_policy': ([vp, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_double,
                        ctypes.c_double, ctypes.c_double, c_int], c_int),
        'gen_offer_message': ([vp, ctypes.c_char_p, ctypes.c_size_t, i64], None),
        'gen_wait': ([vp, i64], c_int),
        'gen_ring': ([vp], None),
        'gen_next': ([vp, c_int, vp, ctypes.c_size_t, p64, vp], i64),
    }
    for name, (args, res) in sigs.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    return lib


class NativeStepper:
    """The C stepping and publishing thread of one stepper (see the module docstring)."""

    _h = None                  # until gen_create (close() and __del__ after a failed start)
    _held: tuple | list = ()
    _intake_handles: tuple = ()

    def __init__(self, stepper, *, ring: int = RING_ROWS, dry: bool = False) -> None:
        fastp = stepper.compiled
        if fastp is None or not fastp.has_outputs:
            raise OSError('the compiled stepper with outputs is not available')
        self._lib = _library()
        self.stepper = stepper
        self.own = OwnBlock(fastp)
        self.k = fastp.k
        lay = fastp.layout                  # the flat row: the state row, then the outputs
        self.width = lay.width
        self.n_flat = lay.output_width
        self._flat = np.zeros(self.n_flat)
        self.ring = int(ring)
        self.dry = bool(dry)
        self._held: list = []             # rclpy Destroyables entered, released by close()
        self._intake_handles: tuple = ()  # the intake's subscription and guard condition
        self.publishers: dict[str, int] = {}    # topic -> rcl_publisher_t held
        self.intake_reason = ''
        self._h = self._lib.gen_create(self.ring, 1 if dry else 0)
        if not self._h:
            raise OSError('the native stepping thread could not start')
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
            limits: tuple[float, np.ndarray], plan, pubs=None, fast: bool = False) -> None:
        """
        Start stepping from ``state`` (at an emitted step) with ``wrench`` held.

        ``plan``: :meth:`~hydroelastic_ros.io.encoding.cdr_fast.OutputEncoder.native_plan` of the
        topics to publish. They are published on the publishers held since
        :func:`open_native_loop`; ``pubs`` gives other addresses instead (any value when
        dry). ``k_limit``: the thread stops before a publish step at or past it (None:
        never). ``limits``: the runner's divergence bounds
        (:meth:`~hydroelastic_ros.core.dynamics.runner.Runner.divergence_limits`, read again at
        every arming, so a new tip station applies): the thread stops at a publish step whose
        state is beyond them, as at a non-finite one, and does not publish it.
        """
        if self.armed:
            raise RuntimeError('native stepper: already running')
        if pubs is None:
            missing = [p[0] for p in plan if p[0] not in self.publishers]
            if missing and not self.dry:
                raise RuntimeError(f'native stepper: no publisher held for {missing}')
            pubs = [self.publishers.get(p[0], 0) for p in plan]
        self.own.load(state, wrench, self.stepper.config.current_velocity)
        n = len(plan)
        templates = [t for _, t, _, _, _ in plan]
        fields = [x for *_, triples in plan for tr in triples for x in tr]
        keep = (
            (ctypes.c_void_p * max(n, 1))(*pubs),
            (ctypes.c_char_p * max(n, 1))(*templates),
            (ctypes.c_longlong * max(n, 1))(*[len(t) for t in templates]),
            (ctypes.c_longlong * max(n, 1))(*[p[2] for p in plan]),
            (ctypes.c_longlong * max(n, 1))(*[p[3] for p in plan]),
            (ctypes.c_longlong * max(n, 1))(*[len(p[4]) for p in plan]),
            (ctypes.c_longlong * max(len(fields), 1))(*fields))
        rows = self.stepper.output_matrix
        speed_sq, eta_limit = limits
        eta_limit = np.ascontiguousarray(eta_limit, dtype=np.float64)
        if eta_limit.shape != (self.k,):
            raise ValueError(f'native stepper: {eta_limit.size} modal amplitude limits for '
                             f'{self.k} modes')
        args = _ArmArgs(
            block=self.own.address, tick=self.own.tick_address, wrench=self.own.w.ctypes.data,
            rows=rows.ctypes.data, flat=self._flat.ctypes.data, width=self.width,
            n_flat=self.n_flat, k=int(state.step), spp=int(spp), t0=int(t0_ns),
            dt=int(dt_ns), k_limit=-1 if k_limit is None else int(k_limit),
            fast=1 if fast else 0, speed_sq_limit=float(speed_sq),
            eta_limit=eta_limit.ctypes.data if self.k else None, n_topics=n,
            **{name: ctypes.addressof(arr) for name, arr in zip(
                ('pubs', 'templates', 'lens', 'o_sec', 'o_nsec', 'nf', 'fields'), keep)})
        rc = self._lib.gen_arm(self._live(), ctypes.byref(args))
        if rc != 0:
            raise RuntimeError(f'native stepper: arm refused ({rc})')
        self._keep = (keep, templates, rows, eta_limit)   # alive while the thread reads them
        self.topics = tuple(p[0] for p in plan)
        self.armed = True

    def command(self, t_ns: int, wrench, publish: bool, timeout_s: float
                ) -> tuple[int, int] | None:
        """
        Hand a checked command received at ``t_ns`` to the running thread.

        Returns (its step, the last step published before it), or None when the thread
        cannot take it (not running, a command still to apply, or past the held command's
        timeout): the Python thread then takes over. With ``publish`` its step is published
        at once. The step limit becomes its timeout step, computed in C with the timeout
        test of :func:`~hydroelastic_ros.core.dynamics.commands.timed_out` (from the generated
        header), as ``Runner.timeout_step_after`` does.
        """
        self._cmd_w[:] = wrench.tolist() if hasattr(wrench, 'tolist') else wrench
        k = self._lib.gen_command(self._live(), int(t_ns), self._cmd_w_ref, 1 if publish else 0,
                                  float(timeout_s), self._cmd_kpub_ref)
        return None if k < 0 else (int(k), int(self._cmd_kpub.value))

    def intake(self, sub_ptr: int, guard_ptr: int, context_ptr: int) -> bool:
        """
        Let the thread take the commands itself from an rcl subscription (True: it does).

        ``sub_ptr``: an ``rcl_subscription_t`` no executor waits on; ``guard_ptr``: an
        ``rcl_guard_condition_t`` of the context ``context_ptr``, which wakes it. The caller
        keeps the three alive until :meth:`close` (:func:`open_native_loop` does). Each
        command it can take (:meth:`policy`) goes to the step at once and is logged
        (:meth:`taken`); every other message goes to the Python thread (:meth:`forwarded`,
        :meth:`wait`). A dry stepper takes none.
        """
        self.intake_on = self._lib.gen_intake(self._live(), sub_ptr, guard_ptr, context_ptr) == 0
        return self.intake_on

    def policy(self, body_frame: str, max_force_n: float, max_torque_nm: float,
               timeout_s: float, publish: bool) -> bool:
        """Set what the thread takes itself (CommandPolicy's rules); False: it takes none."""
        frame = body_frame.encode('utf-8')
        return self._lib.gen_policy(self._live(), frame, len(frame), float(max_force_n),
                                    float(max_torque_nm), float(timeout_s),
                                    1 if publish else 0) == 0

    def offer(self, data: bytes, t_ns: int) -> None:
        """Offer a serialized cmd_wrench received at ``t_ns``, as the intake does."""
        self._lib.gen_offer_message(self._live(), data, len(data), int(t_ns))

    def wait(self, until_ns: int | None) -> int:
        """
        Sleep until ``until_ns`` (time.time_ns; None: no limit) or an event (GIL released).

        Returns 1 (:meth:`wake`) | 2 (messages passed on) | 4 (the thread stopped itself).
        """
        return self._lib.gen_wait(self._live(), -1 if until_ns is None else int(until_ns))

    def wake(self) -> None:
        """Wake :meth:`wait` (any thread; a wake-up before the wait is kept; none if closed)."""
        if self._h:
            self._lib.gen_ring(self._h)

    def _live(self):
        """Return the C handle (RuntimeError once closed: never a NULL into C)."""
        if not self._h:
            raise RuntimeError('native stepper: closed')
        return self._h

    def _next(self, which: int):
        if not self._h:
            return None                   # closed: nothing left
        while True:
            n = self._lib.gen_next(self._live(), which, self._msg, len(self._msg), self._meta,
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

        Each: (bytes, receipt ns, step, last step published before it, its status code
        (an index into :data:`~hydroelastic_ros.core.dynamics.commands.COMMAND_STATUSES`: 0
        accepted, 1 clamped), the wrench applied).
        """
        out = []
        while (m := self._next(0)) is not None:
            out.append(m)
        return out

    @staticmethod
    def status_name(code: int) -> str:
        """Return the command status of a code of :meth:`taken` (``commands.ACCEPTED``...)."""
        return COMMAND_STATUSES[code]

    def forwarded(self) -> list[tuple[bytes, int]]:
        """Take the messages passed on to the Python thread: (bytes, receipt ns), in order."""
        out = []
        while (m := self._next(1)) is not None:
            out.append(m[:2])
        return out

    def stop(self) -> tuple[int, int, bool]:
        """Stop after the step in progress: (last step published, its state's step, NaN)."""
        out = (ctypes.c_int64 * 3)()
        self._lib.gen_stop(self._live(), out)
        self.armed = False
        return int(out[0]), int(out[1]), bool(out[2])

    def state(self, step: int):
        """Return the state the thread reached (after :meth:`stop`), as fresh arrays."""
        return self.own.state(step)

    def drain(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Take the (steps, wall ns, flat rows) published since the last call, in order."""
        n = 0
        if self._h:                       # closed: nothing left
            n = self._lib.gen_drain(self._h, self._steps.ctypes.data, self._walls.ctypes.data,
                                    self._rows.ctypes.data, self.ring)
        return self._steps[:n].copy(), self._walls[:n].copy(), self._rows[:n].copy()

    def status(self) -> dict:
        """
        Return armed, idle (stopped by itself), rows waiting, failed publishes, max work, limit.

        And of the intake: commands taken in all, messages passed on and dropped (its queue
        full), rcl errors, on (1) or off (``hydro_loop_status`` of core/dynamics/block_layout.py).
        """
        st = _Status()
        self._lib.gen_status(self._live(), ctypes.byref(st))
        return {f: int(getattr(st, f)) for f in _STATUS_FIELDS}

    def capture(self) -> bytes:
        """Dry: the messages published since the last call, back to back."""
        buf = ctypes.create_string_buffer(1 << 22)
        n = self._lib.gen_capture(self._live(), buf, len(buf))
        return buf.raw[:n]

    def _hold(self, handle) -> int:
        """Enter rclpy's in-use guard of ``handle`` until :meth:`close`; its rcl address."""
        handle.__enter__()
        self._held.append(handle)
        return int(handle.pointer)

    def close(self) -> None:
        """
        Stop and free the thread, then release the rcl entities it held (idempotent).

        No other thread may be in a call of this stepper (:meth:`wait`) meanwhile. After it
        :meth:`wake` does nothing, :meth:`drain`, :meth:`taken` and :meth:`forwarded` give
        nothing, and every other call raises RuntimeError.

        The intake's subscription and guard condition are destroyed; an entity whose
        destruction rclpy deferred while it was held (``destroy_publisher``,
        ``destroy_node``) is destroyed as its guard is released.
        """
        if self._h:
            self._lib.gen_destroy(self._h)
            self._h = None
            self.armed = False
            self.intake_on = False
        for h in self._intake_handles:
            h.destroy_when_not_in_use()           # deferred until released below
        self._intake_handles = ()
        self.publishers = {}
        while self._held:
            self._held.pop().__exit__(None, None, None)

    def __del__(self):
        try:
            self.close()
        except RuntimeError:       # at interpreter exit rclpy may have gone first
            pass


def open_native_loop(node, stepper, publishers, *, intake: bool = True,
                     command_topic: str = 'cmd_wrench', command_qos=None
                     ) -> tuple[NativeStepper | None, str]:
    """
    Open the native loop of ``node`` on ``publishers``: (a NativeStepper, '') or (None, why).

    ``publishers``: topic name -> rclpy ``Publisher`` of the topics the thread may publish
    (:meth:`NativeStepper.arm` publishes a plan's topics on them). The node, its context
    and each publisher are held through rclpy's in-use guard until
    :meth:`NativeStepper.close` (see the module docstring). With ``intake``, the thread
    takes ``command_topic`` (a ``geometry_msgs/WrenchStamped`` subscription of the node with
    ``command_qos``, default depth 100, that no executor waits on) itself: ``intake_on``
    tells whether it does, and ``intake_reason`` why not (the node then subscribes in the
    executor). This is the only place that uses rclpy's private API (the ``.pointer`` of
    its handles, and ``_rclpy.Subscription``/``GuardCondition`` for the intake); anything
    missing there or refused is a reason, never an exception.
    """
    try:
        gen = NativeStepper(stepper)
    except OSError as exc:
        return None, str(exc)
    try:
        ctx = gen._hold(node.context.handle)
        gen._hold(node.handle)
        gen.publishers = {name: gen._hold(pub.handle) for name, pub in publishers.items()}
    except (AttributeError, TypeError, ValueError, RuntimeError) as exc:
        gen.close()
        return None, f'the rcl entities of the node cannot be held: {exc!r}'
    if intake:
        gen.intake_reason = _open_intake(gen, node, ctx, command_topic, command_qos)
    return gen, ''


def _open_intake(gen: NativeStepper, node, ctx: int, topic: str, qos) -> str:
    """Give ``gen`` its own command subscription; '' or why it takes none."""
    try:
        from geometry_msgs.msg import WrenchStamped
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.qos import QoSProfile
        from rclpy.type_support import check_is_valid_msg_type
        check_is_valid_msg_type(WrenchStamped)      # imports its type support
        qos = QoSProfile(depth=100) if qos is None else qos
        with node.handle:
            sub = _rclpy.Subscription(node.handle, WrenchStamped, topic,
                                      qos.get_c_qos_profile())
        guard = _rclpy.GuardCondition(node.context.handle)
    except (ImportError, AttributeError, TypeError, ValueError, RuntimeError) as exc:
        return f'no subscription of its own: {exc!r}'
    held = len(gen._held)
    try:
        ok = gen.intake(gen._hold(sub), gen._hold(guard), ctx)
        why = 'rcl refused its wait set'
    except (AttributeError, TypeError, RuntimeError) as exc:
        ok, why = False, f'{exc!r}'
    if ok:
        gen._intake_handles = (sub, guard)
        return ''
    while len(gen._held) > held:                  # the thread never used them
        gen._held.pop().__exit__(None, None, None)
    sub.destroy_when_not_in_use()
    guard.destroy_when_not_in_use()
    return f'the intake cannot open: {why}'
