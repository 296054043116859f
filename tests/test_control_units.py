"""Control pieces that need no physics: trajectories, IK, guidance, fades, readout fit, metrics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lmorph.arm import ArmGeometry, forward, inverse, jacobian
from lmorph.control import (
    Blow,
    ExploitationSection,
    LearningSection,
    PerturbationSection,
    TrajectorySection,
    control_metrics,
    fade,
    fit_readout,
    guidance,
    make_trajectory,
    nrmse,
)
from lmorph.control.fade import FADES, fade_series
from lmorph.errors import ConfigError, SimulationError, TrajectoryError
from lmorph.io.validation import parse_section
from tests.helpers import assert_sums_close

ARM = ArmGeometry()


# ------------------------------------------------------------------ trajectories
def test_circle_default_geometry():
    tr = make_trajectory(TrajectorySection())
    assert tr.scale == pytest.approx(4.0, rel=1e-9)
    assert tr.perimeter == pytest.approx(2 * np.pi * 4.0, rel=1e-5)
    np.testing.assert_allclose(tr.start, [0.0, 19.0], atol=1e-12)
    np.testing.assert_allclose(tr.centroid, [0.0, 15.0], atol=1e-12)
    # between knots the spline stays on the circle
    p = tr.at_phase(np.linspace(0, 1, 1001) + 0.3 / 4096)
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1] - 15.0), 4.0, atol=1e-10)
    # counter-clockwise: a quarter period later we are at the left
    np.testing.assert_allclose(tr.at_time(2.5), [-4.0, 15.0], atol=1e-10)


def test_distance_to_circle_is_radial():
    tr = make_trajectory(TrajectorySection(radius=3.0))
    rng = np.random.default_rng(0)
    pts = rng.uniform(-8, 8, size=(200, 2)) + np.array([0.0, 15.0])
    exact = np.abs(np.hypot(pts[:, 0], pts[:, 1] - 15) - 3.0)
    np.testing.assert_allclose(tr.distance(pts), exact, atol=1e-6)


@pytest.mark.parametrize("kind", ["ellipse", "figure-eight", "lissajous"])
def test_other_kinds_closed_and_sized(kind):
    tr = make_trajectory(TrajectorySection(kind=kind, radii=(3.0, 2.0)))
    d = tr.dense(512)
    np.testing.assert_allclose(tr.at_phase(1.0), tr.at_phase(0.0), atol=1e-12)
    assert 0 < tr.scale <= 3.0 + 1e-9
    assert np.all(np.abs(d - [0, 15]).max(axis=0) <= [3.0 + 1e-9, 2.0 + 1e-9])


def test_ellipse_scale_is_rms_radius():
    tr = make_trajectory(TrajectorySection(kind="ellipse", radii=(3.0, 1.0)))
    assert tr.scale == pytest.approx(np.sqrt((9 + 1) / 2), rel=1e-9)


def test_csv_arclength_resampling(tmp_path):
    # a square given by its corners and edge midpoints: constant speed after resampling
    sq = [(0, 14), (1, 14), (2, 14), (2, 15), (2, 16), (1, 16), (0, 16), (0, 15)]
    f = tmp_path / "path.csv"
    f.write_text("x,y\n" + "\n".join(f"{x},{y}" for x, y in sq) + "\n")
    tr = make_trajectory(TrajectorySection(kind="csv", file=str(f)))
    d = tr.dense(2048)
    step = np.hypot(*(np.roll(d, -1, axis=0) - d).T)
    assert step.std() / step.mean() < 1e-3
    np.testing.assert_allclose(tr.start, [0, 14], atol=1e-9)


def test_csv_time_resampling_and_errors(tmp_path):
    f = tmp_path / "p.csv"
    w = 2 * np.pi / 8
    rows = [(t, 4 * np.cos(w * t), 15 + 4 * np.sin(w * t)) for t in range(8)]
    f.write_text("t,x,y\n" + "\n".join(",".join(map(str, r)) for r in rows))
    tr = make_trajectory(TrajectorySection(kind="csv", file=str(f), resample="time"))
    np.testing.assert_allclose(tr.at_phase(0.25), [0, 19], atol=0.05)
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n3,oops\n")
    with pytest.raises(TrajectoryError, match=r"bad\.csv"):
        make_trajectory(TrajectorySection(kind="csv", file=str(bad)))
    with pytest.raises(TrajectoryError, match=r"no\.csv"):
        make_trajectory(TrajectorySection(kind="csv", file=str(tmp_path / "no.csv")))


def test_equal_paths_are_made_once_and_a_changed_file_is_read_again(tmp_path):
    # every experiment of a study makes the same path: one object, whose spline, index and
    # scale are made once; another section, or a CSV file whose points changed, is another path
    a = make_trajectory(TrajectorySection(radius=3.0))
    assert make_trajectory(TrajectorySection(radius=3.0)) is a
    assert make_trajectory(TrajectorySection(radius=3.0, period=20.0)) is not a
    assert make_trajectory(TrajectorySection(radius=3.5)) is not a
    f = tmp_path / "p.csv"
    ring = [(4 * np.cos(t), 15 + 4 * np.sin(t)) for t in np.linspace(0, 2 * np.pi, 9)[:-1]]
    f.write_text("x,y\n" + "\n".join(f"{x},{y}" for x, y in ring))
    sec = TrajectorySection(kind="csv", file=str(f))
    b = make_trajectory(sec)
    assert make_trajectory(sec) is b
    f.write_text("x,y\n" + "\n".join(f"{x},{y + 1}" for x, y in ring))
    c = make_trajectory(sec)
    assert c is not b
    np.testing.assert_allclose(c.start - b.start, [0.0, 1.0], atol=1e-9)


def test_sections_validate_and_name_keys():
    with pytest.raises(ConfigError, match=r"trajectory\.radious: unknown key"):
        parse_section(TrajectorySection, {"radious": 3}, "exp.toml", "trajectory")
    with pytest.raises(ConfigError, match="not used by kind 'circle'"):
        parse_section(TrajectorySection, {"radii": [1, 2]}, "exp.toml", "trajectory")
    with pytest.raises(ConfigError, match=r"learning\.washout"):
        parse_section(LearningSection, {"washout": -1}, "exp.toml", "learning")
    with pytest.raises(ConfigError, match=r"exploitation\.fade"):
        parse_section(ExploitationSection, {"fade": "cubic"}, "exp.toml", "exploitation")
    with pytest.raises(ConfigError, match=r"perturbation\[1\]\.duration"):
        parse_section(PerturbationSection, {"duration": 0}, "exp.toml", "perturbation[1]")
    p = PerturbationSection()
    assert p.force == (5.0, 0.0) and p.duration == 0.5 and p.masses is None


# ------------------------------------------------------------------ IK / guidance
@settings(max_examples=200, deadline=None)
@given(r=st.floats(0.5, 19.5), phi=st.floats(-np.pi, np.pi), elbow=st.sampled_from(["up", "down"]))
def test_ik_fk_round_trip(r, phi, elbow):
    p = np.array([r * np.cos(phi), 1.0 + r * np.sin(phi)])
    q = inverse(ARM, p, elbow)
    np.testing.assert_allclose(forward(ARM, q), p, atol=1e-9)
    assert (q[1] <= 1e-12) if elbow == "up" else (q[1] >= -1e-12)


@settings(max_examples=100, deadline=None)
@given(t1=st.floats(-np.pi, np.pi), t2=st.floats(0.1, 3.0), elbow=st.sampled_from(["up", "down"]))
def test_fk_ik_round_trip(t1, t2, elbow):
    q = np.array([t1, -t2 if elbow == "up" else t2])
    q2 = inverse(ARM, forward(ARM, q), elbow)
    d = (q2 - q + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(d, 0.0, atol=1e-7)


@pytest.mark.parametrize("elbow", ["up", "down"])
def test_guidance_tracks_path_and_jacobian(elbow):
    tr = make_trajectory(TrajectorySection(period=2.0))
    dt = 1e-3
    g = guidance(ARM, tr, 2000 + 4500, dt, elbow=elbow)
    assert g.approach_steps == 2000
    np.testing.assert_allclose(g.angles[0], ARM.angles)
    # integrating v_pre (a velocity servo) gives back the IK angles exactly
    q = ARM.angles + np.cumsum(g.v_pre, axis=0) * dt
    np.testing.assert_allclose(q, g.angles[1:], atol=1e-9)
    on = slice(2000, None)
    np.testing.assert_allclose(g.target[on], tr.at_time(g.time[on], g.path_t0), atol=1e-9)
    # J·v_pre ≈ the path's velocity (central comparison at mid-steps)
    mid = 0.5 * (g.angles[2100:-1] + g.angles[2101:])
    vel = np.einsum("nij,nj->ni", jacobian(ARM, mid), g.v_pre[2100:])
    ref = np.diff(g.target[2100:], axis=0) / dt
    np.testing.assert_allclose(vel, ref, atol=1e-4)
    # continuous across cycles: v_pre after one period equals v_pre now
    n = round(2.0 / dt)
    np.testing.assert_allclose(
        g.v_pre[2000 + n : 2000 + 2 * n], g.v_pre[2000 : 2000 + n], atol=1e-9
    )


def test_guidance_unwraps_around_shoulder():
    tr = make_trajectory(
        TrajectorySection(center=(0.0, 1.0), radius=12.0, start_deg=90.0, period=1.0)
    )
    arm = ArmGeometry(angles_deg=(90.0, -106.26))
    g = guidance(arm, tr, 3000, 1e-3, approach=0.5)
    assert np.all(np.abs(np.diff(g.angles, axis=0)) < 0.1)
    assert g.angles[-1, 0] - g.angles[500, 0] == pytest.approx(2 * np.pi * 2.5, abs=0.05)


def test_unreachable_and_singular_paths():
    with pytest.raises(TrajectoryError, match="outside the arm's reach"):
        guidance(ARM, make_trajectory(TrajectorySection(center=(0.0, 18.0))), 100, 1e-3)
    # radius 3.997 around (0, 17): the top is 19.997 from the shoulder, the arm nearly straight;
    # the check covers the whole cycle even when the run is shorter
    with pytest.raises(TrajectoryError, match="singularity"):
        guidance(
            ARM,
            make_trajectory(TrajectorySection(center=(0.0, 17.0), radius=3.997, start_deg=0.0)),
            100,
            1e-3,
        )
    with pytest.raises(TrajectoryError, match="approach"):
        guidance(ARM, make_trajectory(TrajectorySection()), 100, 1e-3, approach=0.0)


# ------------------------------------------------------------------ fades
@settings(max_examples=200, deadline=None)
@given(
    t1=st.floats(0.01, 100.0),
    kind=st.sampled_from(FADES),
    ts=st.lists(st.floats(-50, 200), min_size=2, max_size=50),
)
def test_fade_properties(t1, kind, ts):
    t = np.sort(np.asarray(ts))
    lam = fade(t, t1, kind)
    assert np.all((lam >= 0) & (lam <= 1))
    assert np.all(np.diff(lam) <= 1e-15)  # monotone non-increasing
    assert np.all(lam[t < 0] == 1.0)
    assert np.all(lam[t >= t1] == 0.0)
    assert fade(0.0, t1, kind) == (0.0 if kind == "step" else 1.0)


@settings(max_examples=200, deadline=None)
@given(
    t1=st.floats(0.01, 100.0),
    kind=st.sampled_from(FADES),
    ts=st.lists(st.floats(-50, 200), min_size=0, max_size=50),
    step=st.sampled_from([1e-3, 0.1, 1.0]),
)
def test_a_fade_of_increasing_times_is_the_fade_bit_for_bit(t1, kind, ts, step):
    # a run's clock (uniform steps through 0 and t1, landing on both) and sorted samples
    clock = np.arange(round(-2 * t1 / step), round(3 * t1 / step)) * step
    for t in (np.sort(np.asarray(ts, dtype=float)), clock, np.array([0.0, t1])):
        np.testing.assert_array_equal(fade_series(t, t1, kind), fade(t, t1, kind))


def test_fade_shapes():
    assert fade(0.25, 1.0, "linear") == pytest.approx(0.75)
    assert fade(0.5, 1.0, "cosine") == pytest.approx(0.5)
    assert fade(0.25, 1.0, "smoothstep") == pytest.approx(1 - (3 / 16 - 2 / 64))
    assert fade(0.5, 1.0, "smootherstep") == pytest.approx(0.5)
    with pytest.raises(ValueError):
        fade(0.5, 1.0, "cubic")  # type: ignore[arg-type]


# ------------------------------------------------------------------ readout fit
def _synthetic(rows=3000, springs=12, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(rows) * 1e-3
    v = np.stack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * 0.7 * t)], axis=1)
    A = rng.normal(size=(springs, 2))
    L = 5.0 + v @ A.T + 0.3 * rng.normal(size=(rows, springs))
    W_true = np.linalg.lstsq(L, v, rcond=None)[0].T
    return L, v, W_true


def test_fit_recovers_linear_weights():
    rng = np.random.default_rng(1)
    W = rng.normal(size=(2, 8))
    b = np.array([0.3, -0.2])
    L = 4.0 + rng.normal(size=(500, 8))
    v = L @ W.T + b
    fit = fit_readout(L, v, washout=0, bias=True)
    np.testing.assert_allclose(fit.weights, W, atol=1e-10)
    np.testing.assert_allclose(fit.bias, b, atol=1e-9)
    assert np.all(fit.nrmse < 1e-9)
    # without bias, lengths that carry v exactly (with a constant column) still fit exactly
    fit0 = fit_readout(np.hstack([L, np.ones((500, 1))]), v, washout=0)
    np.testing.assert_allclose(fit0.weights[:, :8], W, atol=1e-9)
    np.testing.assert_allclose(fit0.weights[:, 8], b, atol=1e-9)
    assert not fit.weights.flags.writeable


def test_fit_errors_equal_the_residuals_of_the_weights():
    """The fit's NRMSE comes from the refinement pass's sums (Σe² − 2δᵀXᵀe + δᵀXᵀXδ); it must
    equal the NRMSE of the returned weights computed directly, with and without noise, bias
    and ridge (which take the direct pass)."""
    L, v, _ = _synthetic()
    for kw in ({}, {"bias": True}, {"noise": 0.2, "rng": np.random.default_rng(4)}, {"ridge": 3.0}):
        fit = fit_readout(L, v, washout=300, **kw)
        pred = L[300:] @ fit.weights.T + fit.bias
        np.testing.assert_allclose(fit.nrmse_clean, nrmse(v[300:], pred), rtol=1e-9)
        if "noise" not in kw:
            np.testing.assert_array_equal(fit.nrmse, fit.nrmse_clean)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_length_or_target_is_an_error(bad: float) -> None:
    # every way through the fit (normal equations, bias column, noise, ridge, the SVD of
    # dependent columns) names the recorded numbers; a bad number in the washout is dropped
    L, v, _ = _synthetic()
    dependent = np.hstack([L, L[:, :1]])
    for lengths, kw in (
        (L, {}),
        (L, {"bias": True}),
        (L, {"noise": 0.2, "rng": np.random.default_rng(4)}),
        (L, {"ridge": 3.0}),
        (dependent, {}),
    ):
        for which in ("lengths", "targets"):
            Lb, vb = lengths.copy(), v.copy()
            (Lb if which == "lengths" else vb)[1000, 1] = bad
            with pytest.raises(SimulationError, match="not finite"):
                fit_readout(Lb, vb, washout=300, **kw)
        Lb = lengths.copy()
        Lb[10, 1] = bad
        assert np.all(np.isfinite(fit_readout(Lb, v, washout=300, **kw).weights))


def test_washout_drops_rows():
    L, v, _ = _synthetic()
    Lb = L.copy()
    Lb[:300] = 1e6  # garbage in the washout
    fit = fit_readout(Lb, v, washout=300)
    ref = fit_readout(L[300:], v[300:], washout=0)
    np.testing.assert_allclose(fit.weights, ref.weights, rtol=1e-9)
    assert fit.rows == L.shape[0] - 300


def test_noise_is_seeded_and_shrinks_weights():
    L, v, _ = _synthetic()
    a = fit_readout(L, v, noise=0.5, rng=np.random.default_rng(3))
    b = fit_readout(L, v, noise=0.5, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(a.weights, b.weights)
    clean = fit_readout(L, v)
    # white noise on the regressors acts like ridge: smaller weights, larger noisy-data NRMSE
    assert np.linalg.norm(a.weights) < np.linalg.norm(clean.weights)
    assert np.all(a.nrmse > clean.nrmse)
    with pytest.raises(ValueError):
        fit_readout(L, v, noise=0.1)
    # the noise is rng.normal(0, σ) of the lengths after the washout, to the last bit
    rows = L[300:]
    noisy = rows + np.random.default_rng(3).normal(0.0, 0.5, size=rows.shape)
    ref = fit_readout(noisy, v[300:], washout=0)
    for name in ("weights", "bias", "nrmse"):
        np.testing.assert_array_equal(getattr(a, name), getattr(ref, name))


def test_ridge_matches_closed_form_and_bias_not_penalised():
    L, v, _ = _synthetic(springs=6)
    X = L[300:]
    y = v[300:]
    lam = 10.0
    w = np.linalg.solve(X.T @ X + lam * np.eye(6), X.T @ y).T
    fit = fit_readout(L, v, ridge=lam)
    np.testing.assert_allclose(fit.weights, w, rtol=1e-8)
    # bias with a huge ridge: weights → 0, bias → mean of the targets
    fb = fit_readout(L, v, ridge=1e12, bias=True)
    np.testing.assert_allclose(fb.bias, y.mean(axis=0), atol=1e-6)


def test_too_few_springs_or_rows():
    with pytest.raises(SimulationError, match="no springs"):
        fit_readout(np.zeros((100, 0)), np.zeros((100, 2)))
    with pytest.raises(SimulationError, match="rows after the washout"):
        fit_readout(np.ones((310, 20)), np.zeros((310, 2)), washout=300)


def test_nrmse():
    y = np.stack([np.sin(np.linspace(0, 10, 100)), np.cos(np.linspace(0, 10, 100))], axis=1)
    np.testing.assert_allclose(nrmse(y, y), 0.0)
    np.testing.assert_allclose(nrmse(y, np.zeros_like(y)), np.sqrt(np.mean(y**2, 0)) / y.std(0))


# ------------------------------------------------------------------ metrics
def _run(shift=(0.0, 0.0), blow=None, stop_at=None, radius=4.0):
    tr = make_trajectory(TrajectorySection(period=10.0))
    t = np.arange(-10.0, 55.0, 0.01)
    p = tr.at_time(t, t0=-10.0)
    c = np.array([0.0, 15.0])
    p = c + (p - c) * radius / 4.0
    ramp = np.clip(t / 20.0, 0, 1)[:, None]
    p = p + ramp * np.asarray(shift)
    if blow is not None:
        bump = np.where((t >= blow) & (t < blow + 3.0), np.sin(np.pi * (t - blow) / 3.0), 0.0)
        p = p + bump[:, None] * [1.0, 0.0]
    if stop_at is not None:
        i = np.searchsorted(t, stop_at)
        p[i:] = p[i] + [2.0, 0.0]
    return tr, t, p


def test_metrics_perfect_tracking():
    tr, t, p = _run()
    m = control_metrics(t, p, tr, fade_time=5.0, path_t0=-10.0).to_json()
    assert [c["phase"] for c in m["cycles"]][:3] == ["guided", "fade", "free"]
    assert len(m["cycles"]) == 7 and m["cycles"][-1]["complete"] is False
    assert all(
        c["rmse"] < 1e-6 and c["phase_rmse"] < 1e-6 and c["drift"] < 1e-6 for c in m["cycles"][:-1]
    )
    assert not m["lost_control"] and m["success"]


def test_metrics_drift_and_relative_errors():
    tr, t, p = _run(shift=(1.0, 0.0))
    m = control_metrics(t, p, tr, fade_time=5.0, path_t0=-10.0).to_json()
    last = [c for c in m["cycles"] if c["complete"]][-1]
    assert last["drift"] == pytest.approx(1.0, abs=1e-6)
    assert last["rel_max_error"] == pytest.approx(last["max_error"] / 4.0)
    # a shifted circle: nearest-point distance ranges over [0, 1]
    assert last["max_error"] == pytest.approx(1.0, abs=1e-3)
    assert last["phase_max_error"] == pytest.approx(1.0, abs=1e-6)


def test_metrics_lost_control_by_error_and_by_stopping():
    tr, t, p = _run(radius=1.0)  # a small circle: error 3 = 0.75 × scale
    m = control_metrics(t, p, tr, fade_time=5.0, path_t0=-10.0).to_json()
    assert m["lost_control"] and "shape RMSE" in m["lost_control_reason"]
    tr, t, p = _run(stop_at=22.0)
    m = control_metrics(t, p, tr, fade_time=5.0, path_t0=-10.0).to_json()
    assert m["lost_control"] and "stopped" in m["lost_control_reason"]
    assert m["lost_control_time"] == 20.0 or m["lost_control_time"] == 30.0


def test_metrics_recovery_time():
    tr, t, p = _run(blow=30.0)
    m = control_metrics(
        t, p, tr, fade_time=5.0, path_t0=-10.0, blows=[Blow(30.0, 0.5, (5.0, 0.0))]
    ).to_json()
    b = m["blows"][0]
    band = 0.02 * 4.0
    # error = |sin(pi·s/3)|·|x-component of the radial direction| enters the band before 3 s
    assert b["band"] == pytest.approx(band, abs=1e-6)
    assert 2.5 < b["recovery_time"] <= 3.0
    assert m["success"]
    tr, t, p = _run(stop_at=31.0)
    m = control_metrics(
        t, p, tr, fade_time=5.0, path_t0=-10.0, blows=[Blow(30.0, 0.5, (5.0, 0.0))]
    ).to_json()
    assert m["blows"][0]["recovery_time"] is None and not m["success"]


def test_least_squares_equals_the_svd_solution_and_falls_back_on_dependent_columns():
    from lmorph.control.readout import least_squares

    rng = np.random.default_rng(5)
    # lengths-like regressors: large means, small variations (condition number ~1e4-1e5)
    X = 5.0 + 0.01 * rng.normal(size=(20_000, 30)).cumsum(axis=0) / 100
    y = rng.normal(size=(20_000, 2))
    ref, *_ = np.linalg.lstsq(X, y, rcond=None)
    got, sq = least_squares(X, y)
    np.testing.assert_allclose(X @ got, X @ ref, rtol=0, atol=1e-9 * np.abs(X @ ref).max())
    np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-9 * np.abs(ref).max())
    # the residual's squares that come with the normal equations' solution
    assert sq is not None
    np.testing.assert_allclose(sq, ((X @ got - y) ** 2).sum(axis=0), rtol=1e-9)
    # two identical columns: the SVD's minimum-norm solution, exactly (and no squares)
    Xd = np.ascontiguousarray(np.column_stack([X[:, :5], X[:, 4]]))
    ref_d, *_ = np.linalg.lstsq(Xd, y, rcond=None)
    got_d, sq_d = least_squares(Xd, y)
    np.testing.assert_array_equal(got_d, ref_d)
    assert sq_d is None


def test_compiled_fit_passes_equal_numpy():
    # the normal equations' passes over the lengths (lmorph.control.passes), against NumPy
    from lmorph.control.passes import centred_sums, residual_sums, xt_residual, xt_y

    rng = np.random.default_rng(6)
    for cols in (1, 3, 4, 7, 43):
        X = 3.0 + rng.normal(size=(997, cols))
        y = rng.normal(size=(997, 2))
        w = rng.normal(size=(2, cols))
        b = rng.normal(size=2)
        # row-order sums against BLAS's blocks: within the rounding bound of sums of `rows`
        # products (an entry of Xᵀy can almost cancel, so a relative tolerance cannot hold)
        rows = len(X)
        ax, ay = np.abs(X), np.abs(y)
        assert_sums_close(xt_y(X, y), X.T @ y, ax.T @ ay, rows)
        # residuals: each e = y − X·wᵀ is itself a rounded sum of cols + 1 terms, of scale `big`
        e = y - X @ w.T
        big = ay + ax @ np.abs(w).T
        xe, sq = xt_residual(X, w, y)
        assert_sums_close(xe, X.T @ e, ax.T @ big, rows + cols + 1)
        assert_sums_close(
            sq, (e**2).sum(axis=0), ((np.abs(e) + big) ** 2).sum(axis=0), rows + cols + 2
        )
        big_b = big + np.abs(b)
        r = X @ w.T + b - y
        assert_sums_close(
            residual_sums(X, w, b, y),
            (r**2).sum(axis=0),
            ((np.abs(r) + big_b) ** 2).sum(axis=0),
            rows + cols + 3,
        )
        m = y.mean(axis=0)
        scale = ((np.abs(y - m) + ay + np.abs(m)) ** 2).sum(axis=0)
        assert_sums_close(centred_sums(y), ((y - m) ** 2).sum(axis=0), scale, 2 * rows + 2)


@pytest.mark.parametrize("cols", [3, 7])
@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("rows", [1, 2, 101])
def test_fit_passes_sum_in_row_order_bit_for_bit(k, rows, cols):
    # the passes take two rows at a time, and both joints' dot products in one loop, for two
    # joints; every sum must still run in row order: the same bits as the plain loops, row by
    # row (an odd row count leaves one over; fewer than four columns, no block of four)
    from lmorph.control.passes import _dot, centred_sums, residual_sums, xt_residual

    rng = np.random.default_rng(rows + k + cols)
    X = 3.0 + rng.normal(size=(rows, cols))
    y = rng.normal(size=(rows, k))
    w = rng.normal(size=(k, cols))
    b = rng.normal(size=k)
    out = np.zeros((k, cols))
    sq = np.zeros(k)
    sq_b = np.zeros(k)
    for r in range(rows):
        for j in range(k):
            e = y[r, j] - _dot.py_func(X, r, w, j)
            sq[j] += e * e
            for i in range(cols):
                out[j, i] += X[r, i] * e
            e_b = _dot.py_func(X, r, w, j) + b[j] - y[r, j]
            sq_b[j] += e_b * e_b
    xe, s = xt_residual(X, w, y)
    np.testing.assert_array_equal(xe, out.T)
    np.testing.assert_array_equal(s, sq)
    np.testing.assert_array_equal(residual_sums(X, w, b, y), sq_b)
    mean = np.zeros(k)
    for r in range(rows):
        mean += y[r]
    mean /= rows
    var = np.zeros(k)
    for r in range(rows):
        var += (y[r] - mean) ** 2
    np.testing.assert_array_equal(centred_sums(y), var)


def test_guidance_head_is_the_shorter_guidance():
    from lmorph.arm import ArmGeometry
    from lmorph.control import TrajectorySection, guidance, make_trajectory

    arm, traj = ArmGeometry(), make_trajectory(TrajectorySection(period=3.0))
    long = guidance(arm, traj, 9000, 1e-3)
    for n in (1, 1500, 2000, 5001, 9000):
        short, head = guidance(arm, traj, n, 1e-3), long.head(n)
        for name in ("time", "angles", "v_pre", "target"):
            np.testing.assert_array_equal(getattr(head, name), getattr(short, name))
        assert (head.approach_steps, head.path_t0) == (short.approach_steps, short.path_t0)


def test_guidance_memo_keeps_a_suites_paths_and_gives_heads_of_the_longest():
    """The memo keeps one motion per path (the longest asked for; a shorter request is the
    shorter guidance exactly), and more paths than a suite has stay in it."""
    from lmorph.arm import ArmGeometry
    from lmorph.control import TrajectorySection, guidance, make_trajectory
    from lmorph.control.guidance import guidance_memo

    arm = ArmGeometry()
    paths = [
        make_trajectory(TrajectorySection(period=2.0, radius=1.0 + 0.1 * k)) for k in range(12)
    ]
    first = [guidance_memo(arm, t, 3000, 1e-3) for t in paths]
    assert all(guidance_memo(arm, t, 3000, 1e-3) is g for t, g in zip(paths, first, strict=True))
    short, exact = guidance_memo(arm, paths[0], 700, 1e-3), guidance(arm, paths[0], 700, 1e-3)
    for name in ("time", "angles", "v_pre", "target"):
        np.testing.assert_array_equal(getattr(short, name), getattr(exact, name))
    assert guidance_memo(arm, paths[0], 3000, 1e-3) is first[0]  # the shorter one replaced none
    with pytest.raises(TrajectoryError, match="at least one step"):
        guidance_memo(arm, paths[0], 0, 1e-3)
