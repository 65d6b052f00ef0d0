"""
A launch on a basis family: the live node's recording replays bit for bit.

The node runs the family of the paper body (``basis_file``, detected by schema), launched
vertically from 10 m depth at 15 m/s (``initial_position``, ``initial_rpy_deg``,
``initial_velocity``); /diagnostics reports the wetted fraction, the force model and the
wet frequencies; the recorded odometry, modal state, ``immersion``, ``wet_frequencies`` and
the structural topics (``loads/<station>``, ``sensor/<station>``, ``body_markers``, ``/tf``)
are reproduced by hydroelastic_replay bit for bit, through the crossing.
"""
import signal

from hydroelastic_ros.cli.replay import main as replay_main
from hydroelastic_ros.io.recording.mcap_io import list_topics, read_messages
from hydroelastic_ros.ros.testing import running_node
import numpy as np
import pytest

pytestmark = pytest.mark.ros

LAUNCH = {'initial_position': [0.0, 0.0, -10.0], 'initial_rpy_deg': [0.0, -90.0, 0.0],
          'initial_velocity': [15.0, 0.0, 0.0, 0.0, 0.0, 0.0],
          'sensor_station_names': ['imu'], 'sensor_station_x': [0.5]}
STRUCTURAL = ('/loads/midship', '/loads/quarter_aft', '/loads/quarter_fwd', '/sensor/imu',
              '/body_markers', '/tf')


def by_log_time(path, topic):
    out = {}
    for rec in read_messages(path):
        if rec.topic.endswith(topic):
            m = rec.decode()
            if topic == '/immersion':
                out[rec.log_time_ns] = np.array([m.data])
            elif topic == '/wet_frequencies':
                out[rec.log_time_ns] = np.array(m.data)
            elif topic == '/odom':
                p, q = m.pose.pose.position, m.pose.pose.orientation
                v, w = m.twist.twist.linear, m.twist.twist.angular
                out[rec.log_time_ns] = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w,
                                                 v.x, v.y, v.z, w.x, w.y, w.z])
            else:
                out[rec.log_time_ns] = np.concatenate([m.position, m.velocity, m.effort])
    return out


def test_launch_live_replays_bit_for_bit(tmp_path, domain_id, paper_family_file):
    rec = tmp_path / 'live.mcap'
    params = dict(LAUNCH, basis_file=str(paper_family_file), record_path=str(rec))
    with running_node(params, domain_id=domain_id, startup_timeout=60.0) as node:
        node.play([(0.0, [0.0] * 6), (0.05, [200.0, 0.0, 0.0, 0.0, 0.0, 0.0])])
        # wait for the effect: out of the water (the published wetted fraction reached 0)
        d = node.diagnostics_until(lambda d: float(d.get('wetted_fraction_min', 1)) == 0.0,
                                   timeout=30.0)
        assert d['exit_force_model'] == 'lagrange' and d['nose_first'] == 'false'
        assert float(d['wetted_fraction_max']) == 1.0
        f1 = float(d['wet_freq_hz.bend_z_1'])
        s = float(d['wetted_fraction'])
        # the first bending frequency at the current s: dry 52.67 Hz out of the water, the
        # family's 35.79 Hz fully wetted, in between while crossing
        assert (f1 == pytest.approx(52.6726, rel=1e-4) if s == 0.0 else 35.7 < f1 < 52.7)
        assert node.stop(signal.SIGTERM) == 0, node.log()[-2000:]
    out = tmp_path / 'replay.mcap'
    assert replay_main([str(rec), '-o', str(out), '-q']) == 0
    imm = by_log_time(rec, '/immersion')
    s = np.array([imm[t][0] for t in sorted(imm)])
    # fully wetted at the start, out of the water when the node was stopped (possibly back
    # in since: the stop is not timed), through the crossing in between
    assert s[0] == 1.0 and s.min() == 0.0 and np.any((s > 0.05) & (s < 0.95))
    for topic in ('/odom', '/modal_state', '/immersion', '/wet_frequencies'):
        live, rep = by_log_time(rec, topic), by_log_time(out, topic)
        common = sorted(set(live) & set(rep))
        assert len(common) >= 0.95 * len(live) and len(common) > 150, (topic, len(common))
        a = np.array([live[t] for t in common])
        b = np.array([rep[t] for t in common])
        assert np.array_equal(a, b), topic                      # bit for bit
    # the structural topics of a family run: the same bytes, through the crossing
    assert set(STRUCTURAL) <= set(list_topics(rec))
    crossing = {t for t in imm if 0.0 < imm[t][0] < 1.0}
    for topic in STRUCTURAL:
        live, rep = raw_by_log_time(rec, topic), raw_by_log_time(out, topic)
        common = set(live) & set(rep)
        assert len(common) >= 0.95 * len(live) and len(common & crossing) >= 5, topic
        assert all(live[t] == rep[t] for t in common), topic     # the same bytes
    # and they say something: the midship load is finite and not zero during the crossing
    loads = {r.log_time_ns: r.decode() for r in read_messages(rec, topics=['/loads/midship'])}
    during = [loads[t].wrench for t in sorted(set(loads) & crossing)]
    assert during and all(np.isfinite(w.force.x) and np.isfinite(w.torque.y) for w in during)
    assert max(abs(w.force.x) for w in during) > 0.0


def raw_by_log_time(path, topic):
    return {r.log_time_ns: bytes(r.data) for r in read_messages(path, topics=[topic])}
