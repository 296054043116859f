"""The examples in docs/growth.md and docs/network-format.md run."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import pytest

from lmorph.cli import main
from lmorph.network import Network

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper" / "growth.toml"


def _blocks(name: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", (DOCS / name).read_text(), flags=re.S)


GROWTH_BLOCKS = [b for b in _blocks("growth.md", "toml") if "[lsystem]" in b]


def test_there_are_examples():
    assert len(GROWTH_BLOCKS) >= 2


@pytest.mark.parametrize("block", GROWTH_BLOCKS)
def test_growth_doc_example_grows(tmp_path, capsys, block):
    f = tmp_path / "g.toml"
    f.write_text(block)
    out = tmp_path / "n.json"
    assert main(["grow", str(f), "-o", str(out)]) == 0, capsys.readouterr().err
    net = Network.load(out)
    assert net.count(0) > 0


def test_paper_block_in_docs_matches_the_example_file(tmp_path):
    """The doc's paper block gives the same network as examples/paper/growth.toml."""
    block = next(b for b in GROWTH_BLOCKS if "A -> BAB" in b)
    doc = tomllib.loads(block)
    full = tomllib.loads(PAPER.read_text())
    assert doc["lsystem"] == {k: full["lsystem"][k] for k in doc["lsystem"]}
    for key, value in doc["growth"]["symbols"].items():
        assert full["growth"]["symbols"][key] == value
    f = tmp_path / "g.toml"
    f.write_text(block)
    from lmorph.growth import grow_file

    a, b = grow_file(f), grow_file(PAPER)
    assert (a.n_masses, a.n_springs) == (b.n_masses, b.n_springs) == (19, 43)


def test_network_format_example_loads():
    (block,) = _blocks("network-format.md", "json")
    net = Network.from_json(json.loads(block), source="docs")
    assert net.n_masses == 2 and net.n_springs == 1
    assert net.meta["skipped"] == {"mass": 0, "spring": 3}
