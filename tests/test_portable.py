"""make test-portable (tests/portable.py): the variants' environments, and the busy processes of
the load variant are always ended."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests import portable

ROOT = Path(__file__).resolve().parents[1]


def test_variants_set_the_cpu_targets_and_their_own_numba_cache():
    generic = portable.variant_env("generic", {"PATH": "/bin"})
    assert generic["NUMBA_CPU_NAME"] == "generic" and generic["OPENBLAS_CORETYPE"] == "Prescott"
    haswell = portable.variant_env("haswell", {})
    assert haswell["NUMBA_CPU_NAME"] == "haswell" and haswell["OPENBLAS_CORETYPE"] == "Haswell"
    assert generic["NUMBA_CACHE_DIR"] != haswell["NUMBA_CACHE_DIR"]
    assert Path(generic["NUMBA_CACHE_DIR"]).parent == ROOT / ".numba-portable"
    assert portable.variant_env("load", {"PATH": "/bin"}) == {"PATH": "/bin"}
    makefile = (ROOT / "Makefile").read_text()
    assert "test-portable: $(STAMP)\n\t$(BIN)/python tests/portable.py" in makefile


def test_busy_processes_spin_and_are_always_ended():
    class Stop(Exception):
        pass

    with pytest.raises(Stop), portable.busy(2) as procs:
        assert len(procs) == 2
        time.sleep(0.3)
        assert all(p.poll() is None for p in procs)  # spinning
        raise Stop
    assert all(p.poll() is not None for p in procs)  # killed and waited for


def test_main_runs_the_chosen_variants_with_the_pytest_arguments(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(portable, "run", lambda name, args: calls.append((name, args)) or (0, 1.0))
    assert portable.main(["--only", "generic", "-q", "tests/test_physics.py"]) == 0
    assert calls == [("generic", ["-q", "tests/test_physics.py"])]
    calls.clear()
    monkeypatch.setattr(
        portable, "run", lambda name, args: calls.append(name) or (int(name == "load"), 1.0)
    )
    assert portable.main([]) == 1  # one variant failed
    assert calls == ["generic", "haswell", "load"]
    assert "load     FAILED (exit 1)" in capsys.readouterr().out
