"""Run directories: atomic files, the complete/incomplete marker, stale outputs removed."""

import json

import numpy as np
import pytest

from lmorph.io.report import write_report
from lmorph.io.rundir import RunDirectory


def test_complete_run_is_marked_and_files_are_whole(tmp_path):
    with RunDirectory(tmp_path / "run", {"seed": 3}) as rd:
        assert json.loads(rd.file("meta.json").read_text())["status"] == "running"
        rd.write_json("metrics.json", {"a": 1.5})
        rd.write_npz("recording.npz", x=np.arange(5.0))
    meta = json.loads((tmp_path / "run" / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["seed"] == 3 and meta["finished"]
    assert json.loads((tmp_path / "run" / "metrics.json").read_text()) == {"a": 1.5}
    assert np.load(tmp_path / "run" / "recording.npz")["x"].tolist() == [0, 1, 2, 3, 4]
    assert not [p for p in (tmp_path / "run").iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_interrupted_run_is_marked_incomplete_and_leaves_no_partial_file(tmp_path, exc):
    with pytest.raises(exc), RunDirectory(tmp_path, {}) as rd:
        rd.write_json("metrics.json", {"ok": True})
        with rd.open("report.html") as f:
            f.write("<html>half")
            raise exc("stop")
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "incomplete"
    assert meta["error"] == "interrupted" if exc is KeyboardInterrupt else "stop" in meta["error"]
    assert not (tmp_path / "report.html").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_rerun_removes_outputs_of_the_previous_run(tmp_path):
    with RunDirectory(tmp_path, {}) as rd:
        rd.write_text("animation.gif", "old")
        rd.write_text("figures/network.png", "old")
    with RunDirectory(tmp_path, {}):
        pass
    assert not (tmp_path / "animation.gif").exists()
    assert not (tmp_path / "figures" / "network.png").exists()


def test_report_is_self_contained(tmp_path):
    png = tmp_path / "f.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\nfake")
    out = tmp_path / "report.html"
    write_report(
        out,
        title="t",
        metrics={"lost_control": False, "cycles": [{"index": 0}]},
        config_toml="seed = 1\n",
        meta={"seed": 1},
        figures=[("fig", png)],
    )
    text = out.read_text()
    assert "data:image/png;base64," in text and 'src="http' not in text and "<script" not in text
    assert "control held" in text
