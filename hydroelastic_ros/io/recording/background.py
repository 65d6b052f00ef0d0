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

__all__ = ['OrderedProcess', 'OrderedWorker']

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


_ABORT = '__abort__'


class OrderedProcess:
    """
    :class:`OrderedWorker`'s contract, with the jobs run in a forked child process.

    ``fn(*args)`` runs in the child for each :meth:`submit`, in order; ``finish()`` runs there
    after the last job (at :meth:`close`, whose return value is its result) and ``abort()``
    when the caller fails (the ``with`` block exits with an exception). The child has its own
    GIL, so a job costs the caller only the pickling of its arguments through a pipe: the
    replay's encode-and-write stage runs beside the stepping and planning instead of taking
    turns with them.

    The child is forked when this is constructed: ``fn``, ``finish`` and ``abort`` work on
    the objects as they are then (the caller must not use them afterwards; see
    :meth:`hydroelastic_ros.io.recording.mcap_io.McapWriter.hand_over`). An exception in the child
    is sent back and raised by the next :meth:`submit` or by :meth:`close`; a child that dies
    without a word raises :class:`ChildProcessError`.
    """

    def __init__(self, fn: Callable[..., Any], *, finish: Callable[[], Any] = lambda: None,
                 abort: Callable[[], Any] = lambda: None) -> None:
        import multiprocessing
        ctx = multiprocessing.get_context('fork')
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_child_loop, args=(child, self._conn, fn, finish, abort),
                                 name='hydroelastic-writer', daemon=True)
        self._proc.start()
        child.close()
        self._closed = False
        self._error: BaseException | None = None

    def _fail(self) -> None:
        if self._error is None:
            kind, value = self._reply()
            self._error = value if kind == 'error' else RuntimeError('unexpected reply')
        self._closed = True
        self._proc.join()
        raise self._error

    def _reply(self) -> tuple[str, Any]:
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            self._proc.join()
            return 'error', ChildProcessError(
                f'the writer process ended with status {self._proc.exitcode} without a reply')

    def submit(self, *args: Any) -> None:
        """Send one job to the child (blocks while the pipe is full); raise the child's error."""
        if self._closed:
            raise RuntimeError('OrderedProcess is closed')
        if self._conn.poll():            # the child only speaks to report a failure
            self._fail()
        try:
            self._conn.send(args)
        except (BrokenPipeError, OSError):
            self._fail()

    def close(self) -> Any:
        """Wait for every job and ``finish()``; return its result or raise the child's error."""
        if self._closed:
            if self._error is not None:
                raise self._error
            return None
        try:
            self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        kind, value = self._reply()
        self._closed = True
        self._proc.join()
        if kind == 'error':
            self._error = value
            raise value
        return value

    def __enter__(self) -> 'OrderedProcess':
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
            return
        if not self._closed:       # the caller failed: the child aborts, its error is moot
            self._closed = True
            try:
                self._conn.send(_ABORT)
                self._conn.recv()
            except (BrokenPipeError, EOFError, OSError):
                pass
            self._proc.join()


def _child_loop(conn, parent_end, fn, finish, abort) -> None:
    """Run the jobs of an :class:`OrderedProcess` in its child, until None or ``_ABORT``."""
    parent_end.close()
    try:
        while True:
            job = conn.recv()
            if job is None:
                result = finish()
                conn.send(('ok', result))
                return
            if isinstance(job, str) and job == _ABORT:
                abort()
                conn.send(('ok', None))
                return
            fn(*job)
    except BaseException as exc:  # noqa: B902 - reported to the parent, which raises it
        try:
            abort()
        finally:
            try:
                conn.send(('error', exc))
            except Exception:  # noqa: BLE001 - an unpicklable error: its text
                conn.send(('error', RuntimeError(f'{type(exc).__name__}: {exc}')))
