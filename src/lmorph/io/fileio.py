"""Files: the one bounded reader of a user's text file, the one atomic writer and the folder
lock of every command that writes.

- :func:`read_bytes` / :func:`read_text` / :func:`read_json`: every file a command reads (TOML,
  CSV, network JSON, a checkpoint, a results file) is checked to be a regular file before it is
  opened (a FIFO, a device, a folder is refused at once, never read) and read whole, bounded by a
  documented limit; every failure one error naming the path (and the key that named it).
- :func:`check_output_path`: every single-file output (``-o``, ``--png``) is checked before
  the work: never one of the command's inputs, never an existing file without ``--force``.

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
import json
import os
import secrets
import stat
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from lmorph.errors import ConfigError, LmorphError, OutputError


def _kind_of(mode: int) -> str:
    """What a file that is not a regular file is, for the messages."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


@contextlib.contextmanager
def _read_errors(head: str, error: type[LmorphError]) -> Iterator[None]:
    """An ``OSError`` while a file is looked at or read, as ``error`` naming ``head``."""
    try:
        yield
    except FileNotFoundError:
        raise error(f"{head}: no such file") from None
    except NotADirectoryError:
        raise error(f"{head}: no such file (a part of the path is not a folder)") from None
    except OSError as exc:
        raise error(f"{head}: cannot read: {exc.strerror}") from None


def check_regular(
    path: str | Path, what: str, error: type[LmorphError], *, key: str | None = None
) -> Path:
    """Refuse anything but a regular file (a FIFO, a device, a socket, a folder, a missing
    file) before it is opened, without opening it: one error naming the path (and ``key``).
    :func:`read_bytes` starts with it; a reader that opens the file itself (``numpy.load``)
    calls it first."""
    p = Path(path)
    head = f"{key}: {p}" if key else str(p)
    with _read_errors(head, error):
        mode = os.stat(p).st_mode
    if not stat.S_ISREG(mode):
        raise error(f"{head}: is {_kind_of(mode)}, not a {what}")
    return p


def read_bytes(
    path: str | Path,
    what: str,
    error: type[LmorphError],
    *,
    limit: str | None = "MAX_TEXT_FILE_BYTES",
    key: str | None = None,
) -> bytes:
    """The whole content of a user's (or a run folder's) file, checked to be a regular file
    before it is opened and read at most ``lmorph.limits.<limit>`` bytes (None: no limit).

    A folder, a FIFO, a device or a socket is refused at once (it is opened with
    ``O_NONBLOCK`` and checked again, so a FIFO put in its place after the check cannot block
    either); a file that grows while it is read past the limit is refused too.

    Raises:
        error: one line naming the path (and ``key``): no such file, not a regular file, over
            the limit, unreadable.
    """
    from lmorph import limits

    p = Path(path)
    head = f"{key}: {p}" if key else str(p)
    cap = None if limit is None else int(getattr(limits, limit))

    def too_big(size: int) -> LmorphError:
        return error(
            f"{head}: {size:,} bytes, more than lmorph.limits.{limit} = {cap:,} (is it a {what}?)"
        )

    check_regular(p, what, error, key=key)
    with _read_errors(head, error):
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                raise error(f"{head}: is {_kind_of(st.st_mode)}, not a {what}")
            if cap is not None and st.st_size > cap:
                raise too_big(st.st_size)
            chunks, total = [], 0
            while True:
                chunk = os.read(fd, 1 << 20)
                if not chunk:
                    break
                total += len(chunk)
                if cap is not None and total > cap:
                    raise too_big(total)
                chunks.append(chunk)
        finally:
            os.close(fd)
    return b"".join(chunks)


def read_text(
    path: str | Path,
    what: str,
    error: type[LmorphError],
    *,
    limit: str = "MAX_TEXT_FILE_BYTES",
    key: str | None = None,
) -> str:
    """The whole text (UTF-8, a leading byte-order mark dropped) of a user's file of at most
    ``lmorph.limits.<limit>`` bytes, read by :func:`read_bytes` (a regular file only).

    Args:
        what: the kind of file, for the messages ("TOML file", "network file", "CSV file").
        error: the error class to raise (the caller's: ConfigError, GrowthError, ...).
        key: the key that named the file ("trajectory.file"), put before the path.

    Raises:
        error: one line naming the path: no such file, a folder, a FIFO or device, over the
            limit, unreadable, not UTF-8 text.
    """
    p = Path(path)
    head = f"{key}: {p}" if key else str(p)
    data = read_bytes(p, what, error, limit=limit, key=key)
    try:
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        raise error(f"{head}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def read_json(path: str | Path, what: str, error: type[LmorphError] = ConfigError) -> Any:
    """A JSON file lmorph wrote (``checkpoint.json``, ``study.json``, ``meta.json``), read by
    :func:`read_text` without a size limit.

    Raises:
        error: naming the path: unreadable, not a regular file, empty or not valid JSON (a file
            cut short, say).
    """
    p = Path(path)
    text = read_text(p, what, error, limit="MAX_NETWORK_FILE_BYTES")
    if not text.strip():
        raise error(f"{p}: is empty (a {what} that was never written whole)")
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise error(f"{p}: not valid JSON ({exc}); is the {what} damaged?") from None


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether ``a`` and ``b`` name the same existing file (a link, ``./x`` and ``x`` ...)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_output_path(
    path: str | Path,
    flag: str,
    *,
    inputs: Sequence[str | Path | None] = (),
    force: bool = False,
    suffixes: Sequence[str] = (),
) -> Path:
    """A single-file output (``-o``, ``--png``) checked before anything is computed.

    Refused: an empty path; a path that is one of the command's ``inputs`` (even with
    ``--force``); an existing file, unless ``force`` (the user said so); a folder or anything
    else that is not a regular file in the way; a suffix not in ``suffixes`` (when given).

    Raises:
        OutputError: naming ``flag`` and the path.
    """
    p = output_path(path, flag)
    if suffixes and p.suffix.lower() not in suffixes:
        raise OutputError(
            f"{flag} {p}: the file name must end in {' or '.join(suffixes)} (it is the format "
            "written)"
        )
    for source in inputs:
        if source is not None and same_file(p, source):
            raise OutputError(
                f"{flag} {p}: is an input of this command; it would be overwritten by its own "
                "output: name another file"
            )
    try:
        mode = os.stat(p).st_mode
    except FileNotFoundError:
        return p
    except OSError as exc:
        raise OutputError(f"{flag} {p}: cannot write: {exc.strerror}") from None
    if stat.S_ISDIR(mode):
        raise OutputError(f"{flag} {p}: cannot write: a folder of that name is in the way")
    if not stat.S_ISREG(mode):
        raise OutputError(f"{flag} {p}: cannot write: it is {_kind_of(mode)}, not a file")
    if not force:
        raise OutputError(f"{flag} {p}: the file exists; add --force to overwrite it")
    return p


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
