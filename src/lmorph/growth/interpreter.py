"""The growth interpreter: reads a word module by module and builds a :class:`Network`.

State: a position, a heading, the current mass and a stack for push/pop. The network starts with
the arm's input nodes (indices 0..k-1) and anchors (k..k+a-1); free masses follow in creation
order. See ``docs/growth.md`` for the instruction set and where the interpreter moves.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from lmorph import seeds
from lmorph.errors import ConfigError, GrowthError
from lmorph.growth.config import (
    ArmSection,
    GrowthSection,
    JumpOp,
    MassOp,
    MoveOp,
    SpringOp,
)
from lmorph.growth.geometry import crosses, ring_radius
from lmorph.growth.trace import Recorder
from lmorph.network import ANCHOR, FREE, INPUT, Network


class ModuleLike(Protocol):
    """What the interpreter needs of a word's module (:class:`lmorph.lsystem.Module`)."""

    name: str
    params: tuple[float, ...]


def _module_text(mod: ModuleLike) -> str:
    if not mod.params:
        return mod.name
    return f"{mod.name}({', '.join(repr(float(p)) for p in mod.params)})"


def check_compatible(arm: ArmSection, growth: GrowthSection, source: str = "<growth>") -> None:
    """Checks that need both tables: the region holds the inputs and anchors, start and jump
    targets exist, and no instruction's ring misses the allowed spring lengths entirely.

    Raises:
        ConfigError: naming ``source`` and the key.
    """
    c = growth.constraints
    region = c.region_for(arm)
    for name, pts in (("input", arm.input_positions()), ("anchor", arm.anchor_positions())):
        inside = region.contains(pts)
        for i in np.flatnonzero(~inside):
            x, y = (0.0 if abs(v) < 1e-9 else v for v in pts[i])
            raise ConfigError(
                f"{source}: growth.constraints.region: {name} {i} at ({x:.4g}, {y:.4g}) lies "
                f"outside the region ({region.describe()})"
            )
    counts = {"input": len(arm.inputs), "anchor": len(arm.anchors)}

    def target_ok(target: str, key: str) -> None:
        kind, _, idx = target.partition(":")
        if idx and int(idx) >= counts[kind]:
            raise ConfigError(
                f"{source}: {key}: {target!r} does not exist (the arm has {counts[kind]} "
                f"{kind}{'s' if counts[kind] != 1 else ''})"
            )
        if target in ("next_input", "next_anchor") and counts[target[5:]] == 0:
            raise ConfigError(f"{source}: {key}: {target!r} but the arm has no {target[5:]}s")

    if isinstance(growth.start, str):
        target_ok(growth.start, "growth.start")
    elif not bool(region.contains(np.asarray(growth.start))):
        raise ConfigError(
            f"{source}: growth.start: the point {list(growth.start)} lies outside "
            f"the region ({region.describe()})"
        )
    lo, hi = c.spring_length
    has_move = any(isinstance(op, MoveOp) for op in growth.symbols.values())
    for sym, op in growth.symbols.items():
        key = f"growth.symbols.{sym}"
        if isinstance(op, JumpOp):
            target_ok(op.target, f"{key}.target")
        if isinstance(op, SpringOp) and op.to is not None:
            target_ok(op.to, f"{key}.to")
            continue
        ring_fixed = isinstance(op, SpringOp) and op.mode in ("current", "nearest")
        ring_fixed |= isinstance(op, MassOp) and op.link and not has_move
        if ring_fixed and (op.r2 < lo or op.r1 > hi):  # type: ignore[union-attr]
            raise ConfigError(
                f"{source}: {key}: the ring {op.r1:g}..{op.r2:g} lies outside "  # type: ignore[union-attr]
                f"growth.constraints.spring_length {lo:g}..{hi:g}: no spring can be made"
            )


@dataclass
class _State:
    pos: NDArray[np.float64]
    heading: float
    current: int


class _Builder:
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
        nb = self.adj[i] if i < self.n else []
        if self.cos_min is None or not nb:
            return True
        u = other - pi
        w = self.pos[nb] - pi
        cos = (w @ u) / (np.hypot(w[:, 0], w[:, 1]) * math.hypot(u[0], u[1]))
        return bool(np.all(cos <= self.cos_min + 1e-12))

    def spring_problem(
        self, a: int, b: int, pb: NDArray | None = None, fixed_ends: bool = False
    ) -> str | None:
        """Why a spring a–b may not be added (None: it may); ``pb`` is b's position when b is a
        candidate mass not yet added (index ``self.n``); ``fixed_ends`` allows two fixed ends."""
        new_b = pb is not None
        if a == b:
            return "a spring from a mass to itself"
        if not new_b:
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

    def spring_ok(
        self, a: int, b: int, pb: NDArray | None = None, fixed_ends: bool = False
    ) -> bool:
        """Whether a spring a–b may be added (see :meth:`spring_problem`)."""
        return self.spring_problem(a, b, pb, fixed_ends) is None

    # ------------------------------------------------------------ mutation
    def add_mass(self, q: NDArray, m: float) -> int:
        if self.n == self.cap:
            self.cap *= 2
            grown = np.zeros((self.cap, 2))
            grown[: self.n] = self.pos[: self.n]
            self.pos = grown
        self.pos[self.n] = q
        self.kinds.append(FREE)
        self.m.append(m)
        self.adj.append([])
        self.n += 1
        return self.n - 1

    def add_spring(self, a: int, b: int) -> None:
        s = len(self.springs)
        if s == len(self.ends):
            self.ends = np.concatenate([self.ends, np.zeros_like(self.ends)])
        self.ends[s, :2] = self.pos[a]
        self.ends[s, 2:] = self.pos[b]
        self.springs.append((a, b))
        self.pairs.add((min(a, b), max(a, b)))
        self.adj[a].append(b)
        self.adj[b].append(a)


def _effective(op: Any, mod: ModuleLike, index: int) -> dict[str, Any]:
    """The instruction's parameters with the module's parameters applied, validated."""
    vals = {name: getattr(op, name, None) for name in type(op).PARAMS}
    for name, value in zip(op.param_order(), mod.params, strict=False):
        vals[name] = float(value)
    if not all(v is None or math.isfinite(v) or (k == "r2" and v > 0) for k, v in vals.items()):
        raise GrowthError(f"word module {index} {_module_text(mod)}: parameters must be finite")
    where = f"word module {index} {_module_text(mod)}"
    if "r1" in vals:
        if vals["r1"] < 0 or vals["r2"] <= 0 or vals["r2"] < vals["r1"]:
            raise GrowthError(
                f"{where}: needs 0 <= r1 <= r2 and r2 > 0, got r1 = {vals['r1']:g}, "
                f"r2 = {vals['r2']:g}"
            )
    if "spread_deg" in vals and not 0 < vals["spread_deg"] <= 360:
        raise GrowthError(f"{where}: spread_deg must lie in (0, 360], got {vals['spread_deg']:g}")
    if vals.get("m") is not None and vals["m"] <= 0:
        raise GrowthError(f"{where}: m must be > 0, got {vals['m']:g}")
    if vals.get("jitter_deg", 0.0) < 0:
        raise GrowthError(f"{where}: jitter_deg must be >= 0")
    if "index" in vals and vals["index"] is not None:
        idx = vals["index"]
        if idx < 0 or idx != int(idx):
            raise GrowthError(f"{where}: a jump index must be an integer >= 0, got {idx:g}")
    return vals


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
    rng = seeds.generator(seed, "growth.place")
    param_rng = seeds.generator(seed, "growth.params")
    b = _Builder(arm, growth)
    n_inputs, n_anchors = len(arm.inputs), len(arm.anchors)

    # the start
    if isinstance(growth.start, str):
        kind, _, idx = growth.start.partition(":")
        start_mass = int(idx) + (n_inputs if kind == "anchor" else 0)
        start_pos = b.pos[start_mass].copy()
    else:
        start_pos = np.asarray(growth.start, dtype=np.float64)
        d = b.pos[: b.n] - start_pos
        start_mass = int(np.argmin(np.hypot(d[:, 0], d[:, 1])))
    st = _State(start_pos.copy(), math.radians(growth.heading_deg), start_mass)
    if trace is not None:
        trace.start(b)
    next_counter = {
        "input": (start_mass + 1) if start_mass < n_inputs else 0,
        "anchor": (start_mass - n_inputs + 1) if start_mass >= n_inputs else 0,
    }
    stack: list[_State] = []
    skipped = {"mass": 0, "spring": 0}
    attempted = {"mass": 0, "spring": 0}
    empty_pops = 0
    fallbacks = 0
    ignored = 0
    lo_len, hi_len = growth.constraints.spring_length

    modules: Sequence[ModuleLike] = list(word)
    for index, mod in enumerate(modules):
        op = growth.symbols.get(mod.name)
        if op is None:
            if growth.unmapped == "ignore":
                ignored += 1
                if trace is not None:
                    trace.event(index, mod, "unmapped", st, st, b, None)
                continue
            raise GrowthError(
                f"growth.symbols: symbol {mod.name!r} (word module {index}) has no instruction; "
                'map it (e.g. {op = "noop"}) or set growth.unmapped = "ignore"'
            )
        kind = op.op
        before = st
        problem: str | None = None
        ring: tuple[float, float] | None = None
        if kind == "push":
            stack.append(_State(st.pos.copy(), st.heading, st.current))
        elif kind == "pop":
            if stack:
                st = stack.pop()
            else:
                empty_pops += 1
                problem = "pop on an empty stack"
        elif kind == "noop":
            pass
        else:
            v = _effective(op, mod, index)
            st = _State(st.pos, st.heading, st.current)
            if kind == "mass":
                attempted["mass"] += 1
                r1, r2 = v["r1"], v["r2"]
                ring = (r1, r2)
                spread = math.radians(v["spread_deg"])
                reasons: dict[str, int] = {}
                for _ in range(growth.max_tries):
                    u = rng.random(2)
                    r = float(ring_radius(u[0], r1, r2))
                    phi = st.heading + (u[1] - 0.5) * spread
                    q = st.pos + r * np.array([math.cos(phi), math.sin(phi)])
                    why = b.mass_problem(q)
                    if why is None and op.link:
                        why = b.spring_problem(st.current, b.n, q)
                    if why is None:
                        new = b.add_mass(q, growth.mass if v["m"] is None else v["m"])
                        if op.link:
                            b.add_spring(st.current, new)
                        st.current = new
                        if op.follow:
                            st.pos, st.heading = q, phi
                        break
                    reasons[why] = reasons.get(why, 0) + 1
                else:
                    skipped["mass"] += 1
                    problem = f"no placement in {growth.max_tries} tries: " + _tally(reasons)
            elif kind == "spring":
                attempted["spring"] += 1
                if op.to is not None:
                    other = _jump_target(
                        op.to, None, mod, index, n_inputs, n_anchors, next_counter, start_mass
                    )
                    problem = b.spring_problem(st.current, other, fixed_ends=op.fixed_ends)
                    if problem is None:
                        b.add_spring(st.current, other)
                    else:
                        problem = f"spring to {op.to} refused: {problem}"
                else:
                    ring = (v["r1"], v["r2"])
                    problem = _spring(b, st, op.mode, v["r1"], v["r2"], rng, op.fixed_ends)
                if problem is not None and op.fallback == "nearest":
                    if _spring(b, st, "nearest", 0.0, math.inf, rng, op.fixed_ends) is None:
                        fallbacks += 1
                        problem = None
                if problem is not None:
                    skipped["spring"] += 1
            elif kind == "move":
                st.pos = st.pos + v["distance"] * np.array(
                    [math.cos(st.heading), math.sin(st.heading)]
                )
            elif kind == "turn":
                jitter = v["jitter_deg"]
                extra = rng.uniform(-jitter, jitter) if jitter > 0 else 0.0
                st.heading += math.radians(v["angle_deg"] + extra)
            elif kind == "jump":
                st.current = _jump_target(
                    op.target,
                    v.get("index"),
                    mod,
                    index,
                    n_inputs,
                    n_anchors,
                    next_counter,
                    start_mass,
                )
                st.pos = b.pos[st.current].copy()
        if trace is not None:
            trace.event(index, mod, kind, before, st, b, ring, problem)

    if attempted["mass"] and skipped["mass"] == attempted["mass"]:
        c = growth.constraints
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
            "fallbacks": int(fallbacks),
            "empty_pops": empty_pops,
            "ignored": ignored,
            "word_length": len(modules),
        },
        trace,
    )
    if trace is not None:
        trace.finish(b, network)
    return network


def _jump_target(
    target: str,
    index: float | None,
    mod: ModuleLike,
    i: int,
    n_inputs: int,
    n_anchors: int,
    counter: dict[str, int],
    start_mass: int,
) -> int:
    if target == "start":
        return start_mass
    if target.startswith("next_"):
        kind = target[5:]
        count = n_inputs if kind == "input" else n_anchors
        k = counter[kind] % count
        counter[kind] = k + 1
    else:
        kind, _, idx = target.partition(":")
        count = n_inputs if kind == "input" else n_anchors
        k = int(idx)
    if index is not None:
        k = int(index)
        if k >= count:
            raise GrowthError(
                f"word module {i} {_module_text(mod)}: there is no {kind} {k} (the arm has {count})"
            )
    return k + (n_inputs if kind == "anchor" else 0)


def _spring(
    b: _Builder,
    st: _State,
    mode: str,
    r1: float,
    r2: float,
    rng: np.random.Generator,
    fixed_ends: bool = False,
) -> str | None:
    """One spring instruction; None when a spring was made, else why not."""
    pos = b.pos[: b.n]
    reasons: dict[str, int] = {}
    if mode in ("current", "nearest"):
        c = st.current
        d = np.hypot(pos[:, 0] - pos[c, 0], pos[:, 1] - pos[c, 1])
        cand = np.flatnonzero((d >= r1) & (d <= r2))
        cand = cand[cand != c]
        if cand.size == 0:
            return f"no mass {r1:g}..{r2:g} from the current mass"
        order = (
            rng.permutation(len(cand)) if mode == "current" else np.argsort(d[cand], kind="stable")
        )
        for j in cand[order]:
            why = b.spring_problem(c, int(j), fixed_ends=fixed_ends)
            if why is None:
                b.add_spring(c, int(j))
                return None
            reasons[why] = reasons.get(why, 0) + 1
        return f"{cand.size} candidate(s), all refused: " + _tally(reasons)
    # "ring": two masses whose distances from the interpreter lie in r1..r2
    d = np.hypot(pos[:, 0] - st.pos[0], pos[:, 1] - st.pos[1])
    cand = np.flatnonzero((d >= r1) & (d <= r2))
    k = len(cand)
    if k < 2:
        return f"{k} mass(es) in the ring {r1:g}..{r2:g} around the interpreter (needs 2)"
    iu, ju = np.triu_indices(k, 1)
    for p in rng.permutation(len(iu)):
        a, c = int(cand[iu[p]]), int(cand[ju[p]])
        why = b.spring_problem(a, c, fixed_ends=fixed_ends)
        if why is None:
            b.add_spring(a, c)
            return None
        reasons[why] = reasons.get(why, 0) + 1
    return f"{len(iu)} pair(s) in the ring, all refused: " + _tally(reasons)


def _tally(reasons: dict[str, int]) -> str:
    """``reason ×count`` items, most frequent first."""
    items = sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0]))
    return ", ".join(f"{why} ×{n}" for why, n in items)


def _finish(
    b: _Builder,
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
    return pack_network(
        arm, pos, np.array(b.kinds, dtype=np.int8)[keep], np.array(b.m)[keep], sp, params, meta
    )


def pack_network(
    arm: ArmSection,
    positions: NDArray[np.float64],
    kinds: NDArray[np.int8],
    masses: NDArray[np.float64],
    springs: NDArray[np.int64],
    params: dict[str, NDArray[np.float64]],
    meta: dict[str, Any],
) -> Network:
    """The Network of grown or random masses on ``arm``: the first ``len(arm.inputs)`` masses
    are its inputs (attached as the table says), rest lengths are the lengths at creation.

    Shapes: positions (n, 2), kinds and masses (n,), springs (s, 2); params k1, k3, d1, d3 (s,).
    """
    n = len(positions)
    n_in = len(arm.inputs)
    if n_in != int(np.count_nonzero(kinds == INPUT)) or np.any(kinds[:n_in] != INPUT):
        raise AssertionError("the inputs must be the first masses")
    segment = np.full(n, -1)
    at = np.zeros(n)
    offset = np.zeros(n)
    for i, spec in enumerate(arm.inputs):
        segment[i], at[i], offset[i] = spec.segment, spec.at, spec.offset
    d = positions[springs[:, 1]] - positions[springs[:, 0]]
    return Network(
        positions=positions,
        masses=masses,
        kinds=kinds,
        springs=springs,
        rest_length=np.hypot(d[:, 0], d[:, 1]),
        segment=segment,
        at=at,
        offset=offset,
        arm=arm.geometry(),
        meta=meta,
        **params,
    )
