"""lmorph.threads: the one-BLAS-thread limit holds for every thread inside it (a Dask worker with
several threads runs fits side by side) and the last to leave restores the count."""

from __future__ import annotations

import threading

from threadpoolctl import threadpool_info, threadpool_limits

from lmorph.threads import one_blas_thread


def _blas_threads() -> set[int]:
    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_one_blas_thread_holds_while_another_thread_is_inside():
    # A enters, B enters, A leaves, B is still fitting: B must still see one thread (a limit
    # per caller restored the full count here, and B's weights changed in their last bits)
    with threadpool_limits(2, user_api="blas"):
        a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
        seen: dict[str, set[int]] = {}

        def first() -> None:
            with one_blas_thread():
                seen["a"] = _blas_threads()
                a_in.set()
                assert b_in.wait(10)
            a_out.set()

        def second() -> None:
            assert a_in.wait(10)
            with one_blas_thread():
                b_in.set()
                assert a_out.wait(10)
                seen["b after a left"] = _blas_threads()

        threads = [threading.Thread(target=first), threading.Thread(target=second)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(20)
        assert seen == {"a": {1}, "b after a left": {1}}
        assert _blas_threads() == {2}  # the last to leave restored the count it found
        with one_blas_thread(), one_blas_thread():  # nested in one thread
            assert _blas_threads() == {1}
        assert _blas_threads() == {2}
