"""
rosbag2-compatible MCAP recordings: the crash-safe writer (own framing, library-identical).

Files written here look like what rosbag2's MCAP storage plugin (ROS 2 Jazzy) writes:

* header profile ``ros2``;
* one Schema per type, name ``pkg/msg/Type``, encoding ``ros2msg``, data the full definition
  text (root ``.msg`` plus every dependency, see :mod:`hydroelastic_ros.io.encoding.msgdefs`);
* one Channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles`` and
  ``topic_type_hash`` (RIHS01), see :mod:`hydroelastic_ros.io.recording.rosbag2`;
* a Metadata record ``rosbag2`` with ``serialized_metadata`` (the bag metadata YAML) at finish;
* uncompressed chunks with CRCs, message indexes, and a summary section.

Why own framing: the records are packed here, byte for byte what ``mcap.writer.Writer``
writes for the same calls (test/io/recording/test_mcap_io.py checks it), because the replay writes
its outputs a window of rows at a time with numpy, and that makes the whole ``hydroelastic_replay``
call of a 120 s input 2.2x faster than handing each message to ``Writer.add_message``
(bench/bench_replay.py, ``--only-compare``). Reading is the library's
(:mod:`hydroelastic_ros.io.recording.mcap_reader`).

Crash safety: messages go into a chunk that is closed when it holds more than ``chunk_size``
bytes or when its first message is older than ``max_chunk_age_s`` of wall time (checked on
every write and by :meth:`McapWriter.flush`, which a node calls from a timer); a closed chunk is
flushed to the operating system, so a SIGKILL loses at most the open chunk.  The reader recovers
every message in the complete chunks of a file that was never finished.

No rclpy or ROS message package is imported here; plain-data messages are CDR-encoded by
:mod:`hydroelastic_ros.io.encoding.cdr_dict` from the shipped definitions.
"""
from __future__ import annotations

from array import array
import os
from pathlib import Path
import re
import secrets
import struct
import sys
import threading
import time
from typing import Any, Mapping, Optional, Sequence
import zlib

from hydroelastic_ros.io.encoding.cdr_dict import check_fields, encoder_for, parse_definitions
from hydroelastic_ros.io.encoding.msgdefs import SCHEMAS, TYPE_HASHES
from hydroelastic_ros.io.errors import RecordingError
from hydroelastic_ros.io.recording.mcap_reader import (list_topics, read_messages, ReadReport,
                                                       RecordedMessage, RecordingTruncatedWarning)
from hydroelastic_ros.io.recording.rosbag2 import (BAG_METADATA_NAME, bag_metadata_yaml,
                                                   DEFAULT_QOS, MESSAGE_ENCODING, PROFILE,
                                                   qos_profiles, qos_yaml, SCHEMA_ENCODING,
                                                   TIME_MAX)
import numpy as np

__all__ = [
    'DEFAULT_CHUNK_SIZE', 'DEFAULT_QOS', 'McapWriter', 'ReadReport', 'RecordedMessage',
    'RecordingTruncatedWarning', 'SUPPORTED_TYPES', 'list_topics', 'qos_yaml', 'read_messages',
]

#: message types whose definitions ship with the package
SUPPORTED_TYPES = tuple(SCHEMAS)

DEFAULT_CHUNK_SIZE = 768 * 1024   # the MCAP C++ writer's (and so rosbag2's) default

_MAGIC = b'\x89MCAP0\r\n'
_TIME_MAX = TIME_MAX
_U64_MAX = 2 ** 64 - 1

# MCAP opcodes
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_METADATA, _OP_DATA_END = 0x0C, 0x0F


def _plain(obj: Any) -> Any:
    """Convert numpy arrays/scalars and tuples -> plain python lists/numbers."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    tolist = getattr(obj, 'tolist', None)   # numpy ndarray or numpy scalar
    if tolist is not None and not isinstance(obj, (bytes, bytearray)):
        return tolist()
    return obj


# --------------------------------------------------------------------------------------------
# writer
# --------------------------------------------------------------------------------------------
#
# The records are packed here (no mcap Writer): the file is byte for byte what the mcap
# library's Writer(chunk_size=2**62, compression NONE, index_types ALL, enable_crcs=True,
# data-section CRC off) writes for the same calls, with chunks closed where this class says.
# Schema and Channel records go into the open chunk as they are registered (as mcap's
# ChunkBuilder does); a chunk without messages is never written (its schema/channel records
# wait for the next one); the summary repeats schemas and channels and holds the statistics,
# the chunk indexes, an empty attachment-index group, the metadata indexes and the summary
# offsets; the footer carries the summary CRC. Nothing in the file depends on the wall clock
# except where chunks end when ``max_chunk_age_s`` is set.

_OP_MESSAGE_INDEX, _OP_CHUNK_INDEX, _OP_ATTACHMENT_INDEX = 0x07, 0x08, 0x0A
_OP_STATISTICS, _OP_METADATA_INDEX, _OP_SUMMARY_OFFSET = 0x0B, 0x0D, 0x0E
_MSG_HEAD = struct.Struct('<BQHIQQ')          # record header + message fixed fields (31 bytes)
_REC_HEAD = struct.Struct('<BQ')
_U32 = struct.Struct('<I')
_NATIVE_LE = sys.byteorder == 'little'


def _lz4(data) -> bytes:
    import lz4.frame
    return lz4.frame.compress(bytes(data), compression_level=0, content_checksum=False)


def _zstd(data) -> bytes:
    import zstandard
    return zstandard.ZstdCompressor(level=1).compress(bytes(data))


# chunk compressions of the MCAP spec: '' none; lz4 and zstandard come with the mcap package
_COMPRESS = {'': None, 'lz4': _lz4, 'zstd': _zstd}


def _pstr(s: str) -> bytes:
    b = s.encode('utf-8')
    return _U32.pack(len(b)) + b


def _pmap(d: Mapping[str, str]) -> bytes:
    body = b''.join(_pstr(k) + _pstr(v) for k, v in d.items())
    return _U32.pack(len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return _REC_HEAD.pack(op, len(body)) + body


def _u64_pairs(arr: 'array') -> bytes:
    if _NATIVE_LE:
        return arr.tobytes()
    a = array('Q', arr)
    a.byteswap()
    return a.tobytes()


class _Topic:
    __slots__ = ('name', 'msg_type', 'channel_id', 'encoder', 'profiles', 'type_hash', 'count',
                 'sequence', 'checked', 'fields')


class McapWriter:
    """
    Write a rosbag2-compatible MCAP file.

    ``McapWriter(path, *, overwrite=False, chunk_size=768 KiB, max_chunk_age_s=0.5,
    atomic=False)``; use as a context manager or call :meth:`finish` (idempotent).  Not
    finishing leaves a readable file without summary (every closed chunk is recoverable).
    Methods are thread-safe.

    ``compression`` ``'lz4'`` or ``'zstd'`` compresses each chunk (the MCAP chunk
    compressions that rosbag2 and Foxglove read; ``''``, the default, stores them as they
    are, as a live recording does).

    ``atomic=True`` (a batch program's output): the file is written under a hidden temporary
    name in the same directory and renamed to ``path`` by :meth:`finish`; :meth:`abort` (also
    on an exception inside the ``with`` block) removes it and leaves ``path`` untouched.

    Messages: :meth:`write` (plain data, encoded by :mod:`..encoding.cdr_dict`), :meth:`write_raw`
    (one pre-encoded CDR message), :meth:`write_raw_many` / :meth:`write_raw_rows` (many
    pre-encoded messages at once, records packed with numpy; the fast path of the replay).
    """

    def __init__(self, path, *, overwrite: bool = False, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 max_chunk_age_s: Optional[float] = 0.5, atomic: bool = False,
                 compression: str = '') -> None:
        self.path = Path(path)
        if compression not in _COMPRESS:
            raise RecordingError(f'{self.path}: compression must be one of '
                                 f'{", ".join(repr(c) for c in _COMPRESS)}, got {compression!r}')
        self.compression = compression
        self.atomic = bool(atomic)
        self._part: Optional[Path] = None
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise RecordingError(
                f'{self.path}: chunk_size must be a positive integer, got {chunk_size!r}')
        if max_chunk_age_s is not None and not (max_chunk_age_s > 0):
            raise RecordingError(
                f'{self.path}: max_chunk_age_s must be > 0 or None, got {max_chunk_age_s!r}')
        self.chunk_size = chunk_size
        self.max_chunk_age_s = None if max_chunk_age_s is None else float(max_chunk_age_s)
        try:
            if self.atomic:
                if not overwrite and self.path.exists():
                    raise FileExistsError
                self._part = self.path.with_name(
                    f'.{self.path.name}.{os.getpid()}.{secrets.token_hex(4)}.part')
                self._file = open(self._part, 'xb')
            else:
                self._file = open(self.path, 'wb' if overwrite else 'xb')
        except FileExistsError:
            raise RecordingError(f'{self.path}: file exists; refusing to overwrite '
                                 f'(pass overwrite=True)') from None
        except OSError as err:
            raise RecordingError(
                f'{self.path}: cannot create recording: {err.strerror or err}') from None
        self._lock = threading.RLock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._finished = False
        self._open_bytes = 0              # bytes of message records in the open chunk
        self._open_since: Optional[float] = None
        self._count = 0
        self._t_min = _TIME_MAX
        self._t_max = 0
        self.chunks_closed = 0
        # file and record bookkeeping
        self._pos = 0                     # bytes written to the file
        self._chunk = bytearray()         # records of the open chunk (schemas, channels, messages)
        self._chunk_msgs = 0
        self._chunk_t0 = 0
        self._chunk_t1 = 0
        self._chunk_idx: dict[int, array] = {}     # channel id -> [log time, offset, ...]
        self._schema_recs: list[bytes] = []
        self._channel_recs: list[bytes] = []
        self._chan_counts: dict[int, int] = {}     # statistics, in order of first message
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._metadata_count = 0
        try:
            self._emit(_MAGIC + _record(_OP_HEADER, _pstr(PROFILE) + _pstr(self.library())))
            self._file.flush()
        except OSError as err:
            self._file.close()
            raise RecordingError(f'{self.path}: cannot write: {err.strerror or err}') from None

    @staticmethod
    def library() -> str:
        from importlib.metadata import PackageNotFoundError, version
        parts = []
        for dist in ('hydroelastic_ros', 'mcap', 'mcap-ros2-support'):
            try:
                parts.append(f'{dist} {version(dist)}')
            except PackageNotFoundError:
                parts.append(dist)
        return '; '.join(parts)

    def _emit(self, data) -> None:
        self._file.write(data)
        self._pos += len(data)

    # -- context manager ---------------------------------------------------------------------
    def __enter__(self) -> 'McapWriter':
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None and self.atomic:
            self.abort()
        else:
            self.finish()

    def abort(self) -> None:
        """
        Give up an atomic recording: close and remove the partial file (idempotent).

        The file at ``path`` is untouched. For a non-atomic writer this is :meth:`finish`.
        """
        if not self.atomic:
            self.finish()
            return
        with self._lock:
            self.hand_over()          # finished, file closed
            self._remove_part()

    def hand_over(self) -> None:
        """
        Leave this writer to a forked child process (:class:`.background.OrderedProcess`).

        Call :meth:`flush_file` before the fork and this in the parent after it: the parent's
        copy is then finished without writing anything (its file closed, nothing buffered),
        and only the child writes, finishes or aborts the file. The parent's :meth:`abort`
        still removes an atomic writer's temporary file, for a child that died without doing
        so.
        """
        with self._lock:
            self._finished = True
            try:
                self._file.close()
            except OSError:
                pass

    def flush_file(self) -> None:
        """Flush what is written so far to the operating system (before a fork)."""
        with self._lock:
            try:
                self._file.flush()
            except OSError as err:
                raise RecordingError(f'{self.path}: write failed: {err.strerror or err}') \
                    from None

    def _remove_part(self) -> None:
        if self._part is not None:
            try:
                self._part.unlink()
            except OSError:
                pass
            self._part = None

    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def message_count(self) -> int:
        return self._count

    # -- topics ------------------------------------------------------------------------------
    def add_topic(self, topic: str, msg_type: str, qos: Any = None, *,
                  definition: Optional[str] = None, type_hash: Optional[str] = None) -> None:
        """
        Register ``topic`` with ``msg_type`` (``pkg/msg/Type``).

        ``qos``: None (``DEFAULT_QOS``), a mapping overriding some of its keys, or a list of
        such mappings (several offered profiles).  ``definition``/``type_hash`` supply the
        schema text and RIHS01 hash of a type not in :data:`SUPPORTED_TYPES`.
        """
        with self._lock:
            self._check_open()
            if not isinstance(topic, str) or not topic or any(c.isspace() for c in topic):
                raise RecordingError(f'{self.path}: invalid topic name {topic!r}')
            if (not isinstance(msg_type, str)
                    or not re.fullmatch(r'[A-Za-z]\w*/msg/[A-Za-z]\w*', msg_type)):
                raise RecordingError(
                    f'{self.path}: message type {msg_type!r} is not of the form pkg/msg/Type')
            if topic in self._topics:
                if self._topics[topic].msg_type != msg_type:
                    raise RecordingError(f'{self.path}: topic {topic} already added with type '
                                         f'{self._topics[topic].msg_type}, not {msg_type}')
                return
            if definition is None:
                if msg_type not in SCHEMAS:
                    raise RecordingError(f'{self.path}: no shipped definition for {msg_type}; '
                                         f'supported: {list(SUPPORTED_TYPES)} '
                                         '(or pass definition=)')
                definition = SCHEMAS[msg_type]
                type_hash = TYPE_HASHES[msg_type] if type_hash is None else type_hash
            profiles = qos_profiles(qos)
            try:
                encoder = encoder_for(msg_type, definition)
                fields = parse_definitions(msg_type, definition)
            except (ValueError, KeyError) as err:
                raise RecordingError(f'{self.path}: cannot parse the definition of {msg_type}: '
                                     f'{err}') from None
            schema_id = self._schemas.get(msg_type)
            if schema_id is None:
                schema_id = len(self._schema_recs) + 1
                data = definition.encode('utf-8')
                rec = _record(_OP_SCHEMA, struct.pack('<H', schema_id) + _pstr(msg_type)
                              + _pstr(SCHEMA_ENCODING) + _U32.pack(len(data)) + data)
                self._schema_recs.append(rec)
                self._chunk += rec
                self._schemas[msg_type] = schema_id
            t = _Topic()
            t.name, t.msg_type, t.encoder, t.profiles = topic, msg_type, encoder, profiles
            t.type_hash = type_hash or ''
            t.count, t.sequence, t.checked = 0, 0, False
            t.fields = fields
            t.channel_id = len(self._channel_recs) + 1
            meta = {'offered_qos_profiles': qos_yaml(profiles), 'topic_type_hash': t.type_hash}
            rec = _record(_OP_CHANNEL, struct.pack('<HH', t.channel_id, schema_id) + _pstr(topic)
                          + _pstr(MESSAGE_ENCODING) + _pmap(meta))
            self._channel_recs.append(rec)
            self._chunk += rec
            self._topics[topic] = t

    def topics(self) -> dict[str, str]:
        """{topic: msg_type} of the registered topics."""
        return {name: t.msg_type for name, t in self._topics.items()}

    # -- writing -----------------------------------------------------------------------------
    def write(self, topic: str, message: Any, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """Encode ``message`` (nested dicts/lists/numbers/str, numpy accepted) and write it."""
        t = self._topics.get(topic)
        if t is None:
            self._unknown_topic(topic)
        if not t.checked:
            bad = check_fields(t.fields, t.msg_type.replace('/msg/', '/'), message,
                               f'{self.path}: {topic}')
            if bad:
                raise RecordingError(bad)
            t.checked = True
        try:
            data = t.encoder(message)
        except Exception:  # noqa: BLE001 - retry with numpy/tuples converted, then report
            try:
                data = t.encoder(_plain(message))
            except Exception as err:  # noqa: BLE001
                raise RecordingError(f'{self.path}: cannot encode a {t.msg_type} message for '
                                     f'{topic}: {type(err).__name__}: {err}') from None
        self._add(t, data, log_time_ns, publish_time_ns)

    def write_raw(self, topic: str, data: bytes, log_time_ns: int,
                  publish_time_ns: Optional[int] = None) -> None:
        """Write an already CDR-encoded message (with its 4-byte encapsulation header)."""
        t = self._topics.get(topic)
        if t is None:
            self._unknown_topic(topic)
        self._add(t, self._raw_bytes(topic, data), log_time_ns, publish_time_ns)

    def _raw_bytes(self, topic: str, data) -> bytes:
        if type(data) is not bytes:
            if not isinstance(data, (bytes, bytearray, memoryview)):
                raise RecordingError(
                    f'{self.path}: {topic}: write_raw needs bytes, got {type(data).__name__}')
            data = bytes(data)
        if len(data) < 4 or data[0] != 0 or data[1] > 1:
            raise RecordingError(f'{self.path}: {topic}: data does not start with a CDR '
                                 f'encapsulation header ({data[:4].hex()})')
        return data

    def write_raw_many(self, topic: str, datas, log_times_ns,
                       publish_times_ns=None) -> None:
        """
        Write N pre-encoded messages on one topic, in order.

        ``datas`` is an (N, L) uint8 array (fixed length L) or a sequence of N bytes-like
        objects; times are sequences or arrays of N integers (publish times default to the
        log times). Equivalent to N calls of :meth:`write_raw`, except that the chunk age is
        checked once, at the end.
        """
        self.write_raw_rows([topic], [datas], log_times_ns, publish_times_ns)

    def write_raw_rows(self, topics: Sequence[str], datas: Sequence[Any], log_times_ns,
                       publish_times_ns=None, *, interleave: Optional[Sequence] = None) -> None:
        """
        Write N rows of pre-encoded messages.

        Row i is ``datas[0][i]`` on ``topics[0]``,
        then ``datas[1][i]`` on ``topics[1]``, ..., all with log time ``log_times_ns[i]``
        (and publish time ``publish_times_ns[i]``, default the log time).  Each ``datas[j]``
        is an (N, L_j) uint8 array or a sequence of N bytes-like objects.

        ``interleave``: single messages ``(row, topic, data, log_time_ns, publish_time_ns)``
        (publish time may be None) written just before row ``row`` (``row == N``: after the
        last row), in the order given (rows non-decreasing); their topics must not be among
        ``topics``.  The result is exactly that of the equivalent sequence of
        :meth:`write_raw` calls (same records, sequence numbers and chunk boundaries by
        size); the chunk age is checked once, at the end.
        """
        ts = []
        for topic in topics:
            t = self._topics.get(topic)
            if t is None:
                self._unknown_topic(topic)
            ts.append(t)
        m = len(ts)
        logs = self._times(log_times_ns, 'log_time_ns')
        n = int(logs.shape[0])
        pubs = (logs if publish_times_ns is None
                else self._times(publish_times_ns, 'publish_time_ns'))
        if pubs.shape != logs.shape:
            raise RecordingError(f'{self.path}: {pubs.shape[0]} publish times for {n} log times')
        if len(datas) != m:
            raise RecordingError(f'{self.path}: {len(datas)} data blocks for {m} topics')
        blocks = [self._block(topics[j], datas[j], n) for j in range(m)]
        ins = []
        row_topics = set(topics)
        last = 0
        for item in interleave or ():
            row, topic, data, lt, pt = item
            row = int(row)
            if not last <= row <= n:
                raise RecordingError(f'{self.path}: interleave rows must be non-decreasing in '
                                     f'[0, {n}], got {row} after {last}')
            last = row
            if topic in row_topics:
                raise RecordingError(f'{self.path}: interleaved topic {topic} is also a row topic')
            t = self._topics.get(topic)
            if t is None:
                self._unknown_topic(topic)
            lt, pt = self._check_times(lt, pt)
            ins.append((row, t, self._raw_bytes(topic, data), lt, pt))
        if any(b is None for b in blocks):
            # variable-length messages: the per-message path, in the same order
            with self._lock:
                self._check_open()
                k = 0
                for i in range(n + 1):
                    while k < len(ins) and ins[k][0] == i:
                        _, t, data, lt, pt = ins[k]
                        self._add_locked(t, data, lt, pt)
                        k += 1
                    if i == n:
                        break
                    li, pi = int(logs[i]), int(pubs[i])
                    for j in range(m):
                        self._add_locked(ts[j], self._raw_bytes(topics[j], datas[j][i]), li, pi)
                self._maybe_age_close()
            return
        if n == 0 and not ins:
            return
        lens = [b.shape[1] for b in blocks]
        rec_lens = [31 + L for L in lens]
        row_size = sum(rec_lens)
        pos, p = [], 0
        for r in rec_lens:
            pos.append(p)
            p += r
        tmpl = b''.join(_REC_HEAD.pack(_OP_MESSAGE, 22 + lens[j])
                        + struct.pack('<H', ts[j].channel_id)
                        + bytes(20 + lens[j]) for j in range(m))
        names, formats, offsets = [], [], []
        for j in range(m):
            names += [f's{j}', f'l{j}', f'p{j}', f'd{j}']
            formats += ['<u4', '<u8', '<u8', ('u1', (lens[j],))]
            offsets += [pos[j] + 11, pos[j] + 15, pos[j] + 23, pos[j] + 31]
        dt = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                       'itemsize': row_size})
        raw = np.empty((n, row_size), dtype=np.uint8)
        raw[...] = np.frombuffer(tmpl, dtype=np.uint8)
        rows = raw.reshape(n * row_size).view(dt)
        cids = np.array([t.channel_id for t in ts], dtype=np.int64)
        occ: dict[str, list[int]] = {}
        for j, topic in enumerate(topics):
            occ.setdefault(topic, []).append(j)
        with self._lock:
            self._check_open()
            ar = np.arange(n, dtype=np.int64)
            for topic, js in occ.items():
                t = self._topics[topic]
                mm = len(js)
                for q, j in enumerate(js):
                    rows[f's{j}'] = (t.sequence + 1 + q + mm * ar) & 0xFFFFFFFF
                t.sequence = (t.sequence + mm * n) & 0xFFFFFFFF
            for j in range(m):
                rows[f'l{j}'] = logs
                rows[f'p{j}'] = pubs
                rows[f'd{j}'] = blocks[j]
            msg_cid = np.tile(cids, n)
            msg_len = np.tile(np.array(rec_lens, dtype=np.int64), n)
            msg_log = np.repeat(logs, m)
            mem = memoryview(raw.reshape(n * row_size))
            if ins:
                pieces, prev = [], 0
                at, icid, ilen, ilog = [], [], [], []
                for row, t, data, lt, pt in ins:
                    if row > prev:
                        pieces.append(mem[prev * row_size:row * row_size])
                        prev = row
                    t.sequence = (t.sequence + 1) & 0xFFFFFFFF
                    pieces.append(_MSG_HEAD.pack(_OP_MESSAGE, 22 + len(data), t.channel_id,
                                                 t.sequence, lt, pt))
                    pieces.append(data)
                    at.append(row * m)
                    icid.append(t.channel_id)
                    ilen.append(31 + len(data))
                    ilog.append(lt)
                if prev < n:
                    pieces.append(mem[prev * row_size:])
                blob = b''.join(pieces)
                msg_cid = np.insert(msg_cid, at, icid)
                msg_len = np.insert(msg_len, at, ilen)
                msg_log = np.insert(msg_log, at, np.array(ilog, dtype=np.uint64))
            else:
                blob = mem
            self._add_block(blob, msg_cid, msg_len, msg_log)
            self._maybe_age_close()

    def _block(self, topic: str, data, n: int):
        """(n, L) uint8 array of fixed-length CDR messages, or None (variable lengths)."""
        if isinstance(data, np.ndarray):
            if data.dtype != np.uint8 or data.ndim != 2 or data.shape[0] != n:
                raise RecordingError(f'{self.path}: {topic}: expected a ({n}, L) uint8 array, got '
                                     f'{data.dtype} {data.shape}')
            arr = data
        else:
            items = list(data)
            if len(items) != n:
                raise RecordingError(f'{self.path}: {topic}: {len(items)} messages for {n} times')
            for d in items:
                if not isinstance(d, (bytes, bytearray, memoryview)):
                    raise RecordingError(f'{self.path}: {topic}: write_raw needs bytes, got '
                                         f'{type(d).__name__}')
            sizes = {len(d) for d in items}
            if len(sizes) > 1:
                return None
            size = sizes.pop() if sizes else 4
            arr = np.frombuffer(b''.join(bytes(d) for d in items), dtype=np.uint8).reshape(n, size)
        if n and (arr.shape[1] < 4 or np.any(arr[:, 0] != 0) or np.any(arr[:, 1] > 1)):
            bad = bytes(arr[np.flatnonzero((arr[:, 0] != 0) | (arr[:, 1] > 1))[0], :4]) \
                if arr.shape[1] >= 4 else bytes(arr[0])
            raise RecordingError(f'{self.path}: {topic}: data does not start with a CDR '
                                 f'encapsulation header ({bad.hex()})')
        return arr

    def _times(self, values, name: str) -> np.ndarray:
        a = np.asarray(values)
        if a.ndim != 1:
            raise RecordingError(f'{self.path}: {name}: expected a 1-D sequence of times')
        if a.dtype.kind == 'u':
            return a.astype(np.uint64)
        if a.dtype.kind in 'iO' or a.dtype.kind == 'f' or a.size == 0:
            if a.size == 0:
                return np.zeros(0, dtype=np.uint64)
            try:
                if a.dtype.kind == 'f':
                    if not np.all(np.isfinite(a)) or np.any(a != np.floor(a)):
                        raise ValueError
                    iv = [int(v) for v in a]
                elif a.dtype.kind == 'O':
                    iv = [self._time(v, name) for v in a]
                else:
                    iv = None
            except (ValueError, OverflowError):
                raise RecordingError(f'{self.path}: {name} must be integers (ns)') from None
            if iv is not None:
                if any(not 0 <= v <= _U64_MAX for v in iv):
                    raise RecordingError(f'{self.path}: time stamps must be in [0, 2^64) ns')
                return np.array(iv, dtype=np.uint64)
            if a.min() < 0:
                raise RecordingError(
                    f'{self.path}: time stamps must be in [0, 2^64) ns, got {int(a.min())}')
            return a.astype(np.uint64)
        raise RecordingError(f'{self.path}: {name} must be integers (ns), got {a.dtype}')

    def _unknown_topic(self, topic):
        if self._finished:
            raise RecordingError(f'{self.path}: writer is finished')
        raise RecordingError(f'{self.path}: topic {topic!r} was not added (call add_topic first)')

    def _check_times(self, log_time_ns, publish_time_ns) -> tuple[int, int]:
        if type(log_time_ns) is not int:
            log_time_ns = self._time(log_time_ns, 'log_time_ns')
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        elif type(publish_time_ns) is not int:
            publish_time_ns = self._time(publish_time_ns, 'publish_time_ns')
        if not (0 <= log_time_ns <= _U64_MAX and 0 <= publish_time_ns <= _U64_MAX):
            raise RecordingError(f'{self.path}: time stamps must be in [0, 2^64) ns, got '
                                 f'{log_time_ns}, {publish_time_ns}')
        return log_time_ns, publish_time_ns

    def _add(self, t: _Topic, data: bytes, log_time_ns: int,
             publish_time_ns: Optional[int]) -> None:
        log_time_ns, publish_time_ns = self._check_times(log_time_ns, publish_time_ns)
        with self._lock:
            self._check_open()
            self._add_locked(t, data, log_time_ns, publish_time_ns)
            self._maybe_age_close()

    def _add_locked(self, t: _Topic, data: bytes, log_t: int, pub_t: int) -> None:
        t.sequence = seq = (t.sequence + 1) & 0xFFFFFFFF
        cid = t.channel_id
        chunk = self._chunk
        off = len(chunk)
        chunk += _MSG_HEAD.pack(_OP_MESSAGE, 22 + len(data), cid, seq, log_t, pub_t)
        chunk += data
        idx = self._chunk_idx.get(cid)
        if idx is None:
            idx = self._chunk_idx[cid] = array('Q')
        idx.append(log_t)
        idx.append(off)
        if self._chunk_msgs:
            if log_t < self._chunk_t0:
                self._chunk_t0 = log_t
            if log_t > self._chunk_t1:
                self._chunk_t1 = log_t
        else:
            self._chunk_t0 = self._chunk_t1 = log_t
        self._chunk_msgs += 1
        self._chan_counts[cid] = self._chan_counts.get(cid, 0) + 1
        t.count += 1
        self._count += 1
        if log_t < self._t_min:
            self._t_min = log_t
        if log_t > self._t_max:
            self._t_max = log_t
        self._open_bytes += 31 + len(data)
        if self._open_since is None:
            self._open_since = time.monotonic()
        if self._open_bytes > self.chunk_size:
            self._close_chunk()

    def _add_block(self, blob, cids: np.ndarray, lens: np.ndarray, logs: np.ndarray) -> None:
        """
        Append complete message records, closing chunks by size exactly as message by message.

        ``blob`` holds them in file order; channel ids, record lengths and log times are
        given per message.
        """
        n = int(lens.shape[0])
        if n == 0:
            return
        ends = np.cumsum(lens)
        starts = ends - lens
        by_cid = {t.channel_id: t for t in self._topics.values()}
        a = 0
        while a < n:
            base = int(starts[a])
            room = self.chunk_size - self._open_bytes
            j = int(np.searchsorted(ends, base + room, side='right'))   # first with open > size
            b = n if j >= n else j + 1
            if self._open_since is None:
                self._open_since = time.monotonic()
            b0, b1 = base, int(ends[b - 1])
            off0 = len(self._chunk)
            self._chunk += blob[b0:b1]
            pc, pl = cids[a:b], logs[a:b]
            po = (starts[a:b] - b0 + off0).astype(np.uint64)
            uniq, first, counts = np.unique(pc, return_index=True, return_counts=True)
            lmin, lmax = int(pl.min()), int(pl.max())
            if self._chunk_msgs:
                self._chunk_t0 = min(self._chunk_t0, lmin)
                self._chunk_t1 = max(self._chunk_t1, lmax)
            else:
                self._chunk_t0, self._chunk_t1 = lmin, lmax
            self._chunk_msgs += b - a
            for u in np.argsort(first, kind='stable'):
                cid = int(uniq[u])
                cnt = int(counts[u])
                if len(uniq) == 1:
                    sel_l, sel_o = pl, po
                else:
                    mask = pc == cid
                    sel_l, sel_o = pl[mask], po[mask]
                pairs = np.empty((cnt, 2), dtype=np.uint64)
                pairs[:, 0] = sel_l
                pairs[:, 1] = sel_o
                idx = self._chunk_idx.get(cid)
                if idx is None:
                    idx = self._chunk_idx[cid] = array('Q')
                idx.frombytes(pairs.tobytes())
                self._chan_counts[cid] = self._chan_counts.get(cid, 0) + cnt
                by_cid[cid].count += cnt
            self._count += b - a
            self._t_min = min(self._t_min, lmin)
            self._t_max = max(self._t_max, lmax)
            self._open_bytes += b1 - b0
            if self._open_bytes > self.chunk_size:
                self._close_chunk()
            a = b

    def _maybe_age_close(self) -> None:
        if self.max_chunk_age_s is not None and self._open_since is not None and \
                time.monotonic() - self._open_since >= self.max_chunk_age_s:
            self._close_chunk()

    def _time(self, value, name) -> int:
        try:
            iv = int(value)
        except (TypeError, ValueError):
            raise RecordingError(f'{self.path}: {name} must be an integer number of ns, '
                                 f'got {value!r}') from None
        if iv != value:
            raise RecordingError(
                f'{self.path}: {name} must be an integer number of ns, got {value!r}')
        return iv

    def _write_chunk(self) -> None:
        """Chunk record, its message indexes and its chunk index (if it holds messages)."""
        if not self._chunk_msgs:
            return
        data = self._chunk
        size = len(data)
        t0, t1 = self._chunk_t0, self._chunk_t1
        start = self._pos
        comp = self.compression.encode('ascii')
        records = _COMPRESS[self.compression](data) if comp else data
        stored = len(records)
        head = (struct.pack('<BQQQQI', _OP_CHUNK, 8 + 8 + 8 + 4 + 4 + len(comp) + 8 + stored,
                            t0, t1, size, zlib.crc32(data))
                + _U32.pack(len(comp)) + comp + struct.pack('<Q', stored))
        self._emit(head)
        self._emit(records)
        chunk_length = len(head) + stored
        mi_start = pos = self._pos
        recs, offs = [], []
        for cid, idx in self._chunk_idx.items():
            body = _u64_pairs(idx)
            rec = struct.pack('<BQHI', _OP_MESSAGE_INDEX, 6 + len(body), cid, len(body)) + body
            offs.append(struct.pack('<HQ', cid, pos))
            pos += len(rec)
            recs.append(rec)
        self._emit(b''.join(recs))
        body = (struct.pack('<QQQQI', t0, t1, start, chunk_length, 10 * len(offs)) + b''.join(offs)
                + struct.pack('<QI', pos - mi_start, len(comp)) + comp
                + struct.pack('<QQ', stored, size))
        self._chunk_indexes.append(_record(_OP_CHUNK_INDEX, body))
        self._chunk = bytearray()
        self._chunk_msgs = 0
        self._chunk_idx = {}

    def _close_chunk(self) -> None:
        try:
            self._write_chunk()       # closes the chunk, writes its message indexes, flushes
            self._file.flush()
        except OSError as err:
            raise RecordingError(f'{self.path}: write failed: {err.strerror or err}') from None
        if self._open_since is not None:
            self.chunks_closed += 1
        self._open_bytes = 0
        self._open_since = None

    def flush(self) -> None:
        """
        Close the open chunk if it is older than ``max_chunk_age_s`` (call from a timer).

        Cheap when there is nothing to do.
        """
        with self._lock:
            if self._finished or self._open_since is None:
                return
            if (self.max_chunk_age_s is None
                    or time.monotonic() - self._open_since >= self.max_chunk_age_s):
                self._close_chunk()

    # -- finishing ---------------------------------------------------------------------------
    def bag_metadata_yaml(self) -> str:
        """Return the rosbag2 ``serialized_metadata`` of what was written so far."""
        return bag_metadata_yaml(self.path.name, list(self._topics.values()), self._count,
                                 self._t_min, self._t_max)

    def _metadata_record(self, name: str, items: Mapping[str, str]) -> None:
        rec = _record(_OP_METADATA, _pstr(name) + _pmap(items))
        offset = self._pos
        self._emit(rec)
        self._metadata_count += 1
        self._metadata_indexes.append(_record(_OP_METADATA_INDEX,
                                              struct.pack('<QQ', offset, len(rec)) + _pstr(name)))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """
        Write a Metadata record now; ``data`` maps strings to strings.

        The open chunk is closed first, so that the record survives a crash.
        """
        if name == BAG_METADATA_NAME:
            raise RecordingError(f'{self.path}: metadata name {name!r} is reserved for rosbag2')
        items = {str(k): str(v) for k, v in data.items()}
        with self._lock:
            self._check_open()
            try:
                self._close_chunk()
                self._metadata_record(name, items)
                self._file.flush()
            except OSError as err:
                raise RecordingError(f'{self.path}: cannot write: {err.strerror or err}') from None

    def _summary(self, summary_start: int) -> bytes:
        groups = []
        stats = struct.pack('<QHIIIIQQ', self._count, len(self._schema_recs),
                            len(self._channel_recs),
                            0, self._metadata_count, len(self._chunk_indexes),
                            self._t_min if self._count else 0, self._t_max if self._count else 0)
        stats += _U32.pack(10 * len(self._chan_counts)) + b''.join(
            struct.pack('<HQ', cid, c) for cid, c in self._chan_counts.items())
        for op, recs in ((_OP_SCHEMA, self._schema_recs), (_OP_CHANNEL, self._channel_recs),
                         (_OP_STATISTICS, [_record(_OP_STATISTICS, stats)]),
                         (_OP_CHUNK_INDEX, self._chunk_indexes), (_OP_ATTACHMENT_INDEX, []),
                         (_OP_METADATA_INDEX, self._metadata_indexes)):
            groups.append((op, b''.join(recs)))
        out, offsets, pos = [], [], summary_start
        for op, data in groups:
            offsets.append(_record(_OP_SUMMARY_OFFSET, struct.pack('<BQQ', op, pos, len(data))))
            out.append(data)
            pos += len(data)
        return b''.join(out), pos, b''.join(offsets)

    def finish(self) -> None:
        """
        Close the open chunk, write the rosbag2 metadata record and the summary, close the file.

        Idempotent.
        """
        with self._lock:
            if self._finished:
                return
            self._finished = True
            try:
                self._write_chunk()
                self._metadata_record(BAG_METADATA_NAME,
                                      {'serialized_metadata': self.bag_metadata_yaml()})
                self._emit(_record(_OP_DATA_END, _U32.pack(0)))
                summary_start = self._pos
                groups, offset_start, offsets = self._summary(summary_start)
                summary = groups + offsets
                crc = zlib.crc32(summary)
                crc = zlib.crc32(
                    struct.pack('<BQQQ', _OP_FOOTER, 20, summary_start, offset_start), crc)
                self._emit(summary)
                self._emit(struct.pack('<BQQQI', _OP_FOOTER, 20, summary_start, offset_start, crc))
                self._emit(_MAGIC)
                self._file.flush()
                self._file.close()
                if self._part is not None:
                    os.replace(self._part, self.path)
                    self._part = None
            except OSError as err:
                raise RecordingError(f'{self.path}: finishing failed: {err.strerror or err}') \
                    from None
            finally:
                try:
                    self._file.close()
                except OSError:
                    pass
                self._remove_part()

    def _check_open(self) -> None:
        if self._finished:
            raise RecordingError(f'{self.path}: writer is finished')
