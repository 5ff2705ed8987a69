"""Files as the real tools write and read them (issue 22, item 6), and hostile ``data.yaml``
files: each case is a hand-made file, checked against the rule of the tool's own reader
(named in each test) or against the one-line error graspdata promises."""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli, write_png

from graspdata import converters as C
from graspdata.converters import yamlsafe, yolo_obb
from graspdata.errors import DataError

YOLO = Path(__file__).parent / "data" / "yolo-obb" / "hand"
W, H = 200, 100


@pytest.fixture
def yolo(tmp_path: Path) -> Path:
    """The hand-written YOLO-OBB dataset (tests/data/yolo-obb) with its 200×100 images."""
    root = tmp_path / "yolo"
    shutil.copytree(YOLO, root)
    write_png(root / "images/train/a.png", W, H)
    write_png(root / "images/val/b.png", W, H)
    return root


def _one_label(root: Path, *lines: str) -> Path:
    f = root / "labels/train/a.txt"
    f.write_text("".join(f"{ln}\n" for ln in lines))
    return f


def _grasps(root: Path):
    ds = C.read(root)
    return {s.id: s for s in ds}["a"].grasps, ds.skips


# -- YOLO-OBB class ids: ultralytics parses the line as float32 and casts the class to int ------
def test_class_ids_written_as_floats_read_as_ultralytics_reads_them(yolo):
    """ultralytics/data/utils.py verify_image_label: ``np.array(x[0], dtype=np.float32)`` for
    the class column, then ``int`` where it is used: ``0.0`` is 0, ``+1`` and ``1e0`` are 1."""
    tokens = ["0.0", "+1", "1e0", "00"]
    quad = "0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4"
    _one_label(yolo, *(f"{t} {quad}" for t in tokens))
    g, skips = _grasps(yolo)
    expected = [int(np.float32(t)) for t in tokens]  # ultralytics' reading of each token
    assert expected == [0, 1, 1, 0] and not skips
    assert g.name.tolist() == [["cup", "mug"][i] for i in expected]


@pytest.mark.parametrize(
    "token",
    ["99999999999999999999", "9" * 5000, "1e400", "9223372036854775808", "1.5", "-1"],
)
def test_a_class_id_beyond_int64_or_not_whole_is_one_line_naming_file_and_line(
    yolo, tmp_path, token
):
    """Beyond int64 (or thousands of digits: more than Python's int() converts) is no class
    id: the line is left out with its file and line, never a traceback; --strict fails."""
    quad = "0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4"
    _one_label(yolo, f"0 {quad}", f"{token} {quad}")
    g, skips = _grasps(yolo)
    assert len(g) == 1 and [(s.line, s.file.endswith("a.txt")) for s in skips] == [(2, True)]
    assert "class id" in skips[0].reason and len(skips[0].reason) < 200
    code, out = run_cli("convert", yolo, tmp_path / "o", "--to", "cornell", "--strict", "-v")
    assert code == 1 and "a.txt:2: class id" in out and "Traceback" not in out
    assert not (tmp_path / "o").exists()


# -- YOLO-OBB corners: ultralytics checks the enclosing box's centre and size -----------------
def _ultralytics_keeps(frac: list[float]) -> bool:
    """verify_image_label's test on a polygon line, written out: segments2boxes (min/max of
    the corners, float32) → xywh; ``points.max() <= 1`` and ``lb.min() >= 0``."""
    xy = np.array(frac, dtype=np.float32).reshape(4, 2)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    xywh = np.array([*(lo + hi) / 2, *(hi - lo)], dtype=np.float32)
    return bool(xywh.max() <= 1 and xywh.min() >= 0)


CORNER_CASES = [
    [-0.01, 0.2, 0.4, 0.2, 0.4, 0.4, -0.01, 0.4],  # a corner left of the image: kept
    [0.9, 0.2, 1.02, 0.2, 1.02, 0.4, 0.9, 0.4],  # right of it: centre 0.96, kept
    [0.1, -0.05, 0.4, -0.05, 0.4, 0.4, 0.1, 0.4],  # above it: kept
    [-0.3, 0.2, 0.2, 0.2, 0.2, 0.4, -0.3, 0.4],  # centre x −0.05: refused
    [0.5, 0.2, 1.6, 0.2, 1.6, 0.4, 0.5, 0.4],  # centre x 1.05, width 1.1: refused
    [-0.2, 0.2, 1.1, 0.2, 1.1, 0.4, -0.2, 0.4],  # width 1.3: refused
]


@pytest.mark.parametrize("frac", CORNER_CASES)
def test_corners_slightly_outside_are_kept_exactly_when_ultralytics_keeps_them(yolo, frac):
    _one_label(yolo, "1 0.1 0.2 0.4 0.2 0.4 0.4 0.1 0.4", "0 " + " ".join(map(str, frac)))
    g, skips = _grasps(yolo)
    keeps = _ultralytics_keeps(frac)
    assert len(g) == 1 + keeps and len(skips) == int(not keeps)
    if keeps:  # kept as written: fraction × image size, not clipped
        np.testing.assert_allclose(g.corners[1], np.reshape(frac, (4, 2)) * (W, H), atol=1e-9)
    else:
        assert skips[0].line == 2 and "enclosing box outside [0, 1]" in skips[0].reason
    assert bool(yolo_obb.in_frame(np.array([frac]))[0]) == keeps


# -- data.yaml: bounded before anything is built ------------------------------------------------
BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{k}: &{k} [{', '.join([f'*{p}'] * 9)}]\n" for p, k in zip("abcdefgh", "bcdefghi", strict=True)
)
HOSTILE_YAML = [
    (BOMB + "names: [cup, mug]\n", "alias *a not allowed", 2),
    ("base: &b {0: cup}\nnames:\n  <<: *b\n  1: mug\n", "alias *b not allowed", 3),
    ("names: " + "[" * 200 + "]" * 200 + "\n", "nested deeper than 16 levels", 1),
    ("names: {0: [cup]}\n", "`names` of class 0 must be a name", None),
    ("names: [cup, {a: b}]\n", "`names` of class 1 must be a name", None),
    (f"names: [{'x' * 201}]\n", "at most 200 characters", None),
    ("names: {0: yes}\n", "`names` of class 0 must be a name", None),  # YAML 1.1: a bool
    ("names: {99999999999999999999: cup}\n", "keys must be whole class ids 0..", None),
    ("names: {-1: cup}\n", "keys must be whole class ids 0..", None),
    (f"nc: {'9' * 5000}\nnames: [cup, mug]\n", "YAML value not readable", None),
    ("names: !!python/object:os.system [ls]\n", "malformed YAML", 1),
]


@pytest.mark.parametrize("text,why,line", HOSTILE_YAML)
def test_a_hostile_data_yaml_is_one_error_naming_it(yolo, tmp_path, text, why, line):
    (yolo / "data.yaml").write_text(text)
    with pytest.raises(DataError, match=why.replace("*", r"\*").replace("[", r"\[")) as e:
        C.read(yolo)
    assert e.value.file.endswith("data.yaml") and e.value.line == line
    code, out = run_cli("convert", yolo, tmp_path / "o", "--to", "cornell")
    assert code == 1 and out.count("\n") == 1 and "data.yaml" in out
    assert not (tmp_path / "o").exists()


def test_a_data_yaml_larger_than_the_bound_is_refused_from_its_size(yolo, tmp_path):
    """The size on disk is checked before a byte is parsed (a long comment: harmless to parse,
    so only the size rule can refuse it)."""
    f = yolo / "data.yaml"
    f.write_text("names: [cup, mug]\n#" + "x" * yamlsafe.MAX_BYTES + "\n")
    with pytest.raises(DataError, match=f"more than the {yamlsafe.MAX_BYTES} read"):
        C.read(yolo)


def test_a_plain_anchor_without_alias_and_a_name_list_still_read(yolo):
    (yolo / "data.yaml").write_text("train: &t images/train\nnames: [cup, 7]\n")
    g, skips = _grasps(yolo)
    assert g.name.tolist() == ["cup", "7"] and not skips


# -- CVAT: a project export ---------------------------------------------------------------------
def _project_export(root: Path) -> Path:
    """A CVAT project export in "CVAT for images 1.1", laid out as CVAT's exporter writes it
    (cvat/apps/dataset_manager/formats/cvat.py dump_as_cvat_annotation: ``<meta><project>``
    with ``<subsets>`` one a line, and ``subset`` / ``task_id`` on every ``<image>``; the
    images under ``images/<subset>/``): the name ``a.png`` in both subsets, different boxes
    and image sizes."""
    write_png(root / "images/Train/a.png", 64, 48)
    write_png(root / "images/Validation/a.png", 80, 60)
    write_png(root / "images/Validation/b.png", 80, 60)
    box = (
        '<box label="grasp" source="manual" occluded="0" '
        'xtl="{}" ytl="10" xbr="30" ybr="20" z_order="0"/>'
    )
    (root / "annotations.xml").write_text(
        '<?xml version="1.0" encoding="utf-8"?>\n<annotations>\n  <version>1.1</version>\n'
        "  <meta>\n    <project>\n      <id>1</id>\n      <name>grasps</name>\n"
        "      <labels><label><name>grasp</name><type>rectangle</type></label></labels>\n"
        "      <subsets>Train\nValidation</subsets>\n    </project>\n  </meta>\n"
        '  <image id="0" name="a.png" subset="Train" task_id="1" width="64" height="48">\n'
        f"    {box.format(10)}\n  </image>\n"
        '  <image id="1" name="a.png" subset="Validation" task_id="2" width="80" height="60">\n'
        f"    {box.format(14)}\n  </image>\n"
        '  <image id="2" name="b.png" subset="Validation" task_id="2" width="80" height="60">\n'
        "  </image>\n</annotations>\n"
    )
    return root


def test_a_cvat_project_export_with_one_name_in_two_subsets_reads_as_datumaro_keys_it(tmp_path):
    """Datumaro (plugins/data_formats/cvat/base.py, and CVAT's own CvatExtractor) keys an item
    by (subset, name) and finds its image as ``images/<subset>/<name>``: the two ``a.png`` are
    two samples, ``Train/a`` and ``Validation/a``, each with its own image, size and box; a
    name that does not repeat keeps its plain id."""
    root = _project_export(tmp_path / "export")
    ds = C.read(root)
    by = {s.id: s for s in ds}
    assert sorted(by) == ["Train/a", "Validation/a", "b"] and not ds.skips
    for sid, subset, size, xtl in (
        ("Train/a", "Train", (64, 48), 10),
        ("Validation/a", "Validation", (80, 60), 14),
    ):
        s = by[sid]
        assert s.image == root / f"images/{subset}/a.png" and s.size == size
        assert s.meta["split"] == subset
        np.testing.assert_allclose(s.grasps.params[0, :4], [(xtl + 30) / 2, 15, 30 - xtl, 10])
    code, out = run_cli("stats", root)
    assert code == 0 and "Traceback" not in out
    code, out = run_cli("convert", root, tmp_path / "c", "--to", "cvat")
    assert code == 0, out
    back = {s.id: s for s in C.read(tmp_path / "c")}
    assert sorted(back) == ["Train/a", "Validation/a", "b"]
    assert back["Validation/a"].image == tmp_path / "c/images/Validation/a.png"


@pytest.mark.parametrize("z", ["9" * 30, "9" * 5000, "-9223372036854775809", "2.5", "x"])
def test_a_cvat_z_order_beyond_int64_or_not_whole_is_one_line_with_its_line(tmp_path, z):
    """Datumaro reads ``z_order`` with ``int()`` into an int64 column; a value beyond it (or
    of thousands of digits) leaves that shape out, reported with file and line."""
    root = _project_export(tmp_path / "export")
    xml = root / "annotations.xml"
    xml.write_text(
        xml.read_text().replace(
            'xtl="14" ytl="10" xbr="30" ybr="20" z_order="0"',
            f'xtl="14" ytl="10" xbr="30" ybr="20" z_order="{z}"',
        )
    )
    ds = C.read(root)
    (skip,) = ds.skips
    assert skip.line == 17 and "z_order" in skip.reason and "within int64" in skip.reason
    assert len(skip.reason) < 200
    assert {s.id: len(s.grasps) for s in ds}["Validation/a"] == 0
    code, out = run_cli("convert", root, tmp_path / "o", "--to", "cornell", "--strict", "-v")
    assert code == 1 and "annotations.xml:17: <box> z_order" in out and "Traceback" not in out
    assert not (tmp_path / "o").exists()


# -- DOTA difficult ------------------------------------------------------------------------------
def _dota(root: Path, *lines: str) -> Path:
    write_png(root / "images/P0001.png", 100, 60)
    f = root / "labelTxt/P0001.txt"
    f.parent.mkdir(parents=True)
    f.write_text("imagesource:GoogleEarth\ngsd:0.5\n" + "".join(f"{ln}\n" for ln in lines))
    return root


def test_dota_difficult_values_other_than_0_and_1_are_kept_with_their_value(tmp_path):
    """DOTA_devkit (dota_utils.parse_dota_poly) keeps the tenth value as its text, mmrotate
    (datasets/dota.py) reads it with ``int()`` and ignores an object only above diff_thr
    (100): both keep ``2``. graspdata keeps every object, flags it difficult (not 0), and
    writes the value back as read."""
    quad = "20 20 80 20 80 40 20 40"
    levels = ["2", "0", "1", "100", "101", "-1", "+3"]
    root = _dota(tmp_path / "dota", *(f"{quad} cup {v}" for v in levels))
    assert C.detect(root) == "dota"
    ds = C.read(root)
    (s,) = ds
    assert len(s.grasps) == len(levels) and not ds.skips
    assert s.grasps.data["difficulty"].tolist() == [int(v) for v in levels]  # mmrotate's int()
    assert s.grasps.data["difficult"].tolist() == [int(v) != 0 for v in levels]
    code, out = run_cli("convert", root, tmp_path / "back", "--to", "dota")
    assert code == 0, out
    rows = (tmp_path / "back/labelTxt/P0001.txt").read_text().splitlines()[2:]
    assert [r.split()[-1] for r in rows] == [str(int(v)) for v in levels]
    code, out = run_cli("convert", root, tmp_path / "xml", "--to", "labelimg2")
    assert code == 0, out
    assert (tmp_path / "xml/P0001.xml").read_text().count("<difficult>1</difficult>") == 6


@pytest.mark.parametrize("value", ["9" * 30, "9" * 5000, "x", "0.5"])
def test_a_dota_difficult_that_is_no_whole_int64_is_a_skipped_line(tmp_path, value):
    quad = "20 20 80 20 80 40 20 40"
    root = _dota(tmp_path / "dota", f"{quad} cup 0", f"{quad} cup {value}")
    ds = C.read(root)
    assert [(k.line, "difficult must be a whole number" in k.reason) for k in ds.skips] == [
        (4, True)
    ]
    assert len(ds.skips[0].reason) < 200 and len(ds.samples[0].grasps) == 1


# -- EXIF orientation: sizes and pixels as displayed --------------------------------------------
STORED = (64, 32)  # (width, height) of the stored pixels; orientation 6 shows them 32 × 64
SHOWN = (32, 64)


def _turned_jpeg(path: Path, orientation: int = 6, order: str = ">") -> Path:
    """A JPEG (OpenCV's encoder) with an APP1 Exif segment written by hand holding one IFD0
    entry, Orientation (0x0112, SHORT); ``order`` ``>`` writes it big-endian ("MM", as many
    cameras do), ``<`` little-endian ("II")."""
    import cv2

    img = np.zeros((STORED[1], STORED[0], 3), np.uint8)
    img[:, : STORED[0] // 2] = (0, 0, 255)  # the left half red: a turn shows where it went
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    jpg = buf.tobytes()
    tiff = (b"MM" if order == ">" else b"II") + struct.pack(order + "HI", 42, 8)
    tiff += struct.pack(order + "H", 1) + struct.pack(order + "HHIHH", 0x0112, 3, 1, orientation, 0)
    tiff += struct.pack(order + "I", 0)
    body = b"Exif\x00\x00" + tiff
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(jpg[:2] + b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body + jpg[2:])
    return path


@pytest.mark.parametrize("order", [">", "<"])
def test_yolo_fractions_scale_by_the_displayed_size_of_a_turned_jpeg(tmp_path, order):
    """ultralytics/data/utils.py exif_size swaps width and height for orientation 6 (and
    trains on cv2.imread's turned pixels): the fractions are of the displayed 32 × 64."""
    root = tmp_path / "yolo"
    _turned_jpeg(root / "images/train/a.jpg", 6, order)
    (root / "labels/train").mkdir(parents=True)
    (root / "labels/train/a.txt").write_text("0 0.25 0.25 0.75 0.25 0.75 0.5 0.25 0.5\n")
    (root / "data.yaml").write_text("names: [grasp]\n")
    (s,) = C.read(root)
    assert s.size == SHOWN
    frac = np.array([[0.25, 0.25], [0.75, 0.25], [0.75, 0.5], [0.25, 0.5]])
    np.testing.assert_allclose(s.grasps.corners[0], frac * SHOWN)


def _dota_on_turned_jpeg(root: Path) -> Path:
    """A DOTA sample on the turned JPEG: one grasp at (8, 16)–(24, 32), inside 32 × 64 (it
    would leave a 64 × 32 image)."""
    _turned_jpeg(root / "images/a.jpg")
    (root / "labelTxt").mkdir(parents=True)
    (root / "labelTxt/a.txt").write_text("8 16 24 16 24 32 8 32 grasp 0\n")
    return root


def test_score_scales_label_only_predictions_by_the_displayed_size(tmp_path):
    """score's image sizes (for a YOLO-OBB folder without images) come from the ground truth's
    image header: the displayed size, so the prediction lands on the ground truth."""
    import json

    gt = _dota_on_turned_jpeg(tmp_path / "gt")
    preds = tmp_path / "preds/labels"
    preds.mkdir(parents=True)
    (preds / "a.txt").write_text("0 0.25 0.25 0.75 0.25 0.75 0.5 0.25 0.5 0.9\n")
    code, out = run_cli("score", preds, "--gt", gt, "--json")
    assert code == 0, out
    rep = json.loads(out[out.index("{") :])
    assert [(r["image"], r["correct"]) for r in rep["per_image"]] == [("a", True)]


def test_draw_and_augment_work_on_the_displayed_pixels(tmp_path):
    """draw (viz.read_rgb8) and augment (imageio.read_image) see the pixels as OpenCV's imread
    shows them: 32 wide, 64 tall, the red half on top after the quarter turn clockwise."""
    import cv2

    src = _dota_on_turned_jpeg(tmp_path / "src")
    shown = cv2.imread(str(src / "images/a.jpg"), cv2.IMREAD_COLOR)
    assert shown.shape[:2] == SHOWN[::-1] and shown[: SHOWN[1] // 2, :, 2].mean() > 200
    code, out = run_cli("draw", src, "--out", tmp_path / "drawn")
    assert code == 0, out
    (drawn,) = [p for p in (tmp_path / "drawn").glob("*.png") if p.stem.startswith("a")]
    pic = cv2.imread(str(drawn))  # the image, with a caption strip below it
    assert pic.shape[1] == SHOWN[0] and pic.shape[0] >= SHOWN[1]
    assert pic[:10, :, 2].mean() > 200 and pic[40:60, :, 2].mean() < 50  # red on top only
    identity = ["--crop", "32x64", "--rotate", "0", "--translate", "0", "--scale", "1", "1"]
    code, out = run_cli("augment", src, tmp_path / "aug", "--blur-p", "0", *identity)
    assert code == 0, out  # a 32x64 crop: only the displayed image is that tall
    (s,) = C.read(tmp_path / "aug")
    np.testing.assert_allclose(s.grasps.corners[0], [[8, 16], [24, 16], [24, 32], [8, 32]])
    img = cv2.imread(str(s.image), cv2.IMREAD_COLOR)
    assert img.shape[:2] == SHOWN[::-1] and img[:10, :, 2].mean() > 200


# -- GraspNet: a NaN score, as graspnetAPI's rect loaders take it ------------------------------
def test_a_graspnet_nan_score_is_kept_as_no_score_as_rect_grasp_group_keeps_it(tmp_path):
    """graspnetAPI/grasp.py RectGraspGroup(path) is ``np.load`` (every row kept);
    graspnet.py loadGrasp(format='rect') keeps ``rect[:, 5] >= 1.1 - fric_coef_thresh`` (0.4
    by default), false for NaN. graspdata reads as RectGraspGroup does (docs/graspnet.md)."""
    cam = tmp_path / "g/scenes/scene_0000/kinect/rect"
    cam.mkdir(parents=True)
    rows = np.array([[10, 10, 20, 10, 4, 0.9, 1], [30, 30, 40, 30, 4, np.nan, 1]], np.float32)
    np.save(cam / "0000.npy", rows)
    (s,) = C.read(tmp_path / "g")
    assert len(s.grasps) == len(np.load(cam / "0000.npy"))  # RectGraspGroup's rows
    assert s.grasps.score[0] == pytest.approx(0.9) and np.isnan(s.grasps.score[1])
    assert (rows[:, 5] >= 1.1 - 0.4).tolist() == [True, False]  # loadGrasp's mask drops it


def _with_app1(path: Path, body: bytes) -> Path:
    import cv2

    ok, buf = cv2.imencode(".jpg", np.zeros((STORED[1], STORED[0], 3), np.uint8))
    jpg = buf.tobytes()
    path.write_bytes(jpg[:2] + b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body + jpg[2:])
    return path


def _ifd(order: str, entries: int, entry: bytes = b"", offset: int = 8) -> bytes:
    head = (b"MM" if order == ">" else b"II") + struct.pack(order + "HI", 42, offset)
    return b"Exif\x00\x00" + head + struct.pack(order + "H", entries) + entry


@pytest.mark.parametrize(
    "body",
    [
        _ifd(">", 1, offset=0xFFFFFFF0),  # IFD0 beyond the segment
        _ifd(">", 65535),  # 65535 entries announced, none there
        _ifd(">", 1, struct.pack(">HHIHH", 0x0112, 3, 1, 9, 0)),  # not 1-8
        b"Exif\x00\x00XX*\x00\x00\x00\x00\x08",  # no byte order
        b"http://ns.adobe.com/xap/1.0/\x00<x/>",  # an XMP APP1, not Exif
    ],
)
def test_a_malformed_exif_segment_is_no_orientation(tmp_path, body):
    """Nothing an APP1 segment holds raises or turns the image where OpenCV's imread does not
    turn it: the stored size and pixels, as cv2.imread shows them."""
    import cv2

    from graspdata.converters.imageinfo import image_size
    from graspdata.imageio import read_rgb8

    path = _with_app1(tmp_path / "odd.jpg", body)
    shown = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert shown.shape[:2] == STORED[::-1]
    assert image_size(path) == STORED and read_rgb8(path).shape == shown.shape


def test_a_turned_jpeg_with_megabytes_of_metadata_before_its_frame_still_turns(tmp_path):
    """Past imageio's in-memory header window (HEADER_BYTES) the header is read from the file:
    pixels and header size still agree with cv2.imread."""
    import cv2

    from graspdata.converters.imageinfo import image_size
    from graspdata.imageio import HEADER_BYTES, read_image

    path = _turned_jpeg(tmp_path / "t.jpg")
    data = path.read_bytes()
    app1_end = 4 + struct.unpack(">H", data[4:6])[0]  # SOI, APP1 marker, then its length
    pad = b"\xff\xe3" + struct.pack(">H", 65535) + b"\x00" * 65533  # an APP3 of junk
    n = HEADER_BYTES // len(pad) + 2
    path.write_bytes(data[:app1_end] + pad * n + data[app1_end:])
    shown = cv2.imread(str(path), cv2.IMREAD_COLOR)[..., ::-1]
    assert shown.shape[:2] == SHOWN[::-1] and image_size(path) == SHOWN
    np.testing.assert_array_equal(read_image(path), shown)


def test_a_cvat_subset_that_names_other_folders_becomes_one_harmless_folder(tmp_path):
    """A subset is a folder of output paths once it qualifies an id: its slashes become ``_``
    and a bare ``..`` qualifies nothing, so no id climbs out of the output folder."""
    root = _project_export(tmp_path / "export")
    xml = root / "annotations.xml"
    xml.write_text(xml.read_text().replace('subset="Train"', 'subset="../../etc"'))
    ids = sorted(s.id for s in C.read(root))
    assert ids == [".._.._etc/a", "Validation/a", "b"]
    code, out = run_cli("convert", root, tmp_path / "c", "--to", "cvat", "--images", "none")
    assert code == 0, out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c", "export"]
