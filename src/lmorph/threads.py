"""One BLAS thread for every least-squares fit of the project.

A multi-threaded BLAS sums in an order that depends on the thread count: the last bits of a
readout's weights change with it, and a closed loop amplifies them. With one thread,
``lmorph run``, a study's worker and any machine give the same weights (docs/architecture.md).
"""

from __future__ import annotations

from typing import Any

_CONTROLLER: Any = None


def one_blas_thread() -> Any:
    """A context manager that limits every loaded BLAS (numpy's and scipy's) to one thread.

    The libraries are looked up once (``threadpoolctl.threadpool_limits`` looks them up on every
    call, about 1 ms).
    """
    global _CONTROLLER
    if _CONTROLLER is None:
        import numpy  # noqa: F401  (load both BLAS libraries before looking them up)
        import scipy.linalg  # noqa: F401
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")
