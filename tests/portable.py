"""``make test-portable``: the suite on other CPU targets and under load (docs/architecture.md,
"Tests"). CI calls only ``make test``; this is for checking the tolerance policy.

Three variants, one pytest run each:

- ``generic``: ``NUMBA_CPU_NAME=generic OPENBLAS_CORETYPE=Prescott``: Numba compiles for a
  generic x86-64 (SSE2, no AVX, no FMA) and OpenBLAS takes its Prescott kernels;
- ``haswell``: ``NUMBA_CPU_NAME=haswell OPENBLAS_CORETYPE=Haswell``: AVX2 and FMA;
- ``load``: this machine's own targets with every core kept busy by a ``while True: pass``
  process (started here, and always ended here, whatever happens to the run).

Each CPU variant compiles into its own Numba cache (``NUMBA_CACHE_DIR=.numba-portable/NAME``), so
that code compiled for one CPU is never loaded for another and the default cache (``__pycache__``)
is left alone.

Usage: ``python tests/portable.py [--only NAME ...] [PYTEST ARGS ...]``, e.g.
``python tests/portable.py --only generic tests/test_physics.py``; exit code 0 when every
variant passed.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / ".numba-portable"

#: name -> (environment added, cores kept busy)
VARIANTS: dict[str, tuple[dict[str, str], bool]] = {
    "generic": ({"NUMBA_CPU_NAME": "generic", "OPENBLAS_CORETYPE": "Prescott"}, False),
    "haswell": ({"NUMBA_CPU_NAME": "haswell", "OPENBLAS_CORETYPE": "Haswell"}, False),
    "load": ({}, True),
}


def variant_env(name: str, base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a variant's pytest run (``base``: default ``os.environ``)."""
    added, _ = VARIANTS[name]
    env = dict(os.environ if base is None else base)
    env.update(added)
    if "NUMBA_CPU_NAME" in added:
        env["NUMBA_CACHE_DIR"] = str(CACHE / name)
    return env


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


@contextlib.contextmanager
def busy(n: int) -> Iterator[list[subprocess.Popen]]:
    """``n`` processes spinning in ``while True: pass`` while the block runs; killed (and
    waited for) when it ends, also on an exception or Ctrl-C."""
    procs: list[subprocess.Popen] = []
    try:
        for _ in range(n):
            procs.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()


def _check_targets(env: dict[str, str]) -> str:
    """What the variant's libraries report: Numba's CPU and OpenBLAS's kernels."""
    code = (
        "import numba, numpy, threadpoolctl;"
        "from numba.core import config;"
        "cores = {i.get('architecture') for i in threadpoolctl.threadpool_info()"
        " if i['internal_api'] == 'openblas'};"
        "print('numba', config.CPU_NAME or 'host', 'openblas', ','.join(sorted(map(str, cores))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def run(name: str, pytest_args: list[str]) -> tuple[int, float]:
    """One variant's pytest run: (exit code, wall seconds)."""
    env = variant_env(name)
    _, load = VARIANTS[name]
    print(f"== {name}: {_check_targets(env)}{', all cores busy' if load else ''}", flush=True)
    t0 = time.perf_counter()
    with busy(cores() if load else 0):
        rc = subprocess.call([sys.executable, "-m", "pytest", *pytest_args], env=env, cwd=ROOT)
    return rc, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", action="append", choices=sorted(VARIANTS), default=None)
    args, pytest_args = parser.parse_known_args(argv)
    results = {}
    for name in args.only or list(VARIANTS):
        results[name] = run(name, pytest_args or ["-q"])
    for name, (rc, seconds) in results.items():
        print(f"{name:8} {'passed' if rc == 0 else f'FAILED (exit {rc})'} in {seconds:.0f} s")
    return 0 if all(rc == 0 for rc, _ in results.values()) else 1


if __name__ == "__main__":
    # SIGTERM ends the run like Ctrl-C, so that the busy processes are ended too
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    sys.exit(main())
