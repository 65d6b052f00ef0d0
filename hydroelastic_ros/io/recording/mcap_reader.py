"""
Tolerant reading of rosbag2 MCAP recordings, with the ``mcap`` library's stream reader.

Records are parsed by :class:`mcap.stream_reader.StreamReader`, except the message records
inside a chunk (one ``struct`` call each, for speed); this module adds what a replay of a
damaged recording needs:

* every allocation is bounded by the file's real size: a record length, a string or a chunk's
  uncompressed size that runs past what is left of the file (or of the chunk) is damage, not
  a request for memory;
* chunks are decompressed here (zstd, lz4; output bounded by the chunk's declared size) and
  their CRC checked, so that a damaged chunk is reported as such;
* damage ends the read: the messages before it are yielded, then the damage is reported as one
  line, a :class:`RecordingTruncatedWarning` (or ``on_warning``) when the file ends early, a
  :class:`~hydroelastic_ros.io.errors.RecordingError` otherwise;
* the profile and the schema/message encodings are checked (rosbag2: ``ros2``, ``ros2msg``,
  ``cdr``), and messages are decoded with ``mcap_ros2.decoder.DecoderFactory``.

See doc/design.md §5 for the recording format.
"""
from __future__ import annotations

import os
from pathlib import Path
import struct
from typing import Any, Callable, Iterable, Iterator, Optional
import warnings
import zlib

from hydroelastic_ros.io.errors import RecordingError
from hydroelastic_ros.io.recording.rosbag2 import MESSAGE_ENCODING, PROFILE, SCHEMA_ENCODING

__all__ = ['ReadReport', 'RecordedMessage', 'RecordingTruncatedWarning', 'list_topics',
           'read_messages']

_MAGIC = b'\x89MCAP0\r\n'
_RECORD_HEAD = struct.Struct('<BQ')      # opcode, record length
_MESSAGE_HEAD = struct.Struct('<HIQQ')   # channel id, sequence, log time, publish time
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x03, 0x04, 0x05


class RecordingTruncatedWarning(UserWarning):
    """A recording was not finished (or was cut); the messages before the damage were read."""


class ReadReport:
    """
    What :func:`read_messages` found; filled in while iterating.

    ``messages``: number yielded; ``truncated``: True if the file ends before its footer;
    ``reason``: why (None if complete); ``profile``/``library``: from the header;
    ``metadata``: {name: {key: value}} of the metadata records read; ``chunks``: chunks read;
    ``bytes_used``: end offset of the last complete record.
    """

    def __init__(self) -> None:
        self.path: Optional[str] = None
        self.messages = 0
        self.chunks = 0
        self.truncated = False
        self.complete = False
        self.reason: Optional[str] = None
        self.profile: Optional[str] = None
        self.library: Optional[str] = None
        self.metadata: dict[str, dict[str, str]] = {}
        self.bytes_total = 0
        self.bytes_used = 0

    def __repr__(self) -> str:
        return (f'ReadReport(path={self.path!r}, messages={self.messages}, chunks={self.chunks}, '
                f'truncated={self.truncated}, reason={self.reason!r})')


class RecordedMessage:
    """
    One recorded message.

    ``topic``, ``msg_type``, ``log_time_ns``, ``publish_time_ns``, ``sequence``, ``data`` (raw
    CDR bytes); :meth:`decode` gives an object with attribute access (``mcap_ros2``'s
    decoder); ``decoded`` is the same, cached.
    """

    __slots__ = ('topic', 'msg_type', 'log_time_ns', 'publish_time_ns', 'sequence', 'data',
                 '_decoder', '_path', '_decoded')

    def __init__(self, topic: str, msg_type: str, log_time_ns: int, publish_time_ns: int,
                 sequence: int, data: bytes, decoder: Callable, path: Path) -> None:
        self.topic = topic
        self.msg_type = msg_type
        self.log_time_ns = log_time_ns
        self.publish_time_ns = publish_time_ns
        self.sequence = sequence
        self.data = data
        self._decoder = decoder
        self._path = path
        self._decoded = None

    def decode(self) -> Any:
        """Decode the CDR payload (RecordingError naming the message if it is malformed)."""
        try:
            return self._decoder(self.data)
        except Exception as err:  # noqa: BLE001 - any malformed payload
            raise RecordingError(f'{self._path}: cannot decode a {self.msg_type} message on '
                                 f'{self.topic} at log time {self.log_time_ns}: '
                                 f'{type(err).__name__}') from None

    @property
    def decoded(self) -> Any:
        """Return the decoded message, decoded once."""
        if self._decoded is None:
            self._decoded = self.decode()
        return self._decoded

    def __repr__(self) -> str:
        return (f'RecordedMessage(topic={self.topic!r}, msg_type={self.msg_type!r}, '
                f'log_time_ns={self.log_time_ns}, {len(self.data)} bytes)')


class _Truncated(Exception):
    """The data ends inside a record."""


class _Corrupt(Exception):
    """A record is malformed."""


def _encoding_problem(channel, schema) -> str:
    """Return why a channel is not ROS 2 (ros2msg schema, cdr messages), or '' if it is."""
    if schema.encoding != SCHEMA_ENCODING:
        return (f'topic {channel.topic}: schema encoding {schema.encoding!r}, expected '
                f'{SCHEMA_ENCODING!r}')
    if channel.message_encoding != MESSAGE_ENCODING:
        return (f'topic {channel.topic}: message encoding {channel.message_encoding!r}, '
                f'expected {MESSAGE_ENCODING!r}')
    return ''


class _WrongEncoding(Exception):
    """A channel is not ros2msg/cdr."""


class _Bounded:
    """
    A read-only view of ``[pos, end)`` of a binary stream that never over-reads.

    A read that asks for more than is left raises ``short`` (the record runs past the end)
    before anything is allocated; a one-byte read exactly at the end (the next record's
    opcode) raises :class:`EOFError`, the clean end.
    """

    def __init__(self, f, end: int, short: type) -> None:
        self._f = f
        self._end = end
        self._short = short

    def left(self) -> int:
        return self._end - self._f.tell()

    def read(self, n: int = -1) -> bytes:
        left = self.left()
        if n < 0:
            raise _Corrupt(f'a record length is {n} bytes short of its fixed fields')
        if n > left:
            if left == 0 and n == 1:
                raise EOFError
            raise self._short(f'a record needs {n} bytes, {left} are left')
        return self._f.read(n)


class _BoundedBytes:
    """:class:`_Bounded` over bytes in memory (a chunk's records): the same contract, faster."""

    __slots__ = ('_data', '_pos', '_end', '_short')

    def __init__(self, data: bytes, short: type) -> None:
        self._data = data
        self._pos = 0
        self._end = len(data)
        self._short = short

    def read(self, n: int = -1) -> bytes:
        pos = self._pos
        end = pos + n
        if n < 0:
            raise _Corrupt(f'a record length is {n} bytes short of its fixed fields')
        if end > self._end:
            left = self._end - pos
            if left == 0 and n == 1:
                raise EOFError
            raise self._short(f'a record needs {n} bytes, {left} are left')
        self._pos = end
        return self._data[pos:end]


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    """Chunk data, never more than ``size`` + 1 bytes produced (a bomb or a bad size fails)."""
    if compression == '':
        return data
    if compression == 'zstd':
        try:
            import zstandard
        except ImportError:
            raise _Corrupt('chunk is zstd-compressed and the zstandard package is missing') \
                from None
        try:
            out = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        except zstandard.ZstdError as err:
            raise _Corrupt(f'corrupt zstd chunk ({err})') from None
    elif compression == 'lz4':
        try:
            import lz4.frame
        except ImportError:
            raise _Corrupt('chunk is lz4-compressed and the lz4 package is missing') from None
        try:
            out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
        except RuntimeError as err:
            raise _Corrupt(f'corrupt lz4 chunk ({err})') from None
    else:
        raise _Corrupt(f'unsupported chunk compression {compression!r}')
    if len(out) != size:
        raise _Corrupt(f'chunk decompresses to {len(out)} bytes, its header says {size}')
    return out


class _Scanner:
    """Walks the data section of one file with StreamReader, chunks expanded."""

    def __init__(self, path: Path, report: ReadReport, topics: Optional[set],
                 want_messages: bool) -> None:
        from mcap_ros2.decoder import DecoderFactory
        self.path = path
        self.report = report
        self.topics = topics
        self.want = want_messages
        self.schemas: dict[int, Any] = {}
        self.channels: dict[int, tuple[str, int, str]] = {}   # id -> (topic, schema id, type)
        self.decoders: dict[int, Callable] = {}
        self.factory = DecoderFactory()

    def _schema(self, rec) -> None:
        self.schemas[rec.id] = rec

    def _channel(self, rec) -> None:
        schema = self.schemas.get(rec.schema_id)
        if schema is None:
            raise _Corrupt(f'channel {rec.topic} refers to unknown schema id {rec.schema_id}')
        problem = _encoding_problem(rec, schema)
        if problem:
            raise _WrongEncoding(problem)
        self.channels[rec.id] = (rec.topic, rec.schema_id, schema.name)

    def _decoder(self, sid: int) -> Callable:
        dec = self.decoders.get(sid)
        if dec is None:
            schema = self.schemas[sid]
            try:
                dec = self.factory.decoder_for(MESSAGE_ENCODING, schema)
            except Exception as err:  # noqa: BLE001 - any parse failure of the schema text
                raise _Corrupt(f'cannot parse the schema of {schema.name}: '
                               f'{type(err).__name__}') from None
            if dec is None:
                raise _Corrupt(f'no decoder for schema {schema.name}')
            self.decoders[sid] = dec
        return dec

    def _message(self, rec) -> Optional[RecordedMessage]:
        ch = self.channels.get(rec.channel_id)
        if ch is None:
            raise _Corrupt(f'message refers to unknown channel id {rec.channel_id}')
        topic, sid, name = ch
        if self.topics is not None and topic not in self.topics:
            return None
        return RecordedMessage(topic, name, rec.log_time, rec.publish_time, rec.sequence,
                               bytes(rec.data), self._decoder(sid), self.path)

    def _records(self, stream, end: int, short: type) -> Iterator[Any]:
        """Yield the records of ``stream`` up to byte ``end`` (a bytes object: in memory)."""
        from mcap.exceptions import McapError
        from mcap.stream_reader import StreamReader
        source = _BoundedBytes(stream, short) if isinstance(stream, bytes) else \
            _Bounded(stream, end, short)
        reader = StreamReader(source, skip_magic=True, emit_chunks=True)
        try:
            yield from reader.records
        except EOFError:
            return
        except (McapError, struct.error, UnicodeDecodeError, ValueError, KeyError) as err:
            raise _Corrupt(f'malformed record ({type(err).__name__}: {err})') from None

    def _chunk(self, chunk) -> list:
        if chunk.uncompressed_size > 1 << 32:
            raise _Corrupt(f'chunk claims {chunk.uncompressed_size} bytes uncompressed')
        data = _decompress(chunk.compression, chunk.data, chunk.uncompressed_size)
        if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
            raise _Corrupt('chunk CRC mismatch (corrupt chunk)')
        return self._chunk_records(bytes(data))

    def _chunk_records(self, data: bytes) -> list:
        """
        Return the messages of a chunk's records (its schemas and channels taken in order).

        Message records, nearly all of a chunk, are split here with one ``struct`` call each
        (a sixth of the cost of the library's stream reader, measured on a 600 s replay
        input); any other record goes through :meth:`_records` on its own bytes, as before.
        A record cut by the chunk's end, or shorter than its fixed fields, is damage.
        """
        from mcap.records import Channel, Schema
        out = []
        n = len(data)
        off = 0
        head, msg = _RECORD_HEAD, _MESSAGE_HEAD
        want = self.want
        channels, topics = self.channels, self.topics
        while off < n:
            if n - off < head.size:
                raise _Corrupt(f'malformed record (a record header needs {head.size} bytes, '
                               f'{n - off} are left in the chunk)')
            op, length = head.unpack_from(data, off)
            start = off + head.size
            end = start + length
            if end > n:
                raise _Corrupt(f'malformed record (a record needs {length} bytes, '
                               f'{n - start} are left in the chunk)')
            if op == _OP_MESSAGE:
                if length < msg.size:
                    raise _Corrupt(f'malformed record (a message record of {length} bytes is '
                                   f'shorter than its {msg.size} bytes of fixed fields)')
                if want:
                    cid, seq, log_t, pub_t = msg.unpack_from(data, start)
                    ch = channels.get(cid)
                    if ch is None:
                        raise _Corrupt(f'message refers to unknown channel id {cid}')
                    topic, sid, name = ch
                    if topics is None or topic in topics:
                        out.append(RecordedMessage(topic, name, log_t, pub_t, seq,
                                                   data[start + msg.size:end],
                                                   self._decoder(sid), self.path))
            elif op in (_OP_SCHEMA, _OP_CHANNEL):
                for rec in self._records(data[off:end], end - off, _Corrupt):
                    if isinstance(rec, Schema):
                        self._schema(rec)
                    elif isinstance(rec, Channel):
                        self._channel(rec)
            off = end
        return out

    def run(self, f) -> Iterator[RecordedMessage]:
        """Yield the messages of the data section; raise at the first damage."""
        from mcap.records import (Channel, Chunk, DataEnd, Footer, Header, Message, Metadata,
                                  Schema)
        rep = self.report
        size = rep.bytes_total
        f.seek(0)
        _check_start(f, self.path, rep)
        rep.bytes_used = f.tell()
        data_end = False
        plain = False       # a message record seen outside the chunks
        for rec in self._records(f, size, _Truncated):
            if isinstance(rec, Chunk):
                if plain:
                    raise _Corrupt('a chunk after message records outside chunks')
                msgs = self._chunk(rec)
                rep.chunks += 1
                for m in msgs:
                    rep.messages += 1
                    yield m
            elif isinstance(rec, Message):
                # writers put every message in a chunk or none: a message record between
                # chunks is a damaged record (e.g. a message index whose opcode flipped)
                if rep.chunks:
                    raise _Corrupt('a message record outside the chunks of a chunked file')
                plain = True
                if self.want:
                    m = self._message(rec)
                    if m is not None:
                        rep.messages += 1
                        yield m
            elif isinstance(rec, Schema):
                self._schema(rec)
            elif isinstance(rec, Channel):
                self._channel(rec)
            elif isinstance(rec, Metadata):
                rep.metadata[rec.name] = dict(rec.metadata)
            elif isinstance(rec, Header):
                raise _Corrupt('a second header record')
            elif isinstance(rec, DataEnd):
                data_end = True
            elif isinstance(rec, Footer):
                if f.read(8) != _MAGIC:
                    raise _Truncated('the closing magic is missing (all messages present)')
                rep.complete = True
                rep.bytes_used = f.tell()
                return
            rep.bytes_used = f.tell()
        raise _Truncated('summary section is cut (all messages present)'
                         if data_end else 'file ends without a footer')


def _check_start(f, path: Path, rep: ReadReport) -> None:
    magic = f.read(8)
    if not magic:
        raise RecordingError(f'{path}: empty file, not an MCAP recording')
    if magic != _MAGIC:
        raise RecordingError(f'{path}: not an MCAP file (bad magic {magic[:8].hex()})')
    head = f.read(9)
    if len(head) < 9:
        raise RecordingError(f'{path}: truncated inside the MCAP header; nothing to recover')
    if head[0] != 0x01:
        raise RecordingError(f'{path}: malformed MCAP file (first record is not a header)')
    (length,) = struct.unpack_from('<Q', head, 1)
    if length > rep.bytes_total - 17:
        raise RecordingError(f'{path}: truncated inside the MCAP header; nothing to recover')
    body = f.read(length)
    try:
        strings, off = [], 0
        for _ in range(2):
            (n,) = struct.unpack_from('<I', body, off)
            if off + 4 + n > len(body):
                raise ValueError
            strings.append(body[off + 4:off + 4 + n].decode('utf-8'))
            off += 4 + n
    except (struct.error, UnicodeDecodeError, ValueError):
        raise RecordingError(f'{path}: malformed MCAP header record') from None
    rep.profile, rep.library = strings
    if rep.profile != PROFILE:
        raise RecordingError(f'{path}: MCAP profile is {rep.profile!r}, expected {PROFILE!r} '
                             f'(rosbag2)')


def _open(path, rep: ReadReport) -> tuple[Path, Any]:
    p = Path(path)
    try:
        f = open(p, 'rb')
    except FileNotFoundError:
        raise RecordingError(f'{p}: no such recording') from None
    except IsADirectoryError:
        raise RecordingError(f'{p}: is a directory, not an MCAP file') from None
    except OSError as err:
        raise RecordingError(f'{p}: cannot open: {err.strerror or err}') from None
    try:
        f.seek(0, os.SEEK_END)
        rep.bytes_total = f.tell()
        f.seek(0)
        rep.path = str(p)
        _check_start(f, p, rep)
    except BaseException:
        f.close()
        raise
    return p, f


def _warn(on_warning: Optional[Callable[[str], None]], message: str) -> None:
    if on_warning is not None:
        on_warning(message)
    else:
        warnings.warn(message, RecordingTruncatedWarning, stacklevel=3)


def _walk(p: Path, f, scanner: _Scanner, report: ReadReport, allow_truncated: bool,
          on_warning) -> Iterator[RecordedMessage]:
    try:
        yield from scanner.run(f)
    except _Truncated as err:
        report.truncated = True
        report.reason = str(err)
        msg = (f'{p}: recording is truncated ({err}); recovered {report.messages} messages '
               f'from {report.chunks} complete chunks')
        if not allow_truncated:
            raise RecordingError(msg) from None
        _warn(on_warning, msg)
    except (_Corrupt, _WrongEncoding) as err:
        raise RecordingError(f'{p}: {err} (after byte {report.bytes_used}, '
                             f'{report.messages} messages read)') from None
    except MemoryError:
        raise RecordingError(f'{p}: a record is too large to read (corrupt file?)') from None
    except OSError as err:
        raise RecordingError(f'{p}: read failed: {err.strerror or err}') from None
    finally:
        f.close()


def read_messages(path, topics: Optional[Iterable[str]] = None, *, allow_truncated: bool = True,
                  report: Optional[ReadReport] = None,
                  on_warning: Optional[Callable[[str], None]] = None
                  ) -> Iterator[RecordedMessage]:
    """
    Iterate over the messages of a recording in file order.

    The file is opened and its magic, header and profile checked before this returns
    (RecordingError).  A file that ends early (never finished, or cut) yields every message of
    its complete chunks, then reports the truncation through ``on_warning(message)`` (default:
    a :class:`RecordingTruncatedWarning`) and fills ``report``; with ``allow_truncated=False``
    it raises RecordingError instead.  A corrupt chunk (CRC, compression), a wrong schema or
    message encoding, or a malformed record raises RecordingError when reached, after the
    messages before it.
    """
    rep = report if report is not None else ReadReport()
    p, f = _open(path, rep)
    wanted = None if topics is None else {topics} if isinstance(topics, str) else set(topics)
    return _walk(p, f, _Scanner(p, rep, wanted, want_messages=True), rep, allow_truncated,
                 on_warning)


def _add_topic(out: dict, p: Path, topic: str, name: str) -> None:
    if out.get(topic, name) != name:
        raise RecordingError(f'{p}: topic {topic} is recorded with two types, {out[topic]} '
                             f'and {name}')
    out[topic] = name


def _summary_topics(p: Path, f) -> Optional[dict[str, str]]:
    """Topics from the summary section (mcap's seeking reader), or None if unusable."""
    from mcap.reader import make_reader
    try:
        f.seek(0)
        summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - any damage: scan the data section instead
        return None
    if summary is None:
        return None
    out: dict[str, str] = {}
    for ch in summary.channels.values():
        schema = summary.schemas.get(ch.schema_id)
        if schema is None:
            return None
        problem = _encoding_problem(ch, schema)
        if problem:
            raise RecordingError(f'{p}: {problem}')
        _add_topic(out, p, ch.topic, schema.name)
    return out


def list_topics(path, *, on_warning: Optional[Callable[[str], None]] = None) -> dict[str, str]:
    """
    Map each topic of a recording to its message type.

    From the summary section, or by scanning an unfinished file (then the truncation is
    reported as in :func:`read_messages`).
    """
    rep = ReadReport()
    p, f = _open(path, rep)
    try:
        topics = _summary_topics(p, f)
    except BaseException:
        f.close()
        raise
    if topics is not None:
        f.close()
        return topics
    scanner = _Scanner(p, rep, None, want_messages=False)
    for _ in _walk(p, f, scanner, rep, True, on_warning):
        pass
    out: dict[str, str] = {}
    for topic, _sid, name in scanner.channels.values():
        _add_topic(out, p, topic, name)
    return out
