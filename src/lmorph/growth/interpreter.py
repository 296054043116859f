"""The growth interpreter: reads a word module by module and builds a :class:`Network`.

State (:class:`Growth`): a position, a heading, the current mass, a stack for push/pop, the
network under construction (:class:`Builder`, which holds the constraint checks) and the placement
stream. Each module's instruction acts on it (:mod:`lmorph.growth.instructions`). The network
starts with the arm's input nodes (indices 0..k-1) and anchors (k..k+a-1); free masses follow in
creation order. See ``docs/growth.md`` for the instruction set and where the interpreter moves.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationError

from lmorph import limits, seeds
from lmorph.errors import ConfigError, GrowthError
from lmorph.growth.config import ArmSection, GrowthSection
from lmorph.growth.geometry import crosses
from lmorph.growth.instructions import COUNTED, Op
from lmorph.growth.trace import Recorder
from lmorph.io.validation import key_path
from lmorph.network import ANCHOR, FREE, INPUT, Network, pack_network


class ModuleLike(Protocol):
    """What the interpreter needs of a word's module (:class:`lmorph.lsystem.Module`)."""

    @property
    def name(self) -> str: ...
    @property
    def params(self) -> tuple[float, ...]: ...


def module_text(mod: ModuleLike) -> str:
    """A module as error messages and traces show it: ``a`` or ``a(2.0, 5.0)``."""
    if not mod.params:
        return mod.name
    return f"{mod.name}({', '.join(repr(float(p)) for p in mod.params)})"


class Compat:
    """What :meth:`Op.check` may ask before growth: do targets exist, can a ring make a spring.

    ``displaced``: some instruction moves the interpreter off the current mass.
    """

    def __init__(self, arm: ArmSection, growth: GrowthSection, source: str) -> None:
        self.source = source
        self.counts = {"input": len(arm.inputs), "anchor": len(arm.anchors)}
        self.spring_length = growth.constraints.spring_length
        self.displaced = any(type(op).DISPLACES for op in growth.symbols.values())

    def target(self, target: str, key: str) -> None:
        """Raise ConfigError naming ``key`` unless the input or anchor ``target`` exists."""
        counts = self.counts
        kind, _, idx = target.partition(":")
        if idx and int(idx) >= counts[kind]:
            raise ConfigError(
                f"{self.source}: {key}: {target!r} does not exist (the arm has {counts[kind]} "
                f"{kind}{'s' if counts[kind] != 1 else ''})"
            )
        if target in ("next_input", "next_anchor") and counts[target[5:]] == 0:
            raise ConfigError(f"{self.source}: {key}: {target!r} but the arm has no {target[5:]}s")

    def ring(self, r1: float, r2: float, key: str) -> None:
        """Raise ConfigError naming ``key`` if the ring r1..r2 misses the spring lengths."""
        lo, hi = self.spring_length
        if r2 < lo or r1 > hi:
            raise ConfigError(
                f"{self.source}: {key}: the ring {r1:g}..{r2:g} lies outside "
                f"growth.constraints.spring_length {lo:g}..{hi:g}: no spring can be made"
            )


def check_compatible(arm: ArmSection, growth: GrowthSection, source: str = "<growth>") -> None:
    """Checks that need both tables: the region holds the inputs and anchors, start and jump
    targets exist, and no instruction's ring misses the allowed spring lengths entirely
    (each instruction's :meth:`~lmorph.growth.instructions.Op.check`).

    Raises:
        ConfigError: naming ``source`` and the key.
    """
    region = growth.constraints.region_for(arm)
    for name, pts in (("input", arm.input_positions()), ("anchor", arm.anchor_positions())):
        inside = region.contains(pts)
        for i in np.flatnonzero(~inside):
            x, y = (0.0 if abs(v) < 1e-9 else v for v in pts[i])
            raise ConfigError(
                f"{source}: growth.constraints.region: {name} {i} at ({x:.4g}, {y:.4g}) lies "
                f"outside the region ({region.describe()})"
            )
    compat = Compat(arm, growth, source)
    if isinstance(growth.start, str):
        compat.target(growth.start, "growth.start")
    elif not bool(region.contains(np.asarray(growth.start))):
        raise ConfigError(
            f"{source}: growth.start: the point {list(growth.start)} lies outside "
            f"the region ({region.describe()})"
        )
    for sym, op in growth.symbols.items():
        op.check(f"growth.symbols.{sym}", compat)


@dataclass(frozen=True)
class State:
    """The interpreter's position (2,), heading (radians from +x) and current mass (builder
    index). Immutable: an instruction replaces it (:meth:`at`)."""

    pos: NDArray[np.float64]
    heading: float
    current: int

    def at(
        self,
        pos: NDArray[np.float64] | None = None,
        heading: float | None = None,
        current: int | None = None,
    ) -> State:
        """This state with some fields replaced."""
        return State(
            self.pos if pos is None else pos,
            self.heading if heading is None else heading,
            self.current if current is None else current,
        )


class Builder:
    """Mutable network under construction, with the constraint checks."""

    def __init__(self, arm: ArmSection, growth: GrowthSection) -> None:
        c = growth.constraints
        self.region = c.region_for(arm)
        self.len_lo, self.len_hi = c.spring_length
        self.dmin = c.min_mass_distance
        self.max_deg = c.max_springs_per_mass
        self.cos_min = math.cos(math.radians(c.min_angle_deg)) if c.min_angle_deg > 0 else None
        self.no_crossings = c.no_crossings
        fixed = np.concatenate([arm.input_positions(), arm.anchor_positions()]).reshape(-1, 2)
        n0 = len(fixed)
        self.cap = max(64, 2 * n0)
        self.pos = np.zeros((self.cap, 2))
        self.pos[:n0] = fixed
        # the same positions as Python floats, for the scalar checks (a mass never moves)
        self.xy: list[tuple[float, float]] = [(float(x), float(y)) for x, y in fixed]
        self.n = n0
        self.kinds = [INPUT] * len(arm.inputs) + [ANCHOR] * len(arm.anchors)
        self.m = [1.0] * n0
        self.adj: list[list[int]] = [[] for _ in range(n0)]
        self.springs: list[tuple[int, int]] = []
        self.pairs: set[tuple[int, int]] = set()
        self.ends = np.zeros((64, 4))  # spring end points (xa, ya, xb, yb) for crossing checks

    # -------------------------------------------------------------- checks
    def mass_problem(self, q: NDArray[np.float64]) -> str | None:
        """Why a new mass may not go to ``q`` (None: it may)."""
        if not self.region.contains(q):
            return "outside the region"
        if self.dmin > 0 and self.n:
            d = self.pos[: self.n] - q
            if np.min(d[:, 0] ** 2 + d[:, 1] ** 2) < self.dmin * self.dmin:
                return "closer than min_mass_distance to another mass"
        return None

    def _angle_ok(self, i: int, pi: NDArray, other: NDArray) -> bool:
        """Whether a spring from mass ``i`` at ``pi`` towards ``other`` keeps at least
        min_angle_deg to each of i's springs (a zero-length one never does). Scalar Python: a
        mass has a handful of springs, too few for NumPy's per-call cost to pay."""
        nb = self.adj[i] if i < self.n else []
        if self.cos_min is None or not nb:
            return True
        x, y = float(pi[0]), float(pi[1])
        ux, uy = float(other[0]) - x, float(other[1]) - y
        nu = math.hypot(ux, uy)
        limit = self.cos_min + 1e-12
        xy = self.xy
        for j in nb:
            xj, yj = xy[j]
            wx, wy = xj - x, yj - y
            den = math.hypot(wx, wy) * nu
            if not (den > 0.0 and (wx * ux + wy * uy) / den <= limit):
                return False
        return True

    def spring_problem(
        self, a: int, b: int, pb: NDArray | None = None, fixed_ends: bool = False
    ) -> str | None:
        """Why a spring a–b may not be added (None: it may); ``pb`` is b's position when b is a
        candidate mass not yet added (index ``self.n``); ``fixed_ends`` allows two fixed ends."""
        new_b = pb is not None
        if a == b:
            return "a spring from a mass to itself"
        if pb is None:  # not new_b
            if not fixed_ends and self.kinds[a] != FREE and self.kinds[b] != FREE:
                return "both ends fixed (set fixed_ends = true for a sensor spring)"
            if (min(a, b), max(a, b)) in self.pairs:
                return "the two masses already share a spring"
            pb = self.pos[b]
        pa = self.pos[a]
        length = math.hypot(pb[0] - pa[0], pb[1] - pa[1])
        if not (self.len_lo <= length <= self.len_hi):
            return "length outside spring_length"
        if self.max_deg:
            if len(self.adj[a]) >= self.max_deg or (not new_b and len(self.adj[b]) >= self.max_deg):
                return "an end already has max_springs_per_mass springs"
        if not self._angle_ok(a, pa, pb) or (not new_b and not self._angle_ok(b, pb, pa)):
            return "angle to another spring below min_angle_deg"
        if self.no_crossings and self.springs:
            s = len(self.springs)
            sp = np.asarray(self.springs)
            hit = crosses(pa, pb, self.ends[:s, :2], self.ends[:s, 2:])
            share = (sp[:, 0] == a) | (sp[:, 1] == a)
            if not new_b:
                share |= (sp[:, 0] == b) | (sp[:, 1] == b)
            if np.any(hit & ~share):
                return "crosses another spring (no_crossings)"
        return None

    # ------------------------------------------------------------ mutation
    def add_mass(self, q: NDArray, m: float) -> int:
        """Add a free mass of mass ``m`` at ``q`` (2,); returns its builder index.

        Raises:
            GrowthError: the network would exceed :data:`lmorph.limits.MAX_MASSES`.
        """
        if self.n >= limits.MAX_MASSES:
            raise GrowthError(
                f"the network would get more than lmorph.limits.MAX_MASSES = "
                f"{limits.MAX_MASSES:,} masses"
            )
        if self.n == self.cap:
            self.cap *= 2
            grown = np.zeros((self.cap, 2))
            grown[: self.n] = self.pos[: self.n]
            self.pos = grown
        self.pos[self.n] = q
        self.xy.append((float(self.pos[self.n, 0]), float(self.pos[self.n, 1])))
        self.kinds.append(FREE)
        self.m.append(m)
        self.adj.append([])
        self.n += 1
        return self.n - 1

    def add_spring(self, a: int, b: int) -> None:
        """Add a spring between builder masses ``a`` and ``b`` (checked by the caller).

        Raises:
            GrowthError: the network would exceed :data:`lmorph.limits.MAX_SPRINGS`.
        """
        s = len(self.springs)
        if s >= limits.MAX_SPRINGS:
            raise GrowthError(
                f"the network would get more than lmorph.limits.MAX_SPRINGS = "
                f"{limits.MAX_SPRINGS:,} springs"
            )
        if s == len(self.ends):
            self.ends = np.concatenate([self.ends, np.zeros_like(self.ends)])
        self.ends[s, :2] = self.pos[a]
        self.ends[s, 2:] = self.pos[b]
        self.springs.append((a, b))
        self.pairs.add((min(a, b), max(a, b)))
        self.adj[a].append(b)
        self.adj[b].append(a)


class Growth:
    """One growth in progress: what an instruction's ``apply`` acts on.

    Attributes:
        growth: the ``[growth]`` table.
        builder: the network under construction.
        rng: the placement stream (``"growth.place"``); every random draw of an instruction.
        state: the interpreter's :class:`State`; ``stack``: states pushed.
        counters: ``fallbacks`` and ``empty_pops``, reported in the network's meta.
        start_mass: the mass the growth starts from (builder index).
    """

    def __init__(self, arm: ArmSection, growth: GrowthSection, rng: np.random.Generator) -> None:
        self.growth = growth
        self.rng = rng
        self.builder = b = Builder(arm, growth)
        self.n_inputs, self.n_anchors = len(arm.inputs), len(arm.anchors)
        if isinstance(growth.start, str):
            kind, _, idx = growth.start.partition(":")
            start_mass = int(idx) + (self.n_inputs if kind == "anchor" else 0)
            start_pos = b.pos[start_mass].copy()
        else:
            start_pos = np.asarray(growth.start, dtype=np.float64)
            d = b.pos[: b.n] - start_pos
            start_mass = int(np.argmin(np.hypot(d[:, 0], d[:, 1])))
        self.start_mass = start_mass
        self.state = State(start_pos.copy(), math.radians(growth.heading_deg), start_mass)
        self.stack: list[State] = []
        self.counters = {"fallbacks": 0, "empty_pops": 0}
        self._next = {
            "input": (start_mass + 1) if start_mass < self.n_inputs else 0,
            "anchor": (start_mass - self.n_inputs + 1) if start_mass >= self.n_inputs else 0,
        }

    def target_mass(self, target: str, index: int | None = None) -> int:
        """The builder index of an input or anchor target (``input:K``, ``anchor:K``,
        ``next_input``, ``next_anchor``, ``start``); ``index`` replaces K. ``next_*`` advance
        their cycle.

        Raises:
            GrowthError: ``index`` names an input or anchor the arm does not have.
        """
        if target == "start":
            return self.start_mass
        if target.startswith("next_"):
            kind = target[5:]
            count = self.n_inputs if kind == "input" else self.n_anchors
            k = self._next[kind] % count
            self._next[kind] = k + 1
        else:
            kind, _, idx = target.partition(":")
            count = self.n_inputs if kind == "input" else self.n_anchors
            k = int(idx)
        if index is not None:
            k = int(index)
            if k >= count:
                raise GrowthError(f"there is no {kind} {k} (the arm has {count})")
        return k + (self.n_inputs if kind == "anchor" else 0)


def _with_params(op: Op, mod: ModuleLike, index: int) -> Op:
    """``op`` with the module's parameters applied; errors name the module."""
    try:
        return op.with_params(mod.params)
    except ValidationError as exc:
        problems = "; ".join(
            f"{key_path(tuple(e['loc']))}: {e['msg'].removeprefix('Value error, ')}"
            for e in exc.errors(include_url=False)
        )
        raise GrowthError(f"word module {index} {module_text(mod)}: {problems}") from None


def grow(
    word: Iterable[ModuleLike],
    arm: ArmSection,
    growth: GrowthSection,
    seed: int | np.random.SeedSequence | None = None,
    *,
    source: str | None = None,
    trace: Recorder | None = None,
) -> Network:
    """Grow a network by interpreting ``word`` (a sequence of modules with ``name``, ``params``).

    Args:
        word: the final word of a derivation.
        arm: the arm, its inputs and anchors (the network's first masses, in that order).
        growth: the start, the symbol instructions, spring ranges and constraints.
        seed: growth seed (default ``growth.seed``). Placement and spring parameters use two
            separate streams derived from it; same inputs and seed give the same network.
        source: the file name that error messages start with.
        trace: a :class:`lmorph.growth.trace.Recorder` to record every instruction into
            (:func:`lmorph.growth.grow_traced` is the convenient form).

    Returns:
        the network; ``meta`` holds ``seed``, ``generator = "grown"``, ``skipped`` (instructions
        that could not satisfy the constraints), ``pruned`` and counters.

    Raises:
        GrowthError: an unmapped symbol, bad module parameters, or constraints that exclude every
            mass placement. ConfigError: the tables do not fit together (see
            :func:`check_compatible`).
    """
    src = source or "<growth>"
    check_compatible(arm, growth, src)
    try:
        return _grow(word, arm, growth, growth.seed if seed is None else seed, trace)
    except GrowthError as exc:
        if source is None:
            raise
        raise GrowthError(f"{source}: {exc}") from None


def _grow(
    word: Iterable[ModuleLike],
    arm: ArmSection,
    growth: GrowthSection,
    seed: int | np.random.SeedSequence,
    trace: Recorder | None = None,
) -> Network:
    g = Growth(arm, growth, seeds.generator(seed, "growth.place"))
    param_rng = seeds.generator(seed, "growth.params")
    b = g.builder
    if trace is not None:
        trace.start(b)
    skipped = dict.fromkeys(COUNTED, 0)
    attempted = dict.fromkeys(COUNTED, 0)
    ignored = 0

    modules: Sequence[ModuleLike] = list(word)
    work = 0  # masses (and springs, for crossing checks) the instructions so far had to look at
    for index, mod in enumerate(modules):
        work += b.n + (len(b.springs) if b.no_crossings else 0)
        if work > limits.MAX_GROWTH_WORK:
            raise GrowthError(
                f"word module {index} of {len(modules):,}: the growth would look at more than "
                f"lmorph.limits.MAX_GROWTH_WORK = {limits.MAX_GROWTH_WORK:,} masses in all "
                f"(it has {b.n:,} masses now): use a shorter word (fewer lsystem.iterations)"
            )
        op = growth.symbols.get(mod.name)
        if op is None:
            if growth.unmapped == "ignore":
                ignored += 1
                if trace is not None:
                    trace.event(index, mod, "unmapped", g.state, g.state, b, None)
                continue
            raise GrowthError(
                f"growth.symbols: symbol {mod.name!r} (word module {index}) has no instruction; "
                'map it (e.g. {op = "noop"}) or set growth.unmapped = "ignore"'
            )
        if mod.params:
            op = _with_params(op, mod, index)
        before = g.state
        try:
            done = op.apply(g)
        except GrowthError as exc:
            raise GrowthError(f"word module {index} {module_text(mod)}: {exc}") from None
        if op.COUNTED:
            attempted[op.NAME] += 1
            if done.skipped is not None:
                skipped[op.NAME] += 1
        if trace is not None:
            trace.event(index, mod, op.NAME, before, g.state, b, done.ring, done.skipped)

    if attempted["mass"] and skipped["mass"] == attempted["mass"]:
        c = growth.constraints
        lo_len, hi_len = c.spring_length
        raise GrowthError(
            f"growth.constraints: all {attempted['mass']} mass instructions were skipped "
            f"({growth.max_tries} tries each): the constraints exclude every placement "
            f"(spring_length {lo_len:g}..{hi_len:g}, min_mass_distance {c.min_mass_distance:g}, "
            f"max_springs_per_mass {c.max_springs_per_mass}, min_angle_deg {c.min_angle_deg:g}, "
            f"region {b.region.describe()})"
        )
    network = _finish(
        b,
        arm,
        growth,
        seed,
        param_rng,
        skipped,
        attempted,
        {
            "fallbacks": int(g.counters["fallbacks"]),
            "empty_pops": g.counters["empty_pops"],
            "ignored": ignored,
            "word_length": len(modules),
        },
        trace,
    )
    if trace is not None:
        trace.finish(b, network)
    return network


def _finish(
    b: Builder,
    arm: ArmSection,
    growth: GrowthSection,
    seed: Any,
    param_rng: np.random.Generator,
    skipped: dict,
    attempted: dict,
    extra: dict,
    trace: Recorder | None = None,
) -> Network:
    """Prune free masses not connected to an input or anchor, draw spring parameters, pack."""
    n = b.n
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, c in b.springs:
        ra, rc = find(a), find(c)
        if ra != rc:
            parent[ra] = rc
    rooted = {find(i) for i in range(n) if b.kinds[i] != FREE}
    keep = np.array([b.kinds[i] != FREE or find(i) in rooted for i in range(n)], dtype=bool)
    new_index = np.cumsum(keep) - 1
    if trace is not None:
        trace.keep = keep
    springs = [(a, c) for a, c in b.springs if keep[a] and keep[c]]
    pruned = {"mass": int(n - keep.sum()), "spring": len(b.springs) - len(springs)}
    sp = np.array([(new_index[a], new_index[c]) for a, c in springs], dtype=np.int64).reshape(-1, 2)
    pos = b.pos[:n][keep]
    params = growth.springs.draw(param_rng, len(sp))
    meta = {
        "seed": int(seed) if not isinstance(seed, np.random.SeedSequence) else None,
        "generator": "grown",
        "skipped": dict(skipped),
        "attempted": dict(attempted),
        "pruned": pruned,
        **extra,
    }
    kinds = np.array(b.kinds, dtype=np.int8)[keep]
    return pack_network(
        arm.geometry(), arm.inputs, pos, kinds, np.array(b.m)[keep], sp, params, meta
    )
