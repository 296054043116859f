"""Output files: atomic writes and a folder lock, shared by every command that writes.

- :func:`write_atomic`: write text under a temporary name in the same folder, then rename, so a
  reader (or a crash) never sees half a file; an unwritable destination is a
  :class:`~lmorph.errors.OutputError` naming the path.
- :class:`FolderLock`: an exclusive ``flock`` on ``DIR/.lock`` while a run writes into DIR; a
  second run into the same folder is refused with a clear message.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from types import TracebackType

from lmorph.errors import OutputError


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (a temporary file, then a rename)."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, p)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{p}: cannot write: {exc.strerror}") from None


class FolderLock:
    """Context manager holding an exclusive lock on ``folder/.lock`` (see the module docstring).

    Raises:
        OutputError: another process holds the lock, or the lock file cannot be made.
    """

    def __init__(self, folder: str | Path, what: str = "lmorph run") -> None:
        self.path = Path(folder) / ".lock"
        self.what = what
        self.fd: int | None = None

    def __enter__(self) -> FolderLock:
        try:
            self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot create the lock file: {exc.strerror}") from None
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            self.fd = None
            raise OutputError(
                f"{self.path.parent}: another {self.what} is writing there (its .lock is held)"
            ) from None
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.fd is not None:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None
