"""Field types and helpers shared by the growth schemas (:mod:`lmorph.growth.config`,
:mod:`lmorph.growth.instructions`)."""

from __future__ import annotations

import re
from typing import Annotated, Any

from pydantic import ConfigDict, Field

#: every growth table: unknown keys are errors, validated values are immutable
STRICT = ConfigDict(extra="forbid", frozen=True)
#: a float that must be finite (TOML's ``inf`` and ``nan`` are refused)
Finite = Annotated[float, Field(allow_inf_nan=False)]

_TARGET = re.compile(r"^(input|anchor):(\d+)$|^(next_input|next_anchor|start)$")


def pair(v: Any) -> Any:
    """Accept a TOML array of two numbers as a tuple."""
    return tuple(v) if isinstance(v, list) else v


def check_target(v: str) -> str:
    """A jump or spring target: ``input:K``, ``anchor:K``, ``next_input``, ``next_anchor``,
    ``start``."""
    if not _TARGET.match(v):
        raise ValueError(
            f"{v!r} is not a target: use 'input:K', 'anchor:K', 'next_input', 'next_anchor' "
            "or 'start'"
        )
    return v
