"""Bad growth files: a clear error naming the key, exit code 2 through lmorph.cli.main."""

from __future__ import annotations

from pathlib import Path

import pytest

from lmorph.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = (ROOT / "examples" / "paper" / "growth.toml").read_text()


def _run(tmp_path: Path, text: str, capsys, *extra: str) -> tuple[int, str]:
    f = tmp_path / "g.toml"
    f.write_text(text)
    rc = main(["grow", str(f), *extra])
    return rc, capsys.readouterr().err


@pytest.mark.parametrize(
    ("old", "new", "expect"),
    [
        (
            'a = {op = "mass", r1 = 2.0, r2 = 4.0}',
            'a = {op = "grow", r1 = 2.0}',
            "growth.symbols.a.op: unknown op 'grow'",
        ),
        (
            'a = {op = "mass", r1 = 2.0, r2 = 4.0}',
            'a = {op = "mass", r1 = 5.0, r2 = 4.0}',
            "growth.symbols.a.r2",
        ),
        (
            'a = {op = "mass", r1 = 2.0, r2 = 4.0}',
            'a = {op = "mass", r1 = -1.0, r2 = 4.0}',
            "growth.symbols.a.r1",
        ),
        (
            'a = {op = "mass", r1 = 2.0, r2 = 4.0}',
            'a = {op = "mass", r2 = 0.0}',
            "growth.symbols.a.r2",
        ),
        (
            'a = {op = "mass", r1 = 2.0, r2 = 4.0}',
            'a = {op = "mass", size = 1}',
            "growth.symbols.a.size: unknown key",
        ),
        (
            'B = {op = "jump", target = "next_input"}',
            'B = {op = "noop"}\nz = {op = "noop"}',
            "growth.symbols.z: the grammar has no symbol 'z'",
        ),
        ("k1 = [1.0, 10.0]", "k1 = [0.0, 10.0]", "growth.springs.k1"),
        ("k1 = [1.0, 10.0]", "k1 = [-1.0, 10.0]", "growth.springs.k1"),
        ("k1 = [1.0, 10.0]", "k1 = [10.0, 1.0]", "growth.springs.k1"),
        (
            "spring_length = [0.5, 20.0]",
            "spring_length = [0.0, 20.0]",
            "growth.constraints.spring_length",
        ),
        ("radius = 25.0}", "radius = 15.0}", "growth.constraints.region: input 3 at (0, 20)"),
        ("radius = 25.0}", "radius = -1.0}", "growth.constraints.region.radius"),
        (
            "spring_length = [0.5, 20.0]",
            "spring_length = [10.0, 20.0]",
            "growth.symbols.a: the ring 2..4 lies outside growth.constraints.spring_length",
        ),
        (
            "min_mass_distance = 0.5",
            "min_mass_distance = 30.0",
            "growth.constraints: all 14 mass instructions were skipped",
        ),
        ('start = "input:0"', 'start = "input:9"', "growth.start: 'input:9' does not exist"),
        ('start = "input:0"', 'start = "elbow"', "growth.start"),
        (
            'B = {op = "jump", target = "next_input"}',
            'B = {op = "jump", target = "anchor:3"}',
            "growth.symbols.B.target",
        ),
        (
            'B = {op = "jump", target = "next_input"}',
            "",
            "symbol 'B' (word module 21) has no instruction",
        ),
        ("anchors = [[-6.0, 1.0]]", "anchors = [[-6.0]]", "arm.anchors[0]"),
        ("segments = [10.0, 10.0]", "segments = [10.0, 0.0]", "arm.segments"),
        (
            "seed = 1\n\n[growth.symbols]",
            'seed = 1\ncolour = "red"\n\n[growth.symbols]',
            "growth.colour: unknown key",
        ),
    ],
)
def test_bad_growth_file(tmp_path, capsys, old, new, expect):
    assert old in PAPER
    rc, err = _run(tmp_path, PAPER.replace(old, new, 1), capsys)
    assert rc == 2
    assert expect in err, err
    assert "Traceback" not in err
    assert str(tmp_path / "g.toml") in err or "growth.symbols: symbol" in err


def test_missing_tables_and_bad_toml(tmp_path, capsys):
    rc, err = _run(tmp_path, "[arm]\n", capsys)
    assert rc == 2 and "missing table [lsystem]" in err
    rc, err = _run(tmp_path, "[growth\n", capsys)
    assert rc == 2 and "invalid TOML" in err


def test_growth_tables_inside_a_larger_file(tmp_path, capsys):
    rc, _ = _run(tmp_path, PAPER + '\n[physics]\ndt = 0.001\n\n[task]\nkind = "circle"\n', capsys)
    assert rc == 0


def test_bad_seed_and_bad_network_file(tmp_path, capsys):
    rc, err = _run(tmp_path, PAPER, capsys, "--seed", "-3")
    assert rc == 2 and "--seed" in err
    bad = tmp_path / "n.json"
    bad.write_text(
        '{"format": "lmorph.network", "version": 1, "masses": [{"id": 0, "x": 0, '
        '"y": 0, "kind": "blob"}]}'
    )
    assert main(["show", str(bad)]) == 2
    assert "masses[0].kind" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "expect"),
    [
        ("[lsystem]\naxiom = 'A'\niterations = -1\nrules = []\n", "lsystem.iterations: Input"),
        (
            "[lsystem]\naxiom = 'A'\niterations = 1\nrules = []\nrulez = 1\n",
            "lsystem.rulez: unknown",
        ),
        (
            '[lsystem]\naxiom = "A"\niterations = 1\nrules = ["A -> B(x"]\n',
            'lsystem.rules[0] "A -> B(x',
        ),
        (
            "[growth]\nmax_tries = 0\n",
            "growth.max_tries: Input should be greater than or equal to 1",
        ),
        ("[growth.symbols]\na = {op = 'mass', r1 = 5.0, r2 = 4.0}\n", "growth.symbols.a.r2: "),
        ("[growth.symbols]\nq = {op = 'noop'}\n", "growth.symbols.q: the grammar has no symbol"),
        (
            "[arm]\nanchors = []\n[growth]\nstart = 'anchor:0'\n",
            "growth.start: 'anchor:0' does not",
        ),
    ],
)
def test_experiment_file_errors_name_the_file_and_the_key(tmp_path, text, expect):
    """[lsystem], [arm] and [growth] of an experiment are validated once, inside the experiment's
    schema; the grammar and the checks across tables come from those validated tables."""
    from lmorph.config import load_experiment
    from lmorph.errors import ConfigError

    f = tmp_path / "exp.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_experiment(f)
    assert str(info.value).startswith(f"{f}: "), str(info.value)
    assert expect in str(info.value), str(info.value)


def test_an_experiment_validates_its_growth_tables_once(monkeypatch):
    """The experiment's GrowthFile holds the very sections ExperimentConfig validated."""
    import lmorph.growth.files as files
    from lmorph.config import load_experiment
    from lmorph.lsystem import Grammar

    def again(*args, **kwargs):
        raise AssertionError("a table validated a second time")

    monkeypatch.setattr(files, "parse_section", again)
    monkeypatch.setattr(Grammar, "from_table", again)
    exp = load_experiment(ROOT / "examples" / "anchored" / "experiment.toml")
    assert exp.growth_file.arm is exp.config.arm
    assert exp.growth_file.growth is exp.config.growth
    assert exp.grammar.iterations == exp.config.lsystem.iterations
