"""MAP-Elites (algorithm = "map_elites"): the archive against a hand-made grid."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from lmorph.errors import ConfigError
from lmorph.evolve import load_evolution
from lmorph.evolve.search import run_evolution

ROOT = Path(__file__).resolve().parents[1]
MAPE = ROOT / "examples" / "evolve" / "map-elites-small.toml"
CUT = ["evolve.generations=2", "evolve.population=4", "evolve.networks=1"]


def _cell(value: float, lo: float, hi: float, bins: int) -> int:
    """The grid cell of a value (values outside the range go to the edge cells)."""
    return min(bins - 1, max(0, math.floor((value - lo) / (hi - lo) * bins)))


@pytest.mark.slow
def test_map_elites_keeps_the_best_genome_of_each_cell_and_breeds_from_the_elites(
    tmp_path: Path,
) -> None:
    evo = load_evolution(MAPE, overrides=CUT)
    out = tmp_path / "me"
    run_evolution(evo, out, progress=False)
    data = json.loads((out / "archive.json").read_text())
    rows = [json.loads(line) for line in (out / "history.jsonl").read_text().splitlines()]
    (lo0, hi0), (lo1, hi1) = data["ranges"]
    b0, b1 = data["bins"]
    best: dict[tuple[int, int], float] = {}
    for r in rows:
        d = r["diagnostics"]
        x, y = d.get("springs"), d.get("pose_sensitivity_min")
        if x is None or y is None or not math.isfinite(r["pooled"]["score"]):
            continue
        c = (_cell(x, lo0, hi0, b0), _cell(y, lo1, hi1, b1))
        best[c] = max(best.get(c, -math.inf), r["pooled"]["score"])
    got = {tuple(e["cell"]): e["score"] for e in data["elites"]}
    assert got == pytest.approx(best) and data["filled"] == len(best) > 0
    csv_lines = (out / "archive.csv").read_text().splitlines()
    assert len(csv_lines) == data["filled"] + 1 and csv_lines[0].startswith("key,generation")
    assert "MAP-Elites archive" in (out / "report.html").read_text()
    # generation 1 is bred from generation 0's elites only (the best of each cell)
    top: dict[tuple[int, int], tuple[float, str]] = {}
    for r in rows:
        d = r["diagnostics"]
        x, y = d.get("springs"), d.get("pose_sensitivity_min")
        if r["generation"] != 0 or x is None or y is None:
            continue
        c = (_cell(x, lo0, hi0, b0), _cell(y, lo1, hi1, b1))
        if c not in top or r["pooled"]["score"] > top[c][0]:
            top[c] = (r["pooled"]["score"], r["key"])
    elite0 = {key for _s, key in top.values()}
    assert all(set(r["parents"]) <= elite0 for r in rows if r["generation"] == 1)
    # rerun: resumes with nothing to do, the archive rebuilt from the history is the same
    assert run_evolution(evo, out, progress=False).ran == 0
    assert json.loads((out / "archive.json").read_text())["elites"] == data["elites"]


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        (["archive.descriptors=['springs', 'nope']"], "unknown descriptor 'nope'"),
        (["archive.descriptors=['springs', 'springs']"], "the same"),
        (["archive.ranges=[[1.0, 0.0], [0.0, 1.0]]"], "finite lo < hi"),
        (["archive.bins=[0, 4]"], "1..1000"),
    ],
)
def test_bad_archive_settings_are_named(sets: list[str], message: str) -> None:
    with pytest.raises(ConfigError, match=r"map-elites-small\.toml") as err:
        load_evolution(MAPE, overrides=sets)
    assert message in str(err.value) and "archive." in str(err.value)
