"""The turtle interpretation of words (ABOP §1.3-1.6), against the known geometry of classics."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from lmorph.errors import ConfigError
from lmorph.io.tomlio import load_toml
from lmorph.lsystem import Grammar, derive, parse_word
from lmorph.lsystem.turtle import TurtleSection, interpret, turtle_section

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "lsystem"


def word(path: Path, n: int | None = None):
    table = load_toml(path)
    lsys = dict(table["lsystem"])
    if n is not None:
        lsys["iterations"] = n
    return derive(Grammar.from_table(lsys))[-1], turtle_section(table, str(path))


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_quadratic_koch_curve(n: int) -> None:
    # F -> F+F-F-F+F at 90 degrees: 5^n unit segments, from (0, 0) to (3^n, 0), as high as
    # 1 + 3 + ... + 3^(n-1) = (3^n - 1) / 2 (ABOP Fig. 1.9 family)
    w, s = word(EXAMPLES / "koch_curve.toml", n)
    assert (s.angle_deg, s.heading_deg) == (90.0, 0.0)
    r = interpret(w, s)
    segs = r["segments"]
    assert len(segs) == 5**n and r["moves"] == [] and r["complete"]
    assert r["end"][:2] == pytest.approx([3**n, 0.0], abs=1e-9 * 3**n)
    ys = [v for seg in segs for v in (seg[1], seg[3])]
    assert max(ys) == pytest.approx((3**n - 1) / 2) and min(ys) == pytest.approx(0.0, abs=1e-9)
    for x0, y0, x1, y1 in segs:
        assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(1.0)
        assert min(abs(x1 - x0), abs(y1 - y0)) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_koch_snowflake_is_closed(n: int) -> None:
    # F--F--F, F -> F+F--F+F at 60 degrees: a closed curve of 3 * 4^n unit segments whose
    # triangle side is 3^n long (its first side ends at (3^n, 0))
    w, s = word(EXAMPLES / "koch_snowflake.toml", n)
    r = interpret(w, s)
    assert len(r["segments"]) == 3 * 4**n
    assert r["end"][:2] == pytest.approx([0.0, 0.0], abs=1e-9 * 4**n)
    assert r["segments"][4**n - 1][2:] == pytest.approx([3**n, 0.0], abs=1e-9 * 4**n)


def test_brackets_parameters_and_moves() -> None:
    s = TurtleSection(angle_deg=90.0, heading_deg=90.0)
    r = interpret(parse_word("F[+F]F"), s)
    # the branch goes left from (0, 1); the trunk goes on from where the branch started
    flat = [v for seg in r["segments"] for v in seg]
    assert flat == pytest.approx([0, 0, 0, 1, 0, 1, -1, 1, 0, 1, 0, 2], abs=1e-12)
    r = interpret(parse_word("F(2)+(45)f(1)|F"), TurtleSection(heading_deg=0.0))
    (a, b), (m,) = r["segments"], r["moves"]
    assert a == pytest.approx([0, 0, 2, 0])
    h = math.sqrt(0.5)
    assert m == pytest.approx([2, 0, 2 + h, h]) and b == pytest.approx([2 + h, h, 2, 0])
    r = interpret(parse_word("FFFFF"), s, limit=3)
    assert len(r["segments"]) == 3 and not r["complete"] and r["end"][1] == pytest.approx(5.0)


def test_the_turtle_table_is_checked() -> None:
    with pytest.raises(ConfigError, match=r"g\.toml: turtle\.angle_deg"):
        turtle_section({"turtle": {"angle_deg": "wide"}}, "g.toml")
    with pytest.raises(ConfigError, match=r"turtle\.colour"):
        turtle_section({"turtle": {"colour": 1}}, "g.toml")
    assert turtle_section({}, "g.toml") == TurtleSection()
