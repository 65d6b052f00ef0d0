"""
cdr_dict: fixed-size arrays padded or cut, bounded sequences cut, as mcap_ros2's encoder does.

The byte identity of the shipped messages is checked in test_mcap_io.py (each sample message
re-encoded by mcap_ros2's public writer); here the cases those samples do not reach.
"""
from __future__ import annotations

import io
import struct

from hydroelastic_ros.io.encoding.cdr_dict import encoder_for
from hydroelastic_ros.io.encoding.msgdefs import SCHEMAS
import pytest

pytest.importorskip('mcap_ros2.writer')

ODOM = 'nav_msgs/msg/Odometry'
BOUNDED = 'test_msgs/msg/Bounded'
BOUNDED_TEXT = 'float64[<=3] x\nint32[2] y\nstring<=4 s\n'


def _mcap_ros2_encode(msg_type, text, message):
    """Return the CDR bytes mcap_ros2's (public) ROS 2 writer stores for ``message``."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer
    buf = io.BytesIO()
    writer = Writer(buf, compression=CompressionType.NONE)
    schema = writer.register_msgdef(msg_type, text)
    writer.write_message('/oracle', schema, message, log_time=0)
    writer.finish()
    buf.seek(0)
    (_, _, stored), = make_reader(buf).iter_messages()
    return stored.data


@pytest.mark.parametrize('n', [0, 3, 36, 40])
def test_fixed_array_padded_or_cut_like_mcap_ros2(n):
    msg = {'pose': {'covariance': [float(i + 1) for i in range(n)]}}
    ours = encoder_for(ODOM, SCHEMAS[ODOM])(msg)
    assert ours == _mcap_ros2_encode(ODOM, SCHEMAS[ODOM], msg)
    # the pose covariance, 36 doubles, ends 36 * 8 bytes before the twist (7 + 36 doubles)
    # and the end of the message: the first min(n, 36) are 1..n, the rest zero
    end = len(ours) - 8 * (6 + 36)
    cov = struct.unpack('<36d', ours[end - 8 * 36:end])
    assert cov == tuple(float(i + 1) for i in range(min(n, 36))) + (0.0,) * (36 - min(n, 36))


@pytest.mark.parametrize('xs', [[], [1.0], [1.0, 2.0, 3.0], [1.0, 2.0, 3.0, 4.0, 5.0]])
def test_bounded_sequence_cut_like_mcap_ros2(xs):
    msg = {'x': xs, 'y': [7], 's': 'ab'}
    ours = encoder_for(BOUNDED, BOUNDED_TEXT)(msg)
    assert ours == _mcap_ros2_encode(BOUNDED, BOUNDED_TEXT, msg)
    kept = min(len(xs), 3)
    # header, uint32 count, doubles aligned to 8 after the header
    assert struct.unpack_from('<I', ours, 4) == (kept,)
    start = 4 + (8 if kept else 4)
    assert struct.unpack_from(f'<{kept}d', ours, start) == tuple(xs[:kept])
