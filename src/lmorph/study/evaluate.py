"""The evaluator: one network, from an :class:`EvaluationSpec` to an :class:`Evaluation`.

This is the seam every population runs through (``lmorph study``, and any search over grammars):
:func:`evaluate` is a pure function of its spec (apart from ``time_s``). It builds the spec's
experiment with the spec's seed, grows the network, makes the random network matched to it
(same numbers of masses and springs, same extent) for a random family, and runs the named
evaluations. ``lmorph run --seed SEED`` with the same experiment reproduces a grown
evaluation's closed-loop numbers, and ``lmorph random --kind KIND --like grown.json --seed
NETWORK_SEED`` its random counterpart's network.

Seeds: the spec's seed gives, through :func:`lmorph.seeds.child_seed`, the Delaunay and the
uniform placement seeds (``network_seed``), and the stream ``"study.inputs"`` the reservoir
benchmarks' input masses and weights. The closed loop of a random network uses ``seed`` (its
grown partner's noise streams).
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from lmorph import seeds
from lmorph.control.metrics import Jsonable
from lmorph.errors import LmorphError
from lmorph.growth.config import Region, SpringRanges
from lmorph.study.benchmarks import NOISE_LEVELS

if TYPE_CHECKING:
    from lmorph.config import Experiment
    from lmorph.network import Network

Family = Literal["grown", "delaunay", "uniform"]
RandomFamily = Literal["delaunay", "uniform"]
FAMILIES: tuple[Family, ...] = ("grown", "delaunay", "uniform")
RANDOM_FAMILIES: tuple[RandomFamily, ...] = ("delaunay", "uniform")
EVALUATIONS: tuple[str, ...] = ("closed_loop", "narma10", "volterra")


class BenchmarkSection(BaseModel):
    """``[reservoir.narma10]`` / ``[reservoir.volterra]``: one benchmark's own schedule and
    spring ranges, over the ``[reservoir]`` defaults (Hauser used task-specific ones)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    washout: float | None = Field(None, ge=0, le=3600, allow_inf_nan=False, description="s")
    train: float | None = Field(None, gt=0, le=3600, allow_inf_nan=False, description="s")
    test: float | None = Field(None, gt=0, le=3600, allow_inf_nan=False, description="s")
    springs: SpringRanges | None = Field(
        None,
        description="spring-parameter ranges of the network for this benchmark only: its "
        "springs' k1, k3, d1, d3 are drawn again from them (stream 'study.springs')",
    )


class ReservoirSection(BaseModel):
    """The ``[reservoir]`` table: schedule, readout and noise curve of the NARMA-10 and
    Volterra benchmarks (docs/study.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    washout: float = Field(10.0, ge=0, le=3600, allow_inf_nan=False, description="s dropped")
    train: float = Field(40.0, gt=0, le=3600, allow_inf_nan=False, description="s fitted")
    test: float = Field(20.0, gt=0, le=3600, allow_inf_nan=False, description="s scored")
    input_fraction: float = Field(
        0.2,
        gt=0,
        le=1,
        description="share of the masses driven (⌈fraction·masses⌉ random free masses)",
    )
    readout: Literal["centred", "plain"] = Field(
        "centred",
        description="'centred': centred, scaled lengths with a bias (well conditioned); "
        "'plain': Hauser's plain least squares on the raw lengths (always reported too)",
    )
    noise: tuple[float, ...] = Field(
        NOISE_LEVELS,
        min_length=1,
        max_length=32,
        description="sensor-noise levels of the curve, relative to the median rest length",
    )
    beat_ratio: float = Field(
        0.9,
        gt=0,
        le=1,
        allow_inf_nan=False,
        description="a network beats the no-body baseline at a noise level when its test "
        "NMSE is below beat_ratio × the baseline's",
    )
    narma10: BenchmarkSection = BenchmarkSection()
    volterra: BenchmarkSection = BenchmarkSection()

    @field_validator("noise")
    @classmethod
    def _levels(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if any(not (math.isfinite(x) and 0 <= x <= 1) for x in v):
            raise ValueError("noise levels must be finite, in [0, 1]")
        if any(b <= a for a, b in itertools.pairwise(v)):
            raise ValueError("noise levels must be strictly ascending")
        return v

    def schedule(self, name: str) -> tuple[float, float, float]:
        """(washout, train, test) s of benchmark ``name``: its own table over the defaults."""
        own: BenchmarkSection = getattr(self, name)
        return (
            self.washout if own.washout is None else own.washout,
            self.train if own.train is None else own.train,
            self.test if own.test is None else own.test,
        )


class RandomSection(BaseModel):
    """The ``[random]`` table: how the random families are made (default: matched to the grown
    network, inside its bounding box, with the experiment's ``[growth.springs]`` ranges).

    Attributes:
        region: where the free masses go (a ``{shape = "box", min, max}`` or ``{shape =
            "disc", center, radius}`` table); default: the grown network's bounding box
            (matched), the growth region (``masses`` set), the 10 × 10 square from the origin
            (``fixed = "extremes"``).
        springs: spring-parameter ranges (the ``[growth.springs]`` keys) of the random
            networks only; default: the experiment's ``[growth.springs]``.
        masses: unmatched random networks with this many masses (inputs and anchors
            included) and, for Delaunay, every triangulation edge (uniform: round(2.25·masses)
            springs); no grown network is grown for them, and ``grown`` may be left out of
            ``study.families``. Default: matched to the grown network (its masses and springs).
        fixed: ``"arm"``: on the experiment's arm (its inputs and anchors first); ``"extremes"``
            (Hauser et al.): no arm, the leftmost and rightmost masses fixed (needs
            ``masses``; benchmarks only, no closed loop).
        min_distance: least distance between masses; default the experiment's
            ``growth.constraints.min_mass_distance``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    region: Region | None = None
    springs: SpringRanges | None = None
    masses: int | None = Field(None, ge=3, le=100_000)
    fixed: Literal["arm", "extremes"] = "arm"
    min_distance: float | None = Field(None, ge=0, allow_inf_nan=False)


@dataclass(frozen=True)
class EvaluationSpec:
    """What to evaluate: one network of one family of one experiment, and its seed.

    Attributes:
        experiment: a raw experiment table (as :func:`lmorph.config.build_experiment` takes
            it: merged over the embedded default; JSON-ready, no ``seed``).
        seed: the network's seed (the experiment's top-level seed).
        family: ``"grown"`` or a random family matched to the grown network.
        evaluations: names from :data:`EVALUATIONS`.
        reservoir: the benchmarks' schedule.
        random: how a random family's network is made (``[random]``).
        masses: an allowed range (lo, hi) of the network's masses, inputs and anchors included;
            a network outside it is an ``error`` and is not evaluated (a search keeps sizes
            comparable with it). None: any size.
        springs: likewise for the network's springs.
        task, variant, index: the population's labels (a study's task id
            ``variant/family/index``); they are copied into the result.
    """

    experiment: Mapping[str, Any] = field(hash=False, compare=False)
    seed: int
    family: str = "grown"
    evaluations: tuple[str, ...] = ("closed_loop",)
    reservoir: ReservoirSection = field(default_factory=ReservoirSection)
    random: RandomSection = field(default_factory=RandomSection)
    masses: tuple[int, int] | None = None
    springs: tuple[int, int] | None = None
    task: str = ""
    variant: str = "default"
    index: int = 0


@dataclass(frozen=True)
class ClosedLoop(Jsonable):
    """The closed-loop control result of one network (the paper's experiment).

    ``trained`` is False when the network could not be trained (no network, a training run
    that diverged, an unreachable trajectory: ``stage`` and ``closed_loop_error`` say which);
    ``success``: held control and every blow recovered in time; ``held_control``: never lost
    control; ``train_nrmse``: mean training NRMSE; ``free_rel_rmse``: free-run shape RMSE /
    scale; ``max_drift``; ``worst_recovery`` (s; None when a blow never recovered);
    ``recovery_times`` per blow. Diagnostics (:mod:`lmorph.control.diagnostics`, None when
    untrained): ``pose_sensitivity`` (‖∂L/∂θ1‖, ‖∂L/∂θ2‖), ``readout_norm`` ‖W‖,
    ``blow_gain``, ``field_divergence``.
    """

    trained: bool
    success: bool
    held_control: bool
    lost_control_reason: str | None
    closed_loop_error: str | None
    train_nrmse: float | None
    free_rel_rmse: float | None
    max_drift: float | None
    worst_recovery: float | None
    recovery_times: tuple[float | None, ...] | None
    pose_sensitivity: tuple[float | None, float | None] | None = None
    readout_norm: float | None = None
    blow_gain: float | None = None
    field_divergence: float | None = None

    @classmethod
    def failed(cls, stage: str, error: str | None) -> ClosedLoop:
        """A network that never reached the closed loop (``stage``: what failed)."""
        return cls(
            trained=False,
            success=False,
            held_control=False,
            lost_control_reason=stage,
            closed_loop_error=error,
            train_nrmse=None,
            free_rel_rmse=None,
            max_drift=None,
            worst_recovery=None,
            recovery_times=None,
        )


@dataclass(frozen=True)
class BenchmarkScore(Jsonable):
    """A reservoir benchmark's scores (None when the run failed, with ``error``).

    Attributes:
        nmse, train_nmse: test and train NMSE of the study's readout (``[reservoir] readout``)
            without noise.
        error: why the benchmark has no score, else None.
        plain_nmse: test NMSE of plain least squares on the raw lengths (the published one).
        noise_nmse: expected test NMSE at each ``[reservoir] noise`` level.
        noise_limit: the noise level (relative to the median rest length) where the network
            stops beating ``beat_ratio`` × the no-body NMSE
            (:func:`lmorph.study.benchmarks.noise_limit`).
    """

    nmse: float | None
    train_nmse: float | None
    error: str | None
    plain_nmse: float | None = None
    noise_nmse: tuple[float | None, ...] | None = None
    noise_limit: float | None = None


@dataclass(frozen=True)
class Evaluation:
    """The result of :func:`evaluate`; :meth:`to_row` is its ``results.jsonl`` row.

    Attributes:
        task, variant, family, index, seed: from the spec.
        network_seed: the random network's placement seed (None for grown networks).
        masses, springs: the network's size (None when it could not be made).
        error: why the network could not be made (or its benchmark inputs), else None.
        closed_loop: the closed-loop result, when evaluated.
        benchmarks: benchmark name -> score, in the spec's order.
        time_s: seconds the evaluation took (the only field that is not reproducible).
    """

    task: str
    variant: str
    family: str
    index: int
    seed: int
    network_seed: int | None
    masses: int | None
    springs: int | None
    error: str | None
    closed_loop: ClosedLoop | None
    benchmarks: tuple[tuple[str, BenchmarkScore], ...]
    time_s: float

    def to_row(self) -> dict[str, Any]:
        """The flat JSON row (docs/study.md): identity, size, error, the closed-loop fields
        (diagnostics included), ``NAME_nmse``, ``NAME_train_nmse``, ``NAME_error``,
        ``NAME_plain_nmse``, ``NAME_noise_nmse``, ``NAME_noise_limit`` per benchmark,
        ``time_s``."""
        row: dict[str, Any] = {
            "task": self.task,
            "variant": self.variant,
            "family": self.family,
            "index": self.index,
            "seed": self.seed,
            "network_seed": self.network_seed,
            "masses": self.masses,
            "springs": self.springs,
            "error": self.error,
        }
        if self.closed_loop is not None:
            row.update(self.closed_loop.to_json())
        for name, score in self.benchmarks:
            row[f"{name}_nmse"] = score.nmse
            row[f"{name}_train_nmse"] = score.train_nmse
            row[f"{name}_error"] = score.error
            row[f"{name}_plain_nmse"] = score.plain_nmse
            row[f"{name}_noise_nmse"] = None if score.noise_nmse is None else list(score.noise_nmse)
            row[f"{name}_noise_limit"] = score.noise_limit
        row["time_s"] = self.time_s
        return row


def size_problem(
    network: Network, masses: tuple[int, int] | None, springs: tuple[int, int] | None
) -> str | None:
    """Why ``network`` is outside the allowed size ranges (masses and springs), or None."""
    for what, n, rng in (
        ("masses", network.n_masses, masses),
        ("springs", network.n_springs, springs),
    ):
        if rng is not None and not rng[0] <= n <= rng[1]:
            return f"the network has {n} {what}, outside the range {rng[0]}..{rng[1]}"
    return None


def derived_seeds(seed: int) -> dict[str, int]:
    """The placement seeds of a network's random partners (:func:`lmorph.seeds.child_seed` of
    streams ``"study.delaunay"`` and ``"study.uniform"``)."""
    return {name: seeds.child_seed(seed, f"study.{name}") for name in RANDOM_FAMILIES}


@lru_cache(maxsize=16)
def _experiment(table_json: str, seed: int) -> Experiment:
    from lmorph.config import build_experiment

    return build_experiment(json.loads(table_json), "<evaluation>", seed=seed)


def _num(x: Any) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _unmade(spec: EvaluationSpec, error: str, seconds: float) -> Evaluation:
    """The result of a spec whose experiment is invalid: nothing could be made."""
    return Evaluation(
        task=spec.task,
        variant=spec.variant,
        family=spec.family,
        index=spec.index,
        seed=int(spec.seed),
        network_seed=None,
        masses=None,
        springs=None,
        error=error,
        closed_loop=ClosedLoop.failed("no network", None)
        if "closed_loop" in spec.evaluations
        else None,
        benchmarks=tuple(
            (name, BenchmarkScore(nmse=None, train_nmse=None, error="no network"))
            for name in spec.evaluations
            if name != "closed_loop"
        ),
        time_s=round(seconds, 4),
    )


def closed_loop(network: Network, experiment: Experiment) -> ClosedLoop:
    """The experiment's control run on ``network`` (the experiment's seed seeds its noise),
    with the run's diagnostics (:func:`lmorph.control.diagnostics.control_diagnostics`)."""
    from lmorph.control import run_control
    from lmorph.control.diagnostics import control_diagnostics
    from lmorph.physics import thread_buffers

    try:
        trajectory = experiment.trajectory()
    except LmorphError as exc:
        return ClosedLoop.failed("trajectory failed", str(exc))
    try:
        res = run_control(
            network,
            experiment.control,
            experiment.physics,
            experiment.config.seed,
            trajectory=trajectory,
            # reused memory: only numbers leave this function
            buffers=thread_buffers("closed_loop"),
        )
    except LmorphError as exc:
        return ClosedLoop.failed("training failed", str(exc))
    m = res.metrics
    track = m.tracking
    rec = tuple(b.recovery_time for b in track.blows)
    d = control_diagnostics(network, res, experiment.control, experiment.physics)
    return ClosedLoop(
        trained=True,
        success=track.success,
        held_control=not track.lost_control,
        lost_control_reason=track.lost_control_reason,
        closed_loop_error=None,
        train_nrmse=_num(sum(m.training.nrmse) / 2),
        free_rel_rmse=_num(track.free_run.shape_error.rel_rmse),
        max_drift=_num(track.free_run.max_drift),
        worst_recovery=_num(track.worst_recovery),
        recovery_times=tuple(_num(r) for r in rec),
        pose_sensitivity=None
        if d.pose_sensitivity is None
        else (_num(d.pose_sensitivity[0]), _num(d.pose_sensitivity[1])),
        readout_norm=_num(d.readout_norm),
        blow_gain=_num(d.blow_gain),
        field_divergence=_num(d.field_divergence),
    )


def _benchmark_network(
    network: Network, springs: SpringRanges | None, seed: int, index: int
) -> Network:
    """``network`` with its spring parameters drawn again from ``springs`` (stream
    ``"study.springs"``, index: the benchmark's position in BENCHMARKS); unchanged if None."""
    if springs is None:
        return network
    params = springs.draw(seeds.generator(seed, "study.springs", index), network.n_springs)
    return network.replace(**params)


def evaluate(spec: EvaluationSpec) -> Evaluation:
    """Evaluate one network (see the module docstring).

    A network that cannot be grown, or whose training run diverges, is a result (``error`` or
    ``closed_loop.trained = False``), not an exception. Bugs raise. Every least-squares fit runs
    on one BLAS thread (:func:`lmorph.control.fit_readout`), so a result does not depend on the
    executor or the machine's core count.
    """
    from lmorph.baselines import random_network
    from lmorph.growth import grow_network

    t0 = time.perf_counter()
    seed = int(spec.seed)
    error: str | None = None
    network_seed: int | None = None
    network: Network | None
    try:
        experiment = _experiment(json.dumps(spec.experiment, sort_keys=True), seed)
    except LmorphError as exc:  # an experiment a search made up may not validate
        return _unmade(spec, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
    rnd = spec.random
    try:
        if spec.family in RANDOM_FAMILIES:
            gf = experiment.growth_file
            growth = gf.growth
            if rnd.springs is not None:
                growth = growth.model_copy(update={"springs": rnd.springs})
            network_seed = derived_seeds(seed)[spec.family]
            like = None if rnd.masses is not None else grow_network(experiment)
            network = random_network(
                spec.family,
                gf.arm,
                growth,
                network_seed,
                n_masses=rnd.masses,
                like=like,
                region=rnd.region,
                fixed=rnd.fixed,
                min_distance=rnd.min_distance,
            )
        else:
            network = grow_network(experiment)
    except LmorphError as exc:
        error = f"{type(exc).__name__}: {exc}"
        network = None
    size = None if network is None else (int(network.n_masses), int(network.n_springs))
    if network is not None:
        problem = size_problem(network, spec.masses, spec.springs)
        if problem is not None:
            error, network = problem, None
    loop = None
    if "closed_loop" in spec.evaluations:
        loop = (
            ClosedLoop.failed("no network", None)
            if network is None
            else closed_loop(network, experiment)
        )
    benchmarks: list[tuple[str, BenchmarkScore]] = []
    names = [b for b in spec.evaluations if b != "closed_loop"]
    if names:
        from lmorph.study.benchmarks import (
            BENCHMARKS,
            Schedule,
            input_weights,
            no_body,
            noise_limit,
            reservoir_benchmark,
        )

        r = spec.reservoir
        physics = experiment.physics
        weights = None
        if network is not None:
            try:
                weights = input_weights(
                    network, r.input_fraction, seeds.generator(seed, "study.inputs")
                )
            except LmorphError as exc:
                error = error or str(exc)
        for name in names:
            if network is None or weights is None:
                score = BenchmarkScore(nmse=None, train_nmse=None, error="no network")
                benchmarks.append((name, score))
                continue
            sched = Schedule.from_seconds(*r.schedule(name), physics.dt)
            own = _benchmark_network(
                network,
                getattr(r, name).springs,
                seed if network_seed is None else network_seed,
                BENCHMARKS.index(name),
            )
            out = reservoir_benchmark(
                own,
                name,
                sched,
                physics=physics,
                weights=weights,
                readout=r.readout,
                noise=r.noise,
            )
            curve = out["noise_nmse"]
            limit = None
            if curve is not None:
                base = no_body(name, sched, float(physics.dt), r.readout)
                limit = noise_limit(r.noise, tuple(curve), base, r.beat_ratio)
            score = BenchmarkScore(
                nmse=_num(out["nmse"]),
                train_nmse=_num(out["train_nmse"]),
                error=out["error"],
                plain_nmse=_num(out["plain_nmse"]),
                noise_nmse=None if curve is None else tuple(_num(c) for c in curve),
                noise_limit=_num(limit),
            )
            benchmarks.append((name, score))
    return Evaluation(
        task=spec.task,
        variant=spec.variant,
        family=spec.family,
        index=spec.index,
        seed=seed,
        network_seed=network_seed,
        masses=None if size is None else size[0],
        springs=None if size is None else size[1],
        error=error,
        closed_loop=loop,
        benchmarks=tuple(benchmarks),
        time_s=round(time.perf_counter() - t0, 4),
    )
