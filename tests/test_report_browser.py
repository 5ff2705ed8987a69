"""``graspdata report sample_data/cornell --preds P`` opened from disk in headless Chromium
(playwright driving the system browser): no console error, no request but the file itself,
the counts of stats / score --json, every gallery filled, the per-image table sorted by a
click, filtering, enlarging, and a screenshot that is not blank.

P is the ground truth jittered with the predictions writer (test_report.jittered). Skips, saying
why, where playwright or a Chromium executable is missing (``make test`` installs both)."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import SAMPLE_DATA, run
from test_report import flawed, jittered

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
pytestmark = pytest.mark.slow  # starting the browser and making the report: ~5-20 s


def chromium() -> str | None:
    """$GRASPDATA_CHROMIUM, else the first browser of CHROMIUM_NAMES on PATH."""
    env = os.environ.get("GRASPDATA_CHROMIUM")
    if env:
        return env
    return next((p for p in map(shutil.which, CHROMIUM_NAMES) if p), None)


@pytest.fixture(scope="module")
def browser():
    sync = pytest.importorskip(
        "playwright.sync_api", reason="playwright is not installed (pip install -e '.[dev]')"
    )
    exe = chromium()
    if exe is None:
        pytest.skip("no Chromium executable (apt-get install chromium, or set GRASPDATA_CHROMIUM)")
    args = ["--no-sandbox"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []
    with sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=args)
        yield b
        b.close()


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> dict:
    """The report, and what stats and score print for the same inputs."""
    tmp = tmp_path_factory.mktemp("report")
    data = SAMPLE_DATA / "cornell"
    preds = jittered(data, tmp / "preds.json")
    out = tmp / "report.html"
    r = run("report", data, "--preds", preds, "--out", out, "-q")
    assert r.exit_code == 0, r.output
    stats = json.loads(run("stats", data, "--json").stdout)
    score = json.loads(run("score", preds, "--gt", data, "--json").stdout)
    bad = tmp / "flawed.html"
    r = run("report", flawed(SAMPLE_DATA, tmp / "flawed"), "--out", bad, "-q")
    assert r.exit_code == 0, r.output
    return {"out": out, "stats": stats, "score": score, "flawed": bad}


@pytest.fixture
def page(browser, made):
    pg = browser.new_page(viewport={"width": 1280, "height": 900})
    pg.errors, pg.requests = [], []
    pg.on("console", lambda m: pg.errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: pg.errors.append(str(e)))
    pg.on("request", lambda r: pg.requests.append(r.url))
    pg.goto(made["out"].as_uri())
    yield pg
    pg.close()


def test_no_console_error_and_no_request(page, made):
    page.wait_for_load_state("load")
    page.click("#gallery figure.tile img")  # the scripts run on interaction too
    assert page.errors == []
    assert page.requests == [made["out"].as_uri()]


def count(page, section: str, key: str) -> str:
    return page.inner_text(f"#{section} [data-count={key}]")


def test_counts_shown_equal_stats_and_score(page, made):
    st, sc = made["stats"], made["score"]
    for key in ("samples", "grasps", "positives", "negatives"):
        assert count(page, "summary", key) == str(st[key])
    assert count(page, "summary", "skipped_records") == str(st["skipped"]["records"])
    assert count(page, "score", "images") == str(sc["images"])
    assert count(page, "score", "correct") == str(sc["correct"])
    assert count(page, "score", "accuracy") == f"{100 * sc['accuracy']:.2f} %"


def test_galleries_hold_the_expected_images(page, made):
    sc = made["score"]
    wrong = sum(not r["correct"] for r in sc["per_image"])
    assert page.locator("#gallery figure.tile img").count() == sc["images"] == 12
    assert page.locator("#failures figure.tile img").count() == wrong
    # every thumbnail decoded (a broken data: URI has naturalWidth 0)
    widths = page.eval_on_selector_all("img.thumb", "els => els.map(e => e.naturalWidth)")
    assert len(widths) == 12 + wrong + 6 and min(widths) > 0  # + the six plots


def iou_column(page) -> list[float]:
    cells = page.eval_on_selector_all(
        "#per-image tbody tr", "rows => rows.map(r => r.cells[3].dataset.v)"
    )
    return [float(v) for v in cells]


def test_sorting_by_iou_orders_the_table(page, made):
    button = page.locator("#per-image th button", has_text="top-1 IoU")
    button.click()
    up = iou_column(page)
    values = [v for v in up if not math.isnan(v)]
    assert values == sorted(values) and len(values) < len(up)  # some images have no prediction
    assert all(math.isnan(v) for v in up[len(values) :])  # none last
    button.click()
    down = [v for v in iou_column(page) if not math.isnan(v)]
    assert down == sorted(values, reverse=True)
    ids = page.eval_on_selector_all(
        "#per-image tbody tr", "rows => rows.map(r => r.cells[0].innerText)"
    )
    assert sorted(ids) == sorted(r["image"] for r in made["score"]["per_image"])


def test_filter_and_enlarge(page):
    page.fill("#gallery-filter", "pcd0003")
    assert page.inner_text("#gallery-shown") == "1"
    assert page.locator("#gallery figure.tile:visible").count() == 1
    page.fill("#gallery-filter", "")
    assert page.locator("#gallery figure.tile:visible").count() == 12
    page.click("#gallery figure.tile img")
    assert page.locator("#lightbox").is_visible()
    big = page.eval_on_selector("#lightbox img", "e => e.getBoundingClientRect().width")
    small = page.eval_on_selector("#gallery img.thumb", "e => e.getBoundingClientRect().width")
    assert big > 2 * small
    page.keyboard.press("Escape")
    assert not page.locator("#lightbox").is_visible()


def test_filter_by_problem(browser, made):
    pg = browser.new_page()
    pg.goto(made["flawed"].as_uri())
    codes = pg.eval_on_selector_all("#gallery-problem option", "os => os.map(o => o.value)")
    assert codes == ["", "centre-outside", "duplicate", "not-rectangle"]
    pg.select_option("#gallery-problem", "duplicate")
    shown = pg.eval_on_selector_all(
        "#gallery figure.tile:visible", "fs => fs.map(f => f.dataset.id)"
    )
    assert shown == ["pcd0000"] and pg.inner_text("#gallery-shown") == "1"
    pg.select_option("#gallery-problem", "")
    assert pg.locator("#gallery figure.tile:visible").count() == 12
    assert pg.locator("#problems li.problem img.thumb").count() == 3
    pg.close()


def test_screenshot_is_not_blank(page, tmp_path):
    page.locator("#gallery").scroll_into_view_if_needed()
    shot = Path(tmp_path / "page.png")
    page.screenshot(path=str(shot))  # the viewport: a full-page shot takes long on a busy box
    img = cv2.imread(str(shot))
    assert img.shape == (900, 1280, 3)
    assert img.std() > 20 and len(np.unique(img.reshape(-1, 3), axis=0)) > 1000


def test_only_the_pages_own_script_runs(browser, made, tmp_path):
    """The CSP (htmlpage.csp) lets the page's own inline script run (by its hash) and nothing
    injected: a second inline script and an on... attribute are blocked, and so are a form
    sent, a <base> and a frame."""
    html = made["out"].read_text(encoding="utf-8")
    bait = (
        "<script>document.title='injected'</script>"
        '<img src="data:," onerror="document.title=\'handler\'">'
        '<base href="https://example.invalid/">'
        '<iframe src="data:text/html,<p>x</p>"></iframe>'
        '<form id="f" action="https://example.invalid/"><input name="q"></form>'
    )
    hostile = tmp_path / "hostile.html"
    hostile.write_text(html.replace('<div id="lightbox">', bait + '<div id="lightbox">'))
    pg = browser.new_page()
    errors: list[str] = []
    requests: list[str] = []
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.on("request", lambda r: requests.append(r.url))
    pg.goto(hostile.as_uri())
    pg.wait_for_load_state("load")
    title = pg.title()
    pg.fill("#gallery-filter", "pcd0003")  # the page's own script still runs
    filtered = pg.inner_text("#gallery-shown")
    pg.evaluate("document.getElementById('f').submit()")
    pg.wait_for_timeout(300)
    url = pg.url
    pg.close()
    assert title.startswith("graspdata report")  # neither injected script ran
    assert filtered == "1"
    assert any("Content Security Policy" in e for e in errors)
    assert not [u for u in requests if "example.invalid" in u]  # no form sent, no base used
    assert url == hostile.as_uri()
