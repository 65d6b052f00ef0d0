"""
The water-exit side of a run on a basis family: loading, topics and diagnostics (doc/exit.md).

:func:`load_model` reads ``basis_file`` as a single basis or a basis family, by schema (each
loader refuses the other's file and every bad file with one line). A family run publishes and
records, on every output step,

``immersion`` (std_msgs/Float64)
    The wetted fraction s of the pose (:mod:`...core.exit.immersion`), clamped to [0, 1].
``wet_frequencies`` (std_msgs/Float64MultiArray)
    The family's wet frequencies at s (Hz, C¹ in s), one dimension labelled
    ``wet_freq_hz:<name>,<name>,…`` in the family's order.

(std_msgs has no stamped scalar; the log time of a recording and the step of the outputs
published with it identify the step.) :meth:`ExitTopics.diagnostic_values` adds the same
numbers, the raw fraction, the oblique-crossing band and the out-of-family flags to
/diagnostics. Both are functions of the state alone, so a replay writes the same bytes.
"""
from __future__ import annotations

import struct

import numpy as np

from ..files.basis import FAMILY_SCHEMA, load_basis
from ..files.family import load_family

__all__ = ['IMMERSION_TOPIC', 'WET_FREQ_TOPIC', 'ExitTopics', 'load_model', 'is_family',
           'encode_float64', 'Float64ArrayEncoder']

IMMERSION_TOPIC = 'immersion'
IMMERSION_TYPE = 'std_msgs/msg/Float64'
WET_FREQ_TOPIC = 'wet_frequencies'
WET_FREQ_TYPE = 'std_msgs/msg/Float64MultiArray'
#: An oblique band wider than this fraction of the length is reported (doc/exit.md §1).
OBLIQUE_WARN = 0.1
_HEADER = b'\x00\x01\x00\x00'           # CDR little endian


def load_model(path):
    """Load ``path`` as a basis family (its schema says so) or else as a single basis."""
    schema = ''
    try:
        with np.load(path, allow_pickle=False) as z:
            if 'schema' in z.files:
                schema = str(z['schema'])
    except Exception:  # noqa: BLE001 - any unreadable file: load_basis says why, in one line
        schema = ''
    return load_family(path) if schema == FAMILY_SCHEMA else load_basis(path)


def is_family(model) -> bool:
    """Return True for a basis family (it has added mass per wetted fraction)."""
    return hasattr(model, 'added_mass_q')


def encode_float64(value: float) -> bytes:
    """CDR of std_msgs/Float64."""
    return _HEADER + struct.pack('<d', float(value))


class Float64ArrayEncoder:
    """CDR of std_msgs/Float64MultiArray with one labelled dimension of fixed size."""

    def __init__(self, label: str, size: int) -> None:
        lab = label.encode() + b'\x00'
        body = bytearray(struct.pack('<I', 1))                   # one dimension
        body += struct.pack('<I', len(lab)) + lab
        body += b'\x00' * (-len(body) % 4)
        body += struct.pack('<II', size, size)                   # size, stride
        body += struct.pack('<I', 0)                             # data_offset
        body += struct.pack('<I', size)                          # data length
        body += b'\x00' * (-len(body) % 8)
        self.prefix = _HEADER + bytes(body)
        self.size = int(size)

    def encode(self, values) -> bytes:
        """Return the message of ``values`` (length ``size``)."""
        v = np.ascontiguousarray(values, dtype='<f8')
        if v.shape != (self.size,):
            raise ValueError(f'expected {self.size} values, got shape {v.shape}')
        return self.prefix + v.tobytes()


class ExitTopics:
    """Topics and diagnostics of a run on an :class:`~...core.exit.exit_stepper.ExitStepper`."""

    def __init__(self, stepper) -> None:
        self.stepper = stepper
        self.names = tuple(stepper.wet_names)
        self.freq = Float64ArrayEncoder('wet_freq_hz:' + ','.join(self.names), len(self.names))
        self.s_min = self.s_max = None        # over the outputs encoded one by one (live)

    @staticmethod
    def topics() -> list[tuple[str, str]]:
        """(name, type) of the topics, in write order."""
        return [(IMMERSION_TOPIC, IMMERSION_TYPE), (WET_FREQ_TOPIC, WET_FREQ_TYPE)]

    def values(self, p, q) -> tuple[float, np.ndarray]:
        """Wetted fraction and wet frequencies (Hz) of the pose (p, q)."""
        s = self.stepper.immersion(p, q).s
        return s, self.stepper.wet_frequencies(s)

    def encode_one(self, p, q) -> list[tuple[str, bytes]]:
        """(topic, CDR) of one output step."""
        s, f = self.values(p, q)
        self.note(s)
        return [(IMMERSION_TOPIC, encode_float64(s)), (WET_FREQ_TOPIC, self.freq.encode(f))]

    def note(self, s: float) -> None:
        """Take the wetted fraction of one published output into the minimum and maximum."""
        self.s_min = s if self.s_min is None else min(self.s_min, s)
        self.s_max = s if self.s_max is None else max(self.s_max, s)

    def encode_rows(self, p, q, fractions: list | None = None
                    ) -> tuple[list[str], list[list[bytes]]]:
        """
        Topics and one list of messages per topic for output rows ``p`` (m, 3), ``q`` (m, 4).

        ``fractions``, if given, receives each row's wetted fraction (for :meth:`note`).
        """
        imm, fr = [], []
        for pi, qi in zip(p, q):
            s, f = self.values(pi, qi)
            imm.append(encode_float64(s))
            fr.append(self.freq.encode(f))
            if fractions is not None:
                fractions.append(s)
        return [IMMERSION_TOPIC, WET_FREQ_TOPIC], [imm, fr]

    def diagnostic_values(self, state) -> tuple[list[tuple[str, str]], list[str]]:
        """Key/values for /diagnostics and the problems to report (out-of-family states)."""
        st = self.stepper
        imm = st.immersion(state.p, state.q)
        f = st.wet_frequencies(imm.s)
        kv = [('wetted_fraction', f'{imm.s:.6f}'), ('wetted_fraction_raw', f'{imm.s_raw:.6f}'),
              ('waterline_x_m', f'{imm.x_waterline:.6f}'),
              ('oblique_band', f'{imm.oblique_band:.4g}'),
              ('nose_first', str(imm.nose_first).lower()),
              ('exit_force_model', st.force_model), ('exit_path', st.last_path),
              ('free_surface_z', f'{st.free_surface_z:g}')]
        kv += [(f'wet_freq_hz.{n}', f'{v:.6g}') for n, v in zip(self.names, f)]
        if self.s_min is not None:          # the range of the published wetted fraction
            kv += [('wetted_fraction_min', f'{self.s_min:.6f}'),
                   ('wetted_fraction_max', f'{self.s_max:.6f}')]
        problems = []
        if imm.nose_first:
            problems.append(f'nose-first crossing (s = {imm.s:.3f}): outside the tail-wetted '
                            'family; its data of the same wetted length are used')
        elif not imm.clamped and imm.oblique_band > OBLIQUE_WARN:
            problems.append(f'shallow crossing: the waterline is uncertain by '
                            f'{imm.oblique_band:.2f} L (the family assumes an axial cut)')
        return kv, problems
