"""``lmorph simulate``: run a network with its arm at constant joint velocities, save an npz."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from lmorph.errors import SimulationError
from lmorph.physics.config import PhysicsConfig

if TYPE_CHECKING:  # numpy, the network and the kernel load when the command runs
    import numpy as np

    from lmorph.network import Network

_DEFAULT = PhysicsConfig()


def _at_least_one(text: str) -> int:
    value = _positive_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _float_at_least(text: str, low: float, strict: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and (value > low if strict else value >= low)):
        raise argparse.ArgumentTypeError(
            f"must be finite and {'>' if strict else '>='} {low:g}, got {text}"
        )
    return value


def _positive_float(text: str) -> float:
    return _float_at_least(text, 0.0, strict=True)


def _non_negative_float(text: str) -> float:
    return _float_at_least(text, 0.0, strict=False)


def velocity_table(velocity: tuple[float, float], steps: int, dt: float, ramp: float) -> np.ndarray:
    """Joint velocities (steps, 2): ``velocity`` reached along a smoothstep over ``ramp`` s.

    ``ramp = 0`` gives the constant velocity from the first step. A servo that jumps to speed
    in one step gives the free masses an impulse; the adaptive integrator takes it in as many
    substeps as it needs, the semi-implicit one at a fixed step may blow up (docs/physics.md,
    "Stability"), which a ramp of a second avoids.
    """
    import numpy as np

    t = np.arange(steps) * dt
    s = np.ones(steps) if ramp <= 0 else np.clip(t / ramp, 0.0, 1.0)
    s = s * s * (3.0 - 2.0 * s)
    return s[:, None] * np.asarray(velocity, dtype=np.float64)[None, :]


def _velocity(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected W1,W2 (two numbers), got {text!r}") from None
    if len(values) != 2 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected W1,W2 (two finite numbers), got {text!r}")
    return values


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` sub-command."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate a network and its arm, save the recording as .npz",
        description=(
            "Simulate a network (lmorph.network JSON) with its arm driven at constant joint "
            "velocities. The .npz holds time (rows,), lengths (rows, springs), positions "
            "(rows, masses, 2), effector (rows, 2), angles (rows, 2, radians) and omega "
            "(rows, 2, rad/s); row 0 is t = 0, row i the state after i steps (N steps give "
            "N + 1 rows). The integrator, substeps and dt are those of the [physics] table "
            "(docs/physics.md). An unstable run exits with code 2."
        ),
    )
    p.add_argument("network", type=Path, help="network JSON file")
    p.add_argument(
        "--steps", type=_positive_int, default=1000, help="number of steps (default 1000)"
    )
    p.add_argument(
        "--dt",
        type=_positive_float,
        default=_DEFAULT.dt,
        help=f"step in seconds (default {_DEFAULT.dt:g})",
    )
    p.add_argument(
        "--integrator",
        choices=("adaptive", "semi-implicit"),
        default=_DEFAULT.integrator,
        help=f"adaptive: as many substeps per step as the stability bound asks for; "
        f"semi-implicit: exactly --substeps (default {_DEFAULT.integrator})",
    )
    p.add_argument(
        "--substeps",
        type=_at_least_one,
        default=_DEFAULT.substeps,
        help=f"semi-implicit: substeps per step; adaptive: the fewest (default "
        f"{_DEFAULT.substeps})",
    )
    p.add_argument(
        "--max-substeps",
        type=_at_least_one,
        default=_DEFAULT.max_substeps,
        help=f"adaptive: the most substeps per step; more is an instability error (default "
        f"{_DEFAULT.max_substeps})",
    )
    p.add_argument(
        "--arm-velocity",
        type=_velocity,
        default=(0.0, 0.0),
        metavar="W1,W2",
        help="constant shoulder and elbow velocities, rad/s (default 0,0)",
    )
    p.add_argument(
        "--ramp",
        type=_non_negative_float,
        default=0.0,
        metavar="SECONDS",
        help="reach the velocities along a smooth ramp of this length (default 0: "
        "constant from the start; a second avoids the impulse of a sudden start)",
    )
    p.add_argument(
        "--arm",
        choices=("kinematic", "dynamic"),
        default="kinematic",
        help="arm model (default kinematic)",
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        help="output .npz (default: the network's name with .npz)",
    )
    from lmorph.commands.grow import add_force_arg

    add_force_arg(p)
    p.set_defaults(func=run)


def check_size(args: argparse.Namespace, network: Network) -> None:
    """Refuse a simulation over the limits of :mod:`lmorph.limits` before allocating it."""
    from lmorph import limits

    if args.dt > 1.0:  # as physics.dt of an experiment file
        raise SimulationError(f"--dt {args.dt:g}: must be <= 1 s, like physics.dt")
    if args.dt < limits.MIN_DT:
        raise SimulationError(
            f"--dt {args.dt:g}: shorter than lmorph.limits.MIN_DT = {limits.MIN_DT:g} s"
        )
    limits.check_count(args.substeps, limits.MAX_SUBSTEPS, "--substeps", "MAX_SUBSTEPS")
    if args.integrator == "adaptive" and args.max_substeps < args.substeps:
        raise SimulationError(
            f"--max-substeps {args.max_substeps}: must be >= --substeps {args.substeps} (the "
            "adaptive integrator's fewest substeps)"
        )
    limits.check_count(args.steps, limits.MAX_STEPS, "--steps", "MAX_STEPS")
    limits.check_count(
        args.steps * args.substeps,
        limits.MAX_TOTAL_SUBSTEPS,
        f"--steps {args.steps} x --substeps {args.substeps}: integration substeps",
        "MAX_TOTAL_SUBSTEPS",
    )
    # recorded rows: lengths, positions, effector, angles, omega, time; the velocity table
    row = network.n_springs + 2 * network.n_masses + 7
    limits.check_memory(
        8.0 * ((args.steps + 1) * row + 8 * args.steps),
        f"--steps {args.steps}: the recording ({args.steps + 1:,} rows of "
        f"{network.n_springs} spring lengths and {network.n_masses} positions)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    import numpy as np

    from lmorph.commands import warn_incomplete
    from lmorph.io.fileio import check_output_path, open_atomic
    from lmorph.network import Network
    from lmorph.physics import simulate

    if args.substeps < 1:
        raise SimulationError("--substeps must be >= 1")
    out = args.output if args.output is not None else args.network.with_suffix(".npz")
    flag = "-o" if args.output is not None else "the default output (-o)"
    check_output_path(out, flag, inputs=[args.network], force=args.force)
    warn_incomplete(args.network)
    network = Network.load(args.network)
    check_size(args, network)
    config = PhysicsConfig(
        dt=args.dt,
        integrator=args.integrator,
        substeps=args.substeps,
        max_substeps=args.max_substeps,
        arm=args.arm,
    )
    v_pre = velocity_table(args.arm_velocity, args.steps, args.dt, args.ramp)
    try:
        rec = simulate(network, args.steps, config=config, v_pre=v_pre, record_positions=True)
    except SimulationError as exc:
        if args.ramp == 0 and any(args.arm_velocity):
            raise SimulationError(f"{exc}; or start smoothly with --ramp 1") from None
        raise
    assert rec.positions is not None
    with open_atomic(out, "wb") as fh:
        np.savez(
            fh,
            time=rec.time,
            lengths=rec.lengths,
            positions=rec.positions,
            effector=rec.effector,
            angles=rec.angles,
            omega=rec.omega,
        )
    print(
        f"simulated {args.steps} steps ({args.steps * args.dt:g} s) of {network.n_masses} "
        f"masses and {network.n_springs} springs ({args.arm} arm, {args.integrator}, "
        f"{rec.substeps_total / max(args.steps, 1):.3g} substeps per step): {out} "
        f"({rec.rows} rows)"
    )
    return 0
