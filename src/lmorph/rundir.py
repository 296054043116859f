"""Run directories: every file written under a temporary name and renamed when complete.

``meta.json`` says ``"status": "running"`` while a run writes, ``"complete"`` when it ended well,
and ``"incomplete"`` (with the reason) when it was interrupted or failed; no file other than
``meta.json`` ever exists in a half-written state.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from lmorph.errors import ConfigError

# Everything a run writes; a rerun into the same folder removes these first, so no stale file of
# an earlier run can pass for part of the new one.
OUTPUTS: tuple[str, ...] = (
    "config.toml",
    "network.json",
    "recording.npz",
    "readout.json",
    "metrics.json",
    "figures",
    "animation.gif",
    "report.html",
)


def now_iso() -> str:
    """The current UTC time, ISO 8601 with seconds."""
    return datetime.now(UTC).isoformat(timespec="seconds")


class RunDirectory:
    """Context manager that owns one run directory and its ``meta.json``."""

    def __init__(self, path: str | Path, meta: dict[str, Any]) -> None:
        self.path = Path(path)
        self.meta = dict(meta)

    # ---------------------------------------------------------------- life cycle
    def __enter__(self) -> RunDirectory:
        if self.path.exists() and not self.path.is_dir():
            raise ConfigError(f"{self.path}: exists and is not a directory")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            msg = f"{self.path}: cannot create the run directory: {exc.strerror}"
            raise ConfigError(msg) from None
        for name in OUTPUTS:
            target = self.path / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
        (self.path / "figures").mkdir()
        self.meta.update(status="running", started=now_iso(), finished=None)
        self._write_meta()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.meta["finished"] = now_iso()
        if exc_type is None:
            self.meta["status"] = "complete"
        else:
            self.meta["status"] = "incomplete"
            interrupted = exc_type is KeyboardInterrupt
            self.meta["error"] = "interrupted" if interrupted else f"{exc_type.__name__}: {exc}"
        self._write_meta()

    def _write_meta(self) -> None:
        self.write_json("meta.json", self.meta)

    # ---------------------------------------------------------------- writing
    @contextlib.contextmanager
    def atomic(self, name: str) -> Iterator[Path]:
        """Yield a temporary path beside ``name``; it becomes ``name`` when the block ends well."""
        final = self.path / name
        tmp = final.with_name(f".{final.name}.partial{final.suffix}")
        try:
            yield tmp
            os.replace(tmp, final)
        finally:
            tmp.unlink(missing_ok=True)

    @contextlib.contextmanager
    def open(self, name: str, mode: str = "w") -> Iterator[IO[Any]]:
        """Open ``name`` for writing through :meth:`atomic`."""
        encoding = None if "b" in mode else "utf-8"
        with self.atomic(name) as tmp, tmp.open(mode, encoding=encoding) as f:
            yield f

    def write_text(self, name: str, text: str) -> None:
        with self.open(name) as f:
            f.write(text)

    def write_json(self, name: str, obj: Any) -> None:
        self.write_text(name, json.dumps(obj, indent=2, allow_nan=False) + "\n")

    def write_npz(self, name: str, **arrays: np.ndarray) -> None:
        # uncompressed: spring lengths are noise-like floats that compress by ~10 % at ~40x the
        # cost of writing them
        with self.open(name, "wb") as f:
            np.savez(f, **arrays)

    def file(self, name: str) -> Path:
        return self.path / name
