"""``lmorph simulate``, the physics docs' examples and the benchmark script."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lmorph.cli import main
from tests.helpers import random_network

ROOT = Path(__file__).resolve().parents[1]


def test_simulate_writes_the_npz(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    net = random_network(1)
    path = tmp_path / "net.json"
    net.save(path)
    out = tmp_path / "out.npz"
    rc = main(
        [
            "simulate",
            str(path),
            "--steps",
            "200",
            "--dt",
            "0.001",
            "--substeps",
            "2",
            "--arm-velocity",
            "0.05,-0.02",
            "-o",
            str(out),
        ]
    )
    assert rc == 0
    assert "200 steps" in capsys.readouterr().out
    data = np.load(out)
    assert data["time"].shape == (201,)
    assert data["time"][0] == 0.0 and data["time"][-1] == pytest.approx(0.2)
    assert data["lengths"].shape == (201, net.n_springs)
    assert data["positions"].shape == (201, net.n_masses, 2)
    assert data["effector"].shape == (201, 2) and data["angles"].shape == (201, 2)
    np.testing.assert_allclose(data["angles"][0], net.arm.angles)
    np.testing.assert_allclose(data["angles"][-1] - data["angles"][0], (0.01, -0.004), atol=1e-12)
    np.testing.assert_allclose(data["positions"][0], net.positions, atol=1e-12)
    np.testing.assert_allclose(data["lengths"][0], net.rest_length, atol=1e-12)


def test_simulate_default_output_and_dynamic_arm(tmp_path: Path) -> None:
    path = tmp_path / "free.json"
    random_network(2, arm=False).save(path)  # no inputs, no arm
    assert main(["simulate", str(path), "--steps", "50", "--arm", "dynamic"]) == 0
    assert np.load(tmp_path / "free.npz")["lengths"].shape[0] == 51


def test_unstable_run_exits_2_with_one_line(tmp_path: Path) -> None:
    path = tmp_path / "net.json"
    random_network(3).save(path)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "lmorph",
            "simulate",
            str(path),
            "--steps",
            "500",
            "--arm-velocity",
            "0,3",
            "--integrator",
            "semi-implicit",
            "-o",
            str(tmp_path / "x.npz"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and re.match(
        r"lmorph: error: simulation unstable at step \d+ "
        r"\(t = [0-9.]+ s\): spring \d+",
        lines[0],
    )
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["--steps", "-3"],
        ["--arm-velocity", "1"],
        ["--dt", "0"],
        ["--arm", "wobbly"],
        ["--integrator", "rk4"],
        ["--substeps", "0"],
        ["--max-substeps", "0"],
    ],
)
def test_bad_options_exit_2(tmp_path: Path, argv: list[str]) -> None:
    path = tmp_path / "net.json"
    random_network(4).save(path)
    with pytest.raises(SystemExit) as exc:
        main(["simulate", str(path), *argv])
    assert exc.value.code == 2


def test_out_of_range_dt_and_inconsistent_substeps_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    path = tmp_path / "net.json"
    random_network(4).save(path)
    assert main(["simulate", str(path), "--dt", "2"]) == 2
    assert "physics.dt" in capsys.readouterr().err
    assert main(["simulate", str(path), "--substeps", "8", "--max-substeps", "4"]) == 2
    assert "--max-substeps 4: must be >= --substeps 8" in capsys.readouterr().err


def test_missing_network_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["simulate", str(tmp_path / "nope.json")]) == 2
    assert "nope.json: no such file" in capsys.readouterr().err


def test_docs_examples_run() -> None:
    text = (ROOT / "docs" / "physics.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, "docs/physics.md", "exec"), {})


def _bench_json(name: str, *args: str) -> Any:
    """What ``bench/NAME.py ARGS`` prints, parsed (a run of at most 5 minutes)."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / f"{name}.py"), *args],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    return json.loads(proc.stdout)


@pytest.mark.slow
def test_bench_quick_json() -> None:
    rows = _bench_json("physics", "--quick", "--json")["rows"]
    impls = {r["impl"] for r in rows}
    assert {"kernel", "batch", "numpy", "floor", "experiment"} <= impls
    timed = [r for r in rows if r["impl"] != "experiment"]
    assert {r["springs"] for r in timed} == {20, 50, 100, 200}
    assert all(r["ns_per_spring_update"] > 0 for r in timed)
    assert {r["threads"] for r in timed if r["impl"] == "batch"} == {1, 2}
    assert {r["integrator"] for r in timed if r["impl"] == "kernel"} == {
        "adaptive",
        "semi-implicit",
    }
    exp = [r for r in rows if r["impl"] == "experiment"]
    assert {r["integrator"] for r in exp} == {"adaptive", "semi-implicit", "implicit"}
    for r in exp:
        assert set(r) >= {"integrator", "substeps_mean", "s_per_simulated_s", "max_error"}
        assert r["s_per_simulated_s"] > 0 and r["substeps_mean"] >= 1
    adaptive = next(r for r in exp if r["integrator"] == "adaptive")
    assert 0 < adaptive["max_error"] < 2e-3


def test_stability_bench_quick_json() -> None:
    rows = {r["integrator"]: r for r in _bench_json("stability", "--quick", "--json")["rows"]}
    assert set(rows) == {"semi-implicit x1", "semi-implicit x4", "adaptive", "implicit"}
    assert rows["adaptive"]["stopped"] == 0 and rows["adaptive"]["runs"] > 30
    assert rows["semi-implicit x1"]["stopped"] > 0


def test_ramp_reaches_the_velocity_smoothly_and_sudden_starts_point_to_it(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    path = ROOT / "examples" / "paper" / "growth.toml"
    net_path = tmp_path / "net.json"
    assert main(["grow", str(path), "-o", str(net_path)]) == 0
    out = tmp_path / "out.npz"
    # a sudden 0.5 rad/s start: at a fixed step the cubic damper blows up at dt = 1 ms; the
    # error says what helps
    sudden = ["simulate", str(net_path), "--steps", "500", "--arm-velocity", "0.5,0"]
    assert main([*sudden, "--integrator", "semi-implicit", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--ramp" in err and 'integrator = "adaptive"' in err and not out.exists()
    # the adaptive integrator (the default) takes it
    assert main([*sudden, "-o", str(out)]) == 0
    assert "adaptive" in capsys.readouterr().out
    data = np.load(out)
    np.testing.assert_allclose(
        data["angles"][:, 0] - data["angles"][0, 0], 0.5 * data["time"], rtol=0, atol=1e-12
    )
    out.unlink()
    assert (
        main(
            [
                "simulate",
                str(net_path),
                "--steps",
                "1500",
                "--arm-velocity",
                "0.5,0",
                "--ramp",
                "1",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    data = np.load(out)
    omega = data["omega"][:, 0]
    assert omega[0] == 0.0 and np.all(np.diff(omega) >= -1e-15)
    assert omega[1001:] == pytest.approx(0.5)  # row i: the velocity of step i - 1
    # the angle is the integral of the smoothstep ramp: 0.5 * (t - ramp / 2) after the ramp
    assert data["angles"][-1, 0] - data["angles"][0, 0] == pytest.approx(
        0.5 * (1.5 - 0.5), abs=2e-3
    )


@pytest.mark.slow
def test_evaluation_bench_json_contract() -> None:
    # issue 13's contract: {"evaluations": [{"family", "evaluation_s", "kernel_s", "floor_s",
    # "spring_updates", "parts": {NAME: seconds}}, ...]}, grown and Delaunay
    rows = _bench_json("evaluate", "--json", "--reps", "1")["evaluations"]
    assert [r["family"] for r in rows] == ["grown", "delaunay"]
    for r in rows:
        assert {"evaluation_s", "kernel_s", "floor_s", "spring_updates", "parts"} <= set(r)
        assert 0 < r["floor_s"] < r["kernel_s"] < r["evaluation_s"]
        assert r["spring_updates"] > 0
        parts = r["parts"]
        assert {"kernel", "shape error", "readout fit", "other"} <= set(parts)
        assert parts["kernel"] == r["kernel_s"]
        # the parts add up to the evaluation (rounded to 0.1 ms each)
        assert abs(sum(parts.values()) - r["evaluation_s"]) < 1e-3


@pytest.mark.slow
def test_suite_bench_json_contract() -> None:
    # issue 26's contract: {"tasks": [{"task", "evaluation_s", "kernel_s"}, ...], "suite_s",
    # "separate_s"}, one row per task of the standard suite, in its order
    out = _bench_json("suite", "--json", "--repeats", "1")
    names = [r["task"] for r in out["tasks"]]
    assert names[:2] == ["paper", "ellipse"] and names[-1] == "multitask" and len(names) == 11
    for r in out["tasks"]:
        assert 0 < r["kernel_s"] < r["evaluation_s"]
        assert 0 < r["in_suite_s"]
    # one round: the tasks alone one after another are the sum of their evaluations
    total = sum(r["evaluation_s"] for r in out["tasks"])
    assert out["separate_s"] == pytest.approx(total, abs=2e-3)
    assert out["suite_s"] > 0 and out["repeats"] == 1
