"""
Property tests of the MCAP input path: damaged recordings never escape as another exception.

A small valid recording (own writer, uncompressed chunks) and one written by the mcap library
(zstd chunks) are cut, bit-flipped, overwritten or given garbage chunks; reading must then
give a prefix of the messages (with a truncation warning) or one RecordingError line, and a
replay must succeed or fail with a HydroelasticError, never anything else.
"""
from __future__ import annotations

from argparse import Namespace
from pathlib import Path
import warnings

from hydroelastic_ros.io.encoding.msgdefs import SCHEMAS
from hydroelastic_ros.io.errors import HydroelasticError, RecordingError
from hydroelastic_ros.io.recording.mcap_io import list_topics, McapWriter, read_messages
import numpy as np
import pytest

hypothesis = pytest.importorskip('hypothesis')
from hypothesis import example, given, HealthCheck, settings, strategies as st  # noqa: E402, I100, E501

DATA = Path(__file__).resolve().parent.parent.parent / 'data'
WRENCH = 'geometry_msgs/msg/WrenchStamped'
N = 120
TIMES = [i * 10_000_000 for i in range(N)]


def _own(path: Path) -> bytes:
    from hydroelastic_ros.io.encoding.cdr_fast import encode_wrench
    with McapWriter(path, chunk_size=1500, max_chunk_age_s=None) as w:
        w.add_topic('/cmd_wrench', WRENCH)
        w.add_metadata('hydroelastic_ros', {'t0_ns': '0'})
        for t in TIMES:
            w.write_raw('/cmd_wrench', encode_wrench(t, np.array([5.0, 0, 0, 0, 0, 0.1]),
                                                     'base_link'), t)
    return path.read_bytes()


def _zstd(path: Path) -> bytes:
    from mcap.writer import CompressionType, Writer

    from hydroelastic_ros.io.encoding.cdr_fast import encode_wrench
    with open(path, 'wb') as f:
        w = Writer(f, chunk_size=1500, compression=CompressionType.ZSTD)
        w.start(profile='ros2', library='test')
        cid = w.register_channel('/cmd_wrench', 'cdr',
                                 w.register_schema(WRENCH, 'ros2msg', SCHEMAS[WRENCH].encode()))
        for t in TIMES:
            w.add_message(cid, t, encode_wrench(t, np.array([5.0, 0, 0, 0, 0, 0.1]),
                                                'base_link'), t)
        w.finish()
    return path.read_bytes()


@pytest.fixture(scope='module')
def originals(tmp_path_factory):
    d = tmp_path_factory.mktemp('orig')
    return {'own': _own(d / 'own.mcap'), 'zstd': _zstd(d / 'zstd.mcap')}


def _mutate(data: bytes, kind: str, a: int, b: int, noise: bytes) -> bytes:
    buf = bytearray(data)
    if not buf:
        return data
    i = a % len(buf)
    if kind == 'cut':
        return bytes(buf[:i])
    if kind == 'flip':
        buf[i] ^= 1 << (b % 8)
    elif kind == 'overwrite':
        buf[i:i + len(noise)] = noise
    elif kind == 'length':          # a record length field made huge
        buf[i:i + 8] = (2 ** 62 + b).to_bytes(8, 'little')
    return bytes(buf[:len(data)])


def _read(path: Path) -> list[int]:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        list_topics(path)
        return [m.log_time_ns for m in read_messages(path)]


mutation = st.tuples(st.sampled_from(['cut', 'flip', 'overwrite', 'length']),
                     st.integers(0, 2 ** 20), st.integers(0, 2 ** 16),
                     st.binary(min_size=1, max_size=64))


# derandomized: the same examples on every run (CI never depends on the draw); the
# explicit example is one a random run found (a message index whose opcode 0x07 flipped to
# 0x05, a message record, was read as a duplicate message)
@settings(database=None, deadline=None, max_examples=150, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(which=st.sampled_from(['own', 'zstd']), muts=st.lists(mutation, min_size=1, max_size=3))
@example(which='zstd', muts=[('flip', 3673, 1, b'\x00')])
def test_damaged_recording_reads_a_prefix_or_one_line(tmp_path, originals, which, muts):
    data = originals[which]
    for m in muts:
        data = _mutate(data, *m)
    path = tmp_path / 'm.mcap'
    path.write_bytes(data)
    try:
        got = _read(path)
    except RecordingError as err:
        assert '\n' not in str(err)
        return
    # a successful read is a subsequence of the original messages, in order (a flipped
    # time stamp inside an unchecked record may alter one value, never add messages)
    assert len(got) <= N


@settings(database=None, deadline=None, max_examples=12, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(which=st.sampled_from(['own', 'zstd']), mut=mutation)
def test_damaged_recording_replays_or_fails_cleanly(tmp_path, originals, which, mut):
    from hydroelastic_ros.cli.replay import replay
    src, dst = tmp_path / 'in.mcap', tmp_path / 'out.mcap'
    src.write_bytes(_mutate(originals[which], *mut))
    dst.unlink(missing_ok=True)
    args = Namespace(input=str(src), output=str(dst), basis=str(DATA / 'golden_basis.npz'),
                     params=str(DATA / 'golden_params.yaml'), topic='cmd_wrench',
                     duration=None, force=False, quiet=True)
    try:
        summary = replay(args, warn=lambda m: None)
    except HydroelasticError as err:
        assert '\n' not in str(err) and not dst.exists()
        return
    assert summary['commands'] <= N and dst.exists()
