"""The README's quick start runs as written (every `.venv/bin/lmorph` line, in a scratch folder)."""

import re
import shlex
import shutil
from pathlib import Path

import pytest

from lmorph.cli import main

ROOT = Path(__file__).resolve().parents[1]


def quick_start_commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start\n\n```bash\n(.*?)```", text, re.S).group(1)
    commands = []
    for line in block.splitlines():
        line = line.split("#", 1)[0].strip()
        if line.startswith(".venv/bin/lmorph "):
            commands.append(shlex.split(line)[1:])
    return commands


def test_the_quick_start_has_the_commands():
    names = [c[0] for c in quick_start_commands()]
    assert {"run", "derive", "grow", "show", "simulate", "study", "evolve", "studio"} <= set(names)


@pytest.mark.slow
def test_the_quick_start_runs(tmp_path, monkeypatch, capsys):
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    for args in quick_start_commands():
        if args[0] == "run":
            args = [*args, "--no-animation"]
        if args[0] == "study":
            args = [*args, "--set", "study.networks=2", "--workers", "1"]
        if args[0] == "evolve":
            args = [*args, "--workers", "1", "--no-progress"]
            args += ["--set", "evolve.generations=1", "--set", "evolve.population=3"]
        if args[0] == "studio":
            continue  # serves until stopped: tests/test_studio_server.py starts it as written
        assert main(args) == 0, args
    out = capsys.readouterr().out
    assert "control         held" in out
    assert (tmp_path / "net.json").exists() and (tmp_path / "sim.npz").exists()
    assert (tmp_path / "runs" / "study-small" / "summary.json").exists()
    assert (tmp_path / "runs" / "evolve-small" / "best" / "experiment.toml").exists()
