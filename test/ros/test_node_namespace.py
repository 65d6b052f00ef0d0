"""
Two namespaced nodes side by side on one domain.

Also the recording, SIGKILL recovery, and the non-finite state guard (on the second node).
"""
import signal

from hydroelastic_ros.io.encoding.messages import stamp_ns
from hydroelastic_ros.ros.testing import running_node
import numpy as np
import pytest

pytestmark = pytest.mark.ros


def test_two_namespaced_nodes_side_by_side(tmp_path, domain_id, node_params):
    rec = tmp_path / 'veh1.mcap'
    # a long command timeout: the checks below wait for the 1 Hz diagnostics
    with running_node(node_params(record_path=str(rec), command_timeout_s=600.0),
                      namespace='/veh1', domain_id=domain_id) as v1, \
            running_node(node_params(command_timeout_s=600.0), namespace='/veh2',
                         domain_id=domain_id) as v2:
        want_t = [f'{ns}/{t}' for ns in ('/veh1', '/veh2')
                  for t in ('odom', 'pose', 'modal_state', 'tip_deflection', 'cmd_wrench')]
        want_s = ['/veh1/hydroelastic_node/reset', '/veh2/hydroelastic_node/reset']

        def graph():                    # discovery of the other node takes a moment
            topics = dict(v1.client.get_topic_names_and_types())
            services = dict(v1.client.get_service_names_and_types())
            return (topics, services) if all(t in topics for t in want_t) and \
                all(s in services for s in want_s) else None
        topics, services = v1.wait_for(graph, 30.0, 'both nodes in the graph')
        for t in want_t:
            assert t in topics
        assert '/veh1/hydroelastic_node/reset' in services
        assert '/veh2/hydroelastic_node/reset' in services
        v1.clear(), v2.clear()
        for _ in range(10):
            v1.send([0, 0, 500.0, 0, 0, 0])
        d1 = v1.wait_processed(10)
        v1.wait_for_stamp(d1['stamp_ns'] + 1_000_001)
        d2 = v2.diagnostics_until(lambda d: d['stamp_ns'] > d1['stamp_ns'])
        v2.wait_for_stamp(d2['stamp_ns'] + 1_000_001)
        e1 = v1.outputs()['generalized_force']
        e2 = v2.outputs()['generalized_force']
        assert np.abs(e1[-1]).max() > 0 and np.abs(e2).max() == 0
        assert int(d1['commands_received']) == 10 and int(d2['commands_received']) == 0
        assert v1.get_parameters(['max_force_n'])['max_force_n'] == 1000.0
        # SIGKILL: closed chunks survive. The node closes a chunk at the latest
        # max_chunk_age_s after its first message (checked every 0.25 s): wait until the
        # file holds the state received last, then kill it
        t_mark = stamp_ns(v1.messages('modal_state')[-1])
        v1.wait_for(lambda: _on_disk(rec).get('/veh1/modal_state', 0) >= t_mark, 30.0,
                    'the recording to reach the last state received')
        v1.proc.send_signal(signal.SIGKILL)
        v1.proc.wait(5)
    last = _on_disk(rec)
    assert '/veh1/cmd_wrench' in last and '/veh1/odom' in last, sorted(last)
    assert last['/veh1/modal_state'] >= t_mark, (t_mark - last['/veh1/modal_state']) * 1e-9


def _on_disk(path):
    """
    Return the latest log time of each topic in the file as it is now (0: none yet).

    Every topic with a channel record is listed; a torn tail (the open chunk of a killed or
    running writer) is skipped.
    """
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader
    channels, last = {}, {}
    with open(path, 'rb') as f:
        try:
            for r in StreamReader(f, skip_magic=False).records:
                if isinstance(r, Channel):
                    channels[r.id] = r.topic
                    last.setdefault(r.topic, 0)
                elif isinstance(r, Message):
                    topic = channels[r.channel_id]
                    last[topic] = max(last[topic], r.log_time)
        except Exception:  # noqa: BLE001 - the torn tail
            pass
    return last


def test_nonfinite_state_is_reset_and_reported_as_error(domain_id, node_params):
    """
    Reset on a diverging state, publish nothing non-finite, and report ERROR.

    A stiff quadratic damping makes the integration diverge under a huge wrench.
    """
    p = node_params(quadratic_damping=[1e9] * 6, max_force_n=1e9, max_torque_nm=1e9)
    with running_node(p, domain_id=domain_id, namespace='/blowup') as node:
        node.clear()
        node.send([1e9, 1e9, 1e9, 1e9, 1e9, 1e9])
        d = node.diagnostics_until(lambda d: d['level'] == 2)
        assert int(d['nonfinite_resets']) >= 1 and int(d['reset_epoch']) >= 1, d
        node.wait_for_stamp(int(d['epoch_start_ns']), 10)
        out = node.outputs()
        for k in ('eta', 'eta_dot', 'generalized_force', 'tip', 'position', 'twist'):
            assert np.all(np.isfinite(out[k])), k
        np.testing.assert_allclose(out['position'][-1], [0, 0, -10.0], atol=1e-9)
        assert 'non-finite' in node.log()
