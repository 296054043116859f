"""Every shipped example loads with its command's loader; every example experiment runs through
``lmorph run``; the evolved grammar of docs/evolution.md holds where the paper's does not."""

from __future__ import annotations

from pathlib import Path

import pytest

from lmorph.cli import main

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
EXPERIMENTS = sorted(EXAMPLES.glob("*/experiment.toml"))


def _load(path: Path) -> object:
    """The loader of the command that reads ``path``, chosen by its top-level tables."""
    from lmorph.config import load_experiment
    from lmorph.evolve.config import load_evolution
    from lmorph.io.tomlio import load_toml
    from lmorph.study import load_study

    table = load_toml(path)
    if "evolve" in table:
        return load_evolution(path)
    if "study" in table:
        return load_study(path)
    if set(table) <= {"random"}:  # a generator genome (examples/evolve/*-best.toml)
        from lmorph.evolve.generator import generator_from_random

        return generator_from_random("uniform", table["random"])
    if set(table) <= {"lsystem", "turtle"}:  # a grammar, and how the studio draws it
        from lmorph.lsystem import Grammar
        from lmorph.lsystem.turtle import turtle_section

        turtle_section(table, str(path))
        return Grammar.from_table(table["lsystem"])
    return load_experiment(path)


@pytest.mark.parametrize(
    "path", sorted(EXAMPLES.rglob("*.toml")), ids=lambda p: str(p.relative_to(EXAMPLES))
)
def test_every_example_file_loads(path: Path) -> None:
    assert _load(path) is not None


def test_the_examples_are_found() -> None:
    names = {p.parent.name for p in EXPERIMENTS}
    assert {"paper", "improved", "anchored", "evolved"} <= names


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: p.parent.name)
def test_every_example_experiment_runs(path: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["run", str(path), "-o", str(out), "--no-animation"]) == 0
    assert (out / "metrics.json").is_file() and (out / "report.html").is_file()
    assert "control" in capsys.readouterr().out


def test_the_evolved_example_is_the_holdout_variant() -> None:
    # examples/evolved/experiment.toml is the "ga_cma" variant of the held-out answer
    from lmorph.config import load_experiment
    from lmorph.study import load_study

    study = load_study(EXAMPLES / "evolve" / "answer-holdout.toml")
    example = load_experiment(EXAMPLES / "evolved" / "experiment.toml")
    assert {**study.variants["ga_cma"], "seed": example.config.seed} == example.raw


@pytest.mark.slow
def test_the_evolved_grammar_holds_where_the_paper_grammar_does_not(tmp_path: Path) -> None:
    # docs/evolution.md: on held-out seeds the evolved grammar's networks succeed about 9 times
    # in 10, the paper grammar's less than once; here the first 10 networks of the answer's study
    from lmorph.io.tomlio import load_toml
    from lmorph.study import build_study, run_study

    path = EXAMPLES / "evolve" / "answer-holdout.toml"
    study = build_study(
        load_toml(path),
        str(path),
        path.parent,
        overrides=["study.networks=10", 'study.families=["grown"]', "study.contrasts=[]"],
    )
    rows = run_study(study, tmp_path / "holdout", progress=False, report=False).rows
    variants = ("ga_cma", "paper")
    success = {v: sum(r["success"] for r in rows if r["variant"] == v) for v in variants}
    assert success["ga_cma"] >= max(6, success["paper"] + 4), success
    sizes = [(r["masses"], r["springs"]) for r in rows if r["variant"] == "ga_cma"]
    assert all(16 <= m <= 22 and 36 <= s <= 50 for m, s in sizes), sizes
