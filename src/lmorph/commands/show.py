"""``lmorph show network.json [--png out.png] [--force]``: a network file's statistics, and
the figure."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``show`` sub-command."""
    p = subparsers.add_parser(
        "show",
        help="print a network's statistics (and draw it)",
        description="Load an lmorph.network JSON file, print its statistics and optionally "
        "draw it with the arm.",
    )
    p.add_argument("network", metavar="network.json")
    p.add_argument("--png", metavar="out.png", default=None, help="draw the network (PNG)")
    p.add_argument(
        "--color-by",
        choices=("k1", "k3", "d1", "d3", "none"),
        default="k1",
        help="what shades the springs (default k1)",
    )
    p.add_argument("--json", action="store_true", help="print the statistics as JSON")
    from lmorph.commands.grow import add_force_arg

    add_force_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load, print, draw."""
    import json

    from lmorph.commands import warn_incomplete
    from lmorph.commands.grow import check_outputs
    from lmorph.network import Network
    from lmorph.network_stats import format_stats, network_stats

    check_outputs(args, args.network)
    warn_incomplete(args.network)
    net = Network.load(args.network)
    stats = network_stats(net)
    print(json.dumps(stats, indent=1) if args.json else format_stats(stats))
    if args.png is not None:
        from lmorph.commands.grow import write_png

        write_png(net, args.png, color_by=args.color_by)
        print(f"wrote {args.png}")
    return 0
