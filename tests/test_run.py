"""`lmorph run` end to end: the run directory, metrics against the recording, overrides, errors."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from lmorph.cli import main
from lmorph.config import load_experiment
from lmorph.experiment import run_experiment
from lmorph.network import Network
from tests.helpers import RUN_FILES, assert_sums_close

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "tests" / "data" / "small_experiment.toml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "small"
    rc = main(
        [
            "run",
            str(SMALL),
            "-o",
            str(out),
            "--set",
            "learning.noise=0.001",
            "--set",
            'exploitation.fade="cosine"',
        ]
    )
    assert rc == 0
    return out


def test_every_file_exists_and_parses(run_dir):
    for name in RUN_FILES:
        assert (run_dir / name).is_file(), name
    assert not [p for p in run_dir.rglob(".*")], "temporary files left behind"
    tomllib.loads((run_dir / "config.toml").read_text())
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["seed"] == 7
    assert {
        "lmorph",
        "git_commit",
        "seed_entropy",
        "command_line",
        "started",
        "finished",
        "libraries",
    } <= set(meta)
    net = Network.load(run_dir / "network.json")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["network"] == {"masses": net.n_masses, "springs": net.n_springs}
    assert {"seed", "network", "trajectory", "training", "cycles", "blows", "lost_control"} <= set(
        metrics
    )
    assert metrics["trajectory"]["kind"] == "circle" and metrics["trajectory"]["scale"] == 4.0
    assert {c["phase"] for c in metrics["cycles"]} <= {"guided", "fade", "free"}
    for name in ("figures/network.png", "figures/trajectory.png"):
        assert (run_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (run_dir / "animation.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    html = (run_dir / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 4 and "data:image/gif;base64," in html


def test_overrides_are_applied_and_recorded(run_dir):
    config = tomllib.loads((run_dir / "config.toml").read_text())
    assert config["learning"]["noise"] == 0.001
    assert config["exploitation"]["fade"] == "cosine"
    assert config["learning"]["cycles"] == 2.0  # from the file
    assert config["trajectory"]["radius"] == 4.0  # from the default
    assert len(config["perturbation"]) == 1  # the file's list replaced the default's


def test_metrics_match_the_recording(run_dir):
    rec = np.load(run_dir / "recording.npz")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    readout = json.loads((run_dir / "readout.json").read_text())
    t, eff, target = rec["time"], rec["effector"], rec["target"]
    period = metrics["trajectory"]["period"]
    for cycle in metrics["cycles"]:
        if not cycle["complete"]:
            continue
        rows = (t >= cycle["start"] - 1e-9) & (t < cycle["start"] + period - 1e-9)
        err = np.hypot(*(eff[rows] - target[rows]).T)
        assert cycle["phase_rmse"] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-6, abs=1e-9)
        assert cycle["phase_max_error"] == pytest.approx(err.max(), rel=1e-6, abs=1e-9)
        # shape error: the distance to the nearest point of the circle, | |p - c| - r |
        center = np.array([0.0, 15.0])
        shape = np.abs(np.hypot(*(eff[rows] - center).T) - 4.0)
        assert cycle["rmse"] == pytest.approx(np.sqrt(np.mean(shape**2)), rel=1e-3, abs=1e-6)
        assert cycle["max_error"] == pytest.approx(shape.max(), rel=1e-3, abs=1e-6)
    # free running (λ = 0): the command is the readout of the recorded lengths
    w, b = np.array(readout["weights"]), np.array(readout["bias"])
    free = np.flatnonzero(rec["lam"] == 0.0)
    free = free[free < len(rec["lengths"])]
    assert free.size > 1000
    # the kernel's sum over the springs against BLAS: bounded by the sum of the absolute terms
    assert_sums_close(
        rec["commands"][free],
        rec["lengths"][free] @ w.T + b,
        np.abs(rec["lengths"][free]) @ np.abs(w).T + np.abs(b),
        w.shape[1] + 2,
    )
    # the blows of metrics.json are the file's
    assert [(b["start"], b["duration"], b["force"]) for b in metrics["blows"]] == [
        (7.0, 0.3, [5.0, 0.0])
    ]


def test_same_seed_same_metrics_bit_for_bit(tmp_path):
    outs = []
    for name in ("a", "b"):
        assert main(["run", str(SMALL), "-o", str(tmp_path / name), "--no-animation"]) == 0
        outs.append((tmp_path / name / "metrics.json").read_bytes())
        assert not (tmp_path / name / "animation.gif").exists()
    assert outs[0] == outs[1]
    assert (
        main(["run", str(SMALL), "-o", str(tmp_path / "c"), "--no-animation", "--seed", "8"]) == 0
    )
    assert (tmp_path / "c" / "metrics.json").read_bytes() != outs[0]


def test_interrupted_run_is_marked_incomplete(tmp_path):
    def stop(phase):
        if phase == "figures":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(load_experiment(SMALL), tmp_path, animation=False, on_phase=stop)
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "incomplete" and meta["error"] == "interrupted"
    assert not (tmp_path / "report.html").exists()
    assert not [p for p in tmp_path.rglob(".*")]


@pytest.mark.parametrize(
    ("text", "overrides", "needle"),
    [
        ("[learning]\nnosie = 0.1\n", [], "learning.nosie: unknown key"),
        ("[learning]\nwashout = 'many'\n", [], "learning.washout"),
        ("[trajectory]\nradius = -1\n", [], "trajectory.radius"),
        ("[physics]\ndt = 0\n", [], "physics.dt"),
        ("[learning\n", [], "invalid TOML"),
        ("seed = 1\n", ["learning.ridge"], "expected key.path=value"),
        ("seed = 1\n", ["perturbation.5.start=1"], "no such list item"),
        ("[growth.symbols]\nz = {op = 'mass'}\n", [], "growth.symbols.z"),
        ("[trajectory]\nradius = 12\n", [], "reach"),
    ],
)
def test_invalid_experiments_exit_2_with_the_key(tmp_path, capsys, text, overrides, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    args = ["run", str(path), "-o", str(tmp_path / "out"), "--no-animation"]
    for o in overrides:
        args += ["--set", o]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) <= 8


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_embedded_default_is_the_paper_example():
    packaged = ROOT / "src" / "lmorph" / "data" / "paper.toml"
    assert packaged.read_text() == (ROOT / "examples" / "paper" / "experiment.toml").read_text()
    example = load_experiment(ROOT / "examples" / "paper" / "experiment.toml")
    assert load_experiment().config == example.config


def test_docs_show_the_resolved_default_and_every_key_is_documented():
    import re

    text = (ROOT / "docs" / "experiment.md").read_text()
    block = re.search(r"resolved default.*?```toml\n(.*?)```", text, re.S).group(1)
    assert block.strip() == load_experiment().to_toml().strip()
    docs = "".join(p.read_text() for p in (ROOT / "docs").glob("*.md"))

    def keys(table, prefix=""):
        for k, v in table.items():
            if isinstance(v, dict) and not prefix.endswith("symbols"):
                yield from keys(v, f"{prefix}.{k}" if prefix else k)
            elif not prefix.startswith(("lsystem", "growth.symbols")):
                yield f"{prefix}.{k}" if prefix else k

    # each key named in code style somewhere in docs/: `key` or `key = value`
    missing = [
        k
        for k in keys(tomllib.loads(block))
        if not re.search(r"`" + re.escape(k.split(".")[-1]) + r"\b", docs)
    ]
    assert not missing, f"keys without documentation: {missing}"


def test_grow_on_an_experiment_file_grows_the_run_network(run_dir, tmp_path):
    out = tmp_path / "grown.json"
    assert main(["grow", str(SMALL), "-o", str(out)]) == 0
    grown, ran = json.loads(out.read_text()), json.loads((run_dir / "network.json").read_text())
    assert grown["masses"] == ran["masses"] and grown["springs"] == ran["springs"]
