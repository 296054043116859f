"""Success rate of the paper's experiment over seeds, and what removes the drift.

    .venv/bin/python bench/control_sweep.py [--seeds 20] [--variants paper,noise01,...] [--out F]

Each seed grows the paper's network (examples/paper/growth.toml, derivation and growth seeded
with the seed), learns, fades over and runs freely with two 5 N blows (t = 15 s and 35 s after the
fade's start; circle r = 4 around (0, 15), period 10 s, 5 free cycles). A variant changes the
learning settings only; the readout always reads spring lengths only. Prints one line per
variant and writes every per-seed row as JSON.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from lmorph.control import (
    ExploitationSection,
    LearningSection,
    PerturbationSection,
    TrajectorySection,
    sweep,
)
from lmorph.growth import grow_file, load_growth_file

ROOT = Path(__file__).resolve().parents[1]
GF = load_growth_file(ROOT / "examples/paper/growth.toml")

VARIANTS: dict[str, dict] = {
    "paper": {},                                   # plain least squares, no noise
    "noise001": {"noise": 0.001},
    "noise003": {"noise": 0.003},
    "noise01": {"noise": 0.01},
    "noise03": {"noise": 0.03},
    "ridge": {"ridge": 1.0},
    "noise01_bias": {"noise": 0.01, "bias": True},
    "corrective": {"noise": 0.01, "target": "corrective", "gain": 1.0, "drive_noise": 0.05},
    "corrective_g3": {"noise": 0.003, "target": "corrective", "gain": 3.0, "drive_noise": 0.05},
    "corrective_g3_n0": {"target": "corrective", "gain": 3.0, "drive_noise": 0.05},
    "corrective_g1_d02": {"noise": 0.003, "target": "corrective", "gain": 1.0,
                          "drive_noise": 0.02},
}


def make_network(seed: int):
    return grow_file(GF, seed)


def _median(rows: list[dict], key: str) -> float:
    return float(np.median([r[key] for r in rows])) if rows else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--cycles", type=float, default=5.0, help="training cycles")
    ap.add_argument("--out", default="control_sweep.json")
    args = ap.parse_args()
    seeds = range(args.first, args.first + args.seeds)
    blows = [PerturbationSection(start=15.0), PerturbationSection(start=35.0)]
    out = {}
    for name in args.variants.split(","):
        t0 = time.perf_counter()
        res = sweep(seeds, make_network, arm=GF.arm.geometry(),
                    trajectory=TrajectorySection(),
                    learning=LearningSection(cycles=args.cycles, **VARIANTS[name]),
                    exploitation=ExploitationSection(free_cycles=5.0),
                    perturbations=blows)
        rows = list(res.rows)
        ok = [r for r in rows if r.get("free_rmse") is not None and not r["lost_control"]]
        lost = sum(r["lost_control"] for r in rows)
        print(f"{name:14s} success {res.success_rate:5.0%}  lost {lost:2d}/{len(rows)}  "
              f"median over held runs: rmse {_median(ok, 'free_rmse'):.3f}  "
              f"max drift {_median(ok, 'max_drift'):.3f}  ({time.perf_counter() - t0:.0f} s)",
              flush=True)
        out[name] = {"settings": VARIANTS[name], "success_rate": res.success_rate, "rows": rows}
    Path(args.out).write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
