"""The task registry (lmorph.tasks): a plug-in task seen everywhere, study files naming task
instances, the suite's new tasks against independent truths (a torque-capped motor, the
figure-eight's crossing, the multitask readout against a direct fit)."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lmorph import tasks
from lmorph.cli import main
from lmorph.errors import ConfigError
from lmorph.study import build_study, run_study

ROOT = Path(__file__).resolve().parents[1]

# a short closed loop: a 4 s circle of radius 2, one training and one free cycle, no blows
SHORT = {
    "perturbation": [],
    "trajectory": {"period": 4.0, "radius": 2.0},
    "learning": {"cycles": 1.0},
    "exploitation": {"free_cycles": 1.0},
}

TOY = '''
"""A toy task from outside lmorph: springs per mass, success when above a threshold."""
from lmorph.tasks import MetricSpec, Task, TaskConfig


class Toy(TaskConfig):
    threshold: float = 1.0


def run(network, experiment, seed, config, context):
    ratio = network.n_springs / network.n_masses
    return {"success": ratio > config.threshold, "springs_per_mass": ratio}


def make():
    return Task(
        name="toy",
        description="springs per mass above a threshold",
        config=Toy,
        run=run,
        metrics=(
            MetricSpec("success", "more springs than masses", "rate", "max"),
            MetricSpec("springs_per_mass", "springs per mass", "count", "max"),
        ),
        needs_arm=False,
    )
'''


@pytest.fixture
def toy_distribution(tmp_path, monkeypatch):
    """A distribution on sys.path (a module and its *.dist-info with an entry point), nothing
    installed; the registry looks at the entry points again, and forgets the toy after."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "toy_task.py").write_text(TOY, encoding="utf-8")
    info = site / "toy_task-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: toy-task\nVersion: 0.1\n", encoding="utf-8"
    )
    (info / "entry_points.txt").write_text(
        "[lmorph.tasks]\ntoy = toy_task:make\n", encoding="utf-8"
    )
    monkeypatch.syspath_prepend(str(site))
    tasks.unregister("toy")
    tasks.reload_entry_points()
    yield site
    tasks.unregister("toy")
    tasks.reload_entry_points()


def test_builtin_tasks_declare_their_metrics() -> None:
    names = tasks.names()
    for name in ("closed_loop", "narma10", "volterra", "arm_narma10", "multitask"):
        assert name in names
    for t in tasks.tasks():
        assert t.metric(t.success).kind == "rate"
        assert all(m.direction in ("max", "min") for m in t.metrics)
    inst = tasks.make("closed_loop", physics={"arm": "dynamic"})
    assert inst.config.overrides() == {"physics": {"arm": "dynamic"}}
    with pytest.raises(ConfigError, match=r"task 'closed_loop'.*trajectry: unknown key"):
        tasks.make("closed_loop", trajectry={})
    with pytest.raises(ConfigError, match=r"unknown task 'nope' \(registered: closed_loop"):
        tasks.get("nope")


def test_entry_point_task_in_cli_study_summary_and_report(
    toy_distribution, tmp_path, capsys
) -> None:
    assert main(["tasks", "--json"]) == 0
    listed = {t["name"]: t for t in json.loads(capsys.readouterr().out)}
    assert listed["toy"]["description"] == "springs per mass above a threshold"
    assert listed["toy"]["metrics"][0] == {
        "name": "success",
        "label": "more springs than masses",
        "kind": "rate",
        "direction": "max",
        "tested": True,
    }
    assert {"closed_loop", "narma10", "volterra"} <= set(listed)
    assert main(["tasks"]) == 0
    assert "toy: springs per mass above a threshold" in capsys.readouterr().out

    table = {
        "study": {
            "networks": 3,
            "seed": 5,
            "families": ["grown", "uniform"],
            "tasks": ["toy", "strict"],
        },
        "tasks": {"strict": {"kind": "toy", "threshold": 1.7}},
    }
    study = build_study(table, "<toy>")
    assert [i.kind for i in study.tasks] == ["toy", "toy"] and study.evaluations == ()
    result = run_study(study, tmp_path / "out", progress=False)
    for row in result.rows:
        ratio = row["springs"] / row["masses"]
        assert row["tasks"]["toy"] == {"success": ratio > 1.0, "springs_per_mass": ratio}
        assert row["tasks"]["strict"]["success"] == (ratio > 1.7)
        assert "success" not in row  # named tasks' fields stay under "tasks"
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    for name, threshold in (("toy", 1.0), ("strict", 1.7)):
        for fam in ("grown", "uniform"):
            rows = [r for r in result.rows if r["family"] == fam]
            k = sum(r["springs"] / r["masses"] > threshold for r in rows)
            got = summary["tasks"][name][f"default/{fam}"]
            assert got["success"]["k"] == k and got["success"]["n"] == 3
            assert got["success"]["low"] <= got["success"]["rate"] <= got["success"]["high"]
            assert got["springs_per_mass"]["n"] == 3
    assert {c["task"] for c in summary["task_comparisons"]} == {"toy", "strict"}
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert "<h2>Tasks</h2>" in page and "<td class='l'>strict</td>" in page


def test_study_file_task_errors_name_the_task_and_key() -> None:
    def err(table):
        with pytest.raises(ConfigError) as e:
            build_study(table, "s.toml")
        return str(e.value)

    assert "s.toml: study.tasks[0]: 'figure8' is neither a [tasks.figure8] table" in err(
        {"study": {"tasks": ["figure8"]}}
    )
    assert "s.toml: tasks.f8.kind: unknown task 'closed-loop'" in err(
        {"study": {"tasks": ["f8"]}, "tasks": {"f8": {"kind": "closed-loop"}}}
    )
    assert "s.toml: tasks.f8.kind: missing" in err(
        {"study": {"tasks": ["f8"]}, "tasks": {"f8": {"trajectory": {}}}}
    )
    assert "s.toml: tasks.other: not named in study.tasks" in err(
        {"study": {"tasks": ["closed_loop"]}, "tasks": {"other": {"kind": "closed_loop"}}}
    )
    assert "s.toml: tasks.n.wash: unknown key" in err(
        {"study": {"tasks": ["n"]}, "tasks": {"n": {"kind": "arm_narma10", "wash": 1.0}}}
    )
    # the task's experiment is validated too, naming the task
    msg = err(
        {
            "study": {"tasks": ["dyn"]},
            "tasks": {"dyn": {"kind": "closed_loop", "physics": {"arm": "hydraulic"}}},
        }
    )
    assert "tasks.dyn" in msg and "physics.arm" in msg
    assert (
        "s.toml: study.evaluations: 'closed_loop' and 'arm_narma10' both write the row field "
        "'success'" in err({"study": {"evaluations": ["arm_narma10", "closed_loop"]}})
    )
    assert "unknown task 'narma' (registered" in err({"study": {"evaluations": ["narma"]}})


def test_motor_work_and_peak_torque_of_a_torque_capped_motor() -> None:
    """The arm alone, elbow held by a strong motor, shoulder motor capped at 40: the shoulder
    accelerates at a constant rate (the cap over the rigid arm's inertia), so its work is
    ½·τ·T·ω(T), the kinetic energy of the rotation, and the peak torque is the cap."""
    from lmorph.physics import PhysicsConfig, simulate
    from lmorph.tasks.closed_loop import motor_load
    from tests.helpers import random_network

    arm_only = random_network(1, n_free=0, anchors=0)
    config = PhysicsConfig(arm="dynamic", torque_limit=(40.0, 1e5))
    n = 1000
    rec = simulate(arm_only, n, config=config, v_pre=(0.5, 0.0))
    omega = np.asarray(rec.omega)
    assert omega[-1, 0] < 0.5  # still saturated
    np.testing.assert_allclose(np.diff(omega[:, 0]), omega[1, 0], rtol=1e-6)  # linear
    work, peak = motor_load(rec.torque, rec.omega, config.dt)
    assert peak == 40.0
    t_end = n * config.dt
    # continuous ½·τ·T·ω(T); the step sum Σ τ·ω(t_i+1)·dt is (n + 1)/n of it
    assert work == pytest.approx(0.5 * 40.0 * t_end * omega[-1, 0], rel=2.0 / n)
    # a kinematic arm records no torque; the work of a motor at rest is zero
    zero = simulate(arm_only, 10, config=config)
    assert motor_load(zero.torque, zero.omega, config.dt) == (0.0, 0.0)


def test_figure_eight_crosses_itself_so_the_pose_alone_cannot_steer() -> None:
    """The figure-eight passes its centre twice per cycle in different directions: the
    guided joint velocities at the two passes differ at the same pose, which a readout of
    the pose alone cannot give (the task needs memory)."""
    from lmorph.config import build_experiment

    inst = tasks.make("closed_loop", trajectory={"kind": "figure-eight", "center": [0.0, 15.0]})
    from lmorph.tasks.closed_loop import task_experiment

    exp = task_experiment(build_experiment({}, seed=1), inst.config)
    traj = exp.trajectory()
    assert traj.kind == "figure-eight"
    t = np.linspace(0.0, traj.period, 4001)[:-1]
    p = traj.at_time(t)
    centre = np.array([0.0, 15.0])
    near = np.flatnonzero(np.linalg.norm(p - centre, axis=1) < 0.05)
    # two separate visits of the centre per cycle
    visits = np.split(near, np.flatnonzero(np.diff(near) > 10) + 1)
    if len(visits) == 3:  # the first and last are one visit across the cycle's end
        visits = [np.concatenate([visits[2], visits[0]]), visits[1]]
    assert len(visits) == 2
    v = np.gradient(p, t, axis=0)
    v1, v2 = (v[vis[np.argmin(np.linalg.norm(p[vis] - centre, axis=1))]] for vis in visits)
    cos = float(v1 @ v2 / (np.linalg.norm(v1) * np.linalg.norm(v2)))
    assert cos < math.cos(math.radians(30))  # crossing, not touching


def test_multitask_readout_against_a_direct_fit() -> None:
    """The second readout's NMSE equals a direct least-squares fit (lstsq with a bias column
    on the same rows) of a NARMA-10 computed here term by term."""
    from lmorph.config import build_experiment
    from lmorph.experiment import grow_network
    from lmorph.tasks import TaskContext
    from lmorph.tasks.closed_loop import control_run, task_experiment

    exp = build_experiment({**SHORT, "learning": {"cycles": 3.0}}, seed=3)
    net = grow_network(exp)
    inst = tasks.make("multitask", step=0.05)
    ctx = TaskContext()
    fields = inst.task.run(net, exp, 3, inst.config, ctx)
    assert ctx.made == 1 and ctx.hits >= 1  # one control run for both readouts
    res = control_run(net, task_experiment(exp, inst.config), ctx)
    every = 50
    tr, ex = res.training, res.exploitation
    first = res.train_guidance.approach_steps + exp.control.learning.washout
    rows_t = np.arange(first, tr.lengths.shape[0] - 1)
    n_ex = min(ex.lengths.shape[0] - 1, res.lam.shape[0])
    rows_e = np.arange(np.flatnonzero(res.lam[:n_ex] == 0.0)[0], n_ex)
    a_t = np.asarray(tr.angles)[rows_t, 0]
    lo, hi = a_t.min(), a_t.max()

    def narma(angle):
        u = np.clip(0.25 * (angle - lo) / (hi - lo), 0, 0.25)[::every]
        y = [0.0] * 10
        for k in range(len(u)):
            hist = y[-10:]
            uk10 = u[k - 10] if k >= 10 else 0.0
            uk1 = u[k - 1] if k >= 1 else 0.0
            y.append(0.3 * hist[-1] + 0.05 * hist[-1] * sum(hist) + 1.5 * uk10 * uk1 + 0.1)
        return np.repeat(np.array(y[10:]), every)[: len(angle)]

    # fitted and scored at the NARMA clock's samples
    y_t, y_e = narma(a_t)[::every], narma(np.asarray(ex.angles)[rows_e, 0])[::every]
    x_t = np.asarray(tr.lengths)[rows_t[::every]]
    x_e = np.asarray(ex.lengths)[rows_e[::every]]
    mu = x_t.mean(axis=0)
    w, *_ = np.linalg.lstsq(np.column_stack([x_t - mu, np.ones(len(x_t))]), y_t, rcond=None)
    pred = np.column_stack([x_e - mu, np.ones(len(x_e))]) @ w
    direct = float(np.mean((pred - y_e) ** 2) / np.var(y_e))
    assert fields["narma_nmse"] == pytest.approx(direct, rel=1e-4)
    assert fields["control_success"] == bool(
        tasks.make("closed_loop").task.run(net, exp, 3, tasks.make("closed_loop").config, ctx)[
            "success"
        ]
    )


@pytest.mark.slow
def test_small_suite_study_end_to_end(tmp_path) -> None:
    """A suite of three task instances and one flat evaluation on one network per family:
    rows, summary and report, and a rerun resumes."""
    text = textwrap.dedent(
        """
        [study]
        networks = 1
        seed = 4
        families = ["grown", "delaunay"]
        evaluations = ["closed_loop"]
        tasks = ["circle", "eight", "arm_narma10"]

        [experiment]
        perturbation = []
        trajectory = { period = 4.0, radius = 2.0 }
        learning = { cycles = 1.0 }
        exploitation = { free_cycles = 1.0 }

        [tasks.circle]
        kind = "closed_loop"

        [tasks.eight]
        kind = "closed_loop"
        trajectory = { kind = "figure-eight", radii = [2.0, 1.5] }

        [tasks.arm_narma10]
        kind = "arm_narma10"
        washout = 2.0
        train = 10.0
        test = 4.0
        """
    )
    f = tmp_path / "suite.toml"
    f.write_text(text, encoding="utf-8")
    assert main(["study", str(f), "-o", str(tmp_path / "out"), "--workers", "1"]) == 0
    rows = [json.loads(x) for x in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 2
    for r in rows:
        assert set(r["tasks"]) == {"circle", "eight", "arm_narma10"}
        # the named circle is the flat closed loop: the same control run, the same numbers
        assert {k: r[k] for k in r["tasks"]["circle"]} == r["tasks"]["circle"]
        assert r["tasks"]["eight"]["free_rel_rmse"] != r["tasks"]["circle"]["free_rel_rmse"]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert set(summary["tasks"]) == {"closed_loop", "circle", "eight", "arm_narma10"}
    for entry in summary["tasks"].values():
        assert set(entry) == {"default/grown", "default/delaunay"}
        for g in entry.values():
            assert set(g["success"]) == {"rate", "low", "high", "k", "n"}
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    assert "<h2>Tasks</h2>" in page and "Per-task comparisons" in page
    assert main(["study", str(f), "-o", str(tmp_path / "out"), "--workers", "1"]) == 0


def test_the_suite_is_the_paper_and_the_evolved_grammar() -> None:
    """examples/suite/standard.toml: eleven tasks; its variants are the paper's default and
    examples/evolved/experiment.toml."""
    from lmorph.config import load_experiment
    from lmorph.study import load_study

    study = load_study(ROOT / "examples" / "suite" / "standard.toml")
    assert len(study.tasks) >= 10 and study.evaluations == ()
    example = load_experiment(ROOT / "examples" / "evolved" / "experiment.toml")
    assert {**study.variants["evolved"], "seed": example.config.seed} == example.raw
    paper = load_experiment()
    assert {**study.variants["paper"], "seed": paper.config.seed} == paper.raw
    # the tasks that share a control run run one after another, in their first one's place
    from lmorph.study.evaluate import _share_order

    order = [i.name for i in _share_order(study.tasks)]
    assert order.index("multitask") == order.index("paper") + 1
    assert sorted(order) == sorted(i.name for i in study.tasks)


def test_the_tuned_suite_has_the_suites_tasks_and_the_tuned_generators() -> None:
    from lmorph.study import load_study

    suite = load_study(ROOT / "examples" / "suite" / "standard.toml")
    tuned = load_study(ROOT / "examples" / "suite" / "tuned.toml")
    holdout = load_study(ROOT / "examples" / "evolve" / "answer-holdout.toml")
    assert tuned.tasks == suite.tasks
    assert tuned.settings.seed == suite.settings.seed
    for name in ("tuned2_uniform", "tuned2_delaunay"):
        assert tuned.random_of(name) == holdout.random_of(name)
        assert tuned.variants[name] == suite.variants["paper"]


def test_the_listing_order_does_not_depend_on_what_was_imported_first() -> None:
    # a process that imports a task module before the registry lists the package's tasks in
    # the order of its task modules all the same (lmorph tasks, error messages, reports)
    import subprocess
    import sys

    code = (
        "import lmorph.tasks.multitask, lmorph.tasks.reservoir\n"
        "from lmorph import tasks\n"
        "print(','.join(tasks.names()))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    want = "closed_loop,narma10,volterra,arm_narma10,arm_volterra,multitask"
    assert out.stdout.strip() == want


def test_suite_rows_replay() -> None:
    """Two rows of the 100-network run of examples/suite/tuned.toml (its results.jsonl, made
    before the suite's evaluation was made faster; tests/data/suite_tuned_rows.json) come out
    of today's code with every outcome, count and message equal and every number within a
    relative 1e-4: a grown network on two non-circle shape errors (ellipse, figure-eight) and a
    reservoir task driven through the arm, its tuned random partner on the multitask and on
    noisy lengths. On the CPU that made them they came out equal to the last bit until the
    shape error's distances became square roots instead of ``hypot`` (issue 26's second round:
    ``free_rel_rmse`` moved by an ulp, nothing else); on another CPU (other SIMD widths in the
    compiled kernel, another BLAS blocking) a closed loop's free run amplifies last-bit
    differences over its cycles: 6e-7 relative at most between two AMD EPYC machines here
    (the ellipse's drift), the fits' numbers 1e-11. A change that computes something else
    moves them by far more. The speed work keeps every number of that run."""
    import dataclasses

    from lmorph.study import evaluate, load_study
    from lmorph.study.runner import plan

    expected = json.loads((ROOT / "tests" / "data" / "suite_tuned_rows.json").read_text())
    study = load_study(ROOT / "examples" / "suite" / "tuned.toml")
    specs = {s.task: s for s in plan(study)}
    for task_id, want in expected.items():
        spec = specs[task_id]
        spec = dataclasses.replace(
            spec, tasks=tuple(i for i in spec.tasks if i.name in want["tasks"])
        )
        row = evaluate(spec).to_row()
        assert (row["seed"], row["masses"], row["springs"]) == (
            want["seed"],
            want["masses"],
            want["springs"],
        )
        _assert_fields_close(row["tasks"], want["tasks"], task_id)


def _assert_fields_close(got: Any, want: Any, path: str) -> None:
    """Nested rows equal but for their floats, which agree within a relative 1e-4."""
    if isinstance(want, float) and isinstance(got, float):
        assert got == pytest.approx(want, rel=1e-4, abs=1e-12), path
    elif isinstance(want, dict) and isinstance(got, dict):
        assert sorted(got) == sorted(want), path
        for k in want:
            _assert_fields_close(got[k], want[k], f"{path}.{k}")
    elif isinstance(want, list) and isinstance(got, list | tuple):
        assert len(got) == len(want), path
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _assert_fields_close(g, w, f"{path}[{i}]")
    else:
        assert got == want, path


def test_a_task_experiment_is_the_full_build_of_its_table_for_every_seed() -> None:
    """A task's experiment (its overrides over the evaluation's) is validated once per (table,
    overrides) and copied for each seed: every copy equals a full build of the task's table with
    that seed (config, raw table, path), and its copies for other seeds share its seedless text."""
    from lmorph.config import build_experiment
    from lmorph.tasks.closed_loop import task_experiment, task_table

    table = {"trajectory": {"kind": "ellipse", "radii": [4.0, 2.0]}, "learning": {"cycles": 2.0}}
    eight = tasks.make("closed_loop", trajectory={"kind": "figure-eight", "radii": [3.0, 2.0]})
    base = build_experiment(table, "<evaluation>")
    for seed in (0, 5, 38, 2**63 - 1):
        made = task_experiment(base.with_seed(seed), eight.config)
        raw = {k: v for k, v in build_experiment(table, seed=seed).raw.items() if k != "seed"}
        full = build_experiment(task_table(raw, eight.config.overrides()), seed=seed)
        assert made.config == full.config and made.raw == full.raw and made.seed == seed
        assert np.array_equal(made.trajectory().knots, full.trajectory().knots)
        assert made.seedless_json() == full.seedless_json()
        assert (
            made.with_seed(seed + 1 if seed < 2**63 - 1 else 0).__dict__["_seedless_json"]
            is (made.__dict__["_seedless_json"])
        )
