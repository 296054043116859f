"""The mixture generator (the rich random generator): its draws follow its parameters.

Properties over many seeds: free masses fall in their discs, in shares that match the weights
within binomial bounds; the share of tethers matches the tether probability within binomial
bounds; every network is attached and reproducible by seed; its genome maps to CMA-ES's unit box
and back, and to a study's ``[random]`` table and back.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from scipy import stats

from lmorph.baselines import Mixture, MixtureComponent, arm_point, random_network
from lmorph.errors import ConfigError, GrowthError
from lmorph.evolve.generator import (
    GeneratorSpace,
    generator_from_random,
    mixture_from_vector,
    mixture_points,
    mixture_vector,
)
from lmorph.growth.config import ArmSection, GrowthSection
from lmorph.network import FREE
from lmorph.study.evaluate import RandomSection

ARM = ArmSection()
GROWTH = GrowthSection()
#: two disjoint discs: around the forearm's tip and beside the first input
TWO = (
    MixtureComponent(at="tip", radius=2.5, weight=1.0),
    MixtureComponent(at="input:0", offset=(6.0, 0.0), radius=2.5, weight=3.0),
)
ALPHA = 1e-4  # two-sided level of each binomial bound


def _bounds(n: int, p: float) -> tuple[float, float]:
    lo, hi = stats.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], n, p)
    return float(lo), float(hi)


def test_arm_points_are_the_arm_at_its_initial_pose() -> None:
    # the paper's arm straight up from (0, 1): elbow (0, 11), tip (0, 21); inputs 0.1 of a
    # segment from each joint; the anchor (-6, 1)
    for at, want in [
        ("shoulder", (0, 1)),
        ("elbow", (0, 11)),
        ("tip", (0, 21)),
        ("input:0", (0, 2)),
        ("input:3", (0, 20)),
        ("anchor:0", (-6, 1)),
    ]:
        np.testing.assert_allclose(arm_point(ARM, at), want, atol=1e-12)
    with pytest.raises(GrowthError, match="the arm has 4 inputs"):
        arm_point(ARM, "input:4")


def test_free_masses_fall_in_their_discs_in_the_weights_shares() -> None:
    mix = Mixture.of(ARM, TWO)
    counts = np.zeros(2, dtype=int)
    for seed in range(60):
        net = random_network("uniform", ARM, GROWTH, seed, n_masses=19, n_springs=40, mixture=TWO)
        free = net.positions[net.kinds == FREE]
        d = np.hypot(*np.moveaxis(free[:, None, :] - mix.centers, -1, 0))
        inside = d <= mix.radii + 1e-9
        assert inside.any(axis=1).all() and not inside.all(axis=1).any()  # disjoint discs
        counts += inside.sum(axis=0)
    n = int(counts.sum())
    lo, hi = _bounds(n, 0.75)  # weights 1 and 3
    assert lo <= counts[1] <= hi, (counts, lo, hi)


def test_points_are_uniform_by_area_in_a_disc() -> None:
    # the fraction of masses within half the radius is a quarter (area), binomially
    one = (MixtureComponent(at="elbow", offset=(0.0, 2.0), radius=4.0),)
    centre = arm_point(ARM, "elbow") + np.array([0.0, 2.0])
    inner = total = 0
    for seed in range(40):
        net = random_network("delaunay", ARM, GROWTH, seed, n_masses=15, mixture=one)
        r = np.hypot(*(net.positions[net.kinds == FREE] - centre).T)
        assert np.all(r <= 4.0 + 1e-9)
        inner += int((r <= 2.0).sum())
        total += r.size
    lo, hi = _bounds(total, 0.25)
    # min_mass_distance 0.5 thins the inner disc a little: only the upper bound is exact
    assert inner <= hi and inner >= 0.8 * lo


@pytest.mark.parametrize("p", [0.0, 0.2, 0.6, 1.0])
def test_tether_shares_match_the_probability(p: float) -> None:
    tethers = springs = 0
    for seed in range(50):
        net = random_network(
            "uniform", ARM, GROWTH, seed, n_masses=19, n_springs=43, mixture=TWO, tether=p
        )
        assert net.n_masses == 19 and net.n_springs == 43
        fixed = net.kinds != FREE
        is_tether = fixed[net.springs[:, 0]] | fixed[net.springs[:, 1]]
        assert not (fixed[net.springs[:, 0]] & fixed[net.springs[:, 1]]).any()
        # every free mass attached to an input or anchor
        g = net.to_networkx()
        fixed_set = set(np.flatnonzero(fixed).tolist())
        assert all(c & fixed_set for c in nx.connected_components(g))
        # the first free mass has only fixed masses to tie to: its spring is left out
        tethers += int(is_tether[1:].sum())
        springs += net.n_springs - 1
    lo, hi = _bounds(springs, p)
    assert lo <= tethers <= hi, (tethers, springs, lo, hi)


def test_reproducible_by_seed_and_unchanged_without_the_new_keys() -> None:
    def make(seed: int, **kw: object) -> dict:
        return random_network(
            "uniform", ARM, GROWTH, seed, n_masses=19, n_springs=43, **kw
        ).to_json()

    assert make(4, mixture=TWO, tether=0.3) == make(4, mixture=TWO, tether=0.3)
    assert make(4, mixture=TWO, tether=0.3) != make(5, mixture=TWO, tether=0.3)
    # no mixture, no tether: the same network as a call without the keys (the old draws)
    assert make(4, mixture=None, tether=None) == make(4)


def test_bad_mixtures_are_refused() -> None:
    with pytest.raises(GrowthError, match="uniform family only"):
        random_network("delaunay", ARM, GROWTH, 0, n_masses=19, mixture=TWO, tether=0.5)
    with pytest.raises(GrowthError, match="do not fit"):
        tiny = (MixtureComponent(at="tip", radius=0.5),)
        random_network("uniform", ARM, GROWTH, 0, n_masses=40, mixture=tiny)
    with pytest.raises(ValueError, match="not an arm point"):
        MixtureComponent(at="wrist", radius=1.0)
    with pytest.raises(ValueError, match="region or mixture"):
        RandomSection.model_validate(
            {
                "region": {"shape": "disc", "center": [0, 0], "radius": 3},
                "mixture": [{"at": "tip", "radius": 2.0}],
            }
        )
    with pytest.raises(ValueError, match="weights are all 0"):
        RandomSection.model_validate({"mixture": [{"at": "tip", "radius": 2.0, "weight": 0}]})


def test_a_study_refuses_a_tether_with_delaunay() -> None:
    from lmorph.study.config import build_study

    table = {
        "study": {"networks": 2, "families": ["grown", "delaunay", "uniform"]},
        "random": {"tether": 0.5, "mixture": [{"at": "tip", "radius": 3.0}]},
    }
    with pytest.raises(ConfigError, match=r"s\.toml: random\.tether: only the uniform family"):
        build_study(table, "s.toml")
    table["study"]["families"] = ["grown", "uniform"]
    study = build_study(table, "s.toml")
    assert study.file.random.tether == 0.5
    # the fingerprint of a study without the new keys is what it was (they are left out)
    plain = build_study({"study": {"networks": 2}}, "p.toml")
    assert "mixture" not in plain.resolved()["random"]


def test_the_mixture_genome_round_trips() -> None:
    points = mixture_points(4)
    assert points == ("shoulder", "elbow", "tip", "input:0", "input:1", "input:2", "input:3")
    space = GeneratorSpace("uniform", "mixture", points)
    assert space.size == 9 + 4 * 7
    rng = np.random.default_rng(3)
    for _ in range(10):
        g = space.genome(rng.random(space.size))
        assert g.tether is not None and 0 <= g.tether <= 1 and len(g.mixture or ()) == 7
        again = space.genome(space.vector(g))
        np.testing.assert_allclose(
            mixture_vector(again, points), mixture_vector(g, points), atol=1e-3
        )
        # the study's [random] table and back: the same generator
        table = g.random_section().model_dump(mode="json", exclude_none=True)
        assert generator_from_random("uniform", table) == g
    # the base: every point at weight 0.5, centred; Delaunay has no tether
    base = GeneratorSpace("delaunay", "mixture", points).base(
        {"k1": (1, 10), "k3": (100, 200), "d1": (1, 10), "d3": (100, 200)}
    )
    assert base.tether is None and {c[4] for c in base.mixture or ()} == {0.5}
    assert {(c[1], c[2]) for c in base.mixture or ()} == {(0.0, 0.0)}
    with pytest.raises(ValueError, match="37 genes"):
        mixture_from_vector("uniform", np.zeros(12), points)


def test_cmaes_asks_mixture_generators_that_evaluate_as_uniform_partners() -> None:
    # evolve.generator = "mixture": CMA-ES over 37 genes; the genomes it asks for are studies'
    # [random] tables (a held-out study reads them back), and one evaluates as a size-matched
    # uniform network whose free masses lie in the mixture's discs
    import tomllib
    from pathlib import Path

    from lmorph.evolve.config import load_evolution
    from lmorph.evolve.fitness import specs
    from lmorph.evolve.search import _Search
    from lmorph.study.config import build_study
    from lmorph.study.evaluate import evaluate

    small = Path(__file__).resolve().parents[1] / "examples" / "evolve" / "small.toml"
    over = [
        "evolve.algorithm='cmaes'",
        "evolve.space='generator'",
        "evolve.generator='mixture'",
        "evolve.family='uniform'",
        "evolve.population=3",
    ]
    evo = load_evolution(small, overrides=over)
    assert evo.fingerprint != load_evolution(small, overrides=over[:2] + over[3:]).fingerprint
    search = _Search(evo)
    pop = search.initial()
    assert len(pop) == 3 and search.es.N == 37
    g = pop[0].genome
    assert len(g.mixture) == 7 and g.tether is not None
    study = build_study(
        tomllib.loads(g.text()) | {"study": {"families": ["grown", "uniform"]}}, "x"
    )
    assert generator_from_random("uniform", study.file.random.model_dump()) == g
    row = evaluate(specs(g, evo, [11], task="t")[0]).to_row()
    assert row["family"] == "uniform" and row["error"] is None
    net = random_network(
        "uniform",
        ARM,
        GROWTH,
        row["network_seed"],
        n_masses=row["masses"],
        n_springs=row["springs"],
        mixture=g.random_section().mixture,
        tether=g.tether,
        min_distance=0.5,
    )
    free = net.positions[net.kinds == FREE]
    assert Mixture.of(ARM, g.random_section().mixture or ()).contains(free).all()
    with pytest.raises(ConfigError, match="generator = 'mixture' is a space = 'generator'"):
        load_evolution(small, overrides=["evolve.generator='mixture'"])
