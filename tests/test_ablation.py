"""Ablations (passive tail, tethers) and size matching to the participating part of a network.

Checked against independent truth: networkx for attachment and groups, hand-made shares for the
passive tail, the sub-network's springs against the original's endpoints, and a study whose
rows' sizes are those the functions give.
"""

from __future__ import annotations

import json

import networkx as nx
import numpy as np
import pytest

from lmorph.config import build_experiment, default_table, merge
from lmorph.growth import grow_network
from lmorph.network import FREE, Network
from lmorph.study.ablation import (
    ablate,
    mass_weights,
    participating,
    participating_part,
    readout_shares,
    subnetwork,
    without_tethers,
)

SHORT = {
    "perturbation": [],
    "trajectory": {"period": 4.0, "radius": 2.0},
    "learning": {"cycles": 1.0},
    "exploitation": {"free_cycles": 1.0},
}


def _experiment(seed: int):
    table = merge(default_table(), SHORT)
    table.pop("seed", None)
    return build_experiment(table, seed=seed)


def _attached(net: Network) -> bool:
    fixed = set(np.flatnonzero(net.kinds != FREE).tolist())
    return all(c & fixed for c in nx.connected_components(net.to_networkx()))


def _edges(net: Network) -> set[tuple[tuple[float, float], tuple[float, float]]]:
    p = net.positions
    return {tuple(sorted((tuple(p[a]), tuple(p[b])))) for a, b in net.springs}  # type: ignore[misc]


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_without_tethers_keeps_one_shortest_tether_per_free_group(seed: int) -> None:
    net = grow_network(_experiment(seed))
    keep = without_tethers(net)
    out = subnetwork(net, np.ones(net.n_masses, dtype=bool), keep)
    fixed = net.kinds != FREE
    a, b = net.springs.T
    tether = fixed[a] ^ fixed[b]
    assert keep[~tether].all()  # every free-free spring stays
    # groups of free masses over free-free springs (networkx), one tether each: the shortest
    g = nx.Graph()
    g.add_nodes_from(np.flatnonzero(~fixed).tolist())
    g.add_edges_from(net.springs[~tether].tolist())
    groups = [c for c in nx.connected_components(g)]
    kept = np.flatnonzero(keep & tether)
    assert len(kept) == sum(
        1 for c in groups if any(int(a[j]) in c or int(b[j]) in c for j in np.flatnonzero(tether))
    )
    for c in groups:
        mine = [j for j in np.flatnonzero(tether) if int(a[j]) in c or int(b[j]) in c]
        if mine:
            shortest = min(mine, key=lambda j: net.rest_length[j])
            assert keep[shortest] and sum(keep[j] for j in mine) == 1
    assert _attached(out) and out.n_masses == net.n_masses
    assert _edges(out) <= _edges(net)


def test_subnetwork_reindexes_springs_to_the_same_masses() -> None:
    net = grow_network(_experiment(5))
    rng = np.random.default_rng(0)
    masses = (net.kinds != FREE) | (rng.random(net.n_masses) < 0.6)
    springs = rng.random(net.n_springs) < 0.8
    out = subnetwork(net, masses, springs)
    assert out.n_masses == int(masses.sum())
    want = {
        e
        for j, e in enumerate(net.springs)
        if springs[j] and masses[e[0]] and masses[e[1]]
        for e in [tuple(e)]
    }
    assert out.n_springs == len(want)
    assert _edges(out) == {
        tuple(sorted((tuple(net.positions[a]), tuple(net.positions[b])))) for a, b in want
    }


def test_the_passive_tail_is_the_masses_below_the_share_and_what_hangs_from_them() -> None:
    net = grow_network(_experiment(6))
    free = np.flatnonzero(net.kinds == FREE)
    # every spring carries an equal share except those of one free mass, which carry none
    quiet = int(free[-1])
    touches = (net.springs[:, 0] == quiet) | (net.springs[:, 1] == quiet)
    shares = np.where(touches, 0.0, 1.0)
    shares /= shares.sum()
    assert mass_weights(net, shares)[quiet] == 0.0
    m, s = participating(net, shares)
    assert not m[quiet]
    # what is left is attached, and everything attached after removing the quiet mass stays
    sub = subnetwork(net, m, s)
    assert _attached(sub)
    g = net.to_networkx()
    g.remove_node(quiet)
    fixed = set(np.flatnonzero(net.kinds != FREE).tolist())
    reach = {n for c in nx.connected_components(g) if c & fixed for n in c}
    assert set(np.flatnonzero(m).tolist()) == reach
    # no readout (a failed training run): all of it takes part
    m_all, s_all = participating(net, None)
    assert m_all.all() and s_all.all()


def test_a_study_of_an_ablation_with_participating_partners(tmp_path) -> None:
    # a variant with ablation = passive_tail and uniform partners matched to the
    # participating part: each row's size is what the functions give
    from lmorph.study import make_executor, run_study
    from lmorph.study.config import build_study
    from lmorph.study.runner import network_seeds

    table = {
        "study": {"networks": 1, "seed": 4, "families": ["grown", "uniform"]},
        "experiment": SHORT,
        "random": {"match": "participating"},
        "variant": [{"name": "tail", "ablation": "passive_tail"}],
    }
    study = build_study(table, "ablations.toml")
    assert study.ablations == {"tail": "passive_tail"}
    plain = build_study({**table, "variant": [{"name": "tail"}]}, "x")
    assert study.fingerprint != plain.fingerprint and not plain.ablations
    with make_executor(1) as (serial, _):
        run_study(study, tmp_path / "s", executor=serial, progress=False, report=False)
    rows = {
        r["family"]: r
        for r in map(json.loads, (tmp_path / "s" / "results.jsonl").read_text().splitlines())
    }
    exp = build_experiment(study.variants["tail"], seed=network_seeds(4, 1)[0])
    net = grow_network(exp)
    shares = readout_shares(net, exp)
    assert shares is not None and shares.shape == (net.n_springs,)
    assert np.all(shares >= 0) and shares.sum() == pytest.approx(1.0, rel=1e-12)
    m, s = participating(net, shares)
    ablated = ablate(net, exp, "passive_tail")
    assert (ablated.n_masses, ablated.n_springs) == (int(m.sum()), int(s.sum()))
    assert ablated.meta["ablation"] == "passive_tail"
    assert (rows["grown"]["masses"], rows["grown"]["springs"]) == (int(m.sum()), int(s.sum()))
    part = participating_part(ablated, exp)
    assert (rows["uniform"]["masses"], rows["uniform"]["springs"]) == (
        part.n_masses,
        part.n_springs,
    )
    assert all(r["error"] is None for r in rows.values())
