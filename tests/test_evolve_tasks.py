"""Fitness over tasks (evolve.tasks, aggregate, weights, costs), one ranking, held-out tasks."""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

import pytest

from lmorph.cli import main
from lmorph.errors import ConfigError, LmorphError
from lmorph.evolve import load_evolution
from lmorph.evolve.fitness import OBJECTIVES, Fitness, diagnostics, rank
from lmorph.evolve.search import run_evolution
from lmorph.study.config import load_study
from lmorph.study.evaluate import ClosedLoop
from lmorph.study.frame import StudyRow
from lmorph.study.stats import wilson

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "evolve" / "small.toml"
SUITE = ROOT / "examples" / "evolve" / "suite-small.toml"


def _loop(ok: bool, error: float) -> dict:
    """A closed-loop task's fields: trained, succeeded and held control or not."""
    return ClosedLoop(
        trained=True,
        success=ok,
        held_control=ok,
        lost_control_reason=None if ok else "drift",
        closed_loop_error=None,
        train_nrmse=0.05,
        free_rel_rmse=error,
        max_drift=0.01,
        worst_recovery=None,
        recovery_times=(),
    ).to_json()


def _record(k: int, flat: dict | None = None, tasks: dict | None = None) -> StudyRow:
    """An evolution's network row read by field."""
    row = {"task": f"g0000/i0000/{k:02d}", "variant": "evolve", "family": "grown", "index": k}
    row |= {"seed": k, "network_seed": None, "masses": 20, "springs": 40, "error": None}
    return StudyRow.from_row({**row, **(flat or {}), **({"tasks": tasks} if tasks else {})})


def _rows(outcomes: list[tuple[bool, bool]], work: list[float]) -> list[StudyRow]:
    """Rows of networks on tasks circle and ellipse (success per task), circle's motor work."""
    return [
        _record(
            k,
            tasks={
                "circle": {**_loop(a, 0.1), "motor_work": w},
                "ellipse": _loop(b, 0.3),
            },
        )
        for k, ((a, b), w) in enumerate(zip(outcomes, work, strict=True))
    ]


OUTCOMES = [(True, False), (True, True), (False, False), (True, False)]
WORK = [1.0, 3.0, 2.0, 10.0]


@pytest.mark.parametrize(
    ("aggregate", "weights", "want"),
    [
        ("mean", {}, (3 / 4 + 1 / 4) / 2),
        ("min", {}, 1 / 4),
        ("weighted", {"circle": 3.0}, (3 * 3 / 4 + 1 / 4) / 4),
    ],
)
def test_objectives_aggregate_the_tasks_success_rates(
    aggregate: str, weights: dict, want: float
) -> None:
    sets = [
        f"evolve.tasks={json.dumps(['circle', 'ellipse'])}",
        f"evolve.aggregate={json.dumps(aggregate)}",
        "tasks.circle={kind = 'closed_loop'}",
        "tasks.ellipse={kind = 'closed_loop'}",
        "evolve.costs={'circle.motor_work' = 0.01}",
    ]
    if weights:
        sets.append("evolve.weights={" + ", ".join(f"{k} = {v}" for k, v in weights.items()) + "}")
    evo = load_evolution(SMALL, overrides=sets)
    f = Fitness.of(_rows(OUTCOMES, WORK), evo)
    assert f.success_rate == pytest.approx(want, rel=1e-12)
    assert f.success == 1  # networks that succeeded on every training task
    assert f.cost == pytest.approx(0.01 * statistics.median(WORK))
    want_score = want + 0.1 * 3 / 4 + 0.01 * (1 - 0.1) - 0.01 * 2.5
    assert f.score == pytest.approx(want_score, rel=1e-12)
    assert rank(f.to_json()) == (wilson(want * 4, 4)[0], f.score)  # type: ignore[arg-type]
    # pooling two generations is the fitness of their rows together
    a, b = _rows(OUTCOMES[:2], WORK[:2]), _rows(OUTCOMES[2:], WORK[2:])
    pooled = Fitness.of(a, evo) + Fitness.of(b, evo)
    assert pooled.to_json() == f.to_json()
    assert Fitness.from_state(json.loads(json.dumps(f.state()))) == f
    assert set(OBJECTIVES) >= {"mean", "min", "weighted"}


def test_the_closed_loop_fitness_and_its_rank_are_unchanged_without_tasks() -> None:
    rows = [_record(k, flat=_loop(s, 0.2)) for k, s in enumerate((True, False, True))]
    f = Fitness.of(rows, load_evolution(SMALL))
    assert f == Fitness.of(rows)
    assert f.success_rate == 2 / 3 and "tasks" not in f.to_json()
    assert rank(f.to_json()) == (wilson(2, 3)[0], f.score)
    # earlier runs keep their fingerprints (the value of the code before evolve.tasks)
    assert load_evolution(SMALL).fingerprint == "4c37a0ba89e7acec"
    held = load_evolution(SUITE)
    other = load_evolution(SUITE, overrides=["tasks.figure_eight={kind = 'closed_loop'}"])
    assert held.fingerprint == other.fingerprint  # held-out tasks never decide the history


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        (["evolve.held_out=['circle']"], "both training and held-out"),
        (["evolve.weights={circle = 2.0}"], "aggregate is not 'weighted'"),
        (["evolve.aggregate='weighted'", "evolve.weights={paper = 2.0}"], "weights.paper"),
        (["evolve.costs={'circle.success' = 1.0}"], "not a numeric metric"),
        (["evolve.costs={'nope.motor_work' = 1.0}"], "'nope' is not a training task"),
        (["evolve.tasks=['circle', 'ellipse', 'nope']"], "evolve.tasks[2]: 'nope'"),
        (["evolve.held_out=['figure_eight', 'nope']"], "evolve.held_out[1]: 'nope'"),
        (["evolve.held_out=[]"], "tasks.figure_eight: not named in evolve.tasks or held_out"),
    ],
)
def test_bad_task_settings_are_named(sets: list[str], message: str) -> None:
    with pytest.raises(ConfigError, match=r"suite-small\.toml") as err:
        load_evolution(SUITE, overrides=sets)
    assert message in str(err.value)


def test_bad_task_settings_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    argv = ["evolve", str(SUITE), "-o", str(tmp_path / "x"), "--set", "evolve.held_out=['circle']"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "both training and held-out" in err and "Traceback" not in err


@pytest.mark.slow
def test_held_out_tasks_are_never_evaluated_in_the_search_only_in_the_held_out_study(
    tmp_path: Path,
) -> None:
    sets = [
        "evolve.generations=2",
        "evolve.population=3",
        "evolve.networks=1",
        "evolve.final=2",
        "evolve.final_networks=1",
    ]
    out = tmp_path / "run"
    run_evolution(load_evolution(SUITE, overrides=sets), out, progress=False)
    rows = [json.loads(line) for line in (out / "evaluations.jsonl").read_text().splitlines()]
    counts: dict[str, int] = {}
    for r in rows:
        for name in r.get("tasks", {}):
            counts[name] = counts.get(name, 0) + 1
    assert counts == {"circle": len(rows), "ellipse": len(rows)}  # figure_eight: 0
    assert len(rows) == 2 * 3 + 2
    history = [json.loads(line) for line in (out / "history.jsonl").read_text().splitlines()]
    assert all(set(h["pooled"]["tasks"]) == {"circle", "ellipse"} for h in history)
    # the held-out study: the best genome on the held-out task alone, and it runs
    study = load_study(out / "best" / "study.toml", overrides=["study.networks=1"])
    assert [i.name for i in study.tasks] == ["figure_eight"] and not study.evaluations
    hold = tmp_path / "holdout"
    argv = ["study", str(out / "best" / "study.toml"), "-o", str(hold), "--set", "study.networks=1"]
    assert main([*argv, "--set", "study.families=['grown']"]) == 0
    done = [json.loads(line) for line in (hold / "results.jsonl").read_text().splitlines()]
    assert done and all(set(r["tasks"]) == {"figure_eight"} for r in done)


@pytest.mark.slow
def test_repeats_are_independent_resumable_searches_with_a_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from lmorph import seeds
    from lmorph.evolve.repeats import run_repeats

    sets = ["evolve.generations=1", "evolve.population=2", "evolve.networks=1"]
    evo = load_evolution(SUITE, overrides=[*sets, "evolve.repeats=2"])
    assert evo.fingerprint == load_evolution(SUITE, overrides=sets).fingerprint
    out = tmp_path / "rep"
    first = run_repeats(evo, out, progress=False)
    want = [seeds.child_seed(evo.settings.seed, "evolve.repeat", r) for r in range(2)]
    assert [r["seed"] for r in first.summary["runs"]] == want
    histories = []
    for r in range(2):
        sub = out / f"repeat-{r:02d}"
        meta = json.loads((sub / "evolve.json").read_text())
        assert meta["evolve"]["seed"] == want[r] and meta["evolve"]["repeats"] == 1
        histories.append((sub / "history.jsonl").read_text())
        assert (sub / "best" / "study.toml").exists()
    assert histories[0] != histories[1]  # their own seed streams
    rates = [res.best["fitness"]["success_rate"] for res in first.results]
    d = first.summary["best_success_rate"]
    assert (d["n"], d["min"], d["max"]) == (2, min(rates), max(rates))
    # the held-out study of repeat 0, then the same command again: nothing re-evaluated, and
    # the summary gives the held-out rates of the repeats whose study was run
    sub = out / "repeat-00"
    argv = ["study", str(sub / "best" / "study.toml"), "-o", str(sub / "holdout")]
    assert main([*argv, "--set", "study.networks=2", "--set", "study.families=['grown']"]) == 0
    study = json.loads((sub / "holdout" / "summary.json").read_text())
    rate = study["tasks"]["figure_eight"]["default/grown"]["success"]["rate"]
    again = run_repeats(evo, out, progress=False)
    assert [res.ran for res in again.results] == [0, 0]
    cli = ["evolve", str(SUITE), "-o", str(out), "--repeats", "2", "--workers", "1"]
    assert main([*cli, *(x for s in sets for x in ("--set", s))]) == 0  # resumes: nothing new
    assert capsys.readouterr().out.count("0 evaluations run now") == 2
    assert [r["holdout"] for r in again.summary["runs"]] == [{"figure_eight": rate}, None]
    assert again.summary["holdout_success_rate"]["figure_eight"]["n"] == 1
    assert json.loads((out / "repeats.json").read_text())["runs"] == again.summary["runs"]


def test_repeats_on_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["evolve", str(SMALL), "-o", str(tmp_path / "r"), "--repeats", "0"]
    assert main(argv) == 2
    assert "--repeats 0: must be >= 1" in capsys.readouterr().err


def test_one_search_refuses_an_evolution_of_several_repeats(tmp_path: Path) -> None:
    evo = load_evolution(SMALL, overrides=["evolve.repeats=3"])
    with pytest.raises(ConfigError, match=r"evolve\.repeats = 3: run the repeats"):
        run_evolution(evo, tmp_path / "x", progress=False)
    assert not (tmp_path / "x").exists()
    assert evo.repeat(2).settings.repeats == 1 and evo.repeat(2).name == "small-r02"


def test_a_cost_on_the_dynamic_arms_peak_torque_is_taken_off_the_score(tmp_path: Path) -> None:
    sets = [
        "evolve.generations=1",
        "evolve.population=2",
        "evolve.networks=2",
        "evolve.tasks=['dyn']",
        "evolve.held_out=[]",
        "tasks={dyn = {kind = 'closed_loop', physics = {arm = 'dynamic', motor_gain = 1000.0, "
        "torque_limit = 300.0}}}",
        "evolve.costs={'dyn.peak_torque' = 0.001}",
    ]
    out = tmp_path / "dyn"
    run_evolution(load_evolution(SUITE, overrides=sets), out, progress=False)
    rows = [json.loads(line) for line in (out / "history.jsonl").read_text().splitlines()]
    for r in rows:
        torques = [n["tasks"]["dyn"]["peak_torque"] for n in r["networks"]]
        assert all(t is not None and t > 0 for t in torques)
        p = r["pooled"]
        assert p["costs"]["dyn.peak_torque"]["median"] == pytest.approx(statistics.median(torques))
        assert p["cost"] == pytest.approx(0.001 * statistics.median(torques))
        n = p["networks"]
        free = p["success_rate"] + 0.1 * p["held"] / n + 0.01 * (1 - min(p["median_error"], 1))
        assert p["score"] == pytest.approx(free - (n - p["feasible"]) / n - p["cost"])


def test_diagnostics_are_the_medians_of_what_the_tasks_declare() -> None:
    # the closed loop: each number it records, the pose sensitivities as the list of their two
    # medians, the derived pose_sensitivity_min; no rate (success, held_control, trained)
    pairs = [(1.0, 4.0), (3.0, 2.0), (5.0, 9.0)]
    rows = [
        _record(k, flat={**_loop(True, 0.1 * (k + 1)), "pose_sensitivity": list(p)})
        for k, p in enumerate(pairs)
    ]
    d = diagnostics(rows, load_evolution(SMALL))
    assert d["pose_sensitivity"] == [3.0, 4.0]
    assert d["pose_sensitivity_min"] == statistics.median(min(p) for p in pairs) == 2.0
    assert d["free_rel_rmse"] == pytest.approx(0.2) and d["masses"] == 20
    assert not {"success", "held_control", "trained"} & set(d)
    # a reservoir task trained on: its numbers (not its rate, not its noise curve)
    evo = load_evolution(SMALL, overrides=["evolve.tasks=['narma10']"])
    nmse = [0.5, 0.2, 0.9]
    fields = [
        {
            "narma10_nmse": v,
            "narma10_train_nmse": v / 2,
            "narma10_noise_limit": 1.0,
            "narma10_plain_nmse": 2 * v,
            "narma10_noise_nmse": [v, v],
            "narma10_error": None,
        }
        for v in nmse
    ]
    d = diagnostics([_record(k, tasks={"narma10": f}) for k, f in enumerate(fields)], evo)
    assert d == {
        "masses": 20,
        "springs": 40,
        "narma10_nmse": 0.5,
        "narma10_noise_limit": 1.0,
        "narma10_plain_nmse": 1.0,
    }


def test_archive_descriptors_are_the_diagnostics_of_the_evolutions_tasks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mape = ROOT / "examples" / "evolve" / "map-elites-small.toml"
    sets = ["evolve.tasks=['narma10']", "archive.ranges=[[10.0, 60.0], [0.0, 1.0]]"]
    with pytest.raises(ConfigError, match=r"map-elites-small\.toml: archive\.descriptors") as e:
        load_evolution(mape, overrides=sets)  # the default pose_sensitivity_min: no closed loop
    assert "'pose_sensitivity_min'" in str(e.value) and "narma10_nmse" in str(e.value)
    evo = load_evolution(mape, overrides=[*sets, "archive.descriptors=['springs', 'narma10_nmse']"])
    assert evo.file.archive.descriptors == ("springs", "narma10_nmse")
    capsys.readouterr()
    assert main(["evolve", str(mape), "-o", str(tmp_path / "o"), "--set", sets[0]]) == 2
    err = capsys.readouterr().err
    assert "archive.descriptors: unknown descriptor 'pose_sensitivity_min'" in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def _grown_row(spec: Any) -> dict[str, Any]:
    """A stand-in for a network's evaluation, decided by its grown network alone (cheap, and
    a function of the genome and the seed like the real one): the scheduling under test does
    not look inside rows."""
    from lmorph.growth import grow_network

    ident = {
        "task": spec.task,
        "variant": spec.variant,
        "family": spec.family,
        "index": spec.index,
        "seed": spec.seed,
    }
    if spec.experiment is None:
        return {**ident, "error": spec.invalid or "no experiment"}
    try:
        net = grow_network(spec.experiment.with_seed(spec.seed))
    except LmorphError as exc:
        return {**ident, "error": str(exc)}
    return {
        **ident,
        "error": None,
        "trained": True,
        "success": net.n_springs % 3 != 0,
        "held_control": net.n_masses % 2 == 0,
        "lost_control_reason": None,
        "closed_loop_error": None,
        "train_nrmse": None,
        "free_rel_rmse": net.n_masses / 100,
        "max_drift": None,
        "worst_recovery": None,
        "recovery_times": None,
        "masses": net.n_masses,
        "springs": net.n_springs,
    }


def test_repeats_run_side_by_side_each_as_alone_and_resume_after_a_kill(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Repeats driven together on one executor: generation 0 of every repeat is submitted
    before any repeat's generation 1 (side by side, not one after another); killed in the
    middle of a generation and rerun, every repeat's history equals that repeat run alone."""
    import lmorph.evolve.search as search
    from lmorph.evolve.repeats import run_repeats
    from lmorph.study.executors import SerialExecutor

    monkeypatch.setattr(search, "_eval_row", _grown_row)
    sets = ["evolve.generations=2", "evolve.population=3", "evolve.networks=1"]
    final = ["evolve.final=1", "evolve.final_networks=1"]
    evo = load_evolution(SMALL, overrides=[*sets, *final, "evolve.repeats=2"])
    alone, best = [], []
    for r in range(2):
        res = run_evolution(evo.repeat(r), tmp_path / f"alone-{r}", progress=False, report=False)
        alone.append((tmp_path / f"alone-{r}" / "history.jsonl").read_text())
        best.append(res.best["key"])
    assert len(set(alone)) == 2

    class Killed(SerialExecutor):
        """Records the tasks submitted; raises KeyboardInterrupt at submission ``at``."""

        def __init__(self, at: int | None) -> None:
            self.at, self.tasks = at, []

        def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Any:
            if len(self.tasks) == self.at:
                raise KeyboardInterrupt
            self.tasks.append(args[0].task)
            return super().submit(fn, *args, **kwargs)

    out = tmp_path / "together"
    killed = Killed(at=8)  # in generation 1: both repeats' 6 of generation 0, then 2 more
    with pytest.raises(KeyboardInterrupt):
        run_repeats(evo, out, executor=killed, progress=False, report=False)
    assert [t[:5] for t in killed.tasks] == ["g0000"] * 6 + ["g0001"] * 2
    assert not (out / "repeats.json").exists()
    again = Killed(at=None)
    res = run_repeats(evo, out, executor=again, progress=False, report=False)
    assert sum(r.ran for r in res.results) == 2 * (2 * 3 + 1) - 8 == len(again.tasks)
    for r in range(2):
        assert (out / f"repeat-{r:02d}" / "history.jsonl").read_text() == alone[r]
    assert [x.best["key"] for x in res.results] == best
    assert [run["best"]["key"] for run in res.summary["runs"]] == best


def test_repeats_summarise_a_generator_search_by_its_own_family(tmp_path: Path) -> None:
    """A generator search's held-out study has the paper grammar's networks as ``grown`` and the
    tuned generator's as its family: repeats.json's held-out rates are the family's (the body
    searched), a grammar search's the grown networks'."""
    from lmorph.evolve.repeats import summarize_repeats
    from lmorph.evolve.search import EvolutionResult

    tasks = {"offset": {"default/grown": {"success": {"rate": 0.1}}}}
    tasks["offset"]["default/uniform"] = {"success": {"rate": 0.4}}
    holdout = tmp_path / "repeat-00" / "holdout"
    holdout.mkdir(parents=True)
    (holdout / "summary.json").write_text(json.dumps({"tasks": tasks}))
    fitness = {"success_rate": 0.5, "success": 1, "networks": 2}
    best = {"key": "k", "origin": "final", "generation": 1, "fitness": fitness, "score": 0.5}
    res = EvolutionResult(tmp_path / "repeat-00", 1, 2, 0, best, {})
    gen = ROOT / "examples" / "evolve" / "suite-generator.toml"
    for path, want in ((gen, 0.4), (ROOT / "examples" / "evolve" / "suite.toml", 0.1)):
        summary = summarize_repeats(load_evolution(path), tmp_path, [res])
        assert summary["runs"][0]["holdout"] == {"offset": want}, path.name
