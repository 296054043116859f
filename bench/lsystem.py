"""L-system derivation speed: symbols per second and ns per produced symbol.

Run: ``python bench/lsystem.py`` (or ``make bench``). Each grammar is derived to roughly 10^6
produced symbols (the sum of the lengths of words 1..n, i.e. every module a step writes, counted
once), best of a few repeats, through the public :func:`lmorph.lsystem.derive`, which returns
every word as a tuple of modules; ``derive_text`` (the CLI's path) is timed too.
"""

from __future__ import annotations

import argparse
import time

from lmorph.lsystem import Grammar, derive, derive_text

CASES: dict[str, dict] = {
    "D0L (bracketed plant)": {
        "axiom": "F",
        "rules": ["F -> FF+[+F-F-F]-[-F+F+F]"],
        "iterations": 6,
    },
    "stochastic (3-way plant)": {
        "axiom": "F",
        "rules": ["F -> F[+F]F[-F]F : 0.33", "F -> F[+F]F : 0.33", "F -> F[-F]F : 0.34"],
        "iterations": 10,
    },
    "context-sensitive (2L, brackets)": {
        "axiom": "F1F1F1",
        "ignore": "+-F",
        "rules": [
            "0 < 0 > 0 -> 0",
            "0 < 0 > 1 -> 1[+F1F1]",
            "0 < 1 > 0 -> 1",
            "0 < 1 > 1 -> 1",
            "1 < 0 > 0 -> 0",
            "1 < 0 > 1 -> 1F1",
            "1 < 1 > 0 -> 0",
            "1 < 1 > 1 -> 0",
            "+ -> -",
            "- -> +",
        ],
        "iterations": 44,
    },
    "parametric (guards, arithmetic)": {
        "axiom": "A(1,0.1)",
        "rules": [
            "A(l,w) : l > 0.001 -> F(l,w)[+(30)A(l*0.8,w*0.7)][-(30)A(l*0.7,w*0.7)]",
            "F(l,w) -> F(l*1.05,w+0.01)",
        ],
        "iterations": 16,
    },
}


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(
        f"{'grammar':34} {'engine':>10} {'steps':>5} {'produced':>10} "
        f"{'Msym/s':>8} {'ns/sym':>8} {'ns/sym text':>11}"
    )
    for name, table in CASES.items():
        g = Grammar.from_table({"max_symbols": 50_000_000, "seed": 7, **table})
        words = derive(g)
        produced = sum(len(w) for w in words[1:])
        t = _best(lambda g=g: derive(g), args.repeats)
        tt = _best(lambda g=g: derive_text(g), args.repeats)
        print(
            f"{name:34} {g._engine.kind:>10} {g.iterations:5d} {produced:10,d} "
            f"{produced / t / 1e6:8.2f} {t / produced * 1e9:8.1f} {tt / produced * 1e9:11.1f}"
        )


if __name__ == "__main__":
    main()
