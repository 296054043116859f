"""Bad input over every command and file kind: exit 2, a short message naming the file or the
option, no traceback, within a bounded time, nothing outside the named output changed.

The table below started from the 346 inputs of issue 12 (its 14 tracebacks, 9 hangs, 11 silently
accepted, 21 misleading and 3 data losses among them); each case runs ``lmorph`` in this process
(``lmorph.cli.main``) in a fresh folder holding the inputs, under a SIGALRM deadline. Two
hypothesis tests mutate network files and experiment tables at random: either they load, or
they fail with an LmorphError (never another exception).

:data:`ROUND_TWO` adds the classes of issue 25: single-file outputs onto inputs and onto existing
files, special files (a FIFO, ``/dev/zero``, a folder) wherever a file is read, damaged run
folders of ``study`` and ``evolve``, files of the wrong kind, and the silent acceptances and
misleading messages it found. Each case checks exit code 2, a message naming the path, key or
flag, no traceback, and that no input changed (hashes before and after).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import signal
import stat
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lmorph import limits
from lmorph.cli import main
from lmorph.config import build_experiment
from lmorph.errors import LmorphError
from lmorph.network import Network

ROOT = Path(__file__).resolve().parents[1]
GROWTH = (ROOT / "examples" / "paper" / "growth.toml").read_text()
SMALL = (ROOT / "tests" / "data" / "small_experiment.toml").read_text()
DEADLINE_S = 120  # a case that runs longer is a hang (cases take < 2 s; generous under load)


def _network() -> dict:
    from lmorph.growth import grow_file, load_growth_file

    return grow_file(load_growth_file(ROOT / "examples" / "paper" / "growth.toml")).to_json()


NET = _network()


def net(change) -> str:
    """The paper's grown network as JSON text, changed by ``change(doc)``."""
    doc = copy.deepcopy(NET)
    change(doc)
    return json.dumps(doc)


def _set(path: str, value):
    def change(doc):
        node = doc
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        node[int(last) if last.isdigit() else last] = value

    return change


def _coincide(doc):
    doc["masses"][6]["x"], doc["masses"][6]["y"] = doc["masses"][5]["x"], doc["masses"][5]["y"]


#: A file entry that is made as a named pipe (FIFO), not written.
FIFO = object()

CIRCLE_CSV = "x,y\n" + "".join(
    f"{4 * c:.6f},{15 + 4 * s:.6f}\n" for c, s in [(1, 0), (0, 1), (-1, 0), (0, -1)]
)

# id, argv, files {name: text or bytes}, what the message must name
CASES: list[tuple[str, list[str], dict, str]] = [
    # ---------------------------------------------------------------- derive
    ("derive-empty", ["derive", "g.toml"], {"g.toml": ""}, "g.toml"),
    ("derive-not-utf8", ["derive", "g.toml"], {"g.toml": b"\xff\xfe[lsystem]"}, "not UTF-8"),
    ("derive-bad-toml", ["derive", "g.toml"], {"g.toml": "[lsystem\n"}, "invalid TOML"),
    ("derive-folder", ["derive", "."], {}, "is a folder"),
    ("derive-missing", ["derive", "nope.toml"], {}, "nope.toml: no such file"),
    (
        "derive-iterations-1e9",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A'\niterations=1000000000\nrules=['A -> A']\n"},
        "lsystem.iterations",
    ),
    (
        "derive-iterations-string",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A'\niterations='3'\nrules=['A -> A']\n"},
        "lsystem.iterations",
    ),
    (
        "derive-rules-not-list",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A'\niterations=3\nrules=5\n"},
        "lsystem.rules",
    ),
    (
        "derive-unbalanced",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A'\niterations=3\nrules=['A -> A(']\n"},
        "lsystem.rules[0]",
    ),
    (
        "derive-d0l-too-long",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A'\niterations=60\nrules=['A -> AA']\n"},
        "lsystem.max_symbols",
    ),
    (
        "derive-guarded-bomb",
        ["derive", "g.toml"],
        {
            "g.toml": "[lsystem]\naxiom='A(1)'\niterations=40\n"
            "rules=['A(x) : x > 0 -> A(x+1) A(x+1)']\n"
        },
        "lsystem.iterations",
    ),
    (
        "derive-stable-forever",
        ["derive", "g.toml"],
        {
            "g.toml": "[lsystem]\naxiom='A(1) A(1) A(1) A(1) A(1)'\niterations=90000\n"
            "rules=['A(x) : x > 0 -> A(x)']\n"
        },
        "lsystem.iterations",
    ),
    (
        "derive-division-by-zero",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A(1)'\niterations=2\nrules=['A(x) -> A(1/(x-x))']\n"},
        "division by zero",
    ),
    (
        "derive-unknown-key",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A'\niterations=1\nrules=['A -> A']\nrulez=1\n"},
        "lsystem.rulez: unknown key",
    ),
    ("derive-n-too-many", ["derive", "g.toml", "-n", "200000"], {"g.toml": GROWTH}, "iterations"),
    ("derive-n-negative", ["derive", "g.toml", "-n", "-3"], {"g.toml": GROWTH}, "iterations"),
    ("derive-seed-negative", ["derive", "g.toml", "--seed", "-1"], {"g.toml": GROWTH}, "seed"),
    ("derive-n-not-int", ["derive", "g.toml", "-n", "1e9"], {"g.toml": GROWTH}, "-n"),
    # ---------------------------------------------------------------- grow
    ("grow-o-empty", ["grow", "g.toml", "-o", ""], {"g.toml": GROWTH}, "-o"),
    ("grow-o-folder", ["grow", "g.toml", "-o", "sub"], {"g.toml": GROWTH, "sub/keep": "x"}, "sub"),
    (
        "grow-o-missing-folder",
        ["grow", "g.toml", "-o", "nope/net.json"],
        {"g.toml": GROWTH},
        "nope/net.json",
    ),
    (
        "grow-png-unwritable",
        ["grow", "g.toml", "--png", "/sys/x.png"],
        {"g.toml": GROWTH},
        "/sys/x.png",
    ),
    (
        "grow-no-growth",
        ["grow", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A'\niterations=1\nrules=[]\n"},
        "[growth]",
    ),
    (
        "grow-unmapped",
        ["grow", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A'\niterations=2\nrules=['A->AB']\n[growth]\n"},
        "growth.symbols",
    ),
    ("grow-seed-negative", ["grow", "g.toml", "--seed", "-2"], {"g.toml": GROWTH}, "--seed"),
    (
        "grow-symbol-not-in-grammar",
        ["grow", "g.toml"],
        {"g.toml": GROWTH + "\n[growth.symbols.z]\nop = 'noop'\n"},
        "growth.symbols.z",
    ),
    (
        "grow-region-excludes-inputs",
        ["grow", "g.toml"],
        {"g.toml": GROWTH.replace("radius = 25.0", "radius = 1.0")},
        "growth.constraints.region",
    ),
    # ---------------------------------------------------------------- random
    (
        "random-1e6",
        ["random", "g.toml", "--kind", "delaunay", "--masses", "1000000"],
        {"g.toml": GROWTH},
        "MAX_RANDOM_MASSES",
    ),
    (
        "random-no-room",
        ["random", "g.toml", "--kind", "uniform", "--masses", "10000"],
        {"g.toml": GROWTH},
        "min_mass_distance",
    ),
    (
        "random-too-few",
        ["random", "g.toml", "--kind", "uniform", "--masses", "3"],
        {"g.toml": GROWTH},
        "n_masses",
    ),
    (
        "random-springs-negative",
        ["random", "g.toml", "--kind", "delaunay", "--springs", "-1"],
        {"g.toml": GROWTH},
        "n_springs",
    ),
    (
        "random-springs-too-many",
        ["random", "g.toml", "--kind", "uniform", "--springs", "100000"],
        {"g.toml": GROWTH},
        "n_springs",
    ),
    (
        "random-like-missing",
        ["random", "g.toml", "--kind", "delaunay", "--like", "nope.json"],
        {"g.toml": GROWTH},
        "nope.json",
    ),
    (
        "random-like-bad",
        ["random", "g.toml", "--kind", "delaunay", "--like", "n.json"],
        {"g.toml": GROWTH, "n.json": "[]"},
        "n.json",
    ),
    ("random-kind-bad", ["random", "g.toml", "--kind", "grid"], {"g.toml": GROWTH}, "--kind"),
    # ---------------------------------------------------------------- show (network files)
    ("show-empty", ["show", "n.json"], {"n.json": ""}, "n.json: invalid JSON"),
    ("show-array", ["show", "n.json"], {"n.json": "[1, 2]"}, "n.json: not a network"),
    ("show-null", ["show", "n.json"], {"n.json": "null"}, "n.json: not a network"),
    (
        "show-no-masses-key",
        ["show", "n.json"],
        {"n.json": net(lambda d: d.pop("masses"))},
        "masses",
    ),
    (
        "show-empty-network",
        ["show", "n.json"],
        {"n.json": net(lambda d: d.update(masses=[], springs=[]))},
        "no masses",
    ),
    ("show-coincident", ["show", "n.json"], {"n.json": net(_coincide)}, "same position"),
    (
        "show-duplicate-spring",
        ["show", "n.json"],
        {"n.json": net(lambda d: d["springs"].append(dict(d["springs"][0])))},
        "duplicate spring",
    ),
    (
        "show-reversed-duplicate",
        ["show", "n.json"],
        {
            "n.json": net(
                lambda d: d["springs"].append(
                    {**d["springs"][0], "a": d["springs"][0]["b"], "b": d["springs"][0]["a"]}
                )
            )
        },
        "duplicate spring",
    ),
    (
        "show-input-off-segment",
        ["show", "n.json"],
        {"n.json": net(_set("masses.0.at", 5))},
        "masses[0].at",
    ),
    ("show-input-moved", ["show", "n.json"], {"n.json": net(_set("masses.0.x", 3.0))}, "masses[0]"),
    (
        "show-k1-string",
        ["show", "n.json"],
        {"n.json": net(_set("springs.0.k1", "5"))},
        "springs[0].k1",
    ),
    (
        "show-k1-negative",
        ["show", "n.json"],
        {"n.json": net(_set("springs.0.k1", -1))},
        "springs[0].k1",
    ),
    (
        "show-x-nan",
        ["show", "n.json"],
        {"n.json": net(_set("masses.5.x", float("nan")))},
        "masses[5].x",
    ),
    (
        "show-id-float",
        ["show", "n.json"],
        {"n.json": net(_set("masses.5.id", 5.0))},
        "masses[5].id",
    ),
    (
        "show-id-huge",
        ["show", "n.json"],
        {"n.json": net(_set("masses.5.id", 10**30))},
        "masses[5].id",
    ),
    (
        "show-kind-bool",
        ["show", "n.json"],
        {"n.json": net(_set("masses.5.m", True))},
        "masses[5].m",
    ),
    ("show-deep", ["show", "n.json"], {"n.json": "[" * 100_000 + "]" * 100_000}, "n.json"),
    (
        "show-unknown-key",
        ["show", "n.json"],
        {"n.json": net(_set("springs.0.k2", 1.0))},
        "springs[0].k2: unknown key",
    ),
    (
        "show-missing-id",
        ["show", "n.json"],
        {"n.json": net(_set("springs.0.b", 999))},
        "springs[0].b",
    ),
    (
        "show-self-spring",
        ["show", "n.json"],
        {"n.json": net(_set("springs.0.b", NET["springs"][0]["a"]))},
        "springs[0]",
    ),
    (
        "show-arm-number",
        ["show", "n.json"],
        {"n.json": net(_set("arm", 5))},
        "arm: must be a table",
    ),
    ("show-input-no-arm", ["show", "n.json"], {"n.json": net(lambda d: d.pop("arm"))}, "masses[0]"),
    ("show-format", ["show", "n.json"], {"n.json": net(_set("format", "other"))}, "format"),
    ("show-version", ["show", "n.json"], {"n.json": net(_set("version", 2))}, "version"),
    ("show-folder", ["show", "."], {}, "is a folder"),
    (
        "show-png-folder",
        ["show", "n.json", "--png", "sub"],
        {"n.json": json.dumps(NET), "sub/x": ""},
        "sub",
    ),
    # ---------------------------------------------------------------- simulate
    (
        "simulate-substeps-1e9",
        ["simulate", "n.json", "--substeps", "1000000000"],
        {"n.json": json.dumps(NET)},
        "--substeps",
    ),
    (
        "simulate-substeps-0",
        ["simulate", "n.json", "--substeps", "0"],
        {"n.json": json.dumps(NET)},
        "--substeps",
    ),
    (
        "simulate-steps-1e12",
        ["simulate", "n.json", "--steps", "1000000000000"],
        {"n.json": json.dumps(NET)},
        "--steps",
    ),
    (
        "simulate-steps-memory",
        ["simulate", "n.json", "--steps", "10000000"],
        {"n.json": json.dumps(NET)},
        "--steps",
    ),
    (
        "simulate-steps-float",
        ["simulate", "n.json", "--steps", "1e12"],
        {"n.json": json.dumps(NET)},
        "--steps",
    ),
    ("simulate-dt-zero", ["simulate", "n.json", "--dt", "0"], {"n.json": json.dumps(NET)}, "--dt"),
    (
        "simulate-dt-huge",
        ["simulate", "n.json", "--dt", "1e300"],
        {"n.json": json.dumps(NET)},
        "--dt",
    ),
    (
        "simulate-velocity-nan",
        ["simulate", "n.json", "--arm-velocity", "nan,0"],
        {"n.json": json.dumps(NET)},
        "--arm-velocity",
    ),
    (
        "simulate-o-missing-folder",
        ["simulate", "n.json", "-o", "nope/x.npz"],
        {"n.json": json.dumps(NET)},
        "nope/x.npz",
    ),
    (
        "simulate-o-folder",
        ["simulate", "n.json", "-o", "sub"],
        {"n.json": json.dumps(NET), "sub/x": ""},
        "sub",
    ),
    (
        "simulate-bad-network",
        ["simulate", "n.json"],
        {"n.json": net(_set("masses.0.at", 5))},
        "masses[0].at",
    ),
    (
        "simulate-max-memory-bad",
        ["--max-memory", "lots", "simulate", "n.json"],
        {"n.json": json.dumps(NET)},
        "--max-memory",
    ),
    # ---------------------------------------------------------------- run (experiment files)
    (
        "run-o-user-folder",
        ["run", "e.toml", "-o", "thesis"],
        {
            "e.toml": SMALL,
            "thesis/figures/thesis_fig1.png": b"\x89PNG mine",
            "thesis/metrics.json": '{"mine": 1}',
        },
        "thesis",
    ),
    ("run-o-empty", ["run", "e.toml", "-o", ""], {"e.toml": SMALL}, "-o RUN_DIR"),
    ("run-o-file", ["run", "e.toml", "-o", "f.txt"], {"e.toml": SMALL, "f.txt": "mine"}, "f.txt"),
    (
        "run-csv-missing",
        ["run", "e.toml", "-o", "out"],
        {"e.toml": SMALL + "[trajectory]\nkind='csv'\nfile='nope.csv'\n"},
        "nope.csv",
    ),
    (
        "run-csv-not-utf8",
        ["run", "e.toml", "-o", "out"],
        {"e.toml": SMALL + "[trajectory]\nkind='csv'\nfile='t.csv'\n", "t.csv": b"\xff\xfe1,2\n"},
        "t.csv",
    ),
    (
        "run-csv-ragged",
        ["run", "e.toml", "-o", "out"],
        {
            "e.toml": SMALL + "[trajectory]\nkind='csv'\nfile='t.csv'\n",
            "t.csv": CIRCLE_CSV + "1,2,3\n",
        },
        "t.csv: row 6",
    ),
    (
        "run-csv-text",
        ["run", "e.toml", "-o", "out"],
        {
            "e.toml": SMALL + "[trajectory]\nkind='csv'\nfile='t.csv'\n",
            "t.csv": CIRCLE_CSV.replace("0.000000", "zero", 1),
        },
        "not a number",
    ),
    (
        "run-free-cycles-1e9",
        ["run", "e.toml", "-o", "out", "--set", "exploitation.free_cycles=1e9"],
        {"e.toml": SMALL},
        "free_cycles",
    ),
    (
        "run-dt-1e-9",
        ["run", "e.toml", "-o", "out", "--set", "physics.dt=1e-9"],
        {"e.toml": SMALL},
        "physics.dt",
    ),
    (
        "run-cycles-1e5",
        ["run", "e.toml", "-o", "out", "--set", "learning.cycles=1e5"],
        {"e.toml": SMALL},
        "learning.cycles",
    ),
    (
        "run-substeps-1e9",
        ["run", "e.toml", "-o", "out", "--set", "physics.substeps=1000000000"],
        {"e.toml": SMALL},
        "physics.substeps",
    ),
    (
        "run-memory",
        ["run", "e.toml", "-o", "out", "--no-animation", "--set", "exploitation.free_cycles=1500"],
        {"e.toml": SMALL},
        "memory",
    ),
    (
        "run-perturbation-mass",
        ["run", "e.toml", "-o", "out", "--no-animation", "--set", "perturbation.0.masses=[1000]"],
        {"e.toml": SMALL},
        "perturbation[0].masses",
    ),
    ("run-seed-negative", ["run", "e.toml", "--seed", "-1"], {"e.toml": SMALL}, "--seed"),
    (
        "run-unknown-key",
        ["run", "e.toml"],
        {"e.toml": "[learning]\nnosie = 0.1\n"},
        "learning.nosie",
    ),
    (
        "run-wrong-type",
        ["run", "e.toml"],
        {"e.toml": "[learning]\nwashout = 'many'\n"},
        "learning.washout",
    ),
    ("run-set-no-equals", ["run", "e.toml", "--set", "learning.ridge"], {"e.toml": SMALL}, "--set"),
    (
        "run-set-no-item",
        ["run", "e.toml", "--set", "perturbation.5.start=1"],
        {"e.toml": SMALL},
        "--set",
    ),
    (
        "run-set-kind-unused-key",
        ["run", "e.toml", "--set", "trajectory.kind=ellipse", "--set", "trajectory.radius=3"],
        {"e.toml": SMALL},
        "trajectory",
    ),
    (
        "run-kind-bad",
        ["run", "e.toml", "--set", "trajectory.kind=square"],
        {"e.toml": SMALL},
        "trajectory.kind",
    ),
    (
        "run-unreachable",
        ["run", "e.toml", "-o", "out", "--no-animation", "--set", "trajectory.radius=12"],
        {"e.toml": SMALL},
        "reach",
    ),
    ("run-o-unwritable", ["run", "e.toml", "-o", "/sys/lmorph-run"], {"e.toml": SMALL}, "/sys"),
    # ---------------------------------------------------------------- study
    ("study-empty", ["study", "s.toml", "-o", "out"], {"s.toml": ""}, "s.toml: the file is empty"),
    (
        "study-o-file",
        ["study", "s.toml", "-o", "f.txt"],
        {"s.toml": "[study]\nnetworks=1\n", "f.txt": "mine"},
        "f.txt",
    ),
    (
        "study-o-user-folder",
        ["study", "s.toml", "-o", "mine"],
        {"s.toml": "[study]\nnetworks=1\n", "mine/summary.json": "{}"},
        "mine",
    ),
    (
        "study-networks-0",
        ["study", "s.toml", "-o", "out"],
        {"s.toml": "[study]\nnetworks=0\n"},
        "study.networks",
    ),
    (
        "study-too-many",
        ["study", "s.toml", "-o", "out"],
        {
            "s.toml": "[study]\nnetworks=1000000\n"
            + "".join(f"[[variant]]\nname='v{i}'\n" for i in range(4))
        },
        "MAX_STUDY_TASKS",
    ),
    (
        "study-base-missing",
        ["study", "s.toml", "-o", "out"],
        {"s.toml": "[study]\nexperiment='nope.toml'\n"},
        "study.experiment",
    ),
    (
        "study-variant-bad",
        ["study", "s.toml", "-o", "out"],
        {"s.toml": "[study]\nnetworks=1\n[[variant]]\nname='v'\nset=['learning.nosie=1']\n"},
        "variant 'v'",
    ),
    (
        "study-workers-0",
        ["study", "s.toml", "-o", "out", "--workers", "0"],
        {"s.toml": "[study]\nnetworks=1\n"},
        "--workers",
    ),
    ("study-unknown-key", ["study", "s.toml"], {"s.toml": "[study]\nnetwork=1\n"}, "study.network"),
    (
        "study-free-cycles",
        ["study", "s.toml", "-o", "out"],
        {"s.toml": "[study]\nnetworks=1\n[experiment]\nexploitation={free_cycles=1e9}\n"},
        "free_cycles",
    ),
    (
        "study-reservoir-steps",
        ["study", "s.toml", "-o", "out"],
        {
            "s.toml": "[study]\nnetworks=1\nevaluations=['narma10']\n[experiment]\n"
            "physics={dt=1e-4}\n[reservoir]\ntrain=3600.0\n"
        },
        "reservoir.washout + train + test",
    ),
    (
        "study-variant-set-bad",
        ["study", "s.toml", "-o", "out"],
        {"s.toml": "[study]\nnetworks=1\n[[variant]]\nname='a'\nset=['=']\n"},
        "variant 'a': set",
    ),
    (
        "study-task-kind",
        ["study", "s.toml", "-o", "out"],
        {"s.toml": "[study]\nnetworks=1\ntasks=['f8']\n[tasks.f8]\nkind='figure8'\n"},
        "tasks.f8.kind: unknown task 'figure8'",
    ),
    (
        "study-task-key",
        ["study", "s.toml", "-o", "out"],
        {
            "s.toml": "[study]\nnetworks=1\ntasks=['f8']\n[tasks.f8]\nkind='closed_loop'\n"
            "trajectory={kind='figure-eight', radius=2.0}\n"
        },
        "tasks.f8",
    ),
    (
        "study-evaluation-unknown",
        ["study", "s.toml", "-o", "out"],
        {"s.toml": "[study]\nnetworks=1\nevaluations=['narma']\n"},
        "unknown task 'narma'",
    ),
    # ---------------------------------------------------------------- tasks
    ("tasks-unknown-option", ["tasks", "--jsn"], {}, "--jsn"),
    # ---------------------------------------------------------------- evolve
    (
        "evolve-empty",
        ["evolve", "v.toml", "-o", "out"],
        {"v.toml": ""},
        "v.toml: the file is empty",
    ),
    (
        "evolve-too-many",
        ["evolve", "v.toml", "-o", "out"],
        {"v.toml": "[evolve]\ngenerations=10000\npopulation=10000\n"},
        "MAX_EVOLVE_EVALUATIONS",
    ),
    (
        "evolve-o-file",
        ["evolve", "v.toml", "-o", "f.txt"],
        {"v.toml": "[evolve]\ngenerations=1\n", "f.txt": "mine"},
        "f.txt",
    ),
    (
        "evolve-o-user-folder",
        ["evolve", "v.toml", "-o", "mine", "--workers", "1"],
        {
            "v.toml": "[evolve]\ngenerations=1\npopulation=2\nnetworks=1\nelite=0\n",
            "mine/report.html": "mine",
        },
        "mine",
    ),
    (
        "evolve-masses",
        ["evolve", "v.toml", "-o", "out"],
        {"v.toml": "[evolve]\nmasses=[30, 10]\n"},
        "masses",
    ),
    (
        "evolve-unknown-key",
        ["evolve", "v.toml", "-o", "out"],
        {"v.toml": "[evolve]\ngenerationz=1\n"},
        "evolve.generationz",
    ),
    (
        "evolve-seed",
        ["evolve", "v.toml", "--seed", "-1"],
        {"v.toml": "[evolve]\ngenerations=1\n"},
        "--seed",
    ),
    (
        "evolve-base-bad",
        ["evolve", "v.toml", "-o", "out"],
        {"v.toml": "[evolve]\ngenerations=1\n[experiment]\nphysics={dt=1e-9}\n"},
        "physics.dt",
    ),
]


def _evolve_meta(text: str) -> str:
    """The ``evolve.json`` a run of the evolution file ``text`` writes (its fingerprint)."""
    import tomllib

    from lmorph.evolve.config import build_evolution

    return json.dumps(build_evolution(tomllib.loads(text), "v.toml", Path(".")).resolved())


def _study_meta(text: str) -> str:
    import tomllib

    from lmorph.study.config import build_study

    return json.dumps(build_study(tomllib.loads(text), "s.toml", Path(".")).resolved())


EVO = "[evolve]\ngenerations=1\npopulation=2\nnetworks=1\nelite=0\n"
STUDY = "[study]\nnetworks=1\nfamilies=['grown']\n"
NETJ = json.dumps(NET)
CSV_E = SMALL + "[trajectory]\nkind='csv'\nfile='t.csv'\n"
W1 = ["--workers", "1"]

ROUND_TWO: list[tuple[str, list[str], dict, str]] = [
    # ------------------------------------------------ single-file outputs: inputs, existing files
    ("grow-o-onto-input", ["grow", "g.toml", "-o", "g.toml"], {"g.toml": GROWTH}, "-o g.toml"),
    (
        "grow-o-onto-input-other-spelling",
        ["grow", "./g.toml", "-o", "sub/../g.toml"],
        {"g.toml": GROWTH, "sub/x": ""},
        "is an input",
    ),
    (
        "grow-o-existing",
        ["grow", "g.toml", "-o", "notes.txt"],
        {"g.toml": GROWTH, "notes.txt": "mine"},
        "--force",
    ),
    (
        "grow-png-existing",
        ["grow", "g.toml", "--png", "old.png"],
        {"g.toml": GROWTH, "old.png": b"\x89PNG mine"},
        "--force",
    ),
    ("grow-png-jpg", ["grow", "g.toml", "--png", "out.jpg"], {"g.toml": GROWTH}, ".png"),
    (
        "grow-o-and-png-same",
        ["grow", "g.toml", "-o", "a.png", "--png", "a.png"],
        {"g.toml": GROWTH},
        "same file",
    ),
    ("grow-o-fifo", ["grow", "g.toml", "-o", "p"], {"g.toml": GROWTH, "p": FIFO}, "named pipe"),
    ("grow-o-device", ["grow", "g.toml", "-o", "/dev/null"], {"g.toml": GROWTH}, "/dev/null"),
    (
        "random-o-onto-input",
        ["random", "g.toml", "--kind", "delaunay", "-o", "g.toml"],
        {"g.toml": GROWTH},
        "is an input",
    ),
    (
        "random-o-onto-like",
        ["random", "g.toml", "--kind", "delaunay", "--like", "n.json", "-o", "n.json"],
        {"g.toml": GROWTH, "n.json": NETJ},
        "-o n.json",
    ),
    (
        "random-o-existing",
        ["random", "g.toml", "--kind", "uniform", "-o", "r.json"],
        {"g.toml": GROWTH, "r.json": "{}"},
        "--force",
    ),
    (
        "show-png-onto-input",
        ["show", "n.png", "--png", "n.png"],
        {"n.png": NETJ},
        "is an input",
    ),
    (
        "show-png-existing",
        ["show", "n.json", "--png", "a.png"],
        {"n.json": NETJ, "a.png": "x"},
        "--force",
    ),
    ("show-png-jpg", ["show", "n.json", "--png", "a.jpg"], {"n.json": NETJ}, "--png a.jpg"),
    (
        "simulate-o-onto-input",
        ["simulate", "n.json", "-o", "n.json", "--steps", "5"],
        {"n.json": NETJ},
        "is an input",
    ),
    (
        "simulate-default-o-existing",
        ["simulate", "n.json", "--steps", "5"],
        {"n.json": NETJ, "n.npz": b"mine"},
        "the default output (-o) n.npz: the file exists; add --force",
    ),
    (
        "simulate-o-existing",
        ["simulate", "n.json", "-o", "x.npz", "--steps", "5"],
        {"n.json": NETJ, "x.npz": b"mine"},
        "--force",
    ),
    (
        "run-force-own-input",
        ["run", "frc2/e.toml", "-o", "frc2", "--force"],
        {"frc2/e.toml": SMALL, "frc2/notes.txt": "mine"},
        "holds this run's input frc2/e.toml",
    ),
    (
        "run-force-csv-input",
        ["run", "e.toml", "-o", "d", "--force"],
        {"e.toml": SMALL + "[trajectory]\nkind='csv'\nfile='d/t.csv'\n", "d/t.csv": CIRCLE_CSV},
        "holds this run's input",
    ),
    # ------------------------------------------------ special files where a file is read
    ("derive-fifo", ["derive", "p"], {"p": FIFO}, "p: is a named pipe"),
    ("grow-fifo", ["grow", "p"], {"p": FIFO}, "p: is a named pipe"),
    ("show-fifo", ["show", "p"], {"p": FIFO}, "p: is a named pipe"),
    ("simulate-fifo", ["simulate", "p"], {"p": FIFO}, "p: is a named pipe"),
    ("run-fifo", ["run", "p"], {"p": FIFO}, "p: is a named pipe"),
    ("study-fifo", ["study", "p"], {"p": FIFO}, "p: is a named pipe"),
    ("evolve-fifo", ["evolve", "p"], {"p": FIFO}, "p: is a named pipe"),
    (
        "random-like-fifo",
        ["random", "g.toml", "--kind", "delaunay", "--like", "p"],
        {"g.toml": GROWTH, "p": FIFO},
        "p: is a named pipe",
    ),
    (
        "run-csv-fifo",
        ["run", "e.toml", "-o", "out"],
        {"e.toml": CSV_E, "t.csv": FIFO},
        "trajectory.file: t.csv: is a named pipe",
    ),
    (
        "study-base-fifo",
        ["study", "s.toml", "-o", "out"],
        {"s.toml": "[study]\nnetworks=1\nexperiment='p'\n", "p": FIFO},
        "study.experiment",
    ),
    ("show-dev-zero", ["show", "/dev/zero"], {}, "/dev/zero: is a device"),
    ("derive-dev-zero", ["derive", "/dev/zero"], {}, "/dev/zero: is a device"),
    ("run-dev-zero", ["run", "/dev/zero"], {}, "/dev/zero: is a device"),
    ("simulate-folder", ["simulate", "sub"], {"sub/x": ""}, "sub: is a folder"),
    ("run-folder", ["run", "sub"], {"sub/x": ""}, "sub: is a folder"),
    ("study-folder", ["study", "sub"], {"sub/x": ""}, "sub: is a folder"),
    ("evolve-folder", ["evolve", "sub"], {"sub/x": ""}, "sub: is a folder"),
    # ------------------------------------------------ damaged run folders (study, evolve)
    (
        "evolve-meta-empty",
        ["evolve", "v.toml", "-o", "out", *W1],
        {"v.toml": EVO, "out/evolve.json": ""},
        "out/evolve.json: is empty",
    ),
    (
        "evolve-meta-not-object",
        ["evolve", "v.toml", "-o", "out", *W1],
        {"v.toml": EVO, "out/evolve.json": "[1]"},
        "out/evolve.json: not a JSON object",
    ),
    (
        "evolve-meta-fifo",
        ["evolve", "v.toml", "-o", "out", *W1],
        {"v.toml": EVO, "out/evolve.json": FIFO},
        "out/evolve.json: is a named pipe",
    ),
    (
        "evolve-history-damaged-inside",
        ["evolve", "v.toml", "-o", "out", *W1],
        {
            "v.toml": EVO,
            "out/evolve.json": _evolve_meta(EVO),
            "out/history.jsonl": '{"task": "g0000/i0\n{"task": "g0000/i0001"}\n',
        },
        "out/history.jsonl: line 1",
    ),
    (
        "evolve-evaluations-fifo",
        ["evolve", "v.toml", "-o", "out", *W1],
        {"v.toml": EVO, "out/evolve.json": _evolve_meta(EVO), "out/evaluations.jsonl": FIFO},
        "out/evaluations.jsonl: is a named pipe",
    ),
    (
        "study-meta-empty",
        ["study", "s.toml", "-o", "out", *W1],
        {"s.toml": STUDY, "out/study.json": ""},
        "out/study.json: is empty",
    ),
    (
        "study-meta-not-object",
        ["study", "s.toml", "-o", "out", *W1],
        {"s.toml": STUDY, "out/study.json": '"study"'},
        "out/study.json: not a JSON object",
    ),
    (
        "study-results-damaged-inside",
        ["study", "s.toml", "-o", "out", *W1],
        {
            "s.toml": STUDY,
            "out/study.json": _study_meta(STUDY),
            "out/results.jsonl": "{not json\n{}\n",
        },
        "out/results.jsonl: line 1",
    ),
    (
        "study-results-row-wrong-shape",
        ["study", "s.toml", "-o", "out", *W1],
        {
            "s.toml": STUDY,
            "out/study.json": _study_meta(STUDY),
            "out/results.jsonl": '{"task": "default/grown/00000", "family": "uniform"}\n',
        },
        "row 'default/grown/00000'",
    ),
    (
        "study-results-fifo",
        ["study", "s.toml", "-o", "out", *W1],
        {"s.toml": STUDY, "out/study.json": _study_meta(STUDY), "out/results.jsonl": FIFO},
        "out/results.jsonl: is a named pipe",
    ),
    # ------------------------------------------------ files of the wrong kind
    ("run-study-file", ["run", "s.toml"], {"s.toml": STUDY}, "is a study file ([study])"),
    ("run-evolve-file", ["run", "v.toml"], {"v.toml": EVO}, "use lmorph evolve"),
    ("study-experiment-file", ["study", "e.toml"], {"e.toml": SMALL}, "use lmorph run"),
    ("study-evolve-file", ["study", "v.toml"], {"v.toml": EVO}, "is an evolution file"),
    ("evolve-study-file", ["evolve", "s.toml"], {"s.toml": STUDY}, "use lmorph study"),
    ("evolve-experiment-file", ["evolve", "e.toml"], {"e.toml": SMALL}, "use lmorph run"),
    ("grow-study-file", ["grow", "s.toml"], {"s.toml": STUDY}, "use lmorph study"),
    ("derive-evolve-file", ["derive", "v.toml"], {"v.toml": EVO}, "use lmorph evolve"),
    (
        "random-evolve-file",
        ["random", "v.toml", "--kind", "delaunay"],
        {"v.toml": EVO},
        "use lmorph evolve",
    ),
    ("run-network-file", ["run", "n.json"], {"n.json": NETJ}, "it looks like JSON"),
    ("show-toml-file", ["show", "g.toml"], {"g.toml": GROWTH}, "it is a TOML file"),
    # ------------------------------------------------ silent acceptances
    ("run-seed-bool", ["run", "e.toml"], {"e.toml": "seed = true\n"}, "seed: must be a number"),
    (
        "run-noise-bool",
        ["run", "e.toml"],
        {"e.toml": "[learning]\nnoise = true\n"},
        "learning.noise: must be a number",
    ),
    (
        "run-seed-twice",
        ["run", "e.toml", "--seed", "3", "--set", "seed=4"],
        {"e.toml": SMALL},
        "--seed 3 and --set 'seed=4'",
    ),
    (
        "evolve-seed-twice",
        ["evolve", "v.toml", "--seed", "3", "--set", "evolve.seed=4"],
        {"v.toml": EVO},
        "two seeds",
    ),
    ("study-seed-bool", ["study", "s.toml"], {"s.toml": STUDY + "seed = true\n"}, "study.seed"),
    (
        "study-experiment-seed",
        ["study", "s.toml"],
        {"s.toml": STUDY + "[experiment]\nseed = 4\n"},
        "experiment.seed: not used",
    ),
    (
        "study-variant-set-seed",
        ["study", "s.toml"],
        {"s.toml": STUDY + "[[variant]]\nname='a'\nset=['seed=4']\n"},
        "variant 'a': set 'seed=...'",
    ),
    (
        "evolve-experiment-seed",
        ["evolve", "v.toml"],
        {"v.toml": EVO + "[experiment]\nseed = 4\n"},
        "experiment.seed",
    ),
    ("grow-seed-huge", ["grow", "g.toml", "--seed", str(2**64)], {"g.toml": GROWTH}, "--seed"),
    (
        "derive-seed-huge",
        ["derive", "g.toml", "--seed", str(2**64)],
        {"g.toml": GROWTH},
        "seed must be an integer >= 0 and <= 2**63 - 1",
    ),
    (
        "run-blow-after-end",
        ["run", "e.toml", "--set", "perturbation.0.start=1e6"],
        {"e.toml": SMALL},
        "perturbation[0]",
    ),
    (
        "run-blow-outlasts-run",
        ["run", "e.toml", "--set", "perturbation.0.duration=1e9"],
        {"e.toml": SMALL},
        "perturbation[0]",
    ),
    (
        "run-csv-constant-time",
        ["run", "e.toml", "-o", "out"],
        {
            "e.toml": CSV_E,
            "t.csv": "t,x,y\n"
            + "".join(
                f"0,{r.split(',')[0]},{r.split(',')[1]}\n" for r in CIRCLE_CSV.splitlines()[1:]
            ),
        },
        "t.csv: the times (column 't') must increase",
    ),
    (
        "simulate-dt-tiny",
        ["simulate", "n.json", "--dt", "1e-300", "--steps", "5", "-o", "x.npz"],
        {"n.json": NETJ},
        "MIN_DT",
    ),
    (
        "run-dt-tiny",
        ["run", "e.toml", "--set", "physics.dt=1e-300"],
        {"e.toml": SMALL},
        "physics.dt",
    ),
    (
        "derive-uniform-reversed",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A(1)'\niterations=1\nrules=['A(x) -> A(uniform(5, 1))']\n"},
        "lsystem.rules[0]",
    ),
    (
        "derive-uniform-reversed-at-run-time",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A(1)'\niterations=1\nrules=['A(x) -> A(uniform(x, 0))']\n"},
        "uniform(1, 0)",
    ),
    (
        "derive-normal-negative",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A(1)'\niterations=1\nrules=['A(x) -> A(normal(0, -1))']\n"},
        "normal(0, -1)",
    ),
    (
        "derive-axiom-inf",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A(1e400)'\niterations=1\nrules=['A(x) -> A(x)']\n"},
        "lsystem.axiom",
    ),
    (
        "derive-rule-inf",
        ["derive", "g.toml"],
        {"g.toml": "[lsystem]\naxiom='A(1)'\niterations=1\nrules=['A(x) -> A(x * 1e999)']\n"},
        "lsystem.rules[0]",
    ),
    (
        "run-radius-tiny",
        ["run", "e.toml", "-o", "out", "--set", "trajectory.radius=1e-300"],
        {"e.toml": SMALL},
        "trajectory",
    ),
    (
        "study-unreachable",
        ["study", "s.toml", "-o", "out", *W1],
        {"s.toml": STUDY + "[experiment]\ntrajectory={radius=12.0}\n"},
        "reach",
    ),
    (
        "evolve-unreachable",
        ["evolve", "v.toml", "-o", "out", *W1],
        {"v.toml": EVO + "[experiment]\ntrajectory={radius=12.0}\n"},
        "reach",
    ),
    (
        "run-csv-unreachable",
        ["run", "e.toml", "-o", "out"],
        {"e.toml": CSV_E, "t.csv": CIRCLE_CSV.replace("15", "35")},
        "reach",
    ),
    # ------------------------------------------------ misleading messages
    (
        "simulate-max-substeps-below",
        ["simulate", "n.json", "--substeps", "5", "--max-substeps", "2", "-o", "x.npz"],
        {"n.json": NETJ},
        "--max-substeps 2: must be >= --substeps 5",
    ),
    (
        "run-dt-washout",
        ["run", "e.toml", "--set", "physics.dt=0.5"],
        {"e.toml": SMALL},
        "physics.dt = 0.5",
    ),
    (
        "run-set-not-toml",
        ["run", "e.toml", "--set", "learning.noise=0.01x"],
        {"e.toml": SMALL},
        "learning.noise='0.01x'",
    ),
    (
        "run-set-unclosed-list",
        ["run", "e.toml", "--set", "perturbation.0.force=[5, 0"],
        {"e.toml": SMALL},
        "not a TOML value",
    ),
    (
        "study-bad-evaluation-one-line",
        ["study", "s.toml"],
        {"s.toml": "[study]\nnetworks=1\nevaluations=['x']\n"},
        "study.evaluations[0]",
    ),
]


def _snapshot(folder: Path) -> dict[str, str]:
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.name == ".lock":
            continue  # the folder lock a study or an evolution keeps (empty, by design)
        if p.is_dir():
            out[rel] = "dir"
        elif stat.S_ISFIFO(p.lstat().st_mode):
            out[rel] = "fifo"  # never opened: that would block
        else:
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _output(argv: list[str]) -> str | None:
    for flag in ("-o", "--png"):
        if flag in argv:
            return argv[argv.index(flag) + 1]
    return None


class _Hang(Exception):
    pass


def _on_alarm(signum, frame):
    raise _Hang


@pytest.fixture
def in_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # smaller limits where the real ones take seconds to reach (the cases still cross them)
    monkeypatch.setattr(limits, "MAX_GENERAL_SYMBOLS", 200_000)
    return tmp_path


def _writable(path: str) -> bool:
    try:
        Path(path).touch()
    except OSError:
        return False
    Path(path).unlink()
    return True


@pytest.mark.parametrize(
    ("argv", "files", "needle"),
    [c[1:] for c in CASES + ROUND_TWO],
    ids=[c[0] for c in CASES + ROUND_TWO],
)
def test_bad_input_exits_2_naming_it(in_folder, capsys, argv, files, needle):
    if any(a.startswith("/sys/") for a in argv) and _writable("/sys/lmorph-probe"):
        pytest.skip("/sys is writable here")
    for name, text in files.items():
        p = in_folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if text is FIFO:
            os.mkfifo(p)
        else:
            p.write_bytes(text) if isinstance(text, bytes) else p.write_text(text)
    before = _snapshot(in_folder)
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.alarm(DEADLINE_S)
    t0 = time.perf_counter()
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse: usage and one error line
        rc = exc.code
    except _Hang:
        pytest.fail(f"no answer within {DEADLINE_S} s")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    seconds = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("lmorph: warning")]
    assert 1 <= len(lines) <= 8, err
    assert needle in err, err
    for internal in ("_NetworkDoc", "_MassDoc", "ForceWindow", "forces[", "Errno"):
        assert internal not in err, err
    assert seconds < DEADLINE_S
    # nothing changed outside the named output (and no temporary file left anywhere)
    after = _snapshot(in_folder)
    out = _output(argv)

    def outside(snap):
        return {
            k: v for k, v in snap.items() if not (out and (k == out or k.startswith(out + "/")))
        }

    assert outside(after) == outside(before)
    if out and any(k == out or k.startswith(out + "/") for k in before):
        assert {k: v for k, v in after.items() if k not in outside(after)} == {
            k: v for k, v in before.items() if k not in outside(before)
        }, "an existing output was changed by a refused command"


def test_the_table_covers_every_command():
    commands = {c[1][0] if not c[1][0].startswith("--") else c[1][2] for c in CASES}
    assert commands == {
        "derive",
        "grow",
        "random",
        "show",
        "simulate",
        "run",
        "study",
        "tasks",
        "evolve",
    }
    assert len(CASES) >= 100
    ids = [c[0] for c in CASES + ROUND_TWO]
    assert len(ids) == len(set(ids))
    # round two covers every command with special files and every single-file output
    fifo = {c[1][0] for c in ROUND_TWO if FIFO in c[2].values()}
    assert fifo >= {"derive", "grow", "random", "show", "simulate", "run", "study", "evolve"}
    outputs = {(c[1][0], f) for c in ROUND_TWO for f in ("-o", "--png") if f in c[1]}
    assert outputs >= {("grow", "-o"), ("grow", "--png"), ("random", "-o"), ("show", "--png")}
    assert ("simulate", "-o") in outputs and ("run", "-o") in outputs


# ------------------------------------------------------------------ random mutations
_leaves = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.lists(st.integers(-3, 3), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def _paths(doc, prefix=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:3]):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


NET_PATHS = list(_paths(NET))


def _mutate(doc, path, value, delete):
    node = doc
    for k in path[:-1]:
        node = node[k]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(st.sampled_from(NET_PATHS), _leaves, st.booleans()), min_size=1, max_size=3)
)
def test_mutated_network_files_load_or_fail_cleanly(changes):
    doc = copy.deepcopy(NET)
    for path, value, delete in changes:
        try:
            _mutate(doc, path, value, delete)
        except (KeyError, IndexError, TypeError):
            pass
    try:
        Network.from_json(json.loads(json.dumps(doc)), source="m.json")
    except LmorphError as exc:
        assert str(exc).startswith("m.json: ") and "Doc" not in str(exc)


EXPERIMENT_KEYS = [
    ("seed",),
    ("lsystem", "iterations"),
    ("lsystem", "rules"),
    ("lsystem", "axiom"),
    ("arm", "segments"),
    ("arm", "inputs"),
    ("growth", "start"),
    ("growth", "max_tries"),
    ("growth", "symbols", "a", "r1"),
    ("growth", "constraints", "region"),
    ("growth", "springs", "k1"),
    ("physics", "dt"),
    ("physics", "substeps"),
    ("physics", "gravity"),
    ("trajectory", "kind"),
    ("trajectory", "radius"),
    ("trajectory", "radii"),
    ("trajectory", "file"),
    ("learning", "cycles"),
    ("learning", "washout"),
    ("exploitation", "free_cycles"),
    ("exploitation", "fade"),
    ("perturbation",),
]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(
            st.sampled_from(EXPERIMENT_KEYS),
            st.one_of(
                _leaves,
                st.sampled_from(["circle", "ellipse", "figure-eight", "lissajous", "csv"]),
                st.floats(1e-12, 1e12),
            ),
        ),
        min_size=1,
        max_size=3,
    )
)
def test_mutated_experiments_validate_or_fail_cleanly(changes):
    table: dict = {}
    for path, value in changes:
        node = table
        for k in path[:-1]:
            node = node.setdefault(k, {})
        node[path[-1]] = value
    t0 = time.process_time()  # CPU time: other jobs on the cores stretch only the wall clock
    try:
        build_experiment(table, "x.toml")
    except LmorphError as exc:
        text = str(exc)
        assert "x.toml" in text or "trajectory" in text or "growth" in text, text
    assert time.process_time() - t0 < 5


# ------------------------------------------------------------------ valid input, round two
def test_a_byte_order_mark_is_accepted(in_folder, capsys):
    grammar = "[lsystem]\naxiom = 'A'\niterations = 2\nrules = ['A -> AB']\n"
    Path("g.toml").write_bytes(b"\xef\xbb\xbf" + grammar.encode())
    assert main(["derive", "g.toml"]) == 0
    assert capsys.readouterr().out == "ABB\n"
    Path("n.json").write_bytes(b"\xef\xbb\xbf" + json.dumps(NET).encode())
    assert main(["show", "n.json", "--json"]) == 0


@pytest.mark.parametrize(
    "argv",
    [
        ["--arm-velocity", "-0.5,0"],
        ["--arm-velocity=-0.5,0"],
        ["--arm-velocity", "-5e-1,-0"],
    ],
    ids=["separate", "equals", "exponent"],
)
def test_negative_comma_pairs_are_values(in_folder, argv):
    import numpy as np

    Path("n.json").write_text(json.dumps(NET))
    assert (
        main(["simulate", "n.json", "--steps", "20", "--ramp", "0.01", "-o", "v.npz", *argv]) == 0
    )
    with np.load("v.npz") as z:
        omega = z["omega"]
    assert omega[-1, 0] == pytest.approx(-0.5) and omega[-1, 1] == 0.0


def test_a_negative_box_is_a_value(in_folder):
    Path("g.toml").write_text(GROWTH)
    args = ["random", "g.toml", "--kind", "uniform", "--box", "-5,5,5,15", "-o", "r.json"]
    assert main(args) == 0
    xs = [m["x"] for m in json.loads(Path("r.json").read_text())["masses"][5:]]
    assert min(xs) >= -5 and max(xs) <= 5 and min(xs) < 0


def test_force_overwrites_an_output_but_never_an_input(in_folder, capsys):
    Path("g.toml").write_text(GROWTH)
    Path("net.json").write_text("mine")
    assert main(["grow", "g.toml", "-o", "net.json"]) == 2
    assert Path("net.json").read_text() == "mine"
    assert main(["grow", "g.toml", "-o", "net.json", "--force"]) == 0
    assert json.loads(Path("net.json").read_text())["format"] == "lmorph.network"
    assert main(["grow", "g.toml", "-o", "g.toml", "--force"]) == 2
    assert Path("g.toml").read_text() == GROWTH
    assert "is an input" in capsys.readouterr().err


def test_workers_beyond_the_cores_are_capped_with_a_warning(capsys, monkeypatch):
    from lmorph.study import executors

    monkeypatch.setattr(executors, "default_workers", lambda: 1)
    with executors.make_executor(workers=100_000) as (_, where):
        assert "4 local processes" in where
    err = capsys.readouterr().err
    assert "--workers 100000" in err and "MAX_WORKERS_PER_CORE" in err


def test_a_relative_csv_in_a_study_or_evolution_is_found_from_anywhere(in_folder):
    # it is relative to the file that names it, made absolute when the file is read: every
    # evaluation (in any folder, any worker) reads the same path, none fails for "no such file"
    from lmorph.config import build_experiment
    from lmorph.evolve import load_evolution
    from lmorph.study import load_study

    sub = in_folder / "sub"
    sub.mkdir()
    (sub / "t.csv").write_text(CIRCLE_CSV)
    traj = "[experiment.trajectory]\nkind = 'csv'\nfile = 't.csv'\n"
    (sub / "s.toml").write_text(STUDY + traj)
    (sub / "v.toml").write_text(EVO + traj)
    study = load_study("sub/s.toml")
    evo = load_evolution("sub/v.toml")
    for table in (study.variants["default"], evo.base):
        assert table["trajectory"]["file"] == str((sub / "t.csv").resolve())
    monkeypatch_folder = in_folder / "elsewhere"
    monkeypatch_folder.mkdir()
    os.chdir(monkeypatch_folder)  # an evaluation's view: "<evaluation>", another folder
    exp = build_experiment(json.loads(json.dumps(study.variants["default"])), "<evaluation>")
    assert exp.trajectory().kind == "csv"


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("exploitation.fade=cosine", "cosine"),
        ("trajectory.kind=figure-eight", "figure-eight"),
        ("trajectory.file=data/path.csv", "data/path.csv"),
        ("growth.start=input:0", "input:0"),
        ("learning.noise=1e-3", 1e-3),
        ("exploitation.fade='cosine'", "cosine"),
        ("trajectory.center=[0, 14]", [0, 14]),
    ],
)
def test_set_values_bare_words_are_strings(text, value):
    from lmorph.config import parse_override

    assert parse_override(text)[1] == value


@pytest.mark.parametrize(
    "text", ["learning.noise=0.01x", "perturbation.0.force=[5, 0", "lsystem.axiom=A(1) B", "k=3 4"]
)
def test_set_values_that_are_neither_toml_nor_a_word_are_refused(text):
    from lmorph.config import parse_override

    key, _, value = text.partition("=")
    with pytest.raises(LmorphError, match="is not a TOML value") as err:
        parse_override(text)
    assert f"{key}='{value}'" in str(err.value)
