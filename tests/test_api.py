"""The Python façade (docs/api.md): lazy, typed, the same numbers as the CLI's seams."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import lmorph
from lmorph.config import build_experiment, load_experiment
from lmorph.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
SMALL_STUDY = ROOT / "examples" / "study" / "small.toml"


def test_import_lmorph_loads_no_numerical_library() -> None:
    code = (
        "import sys, lmorph\n"
        "assert callable(lmorph.__getattr__)\n"
        "heavy = ('numpy', 'scipy', 'numba', 'matplotlib', 'pydantic', 'pandas')\n"
        "print('LOADED', [m for m in heavy if m in sys.modules])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "LOADED []" in out.stdout


def test_every_public_name_resolves_and_all_is_complete() -> None:
    assert set(lmorph.__all__) == {"__version__", *lmorph._EXPORTS}
    for name in lmorph.__all__:
        assert getattr(lmorph, name) is not None, name
    assert set(lmorph.__all__) <= set(dir(lmorph))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = lmorph.nope  # type: ignore[attr-defined]


def test_study_and_evolve_are_packages_and_functions() -> None:
    import lmorph.evolve.search  # the submodules bind the package names: still callable
    import lmorph.study.runner

    assert callable(lmorph.study) and callable(lmorph.evolve)
    assert lmorph.study.run_study is lmorph.study.runner.run_study
    assert lmorph.evolve.run_evolution is lmorph.evolve.search.run_evolution


def test_with_overrides_is_the_same_as_set() -> None:
    base = load_experiment()
    by_value = base.with_overrides({"learning.cycles": 3, "perturbation.0.start": 12.5})
    by_text = load_experiment(overrides=["learning.cycles=3", "perturbation.0.start=12.5"])
    assert by_value.config == by_text.config
    assert base.with_overrides(["learning.cycles=3"]).config.learning.cycles == 3
    assert base.config.learning.cycles != 3  # the original is unchanged
    assert (
        base.with_seed(5).seed == 5 and base.with_seed(5).config == build_experiment(seed=5).config
    )


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"learning.cycles": -1}, "learning.cycles"),
        ({"learning.nope": 1}, "learning.nope"),
        ({"perturbation.9.start": 1.0}, "no such list item"),
        ({"seed.x": 1}, "seed: is not a table"),
    ],
)
def test_with_overrides_names_the_bad_key(overrides: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_experiment().with_overrides(overrides)


def test_run_in_memory_equals_the_run_with_the_seed_in_the_file(tmp_path: Path) -> None:
    exp = load_experiment().with_overrides(
        {"learning.cycles": 1, "exploitation.free_cycles": 1, "perturbation": []}
    )
    res = exp.run(seed=9)
    assert res.path is None and res.network.to_json() == lmorph.grow(exp, seed=9).to_json()
    assert res.recording is res.control.exploitation
    assert res.metrics.held_control == (not res.metrics.lost_control)
    assert res.metrics_json == {"seed": 9, **res.metrics.to_json()}
    on_disk = exp.with_seed(9).run(out=tmp_path / "run", animation=False)
    assert json.loads((tmp_path / "run" / "metrics.json").read_text()) == res.metrics_json
    assert on_disk.path == tmp_path / "run"


@pytest.mark.slow
def test_a_study_in_memory_has_the_rows_of_the_study_folder(tmp_path: Path) -> None:
    overrides = ["study.networks=1", "study.evaluations=['closed_loop', 'narma10']"]
    mem = lmorph.study(SMALL_STUDY, workers=1, overrides=overrides)
    assert mem.path is None and not any(tmp_path.iterdir())
    disk = lmorph.study(SMALL_STUDY, workers=1, overrides=overrides, out=tmp_path / "s")
    again = lmorph.study(SMALL_STUDY, workers=1, overrides=overrides, out=tmp_path / "s")
    assert (again.ran, again.resumed) == (0, len(disk.rows))

    def strip(rows: list[dict]) -> list[dict]:
        return [{k: v for k, v in r.items() if k != "time_s"} for r in rows]

    assert strip(mem.rows) == strip(disk.rows) == strip(again.rows)
    assert (tmp_path / "s" / "summary.json").exists()

    records = mem.records
    for rec, row in zip(records, mem.rows, strict=True):
        assert (rec.task, rec.family, rec.index, rec.seed) == (
            row["task"],
            row["family"],
            row["index"],
            row["seed"],
        )
        assert rec.held_control is row["held_control"] and rec.success is row["success"]
        assert rec.benchmarks["narma10"].nmse == row["narma10_nmse"]
        assert "volterra" not in rec.benchmarks

    df = mem.to_frame()
    assert len(df) == len(mem.rows) and list(df.columns) == list(mem.rows[0])
    dtypes = {k: str(v) for k, v in df.dtypes.items()}
    assert dtypes["index"] == dtypes["seed"] == "int64"
    assert dtypes["masses"] == dtypes["springs"] == dtypes["network_seed"] == "Int64"
    assert dtypes["variant"] == dtypes["family"] == "category"
    assert dtypes["held_control"] == dtypes["success"] == dtypes["trained"] == "boolean"
    assert dtypes["task"] == dtypes["narma10_error"] == "string"
    for key in ("train_nrmse", "free_rel_rmse", "readout_norm", "narma10_nmse", "time_s"):
        assert dtypes[key] == "float64", key
    assert set(df["family"].cat.categories) == {"grown", "delaunay", "uniform"}
    grown = df[df["family"] == "grown"]
    assert grown["network_seed"].isna().all() and df["network_seed"].notna().sum() == 2
    assert df["held_control"].sum() == sum(r["held_control"] for r in mem.rows)
    assert df["narma10_nmse"].tolist() == [r["narma10_nmse"] for r in mem.rows]


def test_to_frame_types_missing_values() -> None:
    from lmorph.study.frame import to_frame

    rows = [
        {"task": "a/grown/0", "variant": "a", "family": "grown", "index": 0, "seed": 1,
         "network_seed": None, "masses": None, "springs": None, "error": "no network",
         "trained": False, "success": False, "held_control": False,
         "lost_control_reason": "grow", "train_nrmse": None, "time_s": 0.1},
        {"task": "a/uniform/0", "variant": "a", "family": "uniform", "index": 0, "seed": 1,
         "network_seed": 2**62, "masses": 12, "springs": 30, "error": None,
         "trained": True, "success": True, "held_control": True,
         "lost_control_reason": None, "train_nrmse": 0.01, "time_s": 0.2},
    ]  # fmt: skip
    df = to_frame(rows)
    assert df["network_seed"].iloc[1] == 2**62  # 63-bit seeds kept exactly
    assert df["masses"].isna().iloc[0] and df["masses"].iloc[1] == 12
    assert df["train_nrmse"].isna().iloc[0] and df["train_nrmse"].iloc[1] == 0.01
    assert df["error"].isna().iloc[1] and df["error"].iloc[0] == "no network"
    assert str(df["success"].dtype) == "boolean" and df["success"].tolist() == [False, True]


def test_to_frame_without_pandas_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    from lmorph.study.frame import to_frame

    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ConfigError, match=r"lmorph\[frame\]"):
        to_frame([])


def test_to_frame_flattens_a_suite_studys_task_instances() -> None:
    # the shape of a suite study's row (Evaluation.to_row: "tasks" holds each instance's fields)
    from lmorph.study.frame import StudyRow, to_frame

    base = {"variant": "v", "family": "grown", "index": 0, "seed": 5, "network_seed": None,
            "masses": 19, "springs": 43, "error": None, "time_s": 1.0}  # fmt: skip
    rows = [
        {**base, "task": "v/grown/0", "tasks": {
            "paper": {"trained": True, "success": True, "free_rel_rmse": 0.01,
                      "recovery_times": [2.5, None], "lost_control_reason": None},
            "arm_narma10": {"success": False, "nmse": 0.4, "steps": 3000}}},
        {**base, "task": "v/grown/1", "index": 1, "tasks": {
            "paper": {"trained": False, "success": False, "free_rel_rmse": None,
                      "recovery_times": None, "lost_control_reason": "diverged"},
            "arm_narma10": {"success": True, "nmse": 0.1, "steps": 3000}}},
    ]  # fmt: skip
    df = to_frame(rows)
    assert "tasks" not in df.columns
    dtypes = {k: str(v) for k, v in df.dtypes.items()}
    assert dtypes["paper.success"] == dtypes["arm_narma10.success"] == "boolean"
    assert dtypes["paper.free_rel_rmse"] == dtypes["arm_narma10.nmse"] == "float64"
    assert dtypes["paper.lost_control_reason"] == "string"
    assert dtypes["paper.recovery_times"] == "object" and dtypes["arm_narma10.steps"] == "Int64"
    assert df["arm_narma10.success"].tolist() == [False, True]
    assert df["paper.free_rel_rmse"].isna().tolist() == [False, True]
    rec = StudyRow.from_row(rows[0])
    assert rec.tasks["arm_narma10"]["nmse"] == 0.4 and rec.closed_loop is None


def test_a_spec_carries_a_validated_experiment_that_pickles() -> None:
    # an EvaluationSpec holds the Experiment; pickled (as to a worker) it evaluates the same
    import pickle

    from lmorph.study import EvaluationSpec, evaluate, evaluation_experiment

    table = {k: v for k, v in load_experiment().raw.items() if k != "seed"}
    exp, why = evaluation_experiment(table)
    assert exp is not None and why is None and exp.source == "<evaluation>"
    back = pickle.loads(pickle.dumps(exp))
    assert (back.config, back.raw, back.source) == (exp.config, exp.raw, exp.source)
    assert back.grammar.axiom == exp.grammar.axiom and back.growth_file[1:] == exp.growth_file[1:]
    assert len(pickle.dumps(exp)) < 20_000  # the tables, not the compiled grammar or the path
    # with_seed changes the seed alone: the same as a whole build with that seed
    seeded, whole = exp.with_seed(77), build_experiment(table, "<evaluation>", seed=77)
    assert (seeded.config, seeded.raw) == (whole.config, whole.raw) and exp.seed == 38
    with pytest.raises(ConfigError, match=r"<evaluation>: seed: must be a whole number"):
        exp.with_seed(-1)
    spec = EvaluationSpec(experiment=exp, seed=5, family="delaunay", evaluations=())
    rows = [evaluate(s).to_row() for s in (spec, pickle.loads(pickle.dumps(spec)))]
    for r in rows:
        r.pop("time_s")
    assert rows[0] == rows[1] and rows[0]["masses"] == lmorph.grow(exp, seed=5).n_masses


def test_a_spec_whose_experiment_does_not_validate_is_an_error_row() -> None:
    from lmorph.study import EvaluationSpec, evaluate, evaluation_experiment

    exp, why = evaluation_experiment({"learning": {"cycles": -1}})
    assert exp is None and why is not None
    assert why.startswith("ConfigError: <evaluation>: learning.cycles")
    row = evaluate(EvaluationSpec(experiment=None, invalid=why, seed=3)).to_row()
    assert row["error"] == why and row["masses"] is None and row["trained"] is False
