"""Physics benchmark: the compiled kernel against its floor, the NumPy reference and PyBullet.

One run prints one side-by-side table for 20, 50, 100 and 200 springs: ns per spring update,
steps per second and the ratio to the floor, for

- ``kernel``: :func:`lmorph.physics.simulation` (1 thread; recording every step into reused
  buffers),
- ``batch``: the parallel batch kernel on 256 networks, 1 and 2 threads (kernel call only;
  ns per spring update is wall time / (networks · steps · springs), steps/s counts
  network-steps),
- ``numpy``: the NumPy reference implementation (one vectorised step at a time),
- ``pybullet``: PyBullet (the paper's engine) with the spring forces computed in Python (NumPy)
  each step and applied with ``applyExternalForce`` (input masses moved kinematically),
- ``floor``: a compiled loop that only takes each spring's square root and division over the
  same position arrays.

The test networks are random Delaunay triangulations built here (free masses in a box beside
the arm, the four default input nodes, the leftmost and rightmost masses anchored), with the
toolbox's default parameter ranges, the arm guided by slow sinusoidal joint velocities.
``kernel`` rows are given for the default integrator (``"adaptive"``) and for
``"semi-implicit"`` at one substep (the kernel's floor ratio is that of its spring pass).

The ``experiment`` rows time the default experiment's training and exploitation runs (the
``simulate`` calls of :func:`lmorph.control.run_control` on the paper network, seed 7, replayed
with each integrator; the readout is the one learnt with the default integrator):
``substeps_mean`` (substeps per step over both runs), ``s_per_simulated_s`` (wall seconds per
simulated second) and ``max_error``, the largest mass position error over the first
:data:`ERROR_SECONDS` s of the training run against a tight reference solution of the same
guided motion (Richardson extrapolation of two adaptive runs at dt/16 and dt/32 with the
guidance sampled at their step). ``implicit`` is the prototype of ``bench/implicit.py``.

``--json`` prints ``{"rows": [{"impl", "springs", "threads", "ns_per_spring_update",
"steps_per_s", "ratio_to_floor"}, ..., {"impl": "experiment", "integrator", "substeps_mean",
"s_per_simulated_s", "max_error"}, ...]}`` instead of the table. Timings are the best of a few
repetitions; the machine is shared, so compare ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable

import numba
import numpy as np
from numba import njit
from scipy.spatial import Delaunay

from lmorph.arm import ArmGeometry, attachment_points, attachment_velocities, default_inputs
from lmorph.errors import SimulationError
from lmorph.network import ANCHOR, FREE, INPUT, Network
from lmorph.physics import PhysicsConfig, RecordingBuffers, kernel, simulate
from lmorph.physics.reference import simulate_reference
from lmorph.physics.simulation import _BatchArgs, _prepare

SIZES = (20, 50, 100, 200)
DT = 1e-3
ERROR_SECONDS = 5.0
SEMI1 = PhysicsConfig(integrator="semi-implicit")


def test_network(springs: int, rng: np.random.Generator) -> Network:
    """A random Delaunay network with exactly ``springs`` springs, 4 inputs and 2 anchors."""
    geom = ArmGeometry()
    inputs = default_inputs()
    seg = [d["segment"] for d in inputs]
    at = [d["at"] for d in inputs]
    off = [d["offset"] for d in inputs]
    ip = attachment_points(geom, geom.angles, seg, at, off)
    n_free = max(4, springs // 3)
    while True:
        pts = np.vstack([rng.uniform([-6.0, 3.0], [6.0, 19.0], size=(n_free, 2)), ip])
        kinds = np.array([FREE] * n_free + [INPUT] * 4)
        order = np.argsort(pts[:n_free, 0])
        kinds[[order[0], order[-1]]] = ANCHOR
        edges = set()
        for simp in Delaunay(pts).simplices:
            for a in range(3):
                i, j = sorted((int(simp[a]), int(simp[(a + 1) % 3])))
                if kinds[i] == FREE or kinds[j] == FREE:
                    edges.add((i, j))
        if len(edges) >= springs:
            break
        n_free += 1
    e = np.array(sorted(edges))
    keep = np.sort(rng.choice(len(e), size=springs, replace=False))
    e = e[keep]
    lu = lambda lo, hi: 10 ** rng.uniform(np.log10(lo), np.log10(hi), springs)  # noqa: E731
    n = len(pts)
    return Network(
        positions=pts,
        masses=np.ones(n),
        kinds=kinds,
        springs=e,
        rest_length=np.hypot(*(pts[e[:, 1]] - pts[e[:, 0]]).T),
        k1=lu(1, 10),
        k3=lu(100, 200),
        d1=lu(1, 10),
        d3=lu(100, 200),
        segment=[-1] * n_free + seg,
        at=[0.0] * n_free + at,
        offset=[0.0] * n_free + off,
        arm=geom,
    )


def guided(steps: int) -> np.ndarray:
    """Slow sinusoidal joint velocities, (steps, 2) rad/s."""
    t = np.arange(steps) * DT
    return np.stack([0.05 * np.sin(2 * np.pi * 0.5 * t), -0.05 * np.sin(2 * np.pi * 0.7 * t)], 1)


@njit(cache=True, error_model="numpy")
def _floor(x, y, sa, sb, out, steps):
    for _ in range(steps):
        for j in range(sa.shape[0]):
            dx = x[sb[j]] - x[sa[j]]
            dy = y[sb[j]] - y[sa[j]]
            out[j] = 1.0 / np.sqrt(dx * dx + dy * dy)


def best_of(fn: Callable[[], object], reps: int) -> float:
    fn()
    best = np.inf
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def time_floor(net: Network, steps: int, reps: int) -> float:
    x, y = net.positions[:, 0].copy(), net.positions[:, 1].copy()
    sa, sb = net.springs[:, 0].copy(), net.springs[:, 1].copy()
    out = np.empty(net.n_springs)
    return best_of(lambda: _floor(x, y, sa, sb, out, steps), reps) / steps


def time_kernel(net: Network, steps: int, reps: int, config: PhysicsConfig) -> float:
    buf = RecordingBuffers()
    vp = guided(steps)
    return best_of(lambda: simulate(net, steps, config=config, v_pre=vp, buffers=buf), reps) / steps


def time_batch(nets: list[Network], steps: int, threads: int, reps: int) -> float:
    config = PhysicsConfig()
    vp = guided(steps)
    buf = RecordingBuffers()
    numba.set_num_threads(threads)
    best = np.inf
    try:
        for _ in range(reps + 1):
            preps = [
                _prepare(n, steps, config, vp, None, None, (), 1, False, 0.0, None, None)
                for n in nets
            ]
            args = _BatchArgs(preps, False, buf).args
            t = time.perf_counter()
            with numba.parallel_chunksize(1):
                kernel.run_batch(*args)
            best = min(best, time.perf_counter() - t)
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return best / steps


def time_numpy(net: Network, steps: int, reps: int) -> float:
    vp = guided(steps)
    return best_of(lambda: simulate_reference(net, steps, v_pre=vp), reps) / steps


def _import_pybullet():
    """pybullet, or None; its import banner is kept off stdout (``--json``)."""
    sys.stdout.flush()
    saved, devnull = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    try:
        import pybullet
    except ImportError:
        return None
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)
    return pybullet


def time_pybullet(net: Network, steps: int, reps: int) -> float | None:
    pb = _import_pybullet()
    if pb is None:
        return None
    vp = guided(steps)
    geom = net.arm
    assert geom is not None
    inp = net.indices(INPUT)
    free = net.indices(FREE)
    a_idx, b_idx = net.springs[:, 0], net.springs[:, 1]

    def run() -> None:
        cid = pb.connect(pb.DIRECT)
        try:
            pb.setGravity(0, 0, 0, physicsClientId=cid)
            pb.setPhysicsEngineParameter(fixedTimeStep=DT, numSubSteps=0, physicsClientId=cid)
            bodies = []
            for i in range(net.n_masses):
                m = float(net.masses[i]) if net.kinds[i] == FREE else 0.0
                b = pb.createMultiBody(
                    baseMass=m,
                    baseCollisionShapeIndex=-1,
                    basePosition=[*net.positions[i], 0.0],
                    physicsClientId=cid,
                )
                pb.changeDynamics(b, -1, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
                bodies.append(b)
            q = geom.angles.copy()
            for step in range(steps):
                pos = np.array(
                    [pb.getBasePositionAndOrientation(b, physicsClientId=cid)[0] for b in bodies]
                )[:, :2]
                vel = np.array([pb.getBaseVelocity(b, physicsClientId=cid)[0] for b in bodies])[
                    :, :2
                ]
                d = pos[b_idx] - pos[a_idx]
                length = np.hypot(d[:, 0], d[:, 1])
                u = d / length[:, None]
                dl = length - net.rest_length
                v = np.sum((vel[b_idx] - vel[a_idx]) * u, axis=1)
                f = net.k3 * dl**3 + net.k1 * dl + net.d3 * v**3 + net.d1 * v
                force = np.zeros((net.n_masses, 2))
                np.add.at(force, a_idx, f[:, None] * u)
                np.add.at(force, b_idx, -f[:, None] * u)
                for i in free:
                    pb.applyExternalForce(
                        bodies[i],
                        -1,
                        [force[i, 0], force[i, 1], 0.0],
                        [pos[i, 0], pos[i, 1], 0.0],
                        pb.WORLD_FRAME,
                        physicsClientId=cid,
                    )
                q = q + DT * vp[step]
                ipos = attachment_points(geom, q, net.segment[inp], net.at[inp], net.offset[inp])
                ivel = attachment_velocities(
                    geom, q, vp[step], net.segment[inp], net.at[inp], net.offset[inp]
                )
                for k, i in enumerate(inp):
                    pb.resetBasePositionAndOrientation(
                        bodies[i], [*ipos[k], 0.0], [0, 0, 0, 1], physicsClientId=cid
                    )
                    pb.resetBaseVelocity(bodies[i], [*ivel[k], 0.0], physicsClientId=cid)
                pb.stepSimulation(physicsClientId=cid)
        finally:
            pb.disconnect(physicsClientId=cid)

    return best_of(run, reps) / steps


def measure(quick: bool = False) -> list[dict]:
    """All rows of the table."""
    scale = 0.1 if quick else 1.0
    rows: list[dict] = []
    for springs in SIZES:
        rng = np.random.default_rng(springs)
        net = test_network(springs, rng)
        nets = [test_network(springs, rng) for _ in range(256)]
        per_step = {
            ("floor", 1): time_floor(net, int(100_000 * scale), 5),
            ("kernel", 1): time_kernel(net, int(60_000 * scale), 5, PhysicsConfig()),
            ("kernel-semi", 1): time_kernel(net, int(60_000 * scale), 5, SEMI1),
            ("batch", 1): time_batch(nets, int(200 * scale) or 20, 1, 5) / len(nets),
            ("batch", 2): time_batch(nets, int(200 * scale) or 20, 2, 5) / len(nets),
            ("numpy", 1): time_numpy(net, int(300 * scale) or 30, 2),
        }
        pyb = time_pybullet(net, int(300 * scale) or 30, 2)
        if pyb is not None:
            per_step[("pybullet", 1)] = pyb
        floor_ns = per_step[("floor", 1)] / springs * 1e9
        for (impl, threads), sec in per_step.items():
            ns = sec / springs * 1e9
            extra = {}
            if impl.startswith("kernel"):
                extra = {"integrator": "semi-implicit" if impl == "kernel-semi" else "adaptive"}
                impl = "kernel"
            rows.append(
                {
                    "impl": impl,
                    **extra,
                    "springs": springs,
                    "threads": threads,
                    "ns_per_spring_update": round(ns, 3),
                    "steps_per_s": round(1.0 / sec, 1),
                    "ratio_to_floor": round(ns / floor_ns, 3),
                }
            )
    return rows + experiment_rows(quick)


def _experiment_calls() -> tuple[Network, list[tuple[int, dict]], object]:
    """The paper network and the (steps, keyword arguments) of the training and exploitation
    ``simulate`` calls of the default experiment (seed 7), and the experiment."""
    import lmorph.physics as physics
    from lmorph.config import load_experiment
    from lmorph.control import run_control
    from lmorph.experiment import grow_network

    exp = load_experiment(seed=7)  # the first blow spins the arm: a hard case
    net = grow_network(exp)
    cfg = exp.config
    calls: list[tuple[int, dict]] = []
    real = physics.simulate

    def spy(network: Network, steps: int, **kw: object) -> object:
        calls.append((steps, {k: v for k, v in kw.items() if k not in ("config", "buffers")}))
        return real(network, steps, **kw)

    physics.simulate = spy
    try:
        run_control(net, exp.control, exp.physics, cfg.seed)
    finally:
        physics.simulate = real
    return net, calls, exp


def _reference_positions(net: Network, exp: object, steps: int) -> np.ndarray:
    """Mass positions (steps + 1, n, 2) of the training run's first ``steps`` steps, solved
    tightly: Richardson extrapolation 2·x(dt/32) − x(dt/16) of adaptive runs whose guidance is
    sampled at their own step."""
    from lmorph.control.guidance import guidance
    from lmorph.control.trajectory import make_trajectory

    cfg = exp.config  # type: ignore[attr-defined]
    traj = make_trajectory(cfg.trajectory)
    arm = exp.growth_file.arm.geometry()  # type: ignore[attr-defined]
    kw = {"elbow": cfg.trajectory.elbow, "approach": cfg.trajectory.approach}
    out = []
    for k in (16, 32):
        dt = DT / k
        g = guidance(arm, traj, steps * k, dt, singularity=cfg.trajectory.singularity, **kw)
        rec = simulate(
            net,
            steps * k,
            config=PhysicsConfig(dt=dt),
            v_pre=g.v_pre,
            record_every=k,
            record_positions=True,
        )
        out.append(np.asarray(rec.positions))
    return 2.0 * out[1] - out[0]


def experiment_rows(quick: bool = False) -> list[dict]:
    """The ``experiment`` rows (see the module docstring)."""
    from implicit import run_implicit  # bench/implicit.py, next to this script

    net, calls, exp = _experiment_calls()
    if quick:
        calls = [(s // 10, _head(kw, s // 10)) for s, kw in calls]
    n_err = round(ERROR_SECONDS / DT)
    ref = _reference_positions(net, exp, n_err)
    train_kw = _head(calls[0][1], n_err)
    rows = []
    buf = RecordingBuffers()

    def replay(config: PhysicsConfig, steps: int, kw: dict) -> tuple[int, int, float | None]:
        """(steps done, substeps taken, time it stopped or None)."""
        try:
            rec = simulate(net, steps, config=config, buffers=buf, **kw)
        except SimulationError as exc:
            assert exc.partial is not None and exc.step is not None
            return exc.step, exc.partial.substeps_total, exc.time
        return steps, rec.substeps_total, None

    for name, config in (
        ("adaptive", PhysicsConfig()),
        ("semi-implicit", PhysicsConfig(integrator="semi-implicit", substeps=4)),
        ("semi-implicit", SEMI1),
    ):
        done = substeps = 0
        walls, stopped = [], None
        for steps, kw in calls:
            walls.append(best_of(lambda c=config, steps=steps, kw=kw: replay(c, steps, kw), 3))
            d, sub, stop = replay(config, steps, kw)
            done, substeps = done + d, substeps + sub
            stopped = stopped if stop is None else stop
        rec = simulate(net, n_err, config=config, record_positions=True, **train_kw)
        rows.append(
            {
                "impl": "experiment",
                "integrator": name,
                "substeps": config.substeps,
                "substeps_mean": round(substeps / done, 4),
                "s_per_simulated_s": round(sum(walls) / (done * DT), 7),
                "training_s_per_simulated_s": round(walls[0] / (calls[0][0] * DT), 7),
                "max_error": float(np.max(np.abs(np.asarray(rec.positions) - ref))),
                "exploitation_stopped_at_s": stopped,
            }
        )
    done = 0
    walls, stopped = [], None
    for steps, kw in calls:
        args = _implicit_args(steps, kw)
        walls.append(
            best_of(lambda steps=steps, args=args: run_implicit(net, steps, DT, **args), 3)
        )
        fail = run_implicit(net, steps, DT, **args)[0]
        done += steps if fail < 0 else fail
        stopped = stopped if fail < 0 else fail * DT
    fail, _, pos, _ = run_implicit(net, n_err, DT, **_implicit_args(n_err, train_kw))
    rows.append(
        {
            "impl": "experiment",
            "integrator": "implicit",
            "substeps": 1,
            "substeps_mean": 1.0,
            "s_per_simulated_s": round(sum(walls) / (done * DT), 7),
            "training_s_per_simulated_s": round(walls[0] / (calls[0][0] * DT), 7),
            "max_error": float(np.max(np.abs(pos - ref))) if fail < 0 else None,
            "exploitation_stopped_at_s": stopped,
        }
    )
    return rows


def _head(kw: dict, steps: int) -> dict:
    """``simulate`` keyword arguments for the first ``steps`` steps of a run."""
    out = dict(kw)
    for key in ("v_pre", "lam"):
        if key in out and np.ndim(out[key]) >= 1:
            out[key] = np.asarray(out[key])[:steps]
    return out


def _implicit_args(steps: int, kw: dict) -> dict:
    """The prototype's arguments for a ``simulate`` call's keyword arguments."""
    readout = kw.get("readout")
    return {
        "v_pre": np.asarray(kw["v_pre"])[:steps],
        "lam": None if kw.get("lam") is None else np.asarray(kw["lam"])[:steps],
        "readout": None if readout is None else (readout.weights, readout.bias),
        "forces": [(f.start, f.start + f.duration, f.force) for f in kw.get("forces", ())],
    }


def table(rows: list[dict]) -> str:
    impls = [
        ("kernel", 1, "adaptive"),
        ("kernel", 1, "semi-implicit"),
        ("batch", 1, None),
        ("batch", 2, None),
        ("numpy", 1, None),
        ("pybullet", 1, None),
        ("floor", 1, None),
    ]
    head = f"{'impl':<18}{'threads':>8}" + "".join(f"{s:>26}" for s in SIZES)
    sub = " " * 26 + "".join(f"{'ns/upd  steps/s  x floor':>26}" for _ in SIZES)
    lines = [
        "ns per spring update, steps per second (batch: network-steps), ratio to floor",
        head,
        sub,
    ]
    for impl, th, integ in impls:
        cells = []
        for s in SIZES:
            r = next(
                (
                    r
                    for r in rows
                    if (r["impl"], r.get("threads"), r.get("springs"), r.get("integrator"))
                    == (impl, th, s, integ)
                ),
                None,
            )
            cells.append(
                " " * 26
                if r is None
                else f"{r['ns_per_spring_update']:>8.2f}{r['steps_per_s']:>10.3g}"
                f"{r['ratio_to_floor']:>8.2f}"
            )
        label = (
            impl if integ is None else f"{impl} ({'adaptive' if integ == 'adaptive' else 'semi'})"
        )
        lines.append(f"{label:<18}{th:>8}" + "".join(cells))
    for s in SIZES:
        b1 = next(
            r for r in rows if (r["impl"], r.get("threads"), r.get("springs")) == ("batch", 1, s)
        )
        b2 = next(
            r for r in rows if (r["impl"], r.get("threads"), r.get("springs")) == ("batch", 2, s)
        )
        lines.append(
            f"batch speed-up 2 vs 1 thread at {s} springs: "
            f"{b1['ns_per_spring_update'] / b2['ns_per_spring_update']:.2f}x"
        )
    lines.append("default experiment (paper network, training + exploitation):")
    lines.append(
        f"{'integrator':<20}{'substeps/step':>14}{'s per sim. s':>14}{'training only':>15}"
        f"{'max error':>12}{'stopped at s':>14}"
    )
    exp_rows = [r for r in rows if r["impl"] == "experiment"]
    for r in exp_rows:
        name = r["integrator"] + (
            f" x{r['substeps']}" if r["integrator"] == "semi-implicit" else ""
        )
        err = "failed" if r["max_error"] is None else f"{r['max_error']:.3g}"
        stop = r["exploitation_stopped_at_s"]
        lines.append(
            f"{name:<20}{r['substeps_mean']:>14.4f}{r['s_per_simulated_s']:>14.3g}"
            f"{r['training_s_per_simulated_s']:>15.3g}{err:>12}"
            f"{'-' if stop is None else f'{stop:.4g}':>14}"
        )
    base = next(
        (r for r in exp_rows if r["integrator"] == "semi-implicit" and r["substeps"] == 4), None
    )
    for r in exp_rows:
        if base is not None and r is not base:
            lines.append(
                f"{r['integrator']} x{r['substeps']}: "
                f"{base['s_per_simulated_s'] / r['s_per_simulated_s']:.2f}x cheaper than "
                "semi-implicit x4 per simulated second "
                f"({base['training_s_per_simulated_s'] / r['training_s_per_simulated_s']:.2f}x "
                "on the training run)"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    parser.add_argument("--quick", action="store_true", help="10x fewer steps (smoke test)")
    args = parser.parse_args(argv)
    rows = measure(quick=args.quick)
    print(json.dumps({"rows": rows}) if args.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
