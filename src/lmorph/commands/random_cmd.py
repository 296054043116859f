"""``lmorph random FILE.toml --kind delaunay|uniform [--like network.json] [--seed S] ...``.

A random baseline network on the arm of FILE, with its spring ranges and region
(see :mod:`lmorph.baselines`); ``--fixed extremes`` makes Hauser et al.'s armless networks
(``lmorph random FILE --kind delaunay --fixed extremes --masses 30 --box 0,0,10,10
--min-distance 0 --spring-range k1=10,100``).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from lmorph.commands.grow import add_output_args, check_outputs, emit, load_tables


def register(subparsers: Any) -> None:
    """Add the ``random`` sub-command."""
    p = subparsers.add_parser(
        "random",
        help="make a random baseline network (Delaunay or uniform)",
        description="Make a random network on the arm of FILE's [arm] table, with the spring "
        "ranges and region of its [growth] table, optionally matching the numbers of masses and "
        "springs of another network; or, with --fixed extremes, Hauser et al.'s network without "
        "an arm (the leftmost and rightmost masses fixed).",
    )
    p.add_argument("file", metavar="FILE.toml", help="growth or experiment file")
    p.add_argument("--kind", choices=("delaunay", "uniform"), required=True)
    p.add_argument(
        "--like",
        metavar="network.json",
        default=None,
        help="match this network's numbers of masses and springs",
    )
    p.add_argument(
        "--masses",
        type=int,
        default=None,
        metavar="N",
        help="total masses, inputs and anchors included (--fixed extremes: default 30)",
    )
    p.add_argument("--springs", type=int, default=None, metavar="S", help="number of springs")
    p.add_argument(
        "--seed", type=int, default=None, metavar="S", help="seed (default: growth.seed)"
    )
    p.add_argument(
        "--fixed",
        choices=("arm", "extremes"),
        default="arm",
        help="'arm': on FILE's arm, its inputs and anchors first (default); 'extremes': no arm, "
        "the leftmost and rightmost masses fixed (Hauser et al.)",
    )
    p.add_argument(
        "--box",
        metavar="X0,Y0,X1,Y1",
        default=None,
        help="place the free masses in this box (default: --like's bounding box, the growth "
        "region, or 0,0,10,10 with --fixed extremes)",
    )
    p.add_argument(
        "--min-distance",
        type=float,
        default=None,
        metavar="D",
        help="least distance between masses (default: growth.constraints.min_mass_distance)",
    )
    p.add_argument(
        "--spring-range",
        action="append",
        default=[],
        metavar="NAME=LO,HI",
        help="a spring-parameter range over FILE's [growth.springs] (k1, k3, d1, d3; "
        "repeatable), e.g. --spring-range k1=10,100",
    )
    add_output_args(p)
    p.set_defaults(func=run)


def _numbers(text: str, count: int, what: str) -> list[float]:
    from lmorph.errors import ConfigError

    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != count or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"{what}: expected {count} comma-separated finite numbers, got {text!r}")
    return vals


def run(args: argparse.Namespace) -> int:
    """Load the tables, make the network, print."""
    from pydantic import ValidationError

    from lmorph.baselines import random_network
    from lmorph.errors import ConfigError
    from lmorph.growth.config import BoxRegion, SpringRanges
    from lmorph.network import Network

    check_outputs(args, args.file, args.like)
    (_, arm, growth), seed = load_tables(args.file, args.seed)
    from lmorph.commands import warn_incomplete

    if args.like:
        warn_incomplete(args.like)
    like = Network.load(args.like) if args.like else None
    seed = growth.seed if seed is None else seed
    region = None
    if args.box is not None:
        x0, y0, x1, y1 = _numbers(args.box, 4, "--box")
        try:
            region = BoxRegion(shape="box", min=(x0, y0), max=(x1, y1))
        except ValidationError:
            raise ConfigError(f"--box: needs x0 < x1 and y0 < y1, got {args.box!r}") from None
    if args.min_distance is not None and not (
        math.isfinite(args.min_distance) and args.min_distance >= 0
    ):
        raise ConfigError(f"--min-distance: must be finite and >= 0, got {args.min_distance}")
    if args.spring_range:
        ranges = growth.springs.model_dump()
        for item in args.spring_range:
            name, _, value = item.partition("=")
            if name not in SpringRanges.FIELDS:
                raise ConfigError(
                    f"--spring-range: unknown parameter {name!r} (one of "
                    f"{', '.join(SpringRanges.FIELDS)})"
                )
            ranges[name] = _numbers(value, 2, f"--spring-range {name}")
        try:
            springs = SpringRanges.model_validate(ranges)
        except ValidationError as exc:
            first = exc.errors(include_url=False)[0]
            msg = str(first["msg"]).removeprefix("Value error, ")
            raise ConfigError(f"--spring-range: {msg}") from None
        growth = growth.model_copy(update={"springs": springs})
    if args.fixed == "extremes" and like is not None:
        raise ConfigError("--like: not with --fixed extremes (no arm to match a network on)")
    net = random_network(
        args.kind,
        arm,
        growth,
        seed,
        n_masses=args.masses,
        n_springs=args.springs,
        like=like,
        region=region,
        fixed=args.fixed,
        min_distance=args.min_distance,
    )
    return emit(net, args)
