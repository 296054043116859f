"""The evaluator: one network of a study, from its task spec and seed to one result row.

:func:`evaluate` is a pure function of ``(spec, seed)`` (apart from the ``time_s`` field): it
builds the variant's experiment with ``seed``, grows the grown network, makes the random one
matched to it (same numbers of masses and springs, same extent) for a random family, and runs
the evaluations. ``lmorph run --seed SEED`` with the variant's experiment reproduces a grown
row's closed-loop numbers, and ``lmorph random --kind KIND --like grown.json --seed
NETWORK_SEED`` its random counterpart's network.

Seeds: the network's seed gives, through :func:`lmorph.seeds.child_seed`, the Delaunay
placement seed, the uniform placement seed and the reservoir-input seed.
The closed loop of a random network uses ``seed`` (its grown partner's noise streams).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from lmorph import seeds
from lmorph.errors import LmorphError
from lmorph.study.config import RANDOM_FAMILIES

#: keys of a row, in order (closed-loop and benchmark keys appear only when evaluated).
ROW_KEYS: tuple[str, ...] = (
    "task",
    "variant",
    "family",
    "index",
    "seed",
    "network_seed",
    "masses",
    "springs",
    "error",
)


@dataclass(frozen=True)
class TaskSpec:
    """What to evaluate: one network of one family of one variant.

    Attributes:
        task: the task id, ``variant/family/index``; experiment: the variant's raw experiment
            table (see :class:`lmorph.study.config.Study`); evaluations: names from
            :data:`lmorph.study.config.EVALUATIONS`; reservoir: the ``[reservoir]`` settings.
    """

    task: str
    variant: str
    family: str
    index: int
    experiment: dict[str, Any] = field(hash=False, compare=False)
    evaluations: tuple[str, ...] = ("closed_loop",)
    reservoir: tuple[tuple[str, float], ...] = ()


def derived_seeds(seed: int) -> dict[str, int]:
    """The per-network seeds (:func:`lmorph.seeds.child_seed` of streams ``"study.delaunay"``,
    ``"study.uniform"``, ``"study.inputs"``)."""
    return {
        name: seeds.child_seed(seed, f"study.{name}") for name in ("delaunay", "uniform", "inputs")
    }


@lru_cache(maxsize=16)
def _experiment(table_json: str, seed: int) -> Any:
    import json

    from lmorph.config import build_experiment

    return build_experiment(json.loads(table_json), "<study variant>", seed=seed)


def _num(x: Any) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _closed_loop(network: Any, experiment: Any, seed: int) -> dict[str, Any]:
    from lmorph.control import run_control

    cfg = experiment.config
    try:
        res = run_control(
            network,
            experiment.growth_file.arm.geometry(),
            cfg.trajectory,
            cfg.learning,
            cfg.exploitation,
            cfg.perturbation,
            physics=cfg.physics.to_config(),
            seed=seed,
        )
    except LmorphError as exc:
        return {
            "trained": False,
            "success": False,
            "held_control": False,
            "lost_control_reason": "training failed",
            "closed_loop_error": str(exc),
            "train_nrmse": None,
            "free_rel_rmse": None,
            "max_drift": None,
            "worst_recovery": None,
            "recovery_times": None,
        }
    m = res.metrics
    rec = [b["recovery_time"] for b in m["blows"]]
    worst = None if any(r is None for r in rec) else (max(rec) if rec else 0.0)
    return {
        "trained": True,
        "success": bool(m["success"]),
        "held_control": not bool(m["lost_control"]),
        "lost_control_reason": m["lost_control_reason"],
        "closed_loop_error": None,
        "train_nrmse": _num(float(np.mean(m["training"]["nrmse"]))),
        "free_rel_rmse": _num(m["free_run"]["shape_error"]["rel_rmse"]),
        "max_drift": _num(m["free_run"]["max_drift"]),
        "worst_recovery": _num(worst) if worst is not None else None,
        "recovery_times": [_num(r) if r is not None else None for r in rec],
    }


def evaluate(spec: TaskSpec, seed: int) -> dict[str, Any]:
    """Evaluate one network; returns its row (JSON-ready; undefined numbers are null).

    A network that cannot be grown, or whose training run diverges, is a result (a row with
    ``error`` or ``trained: false``), not an exception. Bugs raise. Every least-squares fit
    runs on one BLAS thread (:func:`lmorph.control.fit_readout`), so a row does not depend on
    the executor or the machine's core count.
    """
    import json

    from lmorph.baselines import random_network
    from lmorph.experiment import grow_network

    t0 = time.perf_counter()
    row: dict[str, Any] = {
        "task": spec.task,
        "variant": spec.variant,
        "family": spec.family,
        "index": spec.index,
        "seed": int(seed),
        "network_seed": None,
        "masses": None,
        "springs": None,
        "error": None,
    }
    seeds = derived_seeds(seed)
    experiment = _experiment(json.dumps(spec.experiment, sort_keys=True), int(seed))
    try:
        network = grow_network(experiment)
        if spec.family in RANDOM_FAMILIES:
            gf = experiment.growth_file
            row["network_seed"] = seeds[spec.family]
            network = random_network(
                spec.family, gf.arm, gf.growth, seeds[spec.family], like=network
            )
    except LmorphError as exc:
        row["error"] = f"{type(exc).__name__}: {exc}"
        network = None
    if network is not None:
        row["masses"], row["springs"] = int(network.n_masses), int(network.n_springs)
    if "closed_loop" in spec.evaluations:
        if network is None:
            row.update(
                {
                    "trained": False,
                    "success": False,
                    "held_control": False,
                    "lost_control_reason": "no network",
                    "closed_loop_error": None,
                    "train_nrmse": None,
                    "free_rel_rmse": None,
                    "max_drift": None,
                    "worst_recovery": None,
                    "recovery_times": None,
                }
            )
        else:
            row.update(_closed_loop(network, experiment, int(seed)))
    bench = [b for b in spec.evaluations if b != "closed_loop"]
    if bench:
        from lmorph.study.benchmarks import Schedule, input_weights, reservoir_benchmark

        opts = dict(spec.reservoir)
        physics = experiment.config.physics.to_config()
        sched = Schedule.from_seconds(
            opts.get("washout", 10.0), opts.get("train", 40.0), opts.get("test", 20.0), physics.dt
        )
        weights = None
        if network is not None:
            try:
                weights = input_weights(
                    network, opts.get("input_fraction", 0.2), np.random.default_rng(seeds["inputs"])
                )
            except LmorphError as exc:
                row["error"] = row["error"] or str(exc)
        for name in bench:
            if weights is None:
                out = {"nmse": None, "train_nmse": None, "error": "no network"}
            else:
                out = reservoir_benchmark(network, name, sched, physics=physics, weights=weights)
            row[f"{name}_nmse"] = _num(out["nmse"]) if out["nmse"] is not None else None
            row[f"{name}_train_nmse"] = (
                _num(out["train_nmse"]) if out["train_nmse"] is not None else None
            )
            row[f"{name}_error"] = out["error"]
    row["time_s"] = round(time.perf_counter() - t0, 4)
    return row
