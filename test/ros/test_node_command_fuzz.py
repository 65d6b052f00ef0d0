"""
Regressions of the node's command path and start-up, found by fuzzing.

* A fast stream that mixes valid and malformed commands never resets the vehicle or moves its
  clock backwards (it once made the node take the state ahead of the wall clock for a clock
  that went backwards, and reset it many times a second).
* Every command is counted exactly once, under the reason it got.
* Arguments and parameters that rcl refuses at start-up give one line and status 2.
"""
import os
import subprocess
import sys
import time

from hydroelastic_ros.ros.testing import running_node
import numpy as np
import pytest

pytestmark = pytest.mark.ros

COUNTED = ('commands_accepted', 'commands_clamped', 'commands_rejected_nonfinite',
           'commands_rejected_frame', 'commands_malformed', 'commands_superseded',
           'commands_dropped')


@pytest.mark.parametrize('bad', ['raw', 'nan'])
def test_fast_mixed_stream_never_resets_and_counts_each_command_once(domain_id, node_params,
                                                                     bad):
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile
    p = node_params(command_timeout_s=600.0)
    with running_node(p, domain_id=domain_id, namespace=f'/fuzz_{bad}') as node:
        node.wait_for_outputs(5, topic='odom')
        raw_pub = node.client.create_publisher(WrenchStamped, f'/fuzz_{bad}/cmd_wrench',
                                               QoSProfile(depth=1000))
        node.wait_for(lambda: raw_pub.get_subscription_count() > 0, 10.0, 'the subscription')
        nan = node.wrench_msg([float('nan'), 0.0, 0.0, 0.0, 0.0, 0.0])
        # 2 kHz for 3 s: alternately a valid command and a malformed (4 raw bytes) or NaN one
        t_next = time.monotonic()
        for i in range(3000):
            if i % 2:
                raw_pub.publish(b'\x00\x01\x00\x00' if bad == 'raw' else nan)
            else:
                node.send([10.0 + (i % 7), 0.0, 0.0, 0.0, 0.0, 0.0])
            t_next += 0.0005
            time.sleep(max(t_next - time.monotonic(), 0.0))
        # the last command has a distinct effect: once it shows, every earlier one was taken
        before = np.array(node.messages('modal_state')[-1].effort)
        node.send([0.0, 0.0, 500.0, 0.0, 0.0, 0.0])
        node.wait_for(lambda: not np.array_equal(
            np.array(node.messages('modal_state')[-1].effort), before), 10.0,
            'the last command to take effect')
        t_effect = node.messages('modal_state')[-1].header.stamp
        t_effect = t_effect.sec * 1_000_000_000 + t_effect.nanosec
        d = node.diagnostics_until(lambda d: int(d['stamp_ns']) > t_effect)
        assert d['reset_epoch'] == '0' and d['clock_restarts'] == '0', d
        assert d['nonfinite_resets'] == '0' and d['resets'] == '0'
        assert int(d['commands_received']) == sum(int(d[k]) for k in COUNTED), d
        reason = 'commands_malformed' if bad == 'raw' else 'commands_rejected_nonfinite'
        assert int(d[reason]) > 0
        odom = node.messages('odom')
        stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in odom])
        assert np.all(np.diff(stamps) > 0), 'odom stamps went backwards'
        z = np.array([m.pose.pose.position.z for m in odom])
        # the vehicle starts at z = -10 m and never jumps back there once it moved
        assert np.all(np.abs(np.diff(z)) < 1e-2), 'the vehicle jumped'


def test_latency_is_none_before_the_first_command(domain_id, node_params):
    with running_node(node_params(), domain_id=domain_id, namespace='/nolat') as node:
        d = node.diagnostics()
        assert d['latency_p99_ms'] == d['latency_max_ms'] == 'none'
        assert d['latency_samples'] == '0'


def _start(tmp_path, domain_id: int, yaml_text: str) -> subprocess.CompletedProcess:
    f = tmp_path / 'params.yaml'
    f.write_text(yaml_text)
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    return subprocess.run([sys.executable, '-m', 'hydroelastic_ros.ros.node', '--ros-args',
                           '--params-file', str(f)], capture_output=True, text=True,
                          timeout=60, env=env)


@pytest.mark.parametrize('body, words', [
    ('    load_station_names: [a, 5]\n', 'same type'),           # a mixed list
    ('    load_station_names: [a\n', 'params file'),             # a YAML syntax error
    (f'    load_station_names: [{"a" * 400}]\n    load_station_x: [0.0]\n',
     'load_station_names'),                                      # beyond rcl's topic length
])
def test_start_up_errors_from_rcl_are_one_line_and_status_2(tmp_path, domain_id, body,
                                                            words):
    r = _start(tmp_path, domain_id, 'hydroelastic_node:\n  ros__parameters:\n' + body)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in r.stderr, r.stderr
    assert lines[0].startswith('hydroelastic_node: ') and words in lines[0], lines[0]
