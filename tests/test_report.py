"""``graspdata report``: the page holds what stats, validate and score say (read back from the
HTML), the thumbnails it promises (capped by ``max_images``), nothing that needs the network;
its bad inputs fail like score's. The page in a real browser: tests/test_report_browser.py.

The predictions are the ground truth jittered (``jittered``), written with the predictions
writer: some images exact, some moved or turned, every fourth without a prediction."""

from __future__ import annotations

import json
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from conftest import gs, run

from graspdata import converters, predictions
from graspdata.dataset import Sample
from graspdata.jobs.report import THUMB
from graspdata.schema import GraspSet
from graspdata.viz import CORRECT, HIGHLIGHT, PREDICTION, Rule, render


def jittered(data: Path, out: Path, seed: int = 0) -> Path:
    """Predictions for ``data``: the first three positives of each sample, centres moved by a
    few px and angles turned by up to ~0.6 rad (more for every third sample), scores
    descending; every fourth sample has none."""
    rng = np.random.default_rng(seed)
    preds = {}
    for i, s in enumerate(converters.read(data).samples):
        g = s.grasps.positives()[:3]
        if i % 4 == 3 or not len(g):
            continue
        p = g.params.copy()
        p[:, :2] += rng.normal(0, 3 + 4 * (i % 3), (len(g), 2))
        p[:, 4] = np.mod(p[:, 4] + rng.normal(0, 0.3 * (i % 3), len(g)), np.pi)
        preds[s.id] = GraspSet.from_params(*p.T, score=np.linspace(0.9, 0.5, len(g)))
    predictions.write(out, preds)
    return out


def flawed(sample_data: Path, dst: Path) -> Path:
    """sample_data/cornell with one problem of each kind validate reports from grasps: a
    duplicate (pcd0000), a skipped zero-size record (pcd0001), a centre outside (pcd0002), a NaN
    corner (pcd0003), a quad far from a rectangle (pcd0004)."""
    shutil.copytree(sample_data / "cornell", dst)
    with open(dst / "pcd0000cpos.txt", "a") as f:
        f.write("".join((dst / "pcd0000cpos.txt").read_text().splitlines(True)[:4]))
    extra = {
        "pcd0001": "10 10\n10 10\n10 10\n10 10\n",
        "pcd0002": "300 190\n340 190\n340 210\n300 210\n",
        "pcd0003": "NaN NaN\n1 2\n3 4\n5 6\n",
        "pcd0004": "100 100\n160 100\n170 140\n100 130\n",
    }
    for sid, text in extra.items():
        with open(dst / f"{sid}cpos.txt", "a") as f:
            f.write(text)
    return dst


class Page(HTMLParser):
    """What a test reads back from the page: the ``data-count`` values, per section the
    gallery tiles (their data-id), problem items and thumbnails, and every URL it names."""

    def __init__(self, html: str) -> None:
        super().__init__()
        self.counts: dict[str, dict[str, str]] = {}
        self.tiles: dict[str, list[str]] = {}
        self.thumbs: dict[str, int] = {}
        self.problems: list[str] = []
        self.rows: list[str] = []
        self.urls: list[str] = []
        self.scripts_with_src = 0
        self._section = ""
        self._count: str | None = None
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self._section = a["id"]
        for k in ("src", "href"):
            if k in a:
                self.urls.append(a[k] or "")
        if tag == "script" and "src" in a:
            self.scripts_with_src += 1
        if tag == "dd" and "data-count" in a:
            self._count = a["data-count"]
        if tag == "figure":
            self.tiles.setdefault(self._section, []).append(a["data-id"])
        if tag == "img" and "thumb" in (a.get("class") or ""):
            self.thumbs[self._section] = self.thumbs.get(self._section, 0) + 1
        if tag == "li" and a.get("class") == "problem":
            self.problems.append(a["data-sample"])
        if tag == "tr" and self._section == "score" and "class" in a:
            self.rows.append(a["class"])

    def handle_data(self, data):
        if self._count is not None:
            self.counts.setdefault(self._section, {})[self._count] = data
            self._count = None


def report(*args) -> tuple[int, dict | str]:
    r = run("report", *args, "--json", "-q")
    return r.exit_code, (json.loads(r.stdout) if r.exit_code == 0 else r.output)


def cli_json(*args) -> dict:
    r = run(*args, "--json")
    assert r.exit_code in (0, 1) and r.stdout.startswith("{"), r.output  # 1: validate found errors
    return json.loads(r.stdout)


@pytest.fixture
def cornell_preds(tmp_path, sample_data) -> tuple[Path, Path]:
    return sample_data / "cornell", jittered(sample_data / "cornell", tmp_path / "preds.json")


def test_counts_equal_stats_and_score(tmp_path, cornell_preds):
    data, preds = cornell_preds
    out = tmp_path / "r.html"
    code, rep = report(data, "--preds", preds, "--out", out)
    assert code == 0, rep
    page = Page(out.read_text(encoding="utf-8"))
    st = cli_json("stats", data)
    sc = cli_json("score", preds, "--gt", data)
    summary = page.counts["summary"]
    for key in ("samples", "grasps", "positives", "negatives", "format"):
        assert summary[key] == str(st[key]), key
    assert summary["skipped_records"] == str(st["skipped"]["records"])
    assert summary["sizes"] == ", ".join(f"{k} ({v})" for k, v in st["images"]["sizes"].items())
    shown = page.counts["score"]
    assert shown["images"] == str(sc["images"]) and shown["correct"] == str(sc["correct"])
    assert shown["accuracy"] == f"{100 * sc['accuracy']:.2f} %"
    assert shown["missing"] == str(len(sc["missing"]))
    assert shown["entries"] == str(sc["predictions"]["entries"])
    assert rep["score"]["accuracy"] == sc["accuracy"] and rep["samples"] == st["samples"]
    # one gallery tile per sample, one table row per image, one failure tile per wrong image,
    # worst first: no prediction, then by top-1 IoU from lowest (the per-image JSON's values)
    ids = [s["image"] for s in sc["per_image"]]
    assert page.tiles["gallery"] == ids
    assert page.rows == ["" if r["correct"] else "wrong" for r in sc["per_image"]]
    wrong = [r for r in sc["per_image"] if not r["correct"]]
    worst = sorted(wrong, key=lambda r: -1 if r["top1_iou"] is None else r["top1_iou"])
    assert page.tiles["failures"] == [r["image"] for r in worst]
    assert 0 < len(wrong) < len(ids)  # the jitter gives both kinds


def test_the_page_needs_no_network(tmp_path, cornell_preds):
    data, preds = cornell_preds
    out = tmp_path / "r.html"
    assert report(data, "--preds", preds, "--out", out)[0] == 0
    html = out.read_text(encoding="utf-8")
    page = Page(html)
    assert page.scripts_with_src == 0 and '<link rel="stylesheet"' not in html
    assert page.urls and all(u.startswith(("data:", "#")) for u in page.urls), page.urls
    assert "@import" not in html and "url(" not in html
    assert "default-src 'none'" in html  # the CSP: the browser refuses any request


def test_max_images_caps_every_gallery(tmp_path, cornell_preds):
    data, preds = cornell_preds
    big, small = tmp_path / "big.html", tmp_path / "small.html"
    assert report(data, "--preds", preds, "--out", big)[0] == 0
    code, rep = report(data, "--preds", preds, "--out", small, "--max-images", 3)
    assert code == 0
    page = Page(small.read_text(encoding="utf-8"))
    assert len(page.tiles["gallery"]) == 3 and len(page.tiles["failures"]) == 3
    assert rep["gallery"] == {"shown": 3, "left_out": 9} and rep["score"]["failures_shown"] == 3
    html = small.read_text(encoding="utf-8")
    assert "9 more samples not shown" in html
    assert f"{rep['score']['failures'] - 3} more failures not shown" in html
    n_failures = rep["score"]["failures"]
    assert html.count("data:image/jpeg") == 3 + 3  # no problems in sample_data
    assert big.read_text(encoding="utf-8").count("data:image/jpeg") == 12 + n_failures


def test_problems_listed_with_file_line_and_thumbnail(tmp_path, sample_data):
    data = flawed(sample_data, tmp_path / "flawed")
    out = tmp_path / "r.html"
    code, rep = report(data, "--out", out)
    assert code == 0, rep
    html = out.read_text(encoding="utf-8")
    page = Page(html)
    found = cli_json("validate", data)
    assert rep["problems"]["total"] == len(found["problems"]) == len(page.problems)
    assert page.counts["problems"]["errors"] == str(found["errors"])
    assert page.counts["problems"]["warnings"] == str(found["warnings"])
    for p in found["problems"]:
        where = p["file"] if p["line"] is None else f"{p['file']}:{p['line']}"
        assert f"<code>{where}</code>" in html
    with_sample = [p["sample"] for p in found["problems"] if p["sample"]]
    assert sorted(with_sample) == ["pcd0000", "pcd0002", "pcd0004"]
    assert page.thumbs["problems"] == len(with_sample)  # the skips have no sample to show
    assert rep["problems"]["shown"] == 3
    assert rep["notes"] == ["reading skipped 2 record(s) (2 grasps)"]  # the NaN and zero-size
    code, rep = report(data, "--out", out, "--max-images", 1)
    assert Page(out.read_text(encoding="utf-8")).thumbs["problems"] == 1


def test_validate_names_the_grasps_of_each_problem(tmp_path, sample_data):
    data = flawed(sample_data, tmp_path / "flawed")
    found = {p["code"]: p for p in cli_json("validate", data)["problems"]}
    n = {s.id: int(s.grasps.label.sum()) for s in converters.read(data).samples}
    # each appended grasp is its sample's last positive (negatives come after them)
    assert found["duplicate"]["grasps"] == [n["pcd0000"] - 1]
    assert found["centre-outside"]["grasps"] == [n["pcd0002"] - 1]
    assert found["not-rectangle"]["grasps"] == [n["pcd0004"] - 1]
    assert found["skipped-record"]["grasps"] == []


def _blank_sample(grasps: GraspSet) -> Sample:
    return Sample("s", grasps, image=None, size=(200, 100))


def _colour(img: np.ndarray, rgb) -> np.ndarray:
    return (img == np.array(rgb, np.uint8)).all(axis=-1)


def _thumb(sample: Sample, preds: GraspSet | None = None, **kw) -> np.ndarray:
    """The picture the report draws (viz's, fitted into THUMB px, no depth panel)."""
    return render(sample, preds, size=THUMB, depth=False, **kw).image


def test_highlighted_grasps_are_drawn_over_the_others():
    g = gs((50, 50, 40, 20, 0.0), (150, 50, 40, 20, 0.0))
    plain = _thumb(_blank_sample(g))
    hi = _thumb(_blank_sample(g), highlight=(1,))
    assert not _colour(plain, HIGHLIGHT.jaw).any()
    ys, xs = np.nonzero(_colour(hi, HIGHLIGHT.jaw))
    # only around grasp 1: x in 130..170, y in 40..60 (3 px lines)
    assert xs.min() >= 127 and xs.max() <= 173 and ys.min() >= 37 and ys.max() <= 63


def test_thumbnails_shrink_before_drawing():
    g = gs((500, 250, 200, 100, 0.0))
    img = _thumb(Sample("s", g, size=(1000, 500)), highlight=(0,))
    assert img.shape == (160, 320, 3)  # 1000×500 fitted into 320 px: scale 0.32
    ys, xs = np.nonzero(_colour(img, HIGHLIGHT.jaw))
    assert xs.min() >= 0.32 * 400 - 2 and xs.max() <= 0.32 * 600 + 2  # drawn at the new scale


def test_small_images_are_not_enlarged():
    img = _thumb(Sample("s", gs((50, 50, 40, 20, 0.0)), size=(200, 100)))
    assert img.shape == (100, 200, 3)


def test_scored_colours_predictions_by_correctness():
    gt = _blank_sample(gs((50, 50, 40, 20, 0.0)))
    preds = gs((150, 50, 40, 20, 0.0), (50, 50, 40, 20, 0.0), score=[0.9, 0.5])
    both = _thumb(gt, preds, top=2)
    ys, xs = np.nonzero(_colour(both, CORRECT.jaw))
    assert xs.max() < 100  # the correct one is the second-ranked, on the ground truth
    ys, xs = np.nonzero(_colour(both, PREDICTION.jaw))
    assert xs.min() > 100
    none = _thumb(gt, preds, top=1)
    assert not _colour(none, CORRECT.jaw).any() and _colour(none, PREDICTION.jaw).any()
    # a stricter rule turns the exact one wrong too (IoU 1 is not above 1)
    strict = _thumb(gt, preds, top=2, rule=Rule(iou=1.0))
    assert not _colour(strict, CORRECT.jaw).any()


def _error_line(output: str) -> str:
    lines = [x for x in output.splitlines() if x.startswith("error:")]
    assert len(lines) == 1, output
    return lines[0]


def test_bad_inputs_fail_as_score_does(tmp_path, sample_data, cornell_preds):
    data, preds = cornell_preds
    # unreadable DATA: a LabelImg2 file that is not XML
    bad = tmp_path / "bad"
    shutil.copytree(sample_data / "labelimg2", bad)
    (bad / "pcd0003.xml").write_text("<annotation><object>")
    good = jittered(sample_data / "labelimg2", tmp_path / "p2.json")
    # PREDS for other images: the Cornell predictions against the Jacquard set
    other = sample_data / "jacquard"
    # an output that cannot be written: below a file
    blocked = tmp_path / "file.txt"
    blocked.write_text("x")
    cases = [
        (["score", good, "--gt", bad], ["report", bad, "--preds", good]),
        (["score", preds, "--gt", other], ["report", other, "--preds", preds]),
        (
            ["score", preds, "--gt", data, "--per-image", blocked / "out"],
            ["report", data, "--preds", preds, "--out", blocked / "out"],
        ),
    ]
    for score_args, report_args in cases:
        s, r = run(*score_args), run(*report_args, "-q")
        assert r.exit_code == s.exit_code != 0, (s.output, r.output)
        assert _error_line(r.output) == _error_line(s.output)
        assert "Traceback" not in r.output
    assert not (blocked.parent / "out").exists() and blocked.read_text() == "x"
    assert (bad / "pcd0003.xml").read_text() == "<annotation><object>"  # inputs untouched


def test_out_that_is_a_folder_is_refused(tmp_path, sample_data):
    r = run("report", sample_data / "cornell", "--out", tmp_path)
    assert r.exit_code == 2 and re.search(r"--out.*is a directory", r.output), r.output


def test_accuracy_at_angle_equals_scoring_again():
    """The angle curve from one scoring equals scoring again at each angle threshold."""
    from graspdata import scoring

    rng = np.random.default_rng(3)
    gt, preds = {}, {}
    for i in range(40):
        p = np.column_stack(
            [rng.uniform(50, 250, 4), rng.uniform(50, 150, 4), rng.uniform(20, 50, 4),
             rng.uniform(8, 20, 4), rng.uniform(0, np.pi, 4)]
        )  # fmt: skip
        gt[f"i{i}"] = GraspSet.from_params(*p.T)
        q = p[:3].copy()
        q[:, :2] += rng.normal(0, 5, (3, 2))
        q[:, 4] = np.mod(q[:, 4] + rng.normal(0, 0.5, 3), np.pi)
        preds[f"i{i}"] = GraspSet.from_params(*q.T, score=rng.uniform(0, 1, 3))
    angles = np.radians([5, 10, 20, 30, 45, 90])
    for k in (1, 2, None):
        once = scoring.score(gt, preds, top_k=k).accuracy_at_angle(angles)
        again = [scoring.score(gt, preds, angle_threshold=a, top_k=k).accuracy for a in angles]
        assert list(once.values()) == pytest.approx(again)
        assert len(set(again)) > 2  # the curve moves
