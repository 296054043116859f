"""Modules, words and their text form.

A *module* is a symbol name with a tuple of numeric parameters, ``A(4,4)``; a *word* is a tuple of
modules. The text form is the rule notation of *The Algorithmic Beauty of Plants*: names written
one after another, parameters in parentheses, separated by commas, e.g. ``B(2)A(4,4)[+F]``.

Numbers print as :func:`format_number` says: an integral value prints as an integer (``2``, also
for the float ``2.0``), any other value as Python's shortest round-trip ``repr`` (``1.25``,
``1.1428571428571428``, ``1e-07``, ``1e+20``). Parsing turns every parameter into a ``float``, so
``parse_word(word_to_text(w)) == w`` for every word with finite parameters.

One character is one module name unless a multi-character name is declared in ``modules``; declared
names are matched greedily, longest first. Whitespace between modules is insignificant.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import NamedTuple, TypeAlias

from lmorph.errors import GrammarError

__all__ = [
    "Module",
    "Word",
    "format_number",
    "parse_word",
    "word_to_text",
]

#: Characters that can never be (part of) a module name: they structure rules and parameters.
RESERVED = frozenset("(),:<>")
OPEN, CLOSE, CUT = "[", "]", "%"


class _ModuleBase(NamedTuple):
    name: str
    params: tuple[float, ...] = ()


class Module(_ModuleBase):
    """One symbol of a word: ``name`` and its numeric ``params`` (floats; ints are accepted).

    Immutable and hashable (a named tuple). ``str(Module("A", (4, 4.5)))`` is ``"A(4,4.5)"``.
    """

    __slots__ = ()

    def __new__(cls, name: str, params: Iterable[float] = ()) -> Module:
        if not isinstance(name, str) or not name:
            raise ValueError(f"module name must be a non-empty string, not {name!r}")
        ps = tuple(params)
        for v in ps:
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"module {name}: parameters must be numbers, not {v!r}")
        return tuple.__new__(cls, (name, ps))

    def __str__(self) -> str:
        return f"{self[0]}({','.join(map(format_number, self[1]))})" if self[1] else self[0]


#: A word: a tuple of modules.
Word: TypeAlias = tuple[Module, ...]

_new = tuple.__new__
_PLAIN: dict[str, Module] = {}


def plain(name: str) -> Module:
    """The shared parameter-less module ``name`` (one object per name, for speed)."""
    m = _PLAIN.get(name)
    if m is None:
        m = _PLAIN[name] = _new(Module, (name, ()))
    return m


def make(name: str, params: tuple[float, ...]) -> Module:
    """Build a module without validation (internal fast path)."""
    return _new(Module, (name, params)) if params else plain(name)


def format_number(value: float) -> str:
    """Text of a parameter value: integral values as integers, others as ``repr(float)``.

    ``2`` and ``2.0`` give ``"2"``; ``0.5`` gives ``"0.5"``; ``1e20`` gives ``"1e+20"`` (integral
    values of 1e16 and more keep Python's exponent form). Non-finite values give ``inf`` or ``nan``,
    which :func:`parse_word` refuses.
    """
    r = (
        repr(value)
        if type(value) is float
        else repr(float(value))
        if type(value) is not int
        else str(value)
    )
    return r[:-2] if r.endswith(".0") else r


def _check_module_names(modules: Sequence[str]) -> tuple[str, ...]:
    out = []
    for name in modules:
        if not isinstance(name, str) or not name:
            raise ValueError(f"module names must be non-empty strings, not {name!r}")
        bad = [c for c in name if c in RESERVED or c.isspace()]
        if bad:
            raise ValueError(f"module name {name!r} contains {bad[0]!r}")
        if len(name) > 1 and (OPEN in name or CLOSE in name or CUT in name):
            raise ValueError(f"module name {name!r} contains a bracket or '%'")
        out.append(name)
    return tuple(out)


class Tokenizer:
    """Splits text into ``(name, args, column)`` items; ``args`` are raw strings or ``None``.

    ``modules`` are the declared multi-character names, matched greedily (longest first).
    Raises ``ValueError`` with a column-naming message on malformed text.
    """

    def __init__(self, modules: Sequence[str] = ()) -> None:
        self.modules = _check_module_names(modules)
        by_first: dict[str, list[str]] = {}
        for name in sorted(set(self.modules), key=lambda s: (-len(s), s)):
            if len(name) > 1:
                by_first.setdefault(name[0], []).append(name)
        self._by_first = by_first

    def split(self, text: str) -> list[tuple[str, list[str] | None, int]]:
        out: list[tuple[str, list[str] | None, int]] = []
        by_first = self._by_first
        i, n = 0, len(text)
        while i < n:
            c = text[i]
            if c.isspace():
                i += 1
                continue
            if c in RESERVED:
                raise ValueError(f"unexpected {c!r} at column {i + 1}")
            name = c
            for cand in by_first.get(c, ()):
                if text.startswith(cand, i):
                    name = cand
                    break
            start = i
            i += len(name)
            j = i
            while j < n and text[j].isspace():
                j += 1
            args: list[str] | None = None
            if j < n and text[j] == "(":
                args = []
                depth, k, arg_start = 0, j + 1, j + 1
                while k < n:
                    ch = text[k]
                    if ch == "(":
                        depth += 1
                    elif ch == ")":
                        if depth == 0:
                            break
                        depth -= 1
                    elif ch == "," and depth == 0:
                        args.append(text[arg_start:k])
                        arg_start = k + 1
                    k += 1
                if k >= n:
                    raise ValueError(f"'(' at column {j + 1} is never closed")
                args.append(text[arg_start:k])
                for a in args:
                    if not a.strip():
                        raise ValueError(f"empty parameter in {name}(...) at column {start + 1}")
                i = k + 1
            out.append((name, args, start))
        return out


def check_brackets(names: Iterable[str]) -> str | None:
    """``None`` if the brackets balance, else a message saying what is wrong."""
    depth = 0
    for nm in names:
        if nm == OPEN:
            depth += 1
        elif nm == CLOSE:
            depth -= 1
            if depth < 0:
                return "unbalanced brackets: ']' without a matching '['"
    if depth:
        return f"unbalanced brackets: {depth} '[' never closed"
    return None


def parse_word(text: str, modules: Sequence[str] = ()) -> Word:
    """Parse the text form of a word (``"B(2)A(4,4)"``) into a tuple of modules.

    ``modules`` declares multi-character names. Parameters must be finite numbers; brackets must
    balance. Raises :class:`~lmorph.errors.GrammarError` naming the column on bad text.
    """

    def number(name: str, arg: str, col: int) -> float:
        try:
            v = float(arg)
        except ValueError:
            raise ValueError(
                f"{name}(...) at column {col + 1}: {arg.strip()!r} is not a number"
            ) from None
        if not math.isfinite(v):
            raise ValueError(f"{name}(...) at column {col + 1}: {arg.strip()!r} is not finite")
        return v

    try:
        return build_word(Tokenizer(modules).split(text), number)
    except ValueError as exc:
        shown = text if len(text) <= 60 else text[:57] + "..."
        raise GrammarError(f"word {shown!r}: {exc}") from None


def build_word(
    items: Iterable[tuple[str, list[str] | None, int]], value: Callable[[str, str, int], float]
) -> Word:
    """A word from tokens ``(name, argument texts or None, column)``; ``value(name, text,
    column)`` turns one argument into a number. Brackets must balance (``ValueError``)."""
    word = []
    for name, args, col in items:
        if args is None:
            word.append(plain(name))
            continue
        if name in (OPEN, CLOSE, CUT):
            raise ValueError(f"{name!r} takes no parameters (column {col + 1})")
        word.append(_new(Module, (name, tuple(value(name, a, col) for a in args))))
    msg = check_brackets(m[0] for m in word)
    if msg:
        raise ValueError(msg)
    return tuple(word)


def _module_text(m: Module) -> str:
    # same result as format_number on every parameter, in one pass: "2.0," -> "2,"
    t = ",".join(map(repr, m[1])) + ","
    if ".0," in t:
        t = t.replace(".0,", ",")
    return f"{m[0]}({t[:-1]})"


def word_to_text(word: Iterable[Module], modules: Sequence[str] = ()) -> str:
    """The text form of a word, which :func:`parse_word` (with the same ``modules``) reads back.

    Modules are written one after another. Where a declared multi-character name would make the
    greedy reader join two modules (``F`` then ``r`` with ``Fr`` declared), a space separates them.
    """
    pieces = [m[0] if not m[1] else _module_text(m) for m in word]
    long_names = [s for s in modules if len(s) > 1]
    if not long_names:
        return "".join(pieces)
    longest = max(map(len, long_names))
    out = []
    last = len(pieces) - 1
    for k, piece in enumerate(pieces):
        out.append(piece)
        if k == last or "(" in piece:
            continue
        ahead = "".join(pieces[k + 1 : k + 1 + longest])
        joined = piece + ahead
        if any(len(s) > len(piece) and joined.startswith(s) for s in long_names):
            out.append(" ")
    return "".join(out)
