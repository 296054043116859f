"""lmorph.threads: the one-BLAS-thread limit holds for every thread inside it (a Dask worker with
several threads fits side by side), and the count is restored when the last one leaves."""

from __future__ import annotations

import threading
import time

import numpy  # noqa: F401  (loads NumPy's BLAS before the counts are looked up)
import pytest
import scipy.linalg  # noqa: F401  (and SciPy's)
from threadpoolctl import threadpool_info

from lmorph.threads import one_blas_thread


def _blas_threads() -> set[int]:
    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_one_blas_thread_holds_while_another_thread_leaves():
    # A enters, B asks to enter, A leaves: B must see one thread when it runs (with a limit
    # per caller, A's exit restored the full count while B was fitting, and B's weights
    # changed in their last bits)
    before = _blas_threads()
    if before == {1}:
        pytest.skip("BLAS runs one thread here anyway")
    a_in = threading.Event()
    seen: dict[str, set[int]] = {}

    def first() -> None:
        with one_blas_thread():
            seen["a"] = _blas_threads()
            a_in.set()
            time.sleep(0.3)  # B is waiting to enter meanwhile

    def second() -> None:
        assert a_in.wait(10)
        with one_blas_thread():
            seen["b"] = _blas_threads()
            time.sleep(0.1)
            seen["b later"] = _blas_threads()

    threads = [threading.Thread(target=first), threading.Thread(target=second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(20)
    assert seen == {"a": {1}, "b": {1}, "b later": {1}}
    assert _blas_threads() == before  # restored
    with one_blas_thread(), one_blas_thread():  # nested in one thread
        assert _blas_threads() == {1}
    assert _blas_threads() == before


def test_many_threads_inside_always_see_one_blas_thread():
    before = _blas_threads()
    seen: list[set[int]] = []

    def work(k: int) -> None:
        for i in range(20):
            with one_blas_thread():
                seen.append(_blas_threads())
                time.sleep(0.001 * ((k + i) % 3))

    threads = [threading.Thread(target=work, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert len(seen) == 60 and all(s == {1} for s in seen)
    assert _blas_threads() == before
