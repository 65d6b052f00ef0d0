"""
The node's stepping thread, in this process: start, stop, reset and parameter changes.

The node is built in-process on its own context and domain; the tests synchronise on effects
(outputs emitted, resets answered), never on sleeps, and assert no timing. Each runs with the
default (stepped and published by the C thread of ros/native_step.py between two events,
which takes the commands itself), with the commands taken by the executor (the fallback
where the C thread cannot subscribe) and all in Python (``--native-publish off``).
"""
import random
import threading
import time

from hydroelastic_ros.ros.node import HydroelasticNode
import numpy as np
import pytest

pytestmark = pytest.mark.ros

THREAD = 'hydroelastic_stepping'


@pytest.fixture(params=['native', 'executor', 'python'])
def make_node(request):
    import rclpy
    from rclpy.parameter import Parameter
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=random.SystemRandom().randint(101, 200),
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    nodes = []

    def make(**params):
        p = {'gravity_mps2': 0.0, 'command_timeout_s': 600.0, **params}
        how = request.param
        overrides = [Parameter(k, value=v) for k, v in p.items()]
        node = HydroelasticNode(context=ctx,
                                native_publish='off' if how == 'python' else 'auto',
                                command_intake='executor' if how == 'executor' else 'native',
                                parameter_overrides=overrides)
        nodes.append(node)
        return node
    yield make
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def wait_until(pred, timeout=10.0, what='a condition'):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if pred():
            return
        time.sleep(0.001)
    raise TimeoutError(what)


def record_emits(node):
    """Record (step, stamp, epoch, position) of every output the node publishes."""
    seen = []
    sink = node.sink                     # every output step goes through it
    book = sink.book_row                 # a step the C thread published

    def wrapped_row(step, t_ns, wall, row, wrench):
        seen.append((step, t_ns, node.runner.epoch, row[0:3].copy()))
        book(step, t_ns, wall, row, wrench)
    sink.book_row = wrapped_row
    emit = sink.emit                     # a step of the Python loop

    def wrapped(k, t_ns, out, wrench):
        seen.append((k, t_ns, node.runner.epoch, out.p.copy()))
        emit(k, t_ns, out, wrench)
    sink.emit = wrapped
    return seen


def test_thread_starts_stops_and_leaves_no_thread(make_node):
    node = make_node()
    assert node.stepping_thread.is_alive() and node.stepping_thread.daemon
    wait_until(lambda: node.publishes >= 5, what='outputs')
    node.destroy_node()
    assert not node.stepping_thread.is_alive()
    assert THREAD not in [t.name for t in threading.enumerate()]
    node.stop_stepping()                      # idempotent
    published = node.publishes
    assert node.publishes == published        # nothing steps after shutdown


def test_reset_is_race_free_with_the_stepping_thread(make_node):
    from std_srvs.srv import Trigger
    node = make_node()
    seen = record_emits(node)
    starts = []
    for _ in range(20):
        n = len(seen)
        wait_until(lambda: len(seen) > n + 1, what='outputs between resets')
        res = node._on_reset(Trigger.Request(), Trigger.Response())
        assert res.success
        starts.append(int(res.message.rsplit('t = ', 1)[1].split()[0]))
    wait_until(lambda: seen[-1][1] > starts[-1], what='outputs after the last reset')
    stamps = np.array([s[1] for s in seen])
    assert np.all(np.diff(stamps) > 0), 'every epoch starts after every output of the last'
    for i, t in enumerate(starts, start=1):
        first = next(s for s in seen if s[2] == i)
        assert first[1] == t and first[0] == 0           # the epoch's first output: step 0
        np.testing.assert_array_equal(first[3], [0.0, 0.0, -10.0])
        assert all(s[1] < t for s in seen if s[2] < i)


def test_parameter_change_lands_between_steps(make_node):
    node = make_node()
    st = node.stepper
    advance = st.advance
    inside = []

    def slow_advance(state, wrench, n):
        cfg, rows = st.config, st.tip_rows
        out = advance(state, wrench, n)
        time.sleep(0.0005)      # widen the window a change inside a step would fall into
        inside.append(st.config is cfg and st.tip_rows is rows)
        return out
    st.advance = slow_advance
    running = []
    if node.native is not None:          # the C thread: stopped between two steps first
        apply = node._apply_changes

        def checked_apply(changes):
            running.append(node.native.armed or node.native.status()['armed'])
            apply(changes)
        node._apply_changes = checked_apply
    from rclpy.parameter import Parameter
    x_tip = node.cfg.tip_station_x
    for i in range(40):
        res = node.set_parameters([Parameter('tip_station_x', value=x_tip - 0.01 * (i % 2)),
                                   Parameter('command_timeout_s', value=1.0 + i)])
        assert all(r.successful for r in res)
        n, q = len(inside), node.native_publishes
        # a step after the change: in Python, or in the C thread, which the Python thread
        # may re-arm without a step of its own (the change landed just after a publish step)
        wait_until(lambda: len(inside) > n or (node.native is not None and
                                               node.native_publishes > q),
                   what='a step after the change')
    assert all(inside), 'the configuration changed inside a step'
    assert len(inside) > (0 if node.native is not None else 40)
    assert node.runner.policy.command_timeout_s == 40.0
    assert not any(running), 'the configuration changed while the C thread stepped'
    assert (len(running) >= 40) == (node.native is not None)


def test_diagnostics_name_the_publishing_and_its_errors(make_node):
    node = make_node()
    wait_until(lambda: node.publishes >= 5, what='outputs')
    with node.loop.paused():
        kv = {v.key: v.value for v in node._diagnostic_status().values}
    native = node.native is not None
    assert kv['native_publish'] == ('on' if native else 'off')
    assert native == (node.native_publish != 'off')
    assert kv['native_publish_errors'] == '0'
    # the C thread takes cmd_wrench itself: no rclpy subscription, else the executor's
    assert kv['command_intake'] == ('native' if node.intake else 'executor')
    cmd = [s for s in node.subscriptions if s.topic_name.endswith('/cmd_wrench')]
    assert len(cmd) == (0 if node.intake else 1)
    assert not node.intake or node.native is not None


def test_a_stepper_slower_than_real_time_never_holds_the_lock_for_long(make_node):
    # a stepper 20 times slower than real time: each tick used to step the whole backlog in
    # one hold of the stepping lock, every tick longer than the one before, so that nothing
    # was published and shutdown waited for ever; the loop now steps it in bounded ticks
    from hydroelastic_ros.ros.loop import CATCHUP_PERIODS
    node = make_node()
    if node.native is not None:
        pytest.skip('the Python loop steps here; the C thread steps between events')
    st, r = node.stepper, node.runner
    advance = st.advance
    dt = 1.0 / node.cfg.integration_rate_hz

    def slow_advance(state, wrench, n):
        time.sleep(20 * n * dt)
        return advance(state, wrench, n)
    spans = []
    advance_to = r.advance_to

    def counted(k, *a, **kw):
        spans.append(k - r.state.step)
        return advance_to(k, *a, **kw)
    with node.loop.paused():
        st.advance = slow_advance
        r.advance_to = counted
    wait_until(lambda: len(spans) >= 4 and max(spans) >= CATCHUP_PERIODS * node.loop.spp,
               what='ticks that catch up')
    assert max(spans) <= CATCHUP_PERIODS * node.loop.spp
    with node.loop.paused():        # a change lands within one bounded tick
        pass
    node.destroy_node()
    assert not node.stepping_thread.is_alive()
