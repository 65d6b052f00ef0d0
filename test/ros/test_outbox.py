"""
The native publishing thread of the live node (ros/_outbox.c through ros/outbox.py), dry.

A dry outbox publishes nothing and records when it would have: the tests check the order,
that nothing goes before its time, what a cancel leaves, and the refusals. They wait for the
effect (the steps drained), never for a fixed time, and assert no duration.
"""
import time

from hydroelastic_ros.ros.outbox import Outbox, OutboxError
import pytest


def drained(ob, n, timeout=10.0):
    got, t_end = [], time.monotonic() + timeout
    while len(got) < n and time.monotonic() < t_end:
        got += ob.drain()
        time.sleep(0.001)
    return got


def test_steps_go_in_order_and_never_before_their_time():
    ob = Outbox(16, dry=True)
    try:
        t0 = time.time_ns() + 2_000_000
        times = [t0 + k * 1_000_000 for k in range(10)]
        for k, t in enumerate(times):
            ob.push(t, 100 + k, [(0, b'abc' * k), (0, b'')])
        got = drained(ob, 10)
        assert [s for s, _ in got] == list(range(100, 110))
        assert all(w >= t for (_, w), t in zip(got, times))
        assert ob.pending == 0 and ob.errors == 0
    finally:
        ob.close()


def test_cancel_drops_what_is_not_published_and_tells_the_last_step():
    ob = Outbox(16, dry=True)
    try:
        assert ob.cancel() is None                       # nothing published yet
        now = time.time_ns()
        ob.push(now, 1, [(0, b'x')])                     # due at once
        assert drained(ob, 1) and ob.cancel() == 1
        ob.push(now + 3_600_000_000_000, 2, [(0, b'y')])  # in an hour
        assert ob.pending == 1
        assert ob.cancel() == 1 and ob.pending == 0      # dropped, never published
        assert ob.drain() == []
        ob.push(now, 3, [])                              # after a cancel: goes on
        assert [s for s, _ in drained(ob, 1)] == [3]
    finally:
        ob.close()


def test_refusals_and_close():
    ob = Outbox(2, dry=True)
    late = time.time_ns() + 3_600_000_000_000
    ob.push(late, 5, [])
    with pytest.raises(OutboxError, match='not after'):
        ob.push(late, 5, [])
    ob.push(late, 6, [])
    with pytest.raises(OutboxError, match='full'):
        ob.push(late, 7, [])
    ob.close()
    ob.close()                                           # idempotent
    assert ob.cancel() is None and ob.drain() == [] and ob.pending == 0
    with pytest.raises(OutboxError, match='closed'):
        ob.push(late, 8, [])
