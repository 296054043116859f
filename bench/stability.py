"""Stability benchmark: which integrator survives what, and how the adaptive bound was chosen.

Three parts (each prints one table; ``--json`` prints the rows instead):

- ``robustness`` (default): sudden arm starts and 5 N blows at dt = 1 ms on Hauser's parameter
  ranges (reference notes §1), for ``semi-implicit`` at 1 and 4 substeps, ``adaptive`` and the
  linearly implicit prototype (``bench/implicit.py``): the issue's single spring tied to an
  input at the effector (arm at 60°/30°, sudden starts at 0.5, 1 and 2 rad/s), the paper's
  grown networks and Delaunay networks matched to them with each range's spring parameters
  (sudden starts at 0.5 and 1 rad/s; three blows during a slow guided motion). Per integrator:
  runs that stopped, the largest mass position deviation over the first 0.1 s from a tight
  solution (adaptive with at least 32 substeps per step, safety 0.25), substeps per step.
- ``--bounds``: states sampled from those runs and from the default experiment's training and
  exploitation runs (seeds 1-12, most of them steps where the bound binds); for each, the
  fewest substeps that keep the frozen linearised semi-implicit step stable (spectral radius
  of the substep map at most that of a 1/4096 step plus 2·λ·h, by finite differences) against
  what each candidate bound asks for: per spring with the reduced mass, and block-Gershgorin
  over the masses, each with its safety factor. "Unsafe" counts states where a bound asks for
  fewer substeps than needed.
- ``--experiments N``: the default experiment on seeds 1..N with each integrator: training
  runs that stopped, exploitation runs that stopped, substeps per step.

Runs a few seconds to a minute per part on one core.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator

import numpy as np

from lmorph.arm import ArmGeometry, attachment_points, attachment_velocities
from lmorph.baselines import random_network as baseline
from lmorph.config import load_experiment
from lmorph.errors import SimulationError
from lmorph.experiment import grow_network
from lmorph.network import FREE, INPUT, Network
from lmorph.physics import ForceWindow, PhysicsConfig, simulate

SIM = sys.modules["lmorph.physics.simulation"]
RANGES = {
    "toolbox": {"k1": (1, 10), "k3": (100, 200), "d1": (1, 10), "d3": (100, 200)},
    "2011": {"k1": (1, 100), "k3": (100, 200), "d1": (1, 100), "d3": (100, 200)},
    "narma": {"k1": (10, 100), "k3": (1, 100), "d1": (10, 100), "d3": (1, 100)},
    "volterra": {"k1": (1, 200), "k3": (1, 100), "d1": (1, 200), "d3": (1, 100)},
    "limit-cycle": {"k1": (1, 10), "k3": (100, 200), "d1": (0.1, 2), "d3": (100, 200)},
    "max": {"k1": (1, 200), "k3": (100, 200), "d1": (1, 200), "d3": (100, 200)},
}
INTEGRATORS = {
    "semi-implicit x1": PhysicsConfig(integrator="semi-implicit"),
    "semi-implicit x4": PhysicsConfig(integrator="semi-implicit", substeps=4),
    "adaptive": PhysicsConfig(),
}


def one_spring(k1: float, k3: float, d1: float, d3: float) -> Network:
    """One free mass on a spring tied to an input at the effector, the arm at 60°/30°."""
    arm = ArmGeometry(angles_deg=(60.0, 30.0))
    tip = attachment_points(arm, arm.angles, [1], [1.0], [0.0])[0]
    return Network(
        positions=[tip, tip + np.array([2.0, 1.0])],
        masses=[1.0, 1.0],
        kinds=[INPUT, FREE],
        springs=[(0, 1)],
        rest_length=[float(np.hypot(2.0, 1.0))],
        k1=[k1],
        k3=[k3],
        d1=[d1],
        d3=[d3],
        segment=[1, -1],
        at=[1.0, 0.0],
        offset=[0.0, 0.0],
        arm=arm,
    )


def redraw(net: Network, ranges: dict, seed: int) -> Network:
    """The network with spring parameters drawn log-uniformly from ``ranges``."""
    rng = np.random.default_rng(seed)
    s = net.n_springs
    draw = {k: 10 ** rng.uniform(np.log10(lo), np.log10(hi), s) for k, (lo, hi) in ranges.items()}
    return net.replace(**draw)


def networks(count: int = 3) -> list[tuple[str, Network]]:
    out = []
    for seed in range(1, count + 1):
        exp = load_experiment(seed=seed)
        grown = grow_network(exp)
        out.append((f"grown {seed}", grown))
        matched = baseline("delaunay", exp.growth_file.arm, exp.config.growth, seed, like=grown)
        out.append((f"delaunay {seed}", matched))
    return out


def scenarios(quick: bool = False) -> Iterator[tuple[str, Network, int, dict]]:
    """(name, network, steps, simulate keyword arguments)."""
    params = ((5, 100, 2, 100), (200, 200, 200, 200), (1, 200, 1, 200), (10, 200, 10, 200))
    for p in params[:2] if quick else params:
        for w in ((0.5, -0.3), (1.0, -0.6), (2.0, -1.0)):
            yield f"one spring {p} sudden {w}", one_spring(*p), 2000, {"v_pre": w}
    t = np.arange(3000) * 1e-3
    guided = np.stack([0.2 * np.sin(2 * np.pi * 0.3 * t), -0.2 * np.sin(2 * np.pi * 0.2 * t)], 1)
    blows = [
        ForceWindow(0.5, 0.5, (5.0, 0.0)),
        ForceWindow(1.5, 0.5, (0.0, 5.0)),
        ForceWindow(2.2, 0.5, (-5.0, -5.0)),
    ]
    nets = networks(1 if quick else 3)
    for k, (rname, ranges) in enumerate(RANGES.items()):
        for j, (nname, net) in enumerate(nets):
            nn = redraw(net, ranges, 1000 * k + j)
            for w in ((0.5, -0.3), (1.0, -0.6)):
                yield f"{rname} {nname} sudden {w}", nn, 2000, {"v_pre": w}
            yield f"{rname} {nname} blows", nn, 3000, {"v_pre": guided, "forces": blows}


def _run(net: Network, steps: int, name: str, kw: dict) -> tuple[str | None, np.ndarray, float]:
    """(failure or None, positions (rows, n, 2), substeps per step) of one integrator."""
    if name == "implicit":
        from implicit import run_implicit

        v = np.broadcast_to(np.asarray(kw["v_pre"], dtype=float), (steps, 2))
        forces = [(f.start, f.start + f.duration, f.force) for f in kw.get("forces", ())]
        fail, _, pos, _ = run_implicit(net, steps, 1e-3, v, forces=forces)
        return (None if fail < 0 else f"stopped at step {fail}"), pos, 1.0
    try:
        rec = simulate(net, steps, config=INTEGRATORS[name], record_positions=True, **kw)
    except SimulationError as exc:
        return f"{exc.kind} at step {exc.step}", exc.partial.positions, float("nan")
    return None, rec.positions, rec.substeps_total / steps


def _tight(net: Network, steps: int, kw: dict) -> np.ndarray:
    saved = SIM.SAFETY
    SIM.SAFETY = 0.25
    try:
        cfg = PhysicsConfig(substeps=32, max_substeps=100_000)
        return simulate(net, steps, config=cfg, record_positions=True, **kw).positions
    finally:
        SIM.SAFETY = saved


def robustness(quick: bool = False) -> list[dict]:
    names = [*INTEGRATORS, "implicit"]
    acc = {n: {"runs": 0, "stopped": 0, "deviation": [], "substeps": []} for n in names}
    for _, net, steps, kw in scenarios(quick):
        ref = _tight(net, 100, {**kw, "v_pre": np.broadcast_to(kw["v_pre"], (steps, 2))[:100]})
        for n in names:
            fail, pos, sub = _run(net, steps, n, kw)
            a = acc[n]
            a["runs"] += 1
            if fail is not None:
                a["stopped"] += 1
                continue
            a["deviation"].append(float(np.max(np.abs(pos[:101] - ref))))
            a["substeps"].append(sub)
    return [
        {
            "part": "robustness",
            "integrator": n,
            "runs": a["runs"],
            "stopped": a["stopped"],
            "max_deviation_0.1s": max(a["deviation"], default=None),
            "median_deviation_0.1s": float(np.median(a["deviation"])) if a["deviation"] else None,
            "substeps_mean": float(np.mean(a["substeps"])) if a["substeps"] else None,
            "substeps_mean_max": max(a["substeps"], default=None),
        }
        for n, a in acc.items()
    ]


# ------------------------------------------------------------------------------ bounds
class Linearised:
    """The frozen linearised semi-implicit step of a network state (NumPy, kinematic arm)."""

    def __init__(self, net: Network) -> None:
        self.net = net
        self.free = np.flatnonzero(net.kinds == FREE)
        self.inp = net.indices(INPUT)
        a, b = net.springs[:, 0], net.springs[:, 1]
        self.a, self.b = a, b
        m, fr = net.masses, net.kinds == FREE
        self.imr = np.where(fr[a], 1 / m[a], 0) + np.where(fr[b], 1 / m[b], 0)
        cross = np.where(fr[a] & fr[b], 1 / np.sqrt(m[a] * m[b]), 0)
        self.wa = np.where(fr[a], 1 / m[a] + cross, 0)
        self.wb = np.where(fr[b], 1 / m[b] + cross, 0)

    def forces(self, pos: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, ...]:
        n, a, b = self.net, self.a, self.b
        d = pos[b] - pos[a]
        length = np.hypot(d[:, 0], d[:, 1])
        u = d / length[:, None]
        dl = length - n.rest_length
        v = np.sum((vel[b] - vel[a]) * u, 1)
        f = n.k3 * dl**3 + n.k1 * dl + n.d3 * v**3 + n.d1 * v
        force = np.zeros_like(pos)
        np.add.at(force, a, f[:, None] * u)
        np.add.at(force, b, -f[:, None] * u)
        return force, v, dl

    def with_command(self, state: object, cmd: np.ndarray) -> np.ndarray:
        vel = state.velocities.copy()  # type: ignore[attr-defined]
        n, i = self.net, self.inp
        if n.arm is not None and i.size:
            vel[i] = attachment_velocities(
                n.arm,
                state.angles,  # type: ignore[attr-defined]
                cmd,
                n.segment[i],
                n.at[i],
                n.offset[i],
            )
        return vel

    def radius_fn(self, state: object, cmd: np.ndarray):
        pos = state.positions  # type: ignore[attr-defined]
        vel = self.with_command(state, cmd)
        fr, nf = self.free, self.free.size

        def f(p: np.ndarray, v: np.ndarray) -> np.ndarray:
            return self.forces(p, v)[0][fr].ravel()

        f0 = f(pos, vel)
        k = np.empty((2 * nf, 2 * nf))
        c = np.empty((2 * nf, 2 * nf))
        for col in range(2 * nf):
            i, d = fr[col // 2], col % 2
            e = 1e-7 * max(1.0, abs(pos[i, d]))
            p = pos.copy()
            p[i, d] += e
            k[:, col] = (f(p, vel) - f0) / e
            e = 1e-7 * max(1.0, abs(vel[i, d]))
            v = vel.copy()
            v[i, d] += e
            c[:, col] = (f(pos, v) - f0) / e
        minv = 1.0 / np.repeat(self.net.masses[fr], 2)
        mk, mc = minv[:, None] * k, minv[:, None] * c
        eye = np.eye(2 * nf)

        def radius(h: float) -> float:
            jac = np.block([[eye + h * h * mk, h * (eye + h * mc)], [h * mk, eye + h * mc]])
            return float(np.abs(np.linalg.eigvals(jac)).max())

        return radius

    def needed(self, state: object, cmd: np.ndarray, dt: float = 1e-3) -> int:
        radius = self.radius_fn(state, cmd)
        href = dt / 4096
        lam = max(0.0, (radius(href) - 1) / href)

        def ok(n: int) -> bool:
            return radius(dt / n) <= 1 + 2 * lam * dt / n + 1e-9

        if ok(1):
            return 1
        lo, hi = 1, 2
        while not ok(hi):
            lo, hi = hi, 2 * hi
            if hi > 4096:
                return hi
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (lo, mid) if ok(mid) else (mid, hi)
        return hi

    def asks(self, state: object, cmd: np.ndarray, bound: str, safety: float) -> int:
        n = self.net
        _, v, dl = self.forces(state.positions, state.velocities)  # type: ignore[attr-defined]
        _, v2, _ = self.forces(state.positions, self.with_command(state, cmd))  # type: ignore[attr-defined]
        k = n.k1 + 3 * n.k3 * dl * dl
        c = n.d1 + 3 * n.d3 * np.maximum(v * v, v2 * v2)
        with np.errstate(divide="ignore"):
            if bound == "per spring":
                kq, cq = k * self.imr, c * self.imr
            else:
                kq, cq = np.zeros(n.n_masses), np.zeros(n.n_masses)
                np.add.at(kq, self.a, k * self.wa)
                np.add.at(kq, self.b, k * self.wb)
                np.add.at(cq, self.a, c * self.wa)
                np.add.at(cq, self.b, c * self.wb)
            h = (4 / (cq + np.sqrt(cq * cq + 4 * kq))).min()
        return max(1, int(np.ceil(1e-3 / (safety * h))))


def _experiment_calls(seeds: range) -> Iterator[tuple[str, Network, int, dict]]:
    import lmorph.physics as physics
    from lmorph.control import run_control

    real = physics.simulate
    for seed in seeds:
        exp = load_experiment(seed=seed)
        net = grow_network(exp)
        calls = []

        def spy(network: Network, steps: int, calls: list = calls, **kw: object) -> object:
            calls.append((steps, {k: v for k, v in kw.items() if k not in ("config", "buffers")}))
            return real(network, steps, **kw)

        physics.simulate = spy
        try:
            run_control(net, exp.control, PhysicsConfig(), seed)
        finally:
            physics.simulate = real
        for k, (steps, kw) in enumerate(calls):
            kw.pop("record_positions", None)
            yield f"experiment {seed} {'training' if k == 0 else 'exploitation'}", net, steps, kw


def bounds(quick: bool = False) -> list[dict]:
    rng = np.random.default_rng(0)
    cases = list(scenarios(quick)) + list(_experiment_calls(range(1, 4 if quick else 13)))
    candidates = [
        ("per spring", 0.5),
        ("per spring", 0.35),
        ("block-Gershgorin", 1.0),
        ("block-Gershgorin", 0.8),
        ("block-Gershgorin", 0.5),
    ]
    rows = []
    for _, net, steps, kw in cases:
        lin = Linearised(net)
        try:
            rec = simulate(net, steps, **kw)
        except SimulationError as exc:
            rec = exc.partial
        binding = np.flatnonzero(rec.substeps[:-1] > 1)
        pick = list(rng.choice(binding, min(25, binding.size), replace=False))
        pick += list(rng.integers(0, rec.rows - 1, 4))
        for i in sorted({int(i) for i in pick}):
            head = {
                k: (v[:i] if isinstance(v, np.ndarray) and v.shape[:1] == (steps,) else v)
                for k, v in kw.items()
            }
            state = simulate(net, i, **head).final
            cmd = rec.command[i]
            rows.append(
                (lin.needed(state, cmd), [lin.asks(state, cmd, b, s) for b, s in candidates])
            )
    need = np.array([r[0] for r in rows])
    asks = np.array([r[1] for r in rows])
    out = []
    for j, (b, s) in enumerate(candidates):
        sel = need > 1
        over = asks[sel, j] / need[sel]
        out.append(
            {
                "part": "bounds",
                "bound": b,
                "safety": s,
                "states": int(need.size),
                "states_needing_substeps": int(sel.sum()),
                "unsafe": int(np.sum(asks[:, j] < need)),
                "no_margin": int(np.sum((asks[:, j] == need) & sel)),
                "overhead_median": float(np.median(over)) if over.size else None,
                "overhead_max": float(over.max()) if over.size else None,
            }
        )
    return out


def experiments(count: int) -> list[dict]:
    rows = []
    for name, config in INTEGRATORS.items():
        stopped = {"training": 0, "exploitation": 0}
        sub = {"training": [], "exploitation": []}
        for seed in range(1, count + 1):
            exp = load_experiment(seed=seed)
            from lmorph.control import run_control

            try:
                res = run_control(grow_network(exp), exp.control, config, seed)
            except SimulationError:
                stopped["training"] += 1
                continue
            if res.exploitation.rows < res.guidance.v_pre.shape[0] + 1:  # stopped early
                stopped["exploitation"] += 1
            for part, rec in (("training", res.training), ("exploitation", res.exploitation)):
                sub[part].append(rec.substeps_total / max(rec.rows - 1, 1))
        rows.append(
            {
                "part": "experiments",
                "integrator": name,
                "seeds": count,
                "training_stopped": stopped["training"],
                "exploitation_stopped": stopped["exploitation"],
                "training_substeps_mean": float(np.mean(sub["training"])),
                "training_substeps_max_mean": float(np.max(sub["training"])),
                "exploitation_substeps_mean": float(np.mean(sub["exploitation"])),
                "exploitation_substeps_max_mean": float(np.max(sub["exploitation"])),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bounds", action="store_true", help="compare stability bounds")
    parser.add_argument("--experiments", type=int, default=0, metavar="N", help="seeds 1..N")
    parser.add_argument("--quick", action="store_true", help="fewer scenarios (smoke test)")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    t = time.perf_counter()
    if args.bounds:
        rows = bounds(args.quick)
    elif args.experiments:
        rows = experiments(args.experiments)
    else:
        rows = robustness(args.quick)
    if args.json:
        print(json.dumps({"rows": rows}))
    else:
        keys = [k for k in rows[0] if k != "part"]
        print(" | ".join(keys))
        for r in rows:
            print(" | ".join(f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k]) for k in keys))
        print(f"({time.perf_counter() - t:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
