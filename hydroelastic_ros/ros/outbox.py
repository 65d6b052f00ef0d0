"""
A native thread that publishes serialized messages at their deadlines (``_outbox.c``).

The live node computes its outputs ahead (:mod:`.lookahead`); with an :class:`Outbox`, the
C thread sleeps to each output step's time and publishes its messages through rcl
(``rcl_publish_serialized_message`` on the ``rcl_publisher_t`` of rclpy's
``Publisher.handle.pointer``), without the GIL. The Python stepping thread then wakes once
per batch, for a command, or for a parameter change, instead of once per output step. It
learns what was published, and when, from :meth:`Outbox.drain`, and does the bookkeeping
(the recording, the latency and deadline statistics) there.

``Outbox(dry=True)`` publishes nothing and only records the times (the tests). Where the
library or rcl cannot be found, :func:`open_outbox` returns None with the reason, and the
node publishes from Python.
"""
from __future__ import annotations

import ctypes
import glob
import importlib.machinery
import os

__all__ = ['Outbox', 'OutboxError', 'open_outbox']

_NAME = '_outbox'
_lib = None
_lib_error: str | None = None
_DRAIN_MAX = 4096


class OutboxError(RuntimeError):
    """The outbox refused a step (full, out of memory or out of order)."""


def _library():
    global _lib, _lib_error
    if _lib is not None or _lib_error is not None:
        return _lib
    here = os.path.dirname(os.path.abspath(__file__))
    paths = [os.path.join(here, _NAME + s) for s in importlib.machinery.EXTENSION_SUFFIXES]
    paths = [p for p in paths if os.path.isfile(p)] or \
        sorted(glob.glob(os.path.join(here, _NAME + '*.so')))
    if not paths:
        _lib_error = 'compiled _outbox library not found next to outbox.py'
        return None
    try:
        lib = ctypes.CDLL(paths[0])
        vp, i64, c_int = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int
        lib.ob_create.argtypes, lib.ob_create.restype = [c_int, c_int], vp
        lib.ob_push.argtypes = [vp, i64, i64, c_int, ctypes.POINTER(vp),
                                ctypes.POINTER(ctypes.c_char_p),
                                ctypes.POINTER(ctypes.c_size_t)]
        lib.ob_push.restype = c_int
        lib.ob_cancel.argtypes, lib.ob_cancel.restype = [vp, ctypes.POINTER(i64)], c_int
        lib.ob_drain.argtypes, lib.ob_drain.restype = [vp, ctypes.POINTER(i64), c_int], c_int
        lib.ob_pending.argtypes, lib.ob_pending.restype = [vp], c_int
        lib.ob_errors.argtypes, lib.ob_errors.restype = [vp], i64
        lib.ob_destroy.argtypes, lib.ob_destroy.restype = [vp], None
    except (OSError, AttributeError) as exc:
        _lib_error = f'{paths[0]}: {exc}'
        return None
    _lib = lib
    return lib


class Outbox:
    """Output steps queued for the native publishing thread (see the module docstring)."""

    def __init__(self, capacity: int = 64, dry: bool = False) -> None:
        lib = _library()
        if lib is None:
            raise OSError(_lib_error)
        self._lib = lib
        self._h = lib.ob_create(int(capacity), 1 if dry else 0)
        if not self._h:
            raise OSError('the outbox thread could not start' + (
                '' if dry else ' (rcl_publish_serialized_message not found in librcl.so)'))
        self._drain_buf = (ctypes.c_int64 * (2 * _DRAIN_MAX))()

    def push(self, t_ns: int, step: int, messages) -> None:
        """Queue step ``step``, due at ``t_ns`` (CLOCK_REALTIME): [(rcl publisher, bytes)]."""
        if not self._h:
            raise OutboxError('outbox: closed')
        n = len(messages)
        pubs = (ctypes.c_void_p * max(n, 1))(*[m[0] for m in messages])
        datas = (ctypes.c_char_p * max(n, 1))(*[m[1] for m in messages])
        lens = (ctypes.c_size_t * max(n, 1))(*[len(m[1]) for m in messages])
        rc = self._lib.ob_push(self._h, int(t_ns), int(step), n, pubs, datas, lens)
        if rc != 0:
            why = {-1: 'full', -2: 'out of memory', -3: 'a step not after the last one'}
            raise OutboxError(f'outbox: step {step} refused ({why.get(rc, rc)})')

    def cancel(self) -> int | None:
        """Drop every step not published yet; return the last step published (None: none)."""
        if not self._h:
            return None
        last = ctypes.c_int64()
        return int(last.value) if self._lib.ob_cancel(self._h, ctypes.byref(last)) else None

    def drain(self) -> list[tuple[int, int]]:
        """Return the (step, wall ns) published since the last call, in order."""
        out = []
        while self._h:
            n = self._lib.ob_drain(self._h, self._drain_buf, _DRAIN_MAX)
            v = self._drain_buf[:2 * n]
            out += list(zip(v[0::2], v[1::2]))
            if n < _DRAIN_MAX:
                break
        return out

    @property
    def pending(self) -> int:
        """Return the steps queued and not published yet."""
        return self._lib.ob_pending(self._h) if self._h else 0

    @property
    def errors(self) -> int:
        """Return the count of rcl publish calls that failed."""
        return self._lib.ob_errors(self._h) if self._h else 0

    def close(self) -> None:
        """Stop the thread (idempotent); steps not published are dropped."""
        if self._h:
            self._lib.ob_destroy(self._h)
            self._h = None

    def __del__(self):
        self.close()


def open_outbox(capacity: int = 64) -> tuple[Outbox | None, str]:
    """Return (an Outbox publishing through rcl, '') or (None, the reason it cannot)."""
    try:
        return Outbox(capacity), ''
    except OSError as exc:
        return None, str(exc)
