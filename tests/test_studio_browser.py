"""lmorph studio in a real browser: headless Chromium (Debian's package) driven by Playwright.

The page is loaded from a studio started for this module on 127.0.0.1; every request the browser
makes is checked, and the module fails if one goes anywhere else. Without Chromium (or Playwright)
the module is skipped with one line saying so; CI installs it first (.ci/run).

Set LMORPH_STUDIO_SCREENSHOTS=DIR to also write the screenshots of docs/studio.md into DIR.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import urlparse

import pytest

pytest.importorskip("starlette")
CHROMIUM = shutil.which("chromium") or next(
    (p for p in ("/usr/bin/chromium", "/usr/bin/chromium-browser") if Path(p).exists()), None
)
try:
    from playwright.sync_api import expect, sync_playwright
except ImportError:  # pragma: no cover
    sync_playwright = None
if CHROMIUM is None or sync_playwright is None:
    pytest.skip(
        "no Chromium found: the browser tests of lmorph studio are skipped "
        "(apt-get install -y chromium chromium-driver; playwright is in the dev extra)",
        allow_module_level=True,
    )

from lmorph.errors import ConfigError  # noqa: E402
from lmorph.studio.testing import studio_process  # noqa: E402
from lmorph.study import load_study  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHOTS = os.environ.get("LMORPH_STUDIO_SCREENSHOTS")

SHORT = """# a short experiment for the studio's tests: 4 s circle, one training cycle, one blow
seed = 3

[trajectory]
period = 4.0
radius = 2.0

[learning]
cycles = 1.0

[exploitation]
free_cycles = 2.0

[[perturbation]]
start = 3.0
duration = 0.3
force = [3.0, 0.0]
"""


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("studio-browser")
    shutil.copytree(REPO / "examples" / "paper", root / "examples" / "paper")
    shutil.copytree(REPO / "examples" / "lsystem", root / "examples" / "lsystem")
    (root / "examples" / "short.toml").write_text(SHORT)
    study = (REPO / "examples" / "study" / "small.toml").read_text()
    (root / "examples" / "st.toml").write_text(study)
    return root


@pytest.fixture(scope="module")
def studio(root: Path):
    with studio_process(root) as s:
        yield s


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def outside() -> list[str]:
    """Requests that tried to leave 127.0.0.1 (checked after every test)."""
    return []


def guarded_context(browser, outside: list[str]):
    """A browser context that aborts, and records, every request that leaves 127.0.0.1."""
    ctx = browser.new_context(viewport={"width": 1400, "height": 900}, accept_downloads=True)

    def guard(route, request) -> None:
        u = urlparse(request.url)
        if u.scheme in ("http", "https", "ws", "wss") and u.hostname != "127.0.0.1":
            outside.append(request.url)
            route.abort()
        else:
            route.continue_()

    ctx.route("**/*", guard)
    return ctx


@pytest.fixture
def page(browser, studio, outside):
    ctx = guarded_context(browser, outside)
    pg = ctx.new_page()
    problems: list[str] = []
    pg.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    # (answers 400 for a user error and 409 for a superseded request are expected: Chromium logs
    # them as "Failed to load resource"; anything else on the console is a fault of the page)
    pg.on(
        "console",
        lambda m: (
            problems.append(f"console: {m.text}")
            if m.type == "error" and not m.text.startswith("Failed to load resource")
            else None
        ),
    )
    pg.on(
        "request",
        lambda r: (
            outside.append(r.url)
            if urlparse(r.url).scheme in ("http", "https", "ws", "wss")
            and urlparse(r.url).hostname != "127.0.0.1"
            else None
        ),
    )
    pg.goto(studio.page)
    expect(pg.locator("#problems .ok")).to_be_visible(timeout=20_000)
    yield pg
    ctx.close()
    assert not outside, f"requests left 127.0.0.1: {outside}"
    assert not problems, problems


def shot(pg, name: str) -> None:
    if SHOTS:
        Path(SHOTS).mkdir(parents=True, exist_ok=True)
        pg.screenshot(path=str(Path(SHOTS) / f"studio-{name}.png"))


def open_example(pg, path: str) -> None:
    pg.select_option("#examples", path)
    expect(pg.locator("#docname")).to_have_text(path)
    expect(pg.locator("#problems .ok")).to_contain_text(path)


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lmorph", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
        check=False,
    )


def test_break_a_rule_see_the_error_at_its_line_fix_it(page, root: Path) -> None:
    pg = page
    expect(pg.locator("#docname")).to_have_text("examples/paper/experiment.toml")
    open_example(pg, "examples/paper/growth.toml")
    text = pg.input_value("#code")
    line = text.splitlines().index('  "B -> abb",') + 1
    pg.fill("#code", text.replace('"B -> abb"', '"B -> ab(b"'))
    mark = pg.locator(f'#gutter div[data-line="{line}"]')
    expect(mark).to_have_class("err")
    bad = root / "bad.toml"
    bad.write_text(text.replace('"B -> abb"', '"B -> ab(b"'))
    err = cli("grow", "bad.toml", cwd=root).stderr.strip().removeprefix("lmorph: error: ")
    want = err.replace("bad.toml", "examples/paper/growth.toml")
    expect(pg.locator("#problems .p")).to_have_text(f"line {line}: {want}")
    expect(mark).to_have_attribute("title", want)
    pg.click("#problems .p")  # jumps to the line: the caret is on it
    caret = pg.evaluate("document.querySelector('#code').selectionStart")
    assert pg.input_value("#code")[:caret].count("\n") == line - 1
    shot(pg, "edit")
    pg.fill("#code", text)
    expect(pg.locator("#problems .ok")).to_be_visible()
    expect(pg.locator("#gutter div.err")).to_have_count(0)


def test_save_as_writes_under_the_root(page, root: Path) -> None:
    pg = page
    open_example(pg, "examples/paper/grammar.toml")
    text = pg.input_value("#code").replace("iterations = 8", "iterations = 6")
    pg.fill("#code", text)
    expect(pg.locator("#docname")).to_have_class("modified")
    pg.click("#btn-saveas")
    expect(pg.locator("#dlg-list")).to_contain_text("grammar.toml")  # the file's folder
    pg.fill("#dlg-name", "mine/six.toml")
    pg.click("#dlg-ok")
    expect(pg.locator("#docname")).to_have_text("mine/six.toml")
    expect(pg.locator("#docname")).not_to_have_class("modified")
    assert (root / "mine" / "six.toml").read_text() == text
    pg.fill("#code", text + "# more\n")
    pg.keyboard.press("Control+s")
    expect(pg.locator("#docname")).not_to_have_class("modified")
    assert (root / "mine" / "six.toml").read_text() == text + "# more\n"


def test_step_the_derivation(page) -> None:
    pg = page
    pg.click("#tabs button[data-tab=derive]")
    expect(pg.locator("#d-label")).to_have_text("iteration 8 / 8")
    pg.click("#d-first")
    expect(pg.locator("#d-label")).to_have_text("iteration 0 / 8")
    pg.click("#d-next")
    expect(pg.locator("#d-label")).to_have_text("iteration 1 / 8")
    expect(pg.locator("#d-after")).to_have_text("BAB")
    pg.click("#d-next")
    expect(pg.locator("#d-before")).to_have_text("BAB")
    expect(pg.locator("#d-after")).to_have_text("abbBABabb")
    expect(pg.locator("#d-table tr.cur td").nth(1)).to_have_text("9")
    shot(pg, "derive")
    pg.fill("#d-step", "8")
    pg.dispatch_event("#d-step", "input")
    expect(pg.locator("#d-info")).to_contain_text("network at most 19 masses")


def test_play_the_growth_and_read_a_spring(page, root: Path) -> None:
    pg = page
    open_example(pg, "examples/paper/growth.toml")
    pg.click("#tabs button[data-tab=grow]")
    expect(pg.locator("#g-label")).to_contain_text("instruction 45 / 45")
    pg.click("#g-first")
    expect(pg.locator("#g-label")).to_have_text("instruction 0 / 45")
    pg.select_option("#g-speed", "100")
    pg.click("#g-play")
    expect(pg.locator("#g-label")).to_contain_text("instruction 45 / 45", timeout=15_000)
    expect(pg.locator("#g-play")).to_have_text("play")
    expect(pg.locator("#g-stats")).to_contain_text("lsystem.seed 1, growth.seed 1")
    expect(pg.locator("#g-stats")).to_contain_text("masses   19")
    # mid-growth: the interpreter, its ring and the instruction list
    pg.fill("#g-step", "7")
    pg.dispatch_event("#g-step", "input")
    expect(pg.locator("#g-label")).to_contain_text("instruction 7 / 45")
    expect(pg.locator("[data-testid=turtle]")).to_have_count(1)
    expect(pg.locator("#g-figure path.ring")).to_have_count(1)
    # one numbering everywhere: the toolbar, the list and the inspector
    expect(pg.locator("#g-events div.cur")).to_contain_text("7 a")
    expect(pg.locator("#g-inspect strong")).to_contain_text("instruction 7: a")
    expect(pg.locator("#g-figure [data-testid=hud-label]")).to_have_text("instruction 7 / 45 · a")
    pg.click("#g-last")
    spring = pg.locator("#g-figure line.spring").nth(20)
    spring.click()
    title = pg.locator("#g-inspect strong").inner_text()
    k = int(re.fullmatch(r"spring (\d+)", title).group(1))
    rows = dict(
        (r.locator("td").nth(0).inner_text(), r.locator("td").nth(1).inner_text())
        for r in pg.locator("#g-inspect tr").all()
    )
    out = root / "grown.json"
    assert cli("grow", "examples/paper/growth.toml", "-o", str(out), cwd=root).returncode == 0
    want = json.loads(out.read_text())["springs"][k]
    for name in ("k1", "k3", "d1", "d3", "rest_length"):
        assert float(rows[name]) == pytest.approx(want[name], rel=1e-3), name
    assert rows["masses"] == f"{want['a']} – {want['b']}"


def test_baselines_side_by_side(page) -> None:
    pg = page
    open_example(pg, "examples/paper/growth.toml")
    pg.click("#tabs button[data-tab=grow]")
    pg.check("#g-baselines")
    row = pg.locator("#g-baseline-row")
    expect(row.locator(".figure")).to_have_count(3)
    for i in range(3):
        expect(row.locator(".info").nth(i)).to_contain_text("19 masses, 43 springs")
    row.locator("[data-baseline=delaunay] line.spring").first.hover()
    expect(pg.locator("#g-inspect strong")).to_have_text("spring 0")
    shot(pg, "baselines")


def test_export_the_network_equals_lmorph_grow(page, root: Path) -> None:
    pg = page
    open_example(pg, "examples/paper/experiment.toml")
    pg.click("#tabs button[data-tab=grow]")
    expect(pg.locator("#g-label")).to_contain_text("instruction 45 / 45")
    with pg.expect_download() as dl:
        pg.click("#x-net")
    got = Path(dl.value.path()).read_bytes()
    out = root / "cli-exp.json"
    assert cli("grow", "examples/paper/experiment.toml", "-o", str(out), cwd=root).returncode == 0
    assert got == out.read_bytes()
    with pg.expect_download() as dl:
        pg.click("#x-toml")
    edited = (root / "examples/paper/experiment.toml").read_text()
    assert Path(dl.value.path()).read_text() == edited


def turtle_lines(pg, which: str = "turtle-lines") -> list[list[float]]:
    d = pg.get_attribute(f"#d-turtle [data-testid={which}]", "d")
    return [[float(v) for v in re.split(r"[ ,L]", seg) if v] for seg in d.split("M") if seg]


def test_a_grammar_is_drawn_by_the_turtle(page) -> None:
    pg = page
    open_example(pg, "examples/lsystem/koch_curve.toml")
    pg.click("#tabs button[data-tab=derive]")
    expect(pg.locator("#d-label")).to_have_text("iteration 3 / 3")
    expect(pg.locator("#d-turtle [data-testid=hud-label]")).to_contain_text("125 lines")
    segs = turtle_lines(pg)
    # the quadratic Koch curve: 5^3 unit segments from (0, 0) to (27, 0), 13 high
    assert len(segs) == 125
    xs = [v for s in segs for v in (s[0], s[2])]
    ys = [v for s in segs for v in (s[1], s[3])]
    assert (min(xs), max(xs), min(ys), max(ys)) == pytest.approx((0, 27, 0, 13), abs=1e-4)
    assert segs[-1][2:] == pytest.approx([27, 0], abs=1e-4)
    expect(pg.locator("#d-turtle [data-testid=scale-bar]")).to_contain_text("steps")
    # the length chart zooms about the pointer (its text keeps its size), keeps the zoom while
    # stepping (the current bar follows) and fits again on a double-click
    chart = pg.locator("#d-chart svg")
    bar = lambda j: chart.locator(f"rect[data-iteration='{j}']")  # noqa: E731
    w0, font0 = bar(3).bounding_box()["width"], chart.locator("text").last.bounding_box()["height"]
    box = chart.bounding_box()
    pg.mouse.move(box["x"] + box["width"] * 0.8, box["y"] + box["height"] / 2)
    pg.mouse.wheel(0, -300)
    w1 = bar(3).bounding_box()["width"]
    assert w1 > 1.5 * w0 and bar(0).count() == 0  # iteration 0 is out of view (clipped away)
    assert chart.locator("text").last.bounding_box()["height"] == pytest.approx(font0, abs=0.5)
    pg.locator("body").press("Home")
    expect(pg.locator("#d-label")).to_have_text("iteration 0 / 3")
    assert len(turtle_lines(pg)) == 1 and turtle_lines(pg, "turtle-new") == []
    pg.locator("body").press("ArrowRight")
    expect(pg.locator("#d-label")).to_have_text("iteration 1 / 3")
    assert len(turtle_lines(pg)) == 5
    expect(pg.locator("#d-before .rw")).to_have_count(1)
    assert bar(1).get_attribute("fill") == "#1b6ac9" and bar(3).get_attribute("fill") != "#1b6ac9"
    assert bar(3).bounding_box()["width"] == pytest.approx(w1, abs=0.5)  # the zoom is kept
    pg.dblclick("#d-chart svg")
    assert bar(0).count() == 1 and bar(3).bounding_box()["width"] == pytest.approx(w0, abs=0.5)
    # on the drawing, what the rewrite of F made: F+F-F-F+F from (0, 0) heading +x, whose
    # first line is the axiom's F; the other four are new (ABOP Fig. 1.9)
    new = [[1, 0, 1, 1], [1, 1, 2, 1], [2, 1, 2, 0], [2, 0, 3, 0]]  # [x0, y0, x1, y1]
    assert turtle_lines(pg, "turtle-new") == [pytest.approx(s, abs=1e-4) for s in new]
    expect(pg.locator("#d-turtle [data-testid=hud-label]")).to_contain_text("5 lines, 4 new")
    pg.select_option("#d-speed", "5")
    pg.locator("body").press("Space")
    expect(pg.locator("#d-label")).to_have_text("iteration 3 / 3", timeout=5_000)
    shot(pg, "turtle")


def test_the_examples_menu_opens_each_kind_in_its_view(page) -> None:
    pg = page
    groups = pg.eval_on_selector_all(
        "#examples optgroup", "gs => gs.map(g => [g.dataset.kind, g.children.length])"
    )
    kinds = dict(groups)
    assert kinds == {"experiment": 2, "growth": 1, "grammar": 11, "study": 1}
    pg.select_option("#examples", "examples/lsystem/koch_curve.toml")
    expect(pg.locator("#dockind")).to_have_text("grammar")
    # a study file is a study: valid, no derivation or growth attempted
    pg.select_option("#examples", "examples/st.toml")
    expect(pg.locator("#problems .ok")).to_contain_text("valid study file")
    expect(pg.locator("#tabs button.active")).to_have_text("Results")
    form = pg.locator("#f-detail [data-testid=file-settings]")
    expect(form).to_contain_text("grown, delaunay, uniform")
    expect(pg.locator("#f-detail [data-testid=file-command]")).to_have_text(
        "lmorph study examples/st.toml -o results/st"
    )
    pg.click("#tabs button[data-tab=derive]")
    expect(pg.locator("#view-derive .kindnote")).to_contain_text("lmorph study examples/st.toml")
    expect(pg.locator("#d-info .errtext")).to_have_count(0)


def test_a_text_too_large_to_check_says_so(page) -> None:
    pg = page
    open_example(pg, "examples/paper/grammar.toml")
    pg.fill("#code", pg.input_value("#code") + "#" * 600_000)
    expect(pg.locator("#problems .p")).to_contain_text("more than the 512 KiB")
    expect(pg.locator("#problems .ok")).to_have_count(0)


def test_slider_edits_the_text_and_reruns(page) -> None:
    pg = page
    open_example(pg, "examples/paper/growth.toml")
    pg.click("#tabs button[data-tab=derive]")
    expect(pg.locator("#d-label")).to_have_text("iteration 8 / 8")
    num = pg.locator('#sliders [data-key="lsystem.iterations"] input[type=number]')
    num.fill("5")
    num.dispatch_event("change")
    expect(pg.locator("#d-label")).to_have_text("iteration 5 / 5")
    assert "iterations = 5          # A after 8 steps" in pg.input_value("#code")
    expect(pg.locator("#docname")).to_have_class("modified")


def test_without_the_token_the_page_and_api_refuse(browser, studio, outside) -> None:
    ctx = guarded_context(browser, outside)
    pg = ctx.new_page()
    r = pg.goto(studio.url)  # no ?token=, no cookie
    assert r.status == 403 and "token" in pg.inner_text("body")
    r = pg.goto(studio.url + "api/info")
    assert r.status == 403 and "no token" in pg.inner_text("body")
    r = pg.goto(studio.url + "?token=wrong-token-123")
    assert r.status == 403 and not ctx.cookies()
    # the right one sets the cookie (HttpOnly, SameSite=Strict) and leaves the address bar
    pg.goto(studio.page)
    expect(pg.locator("#problems .ok")).to_be_visible(timeout=20_000)
    (cookie,) = ctx.cookies()
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict" and cookie["value"] == studio.token
    assert "token" not in pg.url
    assert pg.evaluate("document.cookie") == ""  # not readable by scripts
    ctx.close()


def edit_and_step(pg) -> str:
    open_example(pg, "examples/paper/grammar.toml")
    text = pg.input_value("#code").replace('"B -> abb"', '"B -> aabb"')
    pg.fill("#code", text)
    pg.click("#tabs button[data-tab=derive]")
    expect(pg.locator("#d-after")).to_contain_text("aabbBABaabb")
    pg.click("#d-first")
    pg.click("#d-next")
    pg.click("#d-next")
    expect(pg.locator("#d-after")).to_have_text("aabbBABaabb")
    pg.wait_for_timeout(800)  # the hash is written 0.4 s after the last change
    assert "#s=" in pg.url
    return text


def restored(pg, text: str) -> None:
    expect(pg.locator("#d-label")).to_have_text("iteration 2 / 8", timeout=20_000)
    expect(pg.locator("#d-after")).to_have_text("aabbBABaabb")
    expect(pg.locator("#tabs button.active")).to_have_text("Derive")
    assert pg.input_value("#code") == text
    expect(pg.locator("#docname")).to_have_text("examples/paper/grammar.toml")


@pytest.mark.slow
def test_reload_and_a_shared_link_restore_the_state(page, browser, outside, studio) -> None:
    pg = page
    text = edit_and_step(pg)
    state = pg.url[pg.url.index("#") :]
    pg.reload()
    restored(pg, text)
    # the link opened in another browser: with the token it restores the same view
    other = guarded_context(browser, outside).new_page()
    assert other.goto(studio.url + state).status == 403  # not without the token
    other.goto(studio.page + state)
    restored(other, text)
    other.context.close()


@pytest.mark.slow
def test_a_shared_link_opens_on_another_port(page, browser, outside, root: Path) -> None:
    text = edit_and_step(page)
    state = page.url[page.url.index("#") :]
    with studio_process(root) as second:
        assert second.port != int(urlparse(page.url).port)
        other = guarded_context(browser, outside).new_page()
        other.goto(second.page + state)
        restored(other, text)
        other.context.close()


def visible(pg, selector: str) -> list[dict]:
    """The elements of the page matching ``selector`` that are shown, with their stroke."""
    return pg.evaluate(
        """(sel) => [...document.querySelectorAll(sel)]
        .filter((n) => getComputedStyle(n).display !== "none")
        .map((n) => ({stroke: getComputedStyle(n).stroke, cls: n.getAttribute("class")}))""",
        selector,
    )


def test_an_export_is_what_the_view_shows(page) -> None:
    pg = page
    open_example(pg, "examples/paper/growth.toml")
    pg.click("#tabs button[data-tab=grow]")
    expect(pg.locator("#g-label")).to_contain_text("instruction 45 / 45")
    pg.fill("#g-step", "7")
    pg.dispatch_event("#g-step", "input")
    expect(pg.locator("#g-label")).to_contain_text("instruction 7 / 45")
    springs = visible(pg, "#g-figure svg > g:not(.hud) line.spring")
    new = [x for x in springs if "new" in x["cls"]]
    made = pg.evaluate(
        "studio.grow.events.slice(0, 7).reduce((a, e) => a + e.new_springs.length, 0)"
    )
    assert len(springs) == made and len(new) == 1  # made so far; this instruction's one
    # the ring and the interpreter let the pointer through to what lies under them
    hit = pg.evaluate(
        """() => { const t = document.querySelector('#g-figure path.turtle');
        const r = t.getBoundingClientRect();
        const e = document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2);
        return e.getAttribute('class') || e.tagName; }"""
    )
    assert "turtle" not in hit and "ring" not in hit, hit
    with pg.expect_download() as dl:
        pg.click("#x-svg")
    text = Path(dl.value.path()).read_text()
    assert "var(" not in text and "class=" in text
    root = ET.fromstring(text.split("?>", 1)[1])
    ns = "{http://www.w3.org/2000/svg}"

    def drawn(node, out: list, hud: bool = False) -> list:
        for kid in node:
            in_hud = hud or "hud" in (kid.get("class") or "").split()
            if not in_hud:
                out.append(kid)
            drawn(kid, out, in_hud)
        return out

    figure = [
        n for n in drawn(root, []) if n.tag == ns + "line" and "spring" in (n.get("class") or "")
    ]
    assert len(figure) == len(springs)  # hidden ones (not made yet) are left out
    style = next(n for n in figure if "new" in n.get("class")).get("style")
    style = dict(kv.split(":", 1) for kv in style.split(";") if kv)
    assert style["stroke"] == new[0]["stroke"] == "rgb(27, 106, 201)"
    ring = [n for n in root.iter(ns + "path") if n.get("class") == "ring"]
    assert (
        len(ring) == 1
        and ring[0].get("d")
        and "fill:rgba(27, 106, 201, 0.08)" in ring[0].get("style")
    )
    assert any(n.get("class") == "turtle" and n.get("d") for n in root.iter(ns + "path"))
    texts = [t.text for t in root.iter(ns + "text")]
    assert "instruction 7 / 45 · a" in texts and "input (on the arm)" in texts
    assert any(t and re.fullmatch(r"[\d.]+ m", t) for t in texts)  # the scale bar
    width, height = int(root.get("width")), int(root.get("height"))
    with pg.expect_download() as dl:
        pg.click("#x-png")
    png = Path(dl.value.path()).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", png[16:24]) == (2 * width, 2 * height)
    shot(pg, "grow")
    # with the baselines shown, they are in the export too
    pg.check("#g-baselines")
    expect(pg.locator("#g-baseline-row .figure")).to_have_count(3)
    with pg.expect_download() as dl:
        pg.click("#x-svg")
    text = Path(dl.value.path()).read_text()
    assert text.count("<svg") == 5  # the composite, the growth, three baselines
    assert "delaunay --like grown" in text


def test_pan_zoom_and_fit_keep_masses_in_pixels(page) -> None:
    pg = page
    open_example(pg, "examples/paper/growth.toml")
    pg.click("#tabs button[data-tab=grow]")
    expect(pg.locator("#g-label")).to_contain_text("instruction 45 / 45")
    svg = pg.locator("#g-figure svg")
    box = svg.bounding_box()
    vb0 = [float(v) for v in svg.get_attribute("viewBox").split()]
    size = lambda: pg.locator("#g-figure circle.mass").first.bounding_box()["width"]  # noqa: E731
    r0 = size()
    pg.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    pg.mouse.wheel(0, -300)  # zoom in
    vb1 = [float(v) for v in svg.get_attribute("viewBox").split()]
    assert vb1[2] < 0.7 * vb0[2] and vb1[3] / vb1[2] == pytest.approx(vb0[3] / vb0[2])
    assert size() == pytest.approx(r0, abs=0.5)  # the mass keeps its pixels
    # drag pans by the pointer's way, in world units
    x, y = box["x"] + 100, box["y"] + 100
    pg.mouse.move(x, y)
    pg.mouse.down()
    pg.mouse.move(x + 60, y + 30, steps=4)
    pg.mouse.up()
    vb2 = [float(v) for v in svg.get_attribute("viewBox").split()]
    upp = vb1[2] / box["width"]
    assert vb2[0] == pytest.approx(vb1[0] - 60 * upp, rel=1e-3, abs=1e-6)
    assert vb2[1] == pytest.approx(vb1[1] - 30 * upp, rel=1e-3, abs=1e-6)
    pg.dblclick("#g-figure svg", position={"x": 20, "y": 20})
    assert [float(v) for v in svg.get_attribute("viewBox").split()] == pytest.approx(vb0)
    pg.mouse.wheel(0, 300)
    pg.click("#g-figure .fitbtn")
    assert [float(v) for v in svg.get_attribute("viewBox").split()] == pytest.approx(vb0)


@pytest.mark.slow
def test_stepping_a_600_mass_growth_touches_o1_nodes(page, root: Path) -> None:
    pg = page
    text = (REPO / "examples/paper/growth.toml").read_text()
    (root / "examples" / "big.toml").write_text(text.replace("iterations = 8 ", "iterations = 300"))
    pg.reload()
    expect(pg.locator("#problems .ok")).to_be_visible(timeout=20_000)
    open_example(pg, "examples/big.toml")
    pg.click("#tabs button[data-tab=grow]")
    expect(pg.locator("#g-label")).to_contain_text("instruction 1797 / 1797", timeout=60_000)
    assert pg.locator("#g-figure svg > g:not(.hud) .mass").count() == 603
    pg.click("#g-first")
    res = pg.evaluate(
        """() => {
        const fig = document.querySelector('#g-figure');
        let added = 0, addedFig = 0;
        const obs = new MutationObserver((ms) => { for (const m of ms) {
          added += m.addedNodes.length;
          if (fig.contains(m.target)) addedFig += m.addedNodes.length; } });
        obs.observe(document.body, {childList: true, subtree: true});
        const times = [];
        const next = document.querySelector('#g-next'), prev = document.querySelector('#g-prev');
        const slider = document.querySelector('#g-step');  // one jump near the end
        slider.value = 1790; slider.dispatchEvent(new Event('input'));
        for (let i = 0; i < 100; i++) {
          const t0 = performance.now();
          (i % 2 ? next : prev).click();
          document.body.offsetHeight;
          times.push(performance.now() - t0);
        }
        const visible = [...fig.querySelectorAll('svg > g:not(.hud) .mass')]
          .filter((n) => n.style.display !== 'none').length;
        obs.takeRecords().forEach((m) => { added += m.addedNodes.length; });
        obs.disconnect();
        times.sort((a, b) => a - b);
        return {added, addedFig, steps: 101, median: times[50], visible};
    }"""
    )
    print(f"\nGrow view, 603 masses: {res['median']:.1f} ms per step (median of 100)")
    assert res["addedFig"] == 0  # the drawing is updated in place
    assert res["added"] <= 30 * res["steps"]  # the inspector's table: O(1) per step
    assert res["visible"] > 590


@pytest.mark.slow
def test_run_a_short_experiment_and_watch_it(page, root: Path) -> None:
    pg = page
    open_example(pg, "examples/short.toml")
    pg.click("#tabs button[data-tab=run]")
    pg.fill("#r-out", "runs/short")
    pg.click("#r-run")
    expect(pg.locator("#r-metrics .verdict")).to_be_visible(timeout=90_000)
    expect(pg.locator("#r-progress")).to_contain_text("learn and run")
    expect(pg.locator("#r-note")).to_contain_text("run directory: runs/short")
    assert json.loads((root / "runs/short/meta.json").read_text())["status"] == "complete"
    expect(pg.locator("#r-error canvas").first).to_be_visible()
    expect(pg.locator("#r-metrics")).to_contain_text("blows")
    before = int(pg.input_value("#r-frame"))
    t0 = pg.locator("#r-figure [data-testid=hud-label]").text_content()
    pg.select_option("#r-speed", "2")
    pg.click("#r-play")
    pg.wait_for_timeout(1500)
    after = int(pg.input_value("#r-frame"))
    assert after > before + 10
    assert pg.locator("#r-figure [data-testid=hud-label]").text_content() != t0
    pg.click("#r-play")  # pause
    # scrub into the blow: its arrows are drawn
    times = pg.evaluate("studio.run.frames.time")
    i = next(j for j, t in enumerate(times) if t >= 3.1)
    pg.fill("#r-frame", str(i))
    pg.dispatch_event("#r-frame", "input")
    expect(pg.locator("#r-figure line.blowarrow").first).to_be_attached()
    # phase durations (not start times): they add up to the total
    spans = pg.locator("#r-progress .ph[data-phase]").all_inner_texts()
    durations = [float(re.search(r"([\d.]+) s", t).group(1)) for t in spans[:-1]]
    total = float(re.search(r"done in ([\d.]+) s", spans[-1]).group(1))
    assert sum(durations) == pytest.approx(total, abs=0.02 * len(durations))
    # hover a spring: its strain now and its length over time; click keeps it
    spring = pg.locator("#r-figure line.spring").nth(5)
    spring.hover(force=True)
    expect(pg.locator("#r-inspect strong")).to_have_text("spring 5")
    spring.click(force=True)
    expect(pg.locator("#r-inspect strong")).to_have_text("spring 5 (selected)")
    rows = dict(
        (r.locator("td").nth(0).inner_text(), r.locator("td").nth(1).inner_text())
        for r in pg.locator("#r-inspect tr").all()
    )
    s5 = pg.evaluate("studio.run.network.springs[5]")
    assert float(rows["rest length"].split()[0]) == pytest.approx(s5["rest_length"], rel=1e-3)
    want = pg.evaluate(
        """() => { const d = studio.run, p = d.frames.positions[+document.querySelector('#r-frame')
        .value], s = d.network.springs[5]; return Math.hypot(p[s.a][0] - p[s.b][0],
        p[s.a][1] - p[s.b][1]); }"""
    )
    assert float(rows["length now"].split()[0]) == pytest.approx(want, rel=1e-3)
    length, strain = float(rows["length now"].split()[0]), float(rows["strain now"].split()[0])
    assert strain == pytest.approx(100 * (length - s5["rest_length"]) / s5["rest_length"], abs=0.05)
    n = pg.locator("#r-inspect [data-testid=spring-length] polyline").get_attribute("points")
    assert len(n.split()) == len(times)  # one point per frame
    shot(pg, "run")
    # the run directory opens again from the Results view, masses replayed
    pg.click("#tabs button[data-tab=results]")
    pg.locator('#f-list div[data-path="runs"]').click()
    pg.locator('#f-list div[data-path="runs/short"]').click()
    expect(pg.locator("#r-note")).to_contain_text("masses replayed", timeout=60_000)
    assert pg.evaluate("studio.run.frames.positions !== null")
    # a reload keeps the tab and step that were shown, not the opened folder's run view
    pg.click("#tabs button[data-tab=grow]")
    expect(pg.locator("#g-label")).to_contain_text("instruction 45 / 45")
    pg.click("#g-first")
    for _ in range(5):
        pg.click("#g-next")
    pg.wait_for_timeout(800)
    pg.reload()
    expect(pg.locator("#g-label")).to_contain_text("instruction 5 / 45", timeout=20_000)
    expect(pg.locator("#tabs button.active")).to_have_text("Grow")
    pg.click("#tabs button[data-tab=run]")
    expect(pg.locator("#r-note")).to_contain_text("runs/short", timeout=30_000)
    pg.fill("#r-frame", str(i))
    pg.dispatch_event("#r-frame", "input")
    pg.wait_for_timeout(800)
    pg.reload()
    expect(pg.locator("#tabs button.active")).to_have_text("Run", timeout=20_000)
    expect(pg.locator("#r-frame")).to_have_value(str(i), timeout=30_000)
    expect(pg.locator("#r-figure line.blowarrow").first).to_be_attached()


@pytest.mark.slow
def test_two_tabs_run_at_once(page, studio) -> None:
    tabs = [page, page.context.new_page()]
    tabs[1].goto(studio.page)
    for pg in tabs:
        expect(pg.locator("#problems .ok")).to_be_visible(timeout=20_000)
        open_example(pg, "examples/short.toml")
        pg.click("#tabs button[data-tab=run]")
        pg.uncheck("#r-save")
    for pg in tabs:
        pg.click("#r-run")
    for pg in tabs:
        expect(pg.locator("#r-metrics .verdict")).to_be_visible(timeout=120_000)
        expect(pg.locator("#r-progress")).to_contain_text("done in")
        expect(pg.locator("#r-progress")).not_to_contain_text("cancelled")
        # the job has ended (its last event can come after the verdict is drawn): a click now
        # starts a new run instead of cancelling the finished one
        expect(pg.locator("#r-run")).to_have_text("Run experiment", timeout=30_000)
    assert tabs[0].evaluate("studio.client") != tabs[1].evaluate("studio.client")
    # an edit re-runs a live run by itself (auto-run): the button turns to "Cancel run" before
    # the job's id is known, and a click then cancels that run, which is not started again
    pg = tabs[0]
    long = pg.input_value("#code").replace("free_cycles = 2.0", "free_cycles = 400.0")
    pg.fill("#code", long)
    expect(pg.locator("#r-run")).to_have_text("Cancel run")
    pg.click("#r-run")
    expect(pg.locator("#r-progress")).to_contain_text(
        "cancelled: cancelled by the user", timeout=20_000
    )
    expect(pg.locator("#view-run .stalenote")).to_contain_text("cancelled by the user")
    expect(pg.locator("#r-run")).to_have_text("Run experiment")
    # with auto-run off, a click starts the edited run and the next click cancels it
    pg.uncheck("#autorun")
    pg.fill("#code", long.replace("free_cycles = 400.0", "free_cycles = 401.0"))
    pg.click("#r-run")
    expect(pg.locator("#r-run")).to_have_text("Cancel run")
    pg.click("#r-run")
    expect(pg.locator("#r-progress")).to_contain_text(
        "cancelled: cancelled by the user", timeout=20_000
    )
    expect(pg.locator("#r-run")).to_have_text("Run experiment")
    tabs[1].close()


def test_open_study_and_evolution_folders(page, root: Path) -> None:
    pg = page
    study = root / "results" / "st"
    study.mkdir(parents=True)
    variant = {"lsystem": {"axiom": "A", "iterations": 8, "rules": ["A -> BAB", "B -> abb"]}}
    (study / "study.json").write_text(json.dumps({"name": "st", "variants": {"default": variant}}))
    rate = {"k": 1, "n": 2, "rate": 0.5, "ci": [0.09, 0.91]}
    fam = {"success": rate, "held_control": rate, "trained": rate, "free_rel_rmse": {"median": 0.1}}
    summary = {"families": {"default": {"grown": fam, "delaunay": fam}}, "comparisons": []}
    (study / "summary.json").write_text(json.dumps(summary))
    rows = [
        {
            "task": f"default/{f}/0000{i}",
            "variant": "default",
            "family": f,
            "seed": 10 + i,
            "success": i == 0,
            "free_rel_rmse": 0.05 * (i + 1),
            "masses": 19,
            "springs": 43,
        }
        for f in ("grown", "delaunay")
        for i in range(2)
    ]
    (study / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    evo = root / "results" / "evo"
    (evo / "best").mkdir(parents=True)
    (evo / "best" / "experiment.toml").write_text(
        (REPO / "examples/paper/experiment.toml").read_text()
    )
    hist = [
        {
            "generation": g,
            "fitness": {"score": g / 4},
            "genome": {"axiom": "A", "rules": [["A", "BAB", 1.0]]},
        }
        for g in range(4)
    ]
    (evo / "history.jsonl").write_text("".join(json.dumps(h) + "\n" for h in hist))
    (evo / "summary.json").write_text(
        json.dumps({"generations": 4, "evaluations": 4, "best": {"score": 0.75}})
    )
    # a study file opens as a form: its keys edited in the text in place, the CLI's errors at
    # their keys, saved with its mode kept, and its results folder opened from it
    sfile = root / "results" / "small.toml"
    sfile.write_text((REPO / "examples/study/small.toml").read_text())
    sfile.chmod(0o640)
    bad = root / "results" / "bad-study.toml"
    bad.write_text(sfile.read_text().replace("networks = 3", "networks = 0"))
    with pytest.raises(ConfigError) as refused:  # what lmorph study says (commands/study.py)
        load_study(bad)
    want = str(refused.value).replace(str(bad), "results/small.toml")
    bad.unlink()
    pg.click("#tabs button[data-tab=results]")
    pg.locator('#f-list div[data-path="results"]').click()
    pg.locator('#f-list div[data-path="results/small.toml"]').click()
    detail = pg.locator("#f-detail")
    expect(detail.locator("h3")).to_have_text("study file results/small.toml")
    field = lambda k: detail.locator(f'input[data-key="{k}"]')  # noqa: E731
    expect(field("study.networks")).to_have_value("3")
    field("study.networks").fill("0")
    field("study.networks").press("Tab")
    expect(detail.locator('tr[data-key="study.networks"] .errtext')).to_have_text(want)
    assert "networks = 0" in pg.input_value("#code")
    shot(pg, "form")
    field("study.networks").fill("1")
    field("study.networks").press("Tab")
    expect(detail.locator("tr.bad")).to_have_count(0)
    expect(field("study.name")).to_have_value("small")
    field("study.name").fill("tiny")
    field("study.name").press("Tab")
    expect(pg.locator("#code")).to_have_value(re.compile(r'\nname = "tiny"\n'))
    expect(field("study.families")).to_have_value('["grown", "delaunay", "uniform"]')
    field("study.families").fill('["grown", "delaunay"]')
    field("study.families").press("Tab")
    expect(detail.locator("[data-testid=file-settings]")).to_contain_text("grown, delaunay")
    field("study.evaluations").fill('["closed_loop"]')
    field("study.evaluations").press("Tab")
    expect(detail.locator("[data-testid=file-settings]")).not_to_contain_text("narma10")
    # the file is read once the save's answer is in (the page's state may change before)
    saving = lambda r: r.url.endswith("/api/file") and r.request.method == "POST"  # noqa: E731
    with pg.expect_response(saving):
        detail.locator("button", has_text="Save").click()
    expect(pg.locator("#docname")).not_to_have_class("modified")
    saved = sfile.read_text()
    assert "networks = 1" in saved and 'families = ["grown", "delaunay"]' in saved
    assert saved.startswith("# A tiny study") and (sfile.stat().st_mode & 0o777) == 0o640
    # run it here (lmorph study, serially): one network of each family, then its results open
    detail.locator("#ff-out").fill("results/small-out")
    detail.locator("#ff-run").click()
    expect(detail.locator("h3")).to_have_text("study tiny", timeout=90_000)
    expect(detail.locator(".info").first).to_contain_text("2 rows · results/small-out")
    rows = (root / "results/small-out/results.jsonl").read_text().splitlines()
    assert sorted(json.loads(r)["family"] for r in rows) == ["delaunay", "grown"]
    pg.locator('#f-list div[data-path="results/small.toml"]').click()
    expect(detail.locator("h3")).to_have_text("study file results/small.toml")
    detail.locator("#ff-out").fill("results/st")
    expect(detail.locator("[data-testid=file-command]")).to_have_text(
        "lmorph study results/small.toml -o results/st"
    )
    detail.locator("button", has_text="open results").click()
    expect(detail.locator("h3")).to_have_text("study st")
    # the same results opened again from the list: wait for that opening, not the first one's
    with pg.expect_response(lambda r: "/api/open?path=results%2Fst" in r.url):
        pg.locator('#f-list div[data-path="results/st"]').click()
    expect(detail.locator("h3")).to_have_text("study st")
    expect(detail).to_contain_text("0.5 (1/2) [0.09, 0.91]")
    expect(detail.locator("svg circle")).to_have_count(4)
    # the strip plot zooms along its axis about the pointer; the points keep their size
    dots = detail.locator("svg circle")
    for i in range(4):
        expect(dots.nth(i)).to_be_visible()

    def boxes() -> list[dict[str, float]]:
        # a box is None while a late render of the same results replaces the drawing
        for _ in range(100):
            got = [dots.nth(i).bounding_box() for i in range(4)]
            if all(b is not None for b in got):
                return got  # type: ignore[return-value]
            pg.wait_for_timeout(50)
        raise AssertionError("the strip plot's points did not stay visible")

    spread = lambda: (lambda xs: max(xs) - min(xs))([b["x"] for b in boxes()])  # noqa: E731
    s0, r0 = spread(), boxes()[0]["width"]
    box = detail.locator("svg.viewsvg").bounding_box()
    pg.mouse.move(box["x"] + box["width"] * 0.6, box["y"] + box["height"] / 2)
    pg.mouse.wheel(0, -200)
    assert spread() > 1.3 * s0 and boxes()[0]["width"] == pytest.approx(r0, abs=0.3)
    detail.locator(".fitbtn").click()
    assert spread() == pytest.approx(s0, abs=0.5)
    detail.locator("button", has_text="edit").first.click()
    expect(pg.locator("#docname")).to_contain_text("results/st/default-10.toml")
    assert "seed = 10" in pg.input_value("#code")
    expect(pg.locator("#g-label")).to_contain_text("instruction 45 / 45")
    pg.click("#tabs button[data-tab=results]")
    pg.locator('#f-list div[data-path="results/evo"]').click()
    expect(detail.locator("h3")).to_have_text("evolution results/evo")
    expect(detail).to_contain_text("A : A -> BAB")
    expect(detail.locator("canvas").first).to_be_visible()
    detail.locator("button", has_text="best/experiment.toml").click()
    expect(pg.locator("#docname")).to_have_text("results/evo/best/experiment.toml")


def test_a_suite_studys_task_table_and_the_task_selector(page, root: Path) -> None:
    pg = page
    study = root / "results" / "suite"
    study.mkdir(parents=True)
    (study / "study.json").write_text(json.dumps({"name": "suite", "variants": {}}))
    ok = {"rate": 1.0, "low": 0.51, "high": 1.0, "k": 4, "n": 4}
    half = {"rate": 0.5, "low": 0.15, "high": 0.85, "k": 2, "n": 4}
    tasks = {
        "paper": {"paper/grown": {"success": ok}, "paper/delaunay": {"success": half}},
        "figure_eight": {"paper/grown": {"success": half}},
    }
    (study / "summary.json").write_text(json.dumps({"families": {}, "tasks": tasks}))
    (root / "examples" / "suite").mkdir(exist_ok=True)
    shutil.copy(REPO / "examples" / "suite" / "standard.toml", root / "examples" / "suite")
    pg.click("#tabs button[data-tab=results]")
    pg.locator('#f-list div[data-path="results"]').click()
    pg.locator('#f-list div[data-path="results/suite"]').click()
    table = pg.locator("#f-detail [data-testid=task-table]")
    expect(table).to_be_visible()
    expect(table.locator("th")).to_have_text(["task", "paper/grown", "paper/delaunay"])
    expect(table.locator("tr").nth(1)).to_contain_text("4/4 = 1 [0.51, 1]")
    expect(table.locator("tr").nth(2).locator("td").nth(2)).to_have_text("–")
    # the heat map: green at rate 1, white text on it; half way at 0.5
    cells = table.locator("td[data-rate]")
    colours = cells.evaluate_all(
        "cs => cs.map(c => [getComputedStyle(c).backgroundColor, getComputedStyle(c).color])"
    )
    assert colours == [
        ["rgb(46, 125, 50)", "rgb(255, 255, 255)"],
        ["rgb(150, 190, 152)", "rgb(0, 0, 0)"],
        ["rgb(150, 190, 152)", "rgb(0, 0, 0)"],
    ]
    # the selector reads the registry and the example suite (reload: the suite file is new)
    pg.reload()
    expect(pg.locator("#problems .ok")).to_be_visible(timeout=20_000)
    pg.click("#tabs button[data-tab=run]")
    select = pg.locator("#r-task")
    expect(select.locator("optgroup[label='examples/suite/standard.toml'] option")).to_contain_text(
        ["paper", "ellipse", "figure_eight", "torque_limit"]
    )
    names = select.locator("option").all_inner_texts()
    assert names[:2] == ["the file's experiment", "closed_loop"]
    assert "multitask" not in " ".join(names) and "arm_narma10" not in " ".join(names)
    select.select_option(label="figure_eight (closed_loop)")
    assert "figure-eight" in select.locator("option:checked").get_attribute("title")
    # a short run as that task, saved: the note and the drawing name it; a reload keeps the
    # choice; the run folder reopened names the task it ran (its meta.json records it)
    open_example(pg, "examples/short.toml")
    pg.click("#tabs button[data-tab=run]")
    pg.fill("#r-out", "runs/eight")
    pg.click("#r-run")
    expect(pg.locator("#r-note")).to_contain_text("task figure_eight (closed_loop)", timeout=60_000)
    hud = pg.locator("#r-figure [data-testid=hud-label]")
    expect(hud).to_contain_text("task figure_eight (closed_loop)")
    assert pg.evaluate("studio.run.task.config.trajectory.kind") == "figure-eight"
    pg.evaluate("saveHashNow()")  # (the page writes the URL 400 ms after a change)
    pg.reload()
    expect(pg.locator("#problems .ok")).to_be_visible(timeout=20_000)
    expect(pg.locator("#r-task option:checked")).to_have_text("figure_eight (closed_loop)")
    pg.click("#tabs button[data-tab=results]")
    expect(pg.locator("#f-path")).to_have_text(re.compile("^/"))  # (listed)
    while (here := pg.locator("#f-path").inner_text()) != "/":  # up to the root, one listing
        pg.click("#f-up")  # at a time
        expect(pg.locator("#f-path")).not_to_have_text(here)
    pg.locator('#f-list div[data-path="runs"]').click()
    pg.locator('#f-list div[data-path="runs/eight"]').click()
    expect(pg.locator("#r-note")).to_contain_text(
        "task figure_eight (closed_loop) · run directory runs/eight (complete)"
    )
    expect(hud).to_contain_text("task figure_eight (closed_loop)")
    expect(pg.locator("#r-note")).to_contain_text("masses replayed", timeout=30_000)
    expect(pg.locator("#r-note")).to_contain_text("task figure_eight (closed_loop)")
