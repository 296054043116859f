"""Run directories never lose data (issue 12): foreign folders refused, reruns swapped in only
when complete, unique default folders, killed runs read as incomplete, no orphans left by a
killed study or evolution."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lmorph.cli import main
from lmorph.errors import OutputError
from lmorph.io.rundir import RunDirectory, run_state, unique_run_path

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "tests" / "data" / "small_experiment.toml"
LMORPH = [sys.executable, "-m", "lmorph"]


def tree(folder: Path) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(folder)): (None if p.is_dir() else p.read_bytes())
        for p in sorted(folder.rglob("*"))
    }


def run(args, capsys=None) -> tuple[int, str]:
    rc = main(["run", str(SMALL), "--no-animation", *args])
    return rc, capsys.readouterr().err if capsys else ""


@pytest.fixture(scope="module")
def complete_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "done"
    assert main(["run", str(SMALL), "--no-animation", "-o", str(out)]) == 0
    return out


def test_a_folder_that_is_not_a_run_directory_is_refused_and_kept(tmp_path, capsys):
    user = tmp_path / "thesis"
    (user / "figures").mkdir(parents=True)
    (user / "figures" / "thesis_fig1.png").write_bytes(b"\x89PNG mine")
    (user / "metrics.json").write_text('{"mine": 1}')
    before = tree(user)
    rc, err = run(["-o", str(user)], capsys)
    assert rc == 2 and str(user) in err and "--force" in err
    assert tree(user) == before
    # --force replaces it, as asked, once the new run is complete
    rc, _ = run(["-o", str(user), "--force"], capsys)
    assert rc == 0
    assert not (user / "figures" / "thesis_fig1.png").exists()
    assert json.loads((user / "meta.json").read_text())["status"] == "complete"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_failing_rerun_leaves_the_complete_run_intact(complete_run, capsys):
    before = tree(complete_run)
    rc, err = run(["-o", str(complete_run), "--set", "trajectory.radius=12"], capsys)
    assert rc == 2 and "reach" in err
    assert tree(complete_run) == before
    assert not [p for p in complete_run.parent.iterdir() if p.name.startswith(".")]


def test_an_interrupted_rerun_leaves_the_complete_run_intact(complete_run):
    from lmorph.config import load_experiment
    from lmorph.experiment import run_experiment

    before = tree(complete_run)

    def stop(phase):
        if phase == "figures":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(load_experiment(SMALL), complete_run, animation=False, on_phase=stop)
    assert tree(complete_run) == before


def test_a_rerun_replaces_the_run_only_when_complete(tmp_path):
    from lmorph.config import load_experiment
    from lmorph.experiment import run_experiment

    out = tmp_path / "r"
    assert main(["run", str(SMALL), "--no-animation", "-o", str(out)]) == 0
    seen = []

    def look(phase):  # while the rerun writes, RUN_DIR shows the old, complete run
        meta = json.loads((out / "meta.json").read_text())
        seen.append((meta["seed"], meta["status"]))

    run_experiment(load_experiment(SMALL, seed=8), out, animation=False, on_phase=look)
    assert set(seen) == {(7, "complete")}
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["seed"] == 8
    assert json.loads((out / "metrics.json").read_text())["seed"] == 8
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert not [p for p in out.rglob(".*")]


def test_a_run_directory_with_foreign_files_is_refused(complete_run, capsys, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(complete_run, copy)
    (copy / "notes.txt").write_text("mine")
    rc, err = run(["-o", str(copy)], capsys)
    assert rc == 2 and "notes.txt" in err
    assert (copy / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("target", ["", "file"])
def test_empty_path_and_file_are_refused(tmp_path, capsys, target, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if target == "file":
        Path("file").write_text("mine")
    rc, err = run(["-o", target], capsys)
    assert rc == 2 and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == ([] if target == "" else ["file"])


def test_default_run_directories_are_unique_in_one_second(tmp_path):
    when = time.time()
    a = unique_run_path(tmp_path, "paper", when)
    b = unique_run_path(tmp_path, "paper", when)
    assert a != b and a.is_dir() and b.is_dir() and b.name == a.name + "-2"


@pytest.mark.slow
def test_two_runs_started_together_get_their_own_folders(tmp_path):
    procs = [
        subprocess.Popen(
            [*LMORPH, "run", str(SMALL), "--no-animation", "--seed", str(seed)],
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for seed in (5, 6)
    ]
    outs = [p.communicate(timeout=180) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    dirs = sorted((tmp_path / "runs").iterdir())
    assert len(dirs) == 2
    seeds = set()
    for d in dirs:
        meta = json.loads((d / "meta.json").read_text())
        metrics = json.loads((d / "metrics.json").read_text())
        assert meta["status"] == "complete" and meta["seed"] == metrics["seed"]
        seeds.add(meta["seed"])
    assert seeds == {5, 6}


def test_a_second_run_into_a_folder_being_written_is_refused(tmp_path, capsys):
    with RunDirectory(tmp_path / "busy", {}) as rd:
        rc, err = run(["-o", str(rd.path)], capsys)
        assert rc == 2 and "another lmorph run is writing" in err
        assert run_state(rd.path).status == "running"
    assert run_state(tmp_path / "busy").status == "complete"


def test_a_stale_running_status_reads_as_killed(tmp_path, capsys):
    folder = tmp_path / "killed"
    folder.mkdir()
    meta = {"lmorph": "0", "status": "running", "pid": 1, "host": "h", "started": "t"}
    (folder / "meta.json").write_text(json.dumps(meta))
    (folder / "network.json").write_text((ROOT / "tests" / "data" / "net.json").read_text())
    state = run_state(folder)
    assert state.status == "killed" and not state.complete
    assert "killed" in state.describe()
    assert main(["show", str(folder / "network.json")]) == 0
    assert "lmorph: warning" in capsys.readouterr().err
    # a rerun into it is allowed (it is a run directory nobody writes)
    rc, _ = run(["-o", str(folder)], capsys)
    assert rc == 0 and run_state(folder).complete


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_run_is_recognisable(tmp_path, sig):
    out = tmp_path / "r"
    proc = subprocess.Popen(
        [*LMORPH, "run", str(SMALL), "-o", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while not (out / "network.json").exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    state = run_state(out)
    if state.complete:  # pragma: no cover (the run outran the signal)
        pytest.skip("the run finished before the signal")
    if sig == signal.SIGTERM:
        assert proc.returncode == 143 and "Traceback" not in err
        assert state.status == "incomplete" and state.meta["error"] == "interrupted"
    else:
        assert state.status == "killed"
        # a rerun into it replaces it (temporary files a SIGKILL left behind included)
        assert main(["run", str(SMALL), "--no-animation", "-o", str(out)]) == 0
        assert run_state(out).complete
        assert not [p for p in out.rglob(".*")]


def test_unwritable_parent_is_an_output_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="file"), RunDirectory(blocker / "run", {}):
        pass


# ------------------------------------------------------------------ no orphans
def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            children.setdefault(int(fields[1]), []).append(int(entry))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("command", "sig"),
    [
        (["study", str(ROOT / "examples" / "study" / "small.toml")], signal.SIGKILL),
        (["study", str(ROOT / "examples" / "study" / "small.toml")], signal.SIGTERM),
        (["evolve", str(ROOT / "examples" / "evolve" / "small.toml")], signal.SIGKILL),
    ],
    ids=["study-SIGKILL", "study-SIGTERM", "evolve-SIGKILL"],
)
def test_a_killed_study_or_evolution_leaves_no_process_behind(tmp_path, command, sig):
    proc = subprocess.Popen(
        [*LMORPH, *command, "-o", str(tmp_path / "out"), "--workers", "2", "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    seen: set[int] = set()
    while time.time() < deadline and proc.poll() is None:
        seen |= _descendants(proc.pid)
        if len(seen) >= 3 and (tmp_path / "out").exists():  # 2 workers, the resource tracker
            break
        time.sleep(0.1)
    assert proc.poll() is None, proc.stderr.read()
    time.sleep(1.0)  # let the workers start evaluating
    seen |= _descendants(proc.pid)
    proc.send_signal(sig)
    proc.communicate(timeout=60)
    deadline = time.time() + 20
    while time.time() < deadline and any(_alive(p) for p in seen):
        time.sleep(0.2)
    left = [p for p in seen if _alive(p)]
    for p in left:  # do not leave them to the next test
        with contextlib.suppress(OSError):
            os.kill(p, signal.SIGKILL)
    assert not left, f"processes left behind after {sig.name}: {left}"
    if sig == signal.SIGTERM:
        assert proc.returncode == 143


def test_a_rerun_into_the_current_folder_is_refused(complete_run, tmp_path, capsys, monkeypatch):
    import shutil

    copy = tmp_path / "here"
    shutil.copytree(complete_run, copy)
    before = tree(copy)
    monkeypatch.chdir(copy)
    rc, err = run(["-o", "."], capsys)
    assert rc == 2 and "current folder" in err
    assert tree(copy) == before
