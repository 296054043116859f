"""Turning pydantic validation errors into one-line-per-problem messages that name the key."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from lmorph.errors import ConfigError, LmorphError

M = TypeVar("M", bound=BaseModel)


_TABLE_TYPES = frozenset({"model_type", "model_attributes_type", "dataclass_type", "dict_type"})


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list | tuple):
        return "a list"
    return "null" if value is None else type(value).__name__


def key_path(loc: tuple, prefix: str = "") -> str:
    """Render a pydantic location tuple as ``table.key[3].field``."""
    out = prefix
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def format_validation_error(exc: ValidationError, source: str, prefix: str = "") -> str:
    """A message naming ``source`` and each offending key path, at most 8 problems."""
    lines = []
    errors = exc.errors(include_url=False)
    # a list whose bad item was dropped is also "too short": only the item's error is news
    errors = [
        e
        for e in errors
        if not (
            e["type"] == "too_short"
            and any(o is not e and o["loc"][: len(e["loc"])] == e["loc"] for o in errors)
        )
    ]
    for err in errors[:8]:
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        elif err["type"] in ("tuple_type", "list_type") and msg.startswith("Input should be"):
            msg = f"must be a list, not {_kind(err.get('input'))}"
        elif err["type"] in _TABLE_TYPES and msg.startswith("Input should be"):
            # pydantic names the model class here ("... instance of _NetworkDoc")
            msg = f"must be a table of keys (an object), not {_kind(err.get('input'))}"
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        lines.append(f"{source}: {key_path(loc, prefix)}: {msg}")
    if len(errors) > 8:
        lines.append(f"{source}: ... and {len(errors) - 8} more problems")
    return "\n".join(lines)


def coerced_bool(raw: Any, validated: Any, path: tuple[str | int, ...] = ()) -> str | None:
    """The key path of the first boolean in ``raw`` that validation turned into something else
    (``seed = true`` read as 1, a boolean read as a number: pydantic's lax mode), or None.
    ``validated`` is the model's ``model_dump()``; keys it lacks are not looked at."""
    if isinstance(raw, bool):
        return None if isinstance(validated, bool) else key_path(path)
    if isinstance(raw, Mapping) and isinstance(validated, Mapping):
        for k, v in raw.items():
            if k in validated:
                found = coerced_bool(v, validated[k], (*path, k))
                if found:
                    return found
    elif isinstance(raw, list | tuple) and isinstance(validated, list | tuple):
        if len(raw) == len(validated):
            for i, (a, b) in enumerate(zip(raw, validated, strict=True)):
                found = coerced_bool(a, b, (*path, i))
                if found:
                    return found
    return None


def refuse_coerced_bool(raw: Any, model: BaseModel, source: str, prefix: str = "") -> None:
    """Refuse a boolean where a number (or a string) is expected: pydantic reads ``true`` as 1.

    Raises:
        ConfigError: ``source: key: must be a number, not a boolean (true/false)``.
    """
    found = coerced_bool(raw, model.model_dump())
    if found:
        key = f"{prefix}.{found}" if prefix else found
        raise ConfigError(f"{source}: {key}: must be a number, not a boolean (true/false)")


def parse_section(
    model: type[M],
    table: Any,
    source: str,
    prefix: str,
    *,
    clean: Callable[[ValidationError], ValidationError] | None = None,
    error: type[LmorphError] = ConfigError,
) -> M:
    """Validate one table of a file as ``model``; errors read ``source: prefix.key: what``.

    ``None`` is an empty table (every default). ``clean`` may rewrite the errors first (the
    growth tables drop pydantic's union tags from key paths). ``error`` is the exception type
    raised (a :class:`ConfigError` subclass such as ``GrammarError``).
    """
    if table is None:
        table = {}
    if not isinstance(table, Mapping):
        raise error(f"{source}: {prefix or '(top level)'}: must be a table")
    try:
        out = model.model_validate(table)
    except ValidationError as exc:
        raise error(format_validation_error(clean(exc) if clean else exc, source, prefix)) from None
    try:
        refuse_coerced_bool(table, out, source, prefix)
    except ConfigError as exc:
        raise error(str(exc)) from None
    return out
