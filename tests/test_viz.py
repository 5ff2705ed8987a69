"""Pictures read back by pixel: predictions coloured by the scoring rule, outlines, the legend
band, the depth panel, thinning crowded scenes, failures worst first, the augment preview."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import gs, run

from graspdata.dataset import Sample
from graspdata.jobs.draw import DrawOptions, draw
from graspdata.viz import (
    BAND,
    HOLE,
    OUTLINE,
    PALETTES,
    SWATCH,
    draw_grasps,
    ramp,
    render,
    spread,
    verdicts,
)


def _near(img: np.ndarray, x: float, y: float, colour) -> bool:
    """``colour`` among the 3×3 pixels around (x, y)."""
    r, c = int(round(y)), int(round(x))
    return bool((img[r - 1 : r + 2, c - 1 : c + 2] == np.array(colour, np.uint8)).all(-1).any())


def _edge_points(corners: np.ndarray, a: int, b: int, n: int = 9) -> np.ndarray:
    """``n`` points inside the edge corner a → corner b (ends left out: corners are shared)."""
    t = np.linspace(0.2, 0.8, n)[:, None]
    return corners[a] + t * (corners[b] - corners[a])


# Two ground-truth grasps far apart; prediction A sits on the first, 3 px off (IoU 57/63 =
# 0.905 by hand: overlap 57×20 over 2·60·20 − 57·20), prediction B on the second turned 40°,
# beyond the 30° angle rule, so score counts it wrong although it overlaps well.
GT = gs((80, 80, 60, 20, 0.0), (220, 80, 60, 20, 0.0))
PRED = gs((83, 80, 60, 20, 0.0), (220, 80, 60, 20, math.radians(40)), score=[0.9, 0.8])


@pytest.mark.parametrize("palette", sorted(PALETTES))
def test_prediction_colours_follow_the_scoring_rule(palette):
    pal = PALETTES[palette]
    s = Sample("s", GT)
    pic = render(s, PRED, top=2, palette=palette, image=np.full((160, 300, 3), 128, np.uint8))
    assert pic.correct.tolist() == [True, False]
    img = pic.image
    for k, colour, other in ((0, pal.correct.jaw, pal.wrong.jaw), (1, pal.wrong.jaw, None)):
        c = PRED.corners[k]
        for a, b in ((0, 1), (1, 2), (2, 3), (3, 0)):  # every edge, jaws and openings
            for x, y in _edge_points(c, a, b):
                assert _near(img, x, y, colour), (k, a, b, x, y)
                if other is not None:
                    assert not _near(img, x, y, other)
    # The caption gives each prediction's score and IoU (0.905 for A, computed above).
    assert pic.caption[0].startswith("#1 score 0.90  IoU 0.90") and "correct" in pic.caption[0]
    assert pic.caption[1].startswith("#2 score 0.80") and pic.caption[1].endswith("wrong")
    assert "angle off 40 deg" in pic.caption[1]


def test_a_wider_angle_rule_turns_the_prediction_correct(tmp_path, sample_data):
    # The same rule as score: B (40° off) is correct with --angle 45, as score counts it.
    from graspdata.viz import Rule

    ok, iou, err = verdicts(GT, PRED, Rule(angle=math.radians(45)))
    assert ok.tolist() == [True, True]
    assert abs(iou[0] - 57 / 63) < 1e-9 and abs(math.degrees(err[1]) - 40) < 1e-9


def test_outlines_are_dark_around_a_bright_line():
    img = np.full((100, 100, 3), 255, np.uint8)  # white: a bright line needs its outline here
    out = draw_grasps(img, gs((50, 50, 40, 20, 0.0)))
    # opening edge on row 40 (x 30..70): green, dark right above and below, white further off
    col = out[:, 50]
    assert (col[40] == (0, 200, 0)).all()
    assert (col[39] == OUTLINE).all() and (col[41] == OUTLINE).all()
    assert (col[36] == 255).all() and (col[50 - 5] == 255).all()
    # jaw edge on column 70: red, dark on both sides
    row = out[50]
    assert (row[70] == (255, 0, 0)).all()
    assert (row[69] == OUTLINE).all() and (row[71] == OUTLINE).all() and (row[74] == 255).all()


def test_legend_band_is_below_the_picture():
    s = Sample("s", GT)
    pic = render(s, PRED, top=2, image=np.full((160, 300, 3), 128, np.uint8))
    full = pic.with_band()
    h = pic.image.shape[0]
    assert full.shape[1] == 300 and full.shape[0] > h
    assert (full[:h] == pic.image).all()  # the picture's rows are untouched
    # Layout (k = 1): two caption rows of 16 px, then the legend row; each swatch is SWATCH px
    # long, starting 6 px in, at mid-row; entries: ground truth, correct, wrong.
    pal = PALETTES["default"]
    y = h + 2 * 16 + 8 + 3
    names = [n for n, _ in pic.legend]
    assert names == ["ground truth", "correct", "wrong"]
    assert (full[y, 6 : 6 + SWATCH] == pal.truth.jaw).all()
    assert (full[y - 2, 6 : 6 + SWATCH] == OUTLINE).all()  # swatches have the dark outline too
    assert (full[h + 1, -3] == BAND).all()
    band = full[h:]
    for colour in (pal.correct.jaw, pal.wrong.jaw):
        assert (band == np.array(colour, np.uint8)).all(-1).sum() >= 2 * SWATCH


def _depth_sample(tmp_path: Path) -> Sample:
    """A 120×80 image whose depth goes from 1.0 (left) to 2.0 (right), with a NaN block and a
    zero block (both holes), and one grasp."""
    d = np.tile(np.linspace(1.0, 2.0, 120, dtype=np.float32), (80, 1))
    d[10:20, 10:30] = np.nan
    d[60:70, 90:110] = 0
    cv2.imwrite(str(tmp_path / "d.tiff"), d)
    cv2.imwrite(str(tmp_path / "r.png"), np.full((80, 120, 3), 90, np.uint8))
    return Sample(
        "s", gs((60, 40, 30, 10, 0.0)), image=tmp_path / "r.png", depth=tmp_path / "d.tiff"
    )


def test_depth_panel_beside_the_image_with_holes_marked(tmp_path):
    s = _depth_sample(tmp_path)
    pic = render(s, negatives=False)
    img = pic.image
    assert img.shape == (80, 240, 3) and pic.depth_panel  # the width doubles
    panel = img[:, 120:]
    assert (panel[10:20, 10:30] == HOLE).all() and (panel[60:70, 90:110] == HOLE).all()
    assert (panel[30:35, 0:100] != HOLE).any(-1).all()  # readings are never the hole colour
    # near (left, 1.0) is the bright end of the colour ramp, far (right, 2.0) the dark end
    assert (panel[5, 0] == ramp()[0]).all() and (panel[5, -1] == ramp()[-1]).all()
    # the grasp is drawn on both: jaw column x = 75 (60 + 15), rows 35..45
    red = PALETTES["default"].positive.jaw
    assert (img[40, 75] == red).all() and (img[40, 120 + 75] == red).all()
    assert any("holes white" in c for c in pic.caption)
    assert [n for n, _ in pic.legend][-2:] == ["depth near-far", "no depth"]


def test_depth_panel_off_and_unreadable_depth_noted(tmp_path):
    s = _depth_sample(tmp_path)
    assert render(s, depth=False).image.shape == (80, 120, 3)
    (tmp_path / "d.tiff").write_bytes(b"not a tiff")
    pic = render(s)
    assert pic.image.shape == (80, 120, 3) and "no depth panel" in pic.notes[0]


def test_draw_cli_depth_panel_on_real_cornell(tmp_path, corpus):
    data = corpus / "cornell-release" / "01"
    out = tmp_path / "o"
    code = run("draw", data, "--out", out, "--limit", "1", "--no-legend", "--no-sheet", "-q")
    assert code.exit_code == 0, code.output
    img = cv2.imread(str(out / "pcd0150.png"))
    assert img.shape == (480, 1280, 3)  # 640×480 RGB and its d.tiff panel


def test_spread_keeps_far_apart_grasps():
    # centres x = 0, 10, ..., 90 on one row: farthest-point picks 0, then 90, then 40 (40 and
    # 50 are both 40 px from a pick; the first wins)
    g = gs(*[(10 * i, 5, 8, 4, 0.0) for i in range(10)])
    assert spread(g, 3).x.tolist() == [0, 40, 90]
    assert len(spread(g, None)) == 10 and len(spread(g, 20)) == 10
    # repeated centres (Jacquard's several jaw sizes) come after every distinct one
    dup = gs((0, 0, 8, 2, 0.0), (0, 0, 8, 4, 0.0), (50, 0, 8, 2, 0.0))
    assert spread(dup, 2).x.tolist() == [0, 50]


def test_max_grasps_caption(tmp_path):
    g = gs(*[(10 + 10 * i, 20, 8, 4, 0.0) for i in range(10)])
    pic = render(Sample("s", g), max_grasps=4, image=np.zeros((40, 120, 3), np.uint8))
    assert pic.caption == ["4 of 10 grasps shown"]
    yellow = (pic.image == PALETTES["default"].positive.centre).all(-1)
    n_dots, _ = cv2.connectedComponents(yellow.astype(np.uint8))
    assert n_dots - 1 == 4  # four centre dots drawn


def _three_samples(root: Path) -> Path:
    """Cornell: a, b, c each one 200x160 image with the ground truth x 100, y 80, w 60, h 20."""
    root.mkdir()
    for sid in ("pcd0000", "pcd0001", "pcd0002"):
        cv2.imwrite(str(root / f"{sid}r.png"), np.zeros((160, 200, 3), np.uint8))
        (root / f"{sid}cpos.txt").write_text("70 70\n130 70\n130 90\n70 90\n")
    return root


def _pred(x, theta=0.0, score=0.9):
    return {"x": x, "y": 80, "w": 60, "h": 20, "theta": theta, "score": score}


def test_failures_only_draws_what_score_counts_wrong_worst_first(tmp_path):
    data = _three_samples(tmp_path / "d")
    preds = tmp_path / "p.json"
    # pcd0000: on the ground truth (correct); pcd0001: 40 px off, IoU 20/100 = 0.2 (wrong);
    # pcd0002: no prediction at all (wrong, and worse: nothing overlaps).
    preds.write_text(
        json.dumps(
            {
                "predictions": [
                    {"image": "pcd0000", "grasps": [_pred(100)]},
                    {"image": "pcd0001", "grasps": [_pred(140)]},
                ]
            }
        )
    )
    csv = tmp_path / "per_image.csv"
    r = run("score", preds, "--gt", data, "--per-image", csv)
    assert r.exit_code == 0, r.output
    wrong = {ln.split(",")[0] for ln in csv.read_text().splitlines()[1:] if ",false," in ln}
    assert wrong == {"pcd0001", "pcd0002"}
    rep = draw(DrawOptions(data, tmp_path / "o", preds=preds, failures_only=True, sheet=False))
    assert rep.drawn == ["pcd0002.png", "pcd0001.png"]  # worst first
    assert (rep.correct, rep.wrong) == (1, 2)
    assert {Path(f).stem for f in rep.drawn} == wrong
    # --limit then keeps the worst
    r = run("draw", data, "--out", tmp_path / "o2", "--preds", preds, "--failures-only")
    assert r.exit_code == 0 and "1 correct, 2 wrong" in r.output
    r = run("draw", data, "--out", tmp_path / "o3", "--failures-only", "--limit", "1")
    assert r.exit_code == 2 and "--preds" in r.output and "Traceback" not in r.output


def test_draw_judges_with_the_given_iou_threshold(tmp_path):
    data = _three_samples(tmp_path / "d")
    preds = tmp_path / "p.json"
    preds.write_text(json.dumps({"predictions": [{"image": "pcd0001", "grasps": [_pred(140)]}]}))
    out = tmp_path / "o"
    r = run("draw", data, "--out", out, "--preds", preds, "--iou", "0.15", "--json", "-q")
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["correct"] == 1  # IoU 0.2 > 0.15
    img = cv2.imread(str(out / "pcd0001.png"))[:160, :, ::-1]
    green = PALETTES["default"].correct.jaw
    assert (img[80, 170] == green).all() and (img[80, 110] == green).all()  # its jaws


def test_top_is_a_hidden_alias_of_top_k():
    r = run("draw", "--help")
    assert "--top-k" in r.output and "--top " not in r.output and "--palette" in r.output


def test_augment_preview_is_one_png_of_copy_zero(tmp_path, sample_data):
    src = sample_data / "cornell"
    out = tmp_path / "p" / "preview.png"
    out.parent.mkdir()
    r = run("augment", src, out, "--preview", "12", "--seed", "3", "--flip", "0.5", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    assert sorted(p.name for p in out.parent.iterdir()) == ["preview.png"]
    sheet = cv2.imread(str(out))
    assert sheet.shape[1] == 2 * 320  # before | after
    # The "after" is copy 0 of `augment` with the same seed: the same grasps survive.
    dst = tmp_path / "aug"
    r = run("augment", src, dst, "-n", "1", "--seed", "3", "--flip", "0.5", "--json")
    full = json.loads(r.output)
    assert (rep["grasps_after"], rep["dropped"]) == (full["grasps_out"], full["dropped"])
    assert rep["grasps_before"] == full["grasps_in"] and len(rep["samples"]) == 12
    # a second run needs --overwrite; a non-PNG name is refused, in one line
    r = run("augment", src, out, "--preview", "1")
    assert r.exit_code == 2 and "--overwrite" in r.output
    r = run("augment", src, tmp_path / "x.jpg", "--preview", "1")
    assert r.exit_code == 2 and "x.jpg" in r.output and "Traceback" not in r.output


def test_draw_notes_the_records_the_reader_skipped(tmp_path, corpus):
    # pcd0165cpos.txt has a NaN corner in its rectangle 3 (the corpus README): one skip
    data = tmp_path / "d"
    data.mkdir()
    for f in ("pcd0165cpos.txt", "pcd0165cneg.txt", "pcd0165r.png"):
        (data / f).write_bytes((corpus / "cornell-release" / "01" / f).read_bytes())
    rep = draw(DrawOptions(data, tmp_path / "o", sheet=False))
    assert any("1 record(s)" in n and "pcd0165cpos.txt" in n for n in rep.notes), rep.notes
