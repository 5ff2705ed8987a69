"""DOTA: the hand-written file of tests/data/dota (from DOTA_devkit's layout) read, converted
to and from Cornell and LabelImg2 through the CLI, its header and difficult flag kept, its bad
input, its look-alikes and the round-trip property."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli, write_png
from hypothesis import given, settings
from hypothesis import strategies as st

from graspdata import converters as C
from graspdata.converters import cornell, dota, yolo_obb
from graspdata.converters.base import WriteOptions
from graspdata.dataset import Dataset, Sample
from graspdata.schema import GraspSet

DATA = Path(__file__).parent / "data" / "dota"
# labelTxt/P0001.txt's three objects, as written (pixels).
CORNERS = np.array(
    [
        [[20, 20], [80, 20], [80, 40], [20, 40]],
        [[100, 20], [100, 80], [90, 80], [90, 20]],
        [[30.5, 60], [50.5, 60], [50.5, 70], [30.5, 70]],
    ]
)


@pytest.fixture
def hand(tmp_path: Path) -> Path:
    root = tmp_path / "hand"
    shutil.copytree(DATA / "hand", root)
    write_png(root / "images/P0001.png", 200, 100)
    return root


def test_reads_the_hand_written_file(hand):
    assert C.detect(hand) == "dota"
    ds = C.read(hand)
    (s,) = ds.samples
    assert s.id == "P0001" and not ds.skips
    np.testing.assert_array_equal(s.grasps.corners, CORNERS)
    assert s.grasps.name.tolist() == ["cup", "mug", "small-vehicle"]
    assert s.grasps.data["difficult"].tolist() == [False, True, False]  # 9 values: 0
    np.testing.assert_allclose(s.grasps.params[:, 2:4], [[60, 20], [60, 10], [20, 10]])
    assert s.meta["dota_header"] == {"imagesource": "GoogleEarth", "gsd": "0.146343590398"}
    assert s.image == hand / "images/P0001.png" and s.size == (200, 100)


def test_dota_to_dota_keeps_the_header_and_difficult(hand, tmp_path):
    code, out = run_cli("convert", hand, tmp_path / "d", "--to", "dota")
    assert code == 0, out
    assert (tmp_path / "d/labelTxt/P0001.txt").read_text() == (
        "imagesource:GoogleEarth\ngsd:0.146343590398\n20 20 80 20 80 40 20 40 cup 0\n"
        "100 20 100 80 90 80 90 20 mug 1\n30.5 60 50.5 60 50.5 70 30.5 70 small-vehicle 0\n"
    )
    assert (tmp_path / "d/images/P0001.png").is_file()


def test_convert_to_cornell_and_back_through_the_cli(hand, tmp_path):
    code, out = run_cli("convert", hand, tmp_path / "c", "--to", "cornell")
    assert code == 0, out
    assert (tmp_path / "c/P0001cpos.txt").read_text() == "".join(
        f"{x:g} {y:g}\n" for x, y in CORNERS.reshape(-1, 2)
    )
    code, out = run_cli("convert", tmp_path / "c", tmp_path / "d", "--to", "dota")
    assert code == 0, out
    lines = (tmp_path / "d/labelTxt/P0001.txt").read_text().splitlines()
    assert lines[0] == "20 20 80 20 80 40 20 40 grasp 0"  # Cornell keeps no category


def test_convert_from_cornell_written_by_hand(tmp_path):
    src = tmp_path / "c"
    src.mkdir()
    (src / "pcd0001cpos.txt").write_text("20 20\n80 20\n80 40\n20 40\n")
    (src / "pcd0001cneg.txt").write_text("1 1\n9 1\n9 5\n1 5\n")
    code, out = run_cli("convert", src, tmp_path / "d", "--to", "dota", "--negative-class", "no")
    assert code == 0, out
    assert (tmp_path / "d/labelTxt/pcd0001.txt").read_text() == (
        "20 20 80 20 80 40 20 40 grasp 0\n1 1 9 1 9 5 1 5 no 0\n"
    )
    code, out = run_cli("convert", src, tmp_path / "e", "--to", "dota")
    assert code == 0 and "negative grasps: not stored" in out and "(1 grasps)" not in out


def test_convert_to_labelimg2_and_back_keeps_names_and_difficult(hand, tmp_path):
    code, out = run_cli("convert", hand, tmp_path / "x", "--to", "labelimg2")
    assert code == 0, out
    assert "<difficult>1</difficult>" in (tmp_path / "x/P0001.xml").read_text()
    code, out = run_cli("convert", tmp_path / "x", tmp_path / "d", "--to", "dota")
    assert code == 0, out
    (s,) = C.read(tmp_path / "d").samples
    gap = np.abs(s.grasps.corners - CORNERS).max()
    assert gap < 1e-6
    assert s.grasps.name.tolist() == ["cup", "mug", "small-vehicle"]
    assert s.grasps.data["difficult"].tolist() == [False, True, False]


def test_convert_from_labelimg2_written_by_hand(tmp_path):
    src = tmp_path / "x"
    shutil.copytree(DATA.parent / "labelimg2-hand", src)
    code, out = run_cli("convert", src, tmp_path / "d", "--to", "dota", "--images", "none")
    assert code == 0, out
    rows = [ln.split() for ln in (tmp_path / "d/labelTxt/a.txt").read_text().splitlines()]
    assert [r[8:] for r in rows] == [["cup", "1"], ["mug", "0"]]  # <difficult> kept
    np.testing.assert_allclose(
        np.array([r[:8] for r in rows], float).reshape(-1, 4, 2), CORNERS[:2]
    )


def test_writer_replaces_whitespace_in_names_and_notes_scores(tmp_path):
    g = GraspSet.from_params([50], [50], [20], [8], [0], name=["tea cup"], score=[0.5])
    rep = C.write(Dataset([Sample("s", g)]), tmp_path / "d", "dota", WriteOptions(images="none"))
    assert (tmp_path / "d/labelTxt/s.txt").read_text().split()[8] == "tea-cup"
    assert any("'-'" in n for n in rep.notes) and any("scores" in n for n in rep.notes)


# -- bad input -----------------------------------------------------------------------------------
BAD_LINES = [
    ("20 20 80 20 80 40 20 cup 0", "non-numeric coordinate 'cup'"),  # a coordinate short
    ("20 20 80 20 80 40 20 40", "8 values, expected 9 or 10"),
    ("20 20 80 20 80 40 20 40 cup 0 extra", "11 values"),
    ("20 20 80 20 80 40 20 x cup 0", "non-numeric coordinate 'x'"),
    ("20 20 80 20 80 40 20 nan cup 0", "non-numeric coordinate 'nan'"),
    ("20 20 80 20 80 40 20 40 cup x", "difficult must be a whole number within int64, not 'x'"),
    ("20 20 20 20 20 20 20 20 cup 0", "degenerate quadrilateral"),
    ("2e16 20 80 20 80 40 20 40 cup 0", "value beyond"),
]


@pytest.mark.parametrize("line,why", BAD_LINES)
def test_a_bad_line_is_skipped_with_its_reason_and_line(hand, line, why):
    f = hand / "labelTxt/P0001.txt"
    f.write_text(f.read_text() + line + "\n")  # line 6
    ds = C.read(hand)
    assert [(s.line, why in s.reason) for s in ds.skips] == [(6, True)], ds.skips
    assert len(ds.samples[0].grasps) == 3


def test_strict_fails_and_not_utf8_is_one_error(hand, tmp_path):
    f = hand / "labelTxt/P0001.txt"
    f.write_text(f.read_text() + "1 2 3\n")
    code, out = run_cli("convert", hand, tmp_path / "o", "--to", "cornell", "--strict", "-v")
    assert code == 1 and "P0001.txt:6: 3 values" in out and not (tmp_path / "o").exists()
    f.write_bytes(f.read_bytes() + b"\xff\n")
    code, out = run_cli("convert", hand, tmp_path / "o", "--to", "cornell")
    assert code == 1 and "P0001.txt:7: not UTF-8" in out and out.count("\n") == 1


def test_a_missing_image_is_counted_when_copying(hand, tmp_path):
    (hand / "images/P0001.png").unlink()
    code, out = run_cli("convert", hand, tmp_path / "o", "--to", "dota")
    assert code == 0 and "no image file found, none copied" in out
    assert len((tmp_path / "o/labelTxt/P0001.txt").read_text().splitlines()) == 5


# -- look-alikes ---------------------------------------------------------------------------------
def test_sniffers_tell_dota_yolo_and_cornell_apart(tmp_path):
    cases = {
        "dota": "20 20 80 20 80 40 20 40 cup 0\n",
        "dota_9": "imagesource:x\n20 20 80 20 80 40 20 40 cup\n",
        "yolo": "0 0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4 0.9\n",
        "cornell": "20 20\n80 20\n80 40\n20 40\n",
        "numeric_category": "20 20 80 20 80 40 20 40 7 0\n",  # neither: pixels, no category
    }
    want = {
        "dota": {"dota"}, "dota_9": {"dota"}, "yolo": {"yolo-obb"}, "cornell": {"cornell"},
        "numeric_category": set(),
    }  # fmt: skip
    for kind, text in cases.items():
        f = tmp_path / f"{kind}.txt"
        f.write_text(text)
        took = {m.NAME for m in (dota, yolo_obb, cornell) if m.sniff(f)}
        assert took == want[kind], kind


def test_files_outside_labeltxt_are_not_dota_unless_named(hand, tmp_path):
    loose = tmp_path / "loose"
    loose.mkdir()
    shutil.copy(hand / "labelTxt/P0001.txt", loose / "P0001.txt")
    assert dota.find(loose) == []
    assert dota.find(loose / "P0001.txt") == [loose / "P0001.txt"]
    assert len(C.read(loose / "P0001.txt", "dota").samples[0].grasps) == 3


# -- round trips ---------------------------------------------------------------------------------
MAX_GAP: dict[str, float] = {}
xy = st.floats(-500, 5000, allow_nan=False)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.lists(st.tuples(xy, xy), min_size=4, max_size=4), min_size=1, max_size=6))
def test_round_trips_keep_quads_within_1e_6_px(tmp_path_factory, quads):
    c = np.array(quads, float)
    g = GraspSet.from_corners(c, name="cup")
    g = g[dota.quad_problems(g.corners) == ""]  # degenerate quads are skipped on reading
    if not len(g):
        return
    ds = Dataset([Sample("s0", g)])
    tmp = tmp_path_factory.mktemp("rt")
    for chain in (("dota", "cornell", "dota"), ("dota", "csv", "dota"), ("cornell", "dota")):
        cur = ds
        for i, fmt in enumerate(chain):
            out = tmp / f"{'_'.join(chain)}{i}"
            C.write(cur, out, fmt, WriteOptions(images="none"))
            cur = C.read(out, fmt)
        gap = float(np.abs(cur.samples[0].grasps.corners - g.corners).max())
        key = ">".join(chain)
        MAX_GAP[key] = max(gap, MAX_GAP.get(key, 0.0))
        assert gap < 1e-6, (chain, gap)
    print(f"max corner error seen: {MAX_GAP}")


# -- the other commands --------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", ["dota", "yolo-obb"])
def test_stats_validate_draw_and_augment_read_both_formats(hand, tmp_path, fmt):
    src = hand
    if fmt == "yolo-obb":
        src = tmp_path / "yolo"
        shutil.copytree(DATA.parent / "yolo-obb/hand", src)
        write_png(src / "images/train/a.png", 200, 100)
        write_png(src / "images/val/b.png", 200, 100)
    n = {"dota": (1, 3), "yolo-obb": (2, 2)}[fmt]  # (samples, grasps) of each hand dataset
    code, out = run_cli("stats", src, "--json")
    assert code == 0 and json.loads(out)["format"] == fmt
    assert (json.loads(out)["samples"], json.loads(out)["grasps"]) == n
    code, out = run_cli("validate", src, "--json")
    assert code == 0 and json.loads(out)["errors"] == 0, out
    code, out = run_cli("draw", src, "--out", tmp_path / "drawn")
    assert code == 0 and len(list((tmp_path / "drawn").glob("*.png"))) >= n[0], out
    code, out = run_cli(
        "augment", src, tmp_path / "aug", "--copies", "2", "--seed", "0", "--to", fmt
    )
    assert code == 0, out
    assert len(C.read(tmp_path / "aug", fmt)) == 2 * n[0]
