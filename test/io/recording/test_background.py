"""The replay's background stage (thread or forked process): order, errors raised in the caller."""
from __future__ import annotations

import os
import threading

from hydroelastic_ros.io.recording.background import OrderedProcess, OrderedWorker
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
        gate.wait(60)                 # opened by the test; 60 s is only a safety net

    w = OrderedWorker(job, depth=1)
    w.submit(0)
    assert started.wait(60)           # job 0 runs and blocks on the gate
    w.submit(1)                       # fills the one queue slot
    blocked = threading.Thread(target=w.submit, args=(2,))
    blocked.start()
    blocked.join(0.2)
    assert blocked.is_alive()          # the third submit waits for room
    gate.set()
    blocked.join(60)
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


# ---------------------------------------------------------------- OrderedProcess (forked)
needs_fork = pytest.mark.skipif(not hasattr(os, 'fork'), reason='needs os.fork')


def _appender(path):
    def job(i):
        with open(path, 'a') as f:
            f.write(f'{i} {os.getpid()}\n')
    return job


@needs_fork
def test_process_jobs_run_in_order_in_a_child_and_finish_returns(tmp_path):
    log = tmp_path / 'log'
    with OrderedProcess(_appender(log), finish=lambda: ('done', os.getpid())) as w:
        for i in range(300):
            w.submit(i)
        kind, pid = w.close()
    rows = [line.split() for line in log.read_text().splitlines()]
    assert [int(r[0]) for r in rows] == list(range(300))
    assert {int(r[1]) for r in rows} == {pid} and pid != os.getpid() and kind == 'done'


@needs_fork
def test_process_error_is_raised_in_the_caller_after_abort(tmp_path):
    mark = tmp_path / 'aborted'

    def job(i):
        if i == 3:
            raise OSError(28, 'No space left on device')

    w = OrderedProcess(job, abort=mark.touch)
    with pytest.raises(OSError, match='No space left'):
        for i in range(10_000):       # the error comes back at a later submit or at close
            w.submit(i)
        w.close()
    assert mark.exists()               # the child cleaned up before reporting


@needs_fork
def test_caller_failure_makes_the_child_abort(tmp_path):
    mark, done = tmp_path / 'aborted', tmp_path / 'finished'
    with pytest.raises(KeyError):
        with OrderedProcess(lambda i: None, finish=done.touch, abort=mark.touch) as w:
            w.submit(1)
            raise KeyError('caller')
    assert mark.exists() and not done.exists()
    with pytest.raises(RuntimeError):
        w.submit(2)


@needs_fork
def test_a_child_that_dies_is_an_error_not_a_hang():
    def job(i):
        os._exit(3)

    w = OrderedProcess(job)
    with pytest.raises(ChildProcessError, match='status 3'):
        for i in range(10_000):
            w.submit(i)
        w.close()
