"""
Compiled block stepper: ``n`` coupled steps with one held wrench in one C call.

:meth:`Stepper.advance <.stepper.Stepper.advance>` asks :func:`block_stepper` for a callable
``(state, wrench, n) -> State``. It is backed by ``_blockstep.c`` (plain C99, no Python
headers), built by setuptools as the extension ``hydroelastic_ros.core.dynamics._blockstep`` next
to this file and loaded with :mod:`ctypes`. The C code is a transcription of
:meth:`Stepper.step <.stepper.Stepper.step>`: the modal loads and the increment-form ZOH of
:class:`.zoh.ModalZOH`, then :func:`.rigid.rkmk4_step` expression by expression. The rigid
part is bit-identical to the Python floats; the modal dot products are summed in a fixed
order that may differ from numpy's BLAS by rounding (agreement ≤ 1e-12 relative over long
runs). Results are deterministic: the same inputs give bit-identical outputs.

The coefficient vector and the argument structs are declared once, in :mod:`.block_layout`
(which also generates the C header). At load time the values the library was compiled with
(``hydro_layout``) are compared with that declaration; on any difference the library is
refused with a logged warning that names the first differing entries
(:func:`unavailable_reason`), and the Python stepper runs.

:func:`block_stepper` returns None (the Python loop runs) when the library is missing or
refused, or ``HYDROELASTIC_PURE_PYTHON`` is set to a true value (``1``, ``true``, ``yes``,
``on``).

Core layer: numpy and ctypes only.
"""
from __future__ import annotations

import ctypes
import glob
import importlib.machinery
import logging
import math
import os
import threading

import numpy as np

from .block_layout import ctypes_struct, LAYOUT, layout_values
from .state import row_layout, State

__all__ = ['ENV_DISABLE', 'LayoutError', 'library_path', 'load_library', 'check_layout',
           'unavailable_reason', 'disabled', 'available', 'block_stepper', 'BlockStepper',
           'OwnBlock', 'advance_record', 'record_rows']

ENV_DISABLE = 'HYDROELASTIC_PURE_PYTHON'
_NAME = '_blockstep'
_log = logging.getLogger(__name__)

_lock = threading.Lock()
_lib = None
_lib_error: str | None = None

_Block = ctypes_struct('hydro_block')
_RecordArgs = ctypes_struct('hydro_record_args')
_OpsArgs = ctypes_struct('hydro_ops_args')
_ForcesArgs = ctypes_struct('hydro_forces_args')
_OutputsArgs = ctypes_struct('hydro_outputs_args')
_TickArgs = ctypes_struct('hydro_tick_args')


class LayoutError(RuntimeError):
    """The compiled library was built for another layout than :mod:`.block_layout` declares."""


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


def check_layout(lib, expected: list[tuple[str, str, int]] | None = None,
                 symbol: str = 'hydro_layout') -> None:
    """
    Raise :class:`LayoutError` unless ``lib`` was compiled with the declared layout.

    ``expected`` defaults to :func:`.block_layout.layout_values`; the library's ``symbol``
    (``hydro_layout`` of ``_blockstep``, ``native_layout`` of the live node's native loop)
    reports the sizes, field offsets, coefficient offsets, flag bits and codes the C
    compiler saw and the hashes of the header it included, and every one must equal the
    Python value.
    """
    expected = layout_values() if expected is None else expected
    fn = getattr(lib, symbol, None)
    if fn is None:
        raise LayoutError(f'the library exports no {symbol} (built before the layout '
                          'check): rebuild it')
    fn.argtypes = [ctypes.c_void_p, ctypes.c_longlong]
    fn.restype = ctypes.c_longlong
    buf = (ctypes.c_longlong * len(expected))()
    count = fn(ctypes.addressof(buf), len(expected))
    if count != len(expected):
        raise LayoutError(f'the library reports {count} layout values, the declaration has '
                          f'{len(expected)}: rebuild it')
    bad = [f'{name} = {got} (declared {want})' for (name, _, want), got in zip(expected, buf)
           if got != want]
    if bad:
        more = f' and {len(bad) - 3} more' if len(bad) > 3 else ''
        raise LayoutError('layout mismatch: ' + '; '.join(bad[:3]) + more + ': rebuild it')


def load_library():
    """Load the :class:`ctypes.CDLL` (cached); None if missing, unloadable or refused."""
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
            check_layout(lib)
            run = lib.hydro_block_run
            rec = lib.hydro_block_record
            ops = lib.hydro_block_ops
            forces = lib.hydro_point_forces
            outs = lib.hydro_outputs
            tick = lib.hydro_block_tick
        except (OSError, AttributeError, LayoutError) as exc:
            _lib_error = f'{path}: {exc}'
            _log.warning('compiled stepper not used, the Python stepper runs instead: %s',
                         _lib_error)
            return None
        vp = ctypes.c_void_p
        run.argtypes = [vp, ctypes.c_longlong]
        run.restype = ctypes.c_longlong
        rec.argtypes = [vp, vp]
        rec.restype = ctypes.c_longlong
        ops.argtypes = [vp, vp]
        ops.restype = ctypes.c_longlong
        forces.argtypes = [vp, vp]
        forces.restype = ctypes.c_longlong
        outs.argtypes = [vp, vp]
        outs.restype = ctypes.c_longlong
        tick.argtypes = [vp, vp]
        tick.restype = ctypes.c_longlong
        _lib = lib
        return lib


def unavailable_reason() -> str | None:
    """Why the compiled stepper is not used (None when it is, or was not yet looked for)."""
    if disabled():
        return f'{ENV_DISABLE} is set'
    return _lib_error


def disabled() -> bool:
    """Tell whether ``HYDROELASTIC_PURE_PYTHON`` asks for the pure-Python stepper."""
    return os.environ.get(ENV_DISABLE, '').strip().lower() in ('1', 'true', 'yes', 'on')


def available() -> bool:
    """Tell whether the compiled stepper can be used (library loaded and not disabled)."""
    return not disabled() and load_library() is not None


def block_stepper(stepper):
    """``(state, wrench, n) -> State`` advancing ``stepper`` in C, or None (use Python)."""
    if disabled():
        return None
    lib = load_library()
    if lib is None:
        return None
    return BlockStepper(stepper, lib.hydro_block_run, lib.hydro_block_record,
                        lib.hydro_block_ops, lib.hydro_point_forces, lib.hydro_outputs,
                        lib.hydro_block_tick)


def _field_addresses(row: np.ndarray, layout) -> list[int]:
    """Return the addresses of p, q, nu, eta and eta_dot in the state row ``row``."""
    base, item = row.ctypes.data, row.itemsize
    return [base + getattr(layout, f).start * item for f in ('p', 'q', 'nu', 'eta', 'eta_dot')]


class BlockStepper:
    """
    Coefficients of one :class:`~.stepper.Stepper` packed once for the C stepper.

    Calling it is equivalent to ``n`` calls of ``stepper.step`` (see the module docstring);
    like it, it never fails on the numbers (an invalid or diverged state gives non-finite
    values). Safe to call from several threads (calls on one instance are serialised).
    The packing is :meth:`.block_layout.CoefficientLayout.pack`.
    """

    def __init__(self, stepper, fn, record_fn, ops_fn, forces_fn, outputs_fn, tick_fn) -> None:
        self._fn = fn
        self._rec_fn = record_fn
        self._ops_fn = ops_fn
        self._forces_fn = forces_fn
        self._outputs_fn = outputs_fn
        self._tick_fn = tick_fn
        # the outputs of the last state a call returned: (state, wrench as a tuple, gen, tip)
        self._tick_out: tuple | None = None
        # (no divergence bounds: a call steps on whatever the numbers, as Stepper.advance)
        self._tick_args = _TickArgs(0, None, None, None, math.inf, None)
        self._tick_ref = ctypes.c_void_p(ctypes.addressof(self._tick_args))
        self.coef, self.flags = LAYOUT.pack(stepper)
        k = int(stepper.n_modes)
        self.k = k
        self.layout = lay = row_layout(k)
        width = lay.width
        # work buffers with fixed addresses: a state row (RowLayout) and the wrench
        self._buf = np.zeros(width)
        self._w = np.zeros(6)
        # vehicle loads: the current (world, read from stepper.config at every call) and the
        # work arrays of the load points (elastic velocity, step-start forces), the k
        # generalized forces of the loads and the 3m strip forces of the later stages
        self._stepper = stepper
        loads = getattr(stepper, 'loads', None)
        self._vc = np.zeros(3)
        self._work = np.zeros(2 * loads.n_rows + k + 3 * loads.m if loads is not None
                              else 1)
        self._block = _Block(k, self.flags, self.coef.ctypes.data, self._w.ctypes.data,
                             *_field_addresses(self._buf, lay),
                             loads.m if loads is not None else 0,
                             loads.n_fins if loads is not None else 0,
                             self._vc.ctypes.data, self._work.ctypes.data)
        self._ref = ctypes.c_void_p(ctypes.addressof(self._block))
        b = self._buf
        self._views = (b[lay.p], b[lay.q], b[lay.nu], b[lay.eta], b[lay.eta_dot])
        self._args = _RecordArgs(0, 0, 1, None)
        self._args_ref = ctypes.c_void_p(ctypes.addressof(self._args))
        self._recbuf = np.zeros((0, width))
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
        self._vc[...] = self._stepper.config.current_velocity

    def _state(self, state, out, n):
        return self.layout.state(out, state.step + n)

    def __call__(self, state: State, wrench, n: int) -> State:
        """
        Return the state after ``n`` steps with ``wrench`` held (``state`` itself if n <= 0).

        In the same C call, the outputs of the state returned with ``wrench`` held
        (:meth:`outputs_of` gives them, :meth:`output_loads` bit for bit).
        """
        n = int(n)
        if n <= 0:
            return state
        out = np.empty(self._buf.size)
        res = np.empty(self.k + 3)
        a = self._tick_args
        with self._lock:
            self._load(state, wrench)
            a.n = n
            a.rows = self._stepper.output_matrix.ctypes.data
            a.state = out.ctypes.data
            a.out = res.ctypes.data
            self._tick_fn(self._ref, self._tick_ref)
            self._last = out
            new = self._state(state, out, n)
            self._tick_out = (new, tuple(self._w.tolist()), res[:self.k], res[self.k:])
        return new

    def outputs_of(self, state: State, wrench) -> tuple[np.ndarray, np.ndarray] | None:
        """
        (generalized force, tip deflection) of ``state`` computed with the step that gave it.

        Only for the state the last call returned, with the same wrench held (None
        otherwise); the numbers of :meth:`output_loads` for that row, bit for bit.
        """
        last = self._tick_out
        if last is None or last[0] is not state:
            return None
        if last[1] != tuple(wrench.tolist() if hasattr(wrench, 'tolist') else wrench):
            return None
        return last[2], last[3]

    def output_loads(self, q, eta, wrench) -> tuple[np.ndarray, np.ndarray]:
        """
        Generalized force (m, k) and tip deflection (m, 3) of m states, in C.

        ``q`` (m, 4), ``eta`` (m, k), ``wrench`` (m, 6): :meth:`Stepper.output_loads
        <.stepper.Stepper.output_loads>` with every dot product summed left to right, so a
        row gives the same bits alone or among many, and as the outputs of a step.
        """
        q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, 4)
        m, k = q.shape[0], self.k
        eta = np.ascontiguousarray(eta, dtype=np.float64).reshape(m, k)
        W = np.ascontiguousarray(wrench, dtype=np.float64).reshape(m, 6)
        out = np.empty((m, k + 3))
        args = _OutputsArgs(m, q.ctypes.data, eta.ctypes.data, W.ctypes.data,
                            self._stepper.output_matrix.ctypes.data, out.ctypes.data)
        self._outputs_fn(self._ref, ctypes.byref(args))
        return out[:, :k], out[:, k:]

    @property
    def has_outputs(self) -> bool:
        """Tell whether :meth:`output_loads` is available in this library."""
        return self._outputs_fn is not None and self._tick_fn is not None

    def record(self, state: State, wrench, n: int, first: int, stride: int
               ) -> tuple[State, np.ndarray]:
        """
        Advance as ``self(state, wrench, n)`` and record the states on the way.

        Returns ``(State after n steps, rows)``; ``rows`` (m, 13 + 2k) holds the state rows
        (:class:`~.state.RowLayout`) of the states at steps ``first``, ``first + stride``,
        ... < n after ``state`` (see :func:`record_rows`), in one C call.
        """
        n, first, stride = int(n), int(first), int(stride)
        if stride < 1:
            raise ValueError(f'stride must be >= 1, got {stride}')
        if first < 0:
            first = 0
        m = -(-(n - first) // stride) if n > first else 0      # record_rows(n, first, stride)
        if n <= 0:
            return state, np.empty((0, self.layout.width))
        args = self._args
        with self._lock:
            if self._recbuf.shape[0] < m:
                self._recbuf = np.zeros((max(m, 2 * self._recbuf.shape[0], 64),
                                         self.layout.width))
                args.rec = self._recbuf.__array_interface__['data'][0]
            self._load(state, wrench)
            args.n, args.first, args.stride = n, first, stride
            self._rec_fn(self._ref, self._args_ref)
            out = self._buf.copy()
            rows = self._recbuf[:m].copy()
            self._last = out
        return self._state(state, out, n), rows

    def run_ops(self, state: State, ns, firsts, stride: int, wrenches, outs) -> int:
        """
        Run stretches back to back from ``state`` in one C call (the GIL released throughout).

        Stretch i holds ``wrenches[i]`` for ``ns[i]`` steps, like :meth:`record` with
        ``(ns[i], firsts[i], stride)``: its recorded rows go into the first rows of
        ``outs[i]``, a C-contiguous float64 array of ``record_rows(ns[i], firsts[i],
        stride) + 1`` rows, and the state after it into the last row. Returns the number of
        stretches completed with finite numbers (``len(ns)`` when all are; the call stops
        after the first that is not).
        """
        n_ops = len(ns)
        if self._ops_fn is None:
            raise RuntimeError('the compiled library has no hydro_block_ops')
        if not (len(firsts) == len(wrenches) == len(outs) == n_ops) or int(stride) < 1:
            raise ValueError('run_ops: ns, firsts, wrenches and outs must have one entry per '
                             'stretch, and stride must be >= 1')
        if n_ops == 0:
            return 0
        width = self.layout.width
        n_arr = np.array(ns, dtype=np.int64)
        f_arr = np.array(firsts, dtype=np.int64)
        if (n_arr < 1).any() or (f_arr < 0).any():
            raise ValueError('run_ops: every stretch needs n >= 1 step and first >= 0')
        W = np.ascontiguousarray(np.array(wrenches, dtype=np.float64).reshape(n_ops, 6))
        for o, n, f in zip(outs, ns, firsts):
            if (o.dtype != np.float64 or not o.flags.c_contiguous or not o.flags.writeable
                    or o.shape != (record_rows(n, f, stride) + 1, width)):
                raise ValueError('run_ops: an output buffer has the wrong shape or layout')
        ptrs = np.array([o.__array_interface__['data'][0] for o in outs], dtype=np.uintp)
        args = _OpsArgs(n_ops, n_arr.ctypes.data, f_arr.ctypes.data, int(stride),
                        W.ctypes.data, ptrs.ctypes.data)
        with self._lock:
            self._load(state, W[0])
            done = int(self._ops_fn(self._ref, ctypes.byref(args)))
            self._last = None
        return done

    @property
    def has_point_forces(self) -> bool:
        """Tell whether :meth:`point_forces` is available (the stepper has vehicle loads)."""
        return self._forces_fn is not None and bool(self.flags & LAYOUT.flag['HYDRO'])

    def point_forces(self, q, nu, eta_dot, current) -> np.ndarray:
        """
        Load-point forces (m, n_rows) of m states, in C: ``VehicleLoads.point_forces``.

        ``q`` (m, 4), ``nu`` (m, 6), ``eta_dot`` (m, k), ``current`` the world current
        (3,). The forces the compiled stepper applies at the first stage of a step from each
        state (each elastic velocity summed left to right over its row's span).
        """
        if not self.has_point_forces:
            raise RuntimeError('the compiled stepper has no vehicle loads to evaluate')
        q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
        m, lay = q.shape[0], self.layout
        st = np.zeros((m, lay.width))
        st[:, lay.q] = q
        st[:, lay.nu] = np.asarray(nu, dtype=np.float64).reshape(m, 6)
        st[:, lay.eta_dot] = np.asarray(eta_dot, dtype=np.float64).reshape(m, lay.k)
        n_rows = self._stepper.loads.n_rows
        out = np.empty((m, n_rows))
        args = _ForcesArgs(m, st.ctypes.data, out.ctypes.data)
        with self._lock:
            self._vc[...] = current
            self._forces_fn(self._ref, ctypes.byref(args))
        return out


class OwnBlock:
    """
    A ``hydro_block`` of its own buffers on the coefficients of a :class:`BlockStepper`.

    For a second caller of the C stepper that must not share the first one's work buffers:
    the live node's native stepping thread (ros/native_step.py) steps it in place, with
    ``hydro_block_tick`` (:attr:`tick_address`), while the stepper itself stays free. The same
    coefficients and flags give the same bits.
    """

    def __init__(self, bs: BlockStepper) -> None:
        self.k = k = bs.k
        self.layout = bs.layout
        self.coef = bs.coef
        self.buf = np.zeros(self.layout.width)
        self.w = np.zeros(6)
        self.vc = np.zeros(3)
        self.work = np.zeros(bs._work.size)
        b0 = bs._block
        self.block = _Block(k, bs.flags, self.coef.ctypes.data, self.w.ctypes.data,
                            *_field_addresses(self.buf, self.layout), b0.n_strips, b0.n_fins,
                            self.vc.ctypes.data, self.work.ctypes.data)
        self.address = ctypes.addressof(self.block)
        self.tick_address = ctypes.cast(bs._tick_fn, ctypes.c_void_p).value

    def load(self, state: State, wrench, current) -> None:
        """Put ``state``, the held ``wrench`` and the world ``current`` into the buffers."""
        self.layout.store(self.buf, state)
        self.w[...] = np.asarray(wrench, dtype=np.float64)
        self.vc[...] = current

    def state(self, step: int) -> State:
        """Return the state in the buffers as a :class:`State` of its own arrays at ``step``."""
        return self.layout.state(self.buf.copy(), int(step))


def record_rows(n: int, first: int, stride: int) -> int:
    """Count the recorded states j = first, first + stride, ... < n."""
    first = max(int(first), 0)
    return max(0, -(-(int(n) - first) // int(stride))) if n > first else 0


def advance_record(stepper, state: State, wrench, n: int, first: int, stride: int
                   ) -> tuple[State, np.ndarray]:
    """
    Advance ``n`` steps with one held ``wrench`` and record states on the way.

    Returns ``(State after n steps, rows)``; ``rows[i]`` is [p, q, nu, eta, eta_dot] of the
    state at step ``first + i*stride`` after ``state`` (those < n). Compiled when available
    (:class:`BlockStepper`), else ``stepper.advance`` in sub-blocks (the same numbers:
    block splits do not change the result).
    """
    n, first, stride = int(n), max(int(first), 0), int(stride)
    if stride < 1:
        raise ValueError(f'stride must be >= 1, got {stride}')
    fastp = stepper.compiled
    if isinstance(fastp, BlockStepper):
        return fastp.record(state, wrench, n, first, stride)
    rows = []
    lay = row_layout(stepper.n_modes)
    j, nxt = 0, first
    while j < n:
        if j == nxt:
            rows.append(lay.pack(state))
            nxt += stride
        to = min(nxt, n)
        state = stepper.advance(state, wrench, to - j)
        j = to
    return state, np.array(rows).reshape(len(rows), lay.width)
