"""Refuse early what cannot be done (issue 12): the worst inputs of the issue, each refused with
a named error within seconds and without allocating (subprocesses under an address-space limit),
and the limits module itself."""

from __future__ import annotations

import re
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lmorph import limits
from lmorph.errors import GrammarError, GrowthError, LimitError

ROOT = Path(__file__).resolve().parents[1]
GROWTH = ROOT / "examples" / "paper" / "growth.toml"
NET = ROOT / "tests" / "data" / "net.json"
ADDRESS_SPACE = 3 * 2**30  # a refusal must not need more (imports take about 1.5 GiB of it)


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))


def _children_cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def lmorph(tmp_path: Path, *args: str, timeout: float = 300) -> tuple[int, str, float]:
    """Run ``python -m lmorph ARGS`` under the address-space limit; (exit code, stderr, CPU
    seconds the child used). CPU time, not wall-clock time: other jobs on the cores stretch
    the wall clock, not the work (the timeout only ends a hang)."""
    cpu = _children_cpu()
    proc = subprocess.run(
        [sys.executable, "-m", "lmorph", *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limited,
    )
    return proc.returncode, proc.stderr, _children_cpu() - cpu


WORST = [
    (
        "derive-1e9-iterations",
        ["derive", "{g}"],
        "[lsystem]\naxiom='A'\niterations=1000000000\nrules=['A -> A']\n",
        "MAX_ITERATIONS",
    ),
    (
        "derive-guarded-bomb",
        ["derive", "{g}"],
        "[lsystem]\naxiom='A(1)'\niterations=40\nrules=['A(x) : x > 0 -> A(x+1) A(x+1)']\n",
        "MAX_GENERAL_SYMBOLS",
    ),
    (
        "random-1e6",
        ["random", str(GROWTH), "--kind", "delaunay", "--masses", "1000000"],
        None,
        "MAX_RANDOM_MASSES",
    ),
    (
        "run-free-cycles-1e9",
        ["run", "-o", "out", "--set", "exploitation.free_cycles=1e9"],
        None,
        "MAX_STEPS",
    ),
    ("run-dt-1e-9", ["run", "-o", "out", "--set", "physics.dt=1e-9"], None, "MAX_STEPS"),
    ("run-cycles-1e5", ["run", "-o", "out", "--set", "learning.cycles=1e5"], None, "MAX_STEPS"),
    ("simulate-steps-1e12", ["simulate", str(NET), "--steps", "1000000000000"], None, "MAX_STEPS"),
    (
        "simulate-substeps-1e9",
        ["simulate", str(NET), "--substeps", "1000000000"],
        None,
        "MAX_SUBSTEPS",
    ),
]


@pytest.mark.parametrize(
    ("argv", "grammar", "needle"),
    [
        # about 1 s each; the guarded bomb spends the general engine's budget first (some 4 s)
        pytest.param(*w[1:], id=w[0], marks=[pytest.mark.slow] if "bomb" in w[0] else [])
        for w in WORST
    ],
)
def test_the_worst_inputs_are_refused_at_once(tmp_path, argv, grammar, needle):
    if grammar is not None:
        (tmp_path / "g.toml").write_text(grammar)
    argv = [a.format(g="g.toml") for a in argv]
    rc, err, seconds = lmorph(tmp_path, *argv)
    assert rc == 2, err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    # the imports take about 1 s of CPU, the general engine's budget some 4 s
    assert seconds < 20, f"refused only after {seconds:.1f} s of CPU"
    assert not (tmp_path / "out").exists()


def test_the_memory_limit_is_named_and_can_be_raised(tmp_path, capsys):
    from lmorph.cli import main

    assert main(["--max-memory", "1MiB", "simulate", str(NET), "--steps", "100000"]) == 2
    err = capsys.readouterr().err
    assert "--steps 100000" in err and "--max-memory" in err and "1 MiB" in err
    out = tmp_path / "s.npz"
    assert main(["--max-memory", "1G", "simulate", str(NET), "--steps", "100", "-o", str(out)]) == 0
    assert out.exists()
    assert limits.MEMORY_ENV not in __import__("os").environ  # restored after the command


def test_a_d0l_derivation_is_costed_before_it_runs(monkeypatch):
    from lmorph.lsystem import derive
    from lmorph.lsystem.grammar import Grammar

    monkeypatch.setenv(limits.MEMORY_ENV, "10M")
    g = Grammar.from_table(
        {"axiom": "A", "iterations": 30, "rules": ["A -> AB", "B -> A"]}, source="fib.toml"
    )
    t0 = time.process_time()  # CPU time: the cost is checked before anything is derived
    with pytest.raises(GrammarError, match=r"fib.toml: lsystem.iterations: .*memory limit"):
        derive(g)
    assert time.process_time() - t0 < 1


def test_the_general_engine_stops_at_its_budget(monkeypatch):
    from lmorph.lsystem import derive
    from lmorph.lsystem.grammar import Grammar

    monkeypatch.setattr(limits, "MAX_GENERAL_SYMBOLS", 10_000)
    g = Grammar.from_table(
        {"axiom": "A(1)", "iterations": 30, "rules": ["A(x) : x > 0 -> A(x+1) A(x+1)"]},
        source="b.toml",
    )
    with pytest.raises(GrammarError, match=r"more than 10,000 symbols .*MAX_GENERAL_SYMBOLS"):
        derive(g)
    g = Grammar.from_table(
        {"axiom": "A(1)", "iterations": 12, "rules": ["A(x) : x > 0 -> A(x+1) A(x+1)"]},
        source="b.toml",
    )
    assert len(derive(g)[-1]) == 4096  # within the budget: the same words as before


def test_growth_is_bounded(monkeypatch):
    from lmorph.growth import grow_file, load_growth_file

    gf = load_growth_file(GROWTH)
    monkeypatch.setattr(limits, "MAX_GROWTH_WORK", 100)
    with pytest.raises(GrowthError, match="MAX_GROWTH_WORK"):
        grow_file(gf)
    monkeypatch.setattr(limits, "MAX_GROWTH_WORK", 10**12)
    monkeypatch.setattr(limits, "MAX_MASSES", 8)
    with pytest.raises(GrowthError, match="MAX_MASSES = 8"):
        grow_file(gf)


@pytest.mark.slow
def test_show_on_a_100000_mass_network_is_quick(tmp_path, capsys):
    from lmorph.cli import main
    from lmorph.network import ANCHOR, FREE, Network

    n = 316
    xs, ys = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    idx = np.arange(n * n).reshape(n, n)
    springs = np.concatenate(
        [
            np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1),
            np.stack([idx[:-1].ravel(), idx[1:].ravel()], 1),
        ]
    )
    kinds = np.full(n * n, FREE)
    kinds[0] = ANCHOR
    ones = np.ones(len(springs))
    net = Network(
        positions=np.stack([xs.ravel(), ys.ravel()], 1),
        masses=np.ones(n * n),
        kinds=kinds,
        springs=springs,
        rest_length=ones,
        k1=ones,
        k3=ones,
        d1=ones,
        d3=ones,
    )
    path = tmp_path / "big.json"
    net.save(path)
    t0 = time.process_time()  # CPU time (other jobs stretch the wall clock, not the work)
    assert main(["show", str(path)]) == 0
    assert time.process_time() - t0 < 60  # a few seconds: the crossings are not counted
    out = capsys.readouterr().out
    assert "masses   99856" in out and "not counted" in out


def test_counts_and_sizes():
    assert limits.parse_size("512M") == 512 * 10**6
    assert limits.parse_size("8GiB") == 8 * 2**30
    assert limits.parse_size("1e9") == 10**9
    for bad in ("", "lots", "-1G", "0", "1X"):
        with pytest.raises(LimitError):
            limits.parse_size(bad)
    with pytest.raises(LimitError, match=r"steps: 5,000, more than lmorph.limits.X = 10"):
        limits.check_count(5000, 10, "steps", "X")
    with pytest.raises(LimitError, match="memory limit"):
        limits.check_memory(float("inf"), "a job")


def test_the_experiment_file_and_the_cli_share_the_substep_limit():
    from lmorph.physics import PhysicsConfig

    bound = [m for m in PhysicsConfig.model_fields["substeps"].metadata if hasattr(m, "le")]
    assert bound and bound[0].le == limits.MAX_SUBSTEPS


def test_every_limit_is_documented():
    doc = (ROOT / "docs" / "limits.md").read_text()
    names = [n for n in dir(limits) if re.fullmatch(r"(MAX|DEFAULT)_[A-Z_]+", n)]
    assert names
    missing = [n for n in names if n not in doc]
    assert not missing, f"limits not in docs/limits.md: {missing}"
