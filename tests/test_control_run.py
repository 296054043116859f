"""End-to-end control runs on the real physics: a small network holds its trajectory; bad input
gives clear errors or a clearly reported loss of control."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import Delaunay

from lmorph.arm import ArmGeometry, attachment_points
from lmorph.control import (
    ControlConfig,
    ExploitationSection,
    LearningSection,
    PerturbationSection,
    TrajectorySection,
    run_control,
)
from lmorph.errors import ConfigError, SimulationError
from lmorph.network import ANCHOR, FREE, INPUT, Network
from lmorph.physics import RecordingBuffers

ARM = ArmGeometry()
INPUTS = [(0, 0.1), (0, 0.9), (1, 0.1), (1, 0.9)]


def small_network(seed: int = 0, n_free: int = 15) -> Network:
    """Inputs at 0.1/0.9 of both segments, an anchor at (-6, 1), free masses around the arm,
    joined by Delaunay triangulation (no spring between two driven or fixed masses)."""
    rng = np.random.default_rng(seed)
    seg = [s for s, _ in INPUTS]
    at = [a for _, a in INPUTS]
    ip = attachment_points(ARM, ARM.angles, seg, at, [0.0] * 4)
    free = np.column_stack([rng.uniform(-7, 7, n_free), rng.uniform(1, 22, n_free)])
    pos = np.vstack([ip, [[-6.0, 1.0]], free])
    kinds = [INPUT] * 4 + [ANCHOR] + [FREE] * n_free
    edges = set()
    for s in Delaunay(pos).simplices:
        for i in range(3):
            p, q = sorted((int(s[i]), int(s[(i + 1) % 3])))
            if kinds[p] == FREE or kinds[q] == FREE:
                edges.add((p, q))
    sp = np.array(sorted(edges))
    n = len(sp)
    rest = np.hypot(*(pos[sp[:, 1]] - pos[sp[:, 0]]).T)
    return Network(
        positions=pos,
        masses=np.ones(len(pos)),
        kinds=kinds,
        springs=sp,
        rest_length=rest,
        k1=10 ** rng.uniform(0, 1, n),
        k3=np.zeros(n),
        d1=10 ** rng.uniform(0, 1, n),
        d3=np.zeros(n),
        segment=seg + [-1] * (1 + n_free),
        at=at + [0.0] * (1 + n_free),
        offset=[0.0] * (5 + n_free),
        arm=ARM,
    )


TRAJ = TrajectorySection(period=5.0, radius=3.0, center=(0.0, 14.0))


def control(
    trajectory: TrajectorySection = TRAJ,
    learning: LearningSection | None = None,
    exploitation: ExploitationSection | None = None,
    perturbation: tuple[PerturbationSection, ...] = (),
) -> ControlConfig:
    return ControlConfig(
        trajectory=trajectory,
        learning=learning or LearningSection(),
        exploitation=exploitation or ExploitationSection(),
        perturbation=perturbation,
    )


BLOWN = control(
    learning=LearningSection(cycles=3, noise=0.01),
    exploitation=ExploitationSection(free_cycles=3),
    perturbation=(PerturbationSection(start=6.0, duration=0.2, force=(2.0, 0.0)),),
)


def test_small_network_holds_its_trajectory():
    net = small_network(0)
    res = run_control(net, BLOWN, seed=1)
    m = res.metrics.to_json()
    assert res.metrics.tracking.blows[0].start == 6.0
    assert (
        res.metrics.success == m["success"] and res.metrics.training.rows == m["training"]["rows"]
    )
    assert set(m) >= {"network", "trajectory", "training", "cycles", "blows", "lost_control"}
    assert m["trajectory"] == {**m["trajectory"], "kind": "circle", "period": 5.0}
    assert m["trajectory"]["scale"] == pytest.approx(3.0)
    assert [c["phase"] for c in m["cycles"][:3]] == ["guided", "fade", "free"]
    # the guided cycle is exact; the free run holds the circle
    assert m["cycles"][0]["rmse"] < 1e-6
    assert not m["lost_control"], m["lost_control_reason"]
    assert m["free_run"]["shape_error"]["rel_rmse"] < 0.35
    assert all(v < 0.5 for v in m["training"]["nrmse"])
    assert m["blows"][0]["peak_error"] is not None and m["blows"][0]["band"] is not None
    # metrics match the recording
    err = res.trajectory.distance(res.exploitation.effector)
    free = res.time >= m["schedule"]["fade_time"]
    assert m["free_run"]["shape_error"]["max"] == pytest.approx(err[free].max())
    # the run is reproducible bit for bit
    again = run_control(net, BLOWN, seed=1)
    np.testing.assert_array_equal(again.exploitation.effector, res.exploitation.effector)
    np.testing.assert_array_equal(again.fit.weights, res.fit.weights)


def test_guided_phase_follows_v_pre_exactly():
    net = small_network(1)
    res = run_control(
        net,
        control(
            learning=LearningSection(cycles=1), exploitation=ExploitationSection(free_cycles=0.5)
        ),
        seed=0,
    )
    rec = res.exploitation
    n = res.guidance.approach_steps + round(5.0 / 1e-3)
    np.testing.assert_allclose(rec.command[:n], res.guidance.v_pre[:n], atol=1e-12)
    np.testing.assert_allclose(rec.angles[: n + 1], res.guidance.angles[: n + 1], atol=1e-9)


def test_bad_timing_and_networks():
    net = small_network(0)
    with pytest.raises(ConfigError, match=r"shorter than learning\.washout"):
        run_control(net, control(TrajectorySection(period=0.2)), seed=0)
    with pytest.raises(SimulationError, match="rows after the washout"):
        run_control(net, control(learning=LearningSection(cycles=0.004, washout=0)), seed=0)
    with pytest.raises(SimulationError, match="no arm"):
        run_control(net.replace(kinds=np.where(net.kinds == INPUT, ANCHOR, net.kinds), arm=None))


# a wildly overdriven blow on a soft network: the loop cannot hold the path
OVERDRIVEN = control(
    learning=LearningSection(cycles=1),
    exploitation=ExploitationSection(free_cycles=2),
    perturbation=(PerturbationSection(start=1.0, duration=2.0, force=(500.0, 0.0)),),
)


def test_diverging_free_run_is_reported_not_raised():
    net = small_network(2)
    res = run_control(net, OVERDRIVEN, seed=0)
    m = res.metrics.to_json()
    assert m["lost_control"] is True
    assert isinstance(m["lost_control_reason"], str)
    assert m["success"] is False
    assert m["blows"][0]["recovery_time"] is None


def test_reused_buffers_give_the_same_runs_bit_for_bit():
    """``buffers=`` (a study's evaluations) gives what fresh memory gives, also after other runs
    left their numbers in it and for a run that loses control part way through."""
    buf = RecordingBuffers()
    runs = []
    for net, cfg in ((small_network(0), BLOWN), (small_network(2), OVERDRIVEN)) * 2:
        fresh = run_control(net, cfg, seed=1)
        reused = run_control(net, cfg, seed=1, buffers=buf)
        assert json.dumps(reused.metrics.to_json()) == json.dumps(fresh.metrics.to_json())
        np.testing.assert_array_equal(reused.fit.weights, fresh.fit.weights)
        for name in ("lengths", "effector", "angles", "command", "substeps"):
            for run in ("training", "exploitation"):
                np.testing.assert_array_equal(
                    getattr(getattr(reused, run), name), getattr(getattr(fresh, run), name)
                )
        runs.append(reused)
    assert runs[-1].metrics.tracking.lost_control and not runs[-2].metrics.tracking.lost_control
    # the memory is reused (a stopped run's partial recording is a copy), and the two runs of
    # one call have their own
    assert np.shares_memory(runs[0].exploitation.lengths, runs[2].exploitation.lengths)
    assert np.shares_memory(runs[0].training.lengths, runs[2].training.lengths)
    assert not np.shares_memory(runs[2].training.lengths, runs[2].exploitation.lengths)
