"""
CDR encoding of plain-data messages from their ``ros2msg`` definition text.

The general (slow) path of :meth:`~hydroelastic_ros.io.recording.mcap_io.McapWriter.write`: a
message given as nested dicts / lists / numbers / strings (numpy arrays and scalars accepted,
objects with attributes too) is encoded as XCDR1 little endian with the 4-byte encapsulation header
``00 01 00 00``, every primitive aligned to its size relative to the end of that header,
strings with their terminating NUL counted in the length, sequences with a uint32 count.
Missing fields take the definition's default value (else zero, ``''`` or False); fixed-size
arrays are padded or cut to their size, bounded sequences cut to their bound, as
``mcap_ros2``'s encoder does (byte-identical: test/io/recording/test_mcap_io.py for the shipped
messages, test/io/encoding/test_cdr_dict.py for the padding and cutting). The fixed-layout fast
path of the published outputs is :mod:`.cdr_fast`.

Standard library only; the definition text is parsed here (no private ``mcap_ros2`` module).
"""
from __future__ import annotations

import re
import struct
from typing import Any, Callable, Mapping, Optional

__all__ = ['MessageSpec', 'parse_definitions', 'encoder_for', 'check_fields']

_PRIMITIVES = {
    'bool': '?', 'byte': 'B', 'char': 'B', 'octet': 'B', 'uint8': 'B', 'int8': 'b',
    'uint16': 'H', 'int16': 'h', 'uint32': 'I', 'int32': 'i', 'uint64': 'Q', 'int64': 'q',
    'float32': 'f', 'float64': 'd', 'float': 'f', 'double': 'd',
}
_STRINGS = ('string', 'wstring')
_FIELD = re.compile(r'^(?P<type>[A-Za-z][\w/]*(?:<=\d+)?)(?P<array>\[(?:<=)?\d*\])?\s+'
                    r'(?P<name>[A-Za-z]\w*)(?:\s*(?P<const>=)?\s*(?P<default>.+))?$')


class MessageSpec:
    """
    The fields of one message type: ``(name, type, array, default)`` each.

    ``type`` is a primitive name, ``'string'``/``'wstring'``, or a nested ``pkg/Type``;
    ``array`` is None (scalar), ``('fixed', n)``, ``('bounded', n)`` or ``('sequence', None)``.
    """

    __slots__ = ('name', 'fields')

    def __init__(self, name: str, fields: list) -> None:
        self.name = name
        self.fields = fields


def _default(ftype: str, text: Optional[str]) -> Any:
    if text is None:
        return None
    text = text.strip()
    if ftype in _STRINGS or ftype.startswith('string<='):
        return text[1:-1] if len(text) >= 2 and text[0] == text[-1] and text[0] in '\'"' \
            else text
    if text.startswith('['):
        return None          # array defaults: not used by the shipped definitions
    if ftype == 'bool':
        return text.lower() in ('true', '1')
    if _PRIMITIVES.get(ftype) in ('f', 'd'):
        return float(text)
    return int(text, 0)


def _parse_one(pkg: str, text: str) -> list:
    fields = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        m = _FIELD.match(line)
        if m is None:
            raise ValueError(f'cannot parse the definition line {raw.strip()!r}')
        if m.group('const'):
            continue         # a constant, not a field
        ftype = m.group('type')
        if ftype.startswith(('string<=', 'wstring<=')):
            ftype = ftype.split('<=')[0]
        elif ftype not in _PRIMITIVES and ftype not in _STRINGS:
            parts = ftype.split('/')
            ftype = f'{pkg}/{parts[-1]}' if len(parts) == 1 else f'{parts[0]}/{parts[-1]}'
        arr = m.group('array')
        if arr is None:
            array = None
        elif arr == '[]':
            array = ('sequence', None)
        elif arr.startswith('[<='):
            array = ('bounded', int(arr[3:-1]))
        else:
            array = ('fixed', int(arr[1:-1]))
        fields.append((m.group('name'), ftype, array,
                       None if array is not None else _default(ftype, m.group('default'))))
    return fields


def parse_definitions(msg_type: str, text: str) -> dict[str, MessageSpec]:
    """
    Parse a full ``ros2msg`` definition (root text, then ``MSG: pkg/Type`` sections).

    Returns {'pkg/Type': MessageSpec} for the root (``msg_type`` is ``pkg/msg/Type``) and
    every dependency; ValueError naming the line on a malformed definition.
    """
    table: dict[str, MessageSpec] = {}
    name = msg_type
    for part in re.split(r'^={3,}$', text, flags=re.MULTILINE):
        m = re.search(r'^MSG:\s+(\S+)$', part, flags=re.MULTILINE)
        if m:
            name = m.group(1)
            part = part[:m.start()] + part[m.end():]
        pkg, short = name.split('/')[0], name.split('/')[-1]
        key = f'{pkg}/{short}'
        table[key] = MessageSpec(key, _parse_one(pkg, part))
    for spec in table.values():
        for fname, ftype, _, _ in spec.fields:
            if ftype not in _PRIMITIVES and ftype not in _STRINGS and ftype not in table:
                raise ValueError(f'{spec.name}.{fname}: no definition of {ftype}')
    return table


def _get(obj: Any, name: str) -> Any:
    if isinstance(obj, Mapping):
        return obj.get(name)
    return getattr(obj, name, None)


class _Out:
    __slots__ = ('buf',)

    def __init__(self) -> None:
        self.buf = bytearray(b'\x00\x01\x00\x00')

    def align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += bytes(pad)

    def prim(self, fmt: str, value: Any) -> None:
        size = struct.calcsize(fmt)
        self.align(size)
        self.buf += struct.pack('<' + fmt, value)

    def string(self, value: str) -> None:
        data = value.encode('utf-8') + b'\x00'
        self.prim('I', len(data))
        self.buf += data


def _coerce(ftype: str, value: Any, default: Any) -> Any:
    if value is None:
        if default is not None:
            return default
        return '' if ftype in _STRINGS else False if ftype == 'bool' else \
            0.0 if _PRIMITIVES[ftype] in 'fd' else 0
    if ftype in _STRINGS:
        return str(value)
    code = _PRIMITIVES[ftype]
    if code == '?':
        return bool(value)
    if code in 'fd':
        return float(value)
    return int(value)


def _scalar(out: _Out, table: dict, ftype: str, value: Any, default: Any) -> None:
    if ftype in _STRINGS:
        out.string(_coerce(ftype, value, default))
    elif ftype in _PRIMITIVES:
        out.prim(_PRIMITIVES[ftype], _coerce(ftype, value, default))
    else:
        _struct(out, table, table[ftype], value if value is not None else {})


def _struct(out: _Out, table: dict, spec: MessageSpec, msg: Any) -> None:
    if not spec.fields:
        out.prim('B', 0)     # an empty message carries one uint8, as in the IDL mapping
        return
    for name, ftype, array, default in spec.fields:
        value = _get(msg, name)
        if array is None:
            _scalar(out, table, ftype, value, default)
            continue
        kind, n = array
        items = [] if value is None else list(value.tolist() if hasattr(value, 'tolist')
                                              else value)
        if kind == 'fixed':
            items = (items + [None] * n)[:n]
        else:
            if kind == 'bounded':
                items = items[:n]
            out.prim('I', len(items))
        if ftype in _PRIMITIVES and not isinstance(value, (str, Mapping)):
            code = _PRIMITIVES[ftype]
            if items:
                vals = [_coerce(ftype, v, None) for v in items]
                out.align(struct.calcsize(code))
                out.buf += struct.pack(f'<{len(vals)}{code}', *vals)
        else:
            for item in items:
                _scalar(out, table, ftype, item, None)


def encoder_for(msg_type: str, text: str) -> Callable[[Any], bytes]:
    """Return ``encode(message) -> bytes`` (CDR with encapsulation) for ``msg_type``."""
    table = parse_definitions(msg_type, text)
    root = table[msg_type.replace('/msg/', '/')]

    def encode(message: Any) -> bytes:
        out = _Out()
        _struct(out, table, root, message)
        return bytes(out.buf)

    return encode


def check_fields(table: dict, type_key: str, msg: Any, where: str) -> Optional[str]:
    """
    Return a one-line complaint about a field of ``msg`` unknown to ``type_key``, or None.

    Only mappings are checked (objects with attributes are taken as they are); nested
    messages and arrays of messages are checked too.
    """
    if not isinstance(msg, Mapping):
        return None
    spec = table.get(type_key)
    if spec is None:
        return None
    fields = {f[0]: f for f in spec.fields}
    unknown = [k for k in msg if k not in fields]
    if unknown:
        return f'{where}: unknown field(s) {unknown} for {type_key}; fields are {list(fields)}'
    for key, value in msg.items():
        _, ftype, array, _ = fields[key]
        if ftype in _PRIMITIVES or ftype in _STRINGS:
            continue
        if array is not None and isinstance(value, (list, tuple)):
            for i, item in enumerate(value):
                bad = check_fields(table, ftype, item, f'{where}.{key}[{i}]')
                if bad:
                    return bad
        else:
            bad = check_fields(table, ftype, value, f'{where}.{key}')
            if bad:
                return bad
    return None
