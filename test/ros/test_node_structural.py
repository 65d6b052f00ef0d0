"""
The structural topics of the live node: published over DDS, recorded, replayed bit for bit.

loads/<station>, sensor/<station>, body_markers and /tf; bending stress on /diagnostics; bad
station parameters refused at start-up (one line, exit 2) and at run time (reason on
/diagnostics, the node keeps running); deflection_scale writable.
"""
import os
import subprocess
import sys
import threading

from hydroelastic_ros.cli.replay import main as replay_main
from hydroelastic_ros.io.recording.mcap_io import list_topics, read_messages
from hydroelastic_ros.ros.testing import running_node
import pytest

pytestmark = pytest.mark.ros

COMMANDS = [(0.05 * i, [100.0 * (i % 3), -50.0 * (i % 2), 400.0 * ((i // 2) % 2), 0.0,
                        20.0 * (i % 4), 0.0]) for i in range(20)]
STRUCTURAL = ('/loads/midship', '/loads/quarter_aft', '/loads/quarter_fwd', '/loads/fin_root',
              '/sensor/imu', '/body_markers', '/tf')


def _subscribe(node, topic, msg_type):
    """Collect ``topic`` on the test client (the handle subscribes to the outputs only)."""
    from rclpy.qos import QoSProfile

    from hydroelastic_ros.ros.node import message_class
    got, lock = [], threading.Lock()

    def cb(msg):
        with lock:
            got.append(msg)
    node.client.create_subscription(message_class(msg_type), f'{node.namespace}/{topic}', cb,
                                    QoSProfile(depth=1000))
    return got


def _by_time(path, topic):
    return {r.log_time_ns: bytes(r.data) for r in read_messages(path, topics=[topic])}


def test_live_structural_topics_replay_bit_for_bit(tmp_path, domain_id):
    rec = tmp_path / 'live.mcap'
    params = {'record_path': str(rec), 'max_force_n': 1e4, 'sensor_station_names': ['imu'],
              'sensor_station_x': [0.5]}
    with running_node(params, domain_id=domain_id) as node:
        loads = _subscribe(node, 'loads/midship', 'geometry_msgs/msg/WrenchStamped')
        poses = _subscribe(node, 'sensor/imu', 'geometry_msgs/msg/PoseStamped')
        markers = _subscribe(node, 'body_markers', 'visualization_msgs/msg/MarkerArray')
        node.wait_for_subscriber()
        node.play(COMMANDS)
        node.wait_for(lambda: len(loads) >= 20 and len(markers) >= 8 and len(poses) >= 20,
                      timeout=20.0, what='structural topics')
        d = node.diagnostics_until(lambda d: float(d.get('max_stress_pa', 0)) > 0)
        # the C thread keeps stepping with these taken: the Python thread publishes them
        # from its rows
        n0 = int(d['native_publishes'])
        node.diagnostics_until(lambda d: int(d['native_publishes']) > n0 + 100)
        assert float(d['stress_pa.midship']) >= 0.0 and 'fin_root' in d['load_stations']
        assert loads[-1].header.frame_id == 'base_link'
        assert len(markers[-1].markers) == 2
        assert node.stop() == 0, node.log()[-2000:]
    assert set(STRUCTURAL) <= set(list_topics(rec))
    out = tmp_path / 'replay.mcap'
    assert replay_main([str(rec), '-o', str(out), '-q']) == 0
    for topic in STRUCTURAL:
        live, rep = _by_time(rec, topic), _by_time(out, topic)
        common = sorted(set(live) & set(rep))
        assert len(common) >= (8 if topic == '/body_markers' else 20), (topic, len(common))
        assert all(live[t] == rep[t] for t in common), topic     # the same bytes
    # what was published is what was recorded (field by field: rclpy's serializer leaves the
    # padding bytes undefined, so its bytes are not comparable)
    from rclpy.serialization import deserialize_message
    for topic, got in (('/loads/midship', loads), ('/sensor/imu', poses),
                       ('/body_markers', markers)):
        recorded = _by_time(rec, topic)
        stamps = [_stamp(m) for m in got]
        assert len(got) >= 8 and all(t in recorded for t in stamps), topic
        assert all(m == deserialize_message(recorded[t], type(m))
                   for m, t in zip(got, stamps)), topic


def _stamp(m) -> int:
    h = m.markers[0].header if hasattr(m, 'markers') else m.header
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def test_runtime_station_change_is_refused_with_a_reason_and_scale_is_writable(domain_id):
    with running_node({'gravity_mps2': 0.0}, domain_id=domain_id, namespace='/s2') as node:
        markers = _subscribe(node, 'body_markers', 'visualization_msgs/msg/MarkerArray')
        node.wait_for_outputs(5)
        res = node.set_parameters({'load_station_x': [0.1, 0.2, 0.3, 99.0]})
        assert not res[0].successful
        d = node.diagnostics_until(
            lambda d: 'load_station_x' in d.get('last_parameter_refusal', ''))
        why = d['last_parameter_refusal']
        assert 'read-only' in why and 'outside the body' in why, why
        assert 'load_station_x' in d['message'] and d['level'] == 1
        res = node.set_parameters({'deflection_scale': 5.0})
        assert res[0].successful, res[0].reason
        assert node.get_parameters(['deflection_scale'])['deflection_scale'] == 5.0
        node.wait_for_outputs(10)                                     # still running
        node.wait_for(lambda: len(markers) > 0, timeout=10.0, what='body_markers')


def _run_node(params_yaml, tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text(params_yaml)
    env = dict(os.environ, ROS_DOMAIN_ID=str(os.getpid() % 90 + 5))
    return subprocess.run([sys.executable, '-m', 'hydroelastic_ros.ros.node', '--ros-args',
                           '--params-file', str(f)], capture_output=True, text=True,
                          timeout=120, env=env)     # a safety net: it exits in seconds


@pytest.mark.parametrize('names, xs, needle', [
    ("['a', 'b']", '[0.0]', 'has 2 entries'),
    ("['a', 'a']", '[0.0, 0.1]', 'duplicate'),
    ("['a']", '[.nan]', 'finite'),
    ("['a']", '[99.0]', 'outside the body'),
])
def test_bad_stations_stop_the_node_with_one_line(tmp_path, names, xs, needle):
    res = _run_node('/**:\n  ros__parameters:\n'
                    f'    sensor_station_names: {names}\n    sensor_station_x: {xs}\n', tmp_path)
    assert res.returncode == 2
    err = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(err) == 1 and 'Traceback' not in res.stderr + res.stdout, res.stderr
    assert 'sensor_station' in err[0] and needle in err[0], err[0]
