"""``make docs``: the user guide and the API reference build offline, warnings being errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_every_public_module_has_a_reference_page() -> None:
    import lmorph

    modules = {lmorph._EXPORTS[n][0].split(".")[1] for n in lmorph._EXPORTS}
    pages = {p.stem for p in (ROOT / "docs" / "reference").glob("*.md")}
    assert modules <= pages, modules - pages
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for page in pages:
        assert f"reference/{page}.md" in nav, page


@pytest.mark.slow
def test_the_site_builds_strictly(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-4000:]
    api = (tmp_path / "site" / "reference" / "config" / "index.html").read_text(encoding="utf-8")
    assert "with_overrides" in api and "load_experiment" in api
    assert (tmp_path / "site" / "api" / "index.html").exists()
