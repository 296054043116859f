"""Files under the studio's root, and nowhere else.

Every path the page sends is relative to the root. :meth:`Root.resolve` refuses absolute paths,
``..`` components, NUL bytes and any path whose real location (symbolic links followed) lies
outside the root; listings leave out entries that point outside. Writes go through a temporary
file in the same folder and a rename.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path, PurePosixPath
from typing import Any

from lmorph.errors import ConfigError

#: Largest file the editor opens.
MAX_TEXT_BYTES = 4 * 1024 * 1024
#: Entries a listing returns at most.
MAX_ENTRIES = 2000


class PathError(ConfigError):
    """A path the page asked for is not allowed or does not exist."""

    def __init__(self, message: str, status: int = 403) -> None:
        super().__init__(message)
        self.status = status


class Root:
    """The folder the studio may read and write (the ``--root``)."""

    def __init__(self, path: str | Path) -> None:
        p = Path(path)
        if not p.is_dir():
            raise ConfigError(f"--root {path}: not a directory")
        self.path = p.resolve(strict=True)

    def resolve(self, rel: Any) -> Path:
        """The real path of ``rel`` under the root; PathError if it is not allowed."""
        if not isinstance(rel, str):
            raise PathError("path: must be a string")
        if "\x00" in rel:
            raise PathError(f"{rel!r}: not a valid path")
        text = rel.replace("\\", "/")
        pure = PurePosixPath(text)
        if pure.is_absolute() or text.startswith("/") or (len(text) > 1 and text[1] == ":"):
            raise PathError(f"{rel}: absolute paths are not allowed (paths are under the root)")
        if ".." in pure.parts:
            raise PathError(f"{rel}: '..' is not allowed (paths stay under the root)")
        full = self.path.joinpath(*[p for p in pure.parts if p not in ("", ".")])
        real = full.resolve(strict=False)
        if not real.is_relative_to(self.path):
            raise PathError(f"{rel}: leads outside the root (a symbolic link)")
        return real

    def rel(self, path: Path) -> str:
        """``path`` relative to the root, with forward slashes ('' for the root)."""
        r = path.resolve().relative_to(self.path).as_posix()
        return "" if r == "." else r

    def inside(self, path: Path) -> bool:
        try:
            return path.resolve(strict=False).is_relative_to(self.path)
        except (OSError, RuntimeError):
            return False

    # ---------------------------------------------------------------- reading
    def listdir(self, rel: str, kind_of: Any = None) -> dict[str, Any]:
        """The entries of a folder: ``{path, parent, entries: [{name, path, type, kind}]}``.

        Hidden entries (``.name``) and links that lead outside the root are left out.
        ``kind_of(path)`` names result folders (run, study, evolution).
        """
        folder = self.resolve(rel)
        if not folder.is_dir():
            raise PathError(f"{rel}: not a folder", 404)
        entries: list[dict[str, Any]] = []
        try:
            names = sorted(os.listdir(folder), key=lambda n: n.lower())
        except OSError as exc:
            raise PathError(f"{rel}: cannot list: {exc.strerror}", 404) from None
        for name in names:
            if name.startswith(".") or len(entries) >= MAX_ENTRIES:
                continue
            p = folder / name
            if not self.inside(p):
                continue
            try:
                st = p.stat()
            except OSError:
                continue
            is_dir = stat.S_ISDIR(st.st_mode)
            entry = {
                "name": name,
                "path": self.rel(p),
                "type": "dir" if is_dir else "file",
                "size": None if is_dir else st.st_size,
                "kind": None,
            }
            if is_dir and kind_of is not None:
                entry["kind"] = kind_of(p)
            entries.append(entry)
        here = self.rel(folder)
        parent = None if here == "" else self.rel(folder.parent)
        return {"path": here, "parent": parent, "entries": entries}

    def read_text(self, rel: str) -> str:
        """A text file under the root (UTF-8, at most MAX_TEXT_BYTES)."""
        p = self.resolve(rel)
        if not p.is_file():
            raise PathError(f"{rel}: no such file", 404)
        if p.stat().st_size > MAX_TEXT_BYTES:
            raise PathError(f"{rel}: larger than {MAX_TEXT_BYTES // 2**20} MiB", 413)
        try:
            return p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise PathError(f"{rel}: not UTF-8 text", 415) from None
        except OSError as exc:
            raise PathError(f"{rel}: cannot read: {exc.strerror}", 404) from None

    # ---------------------------------------------------------------- writing
    def writable(self, rel: Any) -> Path:
        """The real path of ``rel`` if the studio may write there: under the root and no
        component, as given or as resolved, starting with ``.``; PathError otherwise."""
        p = self.resolve(rel)
        given = PurePosixPath(str(rel).replace("\\", "/")).parts
        for part in (*given, *p.relative_to(self.path).parts):
            if part.startswith(".") and part not in (".",):
                raise PathError(f"{rel}: the studio does not write dot-paths ({part})")
        return p

    def write_text(self, rel: object, text: object, *, overwrite: bool) -> str:
        """Write a text file under the root (folders created); returns its root-relative path.

        ``overwrite=False`` refuses an existing file (status 409), so "save as" never replaces
        a file without the user saying so. Only ``.toml`` files, never a dot-path; an existing
        file keeps its mode (permission bits).
        """
        if not isinstance(text, str):
            raise PathError("text: must be a string", 400)
        if len(text.encode("utf-8")) > MAX_TEXT_BYTES:
            raise PathError(f"{rel}: larger than {MAX_TEXT_BYTES // 2**20} MiB", 413)
        p = self.writable(rel)
        if p == self.path or p.is_dir():
            raise PathError(f"{rel}: is a folder", 400)
        if p.suffix != ".toml":
            raise PathError(f"{rel}: the studio writes .toml files only")
        if p.exists() and not overwrite:
            raise PathError(f"{rel}: exists already", 409)
        mode = stat.S_IMODE(p.stat().st_mode) if p.exists() else None
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise PathError(f"{rel}: cannot create its folder: {exc.strerror}", 400) from None
        if not self.inside(p.parent):  # pragma: no cover (resolve checked it)
            raise PathError(f"{rel}: leads outside the root")
        from lmorph.errors import OutputError
        from lmorph.io.fileio import write_atomic

        try:
            write_atomic(p, text)  # the project's one atomic writer
            if mode is not None:
                os.chmod(p, mode)
        except OutputError as exc:
            raise PathError(f"{rel}: {str(exc).split(': ', 1)[-1]}", 400) from None
        except OSError as exc:
            raise PathError(f"{rel}: cannot keep its mode: {exc.strerror}", 400) from None
        return self.rel(p)

    def output_dir(self, rel: str) -> Path:
        """A run directory to write under the root (not a file, not a dot-path; created by the
        run)."""
        p = self.writable(rel)
        if p == self.path:
            raise PathError("the run directory cannot be the root itself", 400)
        if p.exists() and not p.is_dir():
            raise PathError(f"{rel}: exists and is not a folder", 400)
        return p
