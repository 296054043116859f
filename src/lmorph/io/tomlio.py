"""Reading TOML files with errors that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from lmorph.errors import ConfigError


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file into a dict; a missing or malformed file raises :class:`ConfigError`."""
    from lmorph.io.fileio import read_text

    p = Path(path)
    if str(path).strip() == "":
        raise ConfigError("the file name is empty")
    text = read_text(p, "TOML file", ConfigError)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        hint = ""
        if text.lstrip().startswith("{"):
            hint = " (it looks like JSON: a network file is read by lmorph show or simulate)"
        raise ConfigError(f"{p}: invalid TOML: {exc}{hint}") from None
    except RecursionError:
        raise ConfigError(f"{p}: invalid TOML: nested too deeply") from None


#: The top-level tables that tell the kind of a file, and the command that reads it.
FILE_KINDS: dict[str, tuple[frozenset[str], str]] = {
    "study file": (frozenset({"study", "variant", "reservoir", "random"}), "lmorph study"),
    "evolution file": (frozenset({"evolve", "holdout"}), "lmorph evolve"),
    "experiment file": (
        frozenset(
            {"seed", "lsystem", "arm", "growth", "physics", "trajectory", "learning"}
            | {"exploitation", "perturbation"}
        ),
        "lmorph run",
    ),
}


def check_file_kind(
    table: dict[str, Any], source: str, expected: str, label: str | None = None
) -> None:
    """Refuse a file of another kind than ``expected`` (a key of :data:`FILE_KINDS`), told by
    its top-level tables: a study file given to ``lmorph run`` says so, instead of one
    "unknown key" line per table. A file with tables of the expected kind is left to the
    validation (its unknown keys are named there). ``label`` names the expected kind in the
    message (default ``expected``).

    Raises:
        ConfigError: ``source: is a study file ([study]); use lmorph study``.
    """
    mine = FILE_KINDS[expected][0]
    if set(table) & mine:
        return
    for kind, (tables, command) in FILE_KINDS.items():
        found = sorted(set(table) & tables)
        if kind != expected and found:
            raise ConfigError(
                f"{source}: is {'an' if kind[0] in 'aeiou' else 'a'} {kind} ([{found[0]}]"
                f"{' at the top level' if kind == 'experiment file' else ''}), not "
                f"{'an' if (label or expected)[0] in 'aeiou' else 'a'} {label or expected}; "
                f"use {command}"
            )
