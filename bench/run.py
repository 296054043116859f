"""Time the whole default run (`lmorph run`, the paper's experiment): cold and warm, per phase.

    .venv/bin/python bench/run.py [--json]

Cold: a fresh process with Numba's on-disk cache emptied for lmorph (first compile). Warm: a fresh
process with the cache filled (what a researcher sees from the second run on). Each is a separate
`lmorph run` process, so the time includes Python start-up and imports; the per-phase shares come
from the run's own meta.json. Goals (issue 6): warm under 10 s with the animation, under 3 s
without.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LMORPH = Path(sys.executable).with_name("lmorph")


def clear_numba_cache() -> int:
    """Remove lmorph's Numba cache files (next to the sources, in __pycache__); returns how many."""
    n = 0
    for pattern in ("*.nbi", "*.nbc"):
        for f in (ROOT / "src" / "lmorph").rglob(pattern):
            f.unlink()
            n += 1
    return n


def one_run(out: Path, animation: bool) -> dict:
    args = [str(LMORPH), "run", "-o", str(out)] + ([] if animation else ["--no-animation"])
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    phases = json.loads((out / "meta.json").read_text())["timings_s"]
    return {"wall_s": wall, "phases_s": phases}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the table as JSON")
    ap.add_argument("--repeat", type=int, default=3, help="warm runs per variant (best is kept)")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        clear_numba_cache()
        rows.append({"run": "cold, with animation", **one_run(out, True)})
        for animation in (True, False):
            best = min(
                (one_run(out, animation) for _ in range(args.repeat)), key=lambda r: r["wall_s"]
            )
            label = "warm, with animation" if animation else "warm, no animation"
            rows.append({"run": label, **best})
        shutil.rmtree(out, ignore_errors=True)
    if args.json:
        print(json.dumps({"rows": rows}, indent=1))
        return
    names = list(rows[0]["phases_s"])
    head = f"{'run':22s} {'wall s':>7s} " + " ".join(f"{n[:13]:>13s}" for n in names)
    print(head)
    print("-" * len(head))
    for r in rows:
        total = sum(r["phases_s"].values())
        cells = " ".join(
            f"{r['phases_s'].get(n, 0.0):6.2f} ({r['phases_s'].get(n, 0.0) / total:4.0%})"
            if n in r["phases_s"]
            else f"{'-':>13s}"
            for n in names
        )
        print(f"{r['run']:22s} {r['wall_s']:7.2f} {cells}")
    print(
        "\nwall s = the whole `lmorph run` process (start-up, imports, compile or cache load, "
        "run, outputs)."
    )


if __name__ == "__main__":
    main()
