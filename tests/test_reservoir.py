"""Reservoir benchmarks (issue 14): task generators against their definitions, the readouts,
the noise curve and its limit, Hauser's armless networks, the calibration study."""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

import numpy as np
import pytest

from lmorph.tasks.benchmarks import (
    NOISE_LEVELS,
    fit_readouts,
    narma10,
    noise_limit,
    product_of_sines,
    task_signals,
    volterra,
    volterra_kernel,
)
from lmorph.threads import one_blas_thread
from tests.helpers import assert_close_conditioned, narma10_literal

ROOT = Path(__file__).resolve().parents[1]


# ---- generators against their definitions (independent, literal implementations)


def _volterra_literal(s: list[float], dt: float) -> list[float]:
    """y(k) = dt·(Σ_{j=0..J} g(j·dt)·s(k−j))², g(τ) = exp(−(τ − 0.1)²/(2·0.05²)), J = 0.2/dt."""
    taps = round(0.2 / dt)
    out = []
    for k in range(len(s)):
        acc = 0.0
        for j in range(taps + 1):
            if k - j >= 0:
                tau = j * dt
                acc += math.exp(-((tau - 0.1) ** 2) / (2 * 0.05**2)) * s[k - j]
        out.append(dt * acc * acc)
    return out


def test_product_of_sines_is_its_definition():
    dt = 1e-3
    s = product_of_sines(500, dt)
    for k in (0, 1, 137, 499):
        t = k * dt
        want = (
            math.sin(2 * math.pi * 2.11 * t)
            * math.sin(2 * math.pi * 3.73 * t)
            * math.sin(2 * math.pi * 4.33 * t)
        )
        # NumPy's sin against libm's: a few ulps of each factor (all within [-1, 1])
        assert_close_conditioned(s[k], want, 1.0, 16)


def test_narma10_matches_its_definition():
    # within the rounding of a step's 14 operations (of the size of its absolute terms), on
    # each side, carried on by the recurrence (gain below about 0.9 here): 2·14·7 ≈ 200
    rng = np.random.default_rng(3)
    for u in (
        rng.uniform(0, 0.5, 400),  # the classic input range, a harder test than 0.1·s
        np.random.default_rng(0).uniform(0, 0.5, 400),
        0.1 * product_of_sines(3000, 1e-3),  # the benchmark's own input
    ):
        want, scale = narma10_literal(u)
        assert_close_conditioned(narma10(u), want, scale, 200)


def test_compiled_narma10_is_the_numpy_recurrence_bit_for_bit():
    """The compiled series is the recurrence as it was written with NumPy (``numpy.sum`` of
    the last ten outputs), to the last bit: the results of earlier studies stay valid."""

    def numpy_narma10(u: np.ndarray) -> np.ndarray:
        n = u.shape[0]
        y = np.zeros(n + 10)
        up = np.concatenate([np.zeros(10), u])
        for k in range(n):
            j = k + 10
            prev = y[j - 1]
            s = np.sum(y[j - 10 : j])
            y[j] = 0.3 * prev + 0.05 * prev * s + 1.5 * up[j - 10] * up[j - 1] + 0.1
        return y[10:]

    rng = np.random.default_rng(5)
    for u in (
        rng.uniform(0, 0.5, 500),
        rng.uniform(0, 0.25, 700),  # the multitask's range
        0.1 * product_of_sines(2000, 1e-3),
        np.zeros(0),
        rng.uniform(0, 0.5, 7),
    ):
        np.testing.assert_array_equal(narma10(u), numpy_narma10(u))


def test_volterra_matches_its_definition():
    dt = 2e-3  # 101 taps: the literal double loop stays quick
    s = product_of_sines(600, dt)
    # (Σ_j g_j·s_{k−j})²: np.convolve against the loop, bounded by (Σ_j |g_j·s_{k−j}|)²
    taps = round(0.2 / dt) + 1
    a = np.convolve(np.abs(s), volterra_kernel(dt))[: len(s)]
    assert_close_conditioned(
        volterra(s, dt), _volterra_literal(list(s), dt), dt * a * a, 2 * taps + 8
    )


def test_task_signals_scaling():
    inp, y = task_signals("narma10", 20_000, 1e-3)
    assert abs(inp.mean()) < 1e-12 and inp.std() == pytest.approx(1.0)
    assert abs(y.mean()) < 1e-12 and y.std() == pytest.approx(1.0)
    inp, y = task_signals("volterra", 5_000, 1e-3)
    assert np.allclose(inp, 0.2 * product_of_sines(5_000, 1e-3))
    with pytest.raises(ValueError, match="unknown benchmark"):
        task_signals("narma3", 10, 1e-3)


# ---- readouts


def _well_conditioned(seed: int = 0, rows: int = 3000, k: int = 6):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(rows, k)) @ rng.normal(size=(k, k)) + rng.uniform(1, 3, size=k)
    y = x @ rng.normal(size=k) + 0.7 + 0.1 * rng.normal(size=rows)
    return x, y, slice(0, 2000), slice(2000, rows)


def test_centring_does_not_change_the_fitted_predictions_on_well_conditioned_data():
    """The centred, scaled readout with a bias is the same linear model as least squares on
    [x, 1]: on well-conditioned data its train and test scores are the same."""
    x, y, tr, te = _well_conditioned()
    xb = np.column_stack([x, np.ones(len(x))])
    w, *_ = np.linalg.lstsq(xb[tr], y[tr], rcond=None)
    want_train = np.mean((xb[tr] @ w - y[tr]) ** 2) / np.var(y[tr])
    want_test = np.mean((xb[te] @ w - y[te]) ** 2) / np.var(y[te])
    score = fit_readouts(x, y, tr, te, readout="centred", noise=(0.0,))
    assert score.train_nmse == pytest.approx(want_train, rel=1e-10)
    assert score.nmse == pytest.approx(want_test, rel=1e-10)
    assert score.noise_nmse == (score.nmse,)


def test_plain_readout_is_lstsq_without_bias():
    x, y, tr, te = _well_conditioned(1)
    # the same LAPACK call on one BLAS thread, as the readout makes it (one code path: with
    # another thread count the weights, and the test error, change in their last bits)
    with one_blas_thread():
        w, *_ = np.linalg.lstsq(x[tr], y[tr], rcond=None)
    want = np.mean((x[te] @ w - y[te]) ** 2) / np.var(y[te])
    for readout in ("plain", "centred"):
        score = fit_readouts(x, y, tr, te, readout=readout, noise=(0.0,))
        assert score.plain_nmse == pytest.approx(want, rel=1e-12)
    assert fit_readouts(x, y, tr, te, readout="plain", noise=(0.0,)).nmse == score.plain_nmse


def test_centred_readout_keeps_tiny_variations_that_the_plain_one_loses():
    """Regressors of an offset ≈ 2 plus variations of 1e-7 (how spring lengths look): the
    plain fit's cutoff drops them, the centred one keeps them."""
    rng = np.random.default_rng(5)
    rows, k = 4000, 8
    base = rng.normal(size=(rows, k))
    x = 2.0 + 1e-7 * base
    y = base @ rng.normal(size=k)
    tr, te = slice(0, 3000), slice(3000, rows)
    score = fit_readouts(x, y, tr, te, readout="centred", noise=(0.0,))
    assert score.nmse < 1e-12
    assert score.plain_nmse > 1e-6


def test_noise_curve_is_the_expected_nmse_under_realised_noise():
    """The closed form (training with noise ≈ ridge n·σ², test error + σ²‖w‖²) against
    averages over realised noise draws."""
    x, y, tr, te = _well_conditioned(2, rows=6000, k=5)
    y = y + 3.0 * np.sin(x[:, 0])  # a target the regressors cannot fit exactly
    levels = (0.0, 0.3, 1.0, 3.0)
    score = fit_readouts(x, y, tr, te, readout="centred", noise=levels, scale=1.0)
    rng = np.random.default_rng(9)
    for level, want in zip(levels[1:], score.noise_nmse[1:], strict=True):
        draws = []
        for _ in range(20):
            xn = x + rng.normal(0, level, size=x.shape)
            draws.append(fit_readouts(xn, y, tr, te, readout="centred", noise=(0.0,)).nmse)
        assert np.mean(draws) == pytest.approx(want, rel=0.03)
    assert list(score.noise_nmse) == sorted(score.noise_nmse)  # more noise, worse


def test_noise_limit_cases():
    levels = (0.0, 1e-9, 1e-8, 1e-7)
    assert noise_limit(levels, (0.95, 0.99, 1.0, 1.0), 1.0, 0.9) == 0.0  # never beats
    assert noise_limit(levels, (0.1, 0.2, 0.3, 0.4), 1.0, 0.9) == 1e-7  # beats at every level
    assert noise_limit(levels, (0.1, 0.95, 1.0, 1.0), 1.0, 0.9) == 1e-9  # fails at the first
    # crossing halfway (in NMSE) between 1e-9 and 1e-8: halfway in log10
    got = noise_limit(levels, (0.1, 0.8, 1.0, 1.0), 1.0, 0.9)
    assert got == pytest.approx(10**-8.5, rel=1e-9)
    assert noise_limit(levels, (0.1, 0.5, math.inf, 1.0), 1.0, 0.9) == 1e-8


# ---- Hauser's networks


def test_extremes_networks_are_hausers():
    from lmorph.baselines import random_network
    from lmorph.config import load_experiment
    from lmorph.network import ANCHOR, FREE

    g = load_experiment().growth_file
    for kind in ("delaunay", "uniform"):
        net = random_network(kind, g.arm, g.growth, 4, n_masses=30, fixed="extremes")
        assert net.arm is None and net.n_masses == 30
        anchors = np.flatnonzero(net.kinds == ANCHOR)
        assert set(anchors) == {
            int(np.argmin(net.positions[:, 0])),
            int(np.argmax(net.positions[:, 0])),
        }
        assert np.all(net.kinds[net.kinds != ANCHOR] == FREE)
        assert np.all((net.positions >= 0) & (net.positions <= 10))
        assert not np.any(np.all(net.kinds[net.springs] == ANCHOR, axis=1))
    net = random_network("delaunay", g.arm, g.growth, 4, n_masses=30, fixed="extremes")
    assert 70 <= net.n_springs <= 82  # 3N − 3 − hull springs
    again = random_network("delaunay", g.arm, g.growth, 4, n_masses=30, fixed="extremes")
    assert np.array_equal(net.positions, again.positions) and np.array_equal(net.k1, again.k1)


def test_study_random_options_are_validated(tmp_path):
    from lmorph.errors import ConfigError
    from lmorph.study import build_study

    base = {"study": {"families": ["delaunay"], "evaluations": ["narma10"]}}
    with pytest.raises(ConfigError, match=r"x\.toml: study\.families: must include 'grown'"):
        build_study(base, "x.toml")
    with pytest.raises(ConfigError, match=r"x\.toml: random\.masses: needed"):
        build_study({**base, "random": {"fixed": "extremes"}} | {"study": {}}, "x.toml")
    with pytest.raises(ConfigError, match=r"x\.toml: study\.evaluations: 'closed_loop' needs"):
        build_study(
            {
                "study": {"families": ["delaunay"], "evaluations": ["closed_loop"]},
                "random": {"masses": 30, "fixed": "extremes"},
            },
            "x.toml",
        )
    with pytest.raises(ConfigError, match=r"x\.toml: random\.fixed"):
        build_study({**base, "random": {"masses": 30, "fixed": "ends"}}, "x.toml")
    with pytest.raises(ConfigError, match=r"x\.toml: reservoir\.noise"):
        build_study({**base, "reservoir": {"noise": [0.0, 1e-3, 1e-4]}}, "x.toml")
    with pytest.raises(ConfigError, match=r"x\.toml: reservoir\.narma10\.springs\.k9"):
        build_study({**base, "reservoir": {"narma10": {"springs": {"k9": [1, 2]}}}}, "x.toml")
    with pytest.raises(ConfigError, match=r"x\.toml: reservoir\.readout"):
        build_study({**base, "reservoir": {"readout": "ridge"}}, "x.toml")
    study = build_study({**base, "random": {"masses": 30, "fixed": "extremes"}}, "x.toml")
    assert study.file.random.masses == 30


def test_benchmark_springs_and_schedules_apply(tmp_path):
    """[reservoir.NAME] springs redraw the parameters for that benchmark only; its schedule
    replaces the defaults; rows carry every new field."""
    from lmorph.study import build_study, plan
    from lmorph.study.evaluate import evaluate

    table = {
        "study": {"networks": 1, "families": ["delaunay"], "evaluations": ["narma10", "volterra"]},
        "random": {"masses": 12, "fixed": "extremes", "min_distance": 0.0},
        "experiment": {"physics": {"substeps": 1}},
        "reservoir": {
            "washout": 1.0,
            "train": 4.0,
            "test": 1.0,
            "narma10": {"train": 5.0, "springs": {"k1": [50.0, 50.0]}},
        },
    }
    study = build_study(table, "t.toml")
    assert study.file.reservoir.schedule("narma10") == (1.0, 5.0, 1.0)
    assert study.file.reservoir.schedule("volterra") == (1.0, 4.0, 1.0)
    (spec,) = plan(study)
    row = evaluate(spec).to_row()
    for name in ("narma10", "volterra"):
        assert row[f"{name}_error"] is None
        assert len(row[f"{name}_noise_nmse"]) == len(NOISE_LEVELS)
        assert row[f"{name}_noise_nmse"][0] == row[f"{name}_nmse"]
        assert row[f"{name}_plain_nmse"] > 0 and row[f"{name}_noise_limit"] >= 0
    assert "trained" not in row  # no closed loop: no closed-loop fields
    again = evaluate(spec).to_row()
    assert {k: v for k, v in row.items() if k != "time_s"} == {
        k: v for k, v in again.items() if k != "time_s"
    }


@pytest.mark.slow
def test_hauser_calibration_lands_in_the_published_ranges(tmp_path):
    """examples/study/hauser.toml on its first 3 networks: the plain readout's medians in the
    published ranges (NARMA-10 0.026–0.15, Volterra 0.08–0.17); the centred readout far below
    them; both gone by a relative noise of 1e-6."""
    from lmorph.study import load_study, run_study

    study = load_study(ROOT / "examples/study/hauser.toml", overrides=["study.networks=3"])
    result = run_study(study, tmp_path / "h", progress=False)
    rows = result.rows
    assert len(rows) == 3 and all(r["error"] is None for r in rows)
    narma = statistics.median(r["narma10_plain_nmse"] for r in rows)
    volt = statistics.median(r["volterra_plain_nmse"] for r in rows)
    assert 0.026 <= narma <= 0.15
    assert 0.08 <= volt <= 0.17
    assert statistics.median(r["narma10_nmse"] for r in rows) < 0.01
    assert statistics.median(r["volterra_nmse"] for r in rows) < 0.01
    at = NOISE_LEVELS.index(1e-6)
    assert all(r["narma10_noise_nmse"][at] > 0.9 for r in rows)
    assert all(r["volterra_noise_limit"] < 1e-6 for r in rows)
    summary = json.loads((tmp_path / "h" / "summary.json").read_text())
    assert summary["comparisons"] == [] and (tmp_path / "h" / "report.html").exists()
    base = summary["no_body_plain_nmse"]["default"]
    assert base["narma10"] == pytest.approx(1.0, abs=0.05)
    assert base["volterra"] == pytest.approx(1.8, abs=0.2)


def test_lmorph_random_hauser_options(tmp_path, capsys):
    from lmorph.cli import main

    out = tmp_path / "h.json"
    rc = main(
        [
            "random",
            str(ROOT / "examples/paper/experiment.toml"),
            "--kind",
            "delaunay",
            "--fixed",
            "extremes",
            "--masses",
            "30",
            "--box",
            "0,0,10,10",
            "--min-distance",
            "0",
            "--spring-range",
            "k1=10,100",
            "--seed",
            "3",
            "-o",
            str(out),
        ]
    )
    assert rc == 0
    from lmorph.network import Network

    net = Network.load(out)
    assert net.arm is None and net.n_masses == 30
    assert net.k1.min() >= 10 and net.k1.max() <= 100
    for bad, msg in (
        (["--box", "0,0,10"], "--box: expected 4"),
        (["--box", "5,0,1,10"], "--box: needs x0 < x1"),
        (["--spring-range", "k9=1,2"], "unknown parameter 'k9'"),
        (["--spring-range", "k1=5,2"], "upper end 2 is below the lower end 5"),
        (["--min-distance", "-1"], "--min-distance: must be finite"),
    ):
        rc = main(
            ["random", str(ROOT / "examples/paper/experiment.toml"), "--kind", "delaunay", *bad]
        )
        assert rc == 2
        assert msg in capsys.readouterr().err


def test_shipped_study_files_are_valid():
    from lmorph.study import load_study

    h = load_study(ROOT / "examples/study/hauser.toml")
    assert h.settings.families == ("delaunay",) and h.file.random.fixed == "extremes"
    assert h.file.reservoir.schedule("narma10") == (60.0, 150.0, 15.0)
    assert h.file.reservoir.schedule("volterra") == (60.0, 140.0, 15.0)
    a = load_study(ROOT / "examples/study/answer.toml")
    assert list(a.variants) == ["paper", "long_b"]
    b = a.variants["long_b"]["growth"]["symbols"]["b"]
    assert (b["r1"], b["r2"]) == (5.0, 12.0)
    assert a.variants["paper"]["growth"]["symbols"]["b"]["r2"] == 4.0
