"""Bad input over every command and file kind: exit 2, a short message naming the file or the
option, no traceback, within a bounded time, nothing outside the named output changed.

The table below started from the 346 inputs of issue 12 (its 14 tracebacks, 9 hangs, 11 silently
accepted, 21 misleading and 3 data losses among them); each case runs ``lmorph`` in this process
(``lmorph.cli.main``) in a fresh folder holding the inputs, under a SIGALRM deadline. Two
hypothesis tests mutate network files and experiment tables at random: either they load, or
they fail with an LmorphError (never another exception).
"""

from __future__ import annotations

import copy
import hashlib
import json
import signal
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


def _snapshot(folder: Path) -> dict[str, str]:
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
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
    ("argv", "files", "needle"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_input_exits_2_naming_it(in_folder, capsys, argv, files, needle):
    if any(a.startswith("/sys/") for a in argv) and _writable("/sys/lmorph-probe"):
        pytest.skip("/sys is writable here")
    for name, text in files.items():
        p = in_folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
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
    assert commands == {"derive", "grow", "random", "show", "simulate", "run", "study", "evolve"}
    assert len(CASES) >= 100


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
