"""lmorph study: the same rows on every executor, resume after a kill, results-file repair,
study-file errors, the command line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from lmorph.cli import main
from lmorph.errors import ConfigError
from lmorph.study import (
    ResultsLog,
    load_study,
    make_executor,
    network_seeds,
    plan,
    read_rows,
    run_study,
)

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "examples" / "study" / "small.toml"
# two networks per family: 6 rows, closed loop and both benchmarks
TINY = ["study.networks=2"]


def _clean(rows):
    """Rows without their wall time, by task id."""
    return {r["task"]: {k: v for k, v in r.items() if k != "time_s"} for r in rows}


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    res = run_study(load_study(SMALL, overrides=TINY), out, progress=False)
    return _clean(res.rows)


@pytest.mark.slow  # its fixture runs the module's serial study
def test_rows_and_outputs(serial_rows, tmp_path):
    assert len(serial_rows) == 6
    for task, row in serial_rows.items():
        variant, family, index = task.split("/")
        assert (row["variant"], row["family"], row["index"]) == (variant, family, int(index))
        assert row["masses"] and row["springs"]
        assert {"success", "free_rel_rmse", "narma10_nmse", "volterra_nmse"} <= row.keys()
    # matched one for one: random networks have their grown partner's counts and seed
    for i in range(2):
        g = serial_rows[f"default/grown/{i:05d}"]
        for fam in ("delaunay", "uniform"):
            r = serial_rows[f"default/{fam}/{i:05d}"]
            assert (r["masses"], r["springs"], r["seed"]) == (g["masses"], g["springs"], g["seed"])
            assert r["network_seed"] is not None


def test_seeds_from_seedsequence_spawn():
    study = load_study(SMALL, overrides=TINY)
    # 63-bit words of the stream "study.network", one index per network
    seeds = [
        int(
            np.random.SeedSequence(11, spawn_key=(zlib.crc32(b"study.network"), i)).generate_state(
                1, dtype=np.uint64
            )[0]
        )
        & (2**63 - 1)
        for i in range(2)
    ]
    assert network_seeds(11, 2) == seeds
    assert max(seeds) >= 2**32  # full width
    tasks = plan(study)
    assert len({t.task for t in tasks}) == len(tasks) == 6
    assert sorted({t.seed for t in tasks}) == sorted(seeds)
    # more networks keep the first ones' seeds
    assert network_seeds(11, 5)[:2] == seeds


@pytest.mark.slow
def test_same_rows_with_processes(serial_rows, tmp_path):
    with make_executor(workers=2) as (ex, where):
        assert "processes" in where
        res = run_study(load_study(SMALL, overrides=TINY), tmp_path, executor=ex, progress=False)
    assert _clean(res.rows) == serial_rows


@pytest.mark.slow
def test_same_rows_on_dask(serial_rows, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=2,
        processes=False,
        host="127.0.0.1",
        protocol="tcp",
        dashboard_address=":0",
    ) as cluster:
        with make_executor(scheduler=cluster.scheduler_address) as (ex, where):
            assert "Dask" in where
            res = run_study(
                load_study(SMALL, overrides=TINY), tmp_path, executor=ex, progress=False
            )
    assert _clean(res.rows) == serial_rows


@pytest.mark.slow
def test_resume_skips_finished_rows(serial_rows, tmp_path):
    study = load_study(SMALL, overrides=TINY)
    seen = []

    class Stop(Exception):
        pass

    def stop_after_two(row):
        seen.append(row["task"])
        if len(seen) == 2:
            raise Stop

    with pytest.raises(Stop):
        run_study(study, tmp_path, progress=False, on_row=stop_after_two)
    assert list(read_rows(tmp_path / "results.jsonl")) == seen
    again = []
    res = run_study(study, tmp_path, progress=False, on_row=lambda r: again.append(r["task"]))
    assert res.resumed == 2 and res.ran == 4 and not set(again) & set(seen)
    assert _clean(res.rows) == serial_rows
    assert (tmp_path / "summary.json").exists() and (tmp_path / "report.html").exists()
    page = (tmp_path / "report.html").read_text()
    assert "data:image/png;base64," in page and "<script" not in page


@pytest.mark.slow
def test_killed_run_resumes_with_every_row_once(serial_rows, tmp_path):
    """SIGKILL a real `lmorph study` process after some rows, add a torn last line as a write
    cut short would leave it, rerun: every task exactly once, the rows of an unbroken run."""
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "lmorph",
        "study",
        str(SMALL),
        "-o",
        str(out),
        "--workers",
        "1",
        "--no-progress",
        "--set",
        TINY[0],
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    results = out / "results.jsonl"
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if results.exists() and results.read_bytes().count(b"\n") >= 2:
                break
            time.sleep(0.02)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = read_rows(results)
    assert 2 <= len(done) < 6, "the run should have been killed midway"
    with open(results, "ab") as f:
        f.write(b'{"task": "default/uniform/00001", "variant": "def')
    assert (
        main(
            [
                "study",
                str(SMALL),
                "-o",
                str(out),
                "--workers",
                "1",
                "--no-progress",
                "--set",
                TINY[0],
            ]
        )
        == 0
    )
    lines = results.read_bytes().split(b"\n")
    assert lines[-1] == b""
    tasks = [json.loads(line)["task"] for line in lines[:-1]]
    assert sorted(tasks) == sorted(serial_rows) and len(tasks) == len(set(tasks))
    assert _clean(read_rows(results).values()) == serial_rows


def test_results_file_repair_and_errors(tmp_path):
    p = tmp_path / "results.jsonl"
    p.write_bytes(b'{"task": "a", "x": 1}\n{"task": "b", "x": 2}\n{"task": "c"')
    assert list(read_rows(p)) == ["a", "b"]
    assert p.read_bytes().endswith(b'"c"')  # read only: untouched
    with ResultsLog(p) as log:
        assert p.read_bytes() == b'{"task": "a", "x": 1}\n{"task": "b", "x": 2}\n'
        log.append({"task": "c", "x": 3})
        with pytest.raises(ValueError, match="already"):
            log.append({"task": "a"})
    assert list(read_rows(p)) == ["a", "b", "c"]
    p.write_bytes(b'{"task": "a"}\nnot json\n{"task": "b"}\n')
    with pytest.raises(ConfigError, match="line 2"):
        read_rows(p)
    p.write_bytes(b'{"task": "a"}\n{"task": "a"}\n')
    with pytest.raises(ConfigError, match="twice"):
        read_rows(p)


def test_other_study_in_same_folder_is_refused(tmp_path):
    run_study(
        load_study(
            SMALL,
            overrides=[
                "study.networks=1",
                "study.families=['grown']",
                "study.evaluations=['narma10']",
            ],
        ),
        tmp_path,
        progress=False,
    )
    other = load_study(
        SMALL,
        overrides=[
            "study.networks=1",
            "study.families=['grown']",
            "study.evaluations=['volterra']",
        ],
    )
    with pytest.raises(ConfigError, match="different study"):
        run_study(other, tmp_path, progress=False)


def test_study_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[study]\nnetworks = 0\nfamilys = ['grown']\n")
    with pytest.raises(ConfigError) as exc:
        load_study(bad)
    msg = str(exc.value)
    assert f"{bad}: study.networks" in msg and f"{bad}: study.familys: unknown key" in msg
    bad.write_text("[study]\nfamilies = ['delaunay']\n")
    with pytest.raises(ConfigError, match="must include 'grown'"):
        load_study(bad)
    bad.write_text("[[variant]]\nname = 'v1'\nset = ['learning.nosie=1']\n")
    with pytest.raises(ConfigError, match=r"variant 'v1'.*learning.nosie: unknown key"):
        load_study(bad)
    bad.write_text("[study]\nexperiment = 'missing.toml'\n")
    with pytest.raises(ConfigError, match=r"study.experiment: .*missing.toml: no such file"):
        load_study(bad)


def test_variants_and_base_file(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text("[learning]\nnoise = 0.01\n")
    f = tmp_path / "s.toml"
    f.write_text(
        "[study]\nexperiment = 'base.toml'\nnetworks = 1\n"
        "[experiment.exploitation]\nfree_cycles = 3.5\n"
        "[[variant]]\nname = 'paper'\n"
        "[[variant]]\nname = 'it7'\nset = ['lsystem.iterations=7']\n"
    )
    study = load_study(f)
    assert list(study.variants) == ["paper", "it7"]
    for table in study.variants.values():
        assert table["learning"]["noise"] == 0.01
        assert table["exploitation"]["free_cycles"] == 3.5
    assert study.variants["it7"]["lsystem"]["iterations"] == 7
    assert [t.task for t in plan(study)][:3] == [
        "paper/grown/00000",
        "paper/delaunay/00000",
        "paper/uniform/00000",
    ]


def test_answer_study_file_is_valid():
    study = load_study(ROOT / "examples" / "study" / "grown_vs_random.toml")
    assert study.settings.networks >= 100
    assert set(study.settings.families) == {"grown", "delaunay", "uniform"}
    big = load_study(ROOT / "examples" / "study" / "grown_vs_delaunay_1000.toml")
    assert big.settings.networks * len(big.settings.families) == 1000


def test_cli_errors(tmp_path, capsys, monkeypatch):
    assert main(["study", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["study", str(SMALL), "--workers", "0", "-o", str(tmp_path / "o")]) == 2
    assert "--workers 0" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if Dask were not installed
    assert (
        main(["study", str(SMALL), "--scheduler", "tcp://127.0.0.1:1", "-o", str(tmp_path / "o")])
        == 2
    )
    err = capsys.readouterr().err
    assert "pip install 'lmorph[dask]'" in err and err.count("\n") == 1


def test_a_variant_makes_its_random_networks_its_own_way(tmp_path):
    # [variant.random] over the study's [random]: that variant's random families only
    f = tmp_path / "s.toml"
    f.write_text(
        "[study]\nnetworks = 1\nfamilies = ['grown', 'uniform']\nevaluations = ['closed_loop']\n"
        "[random]\nmin_distance = 0.3\n"
        "[[variant]]\nname = 'plain'\n"
        "[[variant]]\nname = 'stiff'\n[variant.random]\nsprings = { k1 = [50.0, 60.0] }\n"
    )
    study = load_study(f)
    specs = {t.task: t for t in plan(study)}
    assert specs["plain/uniform/00000"].random == study.file.random
    stiff = specs["stiff/uniform/00000"].random
    assert stiff.springs.k1 == (50.0, 60.0) and stiff.min_distance == 0.3  # merged over
    assert study.resolved()["variant_random"]["stiff"]["springs"]["k1"] == [50.0, 60.0]
    # the fingerprint follows it; a file without variant randoms keeps its old fingerprint
    f2 = tmp_path / "s2.toml"
    f2.write_text(f.read_text().replace("k1 = [50.0, 60.0]", "k1 = [40.0, 60.0]"))
    assert load_study(f2).fingerprint != study.fingerprint
    assert load_study(SMALL).fingerprint == "0973239b3d5dc403"
    f2.write_text(f.read_text().replace("k1 = [50.0, 60.0]", "k1 = [60.0, 50.0]"))
    with pytest.raises(ConfigError, match=r"variant 'stiff': random.*springs.k1"):
        load_study(f2)


@pytest.mark.slow
def test_contrasts_compare_two_groups(tmp_path):
    from lmorph.study.stats import compare_binary, holm

    f = tmp_path / "s.toml"
    base = (
        "[study]\nnetworks = 2\nfamilies = ['grown', 'delaunay']\nevaluations = ['closed_loop']\n"
        "contrasts = [['long/grown', 'paper/grown'], ['long/grown', 'paper/delaunay']]\n"
        "primary = [['long/grown', 'paper/grown'], ['long/grown', 'long/delaunay']]\n"
        "[experiment]\nperturbation = []\ntrajectory = { period = 4.0, radius = 2.0 }\n"
        "learning = { cycles = 1.0 }\nexploitation = { free_cycles = 1.0 }\n"
        "[[variant]]\nname = 'paper'\n"
        "[[variant]]\nname = 'long'\n"
        "set = ['growth.symbols.b.r1=5.0', 'growth.symbols.b.r2=12.0']\n"
    )
    f.write_text(base)
    study = load_study(f)
    # contrasts are analysis: the rows (and the fingerprint) do not depend on them
    f.write_text(base.replace("contrasts = [[", "contrasts = [['paper/grown', 'long/grown'], ["))
    assert load_study(f).fingerprint == study.fingerprint
    res = run_study(study, tmp_path / "out", progress=False, report=True)
    contrasts = res.summary["contrasts"]
    assert [(c["variant"], c["grown_vs"]) for c in contrasts][::7] == [
        ("long/grown", "paper/grown"),
        ("long/grown", "paper/delaunay"),
    ]
    rows = res.rows

    def successes(group):
        v, fam = group.split("/")
        return sum(r["success"] for r in rows if r["variant"] == v and r["family"] == fam)

    first = next(c for c in contrasts if c["metric"] == "success")
    want = compare_binary(successes("long/grown"), 2, successes("paper/grown"), 2)
    assert first["p"] == want["p"] and first["difference"] == want["difference"]
    assert [c["p_holm"] for c in contrasts] == holm([c["p"] for c in contrasts])
    assert all(c["favours"] in ("neither", c["variant"], c["grown_vs"]) for c in contrasts)
    assert "Contrasts" in (tmp_path / "out" / "report.html").read_text()
    # the pre-registered primary family: its own Holm, the designs, the power of each test
    fam = res.summary["primary"]
    assert [(t["design"], t["n"]) for t in fam["tests"]] == [("unpaired", 2), ("paired", 2)]
    assert fam["tests"][0]["p"] == first["p"] and fam["alpha"] == 0.01
    assert [t["p_holm"] for t in fam["tests"]] == holm([t["p"] for t in fam["tests"]])
    assert all(0 <= t["power"] <= 1 and t["n_needed"] > 2 for t in fam["tests"])
    assert 0 <= first["power"] <= 1  # secondary rate tests state theirs too
    assert "Primary family (pre-registered)" in (tmp_path / "out" / "report.html").read_text()
    for bad, needle in (
        ("[['paper/grown', 'nope/grown']]", r"contrasts\[0\]: 'nope/grown' is not a group"),
        ("[['paper/grown', 'paper/uniform']]", r"'paper/uniform' is not a group"),
        ("[['paper/grown', 'paper/grown']]", "with itself"),
    ):
        f.write_text(base.replace(base.split("contrasts = ")[1].split("\n")[0], bad))
        with pytest.raises(ConfigError, match=needle):
            load_study(f)
