"""Tasks ``narma10`` and ``volterra``: Hauser et al.'s reservoir benchmarks with force inputs
(:mod:`lmorph.tasks.benchmarks`), the arm held still, scored as test NMSE over sensor noise.

Their config is the study's ``[reservoir]`` table (:class:`ReservoirSection`); a
``[tasks.NAME]`` table of kind ``narma10`` gives keys over it. Row fields are prefixed by the
benchmark's name (``narma10_nmse``, ...), as in every study so far. ``NAME_success`` (derived,
not stored): the network beats ``beat_ratio`` × the no-body NMSE at the lowest noise level
(its noise limit is above 0).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from lmorph import seeds
from lmorph.control.metrics import Jsonable
from lmorph.errors import LmorphError
from lmorph.growth.config import SpringRanges
from lmorph.tasks.registry import (
    MetricSpec,
    TaskConfig,
    TaskContext,
    TaskUnavailable,
    finite,
    register,
)

if TYPE_CHECKING:
    from lmorph.config import Experiment
    from lmorph.network import Network

#: Sensor-noise levels of the curve, relative to the network's median rest length.
NOISE_LEVELS: tuple[float, ...] = (0.0, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3)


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


class ReservoirSection(TaskConfig):
    """The ``[reservoir]`` table: schedule, readout and noise curve of the NARMA-10 and
    Volterra benchmarks (docs/study.md)."""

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
            (:func:`lmorph.tasks.benchmarks.noise_limit`).
    """

    nmse: float | None
    train_nmse: float | None
    error: str | None
    plain_nmse: float | None = None
    noise_nmse: tuple[float | None, ...] | None = None
    noise_limit: float | None = None

    def fields(self, name: str) -> dict[str, Any]:
        """The row fields ``NAME_nmse``, ``NAME_train_nmse``, ``NAME_error``,
        ``NAME_plain_nmse``, ``NAME_noise_nmse``, ``NAME_noise_limit``."""
        return {
            f"{name}_nmse": self.nmse,
            f"{name}_train_nmse": self.train_nmse,
            f"{name}_error": self.error,
            f"{name}_plain_nmse": self.plain_nmse,
            f"{name}_noise_nmse": None if self.noise_nmse is None else list(self.noise_nmse),
            f"{name}_noise_limit": self.noise_limit,
        }


def benchmark_network(
    network: Network, springs: SpringRanges | None, seed: int, index: int
) -> Network:
    """``network`` with its spring parameters drawn again from ``springs`` (stream
    ``"study.springs"``, index: the benchmark's index); unchanged if None."""
    if springs is None:
        return network
    params = springs.draw(seeds.generator(seed, "study.springs", index), network.n_springs)
    return network.replace(**params)


def _benchmark(name: str, index: int) -> Any:
    def run(
        network: Network,
        experiment: Experiment,
        seed: int,
        config: ReservoirSection,
        context: TaskContext,
    ) -> dict[str, Any]:
        from lmorph.tasks.benchmarks import (
            Schedule,
            input_weights,
            no_body,
            noise_limit,
            reservoir_benchmark,
        )

        def weights() -> Any:
            try:
                return input_weights(
                    network, config.input_fraction, seeds.generator(seed, "study.inputs")
                )
            except LmorphError as exc:
                return exc

        w = context.shared(("study.inputs", config.input_fraction), weights)
        if isinstance(w, LmorphError):
            raise TaskUnavailable(str(w))
        physics = experiment.physics
        sched = Schedule.from_seconds(*config.schedule(name), physics.dt)
        own = benchmark_network(
            network,
            getattr(config, name).springs,
            seed if context.network_seed is None else context.network_seed,
            index,
        )
        out = reservoir_benchmark(
            own,
            name,
            sched,
            physics=physics,
            weights=w,
            readout=config.readout,
            noise=config.noise,
        )
        curve = out["noise_nmse"]
        limit = None
        if curve is not None:
            base = no_body(name, sched, float(physics.dt), config.readout)
            limit = noise_limit(config.noise, tuple(curve), base, config.beat_ratio)
        return BenchmarkScore(
            nmse=finite(out["nmse"]),
            train_nmse=finite(out["train_nmse"]),
            error=out["error"],
            plain_nmse=finite(out["plain_nmse"]),
            noise_nmse=None if curve is None else tuple(finite(c) for c in curve),
            noise_limit=finite(limit),
        ).fields(name)

    return run


def _steps(name: str) -> Any:
    def steps(config: ReservoirSection, experiment: Experiment) -> int:
        return math.ceil(sum(config.schedule(name)) / float(experiment.physics.dt))

    return steps


def _success(name: str) -> Any:
    def derive(row: Any) -> bool | None:
        limit = row.get(f"{name}_noise_limit")
        return None if limit is None else bool(limit > 0)

    return derive


def _no_body(name: str) -> Any:
    def no_body(config: ReservoirSection, dt: float, readout: str) -> float:
        from lmorph.tasks.benchmarks import Schedule
        from lmorph.tasks.benchmarks import no_body as baseline

        return baseline(name, Schedule.from_seconds(*config.schedule(name), dt), dt, readout)

    return no_body


def _failed(name: str) -> Any:
    def failed(reason: str) -> dict[str, Any]:
        return BenchmarkScore(nmse=None, train_nmse=None, error=reason).fields(name)

    return failed


for _index, (_name, _label) in enumerate((("narma10", "NARMA-10"), ("volterra", "Volterra"))):
    register(
        _name,
        description=f"{_label} with force inputs on random free masses, the arm held still "
        "(Hauser et al. 2011): test NMSE of a length readout over sensor noise",
        config=ReservoirSection,
        run=_benchmark(_name, _index),
        metrics=(
            MetricSpec(
                f"{_name}_success",
                f"{_label}: beats the no-body baseline",
                "rate",
                "max",
                False,
                _success(_name),
            ),
            MetricSpec(f"{_name}_nmse", f"{_label} test NMSE", "error", "min"),
            MetricSpec(
                f"{_name}_noise_limit",
                f"{_label} noise limit (× median rest length)",
                "limit",
                "max",
            ),
            MetricSpec(
                f"{_name}_plain_nmse",
                f"{_label} test NMSE, plain readout",
                "error",
                "min",
                False,
            ),
            MetricSpec(
                f"{_name}_noise_nmse", f"{_label} test NMSE over noise", "curve", "min", False
            ),
        ),
        failed=_failed(_name),
        study_table="reservoir",
        needs_arm=False,
        steps=_steps(_name),
        success=f"{_name}_success",
        no_body=_no_body(_name),
    )
