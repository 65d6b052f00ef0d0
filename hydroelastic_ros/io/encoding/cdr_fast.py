"""
Fixed-layout CDR encoders for the output messages and for WrenchStamped.

The messages that :mod:`.messages` produces have a layout fixed by their strings (frame ids,
mode names) and sequence lengths: only the stamp and the float64 values change from one
message to the next. Each encoder here lays a message out once (XCDR1, little endian, the
4-byte encapsulation header ``00 01 00 00``, every primitive aligned to its size relative to
the end of that header, zero padding, string lengths counting the terminating NUL: what
``mcap_ros2``'s encoder and ROS 2 / Fast DDS write) and then

* ``encode(...)`` fills a copy of the template with :func:`struct.pack_into` (one message,
  ``bytes``);
* ``encode_many(...)`` fills N copies at once through a numpy structured view of an
  ``(N, L)`` uint8 array (row i is message i; ``bytes(row)`` is what ``encode`` gives).

The output messages are the entries of :data:`.messages.OUTPUTS`. The bytes are identical to
``mcap_ros2``'s encoder applied to the dicts of :func:`.messages.output_messages` /
:func:`.messages.wrench_message` (test/io/encoding/test_cdr_fast.py).

IO layer: numpy and the standard library only (no ROS imports).
"""
from __future__ import annotations

import struct
from typing import Mapping, Sequence

import numpy as np

from .messages import Frames, OUTPUTS
from ...core.dynamics.state import OUTPUT_FIELDS, row_layout

__all__ = ['Layout', 'OutputEncoder', 'WrenchEncoder', 'output_encoder', 'encode_wrench',
           'stamps']

_NS = 1_000_000_000
_I32_MIN, _I32_MAX = -2 ** 31, 2 ** 31 - 1
_I32, _U32 = struct.Struct('<i'), struct.Struct('<I')
ENCAPSULATION = b'\x00\x01\x00\x00'    # CDR_LE


class Layout:
    """Builds a fixed CDR message template and records where its variable fields are."""

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)
        self.fields: list[tuple[str, int, str, int]] = []   # (name, offset, format, count)

    def _align(self, n: int) -> None:
        self.buf += bytes((-(len(self.buf) - 4)) % n)

    def int32(self, name: str) -> None:
        self._align(4)
        self.fields.append((name, len(self.buf), '<i4', 1))
        self.buf += bytes(4)

    def uint32(self, name: str) -> None:
        self._align(4)
        self.fields.append((name, len(self.buf), '<u4', 1))
        self.buf += bytes(4)

    def const_uint32(self, value: int) -> None:
        self._align(4)
        self.buf += struct.pack('<I', value)

    def float64(self, name: str, count: int) -> None:
        self._align(8)
        self.fields.append((name, len(self.buf), '<f8', count))
        self.buf += bytes(8 * count)

    def float32(self, name: str, count: int) -> None:
        self._align(4)
        self.fields.append((name, len(self.buf), '<f4', count))
        self.buf += bytes(4 * count)

    def const_int32(self, value: int) -> None:
        self._align(4)
        self.buf += struct.pack('<i', value)

    def const_float32(self, values: Sequence[float]) -> None:
        self._align(4)
        self.buf += struct.pack(f'<{len(values)}f', *values)

    def const_uint8(self, value: int) -> None:
        self.buf += struct.pack('<B', value)

    def const_float64(self, values: Sequence[float]) -> None:
        self._align(8)
        self.buf += struct.pack(f'<{len(values)}d', *values)

    def string(self, s: str) -> None:
        b = s.encode('utf-8') + b'\x00'
        self.const_uint32(len(b))
        self.buf += b

    def float64_sequence(self, name: str, count: int) -> None:
        self.const_uint32(count)
        if count:
            self.float64(name, count)

    def string_sequence(self, items: Sequence[str]) -> None:
        self.const_uint32(len(items))
        for s in items:
            self.string(s)

    def header(self, frame_id: str) -> None:
        self.int32('sec')
        self.uint32('nanosec')
        self.string(frame_id)


class _Fixed:
    """One fixed-layout message type: template, per-message packer, structured dtype."""

    def __init__(self, layout: Layout):
        self.template = bytes(layout.buf)
        self.size = len(self.template)
        self.fields = {name: (off, fmt, count) for name, off, fmt, count in layout.fields}
        self._tmpl_u8 = np.frombuffer(self.template, dtype=np.uint8)
        self.dtype = np.dtype({
            'names': [f[0] for f in layout.fields],
            'formats': [f[2] if f[3] == 1 and f[2] not in ('<f8', '<f4') else (f[2], (f[3],))
                        for f in layout.fields],
            'offsets': [f[1] for f in layout.fields],
            'itemsize': self.size})
        self._packers = {name: (off, struct.Struct(
            '<' + {'<i4': 'i', '<u4': 'I', '<f8': 'd', '<f4': 'f'}[fmt] * count))
            for name, (off, fmt, count) in self.fields.items()}

    def pack(self, values: Mapping[str, object]) -> bytes:
        buf = bytearray(self.template)
        packers = self._packers
        for name, v in values.items():
            off, st = packers[name]
            if st.size == 4 and st.format[-1] in 'iI':
                st.pack_into(buf, off, v)
            else:
                st.pack_into(buf, off, *v)
        return bytes(buf)

    def stamped_rows(self, t_ns, name: str, values, width: int) -> np.ndarray:
        """(N, L) messages with the stamps ``t_ns`` and one (N, width) float64 field ``name``."""
        sec, nsec = stamps(t_ns)
        n = sec.shape[0]
        raw, s = self.empty(n)
        s['sec'], s['nanosec'] = sec, nsec
        s[name] = _rows(values, n, width, name)
        return raw

    def empty(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(N, L) uint8 array holding N copies of the template, and its structured view."""
        raw = np.empty((n, self.size), dtype=np.uint8)
        raw[...] = self._tmpl_u8
        return raw, raw.reshape(n * self.size).view(self.dtype)


def _sec_nsec(t_ns: int) -> tuple[int, int]:
    t = int(t_ns)
    sec, nsec = t // _NS, t % _NS
    if not _I32_MIN <= sec <= _I32_MAX:
        raise ValueError(f'stamp {t} ns: seconds out of the int32 range of '
                         'builtin_interfaces/Time')
    return sec, nsec


def stamps(t_ns) -> tuple[np.ndarray, np.ndarray]:
    """(sec int32, nanosec uint32) arrays of int64 nanosecond times, as messages.stamp."""
    t = np.asarray(t_ns, dtype=np.int64)
    sec, nsec = np.divmod(t, _NS)
    if t.size and (sec.min() < _I32_MIN or sec.max() > _I32_MAX):
        raise ValueError('stamp seconds out of the int32 range of builtin_interfaces/Time')
    return sec.astype(np.int32), nsec.astype(np.uint32)


def _rows(a, n: int, width: int, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.shape != (n, width):
        raise ValueError(f'{name}: expected shape ({n}, {width}), got {a.shape}')
    return a


class OutputEncoder:
    """
    CDR of every output topic of :data:`.messages.OUTPUTS` for fixed mode names and frames.

    One template per topic, laid out by the topic's ``layout``; the stamp and the float64
    fields named in its ``fields`` are the only variable parts.
    """

    def __init__(self, mode_names: Sequence[str], *, world: str, body: str):
        self.frames = Frames(tuple(str(n) for n in mode_names), str(world), str(body))
        self.mode_names = self.frames.mode_names
        self.k = len(self.mode_names)
        self.topics = tuple(o.name for o in OUTPUTS)
        self._fixed: dict[str, _Fixed] = {}
        self._fields: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {}
        for o in OUTPUTS:
            lo = Layout()
            lo.header(self.frames.of(o.frame))
            o.layout(lo, self.frames)
            fx = self._fixed[o.name] = _Fixed(lo)
            # a field of zero length (no modes) is not in the layout
            self._fields[o.name] = tuple((f, src) for f, src in o.fields if f in fx.fields)
        self.sizes = {name: fx.size for name, fx in self._fixed.items()}
        # encode(): the sources as one flat list, and per topic the stamp's offsets and
        # per field its packer and slices of that list
        self._row = lay = row_layout(self.k)       # the flat output row
        at = {src: (getattr(lay, src).start, getattr(lay, src).stop) for src in OUTPUT_FIELDS}
        self._flat_width = lay.output_width
        self._plan = []
        for name, fx in self._fixed.items():
            fields = []
            for field, src in self._fields[name]:
                off, st = fx._packers[field]
                fields.append((off, st, tuple(at[c] for c in src)))
            self._plan.append((name, fx.template, fx.fields['sec'][0], fx.fields['nanosec'][0],
                               tuple(fields)))

    def encode(self, t_ns: int, out, want=None) -> dict[str, bytes]:
        """
        Return {topic: CDR bytes} of one stepper output.

        The output is an object with the attributes named in the table: p, q, nu, eta,
        eta_dot, generalized_force, tip_deflection. The same bytes as a row of
        :meth:`encode_many`. ``want`` (a mapping topic → bool, None: all) leaves out the
        topics it does not want.
        """
        sec, nsec = _sec_nsec(t_ns)
        flat = self._row.pack_outputs(out).tolist()
        if len(flat) != self._flat_width:
            raise ValueError(f'outputs: expected {self._flat_width} values for {self.k} '
                             f'modes, got {len(flat)}')
        res = {}
        for name, template, o_sec, o_nsec, fields in self._plan:
            if want is not None and not want.get(name, False):
                continue
            buf = bytearray(template)
            _I32.pack_into(buf, o_sec, sec)
            _U32.pack_into(buf, o_nsec, nsec)
            for off, st, spans in fields:
                if len(spans) == 1:
                    a, b = spans[0]
                    st.pack_into(buf, off, *flat[a:b])
                else:
                    st.pack_into(buf, off, *[v for a, b in spans for v in flat[a:b]])
            res[name] = bytes(buf)
        return res

    def native_plan(self, names) -> list[tuple[str, bytes, int, int, list]]:
        """
        Per topic of ``names``: (name, template, sec offset, nanosec offset, fields).

        Each field is (byte offset, index, count): ``count`` float64 copied from the flat row
        [p, q, nu, eta, eta_dot, generalized_force, tip_deflection] at ``index`` (as
        :meth:`encode` packs them), for an encoder in C (ros/native_step.py) that gives the
        same bytes.
        """
        out = []
        for name, template, o_sec, o_nsec, fields in self._plan:
            if name not in names:
                continue
            triples = []
            for off, st, spans in fields:
                if st.format.lstrip('<') != 'd' * (st.size // 8):
                    raise ValueError(f'{name}: a field that is not float64')
                for a, b in spans:
                    triples.append((off, a, b - a))
                    off += 8 * (b - a)
            out.append((name, template, o_sec, o_nsec, triples))
        return out

    def encode_many(self, t_ns, p, q, nu, eta, eta_dot, generalized_force,
                    tip_deflection) -> dict[str, np.ndarray]:
        """
        Return {topic: (N, L_topic) uint8} for N outputs given as arrays.

        The arrays are t_ns (N,), p (N, 3), q (N, 4), nu (N, 6), eta / eta_dot /
        generalized_force (N, k), tip (N, 3); ``bytes(result[topic][i])`` equals
        ``encode(t_ns[i], output i)[topic]``.
        """
        sec, nsec = stamps(t_ns)
        n = sec.shape[0]
        k = self.k
        cols = {'p': _rows(p, n, 3, 'p'), 'q': _rows(q, n, 4, 'q'), 'nu': _rows(nu, n, 6, 'nu'),
                'eta': _rows(eta, n, k, 'eta'), 'eta_dot': _rows(eta_dot, n, k, 'eta_dot'),
                'generalized_force': _rows(generalized_force, n, k, 'generalized_force'),
                'tip_deflection': _rows(tip_deflection, n, 3, 'tip_deflection')}
        res = {}
        for name, fx in self._fixed.items():
            raw, s = fx.empty(n)
            s['sec'], s['nanosec'] = sec, nsec
            for field, src in self._fields[name]:
                dst = s[field]
                j = 0
                for c in src:
                    w = cols[c].shape[1]
                    dst[:, j:j + w] = cols[c]
                    j += w
            res[name] = raw
        return res


class WrenchEncoder:
    """CDR of geometry_msgs/WrenchStamped (:func:`.messages.wrench_message`) for one frame."""

    def __init__(self, frame: str):
        self.frame = str(frame)
        lw = Layout()
        lw.header(self.frame)
        lw.float64('wrench', 6)             # force xyz, torque xyz
        self._f = _Fixed(lw)
        self.size = self._f.size

    def encode(self, t_ns: int, wrench) -> bytes:
        sec, nsec = _sec_nsec(t_ns)
        w = [float(v) for v in wrench]
        if len(w) != 6:
            raise ValueError(f'wrench: expected 6 values, got {len(w)}')
        return self._f.pack({'sec': sec, 'nanosec': nsec, 'wrench': w})

    def encode_many(self, t_ns, wrenches) -> np.ndarray:
        return self._f.stamped_rows(t_ns, 'wrench', wrenches, 6)


_CACHE: dict = {}


def output_encoder(mode_names: Sequence[str], *, world: str, body: str) -> OutputEncoder:
    """Return a cached :class:`OutputEncoder`."""
    key = (tuple(str(n) for n in mode_names), str(world), str(body))
    enc = _CACHE.get(key)
    if enc is None:
        if len(_CACHE) > 64:
            _CACHE.clear()
        enc = _CACHE[key] = OutputEncoder(key[0], world=key[1], body=key[2])
    return enc


def encode_wrench(t_ns: int, wrench, frame: str) -> bytes:
    """CDR bytes of :func:`.messages.wrench_message` ``(t_ns, wrench, frame)``."""
    key = ('wrench', str(frame))
    enc = _CACHE.get(key)
    if enc is None:
        enc = _CACHE[key] = WrenchEncoder(frame)
    return enc.encode(t_ns, wrench)


_CDR_LE = (b'\x00\x01', b'\x00\x03')        # CDR / PL_CDR little-endian encapsulation ids


def decode_wrench(data: bytes) -> tuple[str, np.ndarray, int] | None:
    """
    Return (frame_id, [Fx, Fy, Fz, Mx, My, Mz], header stamp ns) of a CDR WrenchStamped.

    None when the bytes are not a little-endian XCDR1 WrenchStamped of consistent length (the
    caller then falls back to the general decoder, which reports the error).

    Layout after the 4-byte encapsulation header (offsets relative to it): stamp sec (int32),
    nanosec (uint32), frame_id (uint32 length incl. NUL, bytes), pad to 8, 6 float64.
    """
    if len(data) < 4 + 12 or bytes(data[:2]) not in _CDR_LE:
        return None
    sec, nsec, n = struct.unpack_from('<iII', data, 4)
    if n < 1 or 4 + 12 + n > len(data):
        return None
    body = 12 + n
    off = body + (-body % 8)
    if 4 + off + 48 != len(data) or data[4 + 12 + n - 1] != 0:
        return None
    frame = bytes(data[16:16 + n - 1]).decode('utf-8', errors='replace')
    w = np.frombuffer(data, dtype='<f8', count=6, offset=4 + off).astype(float)
    return frame, w, sec * 1_000_000_000 + nsec
