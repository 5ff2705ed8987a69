"""YOLO-OBB: the hand-written dataset of tests/data/yolo-obb (from the ultralytics OBB docs)
read, converted to and from Cornell and LabelImg2 through the CLI, written with classes,
negatives and splits, its bad input, its look-alikes, and a prediction folder scored."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import run_cli, write_png
from hypothesis import given, settings
from hypothesis import strategies as st

from graspdata import converters as C
from graspdata.converters import cornell, dota, jacquard, yolo_obb
from graspdata.converters.base import ReadOptions, WriteOptions
from graspdata.dataset import Dataset, Sample
from graspdata.errors import DataError
from graspdata.schema import GraspSet

DATA = Path(__file__).parent / "data" / "yolo-obb"
W, H = 200, 100
# The two objects of labels/train/a.txt in pixels: fraction × (200, 100), by hand.
A_CORNERS = np.array(
    [
        [[20, 20], [80, 20], [80, 40], [20, 40]],  # cup: w 60 along +x, h 20
        [[100, 20], [100, 80], [90, 80], [90, 20]],  # mug: w 60 along +y (θ = 90°), h 10
    ],
    float,
)


@pytest.fixture
def hand(tmp_path: Path) -> Path:
    """The hand-written dataset with its two 200×100 images."""
    root = tmp_path / "hand"
    shutil.copytree(DATA / "hand", root)
    write_png(root / "images/train/a.png", W, H)
    write_png(root / "images/val/b.png", W, H)
    return root


def _cornell_gt(root: Path) -> Path:
    """Cornell ground truth of two 200×100 images: pcd0001 holds the cup rectangle, pcd0002
    the mug rectangle (the corners of A_CORNERS)."""
    for i, c in ((1, A_CORNERS[0]), (2, A_CORNERS[1])):
        write_png(root / f"pcd000{i}r.png", W, H)
        (root / f"pcd000{i}cpos.txt").write_text("".join(f"{x:g} {y:g}\n" for x, y in c))
    return root


def test_reads_the_hand_written_dataset(hand):
    assert C.detect(hand) == "yolo-obb"
    ds = C.read(hand)
    by = {s.id: s for s in ds}
    assert sorted(by) == ["a", "b"] and not ds.skips
    a = by["a"]
    np.testing.assert_allclose(a.grasps.corners, A_CORNERS, atol=1e-12)
    assert a.grasps.name.tolist() == ["cup", "mug"]
    np.testing.assert_allclose(a.grasps.params[:, :4], [[50, 30, 60, 20], [95, 50, 60, 10]])
    np.testing.assert_allclose(a.grasps.theta, [0, np.pi / 2])
    assert a.meta["split"] == "train" and a.size == (W, H)
    assert a.image == hand / "images/train/a.png"
    assert len(by["b"].grasps) == 0 and by["b"].meta["split"] == "val"


def test_convert_to_cornell_and_back_through_the_cli(hand, tmp_path):
    code, out = run_cli("convert", hand, tmp_path / "c", "--to", "cornell")
    assert code == 0, out
    text = (tmp_path / "c/acpos.txt").read_text()
    assert text == "20 20\n80 20\n80 40\n20 40\n100 20\n100 80\n90 80\n90 20\n"
    code, out = run_cli("convert", tmp_path / "c", tmp_path / "y", "--to", "yolo-obb")
    assert code == 0, out
    # Cornell keeps no names: every grasp is class 0 "grasp"; the corners come back exactly
    assert (tmp_path / "y/labels/train/a.txt").read_text() == (
        "0 0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4\n0 0.5 0.2 0.5 0.8 0.45 0.8 0.45 0.2\n"
    )
    assert yaml.safe_load((tmp_path / "y/data.yaml").read_text())["names"] == {0: "grasp"}


def test_convert_from_cornell_written_by_hand(tmp_path):
    gt = _cornell_gt(tmp_path / "gt")
    code, out = run_cli("convert", gt, tmp_path / "y", "--to", "yolo-obb", "--images", "copy")
    assert code == 0, out
    assert (tmp_path / "y/labels/train/pcd0002.txt").read_text() == (
        "0 0.5 0.2 0.5 0.8 0.45 0.8 0.45 0.2\n"
    )
    assert (tmp_path / "y/images/train/pcd0002.png").is_file()  # named as its label
    back = {s.id: s for s in C.read(tmp_path / "y")}
    np.testing.assert_allclose(back["pcd0001"].grasps.corners, A_CORNERS[:1], atol=1e-12)


def test_convert_to_labelimg2_and_back_through_the_cli(hand, tmp_path):
    code, out = run_cli("convert", hand, tmp_path / "x", "--to", "labelimg2")
    assert code == 0, out
    xml = C.read(tmp_path / "x", "labelimg2")
    a = {s.id: s for s in xml}["a"].grasps
    np.testing.assert_allclose(a.params[:, :4], [[50, 30, 60, 20], [95, 50, 60, 10]], atol=1e-9)
    assert a.name.tolist() == ["cup", "mug"]
    code, out = run_cli("convert", tmp_path / "x", tmp_path / "y", "--to", "yolo-obb")
    assert code == 0, out
    names = yaml.safe_load((tmp_path / "y/data.yaml").read_text())["names"]
    assert names == {0: "cup", 1: "mug"}  # sorted
    back = {s.id: s for s in C.read(tmp_path / "y")}["a"].grasps
    np.testing.assert_allclose(back.corners, A_CORNERS, atol=1e-6)
    assert back.name.tolist() == ["cup", "mug"]


def test_convert_from_labelimg2_written_by_hand(tmp_path):
    src = tmp_path / "x"
    shutil.copytree(DATA.parent / "labelimg2-hand", src)
    write_png(src / "a.png", W, H)
    code, out = run_cli("convert", src, tmp_path / "y", "--to", "yolo-obb")
    assert code == 0, out
    rows = [ln.split() for ln in (tmp_path / "y/labels/train/a.txt").read_text().splitlines()]
    assert [r[0] for r in rows] == ["0", "1"]  # cup, mug
    frac = np.array([r[1:] for r in rows], float).reshape(-1, 4, 2)
    np.testing.assert_allclose(frac * [W, H], A_CORNERS, atol=1e-9)


def _one(grasps: GraspSet, sid: str = "s", size=(W, H)) -> Dataset:
    return Dataset([Sample(sid, grasps, size=size)])


def test_writer_puts_the_opening_first_and_counts_what_it_leaves_out(tmp_path):
    g = GraspSet.from_params(
        [50, 50, 195, 100], [50, 50, 50, 50], [40, 40, 30, 20], [10, 10, 10, 10],
        [np.pi / 6, 0, 0, 0], label=[True, False, True, True], name=["", "", "", "lid"],
    )  # fmt: skip
    rep = C.write(_one(g), tmp_path / "y", "yolo-obb", WriteOptions(images="none"))
    why = {s.reason.split(":")[0]: s.count for s in rep.skips}
    assert why == {
        "negative grasps": 1,
        "corner outside the image (YOLO-OBB fractions must lie in [0, 1])": 1,
    }
    lines = (tmp_path / "y/labels/train/s.txt").read_text().splitlines()
    assert [ln.split()[0] for ln in lines] == ["0", "1"]  # grasp, lid: sorted names
    p = np.array(lines[0].split()[1:], float).reshape(4, 2) * [W, H]
    e0 = p[1] - p[0]
    assert np.hypot(*e0) == pytest.approx(40)  # p0→p1 is the opening w
    assert np.arctan2(e0[1], e0[0]) == pytest.approx(np.pi / 6)
    # negatives as a class of their own
    rep = C.write(
        _one(g), tmp_path / "n", "yolo-obb", WriteOptions(images="none", negative_class="bad")
    )
    assert yaml.safe_load((tmp_path / "n/data.yaml").read_text())["names"] == {
        0: "bad",
        1: "grasp",
        2: "lid",
    }
    assert sum(s.count for s in rep.skips) == 1  # only the grasp outside the image


def test_classes_option_orders_the_ids_and_skips_other_names(tmp_path):
    g = GraspSet.from_params([50, 60], [50, 50], [20, 20], [8, 8], [0, 0], name=["cup", "pan"])
    opts = WriteOptions(images="none", classes=("pan", "bowl"))
    rep = C.write(_one(g), tmp_path / "y", "yolo-obb", opts)
    assert [(s.reason, s.count) for s in rep.skips] == [
        ("class name(s) cup not in the writing option classes", 1)
    ]
    assert (tmp_path / "y/labels/train/s.txt").read_text().startswith("0 ")
    assert yaml.safe_load((tmp_path / "y/data.yaml").read_text())["names"] == {0: "pan", 1: "bowl"}


def test_splits_by_fraction_and_seed_and_by_csv(tmp_path):
    g = GraspSet.from_params([50], [50], [20], [8], [0])
    ds = Dataset([Sample(f"s{i:02d}", g, size=(W, H)) for i in range(20)])

    def val_ids(out: Path) -> set[str]:
        return {p.stem for p in (out / "labels/val").glob("*.txt")}

    C.write(
        ds,
        tmp_path / "a",
        "yolo-obb",
        WriteOptions(images="none", split_fraction=0.25, split_seed=3),
    )
    C.write(
        ds,
        tmp_path / "b",
        "yolo-obb",
        WriteOptions(images="none", split_fraction=0.25, split_seed=3),
    )
    C.write(
        ds,
        tmp_path / "c",
        "yolo-obb",
        WriteOptions(images="none", split_fraction=0.25, split_seed=4),
    )
    assert len(val_ids(tmp_path / "a")) == 5  # round(0.25 × 20)
    assert val_ids(tmp_path / "a") == val_ids(tmp_path / "b") != val_ids(tmp_path / "c")
    doc = yaml.safe_load((tmp_path / "a/data.yaml").read_text())
    assert doc["train"] == "images/train" and doc["val"] == "images/val" and "path" not in doc
    csv = tmp_path / "splits.csv"
    csv.write_text(
        "sample,split\n" + "".join(f"s{i:02d},{'test' if i < 2 else 'train'}\n" for i in range(20))
    )
    C.write(ds, tmp_path / "d", "yolo-obb", WriteOptions(images="none", split_csv=csv))
    assert {p.stem for p in (tmp_path / "d/labels/test").glob("*.txt")} == {"s00", "s01"}
    csv.write_text("sample,split\ns00,val\n")
    with pytest.raises(DataError, match="19 sample"):
        C.write(ds, tmp_path / "e", "yolo-obb", WriteOptions(images="none", split_csv=csv))


def test_the_cli_split_and_class_flags(hand, tmp_path):
    code, out = run_cli(
        "convert", hand, tmp_path / "y", "--to", "yolo-obb", "--split-fraction", "1",
        "--classes", "mug,cup",
    )  # fmt: skip
    assert code == 0, out
    assert sorted(p.name for p in (tmp_path / "y/labels/val").iterdir()) == ["a.txt", "b.txt"]
    lines = (tmp_path / "y/labels/val/a.txt").read_text().splitlines()
    assert [ln[0] for ln in lines] == ["1", "0"]  # cup is 1, mug 0


# -- bad input -----------------------------------------------------------------------------------
BAD_LINES = [
    ("0 0.1 0.2 0.4 0.2 0.4 0.4 0.1", "8 values, expected 9"),
    ("0 0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4 0.9 7", "11 values, expected 9"),
    ("0 0.1 0.2 0.4 0.2 0.4 0.4 0.1 x", "non-numeric value 'x'"),
    ("0 0.1 0.2 0.4 0.2 0.4 0.4 0.1 nan", "non-numeric value 'nan'"),
    ("0.5 0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4", "class id '0.5' is not a whole number"),
    ("-1 0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4", "class id '-1' is not a whole number"),
    ("x 0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4", "class id 'x' is not a number"),
    ("7 0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4", "class id 7 is not in the names of"),
    ("0 0.1 0.2 1.4 0.2 1.4 0.4 0.1 0.4", "enclosing box outside [0, 1]"),  # width 1.3
    ("0 -0.5 0.2 0.4 0.2 0.4 0.4 -0.5 0.4", "enclosing box outside [0, 1]"),  # centre -0.05
    ("0 0.1 0.2 0.1 0.2 0.1 0.2 0.1 0.2", "degenerate quadrilateral"),
]


@pytest.mark.parametrize("line,why", BAD_LINES)
def test_a_bad_line_is_skipped_with_its_reason_and_line(hand, line, why):
    f = hand / "labels/train/a.txt"
    f.write_text(f.read_text() + "\n" + line + "\n")  # line 4 (after a blank line 3)
    ds = C.read(hand)
    assert [(s.line, why in s.reason) for s in ds.skips] == [(4, True)], ds.skips
    assert len({s.id: s for s in ds}["a"].grasps) == 2


def test_strict_fails_on_a_bad_line(hand, tmp_path):
    with open(hand / "labels/train/a.txt", "a") as f:
        f.write("0 0.1 0.2 0.4 0.2 0.4 0.4 0.1\n")
    code, out = run_cli("convert", hand, tmp_path / "out", "--to", "cornell", "--strict", "-v")
    assert code == 1 and "a.txt:3: 8 values" in out and not (tmp_path / "out").exists()


def test_a_missing_image_leaves_the_files_objects_out_unless_its_size_is_given(hand):
    (hand / "images/train/a.png").unlink()
    ds = C.read(hand)
    (skip,) = ds.skips
    assert skip.count == 2 and "no image found" in skip.reason and skip.file.endswith("a.txt")
    assert [s.id for s in ds] == ["b"]  # the empty file needs no size
    ds = C.read(hand, opts=ReadOptions(image_sizes={"a": (W, H)}))
    np.testing.assert_allclose({s.id: s for s in ds}["a"].grasps.corners, A_CORNERS)


@pytest.mark.parametrize(
    "text,why",
    [
        ("names: [cup\n", "malformed YAML"),
        ("train: images/train\n", "no `names`"),
        ("names: {cup: 0}\n", "keys must be whole class ids"),
    ],
)
def test_a_bad_data_yaml_is_one_error_naming_it(hand, tmp_path, text, why):
    (hand / "data.yaml").write_text(text)
    with pytest.raises(DataError, match=why) as e:
        C.read(hand)
    assert e.value.file.endswith("data.yaml")
    code, out = run_cli("convert", hand, tmp_path / "o", "--to", "cornell")
    assert code == 1 and out.count("\n") == 1 and "data.yaml" in out


def test_several_yaml_files_without_a_data_yaml_is_an_error(hand):
    (hand / "data.yaml").rename(hand / "one.yaml")
    (hand / "two.yml").write_text("names: [x]\n")
    with pytest.raises(DataError, match="several YAML files and no data.yaml: one.yaml, two.yml"):
        C.read(hand)
    (hand / "two.yml").unlink()  # the only YAML is the dataset's
    assert {s.id: s for s in C.read(hand)}["a"].grasps.name.tolist() == ["cup", "mug"]


def test_a_label_file_that_is_not_utf8_is_one_error_with_its_line(hand, tmp_path):
    f = hand / "labels/train/a.txt"
    f.write_bytes(f.read_bytes() + b"0 0.1 \xff\n")
    code, out = run_cli("convert", hand, tmp_path / "o", "--to", "cornell")
    assert code == 1 and "a.txt:3: not UTF-8" in out and out.count("\n") == 1


def test_without_a_yaml_the_class_id_is_the_name(hand):
    (hand / "data.yaml").unlink()
    g = {s.id: s for s in C.read(hand)}["a"].grasps
    assert g.name.tolist() == ["0", "1"]


def test_writer_leaves_out_a_sample_of_unknown_size(tmp_path):
    g = GraspSet.from_params([50], [50], [20], [8], [0])
    rep = C.write(_one(g, size=None), tmp_path / "y", "yolo-obb", WriteOptions(images="none"))
    assert [s.count for s in rep.skips] == [1] and "image size unknown" in rep.skips[0].reason
    assert not (tmp_path / "y/labels").exists()


# -- look-alikes ---------------------------------------------------------------------------------
LOOKALIKES = {
    "yolo-obb": "0 0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4\n1 0.5 0.2 0.5 0.8 0.45 0.8 0.45 0.2 0.9\n",
    "dota": "imagesource:GoogleEarth\ngsd:0.1\n20 20 80 20 80 40 20 40 cup 0\n1 2 3 4 5 6 7 8 9x\n",
    "cornell": "20 20\n80 20\n80 40\n20 40\n",
    "jacquard": "50;30;0;60;20\n",
    # a DOTA line whose category is a number: pixels, so not YOLO fractions either
    "neither": "20 20 80 20 80 40 20 40 1 0\n",
}


def test_sniffers_never_take_one_format_for_another(tmp_path):
    mods = {"yolo-obb": yolo_obb, "dota": dota, "cornell": cornell, "jacquard": jacquard}
    for kind, text in LOOKALIKES.items():
        f = tmp_path / f"{kind}.txt"
        f.write_text(text)
        took = {name for name, m in mods.items() if m.sniff(f)}
        assert took == ({kind} if kind in mods else set()), kind


def test_detect_tells_the_layouts_apart(hand, tmp_path):
    code, out = run_cli("convert", hand, tmp_path / "d", "--to", "dota")
    assert code == 0, out
    code, out = run_cli("convert", hand, tmp_path / "c", "--to", "cornell")
    assert code == 0, out
    assert [C.detect(p) for p in (hand, tmp_path / "d", tmp_path / "c")] == [
        "yolo-obb", "dota", "cornell",
    ]  # fmt: skip


# -- round trips ---------------------------------------------------------------------------------
MAX_GAP: dict[str, float] = {}


@settings(max_examples=30, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(60, 940), st.floats(60, 640), st.floats(1, 80), st.floats(1, 80),
            st.floats(0, 2 * np.pi),
        ),
        min_size=1, max_size=6,
    ),
    st.sampled_from([(1000, 700), (1003, 701), (4000, 3000)]),
)  # fmt: skip
def test_round_trips_keep_polygons_within_1e_6_px(tmp_path_factory, rows, size):
    x, y, w, h, t = map(np.array, zip(*rows, strict=True))
    g = GraspSet.from_params(x, y, w, h, t, name="cup")
    ds = _one(g, "s0", size)
    tmp = tmp_path_factory.mktemp("rt")
    for chain in (
        ("yolo-obb", "cornell", "yolo-obb"),
        ("yolo-obb", "csv"),
        ("cornell", "yolo-obb"),
    ):
        cur = ds
        for i, fmt in enumerate(chain):
            C.write(cur, tmp / f"{'_'.join(chain)}{i}", fmt, WriteOptions(images="none"))
            back = C.read(tmp / f"{'_'.join(chain)}{i}", fmt, ReadOptions(image_sizes={"s0": size}))
            cur = Dataset([Sample("s0", back.samples[0].grasps, size=size)])
        gap = float(np.abs(cur.samples[0].grasps.corners - g.corners).max())
        key = ">".join(chain)
        MAX_GAP[key] = max(gap, MAX_GAP.get(key, 0.0))
        assert gap < 1e-6, (chain, gap)
    print(f"max corner error seen: {MAX_GAP}")


# -- scoring a prediction folder -----------------------------------------------------------------
def test_score_takes_a_yolo_prediction_folder_with_confidences(tmp_path):
    gt = _cornell_gt(tmp_path / "gt")
    code, out = run_cli("score", DATA / "predict", "--gt", gt, "--json")
    assert code == 0, out
    rep = json.loads(out[out.index("{") :])
    # pcd0001: the top-scored prediction (0.91) is the ground-truth rectangle; pcd0002: the
    # top one (0.8) is elsewhere and the right one scores 0.3
    assert rep["predictions"]["entries"] == 2 and rep["predictions"]["grasps"] == 4
    assert [(r["image"], r["correct"]) for r in rep["per_image"]] == [
        ("pcd0001", True), ("pcd0002", False),
    ]  # fmt: skip
    assert rep["accuracy"] == 0.5
