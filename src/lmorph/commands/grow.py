"""``lmorph grow FILE.toml [--seed S] [-o network.json] [--png network.png]``.

Derives the file's ``[lsystem]``, grows the final word with ``[arm]`` and ``[growth]`` (alone or
inside an experiment file) and prints a one-screen summary.
"""

from __future__ import annotations

import argparse
from typing import Any


def add_output_args(p: argparse.ArgumentParser) -> None:
    """``-o`` and ``--png``, shared by ``grow`` and ``random``."""
    p.add_argument("-o", "--output", metavar="network.json", default=None,
                   help="write the network (lmorph.network JSON)")
    p.add_argument("--png", metavar="network.png", default=None,
                   help="draw the network with the arm (PNG)")


def register(subparsers: Any) -> None:
    """Add the ``grow`` sub-command."""
    p = subparsers.add_parser(
        "grow",
        help="grow a mass-spring network from an L-system",
        description="Derive the [lsystem] table of FILE and grow its final word into a "
        "mass-spring network with the [arm] and [growth] tables (docs/growth.md).",
    )
    p.add_argument("file", metavar="FILE.toml", help="growth or experiment file")
    p.add_argument("--seed", type=int, default=None, metavar="S",
                   help="seed of derivation and growth (default: lsystem.seed, growth.seed)")
    add_output_args(p)
    p.set_defaults(func=run)


def emit(net: Any, args: argparse.Namespace) -> int:
    """Print the summary, write the JSON and the PNG as asked."""
    from lmorph.network_stats import format_stats, network_stats

    print(format_stats(network_stats(net)))
    if args.output:
        net.save(args.output)
        print(f"wrote {args.output}")
    if args.png:
        from lmorph.viz import plot_network

        plot_network(net, args.png)
        print(f"wrote {args.png}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Load, derive, grow, print."""
    from lmorph.growth import grow_file

    if args.seed is not None and args.seed < 0:
        from lmorph.errors import ConfigError

        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    return emit(grow_file(args.file, seed=args.seed), args)
