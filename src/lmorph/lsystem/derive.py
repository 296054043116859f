"""Derivation: parallel rewriting of a word, step after step.

Two engines give identical words:

* a vectorised NumPy engine for grammars without parameters, contexts, guards or the cut symbol
  (D0L and stochastic 0L): the word is an array of symbol codes, a step is one gather;
* a general engine (a flat Python loop, no recursion) for everything else: parametric modules,
  guards, 1L/2L bracket-aware contexts, random draws in expressions, the cut symbol ``%``.

Randomness, per step ``t`` (1-based, the step that produces word ``t``):
``lmorph.seeds.generator(seed, "derive.choice", t).random(len(word))`` gives one uniform
number per position of the word being rewritten, used by the stochastic choice at that
position; the stream ``"derive.draws"`` of step ``t`` feeds the draws of ``uniform()`` and
``normal()`` in guards and successors, consumed in word order. Editing one rule therefore
changes no other step's draws and no choice at a position whose module it does not rewrite.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import chain
from typing import TYPE_CHECKING, Any

import numpy as np

from lmorph import limits, seeds
from lmorph.errors import GrammarError
from lmorph.lsystem.expr import safe_arith_message
from lmorph.lsystem.rules import Compiled, NonFiniteError
from lmorph.lsystem.word import (
    CLOSE,
    CUT,
    OPEN,
    Module,
    Word,
    plain,
    word_to_text,
)

if TYPE_CHECKING:
    from lmorph.lsystem.grammar import Grammar

__all__ = ["derive", "derive_text", "predicted_lengths"]


#: estimated memory of one symbol of a kept word: the engine's array or tuple slot and the
#: returned word's; a module with parameters adds its own tuple of floats
BYTES_PER_SYMBOL = 16
BYTES_PER_PARAMETRIC = 120
_UNBOUNDED = 2**62


class _Overflow(Exception):
    """Internal: a step exceeded max_symbols."""


def _choice_uniforms(seed: int, step: int, n: int) -> np.ndarray:
    return seeds.generator(seed, "derive.choice", step).random(n)


class _Draws:
    """The random stream of expressions in one step: ``uniform(a, b)``, ``normal(mu, sigma)``."""

    __slots__ = ("_gen", "_u", "_ui", "_z", "_zi")
    _BLOCK = 256

    def __init__(self, seed: int, step: int) -> None:
        self._gen = seeds.generator(seed, "derive.draws", step)
        self._u: list[float] = []
        self._ui = 0
        self._z: list[float] = []
        self._zi = 0

    def uniform(self, a: float, b: float) -> float:
        if self._ui >= len(self._u):
            self._u = self._gen.random(self._BLOCK).tolist()
            self._ui = 0
        u = self._u[self._ui]
        self._ui += 1
        return a + (b - a) * u

    def normal(self, mu: float, sigma: float) -> float:
        if sigma < 0:
            raise ValueError(f"normal(mu, sigma) needs sigma >= 0, got {sigma}")
        if self._zi >= len(self._z):
            self._z = self._gen.standard_normal(self._BLOCK).tolist()
            self._zi = 0
        z = self._z[self._zi]
        self._zi += 1
        return mu + sigma * z


def _rules_by_name(grammar: Any) -> dict[str, tuple[Compiled, ...]]:
    by: dict[str, list[Compiled]] = {}
    for r in grammar.rules:
        by.setdefault(r.predecessor.name, []).append(r.compiled)
    return {k: tuple(v) for k, v in by.items()}


def _growth(grammar: Any) -> tuple[list[str], list[list[tuple[int, int]]], list[int]] | None:
    """Exact length growth if every rewritten name's first rule always applies and is deterministic.

    Returns ``(alphabet, successor counts per code as (code, count) pairs, axiom counts)`` or
    ``None`` when lengths depend on guards, contexts, chance or the cut symbol.
    """
    by = _rules_by_name(grammar)
    names: dict[str, int] = {}

    def code(nm: str) -> int:
        return names.setdefault(nm, len(names))

    for m in grammar.axiom:
        code(m[0])
    for r in grammar.rules:
        code(r.predecessor.name)
        for nm, _a in r.successor:
            code(nm)
    if CUT in names:
        return None
    succ: list[list[tuple[int, int]]] = [[(k, 1)] for k in range(len(names))]
    for nm, rs in by.items():
        first = rs[0]
        if first.has_ctx or first.guard is not None or first.weight is not None:
            return None
        counts: dict[int, int] = {}
        for snm, _a in grammar.rules[first.index].successor:
            k = code(snm)
            counts[k] = counts.get(k, 0) + 1
        succ[names[nm]] = sorted(counts.items())
    axiom_counts = [0] * len(names)
    for m in grammar.axiom:
        axiom_counts[names[m[0]]] += 1
    return list(names), succ, axiom_counts


def _lengths_from_growth(
    growth: tuple[list[str], list[list[tuple[int, int]]], list[int]],
    n: int,
    stop_above: int | None = None,
    stop_total: int | None = None,
) -> list[int]:
    """Word lengths from the growth matrix; stops after a word longer than ``stop_above`` or
    once the words after the axiom hold more than ``stop_total`` symbols together."""
    _alpha, succ, counts = growth
    lengths = [sum(counts)]
    total = 0
    for _ in range(n):
        new = [0] * len(counts)
        for k, c in enumerate(counts):
            if c:
                for k2, mult in succ[k]:
                    new[k2] += c * mult
        counts = new
        lengths.append(sum(counts))
        total += lengths[-1]
        if stop_above is not None and lengths[-1] > stop_above:
            break
        if stop_total is not None and total > stop_total:
            break
    return lengths


class _FastEngine:
    """Words as arrays of symbol codes; each step is a vectorised gather (no parameters)."""

    kind = "vectorised"

    def __init__(self, grammar: Any, by: dict[str, tuple[Compiled, ...]]) -> None:
        names: dict[str, int] = {}
        for m in grammar.axiom:
            names.setdefault(m[0], len(names))
        for r in grammar.rules:
            names.setdefault(r.predecessor.name, len(names))
            for nm, _a in r.successor:
                names.setdefault(nm, len(names))
        self.alphabet = list(names)
        k = len(names)
        succs: list[list[int]] = [[c] for c in range(k)]
        base = np.arange(k, dtype=np.intp)
        self.stoch: list[tuple[int, int, np.ndarray]] = []
        for nm, rs in by.items():
            c = names[nm]
            if rs[0].weight is None:
                base[c] = len(succs)
                succs.append([names[m[0]] for m in rs[0].const or ()])
            else:
                members = [r for r in rs if r.weight is not None]
                first = len(succs)
                for r in members:
                    succs.append([names[m[0]] for m in r.const or ()])
                cum = np.cumsum(np.array([r.weight for r in members], dtype=np.float64))
                self.stoch.append((c, first, cum))
        self.base = base
        self.lens = np.array([len(s) for s in succs], dtype=np.intp)
        self.offs = np.concatenate([[0], np.cumsum(self.lens)[:-1]]).astype(np.intp)
        self.flat = np.array(list(chain.from_iterable(succs)), dtype=np.intp)
        self.axiom = np.array([names[m[0]] for m in grammar.axiom], dtype=np.intp)
        self.mods = [plain(nm) for nm in self.alphabet]
        self.single = all(len(nm) == 1 for nm in self.alphabet)
        self.codepoints = np.array([ord(nm[0]) for nm in self.alphabet], dtype="<u4")

    def step(self, codes: np.ndarray, t: int, seed: int, limit: int | None) -> np.ndarray:
        sid = self.base[codes]
        if self.stoch:
            u = _choice_uniforms(seed, t, codes.size)
            for c, first, cum in self.stoch:
                sel = np.flatnonzero(codes == c)
                if sel.size:
                    k = np.searchsorted(cum, u[sel] * cum[-1], side="right")
                    np.minimum(k, cum.size - 1, out=k)
                    sid[sel] = first + k
        lens = self.lens[sid]
        csum = np.cumsum(lens)
        total = int(csum[-1]) if csum.size else 0
        if limit is not None and total > limit:
            raise _Overflow(total)
        idx = np.repeat(self.offs[sid] - (csum - lens), lens)
        idx += np.arange(total, dtype=np.intp)
        return self.flat[idx]

    def run(
        self, n: int, seed: int, limit: int | None, budget: int | None = None
    ) -> list[np.ndarray]:
        """``n`` steps; words longer than ``limit`` or more than ``budget`` symbols after
        the axiom together raise :class:`_StepOverflow`."""
        budget = _UNBOUNDED if budget is None else budget
        words = [self.axiom]
        for t in range(1, n + 1):
            cap = budget if limit is None else min(limit, budget)
            try:
                words.append(self.step(words[-1], t, seed, cap))
            except _Overflow as exc:
                raise _StepOverflow(t, int(exc.args[0]), budget) from None
            budget -= len(words[-1])
        return words

    def to_word(self, codes: np.ndarray) -> Word:
        return tuple(map(self.mods.__getitem__, codes.tolist()))

    def to_text(self, codes: np.ndarray, modules: Sequence[str]) -> str:
        if self.single:
            return self.codepoints[codes].tobytes().decode("utf-32-le")
        return word_to_text(self.to_word(codes), modules)


class _StepOverflow(Exception):
    """Step ``step`` would make a word of ``length`` symbols (None: not counted), while
    ``budget`` symbols were left for the derivation."""

    def __init__(self, step: int, length: int | None, budget: int) -> None:
        super().__init__(step, length)
        self.step, self.length, self.budget = step, length, budget


class _Counter:
    """Stands in for the output list when only the length of a step is wanted."""

    __slots__ = ("n",)

    def __init__(self) -> None:
        self.n = 0

    def append(self, _m: Any) -> None:
        self.n += 1

    def extend(self, ms: Sequence[Any]) -> None:
        self.n += len(ms)

    def __len__(self) -> int:
        return self.n


def _match_brackets(names: list[str]) -> dict[int, int]:
    """Position of the matching bracket for every ``[`` and ``]`` (explicit stack)."""
    match: dict[int, int] = {}
    stack: list[int] = []
    for i, nm in enumerate(names):
        if nm == OPEN:
            stack.append(i)
        elif nm == CLOSE:
            j = stack.pop()
            match[i] = j
            match[j] = i
    return match


def _branch_end(names: list[str], match: dict[int, int], i: int) -> int:
    """Index of the ``]`` closing the branch that holds position ``i`` (or the word's end)."""
    j, n = i + 1, len(names)
    while j < n:
        nm = names[j]
        if nm == OPEN:
            j = match[j] + 1
        elif nm == CLOSE:
            return j
        else:
            j += 1
    return n


def _left_neighbour(names: list[str], match: dict[int, int], i: int, ignore: frozenset[str]) -> int:
    """Index of the module before ``i`` on the path to the root (-1 if none)."""
    j = i - 1
    while j >= 0:
        nm = names[j]
        if nm == CLOSE:
            j = match[j] - 1
        elif nm == OPEN or nm in ignore:
            j -= 1
        else:
            return j
    return -1


def _right_neighbour(
    names: list[str], match: dict[int, int], i: int, ignore: frozenset[str]
) -> int:
    """Index of the next module after ``i`` in the same branch, skipping branches (-1 if none)."""
    j, n = i + 1, len(names)
    while j < n:
        nm = names[j]
        if nm == OPEN:
            j = match[j] + 1
        elif nm in ignore:
            j += 1
        elif nm == CLOSE:
            return -1
        else:
            return j
    return -1


def _context_env(
    r: Compiled,
    word: Sequence[Module],
    names: list[str],
    match: dict[int, int],
    i: int,
    ignore: frozenset[str],
) -> tuple | None:
    """The rule's parameter tuple if its contexts match at position ``i``, else ``None``."""
    lparams: list[tuple] = []
    if r.left:
        j = i
        for name, ar in zip(r.left, r.left_arity, strict=True):
            j -= 1
            while j >= 0:
                nm = names[j]
                if nm == CLOSE:
                    j = match[j] - 1  # skip a whole branch
                elif nm == OPEN or nm in ignore:
                    j -= 1  # step out of the branch / skip an ignored module
                else:
                    break
            if j < 0 or names[j] != name:
                return None
            if ar:
                lparams.append(word[j][1])
    rparams: list[tuple] = []
    if r.right:
        j, n = i + 1, len(names)
        entered: list[int] = []
        for name, ar in zip(r.right, r.right_arity, strict=True):
            if name == OPEN:
                while j < n and names[j] in ignore:
                    j += 1
                if j >= n or names[j] != OPEN:
                    return None
                entered.append(j)
                j += 1
            elif name == CLOSE:
                j = match[entered.pop()] + 1
            else:
                while j < n:
                    nm = names[j]
                    if nm == OPEN:
                        j = match[j] + 1  # a branch the pattern does not ask for
                    elif nm in ignore:
                        j += 1
                    else:
                        break
                if j >= n or names[j] != name:
                    return None  # includes reaching the ']' that ends the branch
                if ar:
                    rparams.append(word[j][1])
                j += 1
    if not r.ctx_params:
        return word[i][1]
    lparams.reverse()
    return tuple(chain(*lparams, word[i][1], *rparams))


class _GeneralEngine:
    """Words as tuples of modules, rewritten by a flat loop with explicit bracket tables."""

    kind = "general"

    def __init__(self, grammar: Any, by: dict[str, tuple[Compiled, ...]]) -> None:
        self.grammar = grammar
        self.by = by
        self.ignore = frozenset(grammar.ignore)
        rules = [r.compiled for r in grammar.rules]
        self.stochastic = any(r.weight is not None for r in rules)
        self.draws = any(r.draws for r in rules)
        self.contexts = any(r.has_ctx for r in rules)
        names = {m[0] for m in grammar.axiom} | {
            nm for r in grammar.rules for nm, _a in r.successor
        }
        self.cut = CUT in names
        self.max_len = max([1, *(r.length for r in rules)])

    def _applies(
        self,
        r: Compiled,
        word: Sequence[Module],
        names: list[str] | None,
        match: dict[int, int] | None,
        i: int,
        draws: _Draws | None,
    ) -> tuple | None:
        if r.has_ctx:
            env = _context_env(r, word, names, match, i, self.ignore)  # type: ignore[arg-type]
            if env is None:
                return None
        else:
            env = word[i][1]
        if r.draws:
            env = (*env, draws)
        if r.guard is not None and not r.guard(env):
            return None
        return env

    def _choose(
        self,
        rs: tuple[Compiled, ...],
        first: Compiled,
        env: tuple,
        word: Sequence[Module],
        names: list[str] | None,
        match: dict[int, int] | None,
        i: int,
        draws: _Draws | None,
        u: float,
    ) -> tuple[Compiled, tuple]:
        cands = [(first, env)]
        after = False
        for r in rs:
            if r is first:
                after = True
            elif after and r.weight is not None:
                e = self._applies(r, word, names, match, i, draws)
                if e is not None:
                    cands.append((r, e))
        if len(cands) == 1:
            return cands[0]
        total = 0.0
        for r, _e in cands:
            total += r.weight  # type: ignore[operator]
        target = u * total
        acc = 0.0
        for r, e in cands:
            acc += r.weight  # type: ignore[operator]
            if target < acc:
                return r, e
        return cands[-1]

    def step(
        self, word: Sequence[Module], t: int, seed: int, limit: int | None, out: Any = None
    ) -> list[Module]:
        by, n = self.by, len(word)
        if out is None:
            out = []
        append, extend = out.append, out.extend
        us = _choice_uniforms(seed, t, n).tolist() if self.stochastic else None
        draws = _Draws(seed, t) if self.draws else None
        names: list[str] | None = None
        match: dict[int, int] | None = None
        if self.contexts or self.cut:
            names = [m[0] for m in word]
            match = _match_brackets(names)
        cut = self.cut
        ignore = self.ignore
        if limit is not None and n * self.max_len <= limit:
            limit = None
        skip = 0
        r: Compiled | None = None
        env: tuple  # the rule's parameters (and the draws, for rules that draw)
        i = 0
        m = word[0] if n else None
        try:
            for i, m in enumerate(word):
                if i < skip:
                    continue
                rs = by.get(m[0])
                if rs is None:
                    if cut and m[0] == CUT:
                        skip = _branch_end(names, match, i)  # type: ignore[arg-type]
                    else:
                        append(m)
                    continue
                li = ri = -2  # neighbours, found once per module when a 1L/2L rule asks
                for r in rs:
                    if r.has_ctx:
                        if r.simple_ctx:
                            if r.left:
                                if li == -2:
                                    assert names is not None and match is not None  # contexts
                                    li = _left_neighbour(names, match, i, ignore)
                                if li < 0 or names[li] != r.left[0]:  # type: ignore[index]
                                    continue
                            if r.right:
                                if ri == -2:
                                    assert names is not None and match is not None  # contexts
                                    ri = _right_neighbour(names, match, i, ignore)
                                if ri < 0 or names[ri] != r.right[0]:  # type: ignore[index]
                                    continue
                            if r.ctx_params:
                                env = (
                                    *(word[li][1] if r.left else ()),
                                    *m[1],
                                    *(word[ri][1] if r.right else ()),
                                )
                            else:
                                env = m[1]
                        else:
                            env = _context_env(r, word, names, match, i, ignore)  # type: ignore
                            if env is None:
                                continue
                    else:
                        env = m[1]
                    if r.draws:
                        env = (*env, draws)
                    if r.guard is not None and not r.guard(env):
                        continue
                    if r.weight is not None:
                        r, env = self._choose(rs, r, env, word, names, match, i, draws, us[i])  # type: ignore[index]
                    if r.const is not None:
                        extend(r.const)
                    else:
                        extend([g(env) for g in r.gens])
                    if limit is not None and len(out) > limit:
                        raise _Overflow()
                    break
                else:
                    append(m)
        except (ArithmeticError, ValueError) as exc:
            g = self.grammar
            what = g.rule_where(r.index) if r is not None else g.where("rules")
            msg = str(exc) if isinstance(exc, NonFiniteError) else safe_arith_message(exc)
            raise GrammarError(
                f"{what}: at iteration {t}, module {m} (position {i}): {msg}"
            ) from None
        if limit is not None and len(out) > limit:
            raise _Overflow()
        return out

    def run(self, n: int, seed: int, limit: int | None, budget: int | None = None) -> list[Word]:
        """``n`` steps; words longer than ``limit`` or more than ``budget`` symbols after
        the axiom together raise :class:`_StepOverflow`."""
        budget = _UNBOUNDED if budget is None else budget
        words: list[Word] = [self.grammar.axiom]
        for t in range(1, n + 1):
            cap = budget if limit is None else min(limit, budget)
            try:
                words.append(tuple(self.step(words[-1], t, seed, cap)))
            except _Overflow:
                length = None
                if limit is not None and cap == limit and len(words[-1]) * self.max_len <= 4 * cap:
                    counter = _Counter()  # the length it would reach, for the message
                    self.step(words[-1], t, seed, None, out=counter)
                    length = counter.n
                raise _StepOverflow(t, length, budget) from None
            budget -= len(words[-1])
        return words


def build_engine(grammar: Any) -> _FastEngine | _GeneralEngine:
    """The engine for a grammar (called once, when the Grammar is made)."""
    by = _rules_by_name(grammar)
    rules = [r.compiled for r in grammar.rules]
    simple = (
        all(not a for a in grammar.arity.values())
        and all(not m[1] for m in grammar.axiom)
        and not any(r.has_ctx or r.guard is not None or r.draws for r in rules)
        and CUT not in {m[0] for m in grammar.axiom}
        and all(nm != CUT for r in grammar.rules for nm, _a in r.successor)
    )
    engine: _FastEngine | _GeneralEngine
    engine = _FastEngine(grammar, by) if simple else _GeneralEngine(grammar, by)
    engine.growth = _growth(grammar)  # type: ignore[union-attr]
    return engine


def _check_args(grammar: Any, n: int | None, seed: int | None) -> tuple[int, int]:
    where = grammar.where("iterations") if n is None else f"{grammar.source}: iterations"
    n = grammar.iterations if n is None else n
    seed = grammar.seed if seed is None else seed
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise GrammarError(
            f"{grammar.source}: the number of iterations must be an integer >= 0, not {n!r}"
        )
    if n > limits.MAX_ITERATIONS:
        raise GrammarError(
            f"{where}: {n:,} derivation steps, more than lmorph.limits.MAX_ITERATIONS = "
            f"{limits.MAX_ITERATIONS:,}"
        )
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= seeds.MAX_SEED:
        raise GrammarError(
            f"{grammar.source}: the seed must be an integer >= 0 and <= 2**63 - 1, not {seed!r}"
        )
    return n, seed


def _too_long(grammar: Any, step: int, length: int) -> GrammarError:
    return GrammarError(
        f"{grammar.where('max_symbols')}: iteration {step} would reach {length:,} symbols, more "
        f"than max_symbols = {grammar.max_symbols:,}"
    )


def symbol_budget(grammar: Grammar) -> tuple[int, str]:
    """How many symbols one derivation of ``grammar`` may produce, all words together (every
    word is kept), and the limit that decides it: :func:`lmorph.limits.max_memory` over the
    estimated bytes per symbol, and for the general engine
    :data:`lmorph.limits.MAX_GENERAL_SYMBOLS` (its time)."""
    engine = grammar._engine
    if isinstance(engine, _FastEngine):
        per = BYTES_PER_SYMBOL
    else:
        per = BYTES_PER_SYMBOL + (BYTES_PER_PARAMETRIC if any(grammar.arity.values()) else 0)
    budget = limits.max_memory() // per
    why = f"what {limits.memory_hint()} holds at about {per} bytes per symbol"
    if not isinstance(engine, _FastEngine) and limits.MAX_GENERAL_SYMBOLS < budget:
        budget = limits.MAX_GENERAL_SYMBOLS
        why = (
            "lmorph.limits.MAX_GENERAL_SYMBOLS for a grammar with parameters, contexts, guards "
            "or cuts (its engine rewrites in Python)"
        )
    return budget, why


def _too_much(grammar: Any, step: int, budget: int, why: str) -> GrammarError:
    return GrammarError(
        f"{grammar.where('iterations')}: by iteration {step} the derivation would produce more "
        f"than {budget:,} symbols (all words together), {why}"
    )


def _run(grammar: Grammar, n: int | None, seed: int | None) -> tuple[Any, list[Any]]:
    n, seed = _check_args(grammar, n, seed)
    engine = grammar._engine
    limit = grammar.max_symbols
    if len(grammar.axiom) > limit:
        raise _too_long(grammar, 0, len(grammar.axiom))
    budget, why = symbol_budget(grammar)
    if engine.growth is not None:  # D0L-like: predict the lengths before deriving
        lengths = _lengths_from_growth(engine.growth, n, stop_above=limit, stop_total=budget)
        if lengths[-1] > limit:
            raise _too_long(grammar, len(lengths) - 1, lengths[-1])
        if sum(lengths[1:]) > budget:
            raise _too_much(grammar, len(lengths) - 1, budget, why)
    try:
        return engine, engine.run(n, seed, limit, budget)
    except _StepOverflow as exc:
        if exc.length is not None and exc.length > limit:
            raise _too_long(grammar, exc.step, exc.length) from None
        if exc.length is None and exc.budget >= limit:
            raise GrammarError(
                f"{grammar.where('max_symbols')}: iteration {exc.step} would reach more than "
                f"{limit:,} symbols, more than max_symbols = {limit:,}"
            ) from None
        raise _too_much(grammar, exc.step, budget, why) from None


def derive(grammar: Grammar, n: int | None = None, seed: int | None = None) -> list[Word]:
    """Derive ``n`` steps (default ``grammar.iterations``) with ``seed`` (default ``grammar.seed``).

    Returns ``n + 1`` words: ``words[0]`` is the axiom, ``words[i]`` the word after ``i`` steps.
    Raises :class:`~lmorph.errors.GrammarError` when a word would exceed ``max_symbols`` (naming
    the iteration and the length it would reach) or an expression fails (division by zero, ...).
    """
    engine, words = _run(grammar, n, seed)
    if isinstance(engine, _FastEngine):
        return [engine.to_word(w) for w in words]
    return words


def derive_text(grammar: Grammar, n: int | None = None, seed: int | None = None) -> list[str]:
    """Like :func:`derive` but returns the text form of each word (faster for printing)."""
    engine, words = _run(grammar, n, seed)
    if isinstance(engine, _FastEngine):
        return [engine.to_text(w, grammar.modules) for w in words]
    return [word_to_text(w, grammar.modules) for w in words]


def predicted_lengths(grammar: Grammar, n: int | None = None) -> list[int] | None:
    """Word lengths ``[len(w0), ..., len(wn)]`` from the growth matrix, without deriving.

    Exact when every rewritten module's first rule is deterministic, context-free and unguarded
    (D0L, parametric or not); ``None`` otherwise.
    """
    n = grammar.iterations if n is None else n
    growth = grammar._engine.growth
    return None if growth is None else _lengths_from_growth(growth, n)
