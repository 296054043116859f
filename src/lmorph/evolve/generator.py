"""The random generators' own parameters as a genome (the baseline that a grammar must beat).

A :class:`GeneratorGenome` is a random family (Delaunay or uniform) with its spring-parameter
ranges (inside :data:`lmorph.evolve.genome.HAUSER_BOUNDS`) and the box its free masses go into.
Its networks are size-matched to the base experiment's grown network (the paper's 19 masses and
43 springs by default), exactly like a study's random families; :meth:`random_section` is the
study file's ``[random]`` table that makes them. Tuning these numbers with the same budget as a
grammar search tells whether a grammar's win is the grammar's, or only longer springs and a
better-placed cloud of masses.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from lmorph.evolve.genome import HAUSER_BOUNDS, SPRING_FIELDS
from lmorph.growth.config import BoxRegion, SpringRanges
from lmorph.study.evaluate import RandomFamily, RandomSection

#: Bounds of the free masses' box: the default growth region (a disc of radius 25 around the
#: shoulder at (0, 1)) as a box.
REGION_BOUNDS = ((-25.0, -24.0), (25.0, 26.0))


@dataclass(frozen=True)
class GeneratorGenome:
    """A random family, its spring ranges and the box of its free masses.

    Attributes:
        family: ``"delaunay"`` or ``"uniform"``.
        springs: k1, k3, d1, d3 -> (lo, hi).
        region: (xmin, ymin, xmax, ymax), or None for the grown network's bounding box.
    """

    family: RandomFamily
    springs: tuple[tuple[str, tuple[float, float]], ...]
    region: tuple[float, float, float, float] | None = None
    _key: str = field(default="", compare=False, repr=False)

    def random_section(self) -> RandomSection:
        """The study's ``[random]`` table of this generator."""
        region = None
        if self.region is not None:
            x0, y0, x1, y1 = self.region
            region = BoxRegion(shape="box", min=(x0, y0), max=(x1, y1))
        return RandomSection(region=region, springs=SpringRanges(**{k: v for k, v in self.springs}))

    def tables(self, max_symbols: int = 0) -> dict[str, Any]:
        """No experiment tables change (the random family is made from ``[random]``)."""
        return {}

    def text(self) -> str:
        import tomli_w

        return tomli_w.dumps(
            {
                "study": {"families": ["grown", self.family]},
                "random": self.random_section().model_dump(mode="json", exclude_none=True),
            }
        )

    @property
    def key(self) -> str:
        if not self._key:
            digest = hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode())
            object.__setattr__(self, "_key", digest.hexdigest()[:12])
        return self._key

    def to_json(self) -> dict[str, Any]:
        return {
            "family": self.family,
            "springs": {k: list(v) for k, v in self.springs},
            "region": None if self.region is None else list(self.region),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> GeneratorGenome:
        region = data.get("region")
        return cls(
            family=cast(RandomFamily, str(data["family"])),  # as to_json wrote it
            springs=tuple((k, (float(v[0]), float(v[1]))) for k, v in data["springs"].items()),
            region=None if region is None else tuple(float(v) for v in region),  # type: ignore[arg-type]
        )


def generator_from_random(family: RandomFamily, table: Mapping[str, Any]) -> GeneratorGenome:
    """The generator of a study's ``[random]`` table (what ``best/genome.toml`` of a generator
    run holds): its spring ranges and box region; ranges it leaves out are the paper's."""
    section = RandomSection.model_validate(dict(table))
    springs = section.springs if section.springs is not None else SpringRanges()
    region = None
    if section.region is not None:
        if not isinstance(section.region, BoxRegion):
            raise ValueError("the region of a generator genome is a box")
        (x0, y0), (x1, y1) = section.region.min, section.region.max
        region = (float(x0), float(y0), float(x1), float(y1))
    return GeneratorGenome(
        family=family,
        springs=tuple((k, tuple(float(v) for v in getattr(springs, k))) for k in SPRING_FIELDS),  # type: ignore[misc]
        region=region,
    )


def default_generator(
    family: RandomFamily, springs: Mapping[str, Sequence[float]]
) -> GeneratorGenome:
    """The generator as a study makes it: the experiment's spring ranges, no region (the grown
    network's bounding box)."""
    return GeneratorGenome(
        family=family,
        springs=tuple((k, (float(springs[k][0]), float(springs[k][1]))) for k in SPRING_FIELDS),
    )


def generator_vector(
    g: GeneratorGenome, template_box: tuple[float, float, float, float]
) -> np.ndarray:
    """The 12 genes in [0, 1]: log10 spring range ends (8), then the box (4; the grown
    network's bounding box ``template_box`` when ``g.region`` is None)."""
    x = []
    springs = dict(g.springs)
    for name in SPRING_FIELDS:
        lo, hi = (math.log10(v) for v in HAUSER_BOUNDS[name])
        for v in springs[name]:
            x.append((math.log10(v) - lo) / (hi - lo))
    (bx0, by0), (bx1, by1) = REGION_BOUNDS
    x0, y0, x1, y1 = g.region if g.region is not None else template_box
    x += [(x0 - bx0) / (bx1 - bx0), (y0 - by0) / (by1 - by0)]
    x += [(x1 - bx0) / (bx1 - bx0), (y1 - by0) / (by1 - by0)]
    return np.clip(np.array(x), 0.0, 1.0)


def generator_from_vector(family: RandomFamily, x: ArrayLike) -> GeneratorGenome:
    """The genome of 12 genes in [0, 1] (clipped; ends sorted; the box at least 1 unit wide)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    springs = []
    for j, name in enumerate(SPRING_FIELDS):
        lo, hi = (math.log10(v) for v in HAUSER_BOUNDS[name])
        a, b = sorted(lo + x[2 * j : 2 * j + 2] * (hi - lo))
        springs.append((name, (round(float(10**a), 5), round(float(10**b), 5))))
    (bx0, by0), (bx1, by1) = REGION_BOUNDS
    xs = sorted(bx0 + x[[8, 10]] * (bx1 - bx0))
    ys = sorted(by0 + x[[9, 11]] * (by1 - by0))
    if xs[1] - xs[0] < 1.0:
        xs[1] = min(xs[0] + 1.0, bx1)
        xs[0] = xs[1] - 1.0
    if ys[1] - ys[0] < 1.0:
        ys[1] = min(ys[0] + 1.0, by1)
        ys[0] = ys[1] - 1.0
    region = tuple(round(float(v), 4) for v in (xs[0], ys[0], xs[1], ys[1]))
    return GeneratorGenome(family=family, springs=tuple(springs), region=region)  # type: ignore[arg-type]
