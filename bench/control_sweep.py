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
from lmorph.physics import PhysicsConfig

ROOT = Path(__file__).resolve().parents[1]
GROWTH = tomllib.loads((ROOT / "examples/paper/growth.toml").read_text())

# the improved configuration of examples/improved/experiment.toml
IMPROVED = {"target": "attractor", "gain": 1.0, "drive_noise": 0.02, "drive_tau": 0.5,
            "cycles": 20.0, "ridge": 1.0, "bias": True}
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
    "corrective": {"learning": {"noise": 0.01, "target": "corrective", "gain": 1.0,
                                "drive_noise": 0.05}},
    "corrective_g3": {"learning": {"noise": 0.003, "target": "corrective", "gain": 3.0,
                                   "drive_noise": 0.05}},
    "corrective_g3_n0": {"learning": {"target": "corrective", "gain": 3.0, "drive_noise": 0.05}},
    "corrective_g1_d02": {"learning": {"noise": 0.003, "target": "corrective", "gain": 1.0,
                                       "drive_noise": 0.02}},
    # the second study: 4 substeps (the training runs of seeds 3 and 20 diverge at 1)
    "paper_sub4": {"physics": {"substeps": 4}},
    "paper_sub4_noblows": {"physics": {"substeps": 4}, "blows": False},
    "cycles15": {"physics": {"substeps": 4}, "learning": {"cycles": 15.0}},
    "ridge_bias_c10": {"physics": {"substeps": 4},
                       "learning": {"cycles": 10.0, "ridge": 1.0, "bias": True}},
    "iter10": {"physics": {"substeps": 4}, "net": {"iterations": 10}},
    "iter12": {"physics": {"substeps": 4}, "net": {"iterations": 12}},
    "iter12_noise003": {"physics": {"substeps": 4}, "net": {"iterations": 12},
                        "learning": {"noise": 0.003}},
    "k1_10_100": {"physics": {"substeps": 4}, "net": {"springs": {"k1": [10.0, 100.0]}}},
    "k1_100_1000": {"physics": {"substeps": 4}, "net": {"springs": {"k1": [100.0, 1000.0]}}},
    "attractor_d05": {"physics": {"substeps": 4},
                      "learning": {"target": "attractor", "drive_noise": 0.05}},
    "corrective_tube": {"physics": {"substeps": 4}, "learning": {**TUBE, "target": "corrective"}},
    "attractor_tube": {"physics": {"substeps": 4}, "learning": TUBE},
    "attractor_tube_g3": {"physics": {"substeps": 4}, "learning": {**TUBE, "gain": 3.0}},
    "attractor_tube_iter16": {"physics": {"substeps": 4}, "learning": TUBE,
                              "net": {"iterations": 16}},
    "attractor_tube_k1_10_100": {"physics": {"substeps": 4}, "learning": TUBE,
                                 "net": {"springs": {"k1": [10.0, 100.0]}}},
    "attractor_tube_c20": {"physics": {"substeps": 4}, "learning": IMPROVED},
    "attractor_tube_c20_washout3000": {"physics": {"substeps": 4},
                                       "learning": {**IMPROVED, "washout": 3000}},
    "improved": {"physics": {"substeps": 4}, "learning": IMPROVED,
                 "exploitation": {"sensor_noise": 0.01}},
    "improved_sub1": {"learning": IMPROVED, "exploitation": {"sensor_noise": 0.01}},
    "improved_noblows": {"physics": {"substeps": 4}, "learning": IMPROVED,
                         "exploitation": {"sensor_noise": 0.01}, "blows": False},
}

TABLES: dict[str, list[str]] = {
    "learning": ["paper", "noise003", "noise01", "noise03", "ridge", "noise01_bias",
                 "corrective", "corrective_g3", "corrective_g3_n0", "corrective_g1_d02"],
    "remedies": ["paper_sub4", "paper_sub4_noblows", "cycles15", "ridge_bias_c10", "iter10",
                 "iter12", "iter12_noise003", "k1_10_100", "k1_100_1000", "attractor_d05",
                 "corrective_tube", "attractor_tube", "attractor_tube_g3",
                 "attractor_tube_iter16", "attractor_tube_k1_10_100", "attractor_tube_c20",
                 "attractor_tube_c20_washout3000", "improved", "improved_sub1", "improved_noblows"],
}


def growth_file(net: dict[str, Any]) -> GrowthFile:
    """The paper's growth file with a variant's ``iterations`` and spring ranges."""
    data = copy.deepcopy(GROWTH)
    if "iterations" in net:
        data["lsystem"]["iterations"] = net["iterations"]
    data["growth"]["springs"].update(net.get("springs", {}))
    return parse_growth_tables(data, "examples/paper/growth.toml (variant)")


class MakeNetwork:
    """Picklable ``seed -> Network`` for :func:`lmorph.control.sweep`."""

    def __init__(self, gf: GrowthFile) -> None:
        self.gf = gf

    def __call__(self, seed: int):
        return grow_file(self.gf, seed)


def run_variant(name: str, seeds: range) -> dict[str, Any]:
    v = VARIANTS[name]
    gf = growth_file(v.get("net", {}))
    blows = ([PerturbationSection(start=15.0), PerturbationSection(start=35.0)]
             if v.get("blows", True) else [])
    res = sweep(seeds, MakeNetwork(gf), arm=gf.arm.geometry(),
                trajectory=TrajectorySection(),
                learning=LearningSection(**v.get("learning", {})),
                exploitation=ExploitationSection(**{"free_cycles": 5.0,
                                                    **v.get("exploitation", {})}),
                perturbations=blows, physics=PhysicsConfig(**v.get("physics", {})))
    return {"settings": v, "success_rate": res.success_rate, "rows": list(res.rows)}


def _median(rows: list[dict], key: str) -> float:
    vals = [r[key] for r in rows if r.get(key) is not None]
    return float(np.median(vals)) if vals else float("nan")


def summary_line(name: str, out: dict[str, Any]) -> str:
    rows = out["rows"]
    held = [r for r in rows if not r["lost_control"]]
    lost = len(rows) - len(held)
    errs = sum("error" in r for r in rows)
    return (f"{name:26s} success {out['success_rate']:5.0%}  lost {lost:2d}/{len(rows)}"
            f" (errors {errs})  held: median rel RMSE {_median(held, 'free_rel_rmse'):.3f}"
            f"  max drift {_median(held, 'max_drift'):.3f}")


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
    names = (args.variants.split(",") if args.variants
             else TABLES[args.table] if args.table else list(VARIANTS))
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variants: {', '.join(unknown)} (see --list)")
    seeds = range(args.first, args.first + args.seeds)
    out = {}
    for name in names:
        t0 = time.perf_counter()
        out[name] = run_variant(name, seeds)
        print(summary_line(name, out[name]) + f"  ({time.perf_counter() - t0:.0f} s)",
              flush=True)
        Path(args.out).write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
