"""The immutable :class:`Grammar` and reading it from an ``[lsystem]`` TOML table."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, StrictStr, field_validator
from pydantic_core import PydanticCustomError

from lmorph.errors import GrammarError, LmorphError
from lmorph.io.tomlio import check_file_kind, load_toml
from lmorph.io.validation import parse_section
from lmorph.lsystem.expr import ExprError, compile_expr
from lmorph.lsystem.rules import Rule, RuleError, arities, parse_rule
from lmorph.lsystem.word import (
    CLOSE,
    OPEN,
    Tokenizer,
    Word,
    build_word,
)

__all__ = ["DEFAULT_MAX_SYMBOLS", "Grammar", "LSystemSection", "load_grammar"]

DEFAULT_MAX_SYMBOLS = 10_000_000


def _string_list(v: Any) -> Any:
    if isinstance(v, list | tuple):
        return tuple(v)
    raise PydanticCustomError(
        "list_type", "must be a list of strings, not {kind}", {"kind": type(v).__name__}
    )


class LSystemSection(BaseModel):
    """The ``[lsystem]`` table: its keys, their types and ranges (``docs/grammar.md``).

    Unknown keys are errors. What the strings mean (the axiom, the rules, the names in ``ignore``
    and ``modules``) is parsed by :meth:`Grammar.from_section`.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    axiom: StrictStr = Field(description="the start word; parameters are constant numbers")
    iterations: int = Field(ge=0, strict=True, description="number of derivation steps")
    seed: int = Field(default=0, ge=0, strict=True, description="seed of the derivation")
    rules: tuple[StrictStr, ...] = Field(description="the productions, in file order")
    max_symbols: int = Field(
        default=DEFAULT_MAX_SYMBOLS, ge=1, strict=True, description="longest word allowed"
    )
    ignore: str | tuple[str, ...] = Field(
        default="", description="modules skipped when matching contexts"
    )
    modules: tuple[StrictStr, ...] = Field(default=(), description="multi-character names")

    _lists = field_validator("rules", "modules", mode="before")(_string_list)

    @field_validator("ignore", mode="before")
    @classmethod
    def _ignore(cls, v: Any) -> Any:
        if isinstance(v, str):
            return v
        if isinstance(v, list | tuple) and all(isinstance(x, str) and x for x in v):
            return tuple(v)
        raise PydanticCustomError(
            "ignore_type", "must be a string of symbols or a list of module names"
        )


def _shorten(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


@dataclass(frozen=True)
class Grammar:
    """A parsed L-system; build it with :meth:`from_table` or :func:`load_grammar`.

    ``axiom`` is the start word, ``rules`` the productions in file order, ``iterations`` the
    default number of derivation steps, ``seed`` the default seed of the derivation's random
    stream, ``max_symbols`` the longest word allowed, ``ignore`` the module names skipped when
    matching contexts, ``modules`` the declared multi-character names, ``arity`` the number of
    parameters of every module name, ``source`` and ``key_prefix`` name the file and table in
    error messages.
    """

    axiom: Word
    rules: tuple[Rule, ...]
    iterations: int
    seed: int = 0
    max_symbols: int = DEFAULT_MAX_SYMBOLS
    ignore: tuple[str, ...] = ()
    modules: tuple[str, ...] = ()
    arity: Mapping[str, int] = field(default_factory=dict, repr=False, compare=False)
    source: str = "<grammar>"
    key_prefix: str = "lsystem"
    _engine: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        from lmorph.lsystem.derive import build_engine

        object.__setattr__(self, "_engine", build_engine(self))

    def where(self, key: str) -> str:
        """``source: prefix.key`` for error messages."""
        return f"{self.source}: {self.key_prefix}.{key}"

    def rule_where(self, index: int) -> str:
        return f'{self.where(f"rules[{index}]")} "{_shorten(self.rules[index].text)}"'

    def symbols(self) -> frozenset[str]:
        """Module names a word of this grammar can hold: those of the axiom, the predecessors
        and the successors (brackets included)."""
        names = {m.name for m in self.axiom}
        for rule in self.rules:
            names.add(rule.predecessor.name)
            names.update(name for name, _args in rule.successor)
        return frozenset(names)

    @classmethod
    def from_table(
        cls, table: Mapping[str, Any], source: str = "<grammar>", key_prefix: str = "lsystem"
    ) -> Grammar:
        """Parse the contents of an ``[lsystem]`` table (a dict as :mod:`tomllib` returns it).

        The table is validated as an :class:`LSystemSection` (keys, types, ranges), then parsed
        (:meth:`from_section`). Raises :class:`~lmorph.errors.GrammarError` naming ``source``,
        the key path and, for a rule, its 0-based index and text:
        ``g.toml: lsystem.rules[2] "A -> B(x": ...``.
        """
        section = parse_section(LSystemSection, table, source, key_prefix, error=GrammarError)
        return cls.from_section(section, source, key_prefix)

    @classmethod
    def from_section(
        cls, section: LSystemSection, source: str = "<grammar>", key_prefix: str = "lsystem"
    ) -> Grammar:
        """Parse a validated ``[lsystem]`` table: the module names, ``ignore``, the axiom, the
        rules and the number of parameters of every module name.

        Raises:
            GrammarError: naming ``source``, the key path and, for a rule, its index and text.
        """

        def where(key: str) -> str:
            return f"{source}: {key_prefix}.{key}" if key_prefix else f"{source}: {key}"

        try:
            tok = Tokenizer(section.modules)
        except ValueError as exc:
            raise GrammarError(f"{where('modules')}: {exc}") from None

        if isinstance(section.ignore, str):
            try:
                items = tok.split(section.ignore)
            except ValueError as exc:
                raise GrammarError(f"{where('ignore')}: {exc}") from None
            if any(args is not None for _n, args, _c in items):
                raise GrammarError(f"{where('ignore')}: list module names without parameters")
            ignore = tuple(dict.fromkeys(name for name, _a, _c in items))
        else:
            ignore = tuple(dict.fromkeys(section.ignore))
        for name in ignore:
            if name in (OPEN, CLOSE):
                raise GrammarError(f"{where('ignore')}: brackets cannot be ignored")

        try:
            axiom = _parse_axiom(section.axiom, tok)
        except ValueError as exc:
            raise GrammarError(f'{where("axiom")} "{_shorten(section.axiom)}": {exc}') from None

        rules = []
        for i, text in enumerate(section.rules):
            try:
                rules.append(parse_rule(text, i, tok))
            except RuleError as exc:
                raise GrammarError(f'{where(f"rules[{i}]")} "{_shorten(text)}": {exc}') from None

        # one arity per module name, first fixed by the axiom, then by the rules in order
        arity: dict[str, int] = {}
        seen_at: dict[str, str] = {}
        for m in axiom:
            if m[0] not in arity:
                arity[m[0]] = len(m[1])
                seen_at[m[0]] = "the axiom"
            elif arity[m[0]] != len(m[1]):
                raise GrammarError(
                    f"{where('axiom')}: {m[0]} has {_nparams(len(m[1]))} here but "
                    f"{_nparams(arity[m[0]])} earlier in the axiom"
                )
        for rule in rules:
            for name, k, part in arities(rule):
                if name not in arity:
                    arity[name] = k
                    seen_at[name] = f"rules[{rule.index}]"
                elif arity[name] != k:
                    raise GrammarError(
                        f'{where(f"rules[{rule.index}]")} "{_shorten(rule.text)}": wrong number '
                        f"of arguments: {part} {name} has {_nparams(k)}, but {name} has "
                        f"{_nparams(arity[name])} in {seen_at[name]}"
                    )
        return cls(
            axiom=axiom,
            rules=tuple(rules),
            iterations=section.iterations,
            seed=section.seed,
            max_symbols=section.max_symbols,
            ignore=ignore,
            modules=tok.modules,
            arity=arity,
            source=source,
            key_prefix=key_prefix,
        )


def _nparams(k: int) -> str:
    return "no parameters" if k == 0 else f"{k} parameter" + ("s" if k > 1 else "")


def _parse_axiom(text: str, tok: Tokenizer) -> Word:
    items = tok.split(text)
    if not items:
        raise ValueError("the axiom is empty")

    def constant(name: str, arg: str, col: int) -> float:
        try:
            e = compile_expr(arg, {}, condition=False)
        except ExprError as exc:
            raise ValueError(f"{name}(...) at column {col + 1}: {exc}") from None
        if e.draws or not e.constant:
            raise ValueError(
                f"{name}(...) at column {col + 1}: axiom parameters must be constant numbers"
            )
        v = float(e.fn(()))
        if not math.isfinite(v):
            raise ValueError(f"{name}(...) at column {col + 1}: {arg.strip()!r} is not finite")
        return v

    return build_word(items, constant)


def load_grammar(path: str | Path, key_prefix: str = "lsystem") -> Grammar:
    """Read the ``[lsystem]`` table of a TOML file (other top-level tables are ignored)."""
    data = load_toml(path)
    table: Any = data
    for part in key_prefix.split("."):
        if not isinstance(table, dict) or part not in table:
            try:  # a study or evolution file says so
                check_file_kind(data, str(path), "experiment file", "grammar file")
            except LmorphError as exc:
                raise GrammarError(str(exc)) from None
            raise GrammarError(f"{path}: no [{key_prefix}] table")
        table = table[part]
    if not isinstance(table, dict):
        raise GrammarError(f"{path}: {key_prefix} must be a table, not {type(table).__name__}")
    return Grammar.from_table(table, source=str(path), key_prefix=key_prefix)
