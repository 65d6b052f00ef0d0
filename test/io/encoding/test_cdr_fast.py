"""
cdr_fast: byte-identical to mcap_ros2's encoder of the io.encoding.messages dicts.

Batched and one at a time; round trip through rclpy's deserializer into the real message
classes.
"""
from __future__ import annotations

import types

from hydroelastic_ros.io.encoding.cdr_fast import (encode_wrench, output_encoder, OutputEncoder,
                                                   WrenchEncoder)
from hydroelastic_ros.io.encoding.messages import (COMMAND_TYPE, output_messages, OUTPUT_TYPES,
                                                   wrench_message)
from hydroelastic_ros.io.encoding.msgdefs import SCHEMAS
import numpy as np
import pytest

pytest.importorskip('mcap_ros2')


def _encoder(msg_type):
    # mcap_ros2's encoder is private API: skip this module, rather than fail, if it moves
    serialize_dynamic = pytest.importorskip('mcap_ros2._dynamic').serialize_dynamic
    return serialize_dynamic(msg_type, SCHEMAS[msg_type])[msg_type]


REF = {topic: _encoder(t) for topic, t in OUTPUT_TYPES.items()}
REF_W = _encoder(COMMAND_TYPE)
FIELDS = ('p', 'q', 'nu', 'eta', 'eta_dot', 'generalized_force', 'tip_deflection')


def _arrays(rng, n, k, special=False):
    a = {'p': rng.normal(size=(n, 3)) * 10, 'q': rng.normal(size=(n, 4)),
         'nu': rng.normal(size=(n, 6)), 'eta': rng.normal(size=(n, k)) * 1e-3,
         'eta_dot': rng.normal(size=(n, k)), 'generalized_force': rng.normal(size=(n, k)) * 1e3,
         'tip_deflection': rng.normal(size=(n, 3)) * 1e-4}
    if special and n:
        a['p'][0] = [np.nan, np.inf, -0.0]
        a['q'][-1] = [5e-324, -np.inf, 1e308, 0.0]
    return a


def _out(a, i):
    return types.SimpleNamespace(**{f: a[f][i] for f in FIELDS})


def _times(rng, n):
    t = rng.integers(0, 2 ** 31 * 10 ** 9, size=n, dtype=np.int64)
    t[:2] = [0, 999_999_999][:n]
    return t


@pytest.mark.parametrize('k', [0, 1, 3, 6, 24])
def test_outputs_byte_identical_every_string_residue(k):
    rng = np.random.default_rng(k)
    for r_world in range(8):
        for r_body in range(8):
            world, body = 'w' * r_world, 'base_link'[:r_body] + 'x' * max(0, r_body - 9)
            names = [('mode_' + 'n' * ((i + r_body) % 8))[: (i + r_world) % 12] for i in range(k)]
            enc = OutputEncoder(names, world=world, body=body)
            n = 3
            a = _arrays(rng, n, k, special=(r_world == r_body))
            t = _times(rng, n)
            many = enc.encode_many(t, **a)
            for i in range(n):
                msgs = output_messages(int(t[i]), _out(a, i), names, world=world, body=body)
                one = enc.encode(int(t[i]), _out(a, i))
                for topic, msg in msgs.items():
                    ref = REF[topic](msg)
                    assert one[topic] == ref, (topic, r_world, r_body)
                    assert bytes(many[topic][i]) == ref, (topic, r_world, r_body)
                    assert many[topic].shape[1] == enc.sizes[topic] == len(ref)


def test_many_random_values_and_helpers():
    rng = np.random.default_rng(1)
    names = [f'bending_y_{i}' for i in range(24)]
    enc = output_encoder(names, world='world', body='base_link')
    assert output_encoder(names, world='world', body='base_link') is enc
    a = _arrays(rng, 500, 24, special=True)
    t = _times(rng, 500)
    many = enc.encode_many(t, **a)
    for i in range(0, 500, 7):
        msgs = output_messages(int(t[i]), _out(a, i), names, world='world', body='base_link')
        one = enc.encode(int(t[i]), _out(a, i))
        for topic, msg in msgs.items():
            assert bytes(many[topic][i]) == REF[topic](msg) == one[topic]


@pytest.mark.parametrize('frame_len', range(9))
def test_wrench_byte_identical(frame_len):
    rng = np.random.default_rng(frame_len)
    frame = 'f' * frame_len
    we = WrenchEncoder(frame)
    w = rng.normal(size=(20, 6)) * 100
    t = _times(rng, 20)
    many = we.encode_many(t, w)
    for i in range(20):
        ref = REF_W(wrench_message(int(t[i]), w[i], frame))
        assert we.encode(int(t[i]), w[i]) == ref == encode_wrench(int(t[i]), w[i], frame)
        assert bytes(many[i]) == ref


def test_bad_shapes_and_stamp_range():
    enc = OutputEncoder(['a', 'b'], world='world', body='base_link')
    rng = np.random.default_rng(2)
    a = _arrays(rng, 2, 3)
    with pytest.raises(ValueError, match='eta'):
        enc.encode_many([0, 1], **a)
    with pytest.raises(ValueError, match='int32'):
        enc.encode_many([2 ** 31 * 10 ** 9, 0], **_arrays(rng, 2, 2))
    with pytest.raises(ValueError, match='int32'):
        encode_wrench(-2 ** 31 * 10 ** 9 - 1, np.zeros(6), 'x')


def test_round_trip_rclpy_real_classes():
    ser = pytest.importorskip('rclpy.serialization')
    import importlib
    names = [f'mode_{i}' for i in range(5)]
    enc = OutputEncoder(names, world='world', body='base_link')
    rng = np.random.default_rng(3)
    a = _arrays(rng, 4, 5)
    t = _times(rng, 4)
    many = enc.encode_many(t, **a)
    for topic, msg_type in OUTPUT_TYPES.items():
        pkg, sub, name = msg_type.split('/')
        cls = getattr(importlib.import_module(f'{pkg}.{sub}'), name)
        for i in range(4):
            m = ser.deserialize_message(bytes(many[topic][i]), cls)
            assert m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec == t[i]
            if topic == 'modal_state':
                assert list(m.name) == names and m.header.frame_id == 'base_link'
                assert np.array_equal(m.position, a['eta'][i])
                assert np.array_equal(m.velocity, a['eta_dot'][i])
                assert np.array_equal(m.effort, a['generalized_force'][i])
            elif topic == 'odom':
                assert (m.header.frame_id, m.child_frame_id) == ('world', 'base_link')
                assert m.pose.pose.orientation.w == a['q'][i][3]
                assert m.twist.twist.angular.z == a['nu'][i][5]
                assert list(m.pose.covariance) == [0.0] * 36
            elif topic == 'pose':
                assert m.pose.position.x == a['p'][i][0]
            else:
                assert m.vector.y == a['tip_deflection'][i][1]
    pkg, sub, name = COMMAND_TYPE.split('/')
    cls = getattr(importlib.import_module(f'{pkg}.{sub}'), name)
    m = ser.deserialize_message(encode_wrench(5, [1, 2, 3, 4, 5, 6], 'base_link'), cls)
    assert (m.wrench.force.x, m.wrench.torque.z, m.header.frame_id) == (1.0, 6.0, 'base_link')


def test_decode_wrench_equals_the_general_decoder():
    from pathlib import Path

    from hydroelastic_ros.io.encoding.cdr_fast import decode_wrench, encode_wrench
    from hydroelastic_ros.io.encoding.messages import wrench_from_decoded
    from hydroelastic_ros.io.recording.mcap_io import read_messages
    data = Path(__file__).resolve().parent.parent.parent / 'data' / 'golden_input.mcap'
    n = 0
    for rec in read_messages(data):
        fast = decode_wrench(rec.data)
        ref = wrench_from_decoded(rec.decode())
        assert fast[0] == ref[0] and fast[2] == ref[2]
        np.testing.assert_array_equal(fast[1], ref[1])      # NaN where the input has NaN
        n += 1
    assert n > 100
    for frame in ('', 'a', 'base_link', 'x' * 13):
        raw = encode_wrench(123_456_789_012, [1.0, -2.0, 3.5, 0.0, 1e300, -0.0], frame)
        f, w, t = decode_wrench(raw)
        assert (f == frame and t == 123_456_789_012
                and list(w) == [1.0, -2.0, 3.5, 0.0, 1e300, -0.0])
        assert decode_wrench(raw[:-1]) is None and decode_wrench(raw + b'\0' * 8) is None
    assert decode_wrench(b'\x01\x00\x00\x00' + b'\0' * 60) is None      # big-endian: fallback
