"""``lmorph grow FILE.toml [--seed S] [-o network.json] [--png network.png] [--force]``.

Derives the file's ``[lsystem]``, grows the final word with ``[arm]`` and ``[growth]`` (alone or
inside an experiment file) and prints a one-screen summary.
"""

from __future__ import annotations

import argparse
from typing import Any

from lmorph.errors import OutputError
from lmorph.io.fileio import check_output_path, output_path


def add_force_arg(p: argparse.ArgumentParser) -> None:
    """``--force``, shared by every command that writes a single file."""
    p.add_argument(
        "--force",
        action="store_true",
        help="overwrite an existing output file (never one of the command's inputs)",
    )


def check_outputs(args: argparse.Namespace, *inputs: str | None) -> None:
    """Refuse ``-o`` and ``--png`` before any work: an input of the command, an existing file
    without ``--force``, a ``--png`` whose name does not end in ``.png``; two outputs that are
    the same file."""
    output = getattr(args, "output", None)
    png = getattr(args, "png", None)
    if output is not None:
        check_output_path(output, "-o", inputs=inputs, force=args.force)
    if png is not None:
        check_output_path(png, "--png", inputs=inputs, force=args.force, suffixes=(".png",))
        if output is not None and output_path(output).resolve() == output_path(png).resolve():
            raise OutputError(f"-o and --png name the same file {png}: name two files")


def add_output_args(p: argparse.ArgumentParser) -> None:
    """``-o``, ``--png`` and ``--force``, shared by ``grow`` and ``random``."""
    p.add_argument(
        "-o",
        "--output",
        metavar="network.json",
        default=None,
        help="write the network (lmorph.network JSON)",
    )
    p.add_argument(
        "--png", metavar="network.png", default=None, help="draw the network with the arm (PNG)"
    )
    add_force_arg(p)


def register(subparsers: Any) -> None:
    """Add the ``grow`` sub-command."""
    p = subparsers.add_parser(
        "grow",
        help="grow a mass-spring network from an L-system",
        description="Derive the [lsystem] table of FILE and grow its final word into a "
        "mass-spring network with the [arm] and [growth] tables (docs/growth.md).",
    )
    p.add_argument("file", metavar="FILE.toml", help="growth or experiment file")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        metavar="S",
        help="seed of derivation and growth (default: lsystem.seed, growth.seed)",
    )
    add_output_args(p)
    p.set_defaults(func=run)


def emit(net: Any, args: argparse.Namespace) -> int:
    """Print the summary, write the JSON and the PNG as asked."""
    from lmorph.network_stats import format_stats, network_stats

    print(format_stats(network_stats(net)))
    if args.output is not None:
        net.save(output_path(args.output, "-o"))
        print(f"wrote {args.output}")
    if args.png is not None:
        write_png(net, args.png)
        print(f"wrote {args.png}")
    return 0


def write_png(net: Any, path: str, **kw: Any) -> None:
    """Draw ``net`` with its arm into the PNG ``path`` (atomically, OutputError if it cannot)."""
    from lmorph.viz import plot_network

    plot_network(net, output_path(path, "--png"), **kw)


EXPERIMENT_KEYS = frozenset(
    {"seed", "physics", "trajectory", "learning", "exploitation", "perturbation"}
)


def load_tables(path: str, seed: int | None) -> tuple[Any, int | None]:
    """The growth tables of FILE and the seed to grow with.

    A file with experiment-only keys (``seed``, ``[physics]``, ``[learning]``, ...) is an
    experiment: its ``[lsystem]``, ``[arm]`` and ``[growth]`` are read over the embedded default
    like ``lmorph run`` does, and its ``seed`` is the default seed, so ``lmorph grow
    EXPERIMENT.toml`` grows the network ``lmorph run EXPERIMENT.toml`` would. Other tables are
    not looked at.
    """
    from lmorph.commands import warn_incomplete
    from lmorph.config import default_table, merge
    from lmorph.errors import ConfigError
    from lmorph.growth import parse_growth_tables
    from lmorph.io.tomlio import check_file_kind, load_toml
    from lmorph.seeds import MAX_SEED

    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"--seed must be >= 0 and <= 2**63 - 1, got {seed}")
    warn_incomplete(path)
    table = load_toml(path)
    check_file_kind(table, path, "experiment file", "growth or experiment file")
    if not EXPERIMENT_KEYS & set(table):
        return parse_growth_tables(table, path), seed
    grown = {k: v for k, v in table.items() if k in ("lsystem", "arm", "growth")}
    raw = merge(default_table(), grown)
    if seed is None:
        seed = table.get("seed", raw["seed"])
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise ConfigError(f"{path}: seed: must be an integer >= 0, got {seed!r}")
    return parse_growth_tables(raw, path), seed


def run(args: argparse.Namespace) -> int:
    """Load, derive, grow, print."""
    from lmorph.growth import grow_file

    check_outputs(args, args.file)
    tables, seed = load_tables(args.file, args.seed)
    return emit(grow_file(tables, seed=seed, source=args.file), args)
