"""MAP-Elites (algorithm = "map_elites"): the archive against a hand-made grid."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from lmorph.cli import main
from lmorph.errors import ConfigError
from lmorph.evolve import load_evolution
from lmorph.evolve.fitness import rank
from lmorph.evolve.search import _Search, run_evolution

ROOT = Path(__file__).resolve().parents[1]
MAPE = ROOT / "examples" / "evolve" / "map-elites-small.toml"
SMALL = ROOT / "examples" / "evolve" / "small.toml"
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
    # best/ is the best-ranked elite (the archive keeps each cell's highest score)
    by_key = {r["key"]: r for r in rows}
    elite_rows = [by_key[e["key"]] for e in data["elites"]]
    best = max(elite_rows, key=lambda r: rank(r["pooled"]))
    assert json.loads((out / "summary.json").read_text())["best"]["key"] == best["key"]
    # the elites seed a GA: generation 0 is the elites, best first, then their mutants
    ga = load_evolution(SMALL, overrides=[f"evolve.seeds={str(out)!r}", "evolve.population=9"])
    pop = _Search(ga).initial()
    keys = [e["key"] for e in data["elites"]]
    n = min(len(keys), 9)
    assert [i.genome.key for i in pop[:n]] == keys[:n]
    assert all(i.origin == "seed" for i in pop[:n])
    assert all(i.origin == "mutant" and set(i.parents) <= set(keys) for i in pop[n:])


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


def test_seeds_must_name_a_finished_map_elites_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """evolve.seeds names its key and the folder's flaw: not a folder, not a run, a run of
    another algorithm, a MAP-Elites run without its archive; and it seeds only GA or
    MAP-Elites over grammars."""
    ga_run = tmp_path / "ga"
    ga_run.mkdir()
    (ga_run / "evolve.json").write_text(json.dumps({"evolve": {"algorithm": "ga"}}))
    me_run = tmp_path / "me"
    me_run.mkdir()
    (me_run / "evolve.json").write_text(json.dumps({"evolve": {"algorithm": "map_elites"}}))
    for folder, message in [
        (tmp_path / "none", "not a folder"),
        (tmp_path, "no evolve.json"),
        (ga_run, "not a MAP-Elites run"),
        (me_run, "no archive.json"),
    ]:
        with pytest.raises(ConfigError, match=r"small\.toml: evolve\.seeds: ") as err:
            load_evolution(SMALL, overrides=[f"evolve.seeds={str(folder)!r}"])
        assert message in str(err.value)
    for sets in (["evolve.algorithm=cmaes"], ["evolve.init=random"]):
        with pytest.raises(ConfigError, match=r"evolve\.seeds: "):
            load_evolution(SMALL, overrides=[f"evolve.seeds={str(me_run)!r}", *sets])
    # the command line: exit code 2, the key named, nothing made
    argv = ["evolve", str(SMALL), "-o", str(tmp_path / "out"), "--set"]
    assert main([*argv, f"evolve.seeds={str(ga_run)!r}"]) == 2
    err = capsys.readouterr().err
    assert "evolve.seeds" in err and "Traceback" not in err and not (tmp_path / "out").exists()


def test_the_archive_keeps_what_adding_the_rows_one_by_one_keeps() -> None:
    """build_archive adds each cell's winner at once; pyribs' own adds of every row in history
    order (a row enters only with a higher score) keep the same elites, ties included."""
    import numpy as np
    from ribs.archives import GridArchive

    from lmorph.evolve import build_evolution
    from lmorph.evolve.archive import archive_ranges, build_archive, measures
    from lmorph.evolve.history import HistoryRow

    evo = build_evolution(
        {
            "evolve": {"algorithm": "map_elites"},
            "archive": {"bins": [5, 4], "ranges": [[0, 1]] * 2},
        },
        "<t>",
    )
    rng = np.random.default_rng(3)

    def row(k: int) -> HistoryRow:
        score = float(rng.integers(0, 4)) / 3
        return HistoryRow(
            task=f"g0/i{k}",
            generation=0,
            index=k,
            key=str(k),
            kind="grammar",
            origin="final" if k % 50 == 7 else "mutant",
            parents=(),
            born=0,
            genome={},
            text="",
            seeds=(),
            fitness={},
            pooled={"score": score},
            score=score,
            diagnostics={
                "springs": float(rng.uniform(-0.2, 1.2)),
                "pose_sensitivity_min": float(rng.uniform(-0.2, 1.2)),
            },
            networks=(),
        )

    rows = [row(k) for k in range(400)]
    one_by_one = GridArchive(solution_dim=1, dims=[5, 4], ranges=archive_ranges(evo))
    for j, r in enumerate(rows):
        if not r.final:
            one_by_one.add([[float(j)]], [r.score], [measures(evo, r)])

    def cells(a: object) -> list:
        d = a.data()  # type: ignore[attr-defined]
        return sorted(zip(d["index"].tolist(), d["solution"][:, 0].tolist(), strict=True))

    assert cells(build_archive(evo, rows)) == cells(one_by_one) and len(cells(one_by_one)) == 20
