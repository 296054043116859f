"""lmorph evolve: genomes stay valid under the operators, runs are reproducible, resumable and
executor-independent, and the outputs run."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lmorph.cli import main
from lmorph.config import build_experiment, default_table, merge
from lmorph.errors import ConfigError
from lmorph.evolve import Arm, Genome, crossover, load_evolution, mutate, random_genome
from lmorph.evolve.generator import GeneratorGenome, generator_from_vector, generator_vector
from lmorph.evolve.genome import (
    HAUSER_BOUNDS,
    RADIUS_MAX,
    balanced,
    get_vector,
    numeric_genes,
    set_vector,
)
from lmorph.evolve.search import run_evolution
from lmorph.experiment import grow_network
from lmorph.growth import parse_growth_tables
from lmorph.io.tomlio import load_toml
from lmorph.study.stats import wilson

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "evolve" / "small.toml"
TINY = ["evolve.generations=2", "evolve.population=5", "evolve.networks=2"]
ARM = Arm(inputs=4, anchors=1)


def paper_genome() -> Genome:
    t = default_table()
    return Genome.from_tables(t["lsystem"], t["growth"])


def check_valid(g: Genome) -> None:
    """Everything the module docstring promises of a genome, checked against the real parsers."""
    assert g.axiom and balanced(g.axiom)
    assert all(balanced(r.successor) and len(r.predecessor) == 1 for r in g.rules)
    assert set(dict(g.symbols)) == g.used_symbols()
    for _s, ins in g.symbols:
        if "r1" in ins:
            assert 0 <= ins["r1"] <= ins["r2"] <= RADIUS_MAX
    for name, (lo, hi) in g.springs:
        b_lo, b_hi = HAUSER_BOUNDS[name]
        assert b_lo <= lo <= hi <= b_hi
    assert 1 <= g.iterations <= 10
    tables = merge(default_table(), g.tables(2000))
    parse_growth_tables(tables, "<genome>")  # the grammar parses, the growth tables fit the arm


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.integers(1, 12))
def test_operators_keep_genomes_valid(seed: int, steps: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = random_genome(rng, ARM), mutate(paper_genome(), rng, ARM)
    check_valid(a)
    check_valid(b)
    for _ in range(steps):
        a = mutate(a, rng, ARM)
        b = crossover(a, b, rng, ARM) if rng.random() < 0.3 else mutate(b, rng, ARM)
        check_valid(a)
        check_valid(b)
    assert Genome.from_json(json.loads(json.dumps(a.to_json()))) == a


def test_the_paper_genome_grows_the_paper_network() -> None:
    g = paper_genome()
    base = default_table()
    for seed in (0, 3, 7):
        want = grow_network(build_experiment(base, seed=seed)).to_json()
        got = grow_network(build_experiment(merge(base, g.tables()), seed=seed)).to_json()
        assert got["masses"] == want["masses"] and got["springs"] == want["springs"]


def test_continuous_genes_round_trip_and_stay_in_bounds() -> None:
    g = paper_genome()
    genes = numeric_genes(g)
    x = get_vector(g, genes)
    assert np.all((x >= 0) & (x <= 1))
    again = set_vector(g, genes, x)
    np.testing.assert_allclose(get_vector(again, genes), x, atol=1e-4)
    assert again.axiom == g.axiom and again.rules == g.rules
    rng = np.random.default_rng(1)
    for _ in range(20):
        check_valid(set_vector(g, genes, rng.random(len(genes))))
    gen = generator_from_vector("delaunay", rng.random(12))
    again = generator_from_vector("delaunay", generator_vector(gen, (0, 0, 1, 1)))
    flat = [v for _, pair in gen.springs for v in pair]
    assert [v for _, pair in again.springs for v in pair] == pytest.approx(flat, rel=1e-4)
    assert GeneratorGenome.from_json(gen.to_json()) == gen


def _history(path: Path) -> list[dict]:
    return [json.loads(line) for line in (path / "history.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("evo") / "run"
    run_evolution(load_evolution(SMALL, overrides=TINY), out, progress=False)
    return out


def test_a_tiny_run_writes_everything_and_its_best_experiment_runs(
    tiny_run: Path, tmp_path: Path
) -> None:
    rows = _history(tiny_run)
    assert [(r["generation"], r["index"]) for r in rows] == [
        (g, i) for g in range(2) for i in range(5)
    ]
    assert rows[0]["origin"] == "seed" and rows[0]["networks"][0]["family"] == "grown"
    assert all(len(r["seeds"]) == 2 and len(r["networks"]) == 2 for r in rows)
    assert rows[0]["seeds"] != rows[5]["seeds"]  # new networks every generation
    assert len({tuple(r["seeds"]) for r in rows[:5]}) == 1  # the same within one
    summary = json.loads((tiny_run / "summary.json").read_text())
    assert summary["generations"] == 2 and summary["evaluations"] == 20
    assert set(summary["best"]) >= {"fitness", "score", "key", "text"}
    assert (tiny_run / "report.html").read_text().startswith("<!DOCTYPE html>")
    study = (tiny_run / "best" / "study.toml").read_text()
    assert 'experiment = "experiment.toml"' in study and "networks = 10" in study
    out = tmp_path / "run"
    best = tiny_run / "best" / "experiment.toml"
    assert main(["run", str(best), "--no-animation", "-o", str(out)]) == 0
    assert json.loads((out / "meta.json").read_text())["status"] == "complete"


def test_same_seed_same_history_and_resume_equals_unbroken(tiny_run: Path, tmp_path: Path) -> None:
    evo = load_evolution(SMALL, overrides=TINY)
    out = tmp_path / "broken"

    def stop(g: int) -> None:
        if g == 0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_evolution(evo, out, progress=False, on_generation=stop)
    assert len(_history(out)) == 5 and not (out / "summary.json").exists()
    res = run_evolution(evo, out, progress=False)
    assert res.ran == 10
    assert _history(out) == _history(tiny_run)
    assert (
        json.loads((out / "summary.json").read_text())["best"]
        == json.loads((tiny_run / "summary.json").read_text())["best"]
    )


def _cut_last_line(path: Path) -> None:
    """Cut ``path`` in the middle of its last line (a run killed while it wrote it, or a disk
    that lost the end of the file)."""
    data = path.read_bytes()
    start = data.rstrip(b"\n").rfind(b"\n") + 1
    path.write_bytes(data[: start + (len(data) - start) // 2])


DAMAGES = [
    "history-cut",
    "history-and-evaluation-cut",
    "checkpoint-empty",
    "checkpoint-half",
    "checkpoint-not-json",
    "checkpoint-list",
    "checkpoint-generation-bool",
    "checkpoint-generation-beyond",
    "checkpoint-population-short",
    "checkpoint-genome-broken",
]


def _damage(out: Path, damage: str) -> dict:
    """Damage the copy ``out`` of a finished run as ``damage`` says; returns the checkpoint
    as it was."""
    ckpt = out / "checkpoint.json"
    good = json.loads(ckpt.read_text())
    if damage.startswith("history"):
        _cut_last_line(out / "history.jsonl")
        if "evaluation" in damage:
            _cut_last_line(out / "evaluations.jsonl")
    elif damage == "checkpoint-empty":
        ckpt.write_text("")
    elif damage == "checkpoint-half":
        text = ckpt.read_text()
        ckpt.write_text(text[: len(text) // 2])
    elif damage == "checkpoint-not-json":
        ckpt.write_text("checkpoint\n")
    elif damage == "checkpoint-list":
        ckpt.write_text("[1, 2]\n")
    elif damage == "checkpoint-generation-bool":
        ckpt.write_text(json.dumps({**good, "generation": True}))
    elif damage == "checkpoint-generation-beyond":
        ckpt.write_text(json.dumps({**good, "generation": 7}))
    elif damage == "checkpoint-population-short":
        ckpt.write_text(json.dumps({**good, "population": good["population"][:2]}))
    elif damage == "checkpoint-genome-broken":
        pop = [dict(good["population"][0], genome={"axiom": 5}), *good["population"][1:]]
        ckpt.write_text(json.dumps({**good, "population": pop}))
    return good


@pytest.mark.parametrize("damage", DAMAGES)
def test_every_damage_is_seen_and_replays_from_generation_0(
    tiny_run: Path, tmp_path: Path, damage: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from lmorph.evolve.search import _resume_point, _Search
    from lmorph.study.results import ResultsLog

    evo = load_evolution(SMALL, overrides=TINY)
    with ResultsLog(tiny_run / "history.jsonl") as history:
        start, pop = _resume_point(tiny_run / "checkpoint.json", evo, _Search(evo), history)
    assert start == 2 and pop is not None and len(pop) == 5  # the intact run: after gen 1
    out = tmp_path / "damaged"
    shutil.copytree(tiny_run, out)
    _damage(out, damage)
    with ResultsLog(out / "history.jsonl") as history:
        assert _resume_point(out / "checkpoint.json", evo, _Search(evo), history) == (0, None)
    assert "replaying the generations" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize(
    "damage", ["history-cut", "history-and-evaluation-cut", "checkpoint-half", "checkpoint-list"]
)
def test_a_damaged_checkpoint_or_history_resumes_to_the_unbroken_result(
    tiny_run: Path, tmp_path: Path, damage: str, capsys: pytest.CaptureFixture[str]
) -> None:
    # resume is exact or refused: a damaged checkpoint or a history cut after the checkpoint
    # is rebuilt by replaying the generations from the evaluations on disk (a lost evaluation
    # is run again), and ends bit for bit like the unbroken run: no row is lost
    out = tmp_path / "damaged"
    shutil.copytree(tiny_run, out)
    ckpt = out / "checkpoint.json"
    good = _damage(out, damage)
    evo = load_evolution(SMALL, overrides=TINY)
    res = run_evolution(evo, out, progress=False)
    assert "replaying the generations" in capsys.readouterr().err
    assert res.ran == (1 if "evaluation" in damage else 0)
    assert (out / "history.jsonl").read_bytes() == (tiny_run / "history.jsonl").read_bytes()
    assert json.loads(ckpt.read_text()) == good
    assert (out / "best/experiment.toml").read_bytes() == (
        tiny_run / "best/experiment.toml"
    ).read_bytes()
    summary, unbroken = (
        {k: v for k, v in json.loads((p / "summary.json").read_text()).items() if k != "written"}
        for p in (out, tiny_run)
    )
    assert summary == unbroken


def test_a_history_damaged_before_its_last_line_is_refused(tiny_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "damaged"
    shutil.copytree(tiny_run, out)
    lines = (out / "history.jsonl").read_text().splitlines(keepends=True)
    (out / "history.jsonl").write_text("".join([lines[0][:40] + "\n", *lines[1:]]))
    with pytest.raises(ConfigError, match=r"history.jsonl: line 1: not a JSON row"):
        run_evolution(load_evolution(SMALL, overrides=TINY), out, progress=False)


def test_another_evolution_into_the_same_folder_is_refused(tiny_run: Path) -> None:
    other = load_evolution(SMALL, overrides=[*TINY, "evolve.seed=99"])
    with pytest.raises(ConfigError, match="holds another evolution"):
        run_evolution(other, tiny_run, progress=False)


@pytest.mark.slow
def test_killed_in_the_middle_of_a_generation_and_rerun_equals_unbroken(
    tiny_run: Path, tmp_path: Path
) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "lmorph",
        "evolve",
        str(SMALL),
        "-o",
        str(out),
        "--workers",
        "1",
        "--no-progress",
        *(x for t in TINY for x in ("--set", t)),
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    evals = out / "evaluations.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if evals.exists() and len(evals.read_bytes().splitlines()) >= 13:  # inside generation 1
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "summary.json").exists()
    assert (
        main(
            [
                "evolve",
                str(SMALL),
                "-o",
                str(out),
                "--workers",
                "1",
                "--no-progress",
                *(x for t in TINY for x in ("--set", t)),
            ]
        )
        == 0
    )
    assert _history(out) == _history(tiny_run)


@pytest.mark.slow
def test_processes_give_the_same_history(tiny_run: Path, tmp_path: Path) -> None:
    from lmorph.study import make_executor

    with make_executor(workers=2) as (ex, _):
        run_evolution(
            load_evolution(SMALL, overrides=TINY), tmp_path / "p", executor=ex, progress=False
        )
    assert _history(tmp_path / "p") == _history(tiny_run)


@pytest.mark.slow
def test_dask_gives_the_same_history(tiny_run: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        from lmorph.study import make_executor

        with make_executor(scheduler=cluster.scheduler_address) as (ex, _):
            run_evolution(
                load_evolution(SMALL, overrides=TINY), tmp_path / "d", executor=ex, progress=False
            )
    assert _history(tmp_path / "d") == _history(tiny_run)


@pytest.mark.parametrize(
    ("algorithm", "space"), [("random", "grammar"), ("cmaes", "grammar"), ("cmaes", "generator")]
)
def test_random_search_and_cmaes_run(algorithm: str, space: str, tmp_path: Path) -> None:
    evo = load_evolution(
        SMALL,
        overrides=[
            *TINY,
            f"evolve.algorithm='{algorithm}'",
            f"evolve.space='{space}'",
            "evolve.networks=1",
        ],
    )
    res = run_evolution(evo, tmp_path / "r", progress=False)
    rows = _history(tmp_path / "r")
    assert len(rows) == 10 and res.evaluations == 10
    assert all(r["origin"] == ("random" if algorithm == "random" else "cmaes") for r in rows)
    if space == "generator":
        assert rows[0]["kind"] == "generator" and rows[0]["networks"][0]["family"] == "delaunay"
        from lmorph.study import load_study

        study = load_study(tmp_path / "r" / "best" / "study.toml")
        assert study.settings.families == ("grown", "delaunay")
        assert study.file.random.springs is not None and study.file.random.region is not None
    else:
        assert math.isfinite(res.best["score"])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "is empty"),
        ("[evolve]\npopulaton = 3\n", "evolve.populaton: unknown key"),
        ("[evolve]\nalgorithm = 'ga'\nspace = 'generator'\n", "only numbers to search"),
        ("[evolve]\npopulation = 4\nelite = 4\n", "must be below population"),
        ("[evolve]\nmasses = [30, 10]\n", "masses must be"),
        ("[evolve]\nexperiment = 'nope.toml'\n", "evolve.experiment: .*nope.toml: no such file"),
        ("[experiment]\nlearning = { nosie = 1 }\n", "learning.nosie: unknown key"),
    ],
)
def test_bad_files_are_named_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture, text: str, message: str
) -> None:
    f = tmp_path / "e.toml"
    f.write_text(text)
    assert main(["evolve", str(f), "-o", str(tmp_path / "o"), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lmorph: error: ") and "Traceback" not in err
    import re

    assert re.search(message, err), err
    assert not (tmp_path / "o").exists()


def test_a_final_round_picks_the_best_on_fresh_networks(tiny_run: Path, tmp_path: Path) -> None:
    # evolve.final: the best genomes evaluated again on fresh networks, the choice made on them
    # alone; it can be added to a finished run (the generations resume, only it runs)
    from lmorph.evolve.fitness import final_seeds, generation_seeds
    from lmorph.evolve.history import history_rows
    from lmorph.evolve.search import finalists

    out = tmp_path / "run"
    shutil.copytree(tiny_run, out)
    final = [*TINY, "evolve.final=3", "evolve.final_networks=2"]
    evo = load_evolution(SMALL, overrides=final)
    assert evo.fingerprint == load_evolution(SMALL, overrides=TINY).fingerprint
    res = run_evolution(evo, out, progress=False)
    assert res.ran == 3 * 2  # the generations were done
    rows = _history(out)
    assert rows[:10] == _history(tiny_run)
    fin = rows[10:]
    assert [r["origin"] for r in fin] == ["final"] * 3 and [r["index"] for r in fin] == [0, 1, 2]
    assert [r["key"] for r in fin] == [r.key for r in finalists(evo, history_rows(rows[:10]))]
    assert len({r["key"] for r in fin}) == 3
    seeds = final_seeds(evo.settings.seed, 2)
    assert all(r["seeds"] == seeds and r["pooled"] == r["fitness"] for r in fin)
    assert not set(seeds) & {s for g in range(2) for s in generation_seeds(3, g, 2)}
    summary = json.loads((out / "summary.json").read_text())
    best = max(fin, key=lambda r: (wilson(r["fitness"]["success"], 2)[0], r["score"]))
    assert summary["best"]["key"] == best["key"] and summary["best"]["origin"] == "final"
    assert [f["key"] for f in summary["final"]["finalists"]] == [r["key"] for r in fin]
    assert summary["generations"] == 2 and summary["evaluations"] == 20 + 6
    assert "the final round" in (out / "best" / "experiment.toml").read_text()
    # rerunning changes nothing; the same run in one go ends the same
    assert run_evolution(evo, out, progress=False).ran == 0
    assert _history(out) == rows
    fresh = tmp_path / "fresh"
    run_evolution(evo, fresh, progress=False)
    assert _history(fresh) == rows


def test_cmaes_over_a_generator_starts_from_a_generator_genome(tmp_path: Path) -> None:
    # evolve.structure with space = "generator": a [random] table (a generator run's
    # best/genome.toml) is where CMA-ES starts
    from lmorph.evolve.generator import generator_from_random
    from lmorph.evolve.search import _Search

    start = tmp_path / "start.toml"
    start.write_text(
        "[random]\nregion = { shape = 'box', min = [-5.0, 0.0], max = [15.0, 20.0] }\n"
        "springs = { k1 = [2.0, 20.0], k3 = [50.0, 150.0], d1 = [0.5, 5.0], d3 = [10.0, 100.0] }\n"
    )
    f = tmp_path / "e.toml"
    head = "[evolve]\nalgorithm = 'cmaes'\nspace = 'generator'\nfamily = 'uniform'\n"
    f.write_text(head + "structure = 'start.toml'\npopulation = 4\n")
    search = _Search(load_evolution(f))
    want = generator_from_random("uniform", load_toml(start)["random"])
    assert search.base_generator == want and want.region == (-5.0, 0.0, 15.0, 20.0)
    assert dict(want.springs)["d3"] == (10.0, 100.0)
    search._start_cmaes()
    np.testing.assert_allclose(search.es.mean, generator_vector(want, search.template_box))
    f.write_text(head + "structure = 'e.toml'\n")
    with pytest.raises(ConfigError, match=r"evolve.structure: .*has no \[random\]"):
        load_evolution(f)
