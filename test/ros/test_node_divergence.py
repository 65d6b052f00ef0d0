"""
A diverging run, live with the native loop, replays bit for bit across its reset.

The demo vehicle's clamped roll torque (80.5 kN m) drives the integration unstable within
0.2 s. The C thread stops at the first publish step beyond the runner's divergence bounds
(hydro_block_tick tests them), does not publish it, and the Python thread resets there: the
recording holds no diverged output, and the replay, which applies the same bounds, resets at
the same step and gives the same numbers.
"""
import signal

from hydroelastic_ros.cli.replay import main as replay_main
from hydroelastic_ros.io.recording.mcap_io import read_messages
from hydroelastic_ros.ros.testing import odom_by_stamp, running_node
import numpy as np
import pytest

pytestmark = pytest.mark.ros

ROLL = [0.0, 0.0, 0.0, 1e5, 0.0, 0.0]


def modal_by_stamp(path):
    res = {}
    for rec in read_messages(path):
        if rec.topic.endswith('/modal_state'):
            m = rec.decode()
            t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            res[t] = np.concatenate([m.position, m.velocity, m.effort])
    return res


def test_native_loop_resets_where_the_replay_does(tmp_path, domain_id):
    rec = tmp_path / 'live.mcap'
    with running_node({'record_path': str(rec)}, domain_id=domain_id,
                      node_args=['--native-publish', 'auto']) as node:
        node.wait_for_outputs(20)
        d = node.diagnostics_until(lambda d: int(d.get('native_publishes', 0)) > 50)
        assert d['nonfinite_resets'] == '0'
        node.play([(0.0, ROLL)])
        d = node.diagnostics_until(lambda d: d['nonfinite_resets'] != '0')
        assert d['nonfinite_resets'] == '1'
        # the C thread steps the new epoch on
        n = int(d['native_publishes'])
        node.diagnostics_until(lambda d: int(d['native_publishes']) > n + 50)
        assert node.stop(signal.SIGTERM) == 0, node.log()[-2000:]
    out = tmp_path / 'replay.mcap'
    assert replay_main([str(rec), '-o', str(out), '-q']) == 0
    for read in (odom_by_stamp, modal_by_stamp):
        live, replayed = read(rec), read(out)
        assert sorted(live) == sorted(replayed)
        a = np.array([live[t] for t in sorted(live)])
        b = np.array([replayed[t] for t in sorted(live)])
        assert np.array_equal(a, b)              # bit for bit, across the reset
    odom = np.array(list(odom_by_stamp(rec).values()))
    speed = np.sqrt((odom[:, 7:10] ** 2).sum(axis=1))
    assert np.isfinite(odom).all() and speed.max() <= 1500.0    # nothing diverged recorded
    assert speed.max() > 1.0                     # the torque did act before the reset
