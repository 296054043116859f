"""One BLAS thread for every least-squares fit of the project.

A multi-threaded BLAS sums in an order that depends on the thread count: the last bits of a
readout's weights change with it, and a closed loop amplifies them. With one thread,
``lmorph run``, a study's worker and any machine give the same weights (docs/architecture.md).

The BLAS thread count is a setting of the whole process, so the limit is shared by every thread
that asks for it: the first to enter sets one thread, the last to leave restores the count it
found. (A limit per caller, each restoring what it found on entry, breaks when two threads
overlap, as in a Dask worker with several threads: the first to leave restores the full count
while the other is still fitting, and that fit's bits change.)
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from typing import Any

_CONTROLLER: Any = None
_LOCK = threading.Lock()
_HOLDERS = 0
_LIMITER: Any = None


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
    """A context manager that limits every loaded BLAS (numpy's and scipy's) to one thread,
    for as long as any thread of the process is inside it (it nests, and it is thread-safe).

    The libraries are looked up once (``threadpoolctl.threadpool_limits`` looks them up on every
    call, about 1 ms).
    """
    global _HOLDERS, _LIMITER
    with _LOCK:
        if _HOLDERS == 0:
            _LIMITER = _controller().limit(limits=1, user_api="blas")
        _HOLDERS += 1
    try:
        yield
    finally:
        with _LOCK:
            _HOLDERS -= 1
            if _HOLDERS == 0:
                _LIMITER.restore_original_limits()
                _LIMITER = None
