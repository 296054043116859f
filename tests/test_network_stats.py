"""Network statistics, JSON round trip of grown networks, the figure, grow/show commands."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from lmorph.cli import main
from lmorph.errors import GrowthError
from lmorph.growth import grow_file
from lmorph.network import Network
from lmorph.network_stats import format_stats, network_stats
from lmorph.viz import plot_network

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper" / "growth.toml"


def _square() -> Network:
    """A unit square of free masses with one diagonal, one anchor joined to a corner."""
    pos = [(0, 0), (1, 0), (1, 1), (0, 1), (-2, 0)]
    springs = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (4, 0)]
    d = np.diff(np.array(pos, float)[np.array(springs)], axis=1)[:, 0]
    return Network(
        positions=pos,
        masses=[1] * 5,
        kinds=[0, 0, 0, 0, 2],
        springs=springs,
        rest_length=np.hypot(d[:, 0], d[:, 1]),
        k1=[1] * 6,
        k3=[1] * 6,
        d1=[1] * 6,
        d3=[1] * 6,
    )


def test_stats_of_a_known_network():
    s = network_stats(_square(), long_threshold=1.2)
    assert s["masses"] == {"total": 5, "free": 4, "input": 0, "anchor": 1}
    assert s["springs"] == {"total": 6, "free-anchor": 1, "free-free": 5}
    assert s["length"]["max"] == pytest.approx(2.0)
    assert s["length"]["share_longer"] == pytest.approx(2 / 6)  # the diagonal and the anchor's
    assert s["degree"]["histogram"] == {1: 1, 2: 2, 3: 1, 4: 1}
    assert s["degree"]["share_above_3"] == pytest.approx(1 / 5)
    assert s["angles"]["min"] == pytest.approx(45.0)  # side and diagonal
    assert s["extent"]["size"] == [3.0, 1.0]
    assert s["unattached_free"] == 0 and s["crossings"] == 0
    text = format_stats(s)
    assert len(text.splitlines()) <= 24 and "masses   5" in text


def test_stats_count_crossings_and_unattached():
    net = _square()
    crossed = net.replace(
        springs=[(0, 2), (1, 3)],
        rest_length=[2**0.5] * 2,
        k1=[1, 1],
        k3=[1, 1],
        d1=[1, 1],
        d3=[1, 1],
    )
    s = network_stats(crossed)
    assert s["crossings"] == 1 and s["unattached_free"] == 4


def test_json_round_trip_of_grown_network(tmp_path):
    net = grow_file(PAPER, seed=4)
    f = tmp_path / "n.json"
    net.save(f)
    back = Network.load(f)
    for name in (
        "positions",
        "springs",
        "kinds",
        "rest_length",
        "k1",
        "k3",
        "d1",
        "d3",
        "segment",
        "at",
        "offset",
        "masses",
    ):
        np.testing.assert_array_equal(getattr(back, name), getattr(net, name))
    assert back.meta == json.loads(json.dumps(net.meta))
    assert back.to_json() == net.to_json()
    doc = json.loads(f.read_text())
    assert doc["format"] == "lmorph.network" and doc["version"] == 1
    assert doc["meta"]["skipped"] == net.meta["skipped"]


def _far_apart(doc: dict) -> None:
    """Put the two ends of spring 0 at x = ±1e308: finite positions, an infinite length."""
    ends = {m["id"]: m for m in doc["masses"]}
    ends[doc["springs"][0]["a"]]["x"] = 1e308
    ends[doc["springs"][0]["b"]]["x"] = -1e308


@pytest.mark.parametrize(
    ("mutate", "expect"),
    [
        (lambda d: d["springs"][0].update(a=999), "springs[0].a: no mass has id 999"),
        (lambda d: d["springs"][0].update(k1=-1.0), "springs.0.k1"),
        (lambda d: d["masses"][0].pop("segment"), "masses[0]: an input needs"),
        (lambda d: d.update(version=2), "version"),
        (lambda d: d["arm"].update(shoulder=[math.nan, 0.0]), "arm.shoulder[0]: Input should be"),
        (lambda d: d["arm"].update(angles_deg=[math.inf, 0.0]), "arm.angles_deg[0]"),
        (_far_apart, "spring lengths overflow"),
    ],
)
def test_network_load_errors(tmp_path, mutate, expect):
    doc = grow_file(PAPER).to_json()
    mutate(doc)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(doc))
    with pytest.raises(GrowthError) as exc:
        Network.load(f)
    msg = str(exc.value)
    assert str(f) in msg and (expect in msg or expect.replace(".0.", "[0].") in msg), msg


@pytest.mark.parametrize("color_by", ["k1", "strain", "none"])
def test_figure(tmp_path, color_by):
    net = grow_file(PAPER)
    png = tmp_path / "f.png"
    fig = plot_network(net, png, color_by=color_by)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ax = fig.axes[0]
    assert ax.get_aspect() == 1.0 and "length units" in ax.get_xlabel()
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert x0 <= net.positions[:, 0].min() and x1 >= net.positions[:, 0].max()
    assert y0 <= net.positions[:, 1].min() and y1 >= 21.0  # the end effector is in view


def test_grow_and_show_commands(tmp_path, capsys):
    out, png = tmp_path / "n.json", tmp_path / "n.png"
    assert main(["grow", str(PAPER), "-o", str(out), "--png", str(png)]) == 0
    text = capsys.readouterr().out
    assert "masses   19" in text and "springs  43" in text
    assert len(text.splitlines()) <= 24
    assert main(["show", str(out), "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["masses"]["total"] == 19 and stats["springs"]["total"] == 43
    assert main(["show", str(tmp_path / "missing.json")]) == 2


def test_pack_network_and_arm_geometry_raise_project_errors():
    """Bad input to the constructors is a user error of the project's types, not a bare one."""
    from lmorph.arm import ArmGeometry
    from lmorph.errors import ConfigError
    from lmorph.growth import ArmSection
    from lmorph.network import ANCHOR, FREE, INPUT, pack_network

    arm = ArmSection()
    pos = np.array([[0.0, 2.0], [0.0, 10.0], [0.0, 12.0], [0.0, 20.0], [-6.0, 1.0], [1.0, 1.0]])
    kinds = np.array([INPUT] * 4 + [ANCHOR, FREE], dtype=np.int8)
    springs = np.array([[0, 5], [4, 5]])
    params = {k: np.ones(2) for k in ("k1", "k3", "d1", "d3")}
    net = pack_network(arm.geometry(), arm.inputs, pos, kinds, np.ones(6), springs, params, {})
    np.testing.assert_allclose(net.rest_length, [np.hypot(1.0, 1.0), 7.0])
    assert net.at[:4].tolist() == [0.1, 0.9, 0.1, 0.9] and net.segment[4:].tolist() == [-1, -1]
    swapped = kinds[[4, 1, 2, 3, 0, 5]]
    with pytest.raises(GrowthError, match="the 4 input masses must be the network's first"):
        pack_network(arm.geometry(), arm.inputs, pos, swapped, np.ones(6), springs, params, {})
    for bad in (
        {"segments": (10.0, 0.0)},
        {"segments": (10.0,)},
        {"shoulder": (math.nan, 1.0)},
        {"angles_deg": "up"},
    ):
        with pytest.raises(ConfigError, match=r"^arm: "):
            ArmGeometry(**bad)


def test_reachable_is_networkx_reachability_over_many_random_graphs() -> None:
    """network.reachable against networkx's connected components (a second implementation):
    the nodes joined to a source, over 200 random graphs of 1-30 nodes, isolated ones too."""
    import networkx as nx

    from lmorph.network import reachable

    rng = np.random.default_rng(11)
    for _ in range(200):
        n = int(rng.integers(1, 31))
        k = int(rng.integers(0, 2 * n))
        edges = rng.integers(0, n, size=(k, 2))
        sources = rng.random(n) < 0.15
        g = nx.Graph()
        g.add_nodes_from(range(n))
        g.add_edges_from(map(tuple, edges.tolist()))
        want = np.zeros(n, dtype=bool)
        for comp in nx.connected_components(g):
            if any(sources[i] for i in comp):
                want[list(comp)] = True
        assert np.array_equal(reachable(n, edges, sources), want)
