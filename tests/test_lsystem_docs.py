"""The examples of docs/grammar.md and examples/ derive, and give the outputs the docs show."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import pytest

from lmorph.cli import main
from lmorph.lsystem import Grammar, derive_text, load_grammar

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "grammar.md"
BLOCK = re.compile(r"```(\w+)\n(.*?)```", re.S)


def doc_examples() -> list[tuple[str, str | None]]:
    """(toml text, the json block right after it or None)."""
    blocks = BLOCK.findall(DOC.read_text())
    out = []
    for k, (lang, body) in enumerate(blocks):
        if lang == "toml":
            nxt = blocks[k + 1] if k + 1 < len(blocks) else ("", "")
            out.append((body, nxt[1] if nxt[0] == "json" else None))
    return out


EXAMPLES = doc_examples()


def test_docs_have_examples() -> None:
    assert len(EXAMPLES) >= 7
    assert all(expected is not None for _t, expected in EXAMPLES)


@pytest.mark.parametrize(("toml_text", "expected"), EXAMPLES)
def test_doc_example(
    toml_text: str, expected: str | None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    table = tomllib.loads(toml_text)["lsystem"]
    words = derive_text(Grammar.from_table(table, source="docs/grammar.md"))
    assert expected is not None
    assert {"words": words} == json.loads(expected)
    p = tmp_path / "g.toml"
    p.write_text(toml_text)
    assert main(["derive", str(p), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(expected)


def test_paper_example_matches_docs() -> None:
    doc_table = tomllib.loads(EXAMPLES[-1][0])["lsystem"]
    file_table = tomllib.loads((ROOT / "examples/paper/grammar.toml").read_text())["lsystem"]
    assert doc_table == file_table


GRAMMARS = [
    *sorted((ROOT / "examples/lsystem").glob("*.toml")),
    ROOT / "examples/paper/grammar.toml",
]


@pytest.mark.parametrize("path", GRAMMARS, ids=lambda p: p.name)
def test_example_files_derive(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    g = load_grammar(path)
    assert main(["derive", str(path)]) == 0
    out = capsys.readouterr().out
    assert out == derive_text(g)[-1] + "\n"
