"""Files: the one bounded reader of a user's text file, the one atomic writer and the folder
lock of every command that writes.

- :func:`read_text`: a user's text file (TOML, CSV, network JSON) read whole, bounded by a
  documented limit, every failure one error naming the path (and the key that named it).

- :func:`atomic_path`: a temporary path in the destination's folder (hidden, same suffix, so a
  writer that reads the format from the name still works); it is renamed onto the destination
  when the block ends well and removed otherwise, so a reader (or a crash) never sees half a
  file. :func:`write_atomic` (text or bytes) and :func:`open_atomic` (a file object) use it.
- :func:`make_dir`: create a folder (and its parents).
- :class:`FolderLock`: an exclusive ``flock`` on ``DIR/.lock`` while a run writes into DIR; a
  second run into the same folder is refused with a clear message.

Every failure to write (a read-only folder, a missing folder, a directory or file in the way,
a full disk) is an :class:`~lmorph.errors.OutputError` naming the path, never an ``OSError``.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from lmorph.errors import LmorphError, OutputError


def read_text(
    path: str | Path,
    what: str,
    error: type[LmorphError],
    *,
    limit: str = "MAX_TEXT_FILE_BYTES",
    key: str | None = None,
) -> str:
    """The whole text (UTF-8) of a user's file of at most ``lmorph.limits.<limit>`` bytes.

    Args:
        what: the kind of file, for the messages ("TOML file", "network file", "CSV file").
        error: the error class to raise (the caller's: ConfigError, GrowthError, ...).
        key: the key that named the file ("trajectory.file"), put before the path.

    Raises:
        error: one line naming the path: no such file, a folder, over the limit, unreadable,
            not UTF-8 text.
    """
    from lmorph import limits

    p = Path(path)
    head = f"{key}: {p}" if key else str(p)
    cap = int(getattr(limits, limit))
    try:
        if p.is_dir():
            raise error(f"{head}: is a folder, not a {what}")
        size = p.stat().st_size
        if size > cap:
            raise error(
                f"{head}: {size:,} bytes, more than lmorph.limits.{limit} = {cap:,} "
                f"(is it a {what}?)"
            )
        data = p.read_bytes()
    except FileNotFoundError:
        raise error(f"{head}: no such file") from None
    except OSError as exc:
        raise error(f"{head}: cannot read: {exc.strerror}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{head}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def output_path(path: str | Path, what: str = "output") -> Path:
    """``path`` as a Path, refusing the empty string (which would mean the current folder)."""
    if str(path).strip() == "":
        raise OutputError(f"the {what} path is empty")
    return Path(path)


def _why(exc: OSError, p: Path) -> str:
    if isinstance(exc, FileNotFoundError) and not p.parent.is_dir():
        return f"the folder {p.parent} does not exist"
    if isinstance(exc, IsADirectoryError) or (exc.errno == errno.EISDIR):
        return "a folder of that name is in the way"
    return exc.strerror or str(exc)


def temporary_name(path: str | Path) -> Path:
    """A hidden temporary name beside ``path`` with the same suffix (``.net.tmp-…json``)."""
    p = Path(path)
    return p.with_name(f".{p.stem}.tmp-{os.getpid()}-{secrets.token_hex(3)}{p.suffix}")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; it becomes ``path`` when the block ends well.

    Raises:
        OutputError: the destination cannot be written (naming ``path`` and why).
    """
    p = output_path(path)
    if p.is_dir():
        raise OutputError(f"{p}: cannot write: a folder of that name is in the way")
    tmp = temporary_name(p)
    try:
        yield tmp
        os.replace(tmp, p)
    except OSError as exc:
        raise OutputError(f"{p}: cannot write: {_why(exc, p)}") from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def open_atomic(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Open ``path`` for writing through :func:`atomic_path` (text as UTF-8)."""
    encoding = None if "b" in mode else "utf-8"
    with atomic_path(path) as tmp, open(tmp, mode, encoding=encoding) as f:
        yield f


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically."""
    with open_atomic(path, "wb" if isinstance(data, bytes) else "w") as f:
        f.write(data)


def make_dir(path: str | Path, what: str = "output folder") -> Path:
    """Create the folder ``path`` (and its parents) if it does not exist.

    Raises:
        OutputError: a file is in the way, or the folder cannot be made.
    """
    p = output_path(path, what)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{p}: cannot use it as the {what}: it is a file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{p}: cannot create the {what}: {exc.strerror or exc}") from None
    return p


def check_own_folder(folder: str | Path, marker: str, what: str) -> None:
    """Refuse to write into an existing folder that holds files but not ``marker`` (the file
    that says the folder is one of ``what``'s outputs, such as ``study.json``): its files
    might be overwritten.

    Raises:
        OutputError: naming the folder and one of its files.
    """
    p = Path(folder)
    if not p.is_dir() or (p / marker).exists():
        return
    others = sorted(e.name for e in p.iterdir() if e.name != ".lock")
    if others:
        raise OutputError(
            f"{p}: exists and is not an output folder of {what} (it holds {others[0]} but no "
            f"{marker}); name another folder (-o), or empty this one"
        )


class FolderLock:
    """Context manager holding an exclusive lock on ``folder/.lock`` (see the module docstring).

    ``remove=True`` deletes the lock file when the lock is released (a run directory leaves no
    hidden file behind).

    Raises:
        OutputError: another process holds the lock, or the lock file cannot be made.
    """

    def __init__(self, folder: str | Path, what: str = "lmorph run", *, remove: bool = False):
        self.path = Path(folder) / ".lock"
        self.what = what
        self.remove = remove
        self.fd: int | None = None

    def __enter__(self) -> FolderLock:
        try:
            self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(
                f"{self.path.parent}: cannot write there (the lock file: {exc.strerror})"
            ) from None
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            self.fd = None
            raise OutputError(
                f"{self.path.parent}: another {self.what} is writing there (its .lock is held)"
            ) from None
        return self

    def release(self) -> None:
        """Release the lock (and remove the file when asked); idempotent."""
        if self.fd is not None:
            if self.remove:
                with contextlib.suppress(OSError):
                    self.path.unlink()
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()


def is_locked(folder: str | Path) -> bool:
    """Whether a live process holds ``folder/.lock`` (a run writing there now)."""
    path = Path(folder) / ".lock"
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)
    return False
