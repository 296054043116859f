"""``results.jsonl``: one JSON row per finished evaluation, appended, durable, resumable.

- Each row is written as one line with a single ``write``, then flushed and ``fsync``-ed, so a
  row on disk is complete and a killed run loses at most the row being written.
- On reopening, a last line without its newline (a run killed mid-write) is dropped and the
  file is cut back to the last complete row; any other unreadable line is an error naming the
  file and the line. Rows are keyed by their ``task`` id: a duplicate id is an error, and
  :class:`ResultsLog` refuses to append a task that is already there.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from lmorph.errors import ConfigError, OutputError


def read_rows(path: str | Path, *, repair: bool = False) -> dict[str, dict[str, Any]]:
    """The complete rows of a results file by task id, in file order.

    Args:
        repair: cut a truncated last line off the file (else it is only ignored).

    Raises:
        ConfigError: a damaged line other than the last, a row without a task id, a duplicate.
    """
    from lmorph.io.fileio import read_bytes

    p = Path(path)
    if not p.exists() and not p.is_symlink():
        return {}
    data = read_bytes(p, "results file", ConfigError, limit=None)
    try:
        end = data.rfind(b"\n") + 1  # bytes up to and including the last newline
        if repair and end < len(data):
            with open(p, "r+b") as f:
                f.truncate(end)
                f.flush()
                os.fsync(f.fileno())
    except OSError as exc:
        raise OutputError(f"{p}: cannot read or repair: {exc.strerror}") from None
    rows: dict[str, dict[str, Any]] = {}
    for number, line in enumerate(data[:end].split(b"\n")[:-1], start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{p}: line {number}: not a JSON row ({exc})") from None
        task = row.get("task") if isinstance(row, dict) else None
        if not isinstance(task, str):
            raise ConfigError(f"{p}: line {number}: a row without a 'task' id")
        if task in rows:
            raise ConfigError(f"{p}: line {number}: task {task!r} appears twice")
        rows[task] = row
    return rows


class ResultsLog:
    """An append-only results file; see the module docstring.

    >>> log = ResultsLog("out/results.jsonl")  # doctest: +SKIP
    >>> log.append({"task": "default/grown/00000", ...})  # doctest: +SKIP
    """

    def __init__(self, path: str | Path) -> None:
        from lmorph.io.fileio import make_dir

        self.path = Path(path)
        make_dir(self.path.parent)
        self.rows = read_rows(self.path, repair=True)
        try:
            self._file = open(self.path, "ab")
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot write: {exc.strerror}") from None

    def __contains__(self, task: str) -> bool:
        return task in self.rows

    def append(self, row: dict[str, Any]) -> None:
        """Write one row durably (one write, flush, fsync)."""
        task = row["task"]
        if task in self.rows:
            raise ValueError(f"task {task!r} is already in {self.path}")
        line = (json.dumps(row, allow_nan=False, separators=(",", ":")) + "\n").encode()
        try:
            self._file.write(line)
            self._file.flush()
            os.fsync(self._file.fileno())
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot append a row: {exc.strerror}") from None
        self.rows[task] = row

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ResultsLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
