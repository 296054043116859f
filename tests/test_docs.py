"""Every ```python block of the docs runs (in a fresh namespace, from the repository's root)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([*ROOT.glob("docs/**/*.md"), ROOT / "README.md"])
#: Pages whose examples run a study or an evolution (measured at 4 s or more).
SLOW_PAGES = {"api.md"}
BLOCKS = [
    pytest.param(
        block,
        id=f"{path.name}:{i}",
        marks=[pytest.mark.slow] if path.name in SLOW_PAGES and "lmorph.study(" in block else [],
    )
    for path in DOCS
    for i, block in enumerate(
        re.findall(r"```python\n(.*?)```", path.read_text(encoding="utf-8"), flags=re.S)
    )
]


def test_the_docs_have_python_examples() -> None:
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("block", BLOCKS)
def test_python_block_runs(block: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    exec(compile(block, "<docs>", "exec"), {"__name__": "docs_example"})
    assert os.getcwd() == str(ROOT)


TOML_BLOCKS = [
    pytest.param(block, id=f"{path.name}:{i}")
    for path in DOCS
    for i, block in enumerate(
        re.findall(r"```toml\n(.*?)```", path.read_text(encoding="utf-8"), flags=re.S)
    )
]


@pytest.mark.parametrize("block", TOML_BLOCKS)
def test_toml_block_parses(block: str) -> None:
    import tomllib

    assert isinstance(tomllib.loads(block), dict)
