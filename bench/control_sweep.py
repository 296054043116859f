"""Success rate of the paper's experiment over seeds, and what removes the drift.

    .venv/bin/python bench/control_sweep.py [--seeds 20] [--variants paper,improved,...] [--out F]
    .venv/bin/python bench/control_sweep.py --list

Each seed grows the paper's network (examples/paper/growth.toml, derivation and growth seeded
with the seed; a variant may change the grammar's iterations or the spring ranges), learns,
fades over and runs freely with two 5 N blows (t = 15 s and 35 s after the fade's start; circle
r = 4 around (0, 15), period 10 s, 5 free cycles). A variant changes the learning, exploitation,
physics or network settings; the readout always reads spring lengths only. Prints one line per
variant and writes every per-seed row as JSON. Every table of docs/control.md is one list of
variants here (see ``TABLES``; ``--table NAME`` runs one).
"""

from __future__ import annotations

import argparse
import copy
import json
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from lmorph.control import (
    ExploitationSection,
    LearningSection,
    PerturbationSection,
    TrajectorySection,
    sweep,
)
from lmorph.growth import GrowthFile, grow_file, parse_growth_tables
from lmorph.network import ANCHOR, INPUT, Network
from lmorph.physics import PhysicsConfig

ROOT = Path(__file__).resolve().parents[1]
GROWTH = tomllib.loads((ROOT / "examples/paper/growth.toml").read_text())

# the improved configuration of examples/improved/experiment.toml
IMPROVED = {
    "target": "attractor",
    "gain": 1.0,
    "drive_noise": 0.02,
    "drive_tau": 0.5,
    "cycles": 20.0,
    "ridge": 1.0,
    "bias": True,
}
TUBE = {"target": "attractor", "drive_noise": 0.02, "cycles": 10.0, "ridge": 1.0, "bias": True}

# name -> {"learning": {...}, "exploitation": {...}, "physics": {...}, "net": {...},
#          "blows": bool}; missing parts are the paper's defaults
VARIANTS: dict[str, dict[str, Any]] = {
    # learning variants of the first study (substeps 1)
    "paper": {},
    "noise001": {"learning": {"noise": 0.001}},
    "noise003": {"learning": {"noise": 0.003}},
    "noise01": {"learning": {"noise": 0.01}},
    "noise03": {"learning": {"noise": 0.03}},
    "ridge": {"learning": {"ridge": 1.0}},
    "noise01_bias": {"learning": {"noise": 0.01, "bias": True}},
    "corrective": {
        "learning": {"noise": 0.01, "target": "corrective", "gain": 1.0, "drive_noise": 0.05}
    },
    "corrective_g3": {
        "learning": {"noise": 0.003, "target": "corrective", "gain": 3.0, "drive_noise": 0.05}
    },
    "corrective_g3_n0": {"learning": {"target": "corrective", "gain": 3.0, "drive_noise": 0.05}},
    "corrective_g1_d02": {
        "learning": {"noise": 0.003, "target": "corrective", "gain": 1.0, "drive_noise": 0.02}
    },
    # the second study: 4 substeps (the training runs of seeds 3 and 20 diverge at 1)
    "paper_sub4": {"physics": {"substeps": 4}},
    "paper_sub4_noblows": {"physics": {"substeps": 4}, "blows": False},
    "cycles15": {"physics": {"substeps": 4}, "learning": {"cycles": 15.0}},
    "ridge_bias_c10": {
        "physics": {"substeps": 4},
        "learning": {"cycles": 10.0, "ridge": 1.0, "bias": True},
    },
    "iter10": {"physics": {"substeps": 4}, "net": {"iterations": 10}},
    "iter12": {"physics": {"substeps": 4}, "net": {"iterations": 12}},
    "iter12_noise003": {
        "physics": {"substeps": 4},
        "net": {"iterations": 12},
        "learning": {"noise": 0.003},
    },
    "k1_10_100": {"physics": {"substeps": 4}, "net": {"springs": {"k1": [10.0, 100.0]}}},
    "k1_100_1000": {"physics": {"substeps": 4}, "net": {"springs": {"k1": [100.0, 1000.0]}}},
    "attractor_d05": {
        "physics": {"substeps": 4},
        "learning": {"target": "attractor", "drive_noise": 0.05},
    },
    "corrective_tube": {"physics": {"substeps": 4}, "learning": {**TUBE, "target": "corrective"}},
    "attractor_tube": {"physics": {"substeps": 4}, "learning": TUBE},
    "attractor_tube_g3": {"physics": {"substeps": 4}, "learning": {**TUBE, "gain": 3.0}},
    "attractor_tube_iter16": {
        "physics": {"substeps": 4},
        "learning": TUBE,
        "net": {"iterations": 16},
    },
    "attractor_tube_k1_10_100": {
        "physics": {"substeps": 4},
        "learning": TUBE,
        "net": {"springs": {"k1": [10.0, 100.0]}},
    },
    "attractor_tube_c20": {"physics": {"substeps": 4}, "learning": IMPROVED},
    "attractor_tube_c20_washout3000": {
        "physics": {"substeps": 4},
        "learning": {**IMPROVED, "washout": 3000},
    },
    "improved": {
        "physics": {"substeps": 4},
        "learning": IMPROVED,
        "exploitation": {"sensor_noise": 0.01},
    },
    "improved_sub1": {"learning": IMPROVED, "exploitation": {"sensor_noise": 0.01}},
    "improved_noblows": {
        "physics": {"substeps": 4},
        "learning": IMPROVED,
        "exploitation": {"sensor_noise": 0.01},
        "blows": False,
    },
}

# round 2: sensor springs between world anchors and an arm point (idea: expose the effector's
# position relative to the path through lengths that are nonlinear in the pose). A spring between
# two fixed masses cannot be grown (the interpreter refuses it), so these are added to the grown
# network in code (``add_sensor_springs``); their length is exactly |q(θ) − a|.
_C = (0.0, 15.0)
SENSOR_LAYOUTS: dict[str, list[tuple[float, float]]] = {
    "centre": [_C],
    "ring2": [(2 * np.cos(a), 15 + 2 * np.sin(a)) for a in np.arange(8) * np.pi / 4],
    "ring4.5": [(4.5 * np.cos(a), 15 + 4.5 * np.sin(a)) for a in np.arange(8) * np.pi / 4],
    "grid": [(x, y) for x in (-4.0, 0.0, 4.0) for y in (11.0, 15.0, 19.0)],
    "far": [(-6.0, 1.0), (12.0, 15.0), (-12.0, 15.0), (0.0, 27.0)],
}
_S4 = {"physics": {"substeps": 4}}
_IMP = {**_S4, "learning": IMPROVED, "exploitation": {"sensor_noise": 0.01}}
VARIANTS.update(
    {
        "sensors_centre_input3": {**_IMP, "net": {"sensors": "centre"}},
        "sensors_centre_effector": {
            **_IMP,
            "net": {"sensors": "centre", "sensor_point": "effector"},
        },
        "sensors_ring2_input3": {**_IMP, "net": {"sensors": "ring2"}},
        "sensors_ring2_effector": {**_IMP, "net": {"sensors": "ring2", "sensor_point": "effector"}},
        "sensors_ring45_effector": {
            **_IMP,
            "net": {"sensors": "ring4.5", "sensor_point": "effector"},
        },
        "sensors_grid_effector": {**_IMP, "net": {"sensors": "grid", "sensor_point": "effector"}},
        "sensors_far_input3": {**_IMP, "net": {"sensors": "far"}},
        "sensors_ring2_only": {**_IMP, "net": {"sensors": "ring2", "sensors_only": True}},
        "sensors_ring2_paper": {**_S4, "net": {"sensors": "ring2"}},
        "sensors_ring2_noblows": {**_IMP, "net": {"sensors": "ring2"}, "blows": False},
        "sensors_ring2_effector_noblows": {
            **_IMP,
            "blows": False,
            "net": {"sensors": "ring2", "sensor_point": "effector"},
        },
        # growable stand-in: anchors on the ring, each joined to input 3 through one free mass
        "ring2_chain": {**_IMP, "net": {"layout": "ring2_chain"}},
    }
)

TABLES: dict[str, list[str]] = {
    "learning": [
        "paper",
        "noise003",
        "noise01",
        "noise03",
        "ridge",
        "noise01_bias",
        "corrective",
        "corrective_g3",
        "corrective_g3_n0",
        "corrective_g1_d02",
    ],
    "remedies": [
        "paper_sub4",
        "paper_sub4_noblows",
        "cycles15",
        "ridge_bias_c10",
        "iter10",
        "iter12",
        "iter12_noise003",
        "k1_10_100",
        "k1_100_1000",
        "attractor_d05",
        "corrective_tube",
        "attractor_tube",
        "attractor_tube_g3",
        "attractor_tube_iter16",
        "attractor_tube_k1_10_100",
        "attractor_tube_c20",
        "attractor_tube_c20_washout3000",
        "improved",
        "improved_sub1",
        "improved_noblows",
    ],
    "sensors": [
        "improved",
        "improved_noblows",
        "sensors_centre_input3",
        "sensors_centre_effector",
        "sensors_far_input3",
        "sensors_grid_effector",
        "sensors_ring45_effector",
        "sensors_ring2_input3",
        "sensors_ring2_effector",
        "sensors_ring2_paper",
        "sensors_ring2_only",
        "sensors_ring2_noblows",
        "sensors_ring2_effector_noblows",
        "ring2_chain",
    ],
}


def growth_file(net: dict[str, Any]) -> GrowthFile:
    """The paper's growth file with a variant's ``iterations``, spring ranges or layout."""
    data = copy.deepcopy(GROWTH)
    if "iterations" in net:
        data["lsystem"]["iterations"] = net["iterations"]
    data["growth"]["springs"].update(net.get("springs", {}))
    if net.get("layout") == "ring2_chain":
        # before the paper's word: for each ring anchor, jump there, grow one free mass 0.5-0.6
        # away (linked to the anchor), jump to input 3 and tie it to that mass
        data["arm"]["anchors"] = [list(p) for p in SENSOR_LAYOUTS["ring2"]] + [[-6.0, 1.0]]
        data["lsystem"]["axiom"] = "KKKKKKKKA"
        data["lsystem"]["rules"] = ["A -> BAB", "B -> abb", "K -> NmJs"]
        data["growth"]["symbols"].update(
            {
                "N": {"op": "jump", "target": "next_anchor"},
                "m": {"op": "mass", "r1": 0.5, "r2": 0.6},
                "J": {"op": "jump", "target": "input:3"},
                "s": {"op": "spring", "mode": "nearest", "r1": 0.0, "r2": float("inf")},
            }
        )
    return parse_growth_tables(data, "examples/paper/growth.toml (variant)")


def add_sensor_springs(
    net: Network, anchors: list[tuple[float, float]], point: str = "input3", only: bool = False
) -> Network:
    """``net`` plus one fixed anchor per point of ``anchors`` and a spring from each to input 3
    (``point = "input3"``, segment 1 at 0.9) or to a new input mass at the end effector
    (``"effector"``, segment 1 at 1.0). Both ends are driven, so the spring's length is the
    distance |q(θ) − a|, a pose-only feature (its parameters do not matter). ``only``: drop
    the grown network's springs (the sensors alone)."""
    pos = [np.asarray(net.positions)]
    kinds, seg = [np.asarray(net.kinds)], [np.asarray(net.segment)]
    at, off = [np.asarray(net.at)], [np.asarray(net.offset)]
    n = net.n_masses
    if point == "effector":
        arm = net.arm
        assert arm is not None
        from lmorph.arm import attachment_points

        pos.append(attachment_points(arm, arm.angles, np.array([1]), np.array([1.0]), np.zeros(1)))
        kinds.append(np.array([INPUT])), seg.append(np.array([1]))
        at.append(np.array([1.0])), off.append(np.zeros(1))
        target, n = n, n + 1
    else:
        target = int(net.indices(INPUT)[3])
    k = len(anchors)
    pos.append(np.asarray(anchors, dtype=np.float64).reshape(k, 2))
    kinds.append(np.full(k, ANCHOR)), seg.append(np.full(k, -1))
    at.append(np.zeros(k)), off.append(np.zeros(k))
    P = np.concatenate(pos)
    new = np.array([[n + i, target] for i in range(k)])
    keep = np.zeros(0, int) if only else np.arange(net.n_springs)
    rest = np.hypot(*(P[new[:, 1]] - P[new[:, 0]]).T)
    spring = {
        f: np.concatenate([np.asarray(getattr(net, f))[keep], np.full(k, v)])
        for f, v in (("k1", 5.0), ("k3", 150.0), ("d1", 5.0), ("d3", 150.0))
    }
    return net.replace(
        positions=P,
        masses=np.ones(len(P)),
        kinds=np.concatenate(kinds),
        segment=np.concatenate(seg),
        at=np.concatenate(at),
        offset=np.concatenate(off),
        velocities=np.zeros_like(P),
        ids=np.arange(len(P)),
        springs=np.concatenate([np.asarray(net.springs)[keep], new]),
        rest_length=np.concatenate([np.asarray(net.rest_length)[keep], rest]),
        **spring,
    )


class MakeNetwork:
    """Picklable ``seed -> Network`` for :func:`lmorph.control.sweep`."""

    def __init__(self, gf: GrowthFile, net: dict[str, Any] | None = None) -> None:
        self.gf = gf
        self.net = net or {}

    def __call__(self, seed: int):
        net = grow_file(self.gf, seed)
        if "sensors" in self.net:
            net = add_sensor_springs(
                net,
                SENSOR_LAYOUTS[self.net["sensors"]],
                self.net.get("sensor_point", "input3"),
                bool(self.net.get("sensors_only", False)),
            )
        return net


def run_variant(name: str, seeds: range) -> dict[str, Any]:
    v = VARIANTS[name]
    gf = growth_file(v.get("net", {}))
    blows = (
        [PerturbationSection(start=15.0), PerturbationSection(start=35.0)]
        if v.get("blows", True)
        else []
    )
    res = sweep(
        seeds,
        MakeNetwork(gf, v.get("net", {})),
        arm=gf.arm.geometry(),
        trajectory=TrajectorySection(),
        learning=LearningSection(**v.get("learning", {})),
        exploitation=ExploitationSection(**{"free_cycles": 5.0, **v.get("exploitation", {})}),
        perturbations=blows,
        physics=PhysicsConfig(**v.get("physics", {})),
    )
    return {"settings": v, "success_rate": res.success_rate, "rows": list(res.rows)}


def _median(rows: list[dict], key: str) -> float:
    vals = [r[key] for r in rows if r.get(key) is not None]
    return float(np.median(vals)) if vals else float("nan")


def summary_line(name: str, out: dict[str, Any]) -> str:
    rows = out["rows"]
    held = [r for r in rows if not r["lost_control"]]
    lost = len(rows) - len(held)
    errs = sum("error" in r for r in rows)
    return (
        f"{name:26s} success {out['success_rate']:5.0%}  lost {lost:2d}/{len(rows)}"
        f" (errors {errs})  held: median rel RMSE {_median(held, 'free_rel_rmse'):.3f}"
        f"  max drift {_median(held, 'max_drift'):.3f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--variants", default=None, help="comma-separated names (default: all)")
    ap.add_argument("--table", choices=sorted(TABLES), default=None)
    ap.add_argument("--list", action="store_true", help="print the variants and exit")
    ap.add_argument("--out", default="control_sweep.json")
    args = ap.parse_args()
    if args.list:
        for name, v in VARIANTS.items():
            print(f"{name:26s} {json.dumps(v)}")
        return
    names = (
        args.variants.split(",")
        if args.variants
        else TABLES[args.table]
        if args.table
        else list(VARIANTS)
    )
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variants: {', '.join(unknown)} (see --list)")
    seeds = range(args.first, args.first + args.seeds)
    out = {}
    for name in names:
        t0 = time.perf_counter()
        out[name] = run_variant(name, seeds)
        print(summary_line(name, out[name]) + f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
        Path(args.out).write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
