"""
The C-visible layout of the compiled block stepper, declared once.

Everything that ``_blockstep.c`` and :mod:`.fast` must agree on is declared here and only
here:

* the coefficient vector: a head of scalars and matrices at fixed offsets, then per-mode
  arrays at offsets that are multiples of the number of modes k (:data:`HEAD`,
  :data:`PER_MODE`), packed by :meth:`CoefficientLayout.pack`;
* the flag bits (:data:`FLAGS`);
* the argument structs of the stepper (``hydro_block``, ``hydro_record_args``,
  ``hydro_ops_args``, ``hydro_forces_args``, ``hydro_outputs_args``, ``hydro_tick_args``)
  and of the live node's native loop (``hydro_arm_args``, ``hydro_loop_status``:
  ``ros/_native_loop.c``) (:data:`STRUCTS`), from which the :mod:`ctypes` classes are built;
* the command-policy constants the native loop applies, and its timeout test
  (:data:`COMMAND_CODES`, ``HYDRO_CMD_TIMEOUT_TOL`` and ``hydro_cmd_timed_out``, from
  :mod:`.commands`).

The C side includes ``_blockstep_layout.h``, generated from this declaration by
:func:`c_header` (``python -m hydroelastic_ros.core.dynamics.block_layout`` rewrites it; a test
fails when the file and the declaration differ). Each compiled library also exports the values it
was built with (``hydro_layout`` in ``_blockstep``, ``native_layout`` in ``_native_loop``:
sizes, field offsets, coefficient offsets, flags and command codes, then a CRC-32 of the
names and one of the header's text, in the order of :func:`layout_values`);
:func:`.fast.check_layout` refuses a library whose values differ from the ones computed
here, and the Python stepper (or the Python loop) runs instead. A stale or mismatched build
is thus an error message, never a silent misreading of memory.

Core layer: numpy and ctypes only.
"""
from __future__ import annotations

import ctypes
import os
import sys
import zlib

import numpy as np

from .commands import COMMAND_STATUSES, TIMEOUT_TOLERANCE_S

__all__ = ['HEAD', 'PER_MODE', 'PER_STRIP', 'PER_FIN', 'FLAGS', 'STRUCTS', 'COMMAND_CODES',
           'CoefficientLayout', 'LAYOUT',
           'ctypes_struct', 'layout_values', 'c_header', 'HEADER_NAME', 'header_path']

# (name, number of doubles), in order; offsets follow from the sizes
HEAD: tuple[tuple[str, int], ...] = (
    ('DT', 1),       # step (s)
    ('G', 1),        # gravity of the modal loads (m/s^2), 0 = none
    ('W', 1),        # weight m g (N)
    ('B', 1),        # buoyancy rho V g (N)
    ('RB', 3),       # centre of buoyancy (m, body frame)
    ('XT', 1),       # thrust point x (m, body frame)
    ('M', 36),       # M_RB + M_A, row-major
    ('MI', 36),      # its inverse
    ('DL', 36),      # linear damping D_l
    ('DQ', 6),       # quadratic damping d
    ('RG', 3),       # centre of gravity (m, body frame)
    ('ZA', 1),       # z of the hull axis (m, body frame), vehicle loads
    ('XH', 1),       # hull-lift station x (m)
    ('KH', 1),       # hull lift 1/2 rho C_L A (kg/m)
)
# (name, doubles per mode), in order, after the head: an array of k * width doubles each
PER_MODE: tuple[tuple[str, int], ...] = (
    ('PSI_THRUST', 6),   # psi_thrust (k x 6, row-major)
    ('PSI_GRAVITY', 3),  # psi_gravity (k x 3)
    ('D11', 1), ('P12', 1), ('G1', 1), ('P21', 1), ('D22', 1), ('G2', 1),   # ModalZOH
)
# vehicle loads (flag HYDRO), after the per-mode arrays: per-strip arrays of m doubles each
# (m = hydro_block.n_strips), at offsets that are multiples of m ...
PER_STRIP: tuple[tuple[str, int], ...] = (
    ('SX', 1),       # strip centre x (m)
    ('KC', 1),       # cross flow 1/2 rho C_dc D l (kg/m)
    ('KA', 1),       # axial drag share of 1/2 rho C_d A_ref (kg/m)
)
# ... then one row of FIN_STRIDE doubles per fin (n_fins = hydro_block.n_fins) ...
PER_FIN: tuple[tuple[str, int], ...] = (
    ('FX', 1), ('NY', 1), ('NZ', 1),   # station x (m), fin normal (0, n_y, n_z)
    ('KF', 1),                         # 1/2 rho A (kg/m)
    ('SLOPE', 1), ('STALL', 1),        # lift-curve slope (1/rad), stall angle (rad)
    ('CD0', 1), ('IND', 1),            # zero-lift drag, 1 / (pi e AR)
)
# ... then the modal interpolation rows of the load points, (3m + 3 + 3 n_fins) x k
# row-major (VehicleLoads.rows: strip u, strip v, strip w, hull lift u v w, fins u v w),
# then per row the span [lo, hi) of its non-zero entries (VehicleLoads.row_span), two
# doubles holding integers.
# flag bits of hydro_block.flags
FLAGS: tuple[tuple[str, int], ...] = (
    ('DL', 1),             # linear damping present
    ('DQ', 2),             # quadratic damping present
    ('RESTORE', 4),        # rigid restoring (W != 0 or B != 0)
    ('MODAL_GRAVITY', 8),  # modal gravity and buoyancy loads (g > 0)
    ('RG', 16),            # weight off the origin (r_g != 0)
    ('HYDRO', 32),         # vehicle loads on the strips (core/loads/vehicle_loads.py)
)
# C types of the struct fields: (C declaration, ctypes type)
_CTYPES = {'i64': ('long long', ctypes.c_longlong),
           'f64': ('double', ctypes.c_double),
           'in': ('const double *', ctypes.c_void_p),
           'inout': ('double *', ctypes.c_void_p),
           'in_i64': ('const long long *', ctypes.c_void_p),
           'out_ptrs': ('double *const *', ctypes.c_void_p),
           'in_ptr': ('const void *', ctypes.c_void_p),
           'in_ptrs': ('void *const *', ctypes.c_void_p),
           'in_bytes': ('const unsigned char *const *', ctypes.c_void_p)}
STRUCTS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ('hydro_block', (('k', 'i64'), ('flags', 'i64'), ('coef', 'in'), ('wrench', 'in'),
                     ('p', 'inout'), ('q', 'inout'), ('nu', 'inout'), ('eta', 'inout'),
                     ('eta_dot', 'inout'), ('n_strips', 'i64'), ('n_fins', 'i64'),
                     ('current', 'in'), ('work', 'inout'))),
    ('hydro_record_args', (('n', 'i64'), ('first', 'i64'), ('stride', 'i64'),
                           ('rec', 'inout'))),
    # a sequence of stretches in one call (hydro_block_ops): per stretch i, n[i] steps with
    # the wrench wrenches[6 i:6 i + 6], the states at first[i], first[i] + stride, ... < n[i]
    # recorded into out[i], followed by the state at the stretch's end
    ('hydro_ops_args', (('n_ops', 'i64'), ('n', 'in_i64'), ('first', 'in_i64'),
                        ('stride', 'i64'), ('wrenches', 'in'), ('out', 'out_ptrs'))),
    # the load-point forces of m states (hydro_point_forces): rows of 13 + 2k doubles in,
    # rows of 3 n_strips + 3 + 3 n_fins doubles out
    ('hydro_forces_args', (('m', 'i64'), ('states', 'in'), ('out', 'inout'))),
    # the outputs of m states (hydro_outputs): attitudes (m x 4), modal coordinates (m x k)
    # and wrenches (m x 6) in, rows of k + 3 doubles [generalized force, tip deflection] out;
    # ``rows`` the output matrices [tip_rows (3 x k), tip_resid_thrust (3 x 6),
    # tip_resid_gravity (3 x 3)], row-major
    ('hydro_outputs_args', (('m', 'i64'), ('q', 'in'), ('eta', 'in'), ('wrenches', 'in'),
                            ('rows', 'in'), ('out', 'inout'))),
    # n steps, then the state reached (13 + 2k doubles) into ``state`` and its k + 3 outputs
    # with the held wrench into ``out`` (hydro_block_tick); the state counts as diverged
    # (runner.DivergenceBounds) when (u u + v v) + w w > ``speed_sq_limit`` or |eta_j| >
    # ``eta_limit[j]`` (k doubles; NULL: no modal bound)
    ('hydro_tick_args', (('n', 'i64'), ('rows', 'in'), ('state', 'inout'),
                         ('out', 'inout'), ('speed_sq_limit', 'f64'), ('eta_limit', 'in'))),
    # the live node's native loop (ros/_native_loop.c gen_arm): step the hydro_block
    # ``block`` with hydro_block_tick (``tick``) and its held wrench ``wrench``, the output
    # matrices ``rows`` and the flat row buffer ``flat`` (n_flat doubles: the state of
    # ``width``, then the outputs), from the last step published ``k``, publishing every
    # ``spp`` steps at t0 + step dt (ns), stopping before ``k_limit`` (-1: none), without
    # sleeping if ``fast``, with the divergence bounds of hydro_tick_args
    # (``speed_sq_limit``, ``eta_limit``); then per topic i its rcl publisher, its CDR
    # template of lens[i] bytes, its stamp offsets and nf[i] field triples (byte offset,
    # index into the flat row, count) in ``fields``
    ('hydro_arm_args', (('block', 'in_ptr'), ('tick', 'in_ptr'), ('wrench', 'inout'),
                        ('rows', 'in'), ('flat', 'inout'), ('width', 'i64'),
                        ('n_flat', 'i64'), ('k', 'i64'), ('spp', 'i64'), ('t0', 'i64'),
                        ('dt', 'i64'), ('k_limit', 'i64'), ('fast', 'i64'),
                        ('speed_sq_limit', 'f64'), ('eta_limit', 'in'),
                        ('n_topics', 'i64'), ('pubs', 'in_ptrs'), ('templates', 'in_bytes'),
                        ('lens', 'in_i64'), ('o_sec', 'in_i64'), ('o_nsec', 'in_i64'),
                        ('nf', 'in_i64'), ('fields', 'in_i64'))),
    # what the native loop reports (gen_status): running, stopped by itself, rows not
    # drained, failed publishes, the longest step's work since armed (ns), the step limit;
    # of its command intake: commands taken in all, messages passed on and dropped, rcl
    # errors, on (1) or off
    ('hydro_loop_status', (('armed', 'i64'), ('idle', 'i64'), ('rows', 'i64'),
                           ('errors', 'i64'), ('max_work_ns', 'i64'), ('k_limit', 'i64'),
                           ('taken', 'i64'), ('dropped', 'i64'), ('intake_errors', 'i64'),
                           ('intake', 'i64'))),
)
# the codes of the command statuses in C (core/dynamics/commands.py: the native loop takes only the
# accepted and the clamped ones), HYDRO_CMD_<NAME>
COMMAND_CODES: tuple[tuple[str, int], ...] = tuple(
    (status.upper(), code) for code, status in enumerate(COMMAND_STATUSES))
HEADER_NAME = '_blockstep_layout.h'


def _offsets(fields) -> tuple[dict, dict, int]:
    """Offsets and widths of consecutive ``(name, width)`` fields, and their total size."""
    offset, width, at = {}, {}, 0
    for name, n in fields:
        offset[name], width[name] = at, n
        at += n
    return offset, width, at


class CoefficientLayout:
    """
    Offsets of the coefficient vector of the compiled stepper, and its packing.

    ``offset[name]`` is the index of a head entry (``HEAD``); ``mode_offset[name]`` the
    multiple of k, counted from ``head_size``, at which a per-mode array starts
    (``PER_MODE``); ``flag[name]`` a flag bit (``FLAGS``).
    """

    def __init__(self, head=HEAD, per_mode=PER_MODE, flags=FLAGS, per_strip=PER_STRIP,
                 per_fin=PER_FIN) -> None:
        self.head, self.per_mode, self.flags = tuple(head), tuple(per_mode), tuple(flags)
        self.per_strip, self.per_fin = tuple(per_strip), tuple(per_fin)
        self.strip_offset, _, self.per_strip_size = _offsets(self.per_strip)
        self.fin_offset, _, self.fin_stride = _offsets(self.per_fin)
        self.offset, self.width, self.head_size = _offsets(self.head)
        self.mode_offset, self.mode_width, self.per_mode_size = _offsets(self.per_mode)
        self.flag = dict(self.flags)

    def size(self, k: int, loads=None) -> int:
        """Return the number of doubles of the coefficient vector (k modes, vehicle loads)."""
        n = self.head_size + self.per_mode_size * int(k)
        if loads is not None:
            n += self.per_strip_size * loads.m + self.fin_stride * loads.n_fins
            n += loads.n_rows * int(k) + 2 * loads.n_rows
        return n

    def pack(self, stepper) -> tuple[np.ndarray, int]:
        """
        Coefficient vector and flags of one :class:`~.stepper.Stepper`.

        Returns ``(coef, flags)``: ``coef`` a read-only contiguous float64 array of
        :meth:`size` doubles, ``flags`` the OR of the bits that apply.
        """
        M, Mi, Dl, dq, W, B, rb, rg = stepper.rigid._fast
        loads = getattr(stepper, 'loads', None)
        zoh = stepper.zoh
        k = int(stepper.n_modes)
        g = float(stepper.config.gravity_mps2)
        flags = 0
        if Dl is not None:
            flags |= self.flag['DL']
        if dq is not None:
            flags |= self.flag['DQ']
        if W != 0.0 or B != 0.0:
            flags |= self.flag['RESTORE']
        if g > 0:
            flags |= self.flag['MODAL_GRAVITY']
        if rg is not None:
            flags |= self.flag['RG']
        if loads is not None:
            flags |= self.flag['HYDRO']
        head = {'RG': rg if rg is not None else [0.0] * 3,
                'ZA': [loads.za if loads is not None else 0.0],
                'XH': [loads.xh if loads is not None else 0.0],
                'KH': [loads.kh if loads is not None else 0.0],
                'DT': [float(stepper.dt)], 'G': [g], 'W': [W], 'B': [B], 'RB': rb,
                'XT': [float(stepper.thrust_x)], 'M': M, 'MI': Mi,
                'DL': Dl if Dl is not None else [0.0] * 36,
                'DQ': dq if dq is not None else [0.0] * 6}
        modes = {'PSI_THRUST': stepper.psi_thrust, 'PSI_GRAVITY': stepper.psi_gravity,
                 'D11': zoh._d11, 'P12': zoh._p12, 'G1': zoh._g1, 'P21': zoh._p21,
                 'D22': zoh._d22, 'G2': zoh._g2}
        coef = np.zeros(self.size(k, loads))
        for name, n in self.head:
            coef[self.offset[name]:self.offset[name] + n] = np.asarray(head[name], dtype=float)
        for name, n in self.per_mode:
            at = self.head_size + self.mode_offset[name] * k
            coef[at:at + n * k] = np.asarray(modes[name], dtype=np.float64).reshape(k * n)
        if loads is not None:
            m, base = loads.m, self.head_size + self.per_mode_size * k
            strips = {'SX': loads.strip_x, 'KC': loads.kc, 'KA': loads.ka}
            for name, n in self.per_strip:
                at = base + self.strip_offset[name] * m
                coef[at:at + n * m] = np.asarray(strips[name], dtype=float).reshape(n * m)
            base += self.per_strip_size * m
            names = [name for name, _ in self.per_fin]
            for j, fin in enumerate(loads.fins):
                row = dict(zip(('FX', 'NY', 'NZ', 'KF', 'SLOPE', 'STALL', 'CD0', 'IND'), fin))
                for name in names:
                    coef[base + self.fin_stride * j + self.fin_offset[name]] = row[name]
            base += self.fin_stride * loads.n_fins
            coef[base:base + loads.n_rows * k] = loads.rows.reshape(-1)
            base += loads.n_rows * k
            coef[base:base + 2 * loads.n_rows] = loads.row_span.reshape(-1)
        coef.setflags(write=False)
        return coef, flags


LAYOUT = CoefficientLayout()


def ctypes_struct(name: str, structs=STRUCTS) -> type:
    """Build the :class:`ctypes.Structure` of the struct ``name`` of :data:`STRUCTS`."""
    fields = dict(structs)[name]
    return type(name, (ctypes.Structure,),
                {'_fields_': [(f, _CTYPES[t][1]) for f, t in fields],
                 '__doc__': f'``{name}`` of _blockstep_layout.h (generated).'})


def layout_values(layout: CoefficientLayout = LAYOUT, structs=STRUCTS
                  ) -> list[tuple[str, str, int]]:
    """
    List the layout as ``(name, C expression, value)`` in the order ``hydro_layout`` exports.

    Values are what Python computes: ctypes sizes and field offsets of the structs, the
    coefficient offsets, the per-mode offsets and the flag bits; the C expressions are what
    the compiler evaluates for the same quantities.
    """
    out = [('sizeof(double)', 'sizeof(double)', ctypes.sizeof(ctypes.c_double)),
           ('sizeof(long long)', 'sizeof(long long)', ctypes.sizeof(ctypes.c_longlong)),
           ('sizeof(void *)', 'sizeof(void *)', ctypes.sizeof(ctypes.c_void_p))]
    for sname, fields in structs:
        cls = ctypes_struct(sname, structs)
        out.append((f'sizeof({sname})', f'sizeof({sname})', ctypes.sizeof(cls)))
        for f, _ in fields:
            out.append((f'offsetof({sname}, {f})', f'offsetof({sname}, {f})',
                        getattr(cls, f).offset))
    for name, _ in layout.head:
        out.append((f'C_{name}', f'C_{name}', layout.offset[name]))
    out.append(('C_MODAL', 'C_MODAL', layout.head_size))
    for name, _ in layout.per_mode:
        out.append((f'K_{name}', f'K_{name}', layout.mode_offset[name]))
    out.append(('K_STRIDE', 'K_STRIDE', layout.per_mode_size))
    for name, _ in layout.per_strip:
        out.append((f'S_{name}', f'S_{name}', layout.strip_offset[name]))
    out.append(('S_STRIDE', 'S_STRIDE', layout.per_strip_size))
    for name, _ in layout.per_fin:
        out.append((f'FN_{name}', f'FN_{name}', layout.fin_offset[name]))
    out.append(('FN_STRIDE', 'FN_STRIDE', layout.fin_stride))
    for name, bit in layout.flags:
        out.append((f'F_{name}', f'F_{name}', bit))
    for name, code in COMMAND_CODES:
        out.append((f'HYDRO_CMD_{name}', f'HYDRO_CMD_{name}', code))
    # the names in order (equal offsets of reordered equal-width entries are caught by this)
    out.append(('names', 'HYDRO_LAYOUT_NAMES', zlib.crc32(
        ' '.join(name for name, _, _ in out).encode('ascii'))))
    # the header's text: what no compiled value shows (the timeout tolerance, the types)
    out.append(('hash', 'HYDRO_LAYOUT_HASH', 0))
    out[-1] = ('hash', 'HYDRO_LAYOUT_HASH', zlib.crc32(
        '\n'.join(_header_lines(layout, structs, out, None)).encode('ascii')))
    return out


def _header_lines(layout: CoefficientLayout, structs, values, text_hash: int | None
                  ) -> list[str]:
    """Lines of ``_blockstep_layout.h``; without the hash line when ``text_hash`` is None."""
    lines = ['/*',
             ' * Generated from hydroelastic_ros/core/dynamics/block_layout.py by',
             ' *   python -m hydroelastic_ros.core.dynamics.block_layout',
             ' * Do not edit: change the declaration there and regenerate (a test compares).',
             ' *',
             ' * Coefficient vector (doubles): the head at offsets C_*, then for k modes the',
             ' * per-mode arrays at coef + C_MODAL + K_* * k (K_STRIDE doubles per mode).',
             ' */',
             '#ifndef HYDRO_BLOCKSTEP_LAYOUT_H',
             '#define HYDRO_BLOCKSTEP_LAYOUT_H',
             '',
             '#include <stddef.h>',
             '']
    for name, n in layout.head:
        lines.append(f'#define C_{name} {layout.offset[name]}   /* {n} */')
    lines.append(f'#define C_MODAL {layout.head_size}')
    lines.append('')
    for name, n in layout.per_mode:
        lines.append(f'#define K_{name} {layout.mode_offset[name]}   /* {n} per mode */')
    lines.append(f'#define K_STRIDE {layout.per_mode_size}')
    lines.append('')
    lines += ['/* vehicle loads (F_HYDRO): m strip arrays at coef + C_MODAL + K_STRIDE * k',
              ' * + S_* * m, then n_fins rows of FN_STRIDE, then the (3m + 3 + 3 n_fins) x k',
              ' * modal rows of the load points, then their non-zero spans [lo, hi) as'
              ' * 2 (3m + 3 + 3 n_fins) doubles */']
    for name, n in layout.per_strip:
        lines.append(f'#define S_{name} {layout.strip_offset[name]}   /* {n} per strip */')
    lines.append(f'#define S_STRIDE {layout.per_strip_size}')
    for name, n in layout.per_fin:
        lines.append(f'#define FN_{name} {layout.fin_offset[name]}   /* {n} per fin */')
    lines.append(f'#define FN_STRIDE {layout.fin_stride}')
    lines.append('')
    for name, bit in layout.flags:
        lines.append(f'#define F_{name} {bit}')
    lines += ['', '/* the command policy (core/dynamics/commands.py): status codes, and the '
                  'timeout test',
              ' * of CommandPolicy.effective (commands.timed_out), operation by operation */']
    for name, code in COMMAND_CODES:
        lines.append(f'#define HYDRO_CMD_{name} {code}')
    lines += [f'#define HYDRO_CMD_TIMEOUT_TOL {TIMEOUT_TOLERANCE_S.hex()}   '
              f'/* {TIMEOUT_TOLERANCE_S!r} s */',
              'static inline int hydro_cmd_timed_out(double age, double timeout)',
              '{',
              '    return age > timeout + HYDRO_CMD_TIMEOUT_TOL;',
              '}']
    for sname, fields in structs:
        lines += ['', 'typedef struct {']
        lines += [f'    {_CTYPES[t][0]}{"" if _CTYPES[t][0].endswith("*") else " "}{f};'
                  for f, t in fields]
        lines.append(f'}} {sname};')
    names = next(v for n, _, v in values if n == 'names')
    lines += ['', '/* CRC-32 of the names of the layout values, in order */',
              f'#define HYDRO_LAYOUT_NAMES {names}LL']
    if text_hash is not None:
        lines += ['/* CRC-32 of this text without these two lines (block_layout.layout_values) */',
                  f'#define HYDRO_LAYOUT_HASH {text_hash}LL']
    lines += ['', '/* the values hydro_layout() and native_layout() export, checked when the',
              ' * libraries load (fast.check_layout) */',
              '#define HYDRO_LAYOUT_COUNT ' + str(len(values)),
              '#define HYDRO_LAYOUT_VALUES { \\']
    lines += [f'    (long long)({expr}), \\' for _, expr, _ in values]
    lines += ['}', '', '#endif']
    return lines


def c_header(layout: CoefficientLayout = LAYOUT, structs=STRUCTS) -> str:
    """Text of ``_blockstep_layout.h`` for this declaration."""
    values = layout_values(layout, structs)
    return '\n'.join(_header_lines(layout, structs, values, values[-1][2])) + '\n'


def header_path() -> str:
    """Path of ``_blockstep_layout.h`` next to this file."""
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), HEADER_NAME)


def main(argv: list[str] | None = None) -> int:
    """Write ``_blockstep_layout.h`` from the declaration (``--check``: compare only)."""
    argv = sys.argv[1:] if argv is None else argv
    text = c_header()
    path = header_path()
    if '--check' in argv:
        with open(path, encoding='utf-8') as fh:
            same = fh.read() == text
        print(f'{path}: {"up to date" if same else "differs from the declaration"}')
        return 0 if same else 1
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(text)
    print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
