"""stats and validate: numbers on a hand-made dataset, every planted problem found, clean
synthetic data clean."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from graspdata.cli import main
from graspdata.qa import non_rectangularity, quad_area
from graspdata.schema import GraspSet

RUN = CliRunner().invoke


def _rects(path: Path, *quads) -> None:
    path.write_text("".join(f"{x} {y}\n" for q in quads for x, y in q))


def _png(path: Path, w: int, h: int) -> None:
    cv2.imwrite(str(path), np.zeros((h, w, 3), np.uint8))


# Hand-made Cornell set. Parameters by the first-edge rule (docs/conventions.md §1):
A = [(10, 10), (30, 10), (30, 20), (10, 20)]  # w 20, h 10, θ 0, centre (20, 15)
B = [(0, 0), (10, 0), (12, 4), (2, 4)]  # parallelogram: w 10, h √20 ≈ 4.4721, θ 0
C = [(50, 10), (50, 40), (45, 40), (45, 10)]  # negative: w 30, h 5, θ π/2
D = [(60, 60), (64, 60), (64, 68), (60, 68)]  # w 4, h 8, θ 0
BDEV = math.sqrt(1 + (math.sqrt(5) - 2) ** 2)  # B's distance from its rectangle, see below
NAN = [("NaN", "NaN"), (1, 2), (3, 4), ("NaN", "NaN")]  # skipped by the reader


@pytest.fixture
def handmade(tmp_path) -> Path:
    _rects(tmp_path / "pcd0000cpos.txt", A, B)
    _rects(tmp_path / "pcd0000cneg.txt", C)
    _rects(tmp_path / "pcd0001cpos.txt", D, NAN)
    return tmp_path


def test_non_rectangularity_by_hand():
    # B's rectangle: centre (6, 2), w 10 along x, h √20: corners (1, 2 ∓ √5), (11, 2 ∓ √5).
    # Every corner of B is 1 px off in x and √5 − 2 = 0.23607 in y: √(1 + 0.23607²) = 1.027486.
    g = GraspSet.from_corners([A, A[::-1], B])  # A in both windings is a rectangle
    np.testing.assert_allclose(non_rectangularity(g), [0, 0, BDEV], atol=1e-9)
    np.testing.assert_allclose(quad_area(g.corners), [200, 200, 40])  # B: base 10 × height 4


def test_stats_json_on_handmade(handmade):
    r = RUN(main, ["stats", str(handmade), "--from", "cornell", "--json"])
    assert r.exit_code == 0, r.output
    st = json.loads(r.output)
    assert (st["samples"], st["grasps"], st["positives"], st["negatives"]) == (2, 4, 3, 1)
    # Grasps per sample: 3 (A, B, C) and 1 (D) → min 1, median 2, max 3.
    assert st["grasps_per_sample"] == {"min": 1, "median": 2.0, "max": 3, "mean": 2.0}
    # w = 20, 10, 30, 4 → median (10 + 20) / 2 = 15, mean 64 / 4 = 16.
    assert (st["w"]["min"], st["w"]["median"], st["w"]["mean"], st["w"]["max"]) == (4, 15, 16, 30)
    # 10 bins over [4, 30], width 2.6: 4 → bin 0, 10 → bin 2, 20 → bin 6, 30 → bin 9.
    assert st["w"]["histogram"]["counts"] == [1, 0, 1, 0, 0, 0, 1, 0, 0, 1]
    # h = 10, √20, 5, 8 → median (5 + 8) / 2 = 6.5.
    assert st["h"]["median"] == pytest.approx(6.5)
    assert st["h"]["min"] == pytest.approx(math.sqrt(20))
    assert st["theta"]["max"] == pytest.approx(math.pi / 2)
    counts = st["theta"]["histogram"]["counts"]
    assert counts[0] == 3 and sum(counts) == 4
    assert st["non_rectangularity"]["max"] == pytest.approx(BDEV, abs=1e-9)
    assert st["non_rectangularity"]["over_1px"] == 1
    assert st["skipped"]["records"] == 1 and st["skipped"]["grasps"] == 1
    assert "NaN" in next(iter(st["skipped"]["by_reason"]))


def test_stats_terminal_has_histograms(handmade):
    r = RUN(main, ["stats", str(handmade), "--from", "cornell"])
    assert r.exit_code == 0
    assert "w: opening (px)" in r.output and "█" in r.output
    assert "skipped by the reader: 1 record(s)" in r.output


# -- validate ---------------------------------------------------------------------------------

SKEW = [(10, 30), (40, 30), (46, 40), (16, 40)]  # 6 px shear: ≈ 3 px from a rectangle
THIN = [(10, 50), (30, 50), (30, 50.01), (10, 50.01)]  # h = 0.01: degenerate
ZERO = [(5, 5), (5, 5), (5, 5), (5, 5)]  # zero size: the reader skips it
OUTSIDE = [(140, 30), (160, 30), (160, 40), (140, 40)]  # centre (150, 35), image 100 wide
TALL = [(20, 20), (24, 20), (24, 40), (20, 40)]  # w 4 < h 20


@pytest.fixture
def planted(tmp_path) -> Path:
    d = tmp_path / "planted"
    d.mkdir()
    _png(d / "pcd0000r.png", 100, 80)
    _rects(d / "pcd0000cpos.txt", A, A, SKEW, THIN, OUTSIDE, ZERO)
    _rects(d / "pcd0001cpos.txt", A)  # no image
    (d / "pcd0002r.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    _rects(d / "pcd0002cpos.txt", A)
    _png(d / "pcd0003r.png", 100, 80)
    _rects(d / "pcd0003cpos.txt", TALL, [(x + 50, y) for x, y in TALL])
    _png(d / "pcd0004r.png", 100, 80)
    # Clean: A, a 30 × 10 rectangle, and A 40 px lower wound the other way.
    _rects(
        d / "pcd0004cpos.txt",
        A,
        [(40, 50), (70, 50), (70, 60), (40, 60)],
        [(10, 60), (30, 60), (30, 50), (10, 50)],
    )
    return d


def _problems(path: Path, *args) -> tuple[int, list[dict]]:
    r = RUN(main, ["validate", str(path), "--json", *args])
    return r.exit_code, json.loads(r.output)["problems"]


def test_validate_finds_each_planted_problem(planted):
    code, probs = _problems(planted, "--from", "cornell")
    assert code == 1
    found = {(Path(p["file"]).name, p["code"]) for p in probs}
    assert ("pcd0000cpos.txt", "duplicate") in found
    assert ("pcd0000cpos.txt", "not-rectangle") in found
    assert ("pcd0000cpos.txt", "degenerate") in found
    assert ("pcd0000cpos.txt", "centre-outside") in found
    assert ("pcd0000cpos.txt", "skipped-record") in found
    assert ("pcd0001cpos.txt", "missing-image") in found
    assert ("pcd0002r.png", "unreadable-image") in found
    assert ("pcd0003cpos.txt", "wh-swapped") in found
    # The clean sample raises nothing; nothing else is reported.
    assert not [p for p in probs if Path(p["file"]).name.startswith("pcd0004")]
    assert len(probs) == 8
    skipped = next(p for p in probs if p["code"] == "skipped-record")
    assert skipped["line"] == 21  # the 6th group starts on line 5·4 + 1
    outside = next(p for p in probs if p["code"] == "centre-outside")
    assert "1 grasp(s)" in outside["message"] and "(index 4" in outside["message"]


def test_tolerance_controls_not_rectangle(planted):
    _, probs = _problems(planted, "--from", "cornell", "--tolerance", "5")
    assert "not-rectangle" not in {p["code"] for p in probs}


XML = """<annotation>
\t<folder>x</folder>
\t<filename>{img}</filename>
\t<size>
\t\t<width>{w}</width>
\t\t<height>{h}</height>
\t\t<depth>3</depth>
\t</size>
{objects}</annotation>
"""
OBJ = """\t<object>
\t\t<name>g</name>
\t\t<difficult>0</difficult>
\t\t<robndbox>
\t\t\t<cx>50</cx>
\t\t\t<cy>40</cy>
\t\t\t<w>30</w>
\t\t\t<h>10</h>
\t\t\t<angle>{a}</angle>
\t\t</robndbox>
\t\t<extra/>
\t</object>
"""


def _xml(path: Path, angles, size=(100, 80)) -> None:
    objs = "".join(OBJ.format(a=a) for a in angles)
    path.write_text(XML.format(img=path.stem + ".png", w=size[0], h=size[1], objects=objs))
    _png(path.with_suffix(".png"), 100, 80)


def test_validate_xml_angle_units_and_size(tmp_path):
    _xml(tmp_path / "deg.xml", [0.5, 45])  # 45 > 2π: degrees
    _xml(tmp_path / "whole.xml", [1, 2, 3])  # all whole numbers: degrees that stayed < 2π
    _xml(tmp_path / "size.xml", [0.5, 1.25], size=(200, 100))  # image is 100x80
    _xml(tmp_path / "ok.xml", [0.5, 1.25, 2.75])
    code, probs = _problems(tmp_path, "--from", "labelimg2")
    assert code == 1
    by = {(Path(p["file"]).name, p["code"]): p for p in probs}
    deg = by[("deg.xml", "degrees-in-radians")]
    # 8 lines before the first object, 12 per object, <angle> is an object's 9th line:
    # the second object's <angle> is on line 8 + 12 + 9 = 29.
    assert deg["level"] == "error" and deg["line"] == 29
    assert by[("whole.xml", "degrees-in-radians")]["level"] == "warning"
    assert by[("size.xml", "size-mismatch")]["level"] == "error"
    assert not [p for p in probs if Path(p["file"]).name == "ok.xml"]
    assert len(probs) == 3


def test_radians_read_as_degrees_are_flagged(sample_data):
    code, probs = _problems(sample_data / "labelimg2", "--angle-unit", "deg")
    assert code == 0  # warnings only
    assert {p["code"] for p in probs} == {"radians-in-degrees"}
    assert len(probs) == len(list((sample_data / "labelimg2").glob("*.xml")))


def test_clean_synthetic_data_has_no_problem(tmp_path, sample_data):
    for fmt in ("cornell", "labelimg2"):
        out = tmp_path / fmt
        r = RUN(
            main,
            [
                "synth",
                str(out),
                "--n",
                "8",
                "--seed",
                "9",
                "--size",
                "320x240",
                "--negatives",
                "--format",
                fmt,
                "-q",
            ],
        )
        assert r.exit_code == 0, r.output
        code, probs = _problems(out, "--fail-on", "warning", "--decode")
        assert (code, probs) == (0, [])
    for sub in ("cornell", "labelimg2"):
        assert _problems(sample_data / sub, "--fail-on", "warning") == (0, [])


def test_warnings_alone_exit_zero_unless_fail_on_warning(tmp_path):
    _png(tmp_path / "pcd0000r.png", 100, 80)
    _rects(tmp_path / "pcd0000cpos.txt", A, A)  # a duplicate: a warning
    assert RUN(main, ["validate", str(tmp_path)]).exit_code == 0
    r = RUN(main, ["validate", str(tmp_path), "--fail-on", "warning"])
    assert r.exit_code == 1 and "[duplicate]" in r.output and "pcd0000cpos.txt" in r.output
