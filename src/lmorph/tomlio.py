"""Reading TOML files with errors that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from lmorph.errors import ConfigError


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file into a dict; a missing or malformed file raises :class:`ConfigError`."""
    from lmorph.fileio import read_text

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
