"""
SIGINT and SIGTERM finish a recording made by the stepping thread, and it holds its rule.

With ``publish_on_command`` the recorded outputs are exactly the publish steps plus the steps
at which the recorded commands took effect (their log times), and the metadata says so.
"""
import signal

from hydroelastic_ros.io.recording.mcap_io import read_messages, ReadReport
from hydroelastic_ros.io.recording.metadata import parse_run_metadata
from hydroelastic_ros.ros.testing import running_node
import numpy as np
import pytest

pytestmark = pytest.mark.ros

PUBLISH_NS = 4_000_000


@pytest.mark.parametrize('sig, native', [(signal.SIGINT, 'auto'), (signal.SIGTERM, 'auto'),
                                         (signal.SIGINT, 'off')])
def test_signal_finishes_the_recording_with_its_output_steps(tmp_path, domain_id,
                                                             node_params, sig, native):
    rec = tmp_path / 'rule.mcap'
    with running_node(node_params(record_path=str(rec), command_timeout_s=600.0),
                      domain_id=domain_id, node_args=['--native-publish', native]) as node:
        for i in range(8):
            node.send([0.0, 0.0, 100.0 * (i + 1), 0.0, 0.0, 0.0])
            node.wait_for_outputs(3)
        d = node.wait_processed(8)
        node.wait_for_stamp(d['stamp_ns'] + PUBLISH_NS)
        assert node.stop(sig) == 0, node.log()[-2000:]
    rep = ReadReport()
    stamps, cmd_log = [], []
    for r in read_messages(rec, allow_truncated=False, report=rep):
        if r.topic == '/modal_state':
            m = r.decode()
            stamps.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
        elif r.topic == '/cmd_wrench':
            cmd_log.append(r.log_time_ns)
    assert not rep.truncated
    meta = rep.metadata['hydroelastic_ros']
    assert parse_run_metadata(meta, str(rec)).publish_on_command
    t0 = int(meta['t0_ns'])
    stamps = np.array(stamps)
    assert np.all(np.diff(stamps) > 0), 'each output step published once, in order'
    assert len(cmd_log) == 8 - int(d['commands_superseded'])   # latest wins in the slot
    grid = (stamps - t0) % PUBLISH_NS == 0
    # every output off the publish grid is a command step, and every command step that is
    # not on the grid was published
    assert set(stamps[~grid]) <= set(cmd_log)
    off_grid_cmds = {t for t in cmd_log if (t - t0) % PUBLISH_NS and t <= stamps[-1]}
    assert off_grid_cmds <= set(stamps)
