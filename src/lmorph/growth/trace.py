"""A growth, instruction by instruction: what the interpreter did with each module of the word.

:func:`grow_traced` grows exactly the network :func:`lmorph.growth.grow` grows (same random
draws) and also returns a :class:`GrowthTrace`: one :class:`GrowthEvent` per module, with the
interpreter's position and heading before and after, the ring it searched, what it made and,
for an instruction that made nothing, why. Masses and springs are numbered in creation order
(*builder* indices: the arm's inputs, then its anchors, then free masses as they appear); the
finished network prunes masses that never got attached, so :attr:`GrowthTrace.network_index`
maps builder masses to network rows (-1: pruned). The studio animates a growth from this.

>>> from lmorph.growth import grow_traced, load_growth_file  # doctest: +SKIP
>>> trace = grow_traced(word, arm, growth, seed=7)  # doctest: +SKIP
>>> trace.events[3].skipped  # doctest: +SKIP
'no placement in 100 tries: outside the region ×61, length outside spring_length ×39'
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from lmorph.growth.config import ArmSection, GrowthSection
    from lmorph.growth.interpreter import Builder, ModuleLike, State
    from lmorph.network import Network


@dataclass(frozen=True)
class GrowthEvent:
    """What one module of the word did.

    Attributes:
        index: the module's position in the word.
        module: the module as text, e.g. ``"a"`` or ``"a(2.0, 5.0)"``.
        op: its instruction (``mass``, ``spring``, ``move``, ``turn``, ``jump``, ``push``,
            ``pop``, ``noop``) or ``"unmapped"`` (a symbol without one, ignored).
        before, after: the interpreter's position (x, y) before and after, length units.
        heading_before, heading_after: its heading, degrees from +x.
        current: the current mass after the instruction (builder index).
        ring: (r1, r2) of a mass or ring/current/nearest spring instruction, else None; the
            ring lies around ``before`` (a mass, a ``ring`` spring) or around the current mass
            before the instruction (``current``/``nearest`` springs).
        new_mass: builder index of the mass it created, or None.
        new_springs: the springs it created as builder-index pairs (a, b).
        skipped: why an instruction that should have made something made nothing (or a pop on
            an empty stack); None otherwise.
    """

    index: int
    module: str
    op: str
    before: tuple[float, float]
    after: tuple[float, float]
    heading_before: float
    heading_after: float
    current: int
    ring: tuple[float, float] | None
    new_mass: int | None
    new_springs: tuple[tuple[int, int], ...]
    skipped: str | None

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of the fields."""
        return {
            "index": self.index,
            "module": self.module,
            "op": self.op,
            "before": list(self.before),
            "after": list(self.after),
            "heading_before": self.heading_before,
            "heading_after": self.heading_after,
            "current": self.current,
            "ring": None if self.ring is None else [_num(v) for v in self.ring],
            "new_mass": self.new_mass,
            "new_springs": [list(p) for p in self.new_springs],
            "skipped": self.skipped,
        }


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


@dataclass(frozen=True, eq=False)
class GrowthTrace:
    """A traced growth: the events, every mass and spring as built, and the finished network.

    Attributes:
        events: one :class:`GrowthEvent` per module of the word.
        positions: (builder masses, 2) positions of every mass as built.
        kinds: (builder masses,) int8 kinds (``lmorph.network.FREE``, ``INPUT``, ``ANCHOR``).
        springs: (builder springs, 2) builder-index pairs in creation order.
        network_index: (builder masses,) the mass's row in ``network``, -1 when pruned.
        spring_index: (builder springs,) the spring's row in ``network``, -1 when pruned.
        network: the finished network (what :func:`lmorph.growth.grow` returns).
    """

    events: tuple[GrowthEvent, ...]
    positions: NDArray[np.float64]
    kinds: NDArray[np.int8]
    springs: NDArray[np.int64]
    network_index: NDArray[np.int64]
    spring_index: NDArray[np.int64]
    network: Network

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict; the network as its ``lmorph.network`` JSON."""
        return {
            "events": [e.to_json() for e in self.events],
            "positions": self.positions.tolist(),
            "kinds": self.kinds.tolist(),
            "springs": self.springs.tolist(),
            "network_index": self.network_index.tolist(),
            "spring_index": self.spring_index.tolist(),
            "network": self.network.to_json(),
        }


@dataclass
class Recorder:
    """Collects events while the interpreter runs (used by :func:`lmorph.growth.grow`)."""

    events: list[GrowthEvent] = field(default_factory=list)
    keep: NDArray[np.bool_] | None = None
    result: GrowthTrace | None = None
    _masses: int = 0
    _springs: int = 0

    def start(self, b: Builder) -> None:
        self._masses, self._springs = b.n, len(b.springs)

    def event(
        self,
        index: int,
        mod: ModuleLike,
        op: str,
        before: State,
        after: State,
        b: Builder,
        ring: tuple[float, float] | None,
        skipped: str | None = None,
    ) -> None:
        from lmorph.growth.interpreter import module_text

        new_mass = self._masses if b.n > self._masses else None
        new_springs = tuple((int(a), int(c)) for a, c in b.springs[self._springs :])
        self._masses, self._springs = b.n, len(b.springs)
        self.events.append(
            GrowthEvent(
                index=index,
                module=module_text(mod),
                op=op,
                before=(float(before.pos[0]), float(before.pos[1])),
                after=(float(after.pos[0]), float(after.pos[1])),
                heading_before=math.degrees(before.heading),
                heading_after=math.degrees(after.heading),
                current=int(after.current),
                ring=ring,
                new_mass=new_mass,
                new_springs=new_springs,
                skipped=skipped,
            )
        )

    def finish(self, b: Builder, network: Network) -> None:
        """Store the :class:`GrowthTrace` in :attr:`result`."""
        keep = np.ones(b.n, dtype=bool) if self.keep is None else self.keep
        net_index = np.where(keep, np.cumsum(keep) - 1, -1).astype(np.int64)
        springs = np.asarray(b.springs, dtype=np.int64).reshape(-1, 2)
        kept = keep[springs[:, 0]] & keep[springs[:, 1]] if len(springs) else np.zeros(0, bool)
        spring_index = np.where(kept, np.cumsum(kept) - 1, -1).astype(np.int64)
        out = GrowthTrace(
            events=tuple(self.events),
            positions=b.pos[: b.n].copy(),
            kinds=np.array(b.kinds, dtype=np.int8),
            springs=springs,
            network_index=net_index,
            spring_index=spring_index,
            network=network,
        )
        for a in (out.positions, out.kinds, out.springs, out.network_index, out.spring_index):
            a.setflags(write=False)
        self.result = out


def grow_traced(
    word: Iterable[ModuleLike],
    arm: ArmSection,
    growth: GrowthSection,
    seed: int | np.random.SeedSequence | None = None,
    *,
    source: str | None = None,
) -> GrowthTrace:
    """:func:`lmorph.growth.grow`, recording every instruction (see the module docstring).

    ``trace.network`` equals ``grow(word, arm, growth, seed)`` bit for bit; errors are the same.
    """
    from lmorph.growth.interpreter import grow

    recorder = Recorder()
    grow(word, arm, growth, seed, source=source, trace=recorder)
    if recorder.result is None:  # pragma: no cover (grow always finishes the recorder)
        raise RuntimeError("the growth did not finish its trace")
    return recorder.result
