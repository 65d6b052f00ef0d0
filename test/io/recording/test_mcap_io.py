"""
MCAP recordings: rosbag2 compatibility, exact CDR, crash safety, damaged files.

Independent checks: the plain ``mcap`` / ``mcap_ros2`` readers, rclpy's deserializer and
real message classes (imported inside the tests only), a CDR size walker over the rclpy
classes' field types, and the ``.msg``/``.json`` files of the installed ROS share directory.
"""
from __future__ import annotations

import importlib.util
import io
import json
import os
from pathlib import Path
import signal
import struct
import subprocess
import sys
import textwrap
import time

from hydroelastic_ros.io.encoding.msgdefs import SCHEMAS, TYPE_HASHES
from hydroelastic_ros.io.errors import RecordingError
from hydroelastic_ros.io.recording import mcap_io
from hydroelastic_ros.io.recording.mcap_io import (list_topics, McapWriter, read_messages,
                                                   ReadReport, RecordingTruncatedWarning)
import pytest
import yaml

REPO = Path(__file__).resolve().parents[3]

HDR = {'stamp': {'sec': 1700000000, 'nanosec': 123456789}, 'frame_id': 'base_link'}


def _cov(k):
    return [float(i) * 0.01 + k for i in range(36)]


SAMPLES = {
    '/cmd_wrench': ('geometry_msgs/msg/WrenchStamped', {
        'header': HDR,
        'wrench': {'force': {'x': 1.5, 'y': -2.0, 'z': 3.25},
                   'torque': {'x': 0.1, 'y': 0.2, 'z': -0.3}}}),
    '/odom': ('nav_msgs/msg/Odometry', {
        'header': {'stamp': {'sec': 5, 'nanosec': 7}, 'frame_id': 'world'},
        'child_frame_id': 'base_link',
        'pose': {'pose': {'position': {'x': 1.0, 'y': 2.0, 'z': -3.0},
                          'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.6, 'w': 0.8}},
                 'covariance': _cov(0.0)},
        'twist': {'twist': {'linear': {'x': 4.0, 'y': 0.5, 'z': 0.0},
                            'angular': {'x': 0.01, 'y': -0.02, 'z': 0.03}},
                  'covariance': _cov(1.0)}}),
    '/pose': ('geometry_msgs/msg/PoseStamped', {
        'header': {'stamp': {'sec': 2, 'nanosec': 3}, 'frame_id': 'world'},
        'pose': {'position': {'x': -1.0, 'y': 0.25, 'z': 9.0},
                 'orientation': {'x': 0.5, 'y': 0.5, 'z': 0.5, 'w': 0.5}}}),
    '/modal_state': ('sensor_msgs/msg/JointState', {
        'header': HDR,
        'name': [f'bending_y_{i}' for i in range(10)],
        'position': [1e-3 * i for i in range(10)],
        'velocity': [-2e-3 * i for i in range(10)],
        'effort': [0.5 * i for i in range(10)]}),
    '/modal_state_no_effort': ('sensor_msgs/msg/JointState', {
        'header': HDR, 'name': ['a', 'bb', 'ccc'], 'position': [1.0, 2.0, 3.0],
        'velocity': [0.1, 0.2, 0.3], 'effort': []}),
    '/tip_deflection': ('geometry_msgs/msg/Vector3Stamped', {
        'header': HDR, 'vector': {'x': 0.0, 'y': 1e-4, 'z': -2.5e-3}}),
    '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', {
        'header': HDR,
        'status': [
            {'level': 0, 'name': 'hydroelastic: stepper', 'message': 'ok', 'hardware_id': 'sim',
             'values': [{'key': 'dt', 'value': '0.001'}, {'key': 'overruns', 'value': '0'}]},
            {'level': 1, 'name': 'hydroelastic: basis', 'message': 'stale', 'hardware_id': '',
             'values': []}]}),
    '/clock': ('rosgraph_msgs/msg/Clock', {'clock': {'sec': 42, 'nanosec': 999999999}}),
}


def _gen_module():
    spec = importlib.util.spec_from_file_location('gen_msgdefs',
                                                  REPO / 'scripts' / 'gen_msgdefs.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _write_samples(path, **kw):
    with McapWriter(path, **kw) as w:
        for i, (topic, (msg_type, msg)) in enumerate(SAMPLES.items()):
            w.add_topic(topic, msg_type)
            w.write(topic, msg, 1_000_000_000 + i, 2_000_000_000 + i)
    return path


def _compare(expected, actual, where='msg'):
    """Field-by-field comparison of plain data with a decoded or rclpy message."""
    if isinstance(expected, dict):
        for key, value in expected.items():
            _compare(value, getattr(actual, key), f'{where}.{key}')
    elif isinstance(expected, list):
        actual = list(actual)
        assert len(actual) == len(expected), where
        for i, (e, a) in enumerate(zip(expected, actual)):
            _compare(e, a, f'{where}[{i}]')
    elif isinstance(expected, float):
        assert float(actual) == expected, where
    elif isinstance(expected, int) and isinstance(actual, bytes):   # rclpy 'byte' fields
        assert actual == bytes([expected]), where
    else:
        assert actual == expected, where


def _rclpy_class(msg_type):
    import importlib
    pkg, sub, name = msg_type.split('/')
    return getattr(importlib.import_module(f'{pkg}.{sub}'), name)


# ---- an independent CDR size walker over rclpy's field type strings ----------------------

_PRIM = {'boolean': 1, 'octet': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2, 'uint16': 2,
         'int32': 4, 'uint32': 4, 'int64': 8, 'uint64': 8, 'float': 4, 'double': 8}


def _align(off, n):
    return off + (-off) % n


def _elem_size(t, v, off):
    if t in _PRIM:
        return _align(off, _PRIM[t]) + _PRIM[t]
    if t == 'string' or t.startswith('string<'):
        return _align(off, 4) + 4 + len(v.encode()) + 1
    return _cdr_payload_size(v, off)


def _cdr_payload_size(msg, off=0):
    for name, t in msg.get_fields_and_field_types().items():
        v = getattr(msg, name)
        if t.startswith('sequence<'):
            inner = t[len('sequence<'):-1].split(',')[0]
            off = _align(off, 4) + 4
            for item in v:
                off = _elem_size(inner, item, off)
        elif t.endswith(']'):
            inner = t[:t.index('[')]
            for item in v:
                off = _elem_size(inner, item, off)
        else:
            off = _elem_size(t, v, off)
    return off


# ------------------------------------------------------------------------------------------

def test_round_trip_with_independent_readers(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with pytest.warns(DeprecationWarning):
        from mcap_ros2.reader import read_ros2_messages

    path = _write_samples(tmp_path / 'rt.mcap')

    # (a1) mcap_ros2's reader
    seen = {}
    for m in read_ros2_messages(str(path)):
        seen[m.channel.topic] = m
        msg_type, expected = SAMPLES[m.channel.topic]
        assert m.schema.name == msg_type
        _compare(expected, m.ros_msg, m.channel.topic)
    assert set(seen) == set(SAMPLES)

    # (a2) make_reader + DecoderFactory; file-level rosbag2 conventions
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == 'ros2'
        assert 'hydroelastic_ros' in header.library
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == len(SAMPLES)
        for schema in summary.schemas.values():
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == SCHEMAS[schema.name]
        for ch in summary.channels.values():
            msg_type = SAMPLES[ch.topic][0]
            assert ch.message_encoding == 'cdr'
            assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            assert ch.metadata['topic_type_hash'] == TYPE_HASHES[msg_type]
            qos = yaml.safe_load(ch.metadata['offered_qos_profiles'])
            assert qos == [{'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
                            'durability': 'volatile',
                            'deadline': {'sec': 9223372036, 'nsec': 854775807},
                            'lifespan': {'sec': 9223372036, 'nsec': 854775807},
                            'liveliness': 'automatic',
                            'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
                            'avoid_ros_namespace_conventions': False}]
        n = 0
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            _compare(SAMPLES[channel.topic][1], decoded, channel.topic)
            assert message.publish_time - message.log_time == 1_000_000_000
            n += 1
        assert n == len(SAMPLES)
        meta = [m for m in reader.iter_metadata()]
    assert [m.name for m in meta] == ['rosbag2']
    bag = yaml.safe_load(meta[0].metadata['serialized_metadata'])
    assert bag['version'] == 9 and bag['storage_identifier'] == 'mcap'
    assert bag['message_count'] == len(SAMPLES)
    assert bag['starting_time'] == {'nanoseconds_since_epoch': 1_000_000_000}
    assert bag['duration'] == {'nanoseconds': len(SAMPLES) - 1}
    assert bag['relative_file_paths'] == ['rt.mcap'] and bag['files'][0]['path'] == 'rt.mcap'
    assert bag['ros_distro'] == 'jazzy' and bag['custom_data'] is None
    assert bag['compression_format'] == '' and bag['compression_mode'] == ''
    topics = {t['topic_metadata']['name']: t for t in bag['topics_with_message_count']}
    assert set(topics) == set(SAMPLES)
    for topic, (msg_type, _) in SAMPLES.items():
        tm = topics[topic]['topic_metadata']
        assert topics[topic]['message_count'] == 1
        assert (tm['type'], tm['serialization_format']) == (msg_type, 'cdr')
        assert tm['type_description_hash'] == TYPE_HASHES[msg_type]
        assert tm['offered_qos_profiles'][0]['reliability'] == 'reliable'

    # (b) rclpy's deserializer into the real message classes
    rclpy_ser = pytest.importorskip('rclpy.serialization')
    report = ReadReport()
    for rec in read_messages(path, report=report):
        msg_type, expected = SAMPLES[rec.topic]
        assert rec.msg_type == msg_type
        assert (rec.log_time_ns, rec.publish_time_ns) == (seen[rec.topic].log_time_ns,
                                                          seen[rec.topic].publish_time_ns)
        real = rclpy_ser.deserialize_message(rec.data, _rclpy_class(msg_type))
        _compare(expected, real, rec.topic)
        _compare(expected, rec.decode(), rec.topic)      # our reader's decoder
        assert rec.decoded is rec.decoded
    assert report.complete and not report.truncated and report.messages == len(SAMPLES)
    assert (report.metadata['rosbag2']['serialized_metadata']
            == meta[0].metadata['serialized_metadata'])
    assert list_topics(path) == {t: v[0] for t, v in SAMPLES.items()}


def _mcap_ros2_encode(msg_type, message):
    """Return the CDR bytes mcap_ros2's (public) ROS 2 writer stores for ``message``."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer
    buf = io.BytesIO()
    writer = Writer(buf, compression=CompressionType.NONE)
    schema = writer.register_msgdef(msg_type, SCHEMAS[msg_type])
    writer.write_message('/oracle', schema, message, log_time=0)
    writer.finish()
    buf.seek(0)
    (_, _, stored), = make_reader(buf).iter_messages()
    return stored.data


def test_exact_cdr_lengths_and_serialize_message_junk(tmp_path):
    """
    Stored CDR is exactly as long as the CDR walker says; rclpy's serialize_message is not.

    Its padding bytes are uninitialised and it appends bytes after a trailing empty sequence
    (measured here, see the assertions).
    """
    rclpy_ser = pytest.importorskip('rclpy.serialization')
    pytest.importorskip('mcap_ros2.writer')

    path = _write_samples(tmp_path / 'len.mcap')
    extra = {}
    for rec in read_messages(path):
        cls = _rclpy_class(rec.msg_type)
        real = rclpy_ser.deserialize_message(rec.data, cls)
        assert len(rec.data) == 4 + _cdr_payload_size(real), rec.topic
        # re-encode the decoded message: byte-identical
        assert _mcap_ros2_encode(rec.msg_type, rec.decode()) == rec.data, rec.topic
        theirs = rclpy_ser.serialize_message(real)
        extra[rec.topic] = len(theirs) - len(rec.data)
        assert rclpy_ser.deserialize_message(theirs, cls) == real
    # hand-computed: Clock = 4 header + int32 + uint32
    assert extra['/clock'] == 0
    print('serialize_message extra bytes:', extra)
    # junk only where the message ends in an empty sequence; up to the next multiple of 8
    assert extra['/modal_state_no_effort'] in (4, 8)
    for topic in ('/cmd_wrench', '/odom', '/pose', '/modal_state', '/tip_deflection'):
        assert extra[topic] == 0, topic


def test_hand_computed_lengths(tmp_path):
    path = tmp_path / 'h.mcap'
    with McapWriter(path) as w:
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        w.add_topic('/v', 'geometry_msgs/msg/Vector3Stamped')
        w.add_topic('/j', 'sensor_msgs/msg/JointState')
        w.write('/clock', {'clock': {'sec': 1, 'nanosec': 2}}, 1)
        w.write('/v', {'header': {'frame_id': 'base_link'}, 'vector': {'x': 1.0}}, 2)
        w.write('/j', {'header': {'frame_id': ''}}, 3)
    sizes = {r.topic: len(r.data) for r in read_messages(path)}
    # Clock: 4 + 4 + 4.  Vector3Stamped: 4 + 8 (stamp) + 4 + 10 ('base_link\0') -> 22, pad to
    # 24, + 24.  JointState, all empty: 4 + 8 + 4 + 1 ('\0') + 3 pad + 4 * 4 (lengths) = 36.
    assert sizes == {'/clock': 12, '/v': 52, '/j': 36}


def test_schemas_match_installed_share_and_hashes():
    gen = _gen_module()
    packages = sorted({t.split('/')[0] for t in gen.TYPES} | {'std_msgs', 'builtin_interfaces'})
    share_dirs = gen.find_share_dirs(packages)
    if not any((Path(d) / 'geometry_msgs' / 'msg' / 'Wrench.msg').is_file() for d in share_dirs):
        pytest.skip('no ROS share directory with message definitions installed')
    assert set(SCHEMAS) == set(gen.TYPES) == set(TYPE_HASHES)
    for msg_type in gen.TYPES:
        assert SCHEMAS[msg_type] == gen.full_text(msg_type, share_dirs), (
            f'{msg_type}: stale msgdefs.py')
        pkg, _, name = msg_type.split('/')
        jpath = next(Path(d) / pkg / 'msg' / f'{name}.json' for d in share_dirs
                     if (Path(d) / pkg / 'msg' / f'{name}.json').is_file())
        hashes = {h['type_name']: h['hash_string']
                  for h in json.loads(jpath.read_text())['type_hashes']}
        assert TYPE_HASHES[msg_type] == hashes[msg_type]
        assert TYPE_HASHES[msg_type].startswith('RIHS01_') and len(TYPE_HASHES[msg_type]) == 71
    # structure of one text, spelled out
    text = SCHEMAS['geometry_msgs/msg/WrenchStamped']
    sep = '\n' + '=' * 80 + '\nMSG: '
    assert [part.split('\n', 1)[0] for part in text.split(sep)[1:]] == [
        'geometry_msgs/Wrench', 'geometry_msgs/Vector3', 'std_msgs/Header',
        'builtin_interfaces/Time']
    # the committed file is what the generator writes now
    assert gen.render(share_dirs) == (REPO / 'hydroelastic_ros' / 'io' / 'encoding'
                                      / 'msgdefs.py').read_text()


def test_io_layer_imports_no_ros():
    code = ('import sys, hydroelastic_ros.io.recording.mcap_io; '
            'bad = [m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "geometry_msgs", "nav_msgs", "sensor_msgs", "std_msgs", '
            '"rosidl_runtime_py")]; '
            'print(bad); sys.exit(1 if bad else 0)')
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


def test_refuses_overwrite_finish_idempotent_and_context_manager(tmp_path):
    path = tmp_path / 'x.mcap'
    path.write_bytes(b'keep me')
    with pytest.raises(RecordingError, match='refusing to overwrite'):
        McapWriter(path)
    assert path.read_bytes() == b'keep me'
    w = McapWriter(path, overwrite=True)
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    w.write('/clock', {'clock': {'sec': 1, 'nanosec': 0}}, 10)
    w.finish()
    size = path.stat().st_size
    w.finish()
    assert path.stat().st_size == size and w.finished
    with pytest.raises(RecordingError, match='finished'):
        w.write('/clock', {'clock': {'sec': 1}}, 11)
    with pytest.raises(RecordingError, match='cannot create recording'):
        McapWriter(tmp_path / 'missing_dir' / 'x.mcap')

    path2 = tmp_path / 'y.mcap'
    with pytest.raises(ZeroDivisionError):
        with McapWriter(path2) as w2:
            w2.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
            w2.write('/clock', {'clock': {'sec': 3, 'nanosec': 4}}, 20)
            1 / 0
    assert w2.finished
    rep = ReadReport()
    recs = list(read_messages(path2, report=rep))
    assert len(recs) == 1 and rep.complete and 'rosbag2' in rep.metadata


def test_writer_input_errors(tmp_path):
    with McapWriter(tmp_path / 'e.mcap') as w:
        with pytest.raises(RecordingError, match='not of the form'):
            w.add_topic('/a', 'Odometry')
        with pytest.raises(RecordingError, match='no shipped definition'):
            w.add_topic('/a', 'std_msgs/msg/String')
        with pytest.raises(RecordingError, match='reliability'):
            w.add_topic('/a', 'nav_msgs/msg/Odometry', qos={'reliability': 'sometimes'})
        with pytest.raises(RecordingError, match='unknown keys'):
            w.add_topic('/a', 'nav_msgs/msg/Odometry', qos={'reliable': True})
        with pytest.raises(RecordingError, match='was not added'):
            w.write('/nope', {}, 0)
        w.add_topic('/j', 'sensor_msgs/msg/JointState')
        with pytest.raises(RecordingError, match='already added'):
            w.add_topic('/j', 'nav_msgs/msg/Odometry')
        with pytest.raises(RecordingError, match="unknown field.*'positon'"):
            w.write('/j', {'positon': [1.0]}, 0)
        with pytest.raises(RecordingError, match='cannot encode'):
            w.write('/j', {'position': ['x']}, 0)
        with pytest.raises(RecordingError, match='integer number of ns'):
            w.write('/j', {}, 1.5)
        with pytest.raises(RecordingError, match=r'\[0, 2\^64\)'):
            w.write('/j', {}, -1)
        with pytest.raises(RecordingError, match='CDR encapsulation'):
            w.write_raw('/j', b'\x07\x07\x00\x00', 0)


def test_qos_override_numpy_and_write_raw(tmp_path):
    np = pytest.importorskip('numpy')
    path = tmp_path / 'q.mcap'
    with McapWriter(path) as w:
        w.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                    qos={'durability': 'transient_local', 'depth': 1, 'deadline': 0.25})
        w.add_topic('/modal_state', 'sensor_msgs/msg/JointState')
        w.add_topic('/raw', 'rosgraph_msgs/msg/Clock')
        js = {'header': HDR, 'name': ['a', 'b'], 'position': np.array([1.0, 2.0]),
              'velocity': (np.float64(3.0), 4.0), 'effort': np.zeros(0)}
        w.write('/modal_state', js, np.int64(5))
        raw = b'\x00\x01\x00\x00' + struct.pack('<iI', 7, 8)
        w.write_raw('/raw', raw, 6)
        w.write('/diagnostics', SAMPLES['/diagnostics'][1], 7)
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        chans = {c.topic: c for c in make_reader(f).get_summary().channels.values()}
    q = yaml.safe_load(chans['/diagnostics'].metadata['offered_qos_profiles'])[0]
    assert (q['durability'], q['depth'], q['reliability']) == ('transient_local', 1, 'reliable')
    assert q['deadline'] == {'sec': 0, 'nsec': 250000000}
    recs = {r.topic: r for r in read_messages(path)}
    d = recs['/modal_state'].decode()
    assert (list(d.position), list(d.velocity), list(d.effort)) == ([1.0, 2.0], [3.0, 4.0], [])
    assert recs['/modal_state'].log_time_ns == 5
    assert recs['/raw'].data == raw and recs['/raw'].decode().clock.sec == 7


def test_write_cost(tmp_path):
    """
    CPU µs per write (encode + record) of an Odometry and of a 10-joint JointState.

    The CPU time of this thread, not wall time: a loaded machine that deschedules the test
    does not make a write cost more.
    """
    n = 2000
    result = {}
    with McapWriter(tmp_path / 's.mcap') as w:
        for topic in ('/odom', '/modal_state'):
            msg_type, msg = SAMPLES[topic]
            w.add_topic(topic, msg_type)
            w.write(topic, msg, 0)
            t0 = time.thread_time()
            for i in range(n):
                w.write(topic, msg, i)
            result[topic] = (time.thread_time() - t0) / n * 1e6
    print('CPU us per write:', {k: round(v, 1) for k, v in result.items()})
    # generous bound: a 1 kHz node must stay far below 1000 us per message
    assert result['/odom'] < 400 and result['/modal_state'] < 400


# writes until killed (or for 60 s); after every write that closed a chunk, prints how many
# messages are on disk then (the chunk is closed at the end of the write that aged it)
_CHILD = textwrap.dedent("""
    import sys, time
    from hydroelastic_ros.io.recording.mcap_io import McapWriter
    w = McapWriter(sys.argv[1], max_chunk_age_s=0.1)
    w.add_topic('/tip_deflection', 'geometry_msgs/msg/Vector3Stamped')
    i = 0
    closed = 0
    t_end = time.monotonic() + 60.0
    while time.monotonic() < t_end:
        t = time.time_ns()
        w.write('/tip_deflection', {'header': {'stamp': {'sec': t // 10**9, 'nanosec': t % 10**9},
                                               'frame_id': 'base_link'},
                                    'vector': {'x': float(i)}}, t)
        i += 1
        if i == 1:
            print('started', flush=True)
        if w.chunks_closed > closed:
            closed = w.chunks_closed
            print('on disk', i, flush=True)
        time.sleep(0.0005)
""")


def test_crash_safety_sigkill(tmp_path):
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    path = tmp_path / 'crash.mcap'
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    proc = subprocess.Popen([sys.executable, '-c', _CHILD, str(path)], stdout=subprocess.PIPE,
                            env=env, text=True)
    on_disk = 0
    try:
        assert proc.stdout.readline().strip() == 'started'
        # wait for the effect: two chunks closed and more than 1000 messages on disk
        chunks = 0
        while chunks < 2 or on_disk <= 1000:
            line = proc.stdout.readline()
            assert line.startswith('on disk '), f'the writer stopped: {line!r}'
            on_disk, chunks = int(line.split()[2]), chunks + 1
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL

    warned = []
    rep = ReadReport()
    recs = list(read_messages(path, report=rep, on_warning=warned.append))
    assert rep.truncated and not rep.complete and len(warned) == 1
    assert f'recovered {len(recs)} messages' in warned[0]
    xs = [int(r.decode().vector.x) for r in recs]
    assert xs == list(range(len(xs))), 'recovered messages are not a gap-free prefix'
    # every message of a closed chunk survives the kill (the open chunk may too, in part)
    assert len(recs) >= on_disk > 1000, (len(recs), on_disk)

    # a standard streaming reader gets the same messages, then fails on the cut record
    std = []
    with open(path, 'rb') as f:
        with pytest.raises((struct.error, McapError)):   # mcap 1.6: struct.error at the cut
            for record in StreamReader(f).records:
                if isinstance(record, Message):
                    std.append(record.log_time)
    assert std == [r.log_time_ns for r in recs]
    # the seeking reader wants the footer first and recovers nothing from such a file
    with open(path, 'rb') as f:
        with pytest.raises(McapError):
            list(make_reader(f).iter_messages())
    assert list_topics(path, on_warning=warned.append) == {
        '/tip_deflection': 'geometry_msgs/msg/Vector3Stamped'}


def _chunked_file(tmp_path, n=300):
    path = tmp_path / 'chunks.mcap'
    with McapWriter(path, chunk_size=4000, max_chunk_age_s=None) as w:
        w.add_topic('/tip_deflection', 'geometry_msgs/msg/Vector3Stamped')
        for i in range(n):
            w.write('/tip_deflection', {'header': HDR, 'vector': {'x': float(i)}}, i)
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    chunks = sorted((c.chunk_start_offset, c.chunk_length, c.message_start_time,
                     c.message_end_time)
                    for c in summary.chunk_indexes)
    assert len(chunks) >= 5
    return path, chunks, n


def test_truncated_at_many_offsets(tmp_path):
    path, chunks, n = _chunked_file(tmp_path)
    data = path.read_bytes()
    c1 = chunks[1]
    cuts = {
        'after header': chunks[0][0],
        'inside first chunk': chunks[0][0] + chunks[0][1] // 2,
        'end of first chunk record': chunks[0][0] + chunks[0][1],
        'inside a message index': chunks[0][0] + chunks[0][1] + 5,
        'start of second chunk': c1[0],
        'record header of a later chunk': chunks[3][0] + 4,
        'inside the last chunk': chunks[-1][0] + chunks[-1][1] - 1,
        'inside the summary': len(data) - 60,
        'footer magic': len(data) - 3,
    }
    for label, cut in cuts.items():
        cut_path = tmp_path / f'cut_{cut}.mcap'
        cut_path.write_bytes(data[:cut])
        expected = sum(t1 - t0 + 1 for off, length, t0, t1 in chunks if off + length <= cut)
        rep = ReadReport()
        with pytest.warns(RecordingTruncatedWarning, match=f'recovered {expected} messages'):
            xs = [r.log_time_ns for r in read_messages(cut_path, report=rep)]
        assert xs == list(range(expected)), label
        assert rep.truncated and rep.messages == expected, label
        with pytest.raises(RecordingError, match='truncated'):
            list(read_messages(cut_path, allow_truncated=False))
    assert expected == n   # the last cuts lose no message


def test_corrupt_chunk_and_bad_files(tmp_path):
    path, chunks, _ = _chunked_file(tmp_path)
    data = bytearray(path.read_bytes())
    off, length, _, _ = chunks[2]
    data[off + length // 2] ^= 0xFF          # a byte inside the chunk's records
    bad = tmp_path / 'crc.mcap'
    bad.write_bytes(bytes(data))
    got = []
    with pytest.raises(RecordingError, match=r'crc\.mcap: .*CRC'):
        for r in read_messages(bad):
            got.append(r)
    assert len(got) == sum(t1 - t0 + 1 for _, _, t0, t1 in chunks[:2])   # chunks before it

    (tmp_path / 'empty.mcap').write_bytes(b'')
    (tmp_path / 'garbage.mcap').write_bytes(os.urandom(4096))
    (tmp_path / 'text.mcap').write_text('hello, not a recording\n')
    (tmp_path / 'magic_only.mcap').write_bytes(b'\x89MCAP0\r\n')
    cases = {'empty.mcap': 'empty file', 'garbage.mcap': 'not an MCAP file',
             'text.mcap': 'not an MCAP file',
             'magic_only.mcap': 'truncated inside the MCAP header',
             'missing.mcap': 'no such recording', '.': 'directory'}
    for name, pattern in cases.items():
        with pytest.raises(RecordingError, match=pattern) as info:
            read_messages(tmp_path / name)
        assert '\n' not in str(info.value) and (name in str(info.value) or name == '.')
        with pytest.raises(RecordingError, match=pattern):
            list_topics(tmp_path / name)


def test_wrong_profile_and_encodings(tmp_path):
    from mcap.writer import Writer
    cases = {
        'profile': ('', 'ros2msg', 'cdr', "profile is ''"),
        'schema': ('ros2', 'ros2idl', 'cdr', 'schema encoding'),
        'message': ('ros2', 'ros2msg', 'json', 'message encoding'),
    }
    for label, (profile, senc, menc, pattern) in cases.items():
        path = tmp_path / f'{label}.mcap'
        with open(path, 'wb') as f:
            w = Writer(f)
            w.start(profile=profile, library='test')
            sid = w.register_schema('rosgraph_msgs/msg/Clock', senc,
                                    SCHEMAS['rosgraph_msgs/msg/Clock'].encode())
            cid = w.register_channel('/clock', menc, sid)
            w.add_message(cid, 1, b'\x00\x01\x00\x00' + bytes(8), 1)
            w.finish()
        with pytest.raises(RecordingError, match=pattern):
            list(read_messages(path))
        with pytest.raises(RecordingError, match=pattern):
            list_topics(path)


class _Clock:
    """The writer's monotonic clock, set by the test only (chunk ages without sleeping)."""

    def __init__(self):
        self.t = 0.0                  # ages below are then exact in binary: 0.05 - 0.0

    def monotonic(self):
        return self.t


@pytest.fixture
def clock(monkeypatch):
    """Give mcap_io a clock that stands still until the test moves it."""
    c = _Clock()
    monkeypatch.setattr(mcap_io, 'time', c)
    return c


def test_flush_closes_old_chunk(tmp_path, clock):
    path = tmp_path / 'f.mcap'
    w = McapWriter(path, max_chunk_age_s=0.05)
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    w.write('/clock', {'clock': {'sec': 1}}, 1)
    clock.t = 0.049
    w.flush()                         # too young: stays open
    assert w.chunks_closed == 0
    clock.t = 0.05
    w.flush()                         # old (0.05 s): closed and on disk
    assert w.chunks_closed == 1
    with pytest.warns(RecordingTruncatedWarning, match='recovered 1 messages'):
        assert len(list(read_messages(path))) == 1
    w.finish()
    assert len(list(read_messages(path, topics=['/clock']))) == 1
    assert list(read_messages(path, topics=['/other'])) == []
    assert mcap_io.DEFAULT_CHUNK_SIZE == 768 * 1024


# ---- the fast path: pre-encoded rows (write_raw_rows / write_raw_many) ---------------------

def _mcap_writer_reference(path, calls, chunk_size):
    """
    Write the same file through the mcap library's Writer, closing chunks where McapWriter does.

    A byte-identity reference for the hand-packed records.
    """
    from mcap.writer import CompressionType, IndexType, Writer
    with open(path, 'wb') as f:
        w = Writer(f, chunk_size=2 ** 62, compression=CompressionType.NONE,
                   index_types=IndexType.ALL, enable_crcs=True)
        w.start(profile='ros2', library=McapWriter.library())
        ids, seq, open_bytes = {}, {}, 0
        schema_ids = {}
        for call in calls:
            if call[0] == 'topic':
                _, topic, msg_type = call
                if msg_type not in schema_ids:
                    schema_ids[msg_type] = w.register_schema(msg_type, 'ros2msg',
                                                             SCHEMAS[msg_type].encode())
                ids[topic] = w.register_channel(
                    topic, 'cdr', schema_ids[msg_type],
                    {'offered_qos_profiles': mcap_io.qos_yaml([mcap_io.qos_profiles(None)[0]]),
                     'topic_type_hash': TYPE_HASHES[msg_type]})
                seq[topic] = 0
            elif call[0] == 'msg':
                _, topic, data, lt, pt = call
                seq[topic] += 1
                w.add_message(ids[topic], lt, data, pt, seq[topic])
                open_bytes += 31 + len(data)
                if open_bytes > chunk_size:
                    w.flush()
                    open_bytes = 0
            elif call[0] == 'meta':
                w.flush()
                open_bytes = 0
                w.add_metadata(call[1], call[2])
            elif call[0] == 'finish':
                w.flush()
                w.add_metadata('rosbag2', {'serialized_metadata': call[1]})
                w.finish()


def _fast_and_dict_files(tmp_path, chunk_size=5000, seed=0):
    np = pytest.importorskip('numpy')
    rows = ['/odom', '/pose', '/modal_state', '/tip_deflection']
    enc = {}
    paths = {}
    calls = []
    for mode in ('fast', 'slow'):
        d = tmp_path / mode
        d.mkdir()
        paths[mode] = d / 'rec.mcap'
        with McapWriter(paths[mode], chunk_size=chunk_size, max_chunk_age_s=None) as w:
            for topic in ['/cmd_wrench'] + rows:
                w.add_topic(topic, SAMPLES[topic][0])
                if mode == 'fast':
                    calls.append(('topic', topic, SAMPLES[topic][0]))
            if mode == 'fast':
                calls.append(('meta', 'x', {'a': 'b'}))
            w.add_metadata('x', {'a': 'b'})
            enc = {t: w._topics[t].encoder(SAMPLES[t][1]) for t in ['/cmd_wrench'] + rows}
            t = 0
            r2 = np.random.default_rng(seed)
            for it in range(40):
                n = int(r2.integers(0, 9))
                logs = list(range(t, t + n))
                ins_rows = sorted(int(x) for x in
                                  r2.integers(0, n + 1, size=int(r2.integers(0, 3))))
                ins = [(r, '/cmd_wrench', enc['/cmd_wrench'], t + r, t + r + 7) for r in ins_rows]
                t += n + 1
                if mode == 'fast':
                    blocks = [np.frombuffer(enc[tp] * n, np.uint8).reshape(n, len(enc[tp]))
                              if j % 2 == 0 else [enc[tp]] * n for j, tp in enumerate(rows)]
                    w.write_raw_rows(rows, blocks, logs, interleave=ins)
                    w.write_raw_many('/tip_deflection', [enc['/tip_deflection']] * 2,
                                     [t, t], [1, 2])
                else:
                    k = 0
                    for i in range(n + 1):
                        while k < len(ins) and ins[k][0] == i:
                            w.write_raw(*ins[k][1:])
                            k += 1
                        if i < n:
                            for tp in rows:
                                w.write(tp, SAMPLES[tp][1], logs[i])
                    w.write_raw('/tip_deflection', enc['/tip_deflection'], t, 1)
                    w.write_raw('/tip_deflection', enc['/tip_deflection'], t, 2)
            if mode == 'fast':
                # the reference call list, message by message
                r2 = np.random.default_rng(seed)
                tt = 0
                for it in range(40):
                    n = int(r2.integers(0, 9))
                    ins_rows = sorted(int(x) for x in
                                      r2.integers(0, n + 1, size=int(r2.integers(0, 3))))
                    k = 0
                    for i in range(n + 1):
                        while k < len(ins_rows) and ins_rows[k] == i:
                            calls.append(('msg', '/cmd_wrench', enc['/cmd_wrench'],
                                          tt + i, tt + i + 7))
                            k += 1
                        if i < n:
                            for tp in rows:
                                calls.append(('msg', tp, enc[tp], tt + i, tt + i))
                    tt += n + 1
                    calls.append(('msg', '/tip_deflection', enc['/tip_deflection'], tt, 1))
                    calls.append(('msg', '/tip_deflection', enc['/tip_deflection'], tt, 2))
                bag = w.bag_metadata_yaml()
        if mode == 'fast':
            calls.append(('finish', bag))
    ref = tmp_path / 'ref' / 'rec.mcap'
    ref.parent.mkdir()
    _mcap_writer_reference(ref, calls, chunk_size)
    return paths['fast'], paths['slow'], ref


def test_fast_rows_identical_to_per_message_and_to_mcap_writer(tmp_path):
    fast, slow, ref = _fast_and_dict_files(tmp_path)
    assert fast.read_bytes() == slow.read_bytes() == ref.read_bytes()
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory
    with open(fast, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert len(summary.chunk_indexes) > 5
        n = 0
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            _compare(SAMPLES[channel.topic][1], decoded, channel.topic)
            n += 1
        assert n == summary.statistics.message_count == sum(
            summary.statistics.channel_message_counts.values())
    with open(fast, 'rb') as f:
        assert sum(1 for _ in StreamReader(f).records) > n
    seqs = {}
    for rec in read_messages(fast):
        seqs.setdefault(rec.topic, []).append(rec.sequence)
    assert all(s == list(range(1, len(s) + 1)) for s in seqs.values())


def test_fast_rows_errors_and_empty(tmp_path):
    np = pytest.importorskip('numpy')
    with McapWriter(tmp_path / 'e.mcap') as w:
        w.add_topic('/v', 'geometry_msgs/msg/Vector3Stamped')
        w.add_topic('/c', 'rosgraph_msgs/msg/Clock')
        good = w._topics['/v'].encoder(SAMPLES['/tip_deflection'][1])
        w.write_raw_rows(['/v'], [np.zeros((0, len(good)), np.uint8)], [])
        with pytest.raises(RecordingError, match='was not added'):
            w.write_raw_many('/nope', [good], [0])
        with pytest.raises(RecordingError, match='CDR encapsulation'):
            w.write_raw_many('/v', [b'\x07' + good[1:]], [0])
        with pytest.raises(RecordingError, match=r'\[0, 2\^64\)'):
            w.write_raw_many('/v', [good], [-1])
        with pytest.raises(RecordingError, match='integers'):
            w.write_raw_many('/v', [good], [0.5])
        with pytest.raises(RecordingError, match='messages for'):
            w.write_raw_many('/v', [good, good], [0])
        with pytest.raises(RecordingError, match='also a row topic'):
            w.write_raw_rows(['/v'], [[good]], [0], interleave=[(0, '/v', good, 0, None)])
        with pytest.raises(RecordingError, match='non-decreasing'):
            w.write_raw_rows(['/v'], [[good]], [0], interleave=[(2, '/c', good, 0, None)])
        w.write_raw_many('/v', [good, good + b'\x00' * 8], np.array([3, 4], np.uint64))
        assert w.message_count == 2
    recs = list(read_messages(tmp_path / 'e.mcap'))
    assert [r.log_time_ns for r in recs] == [3, 4] and len(recs[1].data) == len(good) + 8
    with pytest.raises(RecordingError, match='finished'):
        w.write_raw_many('/v', [good], [5])


def test_fast_rows_crash_safety_by_size_and_age(tmp_path, clock):
    np = pytest.importorskip('numpy')
    path = tmp_path / 'age.mcap'
    w = McapWriter(path, chunk_size=2000, max_chunk_age_s=0.05)
    w.add_topic('/v', 'geometry_msgs/msg/Vector3Stamped')
    good = w._topics['/v'].encoder(SAMPLES['/tip_deflection'][1])
    block = np.frombuffer(good * 100, np.uint8).reshape(100, len(good))
    w.write_raw_many('/v', block, range(100))        # by size: closed chunks on disk now
    closed = w.chunks_closed
    assert closed >= 2
    with pytest.warns(RecordingTruncatedWarning):
        got = [r.log_time_ns for r in read_messages(path)]
    assert got == list(range(len(got))) and len(got) >= 2000 // (31 + len(good))
    w.write_raw_many('/v', block[:1], [100])
    assert w.chunks_closed == closed                   # 0 s old: stays open
    clock.t = 0.05
    w.write_raw_many('/v', block[:1], [101])           # by age: checked at the end of a call
    assert w.chunks_closed == closed + 1
    with pytest.warns(RecordingTruncatedWarning, match='recovered 102 messages'):
        assert len(list(read_messages(path))) == 102
    w.finish()
    assert [r.log_time_ns for r in read_messages(path)] == list(range(102))


def test_writer_output_is_deterministic(tmp_path):
    fast, _, _ = _fast_and_dict_files(tmp_path)
    again, _, _ = _fast_and_dict_files(
        tmp_path / 'again' if (tmp_path / 'again').mkdir() is None else None)
    assert fast.read_bytes() == again.read_bytes()
