"""
One background thread that runs jobs in order: the replay's encode-and-write stage.

The replay steps in the compiled stepper, which releases the GIL, and then encodes and
frames the outputs in Python. With :class:`OrderedWorker` the second stage of window i runs
while the first stage of window i + 1 steps, so the two overlap on two cores. Jobs run one at a
time, in submission order, so the output is the same bytes as a serial run.

The queue holds at most ``depth`` jobs: :meth:`submit` blocks when it is full, which bounds
the memory to ``depth`` windows. An exception in a job is kept. :meth:`submit` and
:meth:`close` raise it in the caller's thread, and no later job runs. :meth:`close` waits for
every job already submitted.

IO layer: the standard library only.
"""
from __future__ import annotations

import queue
import threading
from typing import Any, Callable

__all__ = ['OrderedWorker']

_STOP = object()


class OrderedWorker:
    """Run ``fn(*args)`` for each :meth:`submit` in a background thread, in order."""

    def __init__(self, fn: Callable[..., Any], *, depth: int = 2,
                 name: str = 'hydroelastic-writer') -> None:
        if depth < 1:
            raise ValueError(f'depth must be >= 1, got {depth}')
        self._fn = fn
        self._jobs: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None     # set once; no job runs after it
        self._reported = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            if job is _STOP:
                return
            if self._error is not None:
                continue                     # drain: nothing runs after a failure
            try:
                self._fn(*job)
            except BaseException as exc:  # noqa: B902 - re-raised in the caller's thread
                self._error = exc

    def _raise(self) -> None:
        if self._error is not None and not self._reported:
            self._reported = True
            raise self._error

    def submit(self, *args: Any) -> None:
        """Queue one job (blocks while ``depth`` jobs wait); raise an earlier job's error."""
        if self._closed:
            raise RuntimeError('OrderedWorker is closed')
        self._raise()
        self._jobs.put(args)

    def close(self) -> None:
        """Wait for every submitted job, stop the thread; raise a job's error (idempotent)."""
        if not self._closed:
            self._closed = True
            self._jobs.put(_STOP)
            self._thread.join()
        self._raise()

    def __enter__(self) -> 'OrderedWorker':
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
            return
        # the caller failed: stop without raising a job's error over the caller's
        self._closed = True
        self._reported = True
        if self._error is None:
            self._error = RuntimeError('abandoned')
        self._jobs.put(_STOP)
        self._thread.join()
