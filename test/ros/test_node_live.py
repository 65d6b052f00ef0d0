"""
One node process over real DDS, shared by the tests of this module.

The tests run in file order; each one sends its own commands and looks only at what follows
them. The last test stops it with SIGINT and reads the recording.
"""
import math
import time

from hydroelastic_ros.io.encoding.messages import stamp_ns
from hydroelastic_ros.ros.testing import running_node
import numpy as np
import pytest

pytestmark = pytest.mark.ros

FZ = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
STEP_NS = 1_000_000          # one integration step at the default 1 kHz
OUTPUT_TOPICS = ('odom', 'pose', 'modal_state', 'tip_deflection')


@pytest.fixture(scope='module')
def node(domain_id, tmp_path_factory, node_params):
    rec = tmp_path_factory.mktemp('live') / 'live.mcap'
    # a long command timeout (10 min): tests that wait for the 1 Hz diagnostics keep their
    # command however loaded the machine is; the timeout test sets its own
    with running_node(node_params(record_path=str(rec), command_timeout_s=600.0),
                      domain_id=domain_id) as n:
        n.record_path = rec
        yield n


def effort_after(node, wrench, frame_id='base_link', n=5, changes=True):
    """
    Send a command and return the effort of a state published after it took effect.

    A command expected to change the effort (``changes``) is waited for by that change, in
    every state received since it was sent (a short command timeout can end the effect
    before a loaded test looks), and the first state showing it is returned (gravity is
    off: the effort of a held command is constant); one that should not (rejected, or equal
    in effect to the held one) by the node's count of received commands, and then for an
    output stamped after that count was published.
    """
    d0 = node.diagnostics()
    before = np.array(node.messages('modal_state')[-1].effort)
    start = node.count()
    node.send(wrench, frame_id)
    if changes:
        # an effort that differs from the held one and is not zero (a timed-out command
        # falls to zero: that is not this command's effect)
        def changed():
            return next(([np.array(m.effort)] for m in node.message_range('modal_state', start)[0]
                         if np.any(m.effort) and not np.array_equal(m.effort, before)), None)
        effort, = node.wait_for(changed, 30.0, 'the command to change the effort')
        node.wait_for_outputs(n, timeout=30.0)
        return effort
    d1 = node.wait_processed(int(d0['commands_received']) + 1)
    return np.array(node.wait_for_stamp(d1['stamp_ns'] + STEP_NS + 1, n)[-1].effort)


def diagnostics_until(node, pred, timeout=30.0):
    """
    Return the first diagnostics message (1 Hz) for which ``pred`` holds.

    The wait ends at the first such message; ``timeout`` is only the safety net.
    """
    return node.diagnostics_until(pred, timeout)


def diagnostics_past(node, t_ns):
    """
    Return the first diagnostics whose state is at or past the step stamped ``t_ns``.

    What it reports (counters, flags) then includes everything that step showed. Its stamp
    is the node's clock when it was sent, which may run ahead of the stepping: the step it
    reports is ``step_time_s`` (to the microsecond; a step is 1 ms).
    """
    return diagnostics_until(node, lambda d: float(d['step_time_s']) * 1e9
                             > t_ns - STEP_NS / 2)


def recorded_stamps(node, topic, t_ns):
    """
    Wait until the node's recording holds ``topic`` stamped at or after ``t_ns``.

    Returns every stamp of ``topic`` in the recording so far (its complete chunks; a chunk
    closes at the latest ``max_chunk_age_s`` after its first message). An output's log time
    is its stamp (the recording rule).
    """
    from hydroelastic_ros.io.recording.mcap_io import read_messages
    seen = {'size': -1}

    def read():
        size = node.record_path.stat().st_size
        if size == seen['size']:            # nothing new on disk: do not read it again
            return None
        seen['size'] = size
        recs = read_messages(node.record_path, topics=[f'/{topic}'], on_warning=lambda _: None)
        t = [r.log_time_ns for r in recs]
        return t if t and t[-1] >= t_ns else None
    return np.array(node.wait_for(read, 30.0, f'the recording of {topic} to reach {t_ns}'),
                    np.int64)


def test_topic_names_and_types(node):
    for topic in OUTPUT_TOPICS:
        node.wait_for_outputs(1, topic=topic)
    node.diagnostics()
    want = {'/odom': 'nav_msgs/msg/Odometry', '/pose': 'geometry_msgs/msg/PoseStamped',
            '/modal_state': 'sensor_msgs/msg/JointState',
            '/tip_deflection': 'geometry_msgs/msg/Vector3Stamped',
            '/cmd_wrench': 'geometry_msgs/msg/WrenchStamped',
            '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}
    reset = '/hydroelastic_node/reset'

    def graph():
        # the client's view of the graph fills in as discovery goes: wait for every name
        # (topics and the service), then check the types
        topics = dict(node.client.get_topic_names_and_types())
        services = dict(node.client.get_service_names_and_types())
        return (topics, services) if all(k in topics for k in want) and reset in services \
            else None
    topics, services = node.wait_for(graph, 30.0, 'the topics and the reset service')
    for name, typ in want.items():
        assert topics.get(name) == [typ], (name, topics.get(name))
    assert services.get(reset) == ['std_srvs/srv/Trigger']
    ms = node.messages('modal_state')[-1]
    assert ms.header.frame_id == 'base_link' and len(ms.name) == len(ms.position) > 0
    od = node.messages('odom')[-1]
    assert (od.header.frame_id, od.child_frame_id) == ('world', 'base_link')
    assert node.messages('tip_deflection')[-1].header.frame_id == 'base_link'


def test_stamps_on_the_step_grid_at_the_publish_rate_without_gaps(node):
    """
    Check the publish rate from the stamps: on the step grid, one period apart, no gaps.

    The rate is that of the stamps (the node's clock, t_k = t0 + k dt), not of the receipt
    times: a loaded machine delivers in stalls and bursts. How late the node publishes is
    measured by ``make bench`` (bench/bench_node.py). No command is sent here, so every
    output step is a publish step (``steps_per_publish`` apart, from step 0).

    The outputs are published with a history of 10 (KEEP_LAST): a subscriber that falls
    behind by more loses the oldest, by design of a real-time publisher. So what was
    received is checked to lie on the grid and to be what the node recorded, and the
    absence of gaps is checked on the node's recording of the same outputs (the same
    bytes, written by the same output step).
    """
    got = node.get_parameters(['integration_rate_hz', 'publish_rate_hz'])
    rate = got['publish_rate_hz']
    step_ns = round(1e9 / got['integration_rate_hz'])
    period_ns = round(1e9 / rate)
    t0 = int(node.diagnostics()['epoch_start_ns'])       # epoch 0: no reset yet
    node.clear()
    n = 2 * int(rate) + 1                                  # 2 s of stamps
    received = {}
    for topic in OUTPUT_TOPICS:
        node.wait_for_outputs(n, topic=topic, timeout=30.0)
        received[topic] = np.array([stamp_ns(m) for m in node.messages(topic)], np.int64)
    first = max(t[0] for t in received.values())
    last = min(t[-1] for t in received.values())
    recorded = {}
    for topic, t in received.items():
        assert np.all((t - t0) % step_ns == 0), (topic, 'a stamp off the step grid')
        assert np.all((t - t0) % period_ns == 0), (topic, 'a stamp off the publish steps')
        assert np.all(np.diff(t) > 0), (topic, 'stamps not increasing')
        r = recorded_stamps(node, topic, t[-1])
        r = recorded[topic] = r[(r >= first) & (r <= last)]
        assert np.all((r - t0) % period_ns == 0), (topic, 'a recorded stamp off the grid')
        gaps = np.flatnonzero(np.diff(r) != period_ns)
        assert gaps.size == 0, (topic, 'not one period apart', [
            (int(r[i]), int(r[i + 1] - r[i])) for i in gaps[:5]])
        # the rate of the stamps, exactly: len - 1 periods over the span
        assert (r.size - 1) * 1e9 / (r[-1] - r[0]) == rate, topic
        inside = t[(t >= first) & (t <= last)]
        assert np.all(np.isin(inside, r)), (topic, 'received a step the node did not record')
        print(f'{topic}: {inside.size} of {r.size} output steps received')
    # the four topics carry the same output steps
    steps = list(recorded.values())
    assert all(np.array_equal(r, steps[0]) for r in steps) and steps[0].size >= n // 2


def test_command_to_state_latency(node):
    """
    Measure from sending a command to receiving the first state that reflects it.

    The effort changes with the command; gravity is off. The node-side figure (receipt to
    publish) is on /diagnostics. The figures are printed, not asserted: timing goals live in
    bench/bench_node.py (a loaded machine can deschedule the process for tens of ms). What is
    asserted holds at any load: every command shows, and the state that first shows it is
    stamped at a step boundary at or after the command was sent (a command never acts on a
    step before its receipt), on the publish grid or at the command's own step.
    """
    lat, stamps, sent_ns = [], [], []
    for i in range(40):
        before = node.messages('modal_state')
        e0 = list(before[-1].effort)
        n0 = len(before)
        wall = time.time_ns()          # the node's clock (its stamps) is the wall clock
        sent = node.send([0.0, 0.0, 100.0 * (1 + i % 2), 0.0, 0.0, 0.0])

        def first_change():
            msgs, recv = node.message_range('modal_state', n0)
            return next(((m, t) for m, t in zip(msgs, recv) if list(m.effort) != e0), None)
        msg, t_recv = node.wait_for(first_change, 30.0, f'command {i} to show in the state')
        lat.append((t_recv - sent) * 1e-9)
        stamps.append(stamp_ns(msg))
        sent_ns.append(wall)
        node.wait_for_outputs(5)
    diag = node.diagnostics()
    lat = np.array(lat) * 1e3
    print(f'end-to-end latency p50 {np.percentile(lat, 50):.2f} ms, p99 '
          f'{np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms; node-side p99 '
          f'{diag["latency_p99_ms"]} ms')
    assert lat.size == 40, 'every command was reflected in a published state'
    assert all(t >= s for t, s in zip(stamps, sent_ns)), 'a state reflected a future command'
    t_ref = stamp_ns(node.messages('modal_state')[0])     # t0 + k dt, like every stamp
    assert all((t - t_ref) % 1_000_000 == 0 for t in stamps), 'stamped off the step grid'
    p99 = float(diag['latency_p99_ms'])
    assert math.isfinite(p99) and p99 >= 0.0


def test_parameters_get_set_and_rejection_with_reason(node):
    got = node.get_parameters(['integration_rate_hz', 'publish_rate_hz', 'basis_file',
                               'thrust_point_x', 'tip_station_x', 'max_force_n'])
    assert got['integration_rate_hz'] == 1000.0 and got['publish_rate_hz'] == 250.0
    assert got['basis_file'].endswith('demo_vehicle.npz')
    assert got['thrust_point_x'] < 0 < got['tip_station_x']     # resolved: tail, nose
    assert got['max_force_n'] == 1000.0
    bad = node.set_parameters({'max_force_n': -5.0})[0]
    assert not bad.successful and 'max_force_n' in bad.reason
    ro = node.set_parameters({'integration_rate_hz': 500.0})[0]
    assert not ro.successful and 'read-only' in ro.reason
    outside = node.set_parameters({'tip_station_x': 1e3})[0]
    assert not outside.successful and 'tip_station_x' in outside.reason
    assert 'outside the body' in outside.reason
    arr = node.set_parameters({'initial_position': [0.0, 1.0]})[0]
    assert not arr.successful and 'initial_position' in arr.reason
    ok = node.set_parameters({'command_timeout_s': 0.5})[0]
    assert ok.successful
    assert node.get_parameters(['command_timeout_s'])['command_timeout_s'] == 0.5
    assert node.set_parameters({'command_timeout_s': 600.0})[0].successful


def test_nonfinite_command_rejected_and_counted(node):
    d0 = node.diagnostics()
    e_good = effort_after(node, [0, 0, 250.0, 0, 0, 0])
    e_nan = effort_after(node, [0, 0, float('nan'), 0, 0, 0], changes=False)
    node.send([float('inf'), 0, 0, 0, 0, 0])
    want = int(d0['commands_rejected_nonfinite']) + 2
    d1 = diagnostics_until(node, lambda d: int(d['commands_rejected_nonfinite']) >= want)
    assert int(d1['commands_rejected_nonfinite']) >= want
    np.testing.assert_array_equal(e_nan, e_good)   # previous command still held
    assert d1['level'] == 1 and 'rejected' in d1['message']


def test_wrong_frame_rejected(node):
    d0 = node.diagnostics()
    e_good = effort_after(node, [0, 0, 300.0, 0, 0, 0])
    e_bad = effort_after(node, [0, 0, 900.0, 0, 0, 0], frame_id='world', changes=False)
    d1 = diagnostics_until(node, lambda d: int(d['commands_rejected_frame'])
                           > int(d0['commands_rejected_frame']))
    np.testing.assert_array_equal(e_bad, e_good)
    assert int(d1['commands_rejected_frame']) == int(d0['commands_rejected_frame']) + 1


def test_beyond_limits_clamped_and_counted(node):
    d0 = node.diagnostics()
    e_lim = effort_after(node, [0, 0, 1000.0, 0, 0, 0])
    e_big = effort_after(node, [0, 0, 5.0e6, 0, 0, 0], changes=False)
    d1 = diagnostics_until(node,
                           lambda d: int(d['commands_clamped']) > int(d0['commands_clamped']))
    np.testing.assert_allclose(e_big, e_lim, rtol=1e-12)
    assert int(d1['commands_clamped']) == int(d0['commands_clamped']) + 1


def test_command_timeout_falls_back_to_zero_and_warns(node):
    assert node.set_parameters({'command_timeout_s': 0.4})[0].successful
    e = effort_after(node, [0, 0, 500.0, 0, 0, 0])
    assert np.max(np.abs(e)) > 0
    msgs = node.messages('modal_state')
    t_on = next(stamp_ns(m) for m in msgs if np.array_equal(np.array(m.effort), e))
    late = node.wait_for(lambda: [m for m in node.messages('modal_state')
                                  if stamp_ns(m) > t_on and not np.any(m.effort)],
                         5.0, 'the effort to fall to zero')
    # zero once the command is older than command_timeout_s (0.4 s), not before
    assert stamp_ns(late[0]) - t_on >= 400_000_000 - 2 * STEP_NS
    np.testing.assert_array_equal(np.array(late[-1].effort), 0.0)
    d = diagnostics_past(node, stamp_ns(late[0]))
    assert d['command_timed_out'] == 'true' and d['level'] == 1
    assert 'timed out' in d['message']
    assert 'holding zero wrench' in node.log()
    assert node.set_parameters({'command_timeout_s': 600.0})[0].successful
    effort_after(node, [0, 0, 10.0, 0, 0, 0])           # a new command clears it
    d = diagnostics_past(node, stamp_ns(node.messages('modal_state')[-1]))
    assert d['command_timed_out'] == 'false'
    assert node.set_parameters({'command_timeout_s': 600.0})[0].successful


def test_outputs_are_finite(node):
    out = node.outputs()
    for k in ('eta', 'eta_dot', 'generalized_force', 'tip', 'position', 'twist'):
        assert np.all(np.isfinite(out[k])), k


def test_reset_service_restores_initial_state(node):
    effort_after(node, [1000.0, 0, 1000.0, 0, 200.0, 0], n=50)
    p_before = node.outputs()['position'][-1]
    assert np.linalg.norm(p_before - [0, 0, -10.0]) > 1e-6
    last_before = stamp_ns(node.messages('modal_state')[-1])
    res = node.reset()
    assert res.success, res.message
    t_epoch = node.epoch_start_ns
    assert t_epoch > last_before            # after every output of the old epoch
    # the new epoch's first output is its start (in the recording: a subscriber may lose
    # an output, see the stamps test)
    for topic in ('odom', 'modal_state'):
        r = recorded_stamps(node, topic, t_epoch)
        assert r[r >= t_epoch][0] == t_epoch, topic
    # what was received of the new epoch starts on its grid, from the initial state: nothing
    # acts after a reset (held command dropped, gravity off), so every output shows it
    period_ns = 4 * STEP_NS
    first = node.wait_for_stamp(t_epoch, topic='odom')[0]
    state = node.wait_for_stamp(t_epoch, topic='modal_state')[0]
    assert (stamp_ns(first) - t_epoch) % period_ns == 0
    assert (stamp_ns(state) - t_epoch) % period_ns == 0
    pos, ori = first.pose.pose.position, first.pose.pose.orientation
    np.testing.assert_allclose([pos.x, pos.y, pos.z], [0.0, 0.0, -10.0], atol=1e-9)
    np.testing.assert_allclose([ori.x, ori.y, ori.z, ori.w], [0, 0, 0, 1], atol=1e-12)
    np.testing.assert_array_equal(np.array(state.position), 0.0)
    d = node.diagnostics_until(lambda d: int(d['resets']) >= 1)
    assert int(d['reset_epoch']) >= 1 and int(d['epoch_start_ns']) >= t_epoch


def test_diagnostics_content(node):
    # the real-time factor of a 1 s window is a timing figure: a loaded machine holds
    # catch-ups for many windows in a row (measured: none within 5 % for 30 s with two CPU
    # burners). Its goal, 1.000 +- 0.002, is measured by make bench (bench/bench_node.py);
    # here it must be reported, finite and positive
    d = node.diagnostics()
    rtf = float(d['real_time_factor'])
    print(f'real-time factor of the last window: {rtf}')
    assert math.isfinite(rtf) and rtf > 0.0
    for key in ('step_overruns', 'tick_overruns', 'command_age_s', 'commands_rejected_frame',
                'commands_rejected_nonfinite', 'commands_clamped', 'latency_p99_ms'):
        assert key in d
    assert d['basis'].startswith('demo_vehicle') and '#' in d['basis']


def test_sigint_finishes_recording_and_exits_0(node):
    from hydroelastic_ros.io.recording.mcap_io import ReadReport, list_topics, read_messages
    rc = node.stop()
    assert rc == 0, node.log()[-2000:]
    topics = list_topics(node.record_path)
    assert topics['/cmd_wrench'] == 'geometry_msgs/msg/WrenchStamped'
    for t in ('/odom', '/pose', '/modal_state', '/tip_deflection', '/diagnostics'):
        assert t in topics
    rep = ReadReport()
    n = sum(1 for _ in read_messages(node.record_path, allow_truncated=False, report=rep))
    assert n > 1000 and not rep.truncated
    assert 'hydroelastic_ros' in rep.metadata
    # an independent reader accepts it
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(node.record_path, 'rb') as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        metas = [m.name for m in r.iter_metadata()]
        assert metas[0] == 'hydroelastic_ros'
        k = sum(1 for _ in r.iter_decoded_messages(topics=['/modal_state']))
        assert k > 500
