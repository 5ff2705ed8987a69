"""stats and validate: numbers on a hand-made dataset, every planted problem found, clean
synthetic data clean."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import write_png

from graspdata.cli import main
from graspdata.geometry import rect_deviation, shoelace_area
from graspdata.schema import GraspSet

RUN = CliRunner().invoke


def _rects(path: Path, *quads) -> None:
    path.write_text("".join(f"{x} {y}\n" for q in quads for x, y in q))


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
    np.testing.assert_allclose(rect_deviation(g.corners), [0, 0, BDEV], atol=1e-9)
    np.testing.assert_allclose(shoelace_area(g.corners), [200, 200, 40])  # B: base 10 × height 4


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
    write_png(d / "pcd0000r.png", 100, 80)
    _rects(d / "pcd0000cpos.txt", A, A, SKEW, THIN, OUTSIDE, ZERO)
    _rects(d / "pcd0001cpos.txt", A)  # no image
    (d / "pcd0002r.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    _rects(d / "pcd0002cpos.txt", A)
    write_png(d / "pcd0003r.png", 100, 80)
    _rects(d / "pcd0003cpos.txt", TALL, [(x + 50, y) for x, y in TALL])
    write_png(d / "pcd0004r.png", 100, 80)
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
    write_png(path.with_suffix(".png"), 100, 80)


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
    # read as degrees, the angles of neighbouring grasps differ by a few hundredths of a
    # degree: some become near-duplicates, a consequence of the unit
    assert {p["code"] for p in probs} == {"radians-in-degrees", "near-duplicate"}
    units = [p for p in probs if p["code"] == "radians-in-degrees"]
    assert len(units) == len(list((sample_data / "labelimg2").glob("*.xml")))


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
    write_png(tmp_path / "pcd0000r.png", 100, 80)
    _rects(tmp_path / "pcd0000cpos.txt", A, A)  # a duplicate: a warning
    assert RUN(main, ["validate", str(tmp_path)]).exit_code == 0
    r = RUN(main, ["validate", str(tmp_path), "--fail-on", "warning"])
    assert r.exit_code == 1 and "[duplicate]" in r.output and "pcd0000cpos.txt" in r.output


# -- near-duplicates ------------------------------------------------------------------------------
def _moved(quad, dx, dy=0.0):
    return [(x + dx, y + dy) for x, y in quad]


def _near(path: Path) -> list[dict]:
    return [p for p in _problems(path, "--from", "cornell")[1] if p["code"] == "near-duplicate"]


def test_near_duplicates_by_hand(tmp_path):
    write_png(tmp_path / "pcd0000r.png", 100, 80)
    write_png(tmp_path / "pcd0001r.png", 100, 80)
    E = [(60, 30), (90, 30), (90, 45), (60, 45)]
    # pcd0000cpos.txt: A (lines 1-4); a NaN record (5-8, skipped); A moved 0.9 px (9-12):
    # flagged; A moved 1.1 px (13-16): not, though it is 0.2 px from the 0.9 one — flagged with
    # that one; E (17-20) and E reversed (p0, p3, p2, p1) moved 0.5 px (21-24): flagged; E
    # written from p2, moved (0.3, 0.3) (25-28): flagged with both E's.
    _rects(
        tmp_path / "pcd0000cpos.txt",
        A,
        NAN,
        _moved(A, 0.9),
        _moved(A, 1.1),
        E,
        _moved([E[0], E[3], E[2], E[1]], 0.5),
        _moved(E[2:] + E[:2], 0.3, 0.3),
    )
    # pcd0001: A and A once more (an exact duplicate: the other check), and A moved 0.5 px in
    # the negatives (another label: not a near-duplicate)
    _rects(tmp_path / "pcd0001cpos.txt", A, A)
    _rects(tmp_path / "pcd0001cneg.txt", _moved(A, 0.5))
    near = _near(tmp_path)
    got = [(Path(p["file"]).name, p["line"], p["message"].split(":")[0]) for p in near]
    assert got == [
        ("pcd0000cpos.txt", 9, "grasp 1 repeats grasp 0 (line 1)"),
        ("pcd0000cpos.txt", 13, "grasp 2 repeats grasp 1 (line 9)"),
        ("pcd0000cpos.txt", 21, "grasp 4 repeats grasp 3 (line 17)"),
        ("pcd0000cpos.txt", 25, "grasp 5 repeats grasp 3 (line 17)"),
        ("pcd0000cpos.txt", 25, "grasp 5 repeats grasp 4 (line 21)"),
    ]
    # gaps: 0.90; 0.20; 0.50; (0.3, 0.3) → 0.42; (0.3 − 0.5, 0.3) off the reversed one → 0.36
    assert [p["message"].split("within ")[1][:4] for p in near] == [
        "0.90",
        "0.20",
        "0.50",
        "0.42",
        "0.36",
    ]
    assert all(p["level"] == "warning" for p in near)


def _brute_force_near(files: list[Path]) -> list[tuple[str, int, int]]:
    """Every pair of rectangles of one file (4 lines each, NaN ones left out) whose corners
    match within 1 px for one of the 8 corner correspondences, tried one by one."""
    orders = [[0, 1, 2, 3], [1, 2, 3, 0], [2, 3, 0, 1], [3, 0, 1, 2]]
    orders += [o[::-1] for o in orders]
    found = []
    for f in files:
        rows = [ln.split() for ln in f.read_text().splitlines() if ln.strip()]
        quads = [
            (k + 1, [tuple(map(float, r)) for r in rows[k : k + 4]])
            for k in range(0, len(rows) - 3, 4)
        ]
        quads = [(ln, q) for ln, q in quads if not any(math.isnan(v) for p in q for v in p)]
        for i, (la, a) in enumerate(quads):
            for lb, b in quads[i + 1 :]:
                if any(all(math.dist(a[m], b[o[m]]) <= 1.0 for m in range(4)) for o in orders):
                    found.append((f.name, la, lb))
    return found


def test_near_duplicates_on_the_real_release(corpus, tmp_path):
    src = corpus / "cornell-release" / "01"
    files = sorted(src.glob("*cpos.txt")) + sorted(src.glob("*cneg.txt"))
    expected = _brute_force_near(files)
    assert len(_near(src)) == len(expected)  # the release as downloaded: 0 (closest pair 12 px)
    # one of its files with its first rectangle clicked again, reversed and 0.4 px off
    text = (src / "pcd0150cpos.txt").read_text()
    rows = [ln.split() for ln in text.splitlines() if ln.strip()]
    first = [(float(x), float(y)) for x, y in rows[:4]]
    d = tmp_path / "01"
    d.mkdir()
    (d / "pcd0150r.png").write_bytes((src / "pcd0150r.png").read_bytes())
    again = "".join(f"{x + 0.4} {y - 0.4}\r\n" for x, y in first[::-1])
    (d / "pcd0150cpos.txt").write_text(text + again, newline="")
    expected = _brute_force_near([d / "pcd0150cpos.txt"])
    n = len(rows) // 4
    assert expected == [("pcd0150cpos.txt", 1, 4 * n + 1)]
    near = _near(d)
    assert [(p["line"], p["message"].split(":")[0]) for p in near] == [
        (4 * n + 1, f"grasp {n} repeats grasp 0 (line 1)")
    ]


def test_near_duplicate_search_finds_every_pair():
    # Quads with jittered copies (up to 0.75 px in x and y, corners rolled or reversed), in 4
    # samples × 2 labels, against trying every pair of a sample and label one by one.
    from graspdata.qa import _duplicate_keys, _near_duplicates

    rng = np.random.default_rng(5)
    base = rng.uniform(0, 40, (60, 1, 2)) + np.array([[0, 0], [8, 0], [8, 4], [0, 4]])
    copies = base[rng.integers(0, 60, 240)] + rng.uniform(-0.75, 0.75, (240, 4, 2))
    orders = [[0, 1, 2, 3], [1, 2, 3, 0], [2, 3, 0, 1], [0, 3, 2, 1], [3, 2, 1, 0]]
    copies = np.stack([q[orders[k]] for q, k in zip(copies, rng.integers(0, 5, 240), strict=True)])
    c = np.concatenate([base, copies])
    sample = np.sort(rng.integers(0, 4, len(c)))
    label = rng.random(len(c)) < 0.7
    g = GraspSet.from_corners(c, label=label)
    start = np.searchsorted(sample, np.arange(5))
    found = _near_duplicates(g, start, _duplicate_keys(g, start)).tolist()
    expected = []
    for i in range(len(c)):
        for j in range(i + 1, len(c)):
            if sample[i] != sample[j] or label[i] != label[j]:
                continue
            rolls = [np.roll(np.arange(4), -k) for k in range(4)]
            gaps = [np.linalg.norm(c[i] - c[j][o], axis=1).max() for o in rolls]
            gaps += [np.linalg.norm(c[i] - c[j][o[::-1]], axis=1).max() for o in rolls]
            if min(gaps) <= 1.0:
                expected.append([i, j])
    assert 20 < len(expected) < 400 and found == expected
