"""Random baselines: counts, attachment, Delaunay structure, determinism."""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from scipy.spatial import Delaunay

from lmorph.baselines import random_network
from lmorph.cli import main
from lmorph.errors import GrowthError
from lmorph.growth import grow_file, load_growth_file
from lmorph.growth.geometry import count_crossings
from lmorph.network import ANCHOR, FREE, INPUT, Network

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper" / "growth.toml"


@pytest.fixture(scope="module")
def paper():
    gf = load_growth_file(PAPER)
    return gf, grow_file(gf)


def _attached(net: Network) -> bool:
    fixed = set(np.flatnonzero(net.kinds != FREE).tolist())
    return all(comp & fixed for comp in nx.connected_components(net.to_networkx()))


@pytest.mark.parametrize("kind", ["delaunay", "uniform"])
@pytest.mark.parametrize("seed", range(8))
def test_like_matches_counts_and_attachments(paper, kind, seed):
    gf, grown = paper
    net = random_network(kind, gf.arm, gf.growth, seed, like=grown)
    assert (net.n_masses, net.n_springs) == (grown.n_masses, grown.n_springs)
    np.testing.assert_array_equal(net.kinds, grown.kinds)
    fixed = net.kinds != FREE
    np.testing.assert_allclose(net.positions[fixed], grown.positions[grown.kinds != FREE])
    np.testing.assert_array_equal(net.segment, grown.segment)
    assert _attached(net)
    ends = net.kinds[net.springs]
    assert not np.any((ends[:, 0] != FREE) & (ends[:, 1] != FREE))
    assert len({tuple(sorted(p)) for p in net.springs.tolist()}) == net.n_springs
    s = gf.growth.springs
    for name in ("k1", "k3", "d1", "d3"):
        lo, hi = getattr(s, name)
        v = getattr(net, name)
        assert np.all((v >= lo) & (v <= hi))
    d = np.diff(net.positions[net.springs], axis=1)[:, 0]
    np.testing.assert_allclose(net.rest_length, np.hypot(d[:, 0], d[:, 1]))
    lo, hi = grown.positions.min(0), grown.positions.max(0)  # like= also matches the extent
    assert np.all(net.positions >= lo - 1e-6) and np.all(net.positions <= hi + 1e-6)


@pytest.mark.parametrize("n_free", [10, 25, 60])
def test_full_delaunay_is_the_triangulation(paper, n_free):
    gf, _ = paper
    n = 5 + n_free
    net = random_network("delaunay", gf.arm, gf.growth, 3, n_masses=n)
    tri = Delaunay(net.positions)  # independent triangulation of the same points
    edges = {
        tuple(sorted((int(s[i]), int(s[(i + 1) % 3])))) for s in tri.simplices for i in range(3)
    }
    edges = {e for e in edges if not (net.kinds[e[0]] != FREE and net.kinds[e[1]] != FREE)}
    assert {tuple(sorted(p)) for p in net.springs.tolist()} == edges
    assert count_crossings(net.positions, net.springs) == 0
    region = gf.growth.constraints.region_for(gf.arm)
    assert np.all(region.contains(net.positions))


def test_counts_without_like_and_determinism(paper):
    gf, _ = paper
    a = random_network("uniform", gf.arm, gf.growth, 5, n_masses=30, n_springs=70)
    b = random_network("uniform", gf.arm, gf.growth, 5, n_masses=30, n_springs=70)
    assert a.to_json() == b.to_json()
    assert (a.n_masses, a.n_springs) == (30, 70)
    assert a.count(INPUT) == 4 and a.count(ANCHOR) == 1 and _attached(a)
    fewer = random_network("delaunay", gf.arm, gf.growth, 5, n_masses=30, n_springs=35)
    assert fewer.n_springs == 35 and _attached(fewer)


def test_impossible_counts(paper):
    gf, _ = paper
    with pytest.raises(GrowthError, match="below the 5 inputs"):
        random_network("uniform", gf.arm, gf.growth, 0, n_masses=3)
    with pytest.raises(GrowthError, match="cannot connect all 14"):
        random_network("uniform", gf.arm, gf.growth, 0, n_masses=19, n_springs=10)
    with pytest.raises(GrowthError, match="exceeds"):
        random_network("uniform", gf.arm, gf.growth, 0, n_masses=7, n_springs=100)
    with pytest.raises(GrowthError, match="unknown kind"):
        random_network("lattice", gf.arm, gf.growth, 0)  # type: ignore[arg-type]


def test_random_cli(tmp_path, capsys, paper):
    _, grown = paper
    like = tmp_path / "grown.json"
    grown.save(like)
    out = tmp_path / "d.json"
    png = tmp_path / "d.png"
    assert (
        main(
            [
                "random",
                str(PAPER),
                "--kind",
                "delaunay",
                "--like",
                str(like),
                "--seed",
                "2",
                "-o",
                str(out),
                "--png",
                str(png),
            ]
        )
        == 0
    )
    net = Network.load(out)
    assert (net.n_masses, net.n_springs) == (19, 43)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "springs  43" in capsys.readouterr().out
