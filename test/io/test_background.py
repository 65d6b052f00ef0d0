"""The replay's background stage: order, bounded queue, errors raised in the caller."""
from __future__ import annotations

import threading

from hydroelastic_ros.io.background import OrderedWorker
import pytest


def test_jobs_run_in_order_in_another_thread():
    seen, threads = [], set()

    def job(i):
        seen.append(i)
        threads.add(threading.get_ident())

    with OrderedWorker(job, depth=2) as w:
        for i in range(200):
            w.submit(i)
    assert seen == list(range(200))
    assert threads and threading.get_ident() not in threads


def test_queue_is_bounded_by_depth():
    gate = threading.Event()
    started = threading.Event()

    def job(i):
        started.set()
        gate.wait(5)

    w = OrderedWorker(job, depth=1)
    w.submit(0)
    assert started.wait(5)            # job 0 runs and blocks on the gate
    w.submit(1)                       # fills the one queue slot
    blocked = threading.Thread(target=w.submit, args=(2,))
    blocked.start()
    blocked.join(0.2)
    assert blocked.is_alive()          # the third submit waits for room
    gate.set()
    blocked.join(5)
    assert not blocked.is_alive()
    w.close()


def test_an_error_is_raised_in_the_caller_and_stops_later_jobs():
    seen = []

    def job(i):
        if i == 3:
            raise OSError('disk full')
        seen.append(i)

    w = OrderedWorker(job, depth=1)
    with pytest.raises(OSError, match='disk full'):
        for i in range(50):
            w.submit(i)
        w.close()
    w.close()                          # idempotent, the error was reported once
    assert seen == [0, 1, 2]


def test_caller_failure_abandons_the_queue_without_masking_the_error():
    seen = []
    with pytest.raises(KeyError):
        with OrderedWorker(seen.append, depth=4) as w:
            w.submit(1)
            raise KeyError('caller')
    with pytest.raises(RuntimeError):
        w.submit(2)


def test_depth_must_be_positive():
    with pytest.raises(ValueError):
        OrderedWorker(print, depth=0)
