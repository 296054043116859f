"""One BLAS thread for every least-squares fit of the project.

A multi-threaded BLAS sums in an order that depends on the thread count: the last bits of a
readout's weights change with it, and a closed loop amplifies them. With one thread,
``lmorph run``, a study's worker and any machine give the same weights (docs/architecture.md).

The BLAS thread count is a setting of the whole process (OpenBLAS's pthreads pool), and
threadpoolctl lets only one Python thread at a time change it (the "controlling thread"; the
others' calls are ignored). So the sections that need one thread take turns: a lock around
each section, which sets the limit and restores the count in the same thread. (Without the
lock, when two threads of a Dask worker fit side by side, the first to leave restores the full
count while the other is still fitting, and that fit's bits change.)
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from typing import Any

_CONTROLLER: Any = None
_LOCK = threading.RLock()


def _controller() -> Any:
    global _CONTROLLER
    if _CONTROLLER is None:
        import numpy  # noqa: F401  (load both BLAS libraries before looking them up)
        import scipy.linalg  # noqa: F401
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """A context manager that limits every loaded BLAS (numpy's and scipy's) to one thread and
    restores the count on exit. Thread-safe: the sections of several threads take turns (a
    re-entrant lock; sections nest).

    The libraries are looked up once (``threadpoolctl.threadpool_limits`` looks them up on every
    call, about 1 ms).
    """
    with _LOCK, _controller().limit(limits=1, user_api="blas"):
        yield
