"""The real Cornell release folder ``cornell-release/01`` (50 samples, as its users download it:
CRLF files, some mixing CRLF and LF, trailing spaces, a NaN rectangle in pcd0165cpos, the
0-byte pcd0154cneg.txt) through every command, via the CLI.

Expected counts come from the files themselves, counted here without graspdata (non-blank
lines / 4) and checked against the figures counted by hand with a shell command
(``for f in *cpos.txt; do echo $(( $(grep -c '[^[:space:]]' $f) / 4 )); done``: 241 cpos and
147 cneg rectangles)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

from graspdata import converters

NAN_FILE, NAN_LINE = "pcd0165cpos.txt", 9  # its 3rd rectangle: "NaN NaN" at lines 9 and 12
EMPTY = "pcd0154cneg.txt"


def rectangles(path: Path) -> list[list[tuple[float, float]]]:
    """The file's 4-line groups as plain Python reads them (NaN groups included)."""
    rows = [ln.split() for ln in path.read_bytes().decode().splitlines() if ln.strip()]
    pts = [(float(x), float(y)) for x, y in rows]
    return [pts[i : i + 4] for i in range(0, len(pts), 4)]


@pytest.fixture
def release(corpus) -> Path:
    root = corpus / "cornell-release" / "01"
    if not root.is_dir():
        pytest.skip(f"real Cornell release folder not found at {root}")
    return root


@pytest.fixture
def counts(release) -> dict:
    pos = {f.name: rectangles(f) for f in sorted(release.glob("*cpos.txt"))}
    neg = {f.name: rectangles(f) for f in sorted(release.glob("*cneg.txt"))}
    n_pos, n_neg = sum(map(len, pos.values())), sum(map(len, neg.values()))
    assert (len(pos), len(neg), n_pos, n_neg) == (50, 50, 241, 147)  # the shell's counts
    assert (release / EMPTY).stat().st_size == 0
    return {"pos": pos, "neg": neg, "positives": n_pos - 1, "negatives": n_neg}  # 1 NaN group


def test_stats(release, counts):
    code, out = run_cli("stats", release, "--json")
    assert code == 0, out
    st = json.loads(out)
    assert (st["samples"], st["positives"], st["negatives"]) == (
        50,
        counts["positives"],
        counts["negatives"],
    )
    assert st["skipped"]["examples"] == [f"{release / NAN_FILE}:{NAN_LINE}: NaN corner"]


def test_validate_reports_the_empty_file_as_information(release):
    code, out = run_cli("validate", release, "--json")
    doc = json.loads(out)
    info = [p for p in doc["problems"] if p["level"] == "info"]
    assert [(Path(p["file"]).name, p["code"]) for p in info] == [(EMPTY, "empty-file")]
    # No error: the NaN rectangle the release really holds is a warning (left out, reported),
    # and nothing but information is said of the empty file.
    assert code == 0 and doc["errors"] == 0
    skipped = [p for p in doc["problems"] if p["code"] == "skipped-record"]
    assert [(Path(p["file"]).name, p["line"], p["level"]) for p in skipped] == [
        (NAN_FILE, NAN_LINE, "warning")
    ]
    code, _ = run_cli("validate", release, "--fail-on", "warning")
    assert code == 1


def test_original_style_reproduces_every_file(release, tmp_path):
    out = tmp_path / "orig"
    args = ["--to", "cornell", "--cornell-style", "original", "--images", "none"]
    code, msg = run_cli("convert", release, out, *args)
    assert code == 0, msg
    names = sorted(f.name for f in release.glob("*.txt"))
    assert sorted(f.name for f in out.glob("*.txt")) == names and len(names) == 100
    for name in names:
        want = (release / name).read_bytes()
        if name == NAN_FILE:  # the skipped NaN rectangle (lines 9-12) is the only change
            lines = want.split(b"\n")
            want = b"\n".join(lines[: NAN_LINE - 1] + lines[NAN_LINE + 3 :])
        assert (out / name).read_bytes() == want, name
    assert (out / EMPTY).read_bytes() == b""


def _params(s) -> np.ndarray:
    g = s.grasps[s.grasps.label]
    return np.stack([g.x, g.y, g.w, g.h, g.theta], axis=1)


@pytest.mark.parametrize("fmt", ["cornell", "labelimg2", "rolabelimg", "jacquard", "csv"])
def test_convert_to_every_format_and_back(release, counts, tmp_path, fmt):
    mid, back = tmp_path / fmt, tmp_path / "back"
    code, out = run_cli("convert", release, mid, "--to", fmt, "--images", "link", "--json")
    assert code == 0, out
    rep = json.loads(out)
    keeps_negatives = fmt in ("cornell", "csv")
    # Where the format cannot hold negatives each cneg rectangle is a counted skip naming its
    # cneg file: as many as the files hold.
    neg_skips = [k for k in rep["skips"] if k["file"].endswith("cneg.txt")]
    assert sum(k["count"] for k in neg_skips) == (0 if keeps_negatives else counts["negatives"])
    assert {Path(k["file"]).name for k in neg_skips} == (
        set() if keeps_negatives else {n for n, r in counts["neg"].items() if r}
    )
    code, out = run_cli("convert", mid, back, "--to", "cornell", "--images", "none")
    assert code == 0, out
    src = {s.id: s for s in converters.read(release, "cornell")}
    got = {s.id: s for s in converters.read(back, "cornell")}
    assert set(got) == set(src)
    for sid, s in src.items():
        if keeps_negatives:  # the very same corners, labels included
            np.testing.assert_array_equal(got[sid].grasps.corners, s.grasps.corners)
            np.testing.assert_array_equal(got[sid].grasps.label, s.grasps.label)
        else:  # rectangles: the same x, y, w, h, θ of every positive
            np.testing.assert_allclose(_params(got[sid]), _params(s), atol=1e-6)
            assert not (~got[sid].grasps.label).any()
    written_neg = sum(int((~s.grasps.label).sum()) for s in got.values())
    assert written_neg == (counts["negatives"] if keeps_negatives else 0)


def test_score_predictions_built_from_the_files(release, counts, tmp_path):
    # One prediction per image: the rectangle of its file's first group (first-edge rule:
    # centre = mean, w = |p1-p0|, h = |p2-p1|, θ = direction of p0→p1), computed here from
    # the text. The last 10 images get it 1000 px away: expected accuracy 40/50.
    preds, wrong = [], []
    for k, (name, groups) in enumerate(sorted(counts["pos"].items())):
        (x0, y0), (x1, y1), (x2, y2), _ = groups[0]
        x = sum(p[0] for p in groups[0]) / 4 + (1000 if k >= 40 else 0)
        y = sum(p[1] for p in groups[0]) / 4
        w, h = math.hypot(x1 - x0, y1 - y0), math.hypot(x2 - x1, y2 - y1)
        theta = math.atan2(y1 - y0, x1 - x0) % math.pi
        sid = name[: -len("cpos.txt")]
        preds.append({"image": sid, "grasps": [{"x": x, "y": y, "w": w, "h": h, "theta": theta}]})
        if k >= 40:
            wrong.append(sid)
    pf = tmp_path / "preds.json"
    pf.write_text(json.dumps({"predictions": preds}))
    code, out = run_cli("score", pf, "--gt", release, "--json")
    assert code == 0, out
    doc = json.loads(out[out.index("{") :])
    assert (doc["images"], doc["correct"], doc["accuracy"]) == (50, 40, 0.8)
    assert doc["missing"] == []


@pytest.mark.slow
def test_draw_every_sample(release, tmp_path):
    code, out = run_cli("draw", release, "--out", tmp_path / "d")
    assert code == 0, out
    names = {p.name for p in (tmp_path / "d").iterdir()}
    assert names == {f"pcd{i:04d}.png" for i in range(150, 200)} | {"contact_sheet.png"}


@pytest.mark.slow
def test_augment_the_folder(release, tmp_path):
    code, out = run_cli("augment", release, tmp_path / "aug", "--json")
    assert code == 0, out
    rep = json.loads(out[out.index("{") :])
    assert (rep["samples_in"], rep["samples_out"], rep["read_skipped"]) == (50, 50, 1)
    assert rep["grasps_in"] == rep["grasps_out"] + rep["dropped"] == 387  # 240 + 147
    back = converters.read(tmp_path / "aug", "cornell")
    assert len(back) == 50 and back.n_grasps == rep["grasps_out"]


@pytest.mark.slow
def test_train_smoke_reads_the_folder(release, counts, tmp_path):
    pytest.importorskip("torch", reason="train needs torch")
    run = tmp_path / "run"
    args = ["train", release, "--out", run, "--preset", "smoke", "--epochs", "1"]
    code, out = run_cli(*args, "--input-size", "64", "--batch", "20", "--threads", "1", "--json")
    assert code == 0, out
    assert f"50 samples, {counts['positives'] + counts['negatives']} grasps" in out
    log = json.loads((run / "log.json").read_text())
    assert [r["epoch"] for r in log["history"]] == [1] and log["history"][0]["step"] == 2
