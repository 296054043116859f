"""lmorph studio without a browser: the command, security checks, error mapping, cancellation.

One server (a child process on 127.0.0.1, port 0) serves the whole module; requests are made with
http.client so that the Host and Origin headers can be set freely.
"""

from __future__ import annotations

import contextlib
import http.client
import json
import math
import os
import re
import shutil
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")
pytest.importorskip("tomlkit")

from lmorph.studio import core
from lmorph.studio.server import is_loopback, own_names
from lmorph.studio.testing import studio_process
from lmorph.studio.tomlmap import key_lines, locate

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "examples" / "paper"


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("studio")
    root = base / "root"
    shutil.copytree(PAPER, root / "examples" / "paper")
    (base / "outside.txt").write_text("secret\n")
    (base / "outside").mkdir()
    (root / "link-out.txt").symlink_to(base / "outside.txt")
    (root / "link-dir").symlink_to(base / "outside", target_is_directory=True)
    (root / "link-in.toml").symlink_to(root / "examples" / "paper" / "grammar.toml")
    return root


@pytest.fixture(scope="module")
def studio(root: Path):
    with studio_process(root) as s:
        yield s


def request(
    studio,
    method: str,
    path: str,
    body: object = None,
    *,
    host: str | None = None,
    headers: dict[str, str] | None = None,
    timeout: float = 60.0,
    token: bool = True,
) -> tuple[int, dict]:
    conn = http.client.HTTPConnection("127.0.0.1", studio.port, timeout=timeout)
    hdrs = {"Host": host or f"127.0.0.1:{studio.port}", **(studio.headers if token else {})}
    data = None
    if body is not None:
        data = json.dumps(body).encode()
        hdrs["Content-Type"] = "application/json"
    hdrs.update(headers or {})
    conn.request(method, path, body=data, headers=hdrs)
    r = conn.getresponse()
    raw = r.read()
    conn.close()
    try:
        return r.status, json.loads(raw)
    except ValueError:
        return r.status, {"raw": raw.decode("utf-8", "replace")}


# ------------------------------------------------------------------------------ the command
def test_first_line_is_the_url_and_binds_loopback(studio) -> None:
    first = studio.stdout[0].rstrip("\n")
    m = re.fullmatch(r"lmorph studio: http://127\.0\.0\.1:(\d+)/\?token=([A-Za-z0-9_-]+)", first)
    assert m is not None, first
    assert int(m.group(1)) == studio.port and len(m.group(2)) >= 40  # token_urlsafe(32)
    # the listening socket is bound to 127.0.0.1 only (/proc/net/tcp: address:port in hex)
    listening = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if Path(table).exists():
            for row in Path(table).read_text().splitlines()[1:]:
                local, state = row.split()[1], row.split()[3]
                addr, port = local.rsplit(":", 1)
                if state == "0A" and int(port, 16) == studio.port:
                    listening.append(addr)
    if Path("/proc/net/tcp").exists():
        assert listening == ["0100007F"], listening  # 127.0.0.1, little-endian hex


def test_loopback_and_own_names() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.0.2.1")
    assert own_names("127.0.0.1") >= {"127.0.0.1", "localhost", "[::1]"}
    assert "evil.example" not in own_names("127.0.0.1")


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lmorph", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=60,
        check=False,
    )


@pytest.mark.parametrize(
    "args", [["--help"], ["simulate", "--help"], ["evolve", "--help"], ["tasks", "--help"]]
)
def test_help_imports_no_heavy_library(args: list[str]) -> None:
    # issue 13: `lmorph --help` answers at once (no Numba, SciPy, matplotlib, server stack)
    code = (
        "import sys\n"
        "from lmorph.cli import main\n"
        f"try:\n    main({args!r})\nexcept SystemExit:\n    pass\n"
        "mods = ('starlette', 'uvicorn', 'tomlkit', 'lmorph.studio', 'numba', 'scipy',\n"
        "        'matplotlib', 'numpy')\n"
        "bad = [m for m in mods if m in sys.modules]\n"
        "print('LOADED', bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "usage: lmorph" in out.stdout
    assert "LOADED []" in out.stdout


def test_without_the_extra_it_says_how_to_install(monkeypatch, capsys) -> None:
    from lmorph import cli
    from lmorph.commands import studio as cmd

    monkeypatch.setattr(cmd, "missing_modules", lambda: ["starlette"])
    assert cli.main(["studio", "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'lmorph[studio]'" in err and err.startswith("lmorph: error:")


def test_file_outside_the_root_and_busy_port_exit_2(studio, root: Path, tmp_path: Path) -> None:
    outside = tmp_path / "x.toml"
    outside.write_text("")
    r = run_cli("studio", "--no-browser", "--root", str(root), str(outside))
    assert r.returncode == 2 and "outside the root" in r.stderr
    r = run_cli("studio", "--no-browser", "--root", str(root), "--port", str(studio.port))
    assert r.returncode == 2 and "cannot listen" in r.stderr and r.stdout == ""


# ------------------------------------------------------------------------------ the token
def raw(studio, path: str, headers: dict[str, str]) -> http.client.HTTPResponse:
    conn = http.client.HTTPConnection("127.0.0.1", studio.port, timeout=30)
    conn.request("GET", path, headers={"Host": f"127.0.0.1:{studio.port}", **headers})
    r = conn.getresponse()
    r.body = r.read()  # type: ignore[attr-defined]
    conn.close()
    return r


def test_every_route_needs_the_token(studio) -> None:
    routes = [
        ("GET", "/api/info", None),
        ("GET", "/api/files?path=", None),
        ("GET", "/api/file?path=examples/paper/grammar.toml", None),
        ("GET", "/api/default", None),
        ("GET", "/api/open?path=examples", None),
        ("GET", "/api/jobs/j1/events", None),
        ("POST", "/api/validate", {"text": "", "source": "x.toml"}),
        ("POST", "/api/file", {"path": "t.toml", "text": "x", "overwrite": True}),
        ("POST", "/api/derive", {"text": "", "source": "x.toml"}),
        ("POST", "/api/run", {"text": "", "source": "x.toml"}),
        ("POST", "/api/runfile", {"text": "", "source": "x.toml", "out": "o"}),
        ("POST", "/api/cancel", {"channel": "run"}),
    ]
    for method, path, body in routes:
        status, answer = request(studio, method, path, body, token=False)
        assert status == 403, (path, status)
        assert "no token" in answer["errors"][0]["message"]
        wrong = {"Authorization": "token " + "x" * 43}
        status, answer = request(studio, method, path, body, token=False, headers=wrong)
        assert status == 403 and "wrong token" in answer["errors"][0]["message"], path
    status, answer = request(studio, "GET", f"/api/info?token={studio.token}x", token=False)
    assert status == 403
    # the page without it says where to find it; the static scripts need none
    r = raw(studio, "/", {})
    assert r.status == 403 and b"?token=" in r.body  # type: ignore[attr-defined]
    assert raw(studio, "/static/app.js", {}).status == 200


def test_the_first_load_sets_a_strict_httponly_cookie(studio) -> None:
    r = raw(studio, f"/?token={studio.token}", {})
    assert r.status == 200
    cookie = r.getheader("set-cookie")
    assert cookie.startswith(f"lmorph-studio-token-{studio.port}={studio.token};")
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie and "Path=/" in cookie
    jar = cookie.split(";")[0]
    assert raw(studio, "/api/info", {"Cookie": jar}).status == 200
    other_port = jar.replace(f"-{studio.port}=", f"-{studio.port + 1}=")
    assert raw(studio, "/api/info", {"Cookie": other_port}).status == 403
    assert raw(studio, "/api/info", {"Authorization": f"token {studio.token}"}).status == 200
    # answers with a header or cookie set no cookie
    assert raw(studio, "/api/info", {"Cookie": jar}).getheader("set-cookie") is None


def test_get_routes_refuse_cross_site_fetches(studio) -> None:
    for site in ("cross-site", "same-site"):
        status, body = request(studio, "GET", "/api/info", headers={"Sec-Fetch-Site": site})
        assert status == 403 and "Sec-Fetch-Site" in body["errors"][0]["message"], site
    for site in ("same-origin", "none"):
        assert request(studio, "GET", "/api/info", headers={"Sec-Fetch-Site": site})[0] == 200
    # a link followed from elsewhere still opens the page (the token decides)
    nav = {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate"}
    assert raw(studio, f"/?token={studio.token}", nav).status == 200
    assert raw(studio, "/", nav).status == 403


@pytest.mark.slow
def test_token_options(root: Path) -> None:
    with studio_process(root, args=["--token", "my-secret-token"]) as s:
        assert s.stdout[0].rstrip() == f"lmorph studio: {s.url}?token=my-secret-token"
        assert raw(s, "/api/info", {"Authorization": "token my-secret-token"}).status == 200
        assert raw(s, "/api/info", {}).status == 403
    with studio_process(root, args=["--no-token"]) as s:
        assert s.token is None and s.stdout[0].rstrip() == f"lmorph studio: {s.url}"
        assert raw(s, "/api/info", {}).status == 200
        time.sleep(0.2)
        assert "warning: --no-token" in "".join(s.stderr)
    r = run_cli("studio", "--no-browser", "--root", str(root), "--token", "a b")
    assert r.returncode == 2 and "--token" in r.stderr
    r = run_cli("studio", "--no-browser", "--token", "abcdefgh", "--no-token")
    assert r.returncode == 2


def test_writes_only_toml_never_dot_paths_and_keep_the_mode(studio, root: Path) -> None:
    for path in (
        "Makefile",
        "conftest.py",
        "notes.txt",
        ".git/hooks/pre-commit",
        ".x.toml",
        ".hidden/a.toml",
        "a/.b/c.toml",
    ):
        body = {"path": path, "text": "boom", "overwrite": True}
        status, _ = request(studio, "POST", "/api/file", body)
        assert status == 403, path
        assert not (root / path).exists(), path
    (root / ".git").mkdir(exist_ok=True)
    (root / "hooks.toml").symlink_to(root / ".git" / "x.toml")  # a link into a dot-path
    status, _ = request(
        studio, "POST", "/api/file", {"path": "hooks.toml", "text": "x", "overwrite": True}
    )
    assert status == 403 and not (root / ".git" / "x.toml").exists()
    tool = root / "tool.toml"
    tool.write_text("a = 1\n")
    os.chmod(tool, 0o750)
    body = {"path": "tool.toml", "text": "a = 2\n", "overwrite": True}
    assert request(studio, "POST", "/api/file", body)[0] == 200
    assert tool.read_text() == "a = 2\n" and stat.S_IMODE(tool.stat().st_mode) == 0o750


def test_runs_write_only_new_folders(studio, root: Path) -> None:
    (root / "mine").mkdir(exist_ok=True)
    for out in ("mine", ".runs/a", "examples/paper"):
        body = {"text": SHORT, "source": "s.toml", "out": out}
        for route in ("/api/run", "/api/runfile"):  # a run; a study or evolution file's run
            status, answer = request(studio, "POST", route, body)
            assert status in (403, 409), (route, out, status, answer)
    status, answer = request(studio, "POST", "/api/runfile", {"text": SHORT, "source": "s.toml"})
    assert status == 400 and "out: the folder to write is needed" in answer["errors"][0]["message"]
    assert sorted(p.name for p in (root / "examples" / "paper").iterdir()) == sorted(
        p.name for p in PAPER.iterdir()
    )


@pytest.mark.slow
def test_validation_is_bounded_and_superseded_per_tab(studio) -> None:
    status, body = request(
        studio, "POST", "/api/validate", {"text": "#" * 600_000, "source": "big.toml"}
    )
    assert status == 413 and "KiB" in body["errors"][0]["message"]
    slow = "a = [" + ",".join(["1"] * 80_000) + "]\n"  # about 0.5 s to read as TOML
    out: dict[str, tuple] = {}

    def post(name: str, client: str, text: str) -> None:
        body = {"text": text, "source": f"{name}.toml", "client": client}
        out[name] = request(studio, "POST", "/api/validate", body)

    threads = []
    for name, client, text in (
        ("a1", "A", slow),
        ("a2", "A", slow),
        ("b", "B", slow),
        ("a3", "A", "seed = 1\n"),
    ):
        t = threading.Thread(target=post, args=(name, client, text))
        t.start()
        threads.append(t)
        time.sleep(0.05)
    for t in threads:
        t.join(60)
    # a2 waited behind a1 and was superseded by a3 of the same tab; B's was left alone
    assert out["a2"] == (
        409,
        {"cancelled": True, "reason": "superseded by a newer validation of this tab"},
    )
    assert out["a1"][0] == 200 and out["b"][0] == 200 and out["a3"][0] == 200
    assert out["a3"][1]["ok"] and out["a3"][1]["kind"] == "experiment"


def test_workers_run_under_the_memory_limit(tmp_path: Path) -> None:
    code = (
        "import os; os.environ['LMORPH_MAX_MEMORY'] = '200M'\n"
        "from lmorph.studio.worker import limit_memory\n"
        "cap = limit_memory()\n"
        "small = bytearray(100 * 2**20)\n"
        "try:\n    big = bytearray(400 * 2**20)\nexcept MemoryError:\n    print('REFUSED', cap)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("REFUSED")


def test_a_file_cannot_raise_the_memory_limit(root: Path) -> None:
    greedy = """[lsystem]
axiom = "A"
iterations = 40
max_symbols = 4000000000
rules = ["A -> AA"]
"""
    with studio_process(root, env={"LMORPH_MAX_MEMORY": "300M"}) as s:
        status, body = request(s, "POST", "/api/derive", {"text": greedy, "source": "g.toml"})
        assert status == 400 and "memory limit of 286 MiB" in body["errors"][0]["message"]
        # and the worker processes are capped by the kernel, whatever a job asks for
        children = Path(f"/proc/{s.proc.pid}/task/{s.proc.pid}/children")
        if not children.exists():
            pytest.skip("no /proc children list on this system")

        def worker_caps() -> list[str]:
            caps = []
            for pid in children.read_text().split():
                with contextlib.suppress(FileNotFoundError, ProcessLookupError):
                    limits = Path(f"/proc/{pid}/limits").read_text()
                    cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
                    if b"multiprocessing" not in cmd or b"resource_tracker" in cmd:
                        continue
                    row = next(r for r in limits.splitlines() if r.startswith("Max address space"))
                    caps.append(row.split()[3])
            return caps

        # a worker sets its cap once it has imported its libraries: the other channels' workers
        # may still be starting (seconds on a loaded machine) when the derive job has answered
        deadline = time.monotonic() + 120
        caps = worker_caps()
        while not (caps and all(c != "unlimited" for c in caps)) and time.monotonic() < deadline:
            time.sleep(0.2)
            caps = worker_caps()
        assert caps and all(c != "unlimited" for c in caps), caps
        assert all(300e6 < int(c) < 300e6 + 8 * 2**30 for c in caps), caps


# ------------------------------------------------------------------------------ Host, origin
def test_host_header_must_name_this_server(studio) -> None:
    assert request(studio, "GET", "/api/info")[0] == 200
    assert request(studio, "GET", "/api/info", host=f"localhost:{studio.port}")[0] == 200
    for bad in ("evil.example", f"evil.example:{studio.port}", "127.0.0.1:1", "127.0.0.1"):
        status, body = request(studio, "GET", "/", host=bad)
        assert status == 403, bad
        assert "DNS rebinding" in body["errors"][0]["message"]


def test_posts_must_be_json_from_the_page_origin(studio) -> None:
    body = {"text": "", "source": "x.toml"}
    status, _ = request(
        studio, "POST", "/api/validate", body, headers={"Origin": "http://evil.example"}
    )
    assert status == 403
    ok = {"Origin": f"http://127.0.0.1:{studio.port}"}
    assert request(studio, "POST", "/api/validate", body, headers=ok)[0] == 200
    status, _ = request(
        studio, "POST", "/api/validate", body, headers={"Content-Type": "text/plain"}
    )
    assert status == 415


def test_security_headers_and_page(studio) -> None:
    conn = http.client.HTTPConnection("127.0.0.1", studio.port, timeout=10)
    conn.request("GET", "/", headers={"Host": f"127.0.0.1:{studio.port}", **studio.headers})
    r = conn.getresponse()
    page = r.read().decode()
    assert r.status == 200 and "lmorph studio" in page
    assert "default-src 'self'" in r.getheader("content-security-policy")
    assert "http://" not in page and "https://" not in page  # nothing fetched from elsewhere


# ------------------------------------------------------------------------------ files
@pytest.mark.parametrize(
    "path",
    ["../outside.txt", "/etc/passwd", "examples/../../outside.txt", "link-out.txt", "link-dir/x"],
)
def test_reads_stay_under_the_root(studio, path: str) -> None:
    status, body = request(studio, "GET", f"/api/file?path={path}")
    assert status == 403, body
    assert "secret" not in json.dumps(body)


def test_writes_stay_under_the_root(studio, root: Path) -> None:
    for path in ("../evil.toml", "/tmp/evil.toml", "link-dir/evil.toml", "link-out.txt"):
        body = {"path": path, "text": "x", "overwrite": True}
        status, _ = request(studio, "POST", "/api/file", body)
        assert status == 403, path
    assert not (root.parent / "evil.toml").exists()
    assert (root.parent / "outside.txt").read_text() == "secret\n"
    assert not (root.parent / "outside" / "evil.toml").exists()


def test_listing_hides_links_out_and_save_as_never_replaces(studio, root: Path) -> None:
    status, listing = request(studio, "GET", "/api/files?path=")
    names = {e["name"] for e in listing["entries"]}
    assert status == 200 and "examples" in names and "link-in.toml" in names
    assert "link-out.txt" not in names and "link-dir" not in names
    assert request(studio, "GET", "/api/file?path=link-in.toml")[0] == 200
    new = {"path": "mine/new.toml", "text": "[lsystem]\n", "overwrite": False}
    assert request(studio, "POST", "/api/file", new) == (200, {"path": "mine/new.toml"})
    assert (root / "mine" / "new.toml").read_text() == "[lsystem]\n"
    status, body = request(studio, "POST", "/api/file", {**new, "text": "changed"})
    assert status == 409 and "exists" in body["errors"][0]["message"]
    assert request(studio, "POST", "/api/file", {**new, "text": "y", "overwrite": True})[0] == 200
    assert (root / "mine" / "new.toml").read_text() == "y"


# ------------------------------------------------------------------------------ errors
def cli_error(path: Path, command: str = "grow") -> str:
    r = run_cli(command, path.name, cwd=path.parent)
    assert r.returncode == 2
    return r.stderr.strip().removeprefix("lmorph: error: ")


def test_errors_are_the_clis_at_their_line(studio, root: Path) -> None:
    text = (PAPER / "growth.toml").read_text()
    bad = text.replace('"B -> abb"', '"B -> ab(b"')
    path = root / "bad.toml"
    path.write_text(bad)
    status, v = request(studio, "POST", "/api/validate", {"text": bad, "source": "bad.toml"})
    assert status == 200 and not v["ok"]
    (err,) = v["errors"]
    assert err["message"] == cli_error(path)
    assert err["line"] == bad.splitlines().index('  "B -> ab(b",') + 1
    assert err["key"] == "lsystem.rules[1]"
    # the same message from the grow and derive endpoints, never a traceback
    for ep in ("/api/grow", "/api/derive"):
        status, body = request(studio, "POST", ep, {"text": bad, "source": "bad.toml"})
        assert status == 400 and body["errors"][0]["message"] == err["message"]
        assert "Traceback" not in json.dumps(body)


def test_unknown_key_and_bad_toml_lines(studio) -> None:
    text = (PAPER / "experiment.toml").read_text().replace("noise = 0.0", "nosie = 0.0")
    _, v = request(studio, "POST", "/api/validate", {"text": text, "source": "e.toml"})
    (err,) = v["errors"]
    assert err["message"] == "e.toml: learning.nosie: unknown key"
    assert text.splitlines()[err["line"] - 1].startswith("nosie")
    _, v = request(studio, "POST", "/api/validate", {"text": "[a\nb = 1\n", "source": "t.toml"})
    assert v["errors"][0]["line"] == 1 and "invalid TOML" in v["errors"][0]["message"]


def test_bad_requests_answer_plainly(studio) -> None:
    conn = http.client.HTTPConnection("127.0.0.1", studio.port, timeout=10)
    conn.request(
        "POST",
        "/api/derive",
        body=b"{not json",
        headers={
            "Host": f"127.0.0.1:{studio.port}",
            "Content-Type": "application/json",
            **studio.headers,
        },
    )
    r = conn.getresponse()
    body = json.loads(r.read())
    assert r.status == 400 and "not JSON" in body["errors"][0]["message"]
    status, body = request(studio, "POST", "/api/derive", {"text": 3})
    assert status == 400 and "text" in body["errors"][0]["message"]
    status, body = request(studio, "POST", "/api/set", {"text": "a = 1\n", "key": "b", "value": 2})
    assert status == 400 and "not in the text" in body["errors"][0]["message"]


def test_key_lines_and_locate() -> None:
    text = (PAPER / "experiment.toml").read_text()
    lines = key_lines(text)
    src = text.splitlines()
    assert src[lines["growth.symbols.a.r1"] - 1].startswith("a = {op")
    assert src[lines["perturbation[1].force"] - 1].startswith("force")
    assert src[lines["lsystem.rules[0]"] - 1].strip() == '"A -> BAB",'
    assert locate("f: growth.symbols.b.r2: too big", "f", lines)[0] == "growth.symbols.b.r2"
    assert locate("f: learning.bogus: unknown key", "f", lines)[0] == "learning"
    assert locate("point (0, 27) is out of reach", "f", lines) == (None, None)


def test_slider_edit_keeps_comments(studio) -> None:
    text = (PAPER / "growth.toml").read_text()
    status, body = request(
        studio, "POST", "/api/set", {"text": text, "key": "growth.symbols.a.r2", "value": 5.5}
    )
    assert status == 200
    new = body["text"]
    assert "r2 = 5.5}" in new and "# linked to the current mass: 14 springs" in new
    assert len(new.splitlines()) == len(text.splitlines())


def test_the_form_of_a_study_file_lists_and_sets_its_written_keys() -> None:
    from lmorph.errors import ConfigError
    from lmorph.studio import core
    from lmorph.studio.tomlmap import key_lines

    text = (
        '# top\n[study]\nname = "s"  # its name\nfamilies = ["grown"]\n'
        "[experiment]\ntrajectory = { period = 4.0 }\n[[experiment.perturbation]]\n"
        "start = 3.0\nforce = [1.0, 0.0]\n"
    )
    fields = core.form_fields(core.parse_text(text, "s.toml"), key_lines(text))
    assert [(f["key"], f["value"], f["line"]) for f in fields] == [
        ("study.name", "s", 3),
        ("study.families", ["grown"], 4),
        ("experiment.trajectory.period", 4.0, 6),
        ("experiment.perturbation[0].start", 3.0, 8),
        ("experiment.perturbation[0].force", [1.0, 0.0], 9),
    ]
    new = core.set_value(text, "study.name", "t")
    new = core.set_value(new, "study.families", ["grown", "delaunay"])
    new = core.set_value(new, "experiment.perturbation[0].force", [2.0, 0.5])
    assert new == text.replace('"s"', '"t"').replace('["grown"]', '["grown", "delaunay"]').replace(
        "[1.0, 0.0]", "[2.0, 0.5]"
    )
    for value in ({"a": 1}, float("nan"), [1.0, None]):
        with pytest.raises(ConfigError, match=r"study\.name: a value must be"):
            core.set_value(text, "study.name", value)
    # only a study or evolution file runs from a form (an experiment runs in the Run view)
    msg = r"short\.toml: an experiment file, not a study or evolution file"
    with pytest.raises(ConfigError, match=msg):
        core.run_file(SHORT, "short.toml", "unused", "unused")


# ------------------------------------------------------------------------------ results
def test_grow_equals_lmorph_grow(studio, root: Path) -> None:
    path = root / "examples" / "paper" / "growth.toml"
    body = {"text": path.read_text(), "source": "examples/paper/growth.toml", "baselines": True}
    status, g = request(studio, "POST", "/api/grow", body)
    assert status == 200
    out = root / "cli-net.json"
    r = run_cli("grow", "examples/paper/growth.toml", "-o", str(out), cwd=root)
    assert r.returncode == 0
    assert g["grown"]["file"] == out.read_text()
    assert len(g["events"]) == 45 and g["trace"]["network_index"][:5] == [0, 1, 2, 3, 4]
    like = g["grown"]["network"]
    for kind in ("delaunay", "uniform"):
        net = g["baselines"][kind]["network"]
        assert len(net["masses"]) == len(like["masses"])
        assert len(net["springs"]) == len(like["springs"])


def test_derive_counts_and_prediction(studio) -> None:
    text = (PAPER / "grammar.toml").read_text()
    status, d = request(studio, "POST", "/api/derive", {"text": text, "source": "g.toml"})
    assert status == 200
    expected = [1] + [6 * n - 3 for n in range(1, 9)]  # docs/grammar.md: length 6n - 3
    assert [s["length"] for s in d["steps"]] == d["predicted_lengths"] == expected
    assert d["steps"][8]["counts"] == {"A": 1, "B": 2, "a": 14, "b": 28}
    assert d["steps"][1]["text"] == "BAB"


# ------------------------------------------------------------------------------ cancellation
# 2^22 modules through the guarded (general) engine: half a minute of work if not cancelled
HEAVY = """[lsystem]
axiom = "A(0)"
iterations = 22
rules = ["A(x) : x < 100 -> A(x+1)A(x+1)"]
max_symbols = 100000000
"""


def test_a_long_derivation_can_be_cancelled(studio) -> None:
    result: dict = {}

    def heavy() -> None:
        result["r"] = request(studio, "POST", "/api/derive", {"text": HEAVY, "source": "h.toml"})

    t = threading.Thread(target=heavy)
    t0 = time.monotonic()
    t.start()
    time.sleep(1.0)
    # the server stays responsive while the worker derives
    assert request(studio, "GET", "/api/info", timeout=5)[0] == 200
    assert request(studio, "POST", "/api/cancel", {"channel": "derive"})[0] == 200
    t.join(120)
    # 409 "cancelled": the worker was stopped, not waited for (a finished derivation answers
    # 200); the time bound is generous (about 2 s idle) so that a loaded machine passes
    assert result["r"] == (409, {"cancelled": True, "reason": "cancelled by the user"})
    assert time.monotonic() - t0 < 60
    # a fresh worker answers the next request
    text = (PAPER / "grammar.toml").read_text()
    status, d = request(studio, "POST", "/api/derive", {"text": text, "source": "g.toml"})
    assert status == 200 and d["iterations"] == 8


SHORT = """perturbation = [{start = 1.0, duration = 0.2, force = [2.0, 0.0]}]
[trajectory]
period = 4.0
radius = 2.0
[learning]
cycles = 1.0
[exploitation]
free_cycles = 1.0
"""


def events(studio, job: str, timeout: float = 120.0) -> list[dict]:
    conn = http.client.HTTPConnection("127.0.0.1", studio.port, timeout=timeout)
    hdrs = {"Host": f"127.0.0.1:{studio.port}", **studio.headers}
    conn.request("GET", f"/api/jobs/{job}/events", headers=hdrs)
    r = conn.getresponse()
    out = []
    for raw in r:
        line = raw.decode().strip()
        if line.startswith("data: "):
            out.append(json.loads(line[6:]))
            if out[-1]["type"] == "end":
                break
    conn.close()
    return out


@pytest.mark.slow
def test_run_streams_progress_and_opens_as_a_run_directory(studio, root: Path) -> None:
    body = {"text": SHORT, "source": "short.toml", "out": "runs/short"}
    status, r = request(studio, "POST", "/api/run", body)
    assert status == 200
    evs = events(studio, r["job"])
    phases = [e["phase"] for e in evs if e["type"] == "progress"]
    assert phases[:3] == ["grow", "learn and run", "metrics"] and phases[-1] == "done"
    assert evs[-1] == {"type": "end", "state": "done", "errors": None, "reason": None}
    status, res = request(studio, "GET", f"/api/jobs/{r['job']}/result")
    assert status == 200 and res["frames"]["positions"] is not None and res["note"] is None
    assert json.loads((root / "runs" / "short" / "meta.json").read_text())["status"] == "complete"
    status, opened = request(studio, "GET", "/api/open?path=runs/short")
    assert status == 200 and opened["kind"] == "run"
    assert opened["frames"]["time"] == res["frames"]["time"]
    assert opened["metrics"] == res["metrics"]
    assert opened["task"] is None and "task" not in json.loads(
        (root / "runs" / "short" / "meta.json").read_text()
    )  # a run of the file's own experiment
    status, job = request(studio, "POST", "/api/replay", {"path": "runs/short"})
    assert events(studio, job["job"])[-1]["state"] == "done"
    _, replay = request(studio, "GET", f"/api/jobs/{job['job']}/result")
    assert replay["note"] is None and replay["positions"] == res["frames"]["positions"]
    # an ordinary folder is never a run directory to write into
    status, body = request(studio, "POST", "/api/run", {**body, "out": "examples"})
    assert status == 409


def test_a_run_can_be_cancelled(studio, root: Path) -> None:
    long = SHORT.replace("free_cycles = 1.0", "free_cycles = 60.0")
    body = {"text": long, "source": "l.toml", "out": "runs/cut"}
    status, r = request(studio, "POST", "/api/run", body)
    assert status == 200
    conn = http.client.HTTPConnection("127.0.0.1", studio.port, timeout=60)
    host = {"Host": f"127.0.0.1:{studio.port}", **studio.headers}
    conn.request("GET", f"/api/jobs/{r['job']}/events", headers=host)
    stream = conn.getresponse()
    for raw in stream:
        if b"learn and run" in raw:
            break
    assert request(studio, "POST", f"/api/jobs/{r['job']}/cancel", {})[0] == 200
    end = None
    for raw in stream:
        if raw.startswith(b"data: ") and b'"end"' in raw:
            end = json.loads(raw[6:])
            break
    conn.close()
    assert end is not None and end["state"] == "cancelled"
    meta = json.loads((root / "runs" / "cut" / "meta.json").read_text())
    assert meta["status"] == "incomplete" and meta["error"] == "interrupted"


def test_study_and_evolution_folders(studio, root: Path) -> None:
    study = root / "st"
    study.mkdir()
    variant = {"lsystem": {"axiom": "A", "iterations": 8, "rules": ["A -> BAB", "B -> abb"]}}
    (study / "study.json").write_text(json.dumps({"name": "st", "variants": {"default": variant}}))
    row = {"task": "default/grown/00000", "variant": "default", "family": "grown", "seed": 5}
    (study / "results.jsonl").write_text(json.dumps(row) + "\n{broken\n")
    status, d = request(studio, "GET", "/api/open?path=st")
    assert status == 200 and d["kind"] == "study" and d["rows"] == [row] and d["bad_rows"] == 1
    assert d["summary"] is None
    body = {"path": "st", "variant": "default", "seed": 5}
    status, e = request(studio, "POST", "/api/study/experiment", body)
    assert status == 200 and "seed = 5" in e["text"]
    assert core.validate(e["text"], e["source"])["ok"]
    evo = root / "evo"
    (evo / "best").mkdir(parents=True)
    (evo / "best" / "experiment.toml").write_text("seed = 3\n")
    (evo / "history.jsonl").write_text(
        "\n".join(json.dumps({"generation": g, "fitness": {"success": g / 10}}) for g in range(3))
    )
    status, d = request(studio, "GET", "/api/open?path=evo")
    assert status == 200 and d["kind"] == "evolution"
    assert [c["best"] for c in d["curve"]] == [0.0, 0.1, 0.2]
    assert d["best_experiment"] == "evo/best/experiment.toml" and d["missing"] == ["summary.json"]
    status, _ = request(studio, "GET", "/api/open?path=examples")
    assert status == 404


# ------------------------------------------------------------------------------ tasks
def wilson(k: int, n: int, z: float = 1.959963984540054) -> dict[str, float | int]:
    """A success entry of summary.json's "tasks": the rate k/n and its Wilson 95 % interval."""
    p = k / n
    mid, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    d = 1 + z * z / n
    return {"rate": p, "low": (mid - half) / d, "high": (mid + half) / d, "k": k, "n": n}


def heat(rate: float) -> str:
    """report.html's heat map: white (#ffffff) at 0 to green (#2e7d32) at 1, linearly."""
    return "#" + "".join(f"{round(255 - (255 - c) * rate):02x}" for c in (0x2E, 0x7D, 0x32))


#: summary.json of a suite study over two tasks, in the shape ``lmorph study`` writes (a study
#: of 4 networks per group; "eight" was not run on the uniform networks).
SUITE_SUMMARY = {
    "study": "mini",
    "tasks": {
        "circle": {
            "default/grown": {"success": wilson(0, 4), "free_rel_rmse": {"n": 4, "median": 0.4}},
            "default/delaunay": {"success": wilson(2, 4)},
            "default/uniform": {"success": wilson(4, 4)},
        },
        "eight": {
            "default/grown": {"success": wilson(3, 4)},
            "default/delaunay": {"success": wilson(1, 4)},
        },
    },
    "task_comparisons": [
        {"task": "circle", "variant": "default", "metric": "success", "label": "success",
         "grown_vs": "delaunay", "test": "mcnemar_exact", "p": 0.5, "difference": -0.5,
         "difference_ci": [-0.85, 0.15], "p_holm": 1.0, "favours": "neither"},
        {"task": "eight", "variant": "default", "metric": "free_rel_rmse", "label": "free error",
         "grown_vs": "delaunay", "test": "wilcoxon", "p": 0.25, "r": 0.6, "r_ci": [-0.2, 1.0],
         "p_holm": 0.5, "favours": "neither"},
    ],
}  # fmt: skip


@pytest.mark.slow
def test_a_suite_study_shows_its_task_table(studio, root: Path) -> None:
    from lmorph.study.report import _tasks_table

    folder = root / "suite-out"
    folder.mkdir()
    (folder / "study.json").write_text(json.dumps({"name": "mini", "variants": {}}))
    (folder / "summary.json").write_text(json.dumps(SUITE_SUMMARY))
    status, d = request(studio, "GET", "/api/open?path=suite-out")
    assert status == 200 and d["kind"] == "study"
    tab = d["task_table"]
    assert tab["groups"] == ["default/grown", "default/delaunay", "default/uniform"]
    assert [r["task"] for r in tab["rows"]] == ["circle", "eight"]
    report = "".join(_tasks_table(SUITE_SUMMARY))
    for r in tab["rows"]:
        for g, cell in zip(tab["groups"], r["cells"], strict=True):
            entry = SUITE_SUMMARY["tasks"][r["task"]].get(g)
            if entry is None:
                assert cell is None
                continue
            want = entry["success"]
            assert {k: cell[k] for k in want} == want
            assert cell["background"] == heat(want["rate"])
            assert cell["colour"] == ("#fff" if want["rate"] > 0.6 else "#000")
            assert f"background:{cell['background']};color:{cell['colour']}" in report
    assert tab["rows"][0]["cells"][0]["background"] == "#ffffff"
    assert tab["rows"][0]["cells"][2]["background"] == "#2e7d32"
    assert [(c["task"], c["group"], c["effect"], c["p_holm"]) for c in tab["comparisons"]] == [
        ("circle", "default/grown", "Δrate -0.5 [-0.85, 0.15]", 1.0),
        ("eight", "default/grown", "r 0.6 [-0.2, 1]", 0.5),
    ]


def test_a_study_without_tasks_has_no_task_table() -> None:
    assert core.study_task_table({"families": {}}) is None
    assert core.study_task_table(None) is None


@pytest.mark.slow
def test_a_run_can_be_a_task(studio, root: Path) -> None:
    suite = REPO / "examples" / "suite" / "standard.toml"
    (root / "examples" / "suite").mkdir(parents=True, exist_ok=True)
    shutil.copy(suite, root / "examples" / "suite" / "standard.toml")
    status, d = request(studio, "GET", "/api/tasks")
    assert status == 200
    import tomllib

    table = tomllib.loads(suite.read_text())
    expected = [n for n in table["study"]["tasks"] if table["tasks"][n]["kind"] == "closed_loop"]
    listed = [(t["name"], t["source"]) for t in d["tasks"]]
    assert listed == [("closed_loop", None)] + [
        (n, "examples/suite/standard.toml") for n in expected
    ]  # multitask and the benchmarks have readouts of their own: a study runs them
    eight = next(t for t in d["tasks"] if t["name"] == "figure_eight")
    body = {"text": SHORT, "source": "short.toml", "out": "runs/eight", "task": eight}
    status, r = request(studio, "POST", "/api/run", body)
    assert status == 200, r
    assert events(studio, r["job"])[-1]["state"] == "done"
    _, res = request(studio, "GET", f"/api/jobs/{r['job']}/result")
    assert res["task"] == {"name": "figure_eight", "kind": "closed_loop", "config": eight["config"]}
    # the run folder records the task (meta.json) and, reopened, names it
    assert json.loads((root / "runs" / "eight" / "meta.json").read_text())["task"] == res["task"]
    status, opened = request(studio, "GET", "/api/open?path=runs/eight")
    assert status == 200 and opened["task"] == res["task"]
    traj = tomllib.loads((root / "runs" / "eight" / "config.toml").read_text())["trajectory"]
    want = table["tasks"]["figure_eight"]["trajectory"]
    assert {k: traj[k] for k in want} == want and traj["period"] == 4.0  # SHORT's period kept
    # Gerono's lemniscate (a·sin φ, b·sin φ·cos φ) about the centre: 2a wide, b tall
    path = res["target_path"]
    xs, ys = [p[0] for p in path], [p[1] for p in path]
    (a, b), (cx, cy) = want["radii"], want["center"]
    assert abs(max(xs) - min(xs) - 2 * a) < 1e-2 * a and abs(max(ys) - min(ys) - b) < 2e-2 * b
    assert abs((max(xs) + min(xs)) / 2 - cx) < 1e-2 and abs((max(ys) + min(ys)) / 2 - cy) < 1e-2
    # a task with readouts of its own, or a bad key, is refused at once with its name
    status, bad = request(studio, "POST", "/api/run", {**body, "task": {"kind": "multitask"}})
    assert status == 400 and "not a single-run task" in bad["errors"][0]["message"]
    wrong = {**eight, "config": {"trajectori": {}}}
    status, bad = request(studio, "POST", "/api/run", {**body, "out": None, "task": wrong})
    assert status == 400 and "trajectori" in bad["errors"][0]["message"]


def test_a_result_that_arrives_after_its_cancel_is_dropped() -> None:
    # a cancel asked while the worker's compiled code runs (its SIGTERM waits for the code to
    # return) may meet the job's answer on the way: the job is cancelled, its result dropped,
    # and the process is replaced for the next job
    import asyncio

    from lmorph.studio.worker import Cancelled, Job, Worker

    w = Worker("test")
    starts: list[int] = []
    w.start = lambda: starts.append(1)  # type: ignore[method-assign]

    class Conn:
        def send(self, msg: object) -> None:
            pass

    w.conn = Conn()
    job = Job("run", {})
    answers = iter([("progress", {"phase": "grow", "t": 0.1}), ("done", b"{}")])

    def recv() -> object:
        msg = next(answers)
        if msg[0] == "done":  # the user's cancel lands just before the answer is read
            w.cancel(job, "cancelled by the user")
        return msg

    w._recv = recv  # type: ignore[method-assign]
    with pytest.raises(Cancelled):
        asyncio.run(w.run(job))
    assert job.state == "cancelled" and job.reason == "cancelled by the user"
    assert job.result is None and w.proc is None and w.conn is None and len(starts) == 2
