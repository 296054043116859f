"""Run directories: never lose data, never show half a run.

Rules (docs/experiment.md, "Run directory safety"):

- ``RUN_DIR`` that does not exist, or is an empty folder, is created and written in place.
- ``RUN_DIR`` that is a run directory of lmorph (its ``meta.json`` says so, and it holds only
  lmorph's files) is **replaced only when the new run completes**: the new run is written into a
  hidden sibling ``.RUN_DIR.partial-<pid>-<hex>`` and swapped in at the end; a run that fails or
  is interrupted leaves the old one as it was (and removes its partial folder).
- Any other existing folder (files lmorph did not write) is refused, naming it and one of its
  files; ``force=True`` (``lmorph run --force``) replaces it like a run directory. A path that
  is a file, or the empty path, is refused. A folder that holds one of the run's input files
  (``inputs``: the experiment file, its CSV trajectory) is never replaced, ``force`` or not.
- While a run writes, it holds ``RUN_DIR/.lock`` (``flock``); a second run into the same folder
  is refused. ``meta.json`` says ``"status": "running"`` with the ``pid`` and ``host``; a
  ``running`` status whose lock nobody holds is a killed run, read as incomplete
  (:func:`run_state`). At the end ``meta.json`` says ``complete`` or ``incomplete`` (with the
  reason).
- Every file is written under a temporary name and renamed when complete
  (:mod:`lmorph.io.fileio`); no file other than ``meta.json`` ever exists half-written.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
import socket
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from lmorph import __version__
from lmorph.errors import OutputError
from lmorph.io.fileio import FolderLock, atomic_path, is_locked, make_dir, open_atomic, output_path

# Everything a run writes (besides meta.json): the files a rerun replaces.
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
FIGURES: tuple[str, ...] = ("network.png", "trajectory.png", "velocities.png", "error.png")
_OWN = frozenset({*OUTPUTS, "meta.json", ".lock"})


def now_iso() -> str:
    """The current UTC time, ISO 8601 with seconds."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def _read_meta(folder: Path) -> dict[str, Any] | None:
    """``folder/meta.json`` if it is a run directory's (a JSON object with ``lmorph`` and
    ``status``), else None."""
    from lmorph.errors import LmorphError
    from lmorph.io.fileio import read_json

    try:  # a damaged meta.json, or a FIFO in its place (never opened): not a run directory
        meta = read_json(folder / "meta.json", "meta.json")
    except LmorphError:
        return None
    if isinstance(meta, dict) and "lmorph" in meta and "status" in meta:
        return meta
    return None


_TEMPORARY = re.compile(r"\..+\.tmp-\d+-[0-9a-f]+(\.\w+)?")  # lmorph.io.fileio.temporary_name


def foreign_files(folder: str | Path) -> list[Path]:
    """The entries of a run directory that lmorph did not write (sorted; empty if none);
    temporary files a killed run left are lmorph's."""
    folder = Path(folder)
    out = []
    for entry in sorted(folder.iterdir()):
        if entry.name not in _OWN and not _TEMPORARY.fullmatch(entry.name):
            out.append(entry)
        elif entry.name == "figures" and entry.is_dir():
            out.extend(
                e
                for e in sorted(entry.iterdir())
                if e.name not in FIGURES and not _TEMPORARY.fullmatch(e.name)
            )
    return out


@dataclass(frozen=True)
class RunState:
    """What a run directory's ``meta.json`` says, with a killed run told apart.

    ``status``: ``complete``, ``incomplete``, ``running`` (a live process holds its lock) or
    ``killed`` (``running`` on disk, but no process holds the lock: read as incomplete).
    """

    path: Path
    status: str
    meta: dict[str, Any]

    @property
    def complete(self) -> bool:
        return self.status == "complete"

    def describe(self) -> str:
        """One line for a person: what state the run is in and why."""
        m = self.meta
        if self.status == "complete":
            return f"{self.path}: a complete run"
        if self.status == "running":
            return (
                f"{self.path}: a run still in progress (pid {m.get('pid')} on "
                f"{m.get('host')}, started {m.get('started')})"
            )
        if self.status == "killed":
            return (
                f"{self.path}: an incomplete run (it was killed: meta.json still says "
                f"'running', pid {m.get('pid')} on {m.get('host')}, started "
                f"{m.get('started')}, but no process is writing it)"
            )
        return f"{self.path}: an incomplete run ({m.get('error') or 'no reason recorded'})"


def run_state(folder: str | Path) -> RunState | None:
    """The state of the run directory ``folder`` (None when it is not one)."""
    folder = Path(folder)
    meta = _read_meta(folder)
    if meta is None:
        return None
    status = str(meta.get("status"))
    if status == "running" and not is_locked(folder):
        status = "killed"
    elif status not in ("complete", "running"):
        status = "incomplete"
    return RunState(folder, status, meta)


def incomplete_note(file: str | Path) -> str | None:
    """A warning when ``file`` lies in a run directory that is not complete (None otherwise);
    commands that read ``network.json`` or ``config.toml`` of a run print it."""
    p = Path(file)
    folder = p.parent.parent if p.parent.name == "figures" else p.parent
    state = run_state(folder)
    if state is None or state.complete:
        return None
    return f"{p} is from {state.describe()}"


class RunDirectory:
    """Context manager that owns one run directory and its ``meta.json`` (module docstring).

    Attributes:
        path: the run directory; work: where this run writes (``path`` itself, or the hidden
            partial folder swapped in at the end).
    """

    def __init__(
        self,
        path: str | Path,
        meta: dict[str, Any],
        *,
        force: bool = False,
        inputs: Sequence[str | Path] = (),
    ) -> None:
        self.path = output_path(path, "run directory")
        self.meta = {"lmorph": __version__, **meta}
        self.force = force
        self.inputs = [Path(p) for p in inputs]
        self.work = self.path
        self._replace = False
        self._lock: FolderLock | None = None

    @property
    def _abs(self) -> Path:
        """The run directory as an absolute path (``.`` and ``..`` have no name to sibling)."""
        return Path(os.path.abspath(self.path))

    # ---------------------------------------------------------------- life cycle
    def __enter__(self) -> RunDirectory:
        p = self.path
        if p.exists() and not p.is_dir():
            raise OutputError(f"{p}: is a file, not a folder; name a folder for the run directory")
        a = self._abs
        make_dir(a.parent, "folder of the run directory")
        if p.is_dir() and any(
            e.name != ".lock" and not _TEMPORARY.fullmatch(e.name) for e in p.iterdir()
        ):
            self._check_replaceable()
            self._check_inputs()
            cwd = Path.cwd()
            if a == cwd or a in cwd.parents:
                raise OutputError(
                    f"{p}: is the current folder (or holds it), and a rerun replaces the whole "
                    "folder; run it from another folder"
                )
            self._replace = True
        else:
            make_dir(p, "run directory")
        self._lock = FolderLock(p, "lmorph run", remove=True).__enter__()
        try:
            if self._replace:
                self._remove_stale_partials()
                self.work = a.parent / f".{a.name}.partial-{os.getpid()}-{secrets.token_hex(3)}"
                make_dir(self.work, "run directory")
            self._clear(self.work)
            make_dir(self.work / "figures", "run directory")
            self.meta.update(
                status="running",
                started=now_iso(),
                finished=None,
                pid=os.getpid(),
                host=socket.gethostname(),
            )
            self._write_meta()
        except BaseException:
            self._abandon()
            raise
        return self

    def _check_replaceable(self) -> None:
        p = self.path
        state = run_state(p)
        if state is not None and state.status == "running":
            raise OutputError(f"{p}: another lmorph run is writing there ({state.describe()})")
        if self.force:
            return
        if state is None:
            example = next(e for e in sorted(p.iterdir()) if e.name != ".lock")
            raise OutputError(
                f"{p}: exists and is not an lmorph run directory (it holds {example.name}); "
                "name another folder, or add --force to replace it and everything in it"
            )
        foreign = foreign_files(p)
        if foreign:
            raise OutputError(
                f"{p}: this run directory holds files lmorph did not write "
                f"({foreign[0].relative_to(p)}); move them, name another folder, or add --force "
                "to replace it and everything in it"
            )

    def _check_inputs(self) -> None:
        """Refuse to replace a folder that holds one of the run's input files (its experiment
        file, its CSV trajectory): replacing it would delete them, ``--force`` or not."""
        a = Path(os.path.realpath(self.path))
        for f in self.inputs:
            r = Path(os.path.realpath(f))
            if a == r or a in r.parents:
                raise OutputError(
                    f"{self.path}: holds this run's input {f}; replacing the run directory would "
                    "delete it (even with --force): name another folder, or move the file out"
                )

    def _remove_stale_partials(self) -> None:
        # we hold the lock of self.path, so no live run writes a partial folder of it
        a = self._abs
        for old in a.parent.glob(f".{a.name}.partial-*"):
            shutil.rmtree(old, ignore_errors=True)
        for old in a.parent.glob(f".{a.name}.old-*"):
            shutil.rmtree(old, ignore_errors=True)

    @staticmethod
    def _clear(folder: Path) -> None:
        """Remove lmorph's outputs from ``folder`` (an earlier, empty or fresh one)."""
        for name in (*OUTPUTS, "meta.json"):
            target = folder / name
            try:
                if target.is_dir():
                    shutil.rmtree(target)
                elif target.exists():
                    target.unlink()
            except OSError as exc:
                raise OutputError(f"{target}: cannot remove: {exc.strerror}") from None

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
            interrupted = issubclass(exc_type, KeyboardInterrupt | SystemExit)
            self.meta["error"] = "interrupted" if interrupted else f"{exc_type.__name__}: {exc}"
        try:
            self._write_meta()
            if self._replace:
                if exc_type is None:
                    self._swap()
                else:
                    shutil.rmtree(self.work, ignore_errors=True)
                    self.work = self.path
        finally:
            if self._lock is not None:
                self._lock.release()

    def _swap(self) -> None:
        """Put the complete new run in place of the old folder, then remove the old one."""
        p = self._abs
        old = p.parent / f".{p.name}.old-{os.getpid()}-{secrets.token_hex(3)}"
        try:
            os.rename(p, old)
            os.rename(self.work, p)
        except OSError as exc:
            if old.exists() and not p.exists():
                os.rename(old, p)
            raise OutputError(
                f"{p}: cannot replace the run directory: {exc.strerror}; the new run is in "
                f"{self.work}"
            ) from None
        self.work = self.path
        # release the lock held on the old folder's .lock before removing it
        if self._lock is not None:
            self._lock.remove = False
            self._lock.release()
            self._lock = None
        shutil.rmtree(old, ignore_errors=True)

    def _abandon(self) -> None:
        if self._replace and self.work != self.path:
            shutil.rmtree(self.work, ignore_errors=True)
            self.work = self.path
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def _write_meta(self) -> None:
        self.write_json("meta.json", self.meta)

    # ---------------------------------------------------------------- writing
    @contextlib.contextmanager
    def atomic(self, name: str) -> Iterator[Path]:
        """Yield a temporary path beside ``name``; it becomes ``name`` when the block ends well."""
        with atomic_path(self.work / name) as tmp:
            yield tmp

    @contextlib.contextmanager
    def open(self, name: str, mode: str = "w") -> Iterator[IO[Any]]:
        """Open ``name`` for writing, atomically."""
        with open_atomic(self.work / name, mode) as f:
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
            # allow_pickle=True is numpy's default, spelled out so that no array can be taken
            # for it (mypy checks **arrays against every keyword parameter of savez)
            np.savez(f, allow_pickle=True, **arrays)

    def file(self, name: str) -> Path:
        """Where ``name`` is being written now (in the partial folder during a rerun)."""
        return self.work / name


def unique_run_path(base: str | Path, name: str, when: float | None = None) -> Path:
    """A new, empty run directory ``base/<name>-<date>-<time>`` (``-2``, ``-3``, ... when that
    exists), created here so that two runs started in the same second get different ones."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(when))
    parent = make_dir(base, "runs folder")
    for k in range(1, 10_000):
        path = parent / (f"{name}-{stamp}" if k == 1 else f"{name}-{stamp}-{k}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(f"{path}: cannot create the run directory: {exc.strerror}") from None
        return path
    raise OutputError(f"{parent}: too many run directories named {name}-{stamp}")
