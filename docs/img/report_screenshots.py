"""Remake report-summary.png, report-problems.png, report-gallery.png and report-failures.png
here: `python docs/img/report_screenshots.py` from the repository root (needs the dev extra and
a Chromium; GRASPDATA_CHROMIUM names another browser).

Summary, gallery and failures are `graspdata report sample_data/cornell --preds P`, P being the
ground truth jittered with the predictions writer (tests/test_report.py's `jittered`); the
problems are those of a copy of sample_data/cornell with one flaw of each kind added
(`flawed`), since the sample data itself has none.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests"))

from test_report import flawed, jittered  # noqa: E402
from test_report_browser import chromium  # noqa: E402

from graspdata.jobs.report import ReportOptions, report  # noqa: E402
from graspdata.jobs.score import ScoreOptions  # noqa: E402


def main() -> None:
    from playwright.sync_api import sync_playwright

    data = REPO / "sample_data" / "cornell"
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        preds = jittered(data, t / "preds.json")
        report(ReportOptions(data, t / "r.html", score=ScoreOptions(preds=preds, gt=data)))
        report(ReportOptions(flawed(REPO / "sample_data", t / "flawed"), t / "f.html"))
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path=chromium(), args=["--no-sandbox"])
            pg = b.new_page(viewport={"width": 1200, "height": 900})
            shots = {"r.html": ("summary", "gallery", "failures"), "f.html": ("problems",)}
            for page, sections in shots.items():
                pg.goto((t / page).as_uri())
                for s in sections:
                    pg.locator(f"#{s}").screenshot(path=str(REPO / f"docs/img/report-{s}.png"))
            b.close()


if __name__ == "__main__":
    main()
