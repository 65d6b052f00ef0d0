"""Compiled block stepper: ``n`` coupled steps with one held wrench in one C call.

:meth:`Stepper.advance <.stepper.Stepper.advance>` asks :func:`block_stepper` for a callable
``(state, wrench, n) -> State``. It is backed by ``_blockstep.c`` (plain C99, no Python
headers), built by setuptools as the extension ``hydroelastic_ros.core._blockstep`` next to
this file and loaded with :mod:`ctypes`. The C code is a transcription of
:meth:`Stepper.step <.stepper.Stepper.step>`: the modal loads and the increment-form ZOH of
:class:`.zoh.ModalZOH`, then :func:`.rigid.rk4_step` expression by expression. The rigid
part is bit-identical to the Python floats; the modal dot products are summed in a fixed
order that may differ from numpy's BLAS by rounding (agreement ≤ 1e-12 relative over long
runs). Results are deterministic: the same inputs give bit-identical outputs.

:func:`block_stepper` returns None (the Python loop runs) when the library is missing or
``HYDROELASTIC_PURE_PYTHON`` is set to a true value (``1``, ``true``, ``yes``, ``on``).

Core layer: numpy and ctypes only.
"""
from __future__ import annotations

import ctypes
import dataclasses
import glob
import importlib.machinery
import os
import threading

import numpy as np

__all__ = ['ENV_DISABLE', 'library_path', 'load_library', 'disabled', 'available',
           'block_stepper', 'BlockStepper', 'advance_record', 'record_rows']

ENV_DISABLE = 'HYDROELASTIC_PURE_PYTHON'
_ABI = 1      # of hydro_block_step / hydro_block_run (hydro_block_record is optional)
_NAME = '_blockstep'
# offsets in the coefficient vector (see _blockstep.c)
_C_MODAL = 122
_F_DL, _F_DQ, _F_RESTORE, _F_MODAL_GRAVITY = 1, 2, 4, 8

_lock = threading.Lock()
_lib = None
_lib_error: str | None = None


def library_path() -> str | None:
    """Path of the compiled ``_blockstep`` shared object next to this file, or None."""
    here = os.path.dirname(os.path.abspath(__file__))
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        cand = os.path.join(here, _NAME + suffix)
        if os.path.isfile(cand):
            return cand
    for pattern in (_NAME + '*.so', _NAME + '*.pyd', _NAME + '*.dylib', _NAME + '*.dll'):
        found = sorted(glob.glob(os.path.join(here, pattern)))
        if found:
            return found[0]
    return None


def load_library():
    """The loaded :class:`ctypes.CDLL` (cached), or None if missing or unloadable."""
    global _lib, _lib_error
    with _lock:
        if _lib is not None or _lib_error is not None:
            return _lib
        path = library_path()
        if path is None:
            _lib_error = 'compiled _blockstep library not found next to fast.py'
            return None
        try:
            lib = ctypes.CDLL(path)
            if lib.hydro_blockstep_abi() != _ABI:
                raise OSError(f'ABI {lib.hydro_blockstep_abi()} != {_ABI}')
            fn = lib.hydro_block_step
        except (OSError, AttributeError) as exc:
            _lib_error = f'{path}: {exc}'
            return None
        vp = ctypes.c_void_p
        fn.argtypes = [ctypes.c_longlong, ctypes.c_int, ctypes.c_int, vp, vp, vp, vp, vp, vp,
                       vp]
        fn.restype = ctypes.c_longlong
        run = lib.hydro_block_run
        run.argtypes = [vp, ctypes.c_longlong]
        run.restype = ctypes.c_longlong
        rec = getattr(lib, 'hydro_block_record', None)   # absent from an older build
        if rec is not None:
            rec.argtypes = [vp, vp]
            rec.restype = ctypes.c_longlong
        _lib = lib
        return lib


def disabled() -> bool:
    """True when ``HYDROELASTIC_PURE_PYTHON`` asks for the pure-Python stepper."""
    return os.environ.get(ENV_DISABLE, '').strip().lower() in ('1', 'true', 'yes', 'on')


def available() -> bool:
    """True when the compiled stepper can be used (library loaded and not disabled)."""
    return not disabled() and load_library() is not None


def block_stepper(stepper):
    """``(state, wrench, n) -> State`` advancing ``stepper`` in C, or None (use Python)."""
    if disabled():
        return None
    lib = load_library()
    if lib is None:
        return None
    return BlockStepper(stepper, lib.hydro_block_run, getattr(lib, 'hydro_block_record', None))


class _Block(ctypes.Structure):
    """``hydro_block`` of _blockstep.c."""

    _fields_ = [('k', ctypes.c_longlong), ('flags', ctypes.c_longlong),
                ('coef', ctypes.c_void_p), ('wrench', ctypes.c_void_p),
                ('p', ctypes.c_void_p), ('q', ctypes.c_void_p), ('nu', ctypes.c_void_p),
                ('eta', ctypes.c_void_p), ('eta_dot', ctypes.c_void_p)]


class _RecordArgs(ctypes.Structure):
    """``hydro_record_args`` of _blockstep.c."""

    _fields_ = [('n', ctypes.c_longlong), ('first', ctypes.c_longlong),
                ('stride', ctypes.c_longlong), ('rec', ctypes.c_void_p)]


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64))


class BlockStepper:
    """Coefficients of one :class:`~.stepper.Stepper` packed once for the C stepper.

    Calling it is equivalent to ``n`` calls of ``stepper.step`` (see the module docstring);
    it raises the ``ValueError`` of :func:`.rigid.rk4_step` for a zero or non-finite
    quaternion at the start of a step. Safe to call from several threads (calls on one
    instance are serialised).
    """

    def __init__(self, stepper, fn, record_fn=None):
        from .stepper import State     # local: stepper imports this module lazily
        names = tuple(f.name for f in dataclasses.fields(State))
        if names != ('step', 'p', 'q', 'nu', 'eta', 'eta_dot'):
            raise RuntimeError(f'fast.py: State fields changed to {names}; update the '
                               f'positional construction in BlockStepper.__call__')
        self._State = State
        self._fn = fn
        self._rec_fn = record_fn
        rigid = stepper.rigid
        M, Mi, Dl, dq, W, B, rb = rigid._fast
        zoh = stepper.zoh
        k = int(stepper.n_modes)
        g = float(stepper.config.gravity_mps2)
        flags = 0
        if Dl is not None:
            flags |= _F_DL
        if dq is not None:
            flags |= _F_DQ
        if W != 0.0 or B != 0.0:
            flags |= _F_RESTORE
        if g > 0:
            flags |= _F_MODAL_GRAVITY
        head = np.zeros(_C_MODAL)
        head[0] = float(stepper.dt)
        head[1] = g
        head[2] = W
        head[3] = B
        head[4:7] = rb
        head[7] = float(stepper._rt[0])
        head[8:44] = M
        head[44:80] = Mi
        if Dl is not None:
            head[80:116] = Dl
        if dq is not None:
            head[116:122] = dq
        parts = [head, _f64(stepper.psi_thrust).reshape(k * 6),
                 _f64(stepper.psi_gravity).reshape(k * 3)]
        parts += [_f64(a).reshape(k) for a in (zoh._d11, zoh._p12, zoh._g1, zoh._p21,
                                                zoh._d22, zoh._g2)]
        self.coef = np.ascontiguousarray(np.concatenate(parts))
        self.coef.setflags(write=False)
        self.k = k
        self.flags = flags
        # work buffers with fixed addresses: [p 3, q 4, nu 6, eta k, eta_dot k] and wrench
        self._buf = np.zeros(13 + 2 * k)
        self._w = np.zeros(6)
        base = self._buf.ctypes.data
        item = self._buf.itemsize
        self._block = _Block(k, flags, self.coef.ctypes.data, self._w.ctypes.data, base,
                             base + 3 * item, base + 7 * item, base + 13 * item,
                             base + (13 + k) * item)
        self._ref = ctypes.c_void_p(ctypes.addressof(self._block))
        b = self._buf
        self._views = (b[0:3], b[3:7], b[7:13], b[13:13 + k], b[13 + k:13 + 2 * k])
        self._args = _RecordArgs(0, 0, 1, None)
        self._args_ref = ctypes.c_void_p(ctypes.addressof(self._args))
        self._recbuf = np.zeros((0, 13 + 2 * k))
        self._lock = threading.Lock()
        self._last = None      # buffer behind the views of the last State returned

    def _load(self, state, wrench) -> None:
        """Copy ``state`` and ``wrench`` into the work buffers (caller holds the lock)."""
        w = np.asarray(wrench, dtype=np.float64)
        if w.shape != (6,):
            raise ValueError(f'wrench must have shape (6,), got {w.shape}')
        buf = self._buf
        last = self._last
        p = state.p
        if (p.base is last and state.q.base is last and state.nu.base is last
                and state.eta.base is last and state.eta_dot.base is last
                and last is not None):
            # state returned by this stepper (the usual chain): one copy in
            buf[...] = last
        else:
            vp, vq, vnu, veta, vetad = self._views
            vp[...] = p
            vq[...] = state.q
            vnu[...] = state.nu
            veta[...] = state.eta
            vetad[...] = state.eta_dot
        self._w[...] = w

    def _state(self, state, out, n):
        k = self.k
        # positional: State(step, p, q, nu, eta, eta_dot) as views of one fresh buffer
        return self._State(state.step + n, out[0:3], out[3:7], out[7:13], out[13:13 + k],
                           out[13 + k:])

    def __call__(self, state, wrench, n):
        n = int(n)
        if n <= 0:
            return state
        buf = self._buf
        with self._lock:
            self._load(state, wrench)
            done = self._fn(self._ref, n)
            out = buf.copy()
            if done == n:
                self._last = out
        if done != n:
            raise ValueError(f'q must be a non-zero finite quaternion [x, y, z, w], got '
                             f'{out[3:7].tolist()}')
        return self._state(state, out, n)

    @property
    def can_record(self) -> bool:
        return self._rec_fn is not None

    def record(self, state, wrench, n, first, stride):
        """``(State after n steps, rows)``: as ``self(state, wrench, n)``, and ``rows`` (m,
        13 + 2k) holds [p, q, nu, eta, eta_dot] of the states at steps ``first``,
        ``first + stride``, ... < n after ``state`` (see :func:`record_rows`), in one C call.
        Raises the ValueError of ``__call__`` for an invalid quaternion."""
        n, first, stride = int(n), int(first), int(stride)
        if stride < 1:
            raise ValueError(f'stride must be >= 1, got {stride}')
        first = max(first, 0)
        m = record_rows(n, first, stride)
        if n <= 0:
            return state, np.empty((0, 13 + 2 * self.k))
        if self._rec_fn is None:
            raise RuntimeError('the compiled library has no hydro_block_record (rebuild it)')
        buf = self._buf
        args = self._args
        with self._lock:
            if self._recbuf.shape[0] < m:
                self._recbuf = np.zeros((max(m, 2 * self._recbuf.shape[0], 64), 13 + 2 * self.k))
                args.rec = self._recbuf.__array_interface__['data'][0]
            self._load(state, wrench)
            args.n, args.first, args.stride = n, first, stride
            done = self._rec_fn(self._ref, self._args_ref)
            out = buf.copy()
            rows = self._recbuf[:m].copy()
            if done == n:
                self._last = out
        if done != n:
            raise ValueError(f'q must be a non-zero finite quaternion [x, y, z, w], got '
                             f'{out[3:7].tolist()}')
        return self._state(state, out, n), rows


def record_rows(n: int, first: int, stride: int) -> int:
    """Number of recorded states j = first, first + stride, ... < n."""
    first = max(int(first), 0)
    return max(0, -(-(int(n) - first) // int(stride))) if n > first else 0


def _pack(state) -> np.ndarray:
    return np.concatenate([state.p, state.q, state.nu, state.eta, state.eta_dot])


def advance_record(stepper, state, wrench, n, first, stride):
    """``(State after n steps, rows)`` with one held ``wrench``; ``rows[i]`` is [p, q, nu,
    eta, eta_dot] of the state at step ``first + i*stride`` after ``state`` (those < n).
    Compiled when available (:class:`BlockStepper`), else ``stepper.advance`` in sub-blocks
    (the same numbers: block splits do not change the result)."""
    n, first, stride = int(n), max(int(first), 0), int(stride)
    if stride < 1:
        raise ValueError(f'stride must be >= 1, got {stride}')
    fastp = getattr(stepper, '_fast', None)
    if isinstance(fastp, BlockStepper) and fastp.can_record:
        return fastp.record(state, wrench, n, first, stride)
    rows = []
    j, nxt = 0, first
    while j < n:
        if j == nxt:
            rows.append(_pack(state))
            nxt += stride
        to = min(nxt, n)
        state = stepper.advance(state, wrench, to - j)
        j = to
    k = int(stepper.n_modes)
    return state, (np.array(rows).reshape(len(rows), 13 + 2 * k))
