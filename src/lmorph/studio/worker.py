"""The studio's compute processes: derivation, growth and runs happen here, never in the server.

A :class:`Worker` owns one child process (started with ``spawn``) that runs the operations of
:data:`lmorph.studio.core.OPS` by name, one at a time, and sends back progress messages and a
JSON result. Cancelling a job terminates the process (SIGTERM: a run directory being written is
marked ``incomplete``, ``interrupted``; SIGKILL after a grace period) and a fresh process is
started, so a runaway derivation can always be stopped and never blocks the page.

Messages from the child: ``("ready",)``, ``("progress", data)``, ``("done", json_bytes)``,
``("error", [{message, key, line}])`` for a user error (the CLI's message),
``("crash", text)`` for a bug (its traceback goes to the server's standard error, never to the
page).
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import multiprocessing as mp
import signal
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

#: Seconds a terminated worker gets to mark its run directory before it is killed.
GRACE_S = 5.0


class Cancelled(Exception):
    """The job was cancelled (by the user, or superseded by a newer one); ``reason`` says
    which."""

    def __init__(self, reason: str | None = None) -> None:
        super().__init__(reason or "cancelled")
        self.reason = reason or "cancelled"


class UserError(Exception):
    """The job failed with a user error; ``errors`` are ``{message, key, line}`` entries."""

    def __init__(self, errors: list[dict[str, Any]]) -> None:
        super().__init__("\n".join(e["message"] for e in errors))
        self.errors = errors


class InternalError(Exception):
    """The job failed with a bug (or its process died)."""


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def limit_memory() -> int | None:
    """Cap this process's address space at what it holds now plus lmorph's memory limit
    (:func:`lmorph.limits.max_memory`, ``lmorph --max-memory``), whatever a file asks for: a
    job past it fails with MemoryError instead of taking the machine. Returns the cap (bytes),
    or None where the platform has no ``RLIMIT_AS``."""
    try:
        import resource
    except ImportError:  # pragma: no cover (not POSIX)
        return None
    if not hasattr(resource, "RLIMIT_AS"):  # pragma: no cover
        return None
    from lmorph.limits import max_memory

    held = 0
    with contextlib.suppress(OSError, ValueError, IndexError):
        with open("/proc/self/status", encoding="ascii") as f:
            for row in f:
                if row.startswith("VmSize:"):
                    held = int(row.split()[1]) * 1024
    cap = held + max_memory()
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    return cap


def worker_main(conn: Any) -> None:
    """The child process: receive ``(op, kwargs)``, run it, send the result; forever."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the server, which stops us
    signal.signal(signal.SIGTERM, _interrupt)
    import numpy  # noqa: F401  (the libraries every job loads, before the cap is measured)

    from lmorph.errors import LmorphError
    from lmorph.limits import format_bytes, memory_hint
    from lmorph.studio import core

    cap = limit_memory()
    conn.send(("ready",))
    while True:
        try:
            op, kwargs = conn.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        try:

            def progress(data: dict[str, Any]) -> None:
                conn.send(("progress", data))

            result = core.OPS[op](**kwargs, progress=progress)
            payload = json.dumps(result, allow_nan=False, default=_default).encode()
            conn.send(("done", payload))
        except KeyboardInterrupt:
            return
        except LmorphError as exc:
            errors = core.error_list(str(exc), kwargs.get("text"), kwargs.get("source"))
            conn.send(("error", errors))
        except MemoryError:
            held = "" if cap is None else f" (this worker's cap: {format_bytes(cap)})"
            msg = f"{op}: ran out of memory: the job needs more than {memory_hint()}{held}"
            conn.send(("error", [{"message": msg, "key": None, "line": None}]))
        except Exception as exc:
            traceback.print_exc(file=sys.stderr)
            conn.send(("crash", f"{type(exc).__name__}: {exc}"))


def _default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, tuple | set):
        return list(obj)
    raise TypeError(f"not JSON: {type(obj).__name__}")


_ids = itertools.count(1)


@dataclass
class Job:
    """One request to a worker, its progress and outcome."""

    op: str
    kwargs: dict[str, Any]
    channel: str = ""
    id: str = field(default_factory=lambda: f"j{next(_ids)}")
    state: str = "queued"  # queued, running, done, error, cancelled
    events: list[dict[str, Any]] = field(default_factory=list)
    result: bytes | None = None
    errors: list[dict[str, Any]] | None = None
    started: float | None = None
    created: float = field(default_factory=time.monotonic)
    cancelled: bool = False
    #: why it was cancelled ("cancelled by the user", "superseded by a newer ...", ...)
    reason: str | None = None
    changed: asyncio.Event = field(default_factory=asyncio.Event)

    def emit(self, event: dict[str, Any]) -> None:
        self.events.append(event)
        self.changed.set()


class Worker:
    """One compute process and the queue of jobs in front of it (one job at a time)."""

    def __init__(self, name: str, on_exit: Callable[[], None] | None = None) -> None:
        self.name = name
        self.proc: Any = None
        self.conn: Any = None
        self.job: Job | None = None
        self.lock = asyncio.Lock()
        self.queue: list[Job] = []

    # ---------------------------------------------------------------- process
    def start(self) -> None:
        """Start the child process if none is alive (it imports lmorph while we wait)."""
        if self.proc is not None and self.proc.is_alive():
            return
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        proc = ctx.Process(
            target=worker_main, args=(child,), daemon=True, name=f"lmorph-studio-{self.name}"
        )
        proc.start()
        child.close()
        self.proc, self.conn = proc, parent

    def stop(self) -> None:
        """Stop the child process (server shutdown)."""
        proc, conn = self.proc, self.conn
        self.proc = self.conn = None
        if conn is not None:
            with contextlib.suppress(OSError):
                conn.close()
        if proc is not None and proc.is_alive():
            proc.terminate()
            proc.join(GRACE_S)
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)

    def _kill(self) -> None:
        proc = self.proc
        if proc is None or not proc.is_alive():
            return
        proc.terminate()

        def hard_kill() -> None:
            proc.join(GRACE_S)
            if proc.is_alive():
                proc.kill()

        import threading

        threading.Thread(target=hard_kill, daemon=True).start()

    def _drop(self) -> None:
        """End the process now (it is being cancelled) and forget it; the next job starts a new
        one."""
        proc = self.proc
        if proc is not None and proc.is_alive():
            proc.kill()
            proc.join(GRACE_S)
        self.proc = self.conn = None

    def _recv(self) -> Any:
        conn = self.conn
        try:
            return conn.recv()
        except (EOFError, OSError, TypeError, AttributeError):
            return ("eof",)

    # ---------------------------------------------------------------- jobs
    async def run(self, job: Job) -> bytes:
        """Run ``job`` when the worker is free; returns the JSON result.

        Raises Cancelled, UserError or InternalError.
        """
        self.queue.append(job)
        try:
            async with self.lock:
                if job.cancelled:
                    job.state = "cancelled"
                    raise Cancelled(job.reason)
                self.start()
                self.job = job
                job.state, job.started = "running", time.monotonic()
                job.emit({"type": "state", "state": "running"})
                try:
                    self.conn.send((job.op, job.kwargs))
                    while True:
                        msg = await asyncio.to_thread(self._recv)
                        kind = msg[0]
                        if kind == "ready":
                            continue
                        if kind == "progress":
                            job.emit({"type": "progress", **msg[1]})
                            continue
                        if job.cancelled and kind in ("done", "error", "crash"):
                            # the cancel came while compiled code ran (SIGTERM waits for it):
                            # the late answer is dropped, the process ended for a fresh one
                            self._drop()
                            job.state = "cancelled"
                            raise Cancelled(job.reason)
                        if kind == "done":
                            job.state, job.result = "done", msg[1]
                            return msg[1]
                        if kind == "error":
                            job.state, job.errors = "error", msg[1]
                            raise UserError(msg[1])
                        if kind == "crash":
                            job.state = "error"
                            job.errors = [{"message": f"internal error: {msg[1]}", "line": None}]
                            raise InternalError(msg[1])
                        # the process ended: cancelled, or died
                        self.proc = self.conn = None
                        if job.cancelled:
                            job.state = "cancelled"
                            raise Cancelled(job.reason)
                        job.state = "error"
                        job.errors = [{"message": "internal error: the worker died", "line": None}]
                        raise InternalError("the worker process died")
                finally:
                    self.job = None
                    if self.proc is None or not self.proc.is_alive():
                        self.proc = self.conn = None
                        self.start()  # be warm for the next job
        finally:
            if job in self.queue:
                self.queue.remove(job)

    def busy(self) -> bool:
        """Whether a job runs or waits here."""
        return self.job is not None or bool(self.queue)

    def cancel(self, job: Job, reason: str = "cancelled by the user") -> None:
        """Cancel a queued job, or terminate the process running it; ``reason`` says why."""
        if job.state in ("done", "error", "cancelled") or job.cancelled:
            return
        job.cancelled = True
        job.reason = reason
        if self.job is job:
            self._kill()

    def cancel_channel(
        self,
        channel: str,
        running_older_than: float | None = 0.0,
        reason: str = "cancelled by the user",
    ) -> None:
        """Cancel the queued jobs of a channel, and its running job if it has run longer than
        ``running_older_than`` seconds (None: leave it running)."""
        for job in list(self.queue):
            if job.channel != channel or job is self.job:
                continue
            self.cancel(job, reason)
        running = self.job
        if running is not None and running.channel == channel and running_older_than is not None:
            if (
                running.started is not None
                and time.monotonic() - running.started >= running_older_than
            ):
                self.cancel(running, reason)
