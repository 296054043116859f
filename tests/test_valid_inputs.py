"""Every valid input the docs describe is accepted (issue 12): every trajectory kind from a file
and from --set, CSV trajectories relative to the experiment file, every run directory's
config.toml and the resolved default of docs/experiment.md rerun as they are."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from lmorph.cli import main
from lmorph.config import build_experiment, load_experiment
from lmorph.control import TRAJECTORY_KINDS, TrajectorySection, make_trajectory
from lmorph.errors import TrajectoryError

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "tests" / "data" / "small_experiment.toml"
KINDS = [k for k in TRAJECTORY_KINDS if k != "csv"]


def circle_csv(path: Path, n: int = 32, header: str = "x,y") -> Path:
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rows = [f"{4 * np.cos(p):.9f},{15 + 4 * np.sin(p):.9f}" for p in phi]
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_from_a_file(tmp_path, kind):
    f = tmp_path / "e.toml"
    f.write_text(f"[trajectory]\nkind = '{kind}'\n")
    exp = load_experiment(f)
    assert exp.config.trajectory.kind == kind
    assert exp.trajectory().kind == kind
    back = tmp_path / "config.toml"
    back.write_text(exp.to_toml())
    assert load_experiment(back).config == exp.config


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_from_set(kind):
    exp = load_experiment(overrides=[f"trajectory.kind={kind}"])
    assert exp.config.trajectory.kind == kind
    assert build_experiment(None, overrides=[f'trajectory.kind="{kind}"']).config == exp.config
    assert TrajectorySection.used_keys(kind) >= set(exp.config.trajectory.model_dump())


def test_csv_relative_to_the_experiment_file(tmp_path, monkeypatch):
    (tmp_path / "paths").mkdir()
    circle_csv(tmp_path / "paths" / "circle.csv")
    f = tmp_path / "exp" / "e.toml"
    f.parent.mkdir()
    f.write_text(SMALL.read_text() + "\n[trajectory]\nkind = 'csv'\nfile = '../paths/circle.csv'\n")
    monkeypatch.chdir(ROOT)  # elsewhere: the path is the file's, not the working folder's
    exp = load_experiment(f)
    traj = exp.trajectory()
    assert traj.kind == "csv" and traj.scale == pytest.approx(4.0, rel=1e-3)
    # and the whole run from the command line, with its config.toml rerunning as it is
    out = tmp_path / "run"
    assert main(["run", str(f), "-o", str(out), "--no-animation"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["trajectory"]["kind"] == "csv"
    rerun = load_experiment(out / "config.toml")  # the CSV is found from the run directory too
    assert np.array_equal(rerun.trajectory().knots, traj.knots)
    assert Path(rerun.config.trajectory.file).is_absolute()


def test_csv_from_set(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    circle_csv(tmp_path / "c.csv", header="# a circle")
    exp = load_experiment(overrides=["trajectory.kind=csv", "trajectory.file=c.csv"])
    assert exp.trajectory().kind == "csv"


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"\xff\xfe1,2\n", "not UTF-8"),
        (b"x,y\n1,2\n3,4\n", "at least 4"),
        (b"x,y\n1,2\n3,4\n5,6\n7\n", "row 5"),
        (b"x,y\n1,2\n3,4\n5,six\n7,8\n", "column 2"),
        (b"x,y,z\n1,2,3\n3,4,5\n5,6,7\n7,8,9\n", "first must be 't'"),
        (b"t,x\n1,2,3\n2,4,5\n3,6,7\n4,8,9\n", "header"),
        (b"1,1\n1,1\n1,1\n2,2\n1,1\n", "coincide"),
        (b"1,1\n2,2\n3,1\n1,1\n", "4 different points"),
    ],
)
def test_csv_problems_are_named(tmp_path, content, needle):
    f = tmp_path / "t.csv"
    f.write_bytes(content)
    sec = TrajectorySection(kind="csv", file=str(f))
    with pytest.raises(TrajectoryError, match=re.escape(needle)) as info:
        make_trajectory(sec)
    assert str(f) in str(info.value)


def test_missing_csv_is_named(tmp_path):
    with pytest.raises(TrajectoryError, match=r"trajectory.file: .*: no such file"):
        make_trajectory(TrajectorySection(kind="csv", file=str(tmp_path / "nope.csv")))


def test_the_resolved_default_of_the_docs_reruns_as_it_is(tmp_path):
    text = (ROOT / "docs" / "experiment.md").read_text()
    block = re.search(r"resolved default.*?```toml\n(.*?)```", text, re.S).group(1)
    f = tmp_path / "default.toml"
    f.write_text(block)
    assert load_experiment(f).config == load_experiment().config


def test_a_run_directory_config_reruns_to_the_same_metrics(tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    args = ["--no-animation", "--set", "trajectory.kind=ellipse"]
    assert main(["run", str(SMALL), "-o", str(first), *args]) == 0
    assert main(["run", str(first / "config.toml"), "-o", str(second), "--no-animation"]) == 0
    assert (first / "metrics.json").read_bytes() == (second / "metrics.json").read_bytes()
    assert (first / "config.toml").read_text() == (second / "config.toml").read_text()


def test_the_one_bounded_reader_names_path_and_key(tmp_path, monkeypatch):
    # lmorph.io.fileio.read_text serves the TOML, CSV and network readers: each failure is the
    # caller's error class, one line, naming the path (after the key when one is given)
    from lmorph import limits
    from lmorph.errors import ConfigError
    from lmorph.io.fileio import read_text

    good = tmp_path / "a.txt"
    good.write_text("1,2\n", encoding="utf-8")
    assert read_text(good, "CSV file", TrajectoryError) == "1,2\n"
    bad = tmp_path / "b.txt"
    bad.write_bytes(b"\xff\xfe1")
    cases = [
        (tmp_path / "nope.csv", "nope.csv: no such file"),
        (tmp_path, "is a folder, not a CSV file"),
        (bad, "b.txt: not UTF-8 text"),
    ]
    for path, message in cases:
        with pytest.raises(TrajectoryError, match=r"^trajectory\.file: .*" + message):
            read_text(path, "CSV file", TrajectoryError, key="trajectory.file")
    monkeypatch.setattr(limits, "MAX_TEXT_FILE_BYTES", 3)
    with pytest.raises(ConfigError, match=r"a\.txt: 4 bytes, more than lmorph\.limits\."):
        read_text(good, "TOML file", ConfigError)
