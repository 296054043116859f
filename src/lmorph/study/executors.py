"""Where evaluations run: every back end is a ``concurrent.futures.Executor``.

- :class:`SerialExecutor`: in this process, one at a time (``--workers 1``).
- local processes (the default, ``--workers N``, N = all cores when not given): a
  ``ProcessPoolExecutor`` with the ``spawn`` start method, its workers limited to one BLAS and
  one Numba thread each (several threads per process only fight over the same cores). A worker
  ends itself when its parent dies (a watchdog thread sees the parent process change), so a
  killed ``lmorph study`` or ``lmorph evolve`` leaves no worker and no resource tracker behind;
  when the parent stops on an exception (Ctrl-C, SIGTERM, an error) it terminates its workers
  instead of waiting for the evaluations in flight.
- Dask distributed (``--scheduler tcp://host:port``): ``Client(address).get_executor()``, the
  same code on a cluster. Dask is an optional extra: ``pip install 'lmorph[dask]'``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

from lmorph.errors import ConfigError

#: environment of the worker processes: one thread per BLAS / OpenMP / Numba pool.
WORKER_ENV: dict[str, str] = {
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}
DASK_MISSING = (
    "--scheduler needs Dask's distributed scheduler, an optional extra of lmorph: "
    "pip install 'lmorph[dask]'"
)


class SerialExecutor(Executor):
    """Runs each submitted call at once, in this process; returns completed futures."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:
            if isinstance(exc, KeyboardInterrupt | SystemExit):
                raise
            fut.set_exception(exc)
        return fut


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover (not Linux)
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """Set :data:`WORKER_ENV` (keys the user has not set) while the pool lives; spawned workers
    inherit it and start their libraries with one thread."""
    added = {k: v for k, v in WORKER_ENV.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _watch_parent(parent: int, every: float = 0.2) -> None:
    while os.getppid() == parent:
        time.sleep(every)
    os._exit(3)  # the parent is gone: nobody will read this worker's results


def _worker_init(parent: int) -> None:
    """Initializer of every local worker process: end it when ``parent`` dies."""
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _terminate_workers(pool: ProcessPoolExecutor) -> None:
    for proc in list(getattr(pool, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()


@contextlib.contextmanager
def make_executor(
    workers: int | None = None, scheduler: str | None = None
) -> Iterator[tuple[Executor, str]]:
    """An executor and a one-line description of it, closed on exit.

    Args:
        workers: local worker processes (None: all cores; 1: serial in this process).
            Ignored with a scheduler.
        scheduler: a Dask scheduler address, e.g. ``tcp://10.0.0.5:8786``.

    Raises:
        ConfigError: bad numbers, Dask missing, the scheduler unreachable.
    """
    if scheduler is not None:
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError(DASK_MISSING) from None
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        try:
            nthreads = sum(client.nthreads().values())
            yield client.get_executor(pure=False), f"Dask at {scheduler} ({nthreads} threads)"
        finally:
            client.close()
        return
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise ConfigError(f"--workers {n}: must be >= 1")
    from lmorph.limits import MAX_WORKERS_PER_CORE

    cores = default_workers()
    if n > cores:
        most = MAX_WORKERS_PER_CORE * cores
        started = f"starting {most} (lmorph.limits.MAX_WORKERS_PER_CORE = {MAX_WORKERS_PER_CORE})"
        print(
            f"lmorph: warning: --workers {n}: more than the {cores} cores this process may use; "
            + (started if n > most else "they will share them"),
            file=sys.stderr,
        )
        n = min(n, most)
    if n == 1:
        yield SerialExecutor(), "serial (this process)"
        return
    import multiprocessing

    with _worker_environment():
        pool = ProcessPoolExecutor(
            max_workers=n,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
            initargs=(os.getpid(),),
        )
        try:
            yield pool, f"{n} local processes"
        except BaseException:
            _terminate_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True, cancel_futures=True)
