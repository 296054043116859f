"""The compiled kernel against the NumPy reference, the batch kernel, determinism, errors,
the [physics] schema."""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from lmorph import seeds as seeds_mod
from lmorph.errors import ConfigError, SimulationError
from lmorph.network import ANCHOR, FREE, INPUT, Network
from lmorph.physics import (
    ForceWindow,
    PhysicsConfig,
    Readout,
    RecordingBuffers,
    State,
    simulate,
    simulate_batch,
)
from lmorph.physics.reference import simulate_reference
from tests.helpers import one_spring, random_network, smooth_velocity

FIELDS = ("time", "lengths", "effector", "angles", "omega", "command")
ROOT = Path(__file__).resolve().parents[1]
SEMI = PhysicsConfig(integrator="semi-implicit")


def _readout(net: Network, seed: int, scale: float = 2e-3) -> Readout:
    rng = np.random.default_rng(seed)
    return Readout(scale * rng.standard_normal((2, net.n_springs)), -scale * rng.standard_normal(2))


def _assert_close(a, b, atol: float) -> None:
    for name in FIELDS:
        np.testing.assert_allclose(
            getattr(a, name), getattr(b, name), rtol=0, atol=atol, err_msg=name
        )
    if a.positions is not None:
        np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=atol)
    if a.torque is not None:
        np.testing.assert_allclose(a.torque, b.torque, rtol=0, atol=atol * 1e3)
    for name in ("positions", "velocities", "angles", "omega"):
        np.testing.assert_allclose(
            getattr(a.final, name),
            getattr(b.final, name),
            rtol=0,
            atol=atol,
            err_msg=f"final.{name}",
        )


def _assert_equal(a, b) -> None:
    """Bit for bit: a contract of one compiled code path (the batch kernel calls the single
    one; a resumed or split run continues the same arithmetic; the same seed draws the same
    noise; docs/physics.md), so it holds on every CPU; never used between the kernel and the
    NumPy reference (:func:`_assert_close`)."""
    for name in (*FIELDS, "positions", "torque"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert np.array_equal(x, y), name
    for name in ("positions", "velocities", "angles", "omega"):
        assert np.array_equal(getattr(a.final, name), getattr(b.final, name)), name


@pytest.fixture
def reference_needs(monkeypatch) -> list[float]:
    """The substeps the reference's stability bound asks for, step by step (not rounded)."""
    from lmorph.physics import reference

    needs: list[float] = []
    real = reference.stability_substeps

    def spy(*args, **kwargs):
        need, worst = real(*args, **kwargs)
        needs.append(need)
        return need, worst

    monkeypatch.setattr(reference, "stability_substeps", spy)
    return needs


def _assert_counts_far_from_rounding(needs: list[float], fewest: int) -> None:
    """The adaptive substep count is an integer decision, max(fewest, ceil(need)), taken by the
    kernel and the reference from states that agree to about 1e-10: their counts can be
    compared exactly only while no need lies that close to an integer above ``fewest``. The
    margin is measured here (it is about 2e-4 relative for these runs) so that the exact
    comparison of counts cannot hinge on the last bits of one CPU's arithmetic."""
    n = np.asarray(needs)
    n = n[n > fewest]
    if n.size:
        assert (np.abs(n - np.round(n)) / n).min() > 1e-6


CASES = {
    "kinematic-guided": dict(config=PhysicsConfig()),
    "kinematic-faded-noise-blow": dict(
        config=PhysicsConfig(substeps=2, gravity=(0.0, -1.0)),
        fade=True,
        noise=0.05,
        forces=(ForceWindow(0.3, 0.2, (5.0, 0.0)),),
    ),
    "dynamic-guided-blow": dict(
        config=PhysicsConfig(arm="dynamic"), forces=(ForceWindow(0.5, 0.5, (5.0, 0.0)),)
    ),
    "dynamic-faded-limits-gravity": dict(
        config=PhysicsConfig(
            arm="dynamic",
            substeps=2,
            gravity=(0.0, -9.81),
            torque_limit=(300.0, 150.0),
            joint_limits_deg=((85.0, 95.0), (-5.0, 3.0)),
        ),
        fade=True,
        noise=0.02,
        forces=(ForceWindow(0.2, 0.1, (0.0, 5.0), masses=(0, 3, 22)),),
    ),
}


@pytest.mark.parametrize("integrator", ["semi-implicit", "adaptive"])
@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("seed", [1, 2])
def test_kernel_matches_numpy_reference(
    case: str, seed: int, integrator: str, reference_needs: list[float]
) -> None:
    spec = CASES[case]
    net = random_network(seed, n_free=20)
    steps = 2000
    kwargs = dict(
        config=spec["config"].model_copy(update={"integrator": integrator}),
        v_pre=smooth_velocity(steps, amp=0.08),
        forces=spec.get("forces", ()),
        record_positions=True,
        sensor_noise=spec.get("noise", 0.0),
        seed=seed,
    )
    if spec.get("fade"):
        kwargs["lam"] = np.clip(1.5 - np.arange(steps) / 1000, 0.0, 1.0)
        kwargs["readout"] = _readout(net, seed)
    fast = simulate(net, steps, **kwargs)
    slow = simulate_reference(net, steps, **kwargs)
    assert fast.rows == steps + 1
    # the run must actually move: masses, arm and (where faded) the readout
    assert np.ptp(fast.lengths, axis=0).max() > 1e-3
    assert np.ptp(fast.angles, axis=0).max() > 1e-3
    _assert_close(fast, slow, atol=1e-10)
    _assert_counts_far_from_rounding(reference_needs, kwargs["config"].substeps)
    assert np.array_equal(fast.substeps, slow.substeps)
    assert fast.substeps_total == slow.substeps_total == int(np.sum(fast.substeps))


@pytest.mark.parametrize("arm", ["kinematic", "dynamic"])
def test_kernel_matches_reference_while_the_adaptive_substeps_vary(
    arm: str, reference_needs: list[float]
) -> None:
    # a sudden start at 0.6 rad/s, then slowing down: the bound asks for many substeps at
    # first, then fewer; a force window starts and ends inside steps of different counts
    net = random_network(3, n_free=15)
    steps = 400
    kwargs = dict(
        config=PhysicsConfig(arm=arm),
        v_pre=np.linspace(1.0, 0.0, steps)[:, None] * (0.6, -0.4),
        forces=(ForceWindow(0.0017, 0.0061, (40.0, -20.0)), ForceWindow(0.2, 0.1, (5.0, 0.0))),
        record_positions=True,
    )
    fast = simulate(net, steps, **kwargs)
    slow = simulate_reference(net, steps, **kwargs)
    assert fast.substeps.max() >= 8 and fast.substeps[:-1].min() <= 3
    _assert_counts_far_from_rounding(reference_needs, 1)
    assert np.array_equal(fast.substeps, slow.substeps)
    _assert_close(fast, slow, atol=1e-10)


def test_batch_is_bit_identical_to_single_runs() -> None:
    nets = [random_network(10 + k, n_free=n) for k, n in enumerate((8, 30, 15, 22, 12))]
    nets.append(random_network(20, n_free=10, arm=False))  # no arm, no inputs
    nets.append(
        Network(
            positions=[(0.0, 0.0), (1.0, 0.0)],
            masses=[1.0, 2.0],
            kinds=[FREE, FREE],
            springs=np.zeros((0, 2)),
            rest_length=[],
            k1=[],
            k3=[],
            d1=[],
            d3=[],
        )
    )  # no springs
    steps = 300
    config = PhysicsConfig(arm="dynamic", substeps=2, gravity=(0.0, -0.5))
    # the first network starts suddenly: its substeps vary, the others' do not
    v_pres = [smooth_velocity(steps, amp=0.05 + 0.01 * k) for k in range(len(nets))]
    v_pres[0] = np.full((steps, 2), (0.8, -0.5))
    lam = np.linspace(1.0, 0.0, steps)
    readouts = [_readout(n, k) for k, n in enumerate(nets)]
    forces = [ForceWindow(0.1, 0.05, (5.0, 0.0))]
    seeds = [np.random.SeedSequence(7).spawn(len(nets))[k] for k in range(len(nets))]
    batch = simulate_batch(
        nets,
        steps,
        config=config,
        v_pre=v_pres,
        lam=lam,
        readout=readouts,
        forces=forces,
        record_every=3,
        record_positions=True,
        sensor_noise=0.01,
        seed=seeds,
        buffers=RecordingBuffers(),
    )
    assert len(batch) == len(nets)
    for k, net in enumerate(nets):
        single = simulate(
            net,
            steps,
            config=config,
            v_pre=v_pres[k],
            lam=lam,
            readout=readouts[k],
            forces=forces,
            record_every=3,
            record_positions=True,
            sensor_noise=0.01,
            seed=seeds[k],
        )
        _assert_equal(batch[k], single)
        assert np.array_equal(batch[k].substeps, single.substeps)
    assert batch[0].substeps.max() > 2
    # one seed for the batch: network k's noise seed is the seed's stream "physics.sensor", k
    batch2 = simulate_batch(
        nets[:2],
        steps,
        config=config,
        v_pre=v_pres[0],
        lam=lam,
        readout=readouts[:2],
        sensor_noise=0.01,
        seed=7,
    )
    single = simulate(
        nets[1],
        steps,
        config=config,
        v_pre=v_pres[0],
        lam=lam,
        readout=readouts[1],
        sensor_noise=0.01,
        seed=seeds_mod.sequence(7, "physics.sensor", 1),
    )
    _assert_equal(batch2[1], single)


def test_batch_reports_the_unstable_network() -> None:
    nets = [random_network(1), random_network(2)]
    with pytest.raises(SimulationError, match=r"^network 1: simulation unstable at step") as err:
        simulate_batch(nets, 50, forces=[[], [ForceWindow(0.0, 1.0, (1e5, 0.0))]])
    with pytest.raises(SimulationError) as single:
        simulate(nets[1], 50, forces=[ForceWindow(0.0, 1.0, (1e5, 0.0))])
    e, s = err.value, single.value
    assert e.network == 1 and s.network is None
    assert (e.kind, e.step, e.time, e.spring) == (s.kind, s.step, s.time, s.spring)
    _assert_equal(e.partial, s.partial)


def test_adaptive_runs_are_bit_identical_and_continue_exactly() -> None:
    net = random_network(13)
    kw = dict(
        v_pre=np.full((1500, 2), (0.7, -0.4)),
        lam=np.clip(2.0 - np.arange(1500) / 500, 0.0, 1.0),
        readout=_readout(net, 13),
        sensor_noise=0.01,
        seed=3,
        forces=[ForceWindow(0.3, 0.5, (5.0, 0.0))],
        record_positions=True,
    )
    a = simulate(net, 1500, **kw)
    b = simulate(net, 1500, **kw)
    _assert_equal(a, b)
    assert np.array_equal(a.substeps, b.substeps) and a.substeps.max() > 4
    # the substep count is a function of the state only: a run split in two is the same run
    # (without sensor noise, whose counter restarts with each run)
    kw.update(sensor_noise=0.0)
    a = simulate(net, 1500, **kw)
    first = simulate(net, 700, **{**kw, "v_pre": kw["v_pre"][:700], "lam": kw["lam"][:700]})
    rest = simulate(
        net,
        800,
        **{**kw, "v_pre": kw["v_pre"][700:], "lam": kw["lam"][700:]},
        initial=first.final,
    )
    assert np.array_equal(rest.lengths, a.lengths[700:])
    assert np.array_equal(rest.substeps[:-1], a.substeps[700:-1])
    assert np.array_equal(rest.final.positions, a.final.positions)


def test_adaptive_equals_semi_implicit_where_one_substep_is_enough() -> None:
    net = random_network(14)
    kw = dict(v_pre=smooth_velocity(800), record_positions=True)
    adaptive = simulate(net, 800, **kw)
    assert np.all(adaptive.substeps[:-1] == 1) and adaptive.substeps_total == 800
    _assert_equal(adaptive, simulate(net, 800, config=SEMI, **kw))


def test_force_window_impulse_with_varying_substeps() -> None:
    # two free masses, nothing fixed: momentum changes only by the window's impulse
    net = Network(
        positions=[(0.0, 0.0), (2.0, 0.0)],
        velocities=[(-3.0, 0.0), (3.0, 0.0)],
        masses=[1.0, 2.0],
        kinds=[FREE, FREE],
        springs=[(0, 1)],
        rest_length=[2.0],
        k1=[5.0],
        k3=[100.0],
        d1=[2.0],
        d3=[150.0],
    )
    force, start, duration = 7.0, 0.00137, 0.0123
    rec = simulate(net, 40, forces=[ForceWindow(start, duration, (force, 0.0), masses=(1,))])
    assert rec.substeps[0] > 10 and rec.substeps[-2] < rec.substeps[0] / 2
    p0 = np.sum(net.masses[:, None] * net.velocities, axis=0)
    p1 = np.sum(net.masses[:, None] * rec.final.velocities, axis=0)
    h_max = 1e-3 / rec.substeps[:-1].min()
    assert abs(p1[0] - p0[0] - force * duration) <= force * h_max
    assert p1[1] == pytest.approx(p0[1], abs=1e-12)


def test_determinism_and_seeds() -> None:
    net = random_network(3)
    kw = dict(v_pre=smooth_velocity(400), lam=0.5, readout=_readout(net, 3), sensor_noise=0.1)
    a = simulate(net, 400, seed=11, **kw)
    b = simulate(net, 400, seed=11, **kw)
    c = simulate(net, 400, seed=12, **kw)
    _assert_equal(a, b)
    assert not np.array_equal(a.command, c.command)
    # without noise the seed does not matter
    kw["sensor_noise"] = 0.0
    _assert_equal(simulate(net, 400, seed=1, **kw), simulate(net, 400, seed=2, **kw))


def test_record_every_subsamples_the_full_recording() -> None:
    net = random_network(4)
    vp = smooth_velocity(1000)
    full = simulate(net, 1000, v_pre=vp, record_positions=True)
    sub = simulate(net, 1000, v_pre=vp, record_every=7, record_positions=True)
    assert sub.rows == 1000 // 7 + 1
    for name in (*FIELDS, "positions"):
        assert np.array_equal(getattr(sub, name), getattr(full, name)[::7]), name
    assert np.array_equal(sub.final.positions, full.final.positions)


def test_continuing_from_a_state_equals_one_long_run() -> None:
    net = random_network(5)
    config = PhysicsConfig(arm="dynamic")
    vp = smooth_velocity(1000)
    whole = simulate(net, 1000, config=config, v_pre=vp)
    first = simulate(net, 600, config=config, v_pre=vp[:600])
    rest = simulate(net, 400, config=config, v_pre=vp[600:], initial=first.final)
    assert rest.time[0] == pytest.approx(0.6)
    assert np.array_equal(rest.lengths, whole.lengths[600:])
    assert np.array_equal(rest.angles, whole.angles[600:])
    assert np.array_equal(rest.final.velocities, whole.final.velocities)


def test_buffers_are_reused_and_give_the_same_numbers() -> None:
    net = random_network(6)
    buf = RecordingBuffers()
    a = simulate(net, 500, v_pre=smooth_velocity(500), buffers=buf)
    first = a.lengths.copy()
    nbytes = buf.nbytes
    b = simulate(net, 500, v_pre=smooth_velocity(500), buffers=buf)
    assert buf.nbytes == nbytes
    assert np.shares_memory(a.lengths, b.lengths)
    assert np.array_equal(first, b.lengths)
    assert np.array_equal(first, simulate(net, 500, v_pre=smooth_velocity(500)).lengths)
    assert not b.lengths.flags.writeable


def test_network_without_arm_or_inputs() -> None:
    net = random_network(7, n_free=12, arm=False)
    rec = simulate(net, 500, config=PhysicsConfig(gravity=(0.0, -9.81)), record_positions=True)
    anchors = net.kinds == ANCHOR
    assert np.all(rec.positions[:, anchors] == net.positions[anchors])
    assert rec.positions[-1, ~anchors, 1].mean() < net.positions[~anchors, 1].mean()
    assert np.all(rec.effector == 0.0) and np.all(rec.angles == 0.0)
    assert rec.torque is None


# ------------------------------------------------------------------ instability and errors
def _stopped(fn, *args, **kwargs) -> SimulationError:
    with pytest.raises(SimulationError) as err:
        fn(*args, **kwargs)
    return err.value


def _check_partial(err: SimulationError) -> None:
    """The partial recording holds the rows before the failure: all of step < err.step, and
    the failing step's own row when its state passed the checks (a failure in a later substep
    or of the bound)."""
    rec = err.partial
    passed = err.kind == "bound" or err.time > err.step * 1e-3 + 1e-12
    assert rec is not None and rec.final.time == err.time
    assert rec.rows == err.step + int(passed)
    assert np.all(np.isfinite(rec.lengths)) and np.all(np.isfinite(rec.angles))
    np.testing.assert_allclose(rec.time, np.arange(rec.rows) * 1e-3)
    assert not rec.lengths.flags.writeable


@pytest.mark.parametrize("integrator", ["semi-implicit", "adaptive"])
def test_runaway_extension_names_step_time_and_spring(integrator: str) -> None:
    net = one_spring(k1=1.0, x0=2.0)
    blow = [ForceWindow(0.0, 10.0, (50.0, 0.0))]
    config = PhysicsConfig(max_stretch=3.0, integrator=integrator)
    err = _stopped(simulate, net, 5000, config=config, forces=blow, record_positions=True)
    msg = str(err)
    assert "step" in msg and "t = " in msg and "spring 0 (masses 0-1)" in msg
    assert "runaway extension" in msg and "\n" not in msg
    assert err.kind == "runaway" and err.spring == 0 and err.network is None
    assert err.time == pytest.approx(err.step * 1e-3)
    _check_partial(err)
    # the last recorded length is within the limit, the next one is not
    assert err.partial.lengths[-1, 0] <= 6.0
    # the reported step is the first with length > 3 * rest: the reference agrees
    ref = _stopped(simulate_reference, net, 5000, config=config, forces=blow)
    assert (ref.kind, ref.step, ref.spring) == (err.kind, err.step, err.spring)
    assert ref.time == pytest.approx(err.time) and ref.partial.rows == err.partial.rows
    np.testing.assert_allclose(ref.partial.lengths, err.partial.lengths, atol=1e-10)


def test_non_finite_state_raises() -> None:
    net = random_network(8)
    err = _stopped(
        simulate,
        net,
        100,
        forces=[ForceWindow(0.0, 1.0, (1e308, 1e308))],
        config=PhysicsConfig(max_stretch=1e300),
    )
    assert "non-finite state" in str(err) and err.kind == "non-finite"
    assert err.step == 1 and err.spring is not None and err.partial.rows == 1


def test_cubic_damper_blow_up_is_detected() -> None:
    # an abrupt 1 rad/s start drives the explicit cubic damper unstable at dt = 1 ms
    net = random_network(9)
    err = _stopped(simulate, net, 2000, v_pre=(0.0, 1.0), config=SEMI)
    assert re.match(r"simulation unstable at step \d+ \(t = ", str(err))
    assert 'use integrator = "adaptive"' in str(err)
    # smaller substeps cure the same run where the speed is moderate
    simulate(net, 200, v_pre=(0.0, 0.3), config=SEMI.model_copy(update={"substeps": 4}))
    # and the adaptive integrator takes the 1 rad/s start in as many substeps as it needs
    rec = simulate(net, 2000, v_pre=(0.0, 1.0))
    assert rec.substeps[0] > rec.substeps[1] > 4


def test_adaptive_cap_is_the_instability_error() -> None:
    net = random_network(9)
    config = PhysicsConfig(max_substeps=3)
    err = _stopped(simulate, net, 2000, v_pre=(0.0, 1.0), config=config)
    msg = str(err)
    assert err.kind == "bound" and err.step == 0 and err.spring is not None
    assert "stability bound asks for" in msg and "max_substeps = 3" in msg
    assert f"spring {err.spring} (masses" in msg and "length/s" in msg
    # the state of the failing step passed its checks: its row is in the partial recording
    assert err.partial.rows == 1 and err.partial.substeps[0] == 0
    ref = _stopped(simulate_reference, net, 2000, v_pre=(0.0, 1.0), config=config)
    assert (ref.kind, ref.step, ref.spring) == (err.kind, err.step, err.spring)


def test_arm_blow_up_raises() -> None:
    arm_only = random_network(1, n_free=0, anchors=0)
    assert arm_only.n_springs == 0 and arm_only.count(INPUT) == 4
    config = PhysicsConfig(arm="dynamic", motor_gain=(1e9, 1e9), torque_limit=(1e300, 1e300))
    err = _stopped(simulate, arm_only, 3000, config=config, v_pre=(1.0, 1.0))
    assert "arm's angles or joint velocities" in str(err)
    assert err.kind == "arm" and err.spring is None and err.partial.rows == err.step


def test_isolated_mass_blow_up_raises_at_the_end() -> None:
    net = Network(
        positions=[(0.0, 0.0)],
        masses=[1e-10],
        kinds=[FREE],
        springs=np.zeros((0, 2)),
        rest_length=[],
        k1=[],
        k3=[],
        d1=[],
        d3=[],
    )
    err = _stopped(simulate, net, 10, forces=[ForceWindow(0.0, 1.0, (1e308, 0.0))])
    assert re.search(r"mass 0 .* non-finite", str(err))
    assert err.kind == "non-finite" and err.step == 10 and err.spring is None
    assert err.partial.rows == 11 and err.time == pytest.approx(0.01)


def test_simulation_error_fields_survive_pickling() -> None:
    net = one_spring(k1=1.0, x0=2.0)
    config = PhysicsConfig(max_stretch=3.0)
    err = _stopped(simulate, net, 5000, config=config, forces=[ForceWindow(0.0, 10.0, (50.0, 0.0))])
    again = pickle.loads(pickle.dumps(err))
    assert isinstance(again, SimulationError) and str(again) == str(err)
    assert (again.kind, again.step, again.time, again.spring) == (
        err.kind,
        err.step,
        err.time,
        err.spring,
    )
    assert np.array_equal(again.partial.lengths, err.partial.lengths)
    # an argument error carries no fields
    bad = _stopped(simulate, net, -1)
    assert (bad.kind, bad.step, bad.time, bad.spring, bad.partial) == (None,) * 5


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(v_pre=np.zeros((3, 2))), "v_pre must have shape"),
        (dict(v_pre=(np.nan, 0.0)), "v_pre must be finite"),
        (dict(lam=1.5), r"lam must lie in \[0, 1\]"),
        (dict(lam=0.5), "a readout is required"),
        (
            dict(lam=0.5, readout=Readout(np.zeros((2, 3)), np.zeros(2))),
            "readout weights have shape",
        ),
        (dict(record_every=0), "record_every"),
        (dict(sensor_noise=-1.0), "sensor_noise"),
        (dict(forces=[ForceWindow(0.0, 1.0, (1.0, 0.0), masses=(999,))]), "out of range"),
        (
            dict(initial=State(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros(2), np.zeros(2), 0.0)),
            "initial state has 2 masses",
        ),
        (
            dict(config=PhysicsConfig(joint_limits_deg=((0.0, 10.0), (-5.0, 5.0)))),
            "outside joint_limits_deg",
        ),
    ],
)
def test_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(SimulationError, match=match):
        simulate(random_network(1), 10, **kwargs)


def test_negative_steps() -> None:
    with pytest.raises(SimulationError, match="steps"):
        simulate(random_network(1), -1)


def test_zero_steps_gives_the_initial_row() -> None:
    net = random_network(1)
    rec = simulate(net, 0, record_positions=True)
    assert rec.rows == 1
    np.testing.assert_allclose(rec.lengths[0], net.rest_length, atol=1e-12)
    np.testing.assert_allclose(rec.positions[0], net.positions, atol=1e-12)


# --------------------------------------------------------------------------------- config
def test_one_schema_whose_defaults_are_the_paper_experiment() -> None:
    import tomllib

    from lmorph.config import load_experiment

    paper = tomllib.loads((ROOT / "src" / "lmorph" / "data" / "paper.toml").read_text())
    assert PhysicsConfig.from_mapping(paper["physics"], "paper.toml") == PhysicsConfig()
    assert load_experiment().config.physics == PhysicsConfig()
    assert PhysicsConfig().integrator == "adaptive"
    with pytest.raises(ValidationError):
        PhysicsConfig().dt = 2e-3  # frozen


def test_physics_section_maps_the_toml_table() -> None:
    cfg = PhysicsConfig.from_mapping(
        {
            "dt": 5e-4,
            "substeps": 2,
            "arm": "dynamic",
            "gravity": [0, -9.81],
            "torque_limit": 50,
            "joint_limits_deg": [[0, 180], [-150, 150]],
        },
        "exp.toml",
    )
    assert cfg == PhysicsConfig(
        dt=5e-4,
        substeps=2,
        arm="dynamic",
        gravity=(0.0, -9.81),
        torque_limit=(50.0, 50.0),
        joint_limits_deg=((0.0, 180.0), (-150.0, 150.0)),
    )
    assert PhysicsConfig.from_mapping({}) == PhysicsConfig()


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"dtt": 1e-3}, r"exp.toml: physics.dtt: unknown key"),
        ({"dt": -1.0}, r"exp.toml: physics.dt: "),
        ({"arm": "floppy"}, r"exp.toml: physics.arm: "),
        ({"link_masses": [1.0, 0.0]}, r"physics.link_masses: "),
        ({"joint_limits_deg": [[10, 0], [0, 1]]}, r"physics: "),
        ({"substeps": 0}, r"physics.substeps"),
        ({"integrator": "implicit"}, r"exp.toml: physics.integrator: "),
        ({"max_substeps": 2, "substeps": 3}, r"max_substeps \(2\) must be >= substeps \(3\)"),
        ({"max_substeps": 0}, r"physics.max_substeps"),
    ],
)
def test_physics_section_errors_name_the_key(table: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        PhysicsConfig.from_mapping(table, "exp.toml")


def test_physics_config_validates() -> None:
    with pytest.raises(ConfigError, match=r"^PhysicsConfig: physics.dt: .*greater than 0"):
        PhysicsConfig(dt=0.0)
    with pytest.raises(ConfigError, match=r"physics\.max_stretch"):
        PhysicsConfig(max_stretch=0.5)
    with pytest.raises(ConfigError, match=r"physics\.integrator"):
        PhysicsConfig(integrator="rk4")
    assert PhysicsConfig(dt=1e-3, substeps=4).h == pytest.approx(2.5e-4)
    assert PhysicsConfig(gravity=2, torque_limit=[3, 4]).gravity == (2.0, 2.0)
    # semi-implicit needs no cap
    assert PhysicsConfig(integrator="semi-implicit", substeps=8, max_substeps=1).substeps == 8
    with pytest.raises(TypeError, match="PhysicsConfig"):
        simulate(random_network(1), 10, config={"dt": 1e-3})


def test_from_mapping_names_the_file_and_key():
    from lmorph.errors import ConfigError

    assert PhysicsConfig.from_mapping({"dt": 2e-3}).dt == 2e-3
    with pytest.raises(ConfigError, match=r"my\.toml: physics\.dtt"):
        PhysicsConfig.from_mapping({"dtt": 1e-3}, "my.toml")


def test_the_batch_runs_each_networks_own_integrator_after_both_ran() -> None:
    # regression: the two single-network kernels were closures of one name; with Numba's
    # cache warm, a process that had run the CLI and a semi-implicit run linked run_batch to
    # the semi-implicit loop for adaptive networks. The sequence that showed it, in a fresh
    # process (the cache is warm by now: earlier tests filled it)
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    ids = [
        "tests/test_limits.py::test_the_memory_limit_is_named_and_can_be_raised",
        "tests/test_physics.py::test_kernel_matches_numpy_reference[1-kinematic-guided-semi-implicit]",
        "tests/test_physics.py::test_batch_is_bit_identical_to_single_runs",
    ]
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *ids],
        cwd=root,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stdout[-3000:]
