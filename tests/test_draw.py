"""Drawing: the drawn edges are where the grasps are, in the right colours; predictions mode;
contact sheet."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from click.testing import CliRunner

from graspdata.cli import main
from graspdata.schema import GraspSet
from graspdata.viz import BLUE, GREEN, RED, YELLOW, contact_sheet, draw_grasps

RUN = CliRunner().invoke


def _mask(img: np.ndarray, colour) -> np.ndarray:
    return (img == np.array(colour, np.uint8)).all(axis=2)


def test_jaws_opening_and_centre_by_pixels():
    img = np.zeros((100, 100, 3), np.uint8)
    # x 50, y 50, w 40, h 20, θ 0: p0 (30, 40), p1 (70, 40), p2 (70, 60), p3 (30, 60).
    # Jaws p1→p2 and p3→p0 are the columns x = 70 and x = 30 (rows 40..60); the opening
    # edges p0→p1 and p2→p3 are the rows y = 40 and y = 60.
    out = draw_grasps(img, GraspSet.from_params(50, 50, 40, 20, 0.0))
    red, green, yellow = _mask(out, RED), _mask(out, GREEN), _mask(out, YELLOW)
    rr, rc = np.nonzero(red)
    assert set(rc) == {30, 70} and rr.min() == 40 and rr.max() == 60
    assert red[41:60, 30].all() and red[41:60, 70].all()
    gr, gc = np.nonzero(green)
    assert set(gr) == {40, 60} and gc.min() >= 30 and gc.max() <= 70
    assert green[40, 31:70].all() and green[60, 31:70].all()
    yr, yc = np.nonzero(yellow)
    assert abs(yr.mean() - 50) < 0.5 and abs(yc.mean() - 50) < 0.5 and yellow[50, 50]
    # Nothing else is drawn: every touched pixel is one of the three colours.
    touched = out.any(axis=2)
    assert (touched == (red | green | yellow)).all()
    assert not img.any()  # the input is not drawn on


def test_rotated_grasp_puts_jaws_on_rows():
    # θ = π/2: u = (0, 1), v = (−1, 0); p0 = c − 20u − 10v = (60, 30), p1 = (60, 70),
    # p2 = (40, 70), p3 = (40, 30): jaws p1→p2 (row 70) and p3→p0 (row 30), x 40..60.
    out = draw_grasps(
        np.zeros((100, 100, 3), np.uint8), GraspSet.from_params(50, 50, 40, 20, np.pi / 2)
    )
    rr, rc = np.nonzero(_mask(out, RED))
    assert set(rr) == {30, 70} and rc.min() == 40 and rc.max() == 60
    gr, gc = np.nonzero(_mask(out, GREEN))
    assert set(gc) == {40, 60}


def _dataset(root: Path) -> Path:
    """One 200x160 black image with one ground-truth grasp, Cornell layout."""
    root.mkdir()
    cv2.imwrite(str(root / "pcd0000r.png"), np.zeros((160, 200, 3), np.uint8))
    # GT: x 100, y 80, w 60, h 20, θ 0 → corners (70, 70) (130, 70) (130, 90) (70, 90).
    (root / "pcd0000cpos.txt").write_text("70 70\n130 70\n130 90\n70 90\n")
    return root


def test_draw_preds_gt_blue_top_prediction_red(tmp_path):
    data = _dataset(tmp_path / "data")
    preds = tmp_path / "preds.json"
    preds.write_text(
        json.dumps(
            {
                "predictions": [
                    {
                        "image": "pcd0000",
                        "grasps": [
                            {
                                "x": 40,
                                "y": 40,
                                "w": 30,
                                "h": 10,
                                "theta": 0.0,
                                "score": 0.9,
                            },  # the top one
                            {
                                "x": 160,
                                "y": 130,
                                "w": 30,
                                "h": 10,
                                "theta": 0.0,
                                "score": 0.2,
                            },  # not drawn
                        ],
                    }
                ]
            }
        )
    )
    out = tmp_path / "drawn"
    r = RUN(main, ["draw", str(data), "--out", str(out), "--preds", str(preds), "-q"])
    assert r.exit_code == 0, r.output
    img = cv2.imread(str(out / "pcd0000.png"))[:160, :, ::-1]  # the image, not its legend
    blue, red = _mask(img, BLUE), _mask(img, RED)
    br, bc = np.nonzero(blue)
    # GT edges: rows 70/90 and columns 70/130; the jaw columns are 2 px thick.
    assert br.min() >= 69 and br.max() <= 91 and bc.min() >= 69 and bc.max() <= 131
    assert blue[80, 70] and blue[80, 130] and blue[70, 100] and blue[90, 100]
    rr, rc = np.nonzero(red)
    # Top prediction: corners (25, 35) (55, 35) (55, 45) (25, 45).
    assert rr.min() >= 34 and rr.max() <= 46 and rc.min() >= 24 and rc.max() <= 56
    assert red[40, 25] and red[40, 55] and red[35, 40] and red[45, 40]
    assert not red[100:, 120:].any()  # the low-scoring prediction is not drawn
    r = RUN(
        main,
        [
            "draw",
            str(data),
            "--out",
            str(tmp_path / "d2"),
            "--preds",
            str(preds),
            "--top",
            "2",
            "-q",
        ],
    )
    img2 = cv2.imread(str(tmp_path / "d2" / "pcd0000.png"))[:160, :, ::-1]
    assert _mask(img2, RED)[130, 145]  # now the second one is drawn: its jaw at x = 145


def test_draw_writes_one_png_per_sample_and_a_contact_sheet(tmp_path, sample_data):
    out = tmp_path / "drawn"
    r = RUN(
        main,
        ["draw", str(sample_data / "cornell"), "--out", str(out), "--limit", "5", "--no-legend"],
    )
    assert r.exit_code == 0, r.output
    pngs = sorted(p.name for p in out.glob("pcd*.png"))
    assert pngs == [f"pcd{i:04d}.png" for i in range(5)]
    sheet = cv2.imread(str(out / "contact_sheet.png"))
    # 5 samples, 4 columns of 320 px: 2 rows of 240 px (320x240 images) + an 18 px caption band.
    assert sheet.shape == (2 * (240 + 18), 4 * 320, 3)
    drawn = cv2.imread(str(out / "pcd0000.png"))
    assert drawn.shape == (240, 320, 3)


def test_contact_sheet_places_tiles():
    a = np.full((50, 100, 3), 200, np.uint8)
    b = np.full((100, 100, 3), 100, np.uint8)
    s = contact_sheet([a, b], cols=2, tile=100)
    # Cells are 100 px wide and as tall as the tallest aspect (100), below an 18 px band.
    assert s.shape == (118, 200, 3)
    assert (s[18:68, 0:100] == 200).all() and (s[18:118, 100:200] == 100).all()


def test_missing_image_is_drawn_on_a_canvas_with_a_note(tmp_path):
    data = tmp_path / "d"
    data.mkdir()
    (data / "pcd0000cpos.txt").write_text("70 70\n130 70\n130 90\n70 90\n")
    r = RUN(main, ["draw", str(data), "--out", str(tmp_path / "o")])
    assert r.exit_code == 0
    assert "blank canvas" in r.output
    assert (tmp_path / "o" / "pcd0000.png").is_file()


def test_bad_predictions_file_is_a_data_error(tmp_path):
    data = _dataset(tmp_path / "data")
    preds = tmp_path / "p.json"
    preds.write_text('{"predictions": [{"image": "pcd0000", "grasps": [{"x": 1}]}]}')
    r = RUN(main, ["draw", str(data), "--out", str(tmp_path / "o"), "--preds", str(preds)])
    assert r.exit_code == 1 and "p.json" in r.output
    assert not (tmp_path / "o").exists()
