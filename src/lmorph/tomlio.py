"""Reading TOML files with errors that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from lmorph.errors import ConfigError


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file into a dict; a missing or malformed file raises :class:`ConfigError`."""
    from lmorph.limits import MAX_TEXT_FILE_BYTES

    p = Path(path)
    if str(path).strip() == "":
        raise ConfigError("the file name is empty")
    try:
        if p.is_dir():
            raise ConfigError(f"{p}: is a folder, not a TOML file")
        size = p.stat().st_size
        if size > MAX_TEXT_FILE_BYTES:
            raise ConfigError(
                f"{p}: {size:,} bytes, more than lmorph.limits.MAX_TEXT_FILE_BYTES = "
                f"{MAX_TEXT_FILE_BYTES:,} (is it a TOML file?)"
            )
        data = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror}") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{p}: invalid TOML: nested too deeply") from None
