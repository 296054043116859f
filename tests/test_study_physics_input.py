"""The per-step force input of the physics (``input_signal`` × ``input_weights``), used by the
reservoir benchmarks: compiled kernel against the NumPy reference, against the equivalent force
windows, batch against single runs, and an analytic linear oscillator."""

from __future__ import annotations

import numpy as np
import pytest

from lmorph.errors import SimulationError
from lmorph.network import FREE
from lmorph.physics import ForceWindow, PhysicsConfig, simulate, simulate_batch
from lmorph.physics.reference import simulate_reference
from tests.helpers import one_spring, random_network, smooth_velocity


def _inputs(net, steps, seed):
    rng = np.random.default_rng(seed)
    free = np.flatnonzero(net.kinds == FREE)
    chosen = rng.choice(free, size=max(1, len(free) // 5), replace=False)
    w = np.zeros((net.n_masses, 2))
    w[chosen, 0] = rng.uniform(-1, 1, len(chosen))
    t = np.arange(steps) * 1e-3
    u = np.sin(2 * np.pi * 2.11 * t) * np.sin(2 * np.pi * 3.73 * t)
    return u, w


@pytest.mark.parametrize("arm", ["kinematic", "dynamic"])
def test_kernel_matches_reference(arm):
    net = random_network(3, 15)
    steps = 600
    u, w = _inputs(net, steps, 1)
    cfg = PhysicsConfig(arm=arm, substeps=2)
    kw = {"config": cfg, "v_pre": smooth_velocity(steps), "input_signal": 5 * u, "input_weights": w}
    fast = simulate(net, steps, **kw)
    slow = simulate_reference(net, steps, **kw)
    np.testing.assert_allclose(fast.lengths, slow.lengths, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(fast.angles, slow.angles, rtol=1e-9, atol=1e-12)
    # and the input does something
    still = simulate(net, steps, config=cfg, v_pre=smooth_velocity(steps))
    assert np.max(np.abs(fast.lengths - still.lengths)) > 1e-4


def test_constant_input_equals_force_window():
    """A signal that is c on steps [a, b) and 0 elsewhere, with equal weights w on some masses,
    is the force window w·c on those masses over [a·dt, b·dt): bit for bit."""
    net = random_network(5, 12, arm=False)
    steps, a, b, c = 800, 100, 350, 2.5
    idx = np.flatnonzero(net.kinds == FREE)[:4]
    wv = np.array([0.7, -0.3])
    w = np.zeros((net.n_masses, 2))
    w[idx] = wv
    u = np.zeros(steps)
    u[a:b] = c
    rec = simulate(net, steps, input_signal=u, input_weights=w)
    win = ForceWindow(
        start=a * 1e-3,
        duration=(b - a) * 1e-3,
        force=tuple(wv * c),
        masses=tuple(int(i) for i in idx),
    )
    ref = simulate(net, steps, forces=[win])
    # exact: one compiled kernel adds the same products to the same forces either way
    np.testing.assert_array_equal(rec.lengths, ref.lengths)


def test_batch_equals_single():
    nets = [random_network(s, 8 + 3 * s) for s in range(3)]
    steps = 400
    ins = [_inputs(n, steps, k) for k, n in enumerate(nets)]
    batch = simulate_batch(
        nets, steps, input_signal=[u for u, _ in ins], input_weights=[w for _, w in ins]
    )
    for net, (u, w), rec in zip(nets, ins, batch, strict=True):
        one = simulate(net, steps, input_signal=u, input_weights=w)
        # exact: a contract (the batch kernel calls the single one, docs/physics.md)
        np.testing.assert_array_equal(rec.lengths, one.lengths)


def test_driven_linear_oscillator():
    """One free mass on a linear spring to an anchor, driven along the spring by F0·sin(ωt):
    the steady-state amplitude is F0 / sqrt((k − mω²)² + (dω)²)."""
    k, d, f0, om = 4.0, 0.8, 0.01, 3.0
    net = one_spring(k1=k, d1=d, x0=2.0)
    steps = 40_000
    t = np.arange(steps) * 1e-3
    w = np.zeros((net.n_masses, 2))
    w[net.kinds == FREE, 0] = 1.0
    rec = simulate(net, steps, input_signal=f0 * np.sin(om * t), input_weights=w)
    x = rec.lengths[-10_000:, 0] - 2.0
    amp = f0 / np.hypot(k - om * om, d * om)
    assert (x.max() - x.min()) / 2 == pytest.approx(amp, rel=5e-3)


def test_bad_input_shapes():
    net = random_network(1, 6)
    with pytest.raises(SimulationError, match="input_signal must have shape"):
        simulate(net, 10, input_signal=np.zeros(9), input_weights=np.zeros((net.n_masses, 2)))
    with pytest.raises(SimulationError, match="input_weights must have shape"):
        simulate(net, 10, input_signal=np.zeros(10), input_weights=np.zeros((3, 2)))
    with pytest.raises(SimulationError, match="together"):
        simulate(net, 10, input_signal=np.zeros(10))
