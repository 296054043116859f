"""The turtle interpretation of a word, as in *The Algorithmic Beauty of Plants* (ABOP, §1.3-1.6)
and L-Py: a drawing of a plain grammar, not a network (growth instructions do that).

``F`` (and the edge modules ``Fl``, ``Fr`` of ABOP §1.10.3) moves one step forward drawing a line,
``f`` moves without drawing, ``+`` turns left by the angle, ``-`` right, ``|`` turns around,
``[`` pushes the turtle's state and ``]`` pops it; any other module is ignored (ABOP's ``X``).
A parameter is used as in ABOP's parametric words: ``F(a)``, ``f(a)`` move ``a``, ``+(a)``,
``-(a)`` turn ``a`` degrees.

A grammar file may say how its words are drawn in an optional ``[turtle]`` table (``lmorph derive``
ignores other tables): ``angle_deg`` (default 90), ``step`` (default 1) and ``heading_deg``, the
first heading measured from +x counter-clockwise (default 90: up, as L-Py's plants grow).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

DRAW = frozenset({"F", "Fl", "Fr"})
MOVE = "f"
#: segments one drawing holds at most (more: the first ones, and it says so)
MAX_SEGMENTS = 200_000


class TurtleSection(BaseModel):
    """The ``[turtle]`` table of a grammar file."""

    model_config = ConfigDict(extra="forbid")

    angle_deg: float = Field(90.0, gt=-360, lt=360, description="turn of + and -, degrees")
    step: float = Field(1.0, gt=0, description="length of F and f without a parameter")
    heading_deg: float = Field(90.0, description="first heading, degrees from +x")


def turtle_section(table: dict[str, Any], source: str) -> TurtleSection:
    """The file's ``[turtle]`` table (every default when it has none).

    Raises:
        ConfigError: naming ``source`` and ``turtle.KEY``.
    """
    from lmorph.io.validation import parse_section

    return parse_section(TurtleSection, table.get("turtle"), source, "turtle")


def interpret(
    modules: Iterable[Any], settings: TurtleSection | None = None, limit: int = MAX_SEGMENTS
) -> dict[str, Any]:
    """Walk the turtle over ``modules`` (objects with ``name`` and ``params``).

    Returns ``{"segments": [[x0, y0, x1, y1], ...] (drawn lines, world units), "moves": [...]
    (``f`` moves, same shape), "end": [x, y, heading_deg], "complete": bool}``; ``complete`` is
    False when more than ``limit`` segments would be drawn (the first ``limit`` are returned).
    """
    s = settings or TurtleSection()
    x = y = 0.0
    h = math.radians(s.heading_deg)
    turn = math.radians(s.angle_deg)
    stack: list[tuple[float, float, float]] = []
    segments: list[list[float]] = []
    moves: list[list[float]] = []
    complete = True
    for m in modules:
        name, params = m.name, m.params
        if name in DRAW or name == MOVE:
            d = float(params[0]) * s.step if params else s.step
            nx, ny = x + d * math.cos(h), y + d * math.sin(h)
            out = segments if name in DRAW else moves
            if len(segments) + len(moves) < limit:
                out.append([x, y, nx, ny])
            else:
                complete = False
            x, y = nx, ny
        elif name in ("+", "-"):
            a = math.radians(float(params[0])) if params else turn
            h += a if name == "+" else -a
        elif name == "|":
            h += math.pi
        elif name == "[":
            stack.append((x, y, h))
        elif name == "]" and stack:
            x, y, h = stack.pop()
    return {
        "segments": segments,
        "moves": moves,
        "end": [x, y, math.degrees(h)],
        "complete": complete,
    }
