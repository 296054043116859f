"""A studio server in a child process, for tests and screenshots.

>>> with studio_process(root) as studio:  # doctest: +SKIP
...     urllib.request.urlopen(studio.url + "api/info")

The child is ``python -m lmorph studio --no-browser --port 0 --root ROOT``; the URL is read from
its first line of standard output. Leaving the block stops it (SIGINT, then SIGKILL).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class StudioProcess:
    """A running ``lmorph studio``: its URL, process and what it printed."""

    url: str
    proc: subprocess.Popen
    stdout: list[str] = field(default_factory=list)
    stderr: list[str] = field(default_factory=list)

    @property
    def port(self) -> int:
        return int(self.url.rstrip("/").rsplit(":", 1)[1])


def _pump(stream: object, sink: list[str]) -> None:
    for line in stream:  # type: ignore[attr-defined]
        sink.append(line)


@contextlib.contextmanager
def studio_process(
    root: str | Path,
    file: str | None = None,
    args: Sequence[str] = (),
    *,
    timeout: float = 60.0,
) -> Iterator[StudioProcess]:
    """Start ``lmorph studio`` on a free port of 127.0.0.1 and yield it once it answers."""
    cmd = [sys.executable, "-m", "lmorph", "studio", "--no-browser", "--port", "0"]
    root = Path(root).resolve()
    cmd += ["--root", str(root), *args]
    if file is not None:
        cmd.append(file)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=str(root),
        start_new_session=True,
    )
    studio = None
    try:
        first = proc.stdout.readline() if proc.stdout else ""
        if not first.startswith("lmorph studio: http://"):
            err = proc.stderr.read() if proc.stderr else ""
            raise RuntimeError(f"lmorph studio did not start: {first!r} {err}")
        studio = StudioProcess(url=first.split(": ", 1)[1].strip(), proc=proc, stdout=[first])
        for stream, sink in ((proc.stdout, studio.stdout), (proc.stderr, studio.stderr)):
            threading.Thread(target=_pump, args=(stream, sink), daemon=True).start()
        _wait_ready(studio, timeout)
        yield studio
    finally:
        stop(proc)


def _wait_ready(studio: StudioProcess, timeout: float) -> None:
    import http.client

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if studio.proc.poll() is not None:
            raise RuntimeError(f"lmorph studio exited: {''.join(studio.stderr)}")
        try:
            conn = http.client.HTTPConnection("127.0.0.1", studio.port, timeout=5)
            conn.request("GET", "/api/info", headers={"Host": f"127.0.0.1:{studio.port}"})
            if conn.getresponse().status == 200:
                return
        except OSError:
            pass
        time.sleep(0.1)
    raise RuntimeError("lmorph studio did not answer in time")


def stop(proc: subprocess.Popen) -> None:
    """Stop the studio and its workers: SIGINT to its process group, then SIGKILL."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)  # workers left behind, if any
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            with contextlib.suppress(OSError):
                stream.close()
