"""Where each key of a TOML text is written, and which line an lmorph error message points at.

:func:`key_lines` scans a TOML document (valid TOML: the scanner runs after :mod:`tomllib`
accepted the text) and maps every key path, in the notation of lmorph's error messages
(``growth.symbols.a.r1``, ``lsystem.rules[1]``, ``perturbation[0].start``), to the 1-based line
it is written on. :func:`locate` turns one line of an error message into ``(key, line)``.
"""

from __future__ import annotations

import re

_BARE = re.compile(r"[A-Za-z0-9_-]+")
_TOML_AT = re.compile(r"\(at line (\d+), column (\d+)\)")


class _Scanner:
    """A small TOML reader that records positions instead of values."""

    def __init__(self, text: str) -> None:
        self.s = text
        self.i = 0
        self.line = 1
        self.lines: dict[str, int] = {}
        self.aot: dict[str, int] = {}

    # ---------------------------------------------------------------- characters
    def peek(self, k: int = 0) -> str:
        j = self.i + k
        return self.s[j] if j < len(self.s) else ""

    def advance(self, n: int = 1) -> None:
        for _ in range(n):
            if self.i < len(self.s):
                if self.s[self.i] == "\n":
                    self.line += 1
                self.i += 1

    def skip_ws(self, newlines: bool) -> None:
        while self.i < len(self.s):
            c = self.s[self.i]
            if c in " \t\r" or (newlines and c == "\n"):
                self.advance()
            elif c == "#":
                while self.i < len(self.s) and self.s[self.i] != "\n":
                    self.advance()
            else:
                return

    def skip_line(self) -> None:
        while self.i < len(self.s) and self.s[self.i] != "\n":
            self.advance()

    # ---------------------------------------------------------------- tokens
    def string(self) -> str:
        q = self.peek()
        if self.s.startswith(q * 3, self.i):
            self.advance(3)
            end = self.s.find(q * 3, self.i)
            end = len(self.s) if end < 0 else end
            while self.s.startswith(q, end + 3):  # up to two quotes may end the content
                end += 1
            out = self.s[self.i : end]
            self.advance(end + 3 - self.i)
            return out
        self.advance()
        chars: list[str] = []
        while self.i < len(self.s) and self.peek() not in (q, "\n"):
            if q == '"' and self.peek() == "\\":
                chars.append(self.peek(1))
                self.advance(2)
                continue
            chars.append(self.peek())
            self.advance()
        self.advance()
        return "".join(chars)

    def key(self) -> list[str]:
        parts: list[str] = []
        while True:
            self.skip_ws(False)
            c = self.peek()
            if c in "\"'":
                parts.append(self.string())
            else:
                m = _BARE.match(self.s, self.i)
                if not m:
                    break
                parts.append(m.group())
                self.advance(m.end() - self.i)
            self.skip_ws(False)
            if self.peek() == ".":
                self.advance()
                continue
            break
        return parts

    def value(self, path: str) -> None:
        self.skip_ws(False)
        c = self.peek()
        if c in "\"'":
            self.string()
        elif c == "[":
            self.advance()
            k = 0
            while True:
                self.skip_ws(True)
                if self.peek() in ("]", ""):
                    self.advance()
                    return
                if self.peek() == ",":
                    self.advance()
                    continue
                item = f"{path}[{k}]"
                self.lines.setdefault(item, self.line)
                self.value(item)
                k += 1
        elif c == "{":
            self.advance()
            while True:
                self.skip_ws(True)
                if self.peek() in ("}", ""):
                    self.advance()
                    return
                if self.peek() == ",":
                    self.advance()
                    continue
                self.pair(path)
        else:
            while self.i < len(self.s) and self.peek() not in ",]}\n#":
                self.advance()

    def pair(self, prefix: str) -> None:
        line = self.line
        parts = self.key()
        if not parts:  # not a key: skip the rest of the line
            self.skip_line()
            return
        path = prefix
        for p in parts:
            path = f"{path}.{p}" if path else p
            self.lines.setdefault(path, line)
        self.skip_ws(False)
        if self.peek() == "=":
            self.advance()
            self.value(path)

    def document(self) -> dict[str, int]:
        table = ""
        while True:
            self.skip_ws(True)
            if self.i >= len(self.s):
                return self.lines
            if self.peek() == "[":
                line = self.line
                double = self.peek(1) == "["
                self.advance(2 if double else 1)
                parts = self.key()
                self.skip_line()
                name = ".".join(parts)
                if double:
                    index = self.aot.get(name, -1) + 1
                    self.aot[name] = index
                    table = f"{name}[{index}]"
                    self.lines.setdefault(name, line)
                else:
                    table = name
                self.lines.setdefault(table, line)
            else:
                self.pair(table)


def key_lines(text: str) -> dict[str, int]:
    """Every key path of a TOML text and the 1-based line it is written on.

    Array items get ``key[i]``, array-of-tables items ``name[i]``; inline tables nest with dots.
    A dotted path is recorded for each of its prefixes (``growth.symbols`` for a
    ``[growth.symbols]`` header or a ``growth.symbols.a = ...`` line).
    """
    try:
        return _Scanner(text).document()
    except (IndexError, ValueError):  # pragma: no cover (the scanner only reads valid TOML)
        return {}


def _key_candidate(rest: str) -> str:
    """The key path at the start of what follows ``source: `` in a message line."""
    cut = len(rest)
    for sep in (": ", ' "'):
        j = rest.find(sep)
        if 0 <= j < cut:
            cut = j
    return rest[:cut].strip()


def locate(message: str, source: str, lines: dict[str, int]) -> tuple[str | None, int | None]:
    """``(key, line)`` for one line of an lmorph error message about ``source``.

    ``key`` is the longest key path written in the text that the message names (or a prefix of
    it: a missing key points at its table), ``line`` where it is; ``None`` when the message names
    no key of the text. TOML syntax errors give the line tomllib reports.
    """
    m = _TOML_AT.search(message)
    if m and "invalid TOML" in message:
        return None, int(m.group(1))
    rest = message[len(source) + 2 :] if message.startswith(f"{source}: ") else message
    cand = _key_candidate(rest)
    table = re.match(r"missing table \[(.+)\]", rest)
    if table:
        return table.group(1), None
    best: str | None = None
    for key in lines:
        if (cand == key or cand.startswith((f"{key}.", f"{key}["))) and (
            best is None or len(key) > len(best)
        ):
            best = key
    return best, (lines[best] if best is not None else None)
