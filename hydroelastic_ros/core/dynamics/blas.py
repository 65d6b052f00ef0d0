"""
One BLAS thread while a model is built, so that its matrices do not depend on the machine's load.

A threaded OpenBLAS splits large products and factorisations across threads, and the split,
hence the order of the sums and the last bits, depends on the thread count
(``OPENBLAS_NUM_THREADS``, the number of cores). The stepper's matrices (the residual
flexibility of the static correction, the ZOH coefficients) and the structural matrices
built from them would then differ between a live node and a replay run in processes with
different thread counts, and the replay would no longer be bit for bit equal to the
recording. :func:`one_blas_thread` builds them with one thread, whatever the process's
setting: deterministic for a given BLAS library and CPU. It uses ``threadpoolctl`` (the
standard way to change the thread count of a loaded BLAS at run time), and does nothing
when it is missing.

Core layer: no ROS imports.
"""
from __future__ import annotations

from contextlib import contextmanager
import functools

__all__ = ['one_blas_thread', 'built_with_one_blas_thread']


@contextmanager
def one_blas_thread():
    """Limit every loaded BLAS (numpy's and scipy's) to one thread inside the block."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:      # pragma: no cover - a declared dependency
        yield
        return
    with threadpool_limits(limits=1, user_api='blas'):
        yield


def built_with_one_blas_thread(init):
    """Decorate a constructor so that it runs under :func:`one_blas_thread`."""
    @functools.wraps(init)
    def wrapped(*args, **kwargs):
        with one_blas_thread():
            return init(*args, **kwargs)
    return wrapped
