"""Every kind of bad grammar file: a short error naming the file, key or rule; exit code 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from lmorph.cli import main

BASE = {"axiom": '"A"', "iterations": "2", "rules": '["A -> AB"]'}


def write(tmp_path: Path, **fields: str) -> Path:
    kv = {**BASE, **fields}
    lines = ["[lsystem]"] + [f"{k} = {v}" for k, v in kv.items() if v is not None]
    p = tmp_path / "grammar.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def run_err(capsys: pytest.CaptureFixture[str], path: Path, *extra: str) -> str:
    rc = main(["derive", str(path), *extra])
    cap = capsys.readouterr()
    assert rc == 2, cap
    assert cap.out == ""
    assert "Traceback" not in cap.err
    assert cap.err.startswith("lmorph: error: ") and str(path) in cap.err
    assert 1 <= len(cap.err.strip().splitlines()) <= 3
    return cap.err


CASES = [
    # (fields, expected fragments of the message)
    ({"rules": '["A -> B(x"]'}, ["lsystem.rules[0]", '"A -> B(x"', "parenthes"]),
    ({"rules": '["A B -> C"]'}, ["rules[0]", "exactly one module"]),
    ({"rules": '["A => B"]'}, ["rules[0]", "missing '->'"]),
    ({"rules": '["A -> B", "A -> C -> D"]'}, ["rules[1]", "more than one '->'"]),
    (
        {"axiom": '"A(1)"', "rules": '["A(x) : y > 1 -> B"]'},
        ["rules[0]", "guard", "unknown parameter 'y'", "x"],
    ),
    ({"axiom": '"A(1)"', "rules": '["A(x) -> A(z)"]'}, ["successor", "unknown parameter 'z'"]),
    (
        {"axiom": '"A(1)"', "rules": '["A(x,y) -> A(x)"]'},
        ["rules[0]", "wrong number of arguments", "predecessor A has 2 parameters", "the axiom"],
    ),
    (
        {"axiom": '"A(1)"', "rules": '["A(x) -> A(x)B", "B(y) -> B"]'},
        ["rules[1]", "wrong number of arguments"],
    ),
    ({"axiom": '"A(1)"', "rules": '["A(x) -> A(sqrt(x, 2))"]'}, ["sqrt() takes 1 argument"]),
    ({"axiom": '"A(1)"', "rules": '["A(x) -> A(foo(x))"]'}, ["unknown function 'foo'"]),
    ({"axiom": '"A(1)"', "rules": '["A(x) -> A(x ^ 2)"]'}, ["write ** for a power"]),
    ({"axiom": '"A(1)"', "rules": '["A(x) -> A(x.real)"]'}, ["attribute access"]),
    ({"axiom": '"A(1)"', "rules": '["A(x) -> A(x > 1)"]'}, ["must be a number"]),
    ({"axiom": '"A(1)"', "rules": '["A(x) : x + 1 -> B"]'}, ["must be a condition"]),
    ({"axiom": '"A(1)"', "rules": '["A(x) : x >> 1 -> B"]'}, ["not allowed"]),
    ({"rules": '["A -> B : 0"]'}, ["rules[0]", "weight must be a finite number > 0"]),
    ({"rules": '["A -> B : -1"]'}, ["weight must be a finite number > 0"]),
    ({"rules": '["A -> B : much"]'}, ["weight 'much' is not a number"]),
    ({"axiom": '"A["'}, ["lsystem.axiom", "unbalanced brackets"]),
    ({"rules": '["A -> [B"]'}, ["rules[0]", "successor", "unbalanced brackets"]),
    ({"rules": '["A -> B]"]'}, ["rules[0]", "']' without a matching '['"]),
    ({"rules": '["[ -> B"]'}, ["cannot be rewritten"]),
    ({"rules": '["[A < B -> C"]'}, ["left context cannot contain brackets"]),
    ({"axoim": '"A"'}, ["lsystem.axoim", "unknown key"]),
    ({"iterations": '"9"'}, ["lsystem.iterations", "should be a valid integer"]),
    ({"iterations": "-1"}, ["lsystem.iterations", "greater than or equal to 0"]),
    ({"iterations": None}, ["lsystem.iterations", "Field required"]),
    ({"seed": "-3"}, ["lsystem.seed", "greater than or equal to 0"]),
    ({"seed": "1.5"}, ["lsystem.seed", "should be a valid integer"]),
    ({"seed": "true"}, ["lsystem.seed", "should be a valid integer"]),
    ({"max_symbols": "0"}, ["lsystem.max_symbols", "greater than or equal to 1"]),
    ({"rules": '"A -> B"'}, ["lsystem.rules", "must be a list of strings"]),
    ({"rules": "[1]"}, ["lsystem.rules[0]", "should be a valid string"]),
    ({"axiom": "3"}, ["lsystem.axiom", "should be a valid string"]),
    ({"axiom": '""'}, ["lsystem.axiom", "empty"]),
    ({"axiom": '"A(x)"'}, ["lsystem.axiom", "unknown parameter"]),
    ({"ignore": "3"}, ["lsystem.ignore", "must be a string"]),
    ({"ignore": '"[]"'}, ["lsystem.ignore", "brackets cannot be ignored"]),
    ({"modules": '["F r"]'}, ["lsystem.modules", "contains ' '"]),
    ({"modules": '"Fr"'}, ["lsystem.modules", "must be a list of strings"]),
    ({"modules": "[1]"}, ["lsystem.modules[0]", "should be a valid string"]),
    ({"ignore": '["A", 2]'}, ["lsystem.ignore", "a list of module names"]),
    ({"ignore": '"A(1)"'}, ["lsystem.ignore", "without parameters"]),
    ({"rules": '["A(x -> B"]'}, ["rules[0]"]),
    # runtime failures name the rule, iteration and module
    (
        {"axiom": '"A(1)"', "rules": '["A(x) -> A(1/(x-x))"]'},
        ["rules[0]", "iteration 1", "A(1)", "division by zero"],
    ),
    ({"axiom": '"A(-1)"', "rules": '["A(x) -> A(sqrt(x))"]'}, ["iteration 1", "math domain"]),
    (
        {"axiom": '"A(10)"', "rules": '["A(x) -> A(x*x*x*x*x*x*x*x)"]', "iterations": "12"},
        ["non-finite"],
    ),
    ({"axiom": '"A(1)"', "rules": '["A(x) -> A(exp(x*1000))"]'}, ["result too large"]),
    (
        {"rules": '["A -> AA"]', "iterations": "30", "max_symbols": "1000"},
        ["lsystem.max_symbols", "iteration 10 would reach 1,024 symbols", "1,000"],
    ),
]


@pytest.mark.parametrize(("fields", "fragments"), CASES)
def test_bad_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fields: dict, fragments: list[str]
) -> None:
    err = run_err(capsys, write(tmp_path, **fields))
    for frag in fragments:
        assert frag in err, (frag, err)


def test_missing_table_and_bad_toml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "grammar.toml"
    p.write_text("[growth]\nx = 1\n")
    assert "no [lsystem] table" in run_err(capsys, p)
    p.write_text("[lsystem\naxiom = 'A'\n")
    assert "invalid TOML" in run_err(capsys, p)
    p.write_text("lsystem = 3\n")
    assert "must be a table" in run_err(capsys, p)
    assert "no such file" in run_err(capsys, tmp_path / "nope.toml")


def test_bad_command_line_values(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = write(tmp_path)
    assert "iterations must be an integer >= 0" in run_err(capsys, p, "-n", "-1")
    assert "seed must be an integer >= 0" in run_err(capsys, p, "--seed", "-5")


def test_other_tables_are_ignored(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "growth.toml"
    p.write_text(
        '[growth]\nr1 = 2\n\n[lsystem]\naxiom = "A"\niterations = 2\n'
        'rules = ["A -> AB", "B -> A"]\n\n[physics]\ndt = 0.001\n'
    )
    assert main(["derive", str(p)]) == 0
    assert capsys.readouterr().out == "ABA\n"
