"""``lmorph random FILE.toml --kind delaunay|uniform [--like network.json] [--seed S] ...``.

A random baseline network on the arm of FILE, with its spring ranges and region
(see :mod:`lmorph.baselines`).
"""

from __future__ import annotations

import argparse
from typing import Any

from lmorph.commands.grow import add_output_args, emit, load_tables


def register(subparsers: Any) -> None:
    """Add the ``random`` sub-command."""
    p = subparsers.add_parser(
        "random",
        help="make a random baseline network (Delaunay or uniform)",
        description="Make a random network on the arm of FILE's [arm] table, with the spring "
        "ranges and region of its [growth] table, optionally matching the numbers of masses and "
        "springs of another network.",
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
        help="total masses, inputs and anchors included",
    )
    p.add_argument("--springs", type=int, default=None, metavar="S", help="number of springs")
    p.add_argument(
        "--seed", type=int, default=None, metavar="S", help="seed (default: growth.seed)"
    )
    add_output_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load the tables, make the network, print."""
    from lmorph.baselines import random_network
    from lmorph.network import Network

    (_, arm, growth), seed = load_tables(args.file, args.seed)
    from lmorph.commands import warn_incomplete

    if args.like:
        warn_incomplete(args.like)
    like = Network.load(args.like) if args.like else None
    seed = growth.seed if seed is None else seed
    net = random_network(
        args.kind, arm, growth, seed, n_masses=args.masses, n_springs=args.springs, like=like
    )
    return emit(net, args)
