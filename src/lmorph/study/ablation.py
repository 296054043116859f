"""Ablations of a network, and the part of it that takes part in the readout (docs/study.md).

**Readout shares.** The experiment's readout is fitted on the network (its closed-loop training
run, :func:`lmorph.control.pipeline.train_readout`: the same fit as the control run's). Spring
j's *share* is its term's size in the readout's output,

    c_j = ‖W[:, j]‖₂ · std(l_j)        s_j = c_j / Σ_k c_k,

with W the (2, springs) readout weights and std(l_j) the standard deviation of spring j's
length over the rows the fit used (the training run after the approach and the washout). A
mass's readout weight is the sum of its springs' shares.

**The passive tail** of a network: its free masses whose readout weight is below
:data:`PASSIVE_SHARE` (they and their springs carry less than 1 % of the readout), and every
free mass that is left without a path to an input or anchor once those are removed. The
**participating** part is the rest: every input and anchor, the other free masses, the
springs between two of them. A network whose training run fails has no passive tail (all of it
takes part).

**Ablations** (``[[variant]] ablation``): ``"passive_tail"``, the network without its passive
tail; ``"tethers"``, the network without its tethers (springs between a free mass and an input
or anchor) except, for each connected group of free masses (joined by free–free springs), its
shortest tether, so that every free mass stays attached to the arm or the world.

**Size matching** (``[random] match = "participating"``): a random partner matched to the
participating part of its grown network (its masses and springs, their bounding box) instead
of the whole network.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from lmorph.network import FREE, Network, reachable

if TYPE_CHECKING:
    from lmorph.config import Experiment

Ablation = Literal["passive_tail", "tethers"]
ABLATIONS: tuple[Ablation, ...] = ("passive_tail", "tethers")
#: a free mass carrying less than this share of the readout is passive
PASSIVE_SHARE = 0.01


def readout_shares(network: Network, experiment: Experiment) -> NDArray[np.float64] | None:
    """Each spring's share of the readout (module docstring), shape (springs,), summing to 1;
    None when the training run cannot be made or every share is 0."""
    from lmorph.control.pipeline import train_readout
    from lmorph.errors import LmorphError

    try:
        fit, lengths = train_readout(
            network,
            experiment.control,
            experiment.physics,
            experiment.config.seed,
            trajectory=experiment.trajectory(),
        )
    except LmorphError:
        return None
    rows = np.asarray(lengths)[experiment.control.learning.washout :]
    if rows.shape[0] < 2:
        return None
    c = np.linalg.norm(np.asarray(fit.weights), axis=0) * rows.std(axis=0)
    total = float(c.sum())
    if not (np.isfinite(total) and total > 0):
        return None
    return c / total


def mass_weights(network: Network, shares: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each mass's readout weight: the sum of its springs' shares, shape (masses,)."""
    w = np.zeros(network.n_masses)
    np.add.at(w, network.springs[:, 0], shares)
    np.add.at(w, network.springs[:, 1], shares)
    return w


def _attached(network: Network, keep: NDArray[np.bool_], springs: NDArray[np.bool_]) -> NDArray:
    """``keep`` less the free masses without a path (over ``springs``) to a fixed mass."""
    pairs = network.springs[np.flatnonzero(springs)]
    pairs = pairs[keep[pairs[:, 0]] & keep[pairs[:, 1]]]
    return keep & reachable(network.n_masses, pairs, (network.kinds != FREE) & keep)


def participating(
    network: Network, shares: NDArray[np.float64] | None
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """The participating masses (masses,) and springs (springs,) of ``network`` (module
    docstring) given its readout ``shares`` (None: all of it takes part)."""
    every = np.ones(network.n_springs, dtype=bool)
    if shares is None:
        return np.ones(network.n_masses, dtype=bool), every
    keep = (network.kinds != FREE) | (mass_weights(network, shares) >= PASSIVE_SHARE)
    keep = _attached(network, keep, every)
    sp = keep[network.springs[:, 0]] & keep[network.springs[:, 1]]
    return keep, sp


def without_tethers(network: Network) -> NDArray[np.bool_]:
    """The springs (springs,) kept by the ``"tethers"`` ablation (module docstring)."""
    fixed = network.kinds != FREE
    a, b = network.springs[:, 0], network.springs[:, 1]
    tether = fixed[a] ^ fixed[b]
    keep = ~tether
    # groups of free masses joined by free-free springs (union-find)
    parent = list(range(network.n_masses))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for j in np.flatnonzero(~fixed[a] & ~fixed[b]):
        parent[root(int(a[j]))] = root(int(b[j]))
    best: dict[int, int] = {}
    for j in np.flatnonzero(tether):
        free = int(b[j]) if fixed[a[j]] else int(a[j])
        g = root(free)
        if g not in best or network.rest_length[j] < network.rest_length[best[g]]:
            best[g] = int(j)
    keep[list(best.values())] = True
    return keep


def subnetwork(network: Network, masses: NDArray[np.bool_], springs: NDArray[np.bool_]) -> Network:
    """The network of the chosen masses (masses,) and springs (springs,): springs with an end
    left out are left out too; masses keep their order, springs are re-indexed."""
    springs = springs & masses[network.springs[:, 0]] & masses[network.springs[:, 1]]
    index = np.cumsum(masses) - 1
    per_mass = {
        name: np.asarray(getattr(network, name))[masses]
        for name in ("positions", "masses", "kinds", "segment", "at", "offset", "velocities", "ids")
    }
    per_spring = {
        name: np.asarray(getattr(network, name))[springs]
        for name in ("rest_length", "k1", "k3", "d1", "d3")
    }
    return network.replace(springs=index[network.springs[springs]], **per_mass, **per_spring)


def ablate(network: Network, experiment: Experiment, ablation: Ablation) -> Network:
    """``network`` with ``ablation`` applied (module docstring); the readout shares of the
    passive tail come from ``experiment``'s training run on ``network``."""
    if ablation == "passive_tail":
        m, s = participating(network, readout_shares(network, experiment))
    elif ablation == "tethers":
        m, s = np.ones(network.n_masses, dtype=bool), without_tethers(network)
    else:
        raise ValueError(f"unknown ablation {ablation!r} (one of {', '.join(ABLATIONS)})")
    out = subnetwork(network, m, s)
    return out.replace(meta={**dict(network.meta), "ablation": ablation})


def participating_part(network: Network, experiment: Experiment) -> Network:
    """The participating part of ``network`` (what ``[random] match = "participating"``
    matches a random partner to)."""
    m, s = participating(network, readout_shares(network, experiment))
    return subnetwork(network, m, s)
