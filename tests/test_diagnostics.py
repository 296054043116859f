"""Closed-loop diagnostics (lmorph.control.diagnostics) against a hand-built network whose
quasi-static sensitivities are known in closed form: a chain anchor – free mass – input,
stretched along one line on every pose of the paper's circle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from lmorph.config import load_experiment
from lmorph.control import run_control
from lmorph.control.diagnostics import Statics, control_diagnostics
from lmorph.network import ANCHOR, FREE, INPUT, pack_network
from tests.helpers import assert_close_conditioned

ANCHOR_AT = np.array([0.0, 40.0])  # above the arm: the chain is stretched on the whole cycle
L1, AL = 10.0, 9.0  # upper arm; input 3 sits 0.9 along the 10-long forearm
SHOULDER = np.array([0.0, 1.0])


def chain(k1=(2.0, 6.0), k3=(0.0, 0.0)):
    """The paper's arm (4 inputs, its anchor), one more anchor at (0, 40), a free mass at
    (0, 30) and the springs anchor–free (k1[0], k3[0]) and free–input 3 (k1[1], k3[1])."""
    exp = load_experiment()
    arm = exp.growth_file.arm
    inputs = arm.input_positions()
    pos = np.vstack([inputs, arm.anchor_positions(), ANCHOR_AT, [0.0, 30.0]])
    n = len(pos)
    kinds = np.full(n, FREE, dtype=np.int8)
    kinds[: len(inputs)] = INPUT
    kinds[len(inputs) : n - 1] = ANCHOR
    a, f = n - 2, n - 1
    springs = np.array([[a, f], [f, 3]])
    params = {
        "k1": np.array(k1),
        "k3": np.array(k3),
        "d1": np.array([3.0, 3.0]),
        "d3": np.array([1.0, 1.0]),
    }
    net = pack_network(arm.geometry(), arm.inputs, pos, kinds, np.ones(n), springs, params, {})
    return net, exp


def input3(q):
    t1, t12 = q[0], q[0] + q[1]
    p = SHOULDER + L1 * np.array([math.cos(t1), math.sin(t1)])
    p = p + AL * np.array([math.cos(t12), math.sin(t12)])
    d1 = L1 * np.array([-math.sin(t1), math.cos(t1)]) + AL * np.array(
        [-math.sin(t12), math.cos(t12)]
    )
    d2 = AL * np.array([-math.sin(t12), math.cos(t12)])
    return p, np.stack([d1, d2], axis=1)  # (2,), (2, 2): ∂p/∂θj in column j


def closed_form(q, net):
    """Lengths and ∂L/∂θ (2, 2) of the stretched straight chain at pose q: equal tensions
    T_a(Δa) = T_b(Δb), Δa + Δb = D − rest_a − rest_b; dΔa/dD = T_b'/(T_a' + T_b')."""
    p, dp = input3(q)
    d = float(np.hypot(*(p - ANCHOR_AT)))
    u = (p - ANCHOR_AT) / d
    ra, rb = net.rest_length
    ka, kb = net.k1
    ca, cb = net.k3
    total = d - ra - rb

    def gap(x):
        return (ka * x + ca * x**3) - (kb * (total - x) + cb * (total - x) ** 3)

    da = brentq(gap, 0.0, total, xtol=1e-14)
    db = total - da
    ta, tb = ka + 3 * ca * da**2, kb + 3 * cb * db**2
    dd = u @ dp  # ∂D/∂θ, (2,)
    jac = np.stack([tb / (ta + tb) * dd, ta / (ta + tb) * dd])  # springs × θ
    return np.array([ra + da, rb + db]), jac


@pytest.mark.parametrize("k3", [(0.0, 0.0), (40.0, 5.0)])
def test_statics_equilibrium_and_jacobian_are_the_closed_form(k3):
    net, _ = chain(k3=k3)
    st = Statics(net)
    x = np.asarray(net.positions)
    for q in ([1.9, -0.6], [1.6, -1.2], [2.2, -1.0], [1.3, -0.9]):
        q = np.array(q)
        xe = st.equilibrium(q, x)
        assert xe is not None
        lengths, jac = closed_form(q, net)
        assert np.allclose(net.lengths(xe), lengths, rtol=0, atol=1e-9)
        assert np.allclose(st.jacobian(xe, q), jac, rtol=1e-7, atol=1e-9)
        x = xe


def test_a_compressed_chain_takes_the_least_squares_response():
    # both springs of the chain pushed together along their line: the free mass's transverse
    # stiffness is negative, K_ff is not positive definite, and the Jacobian takes the
    # least-squares response; it is the exact linear response −K_ff⁻¹·K_fi·ẋ_in (a 2 × 2
    # system of full rank), for any rates of the inputs
    net, _ = chain()
    st = Statics(net)
    q = np.array([1.9, -0.6])
    x = np.array(net.positions, dtype=np.float64)
    x[st.inp] = st.input_positions(q)
    anchor, free = x[len(x) - 2], len(x) - 1
    u = (x[3] - anchor) / np.hypot(*(x[3] - anchor))
    ra, rb = net.rest_length
    d = 0.8 * (ra + rb)  # the input pulled in along the line: both springs compressed
    x[3] = anchor + d * u  # (input 3 stands where the chain's line meets it, off the arm)
    x[free] = anchor + 0.5 * (d + ra - rb) * u  # where the two pushes balance
    k = st.stiffness(x)
    kff = k[np.ix_(st.fdof, st.fdof)]
    assert np.linalg.eigvalsh(kff)[0] < 0
    rates = np.random.default_rng(3).normal(size=(2, len(st.inp), 2))
    jac, dx = st.jacobian(x, q, positions=True, rates=rates)
    din = rates.reshape(2, -1)
    want = -np.linalg.solve(kff, k[np.ix_(st.fdof, st.idof)] @ din.T).T
    scale = np.abs(np.linalg.inv(kff)).max() * np.abs(k).max() * np.abs(din).max()
    assert_close_conditioned(dx[:, free], want.reshape(2, 2), scale, 64)
    np.testing.assert_array_equal(dx[:, st.inp], rates)
    assert jac.shape == (net.n_springs, 2) and np.all(np.isfinite(jac))


def _assert_same_rounding(batched, single, rates) -> None:
    """Points or velocities of the paper's arm computed twice (batched, one at a time): within
    the rounding of a few products of cos/sin with lengths up to the arm's reach (20 + offsets),
    times the joint rates' size for velocities (batched and single calls of NumPy's cos/sin may
    run different loops: the same bits are not a contract)."""
    scale = 25.0 * np.abs(rates).sum(axis=-1, keepdims=True)[..., None] if np.ndim(rates) else 25.0
    assert_close_conditioned(batched, single, scale, 16)


def test_attachment_velocities_for_several_joint_rates_are_the_points_derivative():
    # the Jacobian's columns at once (numpy.eye(2)), as the diagnostics take them: each row
    # equals its own call (within the rounding of the trigonometry: NumPy may take another
    # cos/sin loop for another shape or stride), and the central difference of the points
    from lmorph.arm import attachment_points, attachment_velocities

    net, _ = chain()
    i = net.indices(INPUT)
    where = (net.arm, net.segment[i], net.at[i], net.offset[i])
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, rates = rng.uniform(-3, 3, size=2), rng.normal(size=(3, 2))
        both = attachment_velocities(where[0], q, rates, *where[1:])
        assert both.shape == (3, len(i), 2)
        for k in range(3):
            _assert_same_rounding(
                both[k], attachment_velocities(where[0], q, rates[k], *where[1:]), rates[k]
            )
        jac = attachment_velocities(where[0], q, np.eye(2), *where[1:])
        for j in range(2):
            h = 1e-6 * np.eye(2)[j]
            fd = (
                attachment_points(where[0], q + h, *where[1:])
                - attachment_points(where[0], q - h, *where[1:])
            ) / 2e-6
            assert np.allclose(jac[j], fd, rtol=0, atol=1e-7)


def test_attachment_points_and_velocities_of_several_poses_are_each_poses_own():
    # the diagnostics take every pose's inputs at once: each pose's rows must equal its own
    # call (within the trigonometry's rounding), for one joint rate and for several, and for
    # any leading shape
    from lmorph.arm import attachment_points, attachment_velocities

    net, _ = chain()
    i = net.indices(INPUT)
    arm, where = net.arm, (net.segment[i], net.at[i], net.offset[i])
    rng = np.random.default_rng(4)
    poses = rng.uniform(-3, 3, size=(12, 2))
    rates = rng.normal(size=(3, 2))
    pts = attachment_points(arm, poses, *where)
    vel = attachment_velocities(arm, poses, rates, *where)
    one = attachment_velocities(arm, poses, rates[0], *where)
    assert pts.shape == (12, len(i), 2) and vel.shape == (12, 3, len(i), 2)
    assert one.shape == (12, len(i), 2)
    for p, q in enumerate(poses):
        _assert_same_rounding(pts[p], attachment_points(arm, q, *where), np.ones(2))
        _assert_same_rounding(vel[p], attachment_velocities(arm, q, rates, *where), rates)
        _assert_same_rounding(one[p], attachment_velocities(arm, q, rates[0], *where), rates[0])
    grid = poses.reshape(3, 4, 2)
    _assert_same_rounding(attachment_points(arm, grid, *where).reshape(pts.shape), pts, 1.0)
    _assert_same_rounding(
        attachment_velocities(arm, grid, rates, *where).reshape(vel.shape), vel, rates
    )


def test_control_diagnostics_of_the_chain():
    net, exp = chain(k3=(40.0, 5.0))
    res = run_control(net, exp.control, exp.physics, 3, trajectory=exp.trajectory())
    d = control_diagnostics(net, res, exp.control, exp.physics, poses=24)
    assert d.poses_used == 24
    gt = res.train_guidance
    spc = round(exp.control.trajectory.period / exp.physics.dt)
    angles = np.asarray(gt.angles)[gt.approach_steps :]
    W = np.asarray(res.fit.weights)
    jacs = [closed_form(angles[round(k * spc / 24)], net)[1] for k in range(24)]
    sens = np.mean([np.linalg.norm(j, axis=0) for j in jacs], axis=0)
    assert d.pose_sensitivity == pytest.approx(tuple(sens), rel=1e-7)
    assert d.field_divergence == pytest.approx(np.mean([np.trace(W @ j) for j in jacs]), rel=1e-6)
    assert d.readout_norm == pytest.approx(float(np.linalg.norm(W)))

    # blow gain: the experiment's first blow (5 N along x on every free mass) at the pose of
    # the cycle where it comes (15 s after the fade, which is one cycle after phase 0: phase
    # 0.5), against an independent solution of the free mass's force balance
    q = angles[spc // 2]
    p, _ = input3(q)
    ra, rb = net.rest_length

    def net_force(xf, load):
        out = np.asarray(load, dtype=float).copy()
        for end, rest, k1, k3 in (
            (ANCHOR_AT, ra, net.k1[0], net.k3[0]),
            (p, rb, net.k1[1], net.k3[1]),
        ):
            length = np.hypot(*(xf - end))
            delta = length - rest
            out -= (k1 * delta + k3 * delta**3) * (xf - end) / length  # tension pulls to `end`
        return out

    def relaxed(load):
        start = ANCHOR_AT + (p - ANCHOR_AT) * 0.5
        xf = fsolve(net_force, start, args=(load,), xtol=1e-13)
        assert np.max(np.abs(net_force(xf, load))) < 1e-10
        return np.array([np.hypot(*(xf - ANCHOR_AT)), np.hypot(*(p - xf))])

    dl = relaxed([5.0, 0.0]) - relaxed([0.0, 0.0])
    v = np.asarray(gt.v_pre)[gt.approach_steps : gt.approach_steps + spc]
    want = np.max(np.abs(W @ dl)) / math.sqrt(np.mean(v**2))
    assert d.blow_gain == pytest.approx(want, rel=1e-5)


def test_diagnostics_in_study_rows_and_cost():
    """A grown network's closed-loop row carries the four diagnostics; evaluate() stays
    reproducible."""
    from lmorph.study.evaluate import EvaluationSpec, evaluate

    exp = load_experiment()
    spec = EvaluationSpec(experiment=exp, seed=11, family="grown", evaluations=("closed_loop",))
    row = evaluate(spec).to_row()
    assert row["trained"]
    assert len(row["pose_sensitivity"]) == 2 and all(v > 0 for v in row["pose_sensitivity"])
    for key in ("readout_norm", "blow_gain"):
        assert row[key] > 0
    assert math.isfinite(row["field_divergence"])
    again = evaluate(spec).to_row()
    assert {k: v for k, v in row.items() if k != "time_s"} == {
        k: v for k, v in again.items() if k != "time_s"
    }
