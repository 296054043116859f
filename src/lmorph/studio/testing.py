"""A studio server in a child process, for tests and screenshots.

>>> with studio_process(root) as studio:  # doctest: +SKIP
...     urllib.request.urlopen(studio.request("api/info"))

The child is ``python -m lmorph studio --no-browser --port 0 --root ROOT``; the URL (with its
token) is read from its first line of standard output. Leaving the block stops it (SIGINT, then
SIGKILL).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class StudioProcess:
    """A running ``lmorph studio``: its URL (``http://127.0.0.1:PORT/``), its token (None with
    ``--no-token``), the process and what it printed."""

    url: str
    proc: subprocess.Popen
    token: str | None = None
    stdout: list[str] = field(default_factory=list)
    stderr: list[str] = field(default_factory=list)

    @property
    def port(self) -> int:
        return int(self.url.rstrip("/").rsplit(":", 1)[1])

    @property
    def page(self) -> str:
        """The address to open in a browser (the first line's: with ``?token=``)."""
        return self.url if self.token is None else f"{self.url}?token={self.token}"

    @property
    def headers(self) -> dict[str, str]:
        """``Authorization: token ...`` (empty without a token)."""
        return {} if self.token is None else {"Authorization": f"token {self.token}"}

    def request(self, path: str, data: bytes | None = None) -> urllib.request.Request:
        """A request for ``path`` (relative to the URL) that carries the token."""
        headers = dict(self.headers)
        if data is not None:
            headers["Content-Type"] = "application/json"
        return urllib.request.Request(self.url + path, data=data, headers=headers)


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
    env: dict[str, str] | None = None,
) -> Iterator[StudioProcess]:
    """Start ``lmorph studio`` on a free port of 127.0.0.1 and yield it once it answers
    (``env``: variables added to its environment)."""
    cmd = [sys.executable, "-m", "lmorph", "studio", "--no-browser", "--port", "0"]
    root = Path(root).resolve()
    cmd += ["--root", str(root), *args]
    if file is not None:
        cmd.append(file)
    env = {**os.environ, **(env or {}), "PYTHONUNBUFFERED": "1"}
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
        address = first.split(": ", 1)[1].strip()
        url, _, query = address.partition("?token=")
        studio = StudioProcess(url=url, proc=proc, token=query or None, stdout=[first])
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
            headers = {"Host": f"127.0.0.1:{studio.port}", **studio.headers}
            conn.request("GET", "/api/info", headers=headers)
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
