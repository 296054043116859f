"""Random streams: one convention for every random draw of lmorph.

A *seed* is an integer >= 0 or a :class:`numpy.random.SeedSequence`. Every consumer of randomness
draws from its own named stream of that seed::

    SeedSequence(entropy=seed, spawn_key=(*seed's spawn key, code(name), *index))

where ``code(name)`` is the CRC-32 of the stream's name (:data:`STREAMS` lists them all) and
``index`` are optional integers (a derivation step, a network's position in a population). A
stream is a pure function of (seed, name, index): nothing is spawned statefully, so adding a
consumer, or drawing more from one stream, never shifts another stream's numbers.

Seeds handed on as integers (a study's per-network seeds, an evolution's per-genome seeds) are
:func:`child_seed` values: 63 bits of the child stream, full width for TOML files (signed 64-bit
integers) and far from collisions (1e6 seeds collide with probability ~5e-8).

>>> import numpy as np
>>> a = generator(7, "growth.place").random()
>>> a == generator(7, "growth.place").random() != generator(7, "growth.params").random()
True
"""

from __future__ import annotations

import zlib

import numpy as np

from lmorph.errors import ConfigError

Seed = int | np.random.SeedSequence

#: Every stream name, with what draws from it.
STREAMS: dict[str, str] = {
    "derive.choice": "stochastic rule choices of one derivation step (index: the step)",
    "derive.draws": "uniform()/normal() in guards and successors of one step (index: the step)",
    "growth.place": "mass placement, ring choices and turn jitter of the growth interpreter",
    "growth.params": "spring parameters (k1, k3, d1, d3) of a grown network",
    "baseline.place": "free-mass placement of a random baseline network",
    "baseline.springs": "spring choice of a random baseline network",
    "baseline.params": "spring parameters of a random baseline network",
    "control.noise": "white noise on the recorded training lengths",
    "control.drive": "smooth deviations of the training drive (teacher-forcing noise)",
    "control.sensor": "run-time sensor noise of the exploitation run",
    "physics.sensor": "the kernel's counter-based sensor noise (index: network in a batch)",
    "study.network": "per-network seeds of a study (index: the network)",
    "study.delaunay": "placement seed of a network's Delaunay partner",
    "study.uniform": "placement seed of a network's uniform partner",
    "study.inputs": "reservoir-benchmark input masses and weights",
    "study.springs": "a benchmark's own spring parameters (index: the benchmark)",
    "evolve.search": "an evolution's operators and selection (index: the generation)",
    "evolve.genome": "network seeds of an evolution's generations (index: generation, network)",
    "evolve.holdout": "held-out network seeds of an evolution's answer",
    "evolve.final": "network seeds of an evolution's final round (index: the network)",
    "evolve.repeat": "the seed of an evolution's independent search (index: the repeat)",
}

_CODES: dict[str, int] = {name: zlib.crc32(name.encode("ascii")) for name in STREAMS}
MAX_SEED = 2**63 - 1


def _check(seed: Seed) -> tuple[int | list[int], tuple[int, ...]]:
    if isinstance(seed, np.random.SeedSequence):
        return seed.entropy, tuple(seed.spawn_key)  # type: ignore[return-value]
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"a seed must be an integer >= 0 or a SeedSequence, got {seed!r}")
    return int(seed), ()


def sequence(seed: Seed, name: str, *index: int) -> np.random.SeedSequence:
    """The :class:`~numpy.random.SeedSequence` of stream ``name`` (a key of :data:`STREAMS`)."""
    code = _CODES.get(name)
    if code is None:
        raise KeyError(f"unknown random stream {name!r} (known: {', '.join(STREAMS)})")
    entropy, base = _check(seed)
    if any(int(i) < 0 for i in index):
        raise ValueError(f"stream indices must be >= 0, got {index}")
    return np.random.SeedSequence(entropy, spawn_key=(*base, code, *(int(i) for i in index)))


def generator(seed: Seed, name: str, *index: int) -> np.random.Generator:
    """A fresh :class:`~numpy.random.Generator` (PCG64) on stream ``name``."""
    return np.random.Generator(np.random.PCG64(sequence(seed, name, *index)))


def key64(seed: Seed, name: str, *index: int) -> np.uint64:
    """A 64-bit key of stream ``name``, for counter-based generators (the physics kernel)."""
    return np.uint64(sequence(seed, name, *index).generate_state(1, dtype=np.uint64)[0])


def child_seed(seed: Seed, name: str, *index: int) -> int:
    """An integer seed in [0, 2**63) drawn from stream ``name``: a seed to hand on."""
    return int(key64(seed, name, *index)) & MAX_SEED
