"""`graspdata score` end to end: ground truth written by the project's writers, predictions with
known right and wrong grasps, the printed report, --json, --per-image, and every bad input."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from conftest import gs

from graspdata import converters
from graspdata.cli import main
from graspdata.converters.base import WriteOptions
from graspdata.dataset import Dataset, Sample
from graspdata.outputs import staged_dir
from graspdata.schema import GraspSet

Q = math.pi / 4


def ground_truth(tmp: Path, fmt: str = "cornell") -> Path:
    """Five images written by the project's own writer, with their PNGs (640×480)."""
    img_dir = tmp / "src_images"
    img_dir.mkdir(exist_ok=True)
    samples = {
        "pcd0100": gs((100, 100, 40, 20, 0), (200, 150, 40, 20, 2 * Q)),
        "pcd0101": gs((150, 150, 60, 20, Q)),
        "pcd0102": gs((320, 240, 60, 30, 0.2)),
        "pcd0103": gs((100, 300, 40, 20, 0)),
        "pcd0104": gs((100, 100, 40, 20, 0), (300, 300, 40, 20, 0), label=[True, False]),
    }
    out = []
    for sid, g in samples.items():
        png = img_dir / f"{sid}r.png"
        cv2.imwrite(str(png), np.zeros((480, 640, 3), np.uint8))
        out.append(Sample(sid, g, image=png))
    dst = tmp / f"gt_{fmt}"
    with staged_dir(dst) as stage:
        converters.write(Dataset(out), stage, fmt, WriteOptions(images="copy"))
    return dst


def grasp(x, y, w, h, theta, score=None) -> dict:
    g = {"x": x, "y": y, "w": w, "h": h, "theta": theta}
    if score is not None:
        g["score"] = score
    return g


# Known outcomes (exact IoU):
# pcd0100  top (0.9): the first GT shifted 4 px along w: inter (40 − 4)·20 = 720,
#          union 800 + 800 − 720 = 880 → 0.818, angle 0 → right. Second (0.2): far away.
# pcd0101  top (0.8): on the GT but turned 90° → wrong; second (0.5): the GT with θ + π → right
#          only with top-k ≥ 2.
# pcd0102  named by its image file: shifted 30 px along w: inter (60 − 30)·30 = 900,
#          union 1800 + 1800 − 900 = 2700 → 1/3, right at IoU 0.25 and 0.30, wrong from 0.35.
# pcd0103  no prediction → failure, listed.
# pcd0104  exactly on the negative grasp → wrong (negatives never match).
U = np.array([math.cos(0.2), math.sin(0.2)])
PREDS = {
    "predictions": [
        {
            "image": "pcd0100",
            "grasps": [grasp(104, 100, 40, 20, 0.0, 0.9), grasp(500, 400, 40, 20, 0.0, 0.2)],
        },
        {
            "image": "pcd0101",
            "grasps": [grasp(150, 150, 60, 20, 3 * Q, 0.8), grasp(150, 150, 60, 20, 5 * Q, 0.5)],
        },
        {
            "image": "pcd0102r.png",
            "grasps": [grasp(*(np.array([320, 240]) + 30 * U).tolist(), 60, 30, 0.2, 0.7)],
        },
        {"image": "pcd0104", "grasps": [grasp(300, 300, 40, 20, 0.0, 0.6)]},
    ]
}


def run(*args):
    return CliRunner().invoke(main, ["score", *[str(a) for a in args]])


def write_json(path: Path, doc) -> Path:
    path.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return path


@pytest.fixture
def gt(tmp_path) -> Path:
    return ground_truth(tmp_path)


@pytest.fixture
def preds(tmp_path) -> Path:
    return write_json(tmp_path / "preds.json", PREDS)


def test_end_to_end_printed_accuracy(gt, preds):
    r = run(preds, "--gt", gt)
    assert r.exit_code == 0, r.output
    out = r.stdout
    # top-1: pcd0100 and pcd0102 right of 5 images → 40 %
    assert "images        5" in out and "correct       2" in out
    assert "accuracy      40.00 %" in out
    # table: 0.25, 0.30 → 2/5; from 0.35 only pcd0100 (0.818) → 1/5
    assert "IoU > 0.25   40.00 %" in out and "IoU > 0.30   40.00 %" in out
    assert "IoU > 0.35   20.00 %" in out and "IoU > 0.50   20.00 %" in out
    assert "images without a prediction (1, counted as failures):\n  pcd0103" in out
    # top-1 mean best IoU over the 4 predicted images: pcd0100 720/880; pcd0101 60×20 crossed
    # by 20×60 on one centre: 20·20 = 400 / (1200 + 1200 − 400) = 0.2; pcd0102 1/3; pcd0104
    # against its only positive (100, 100), 283 px away: 0
    mean = (720 / 880 + 0.2 + 1 / 3 + 0) / 4
    assert f"top-1 mean best IoU     {mean:.4f}" in out


def test_top_k_all_and_json(gt, preds):
    r = run(preds, "--gt", gt, "--top-k", "all", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    # pcd0101's second grasp now counts: 3 of 5
    assert (rep["images"], rep["correct"], rep["accuracy"], rep["iou_mode"]) == (5, 3, 0.6, "exact")
    assert rep["top_k"] == "all" and rep["missing"] == ["pcd0103"]
    assert rep["accuracy_at_iou"]["0.35"] == pytest.approx(0.4)
    assert json.loads(run(preds, "--gt", gt, "--top-k", "2", "--json").stdout)["correct"] == 3


def test_thresholds_options(gt, preds):
    # --iou 0.5: only pcd0100 (0.818); --angle 10 changes nothing here (right ones at 0°)
    rep = json.loads(run(preds, "--gt", gt, "--iou", "0.5", "--json").stdout)
    assert rep["correct"] == 1
    rep = json.loads(run(preds, "--gt", gt, "--angle", "10", "--json").stdout)
    assert rep["correct"] == 2 and rep["angle_threshold_deg"] == 10
    # --angle 90 accepts any angle: pcd0101's top grasp (IoU 0.2) still fails
    assert json.loads(run(preds, "--gt", gt, "--angle", "90", "--json").stdout)["correct"] == 2


def test_per_image_csv(gt, preds, tmp_path):
    out = tmp_path / "report" / "per_image.csv"
    r = run(preds, "--gt", gt, "--per-image", out)
    assert r.exit_code == 0, r.output
    rows = {row["image"]: row for row in csv.DictReader(out.open())}
    assert list(rows) == ["pcd0100", "pcd0101", "pcd0102", "pcd0103", "pcd0104"]
    assert rows["pcd0100"]["correct"] == "true" and rows["pcd0100"]["first_correct_rank"] == "1"
    assert float(rows["pcd0100"]["top1_iou"]) == pytest.approx(720 / 880)
    assert float(rows["pcd0101"]["top1_angle_error_deg"]) == pytest.approx(90)
    assert rows["pcd0103"]["predictions"] == "0" and rows["pcd0103"]["top1_iou"] == ""
    assert rows["pcd0104"]["gt_positive"] == "1" and rows["pcd0104"]["correct"] == "false"
    assert not [p for p in out.parent.iterdir() if p.name != out.name]  # no temporary left


def test_raster_mode(gt, preds, tmp_path):
    out = tmp_path / "per.csv"
    r = run(preds, "--gt", gt, "--iou-mode", "raster", "--json", "--per-image", out)
    rep = json.loads(r.stdout)
    assert rep["iou_mode"] == "raster" and rep["correct"] == 2
    # pcd0100: GT x ∈ [80, 120], y ∈ [90, 110] holds 41·21 = 861 points; the prediction
    # x ∈ [84, 124] also 861; shared x ∈ [84, 120]: 37·21 = 777 → 777 / (861 + 861 − 777)
    rows = {row["image"]: row for row in csv.DictReader(out.open())}
    assert float(rows["pcd0100"]["top1_iou"]) == pytest.approx(777 / 945)


@pytest.mark.parametrize("conv", ["jacquard", "ggcnn", "le90", "clock-deg"])
def test_angle_convention_gives_the_same_result(gt, preds, tmp_path, conv):
    from graspdata import angles

    doc = json.loads(preds.read_text())
    for e in doc["predictions"]:
        for g in e["grasps"]:
            w, h, a = angles.box_to(conv, g["w"], g["h"], g["theta"])
            g["w"], g["h"], g["theta"] = float(w), float(h), float(a)
    doc["angle_convention"] = conv
    other = write_json(tmp_path / f"{conv}.json", doc)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert run(preds, "--gt", gt, "--per-image", a, "--top-k", "all").exit_code == 0
    r = run(other, "--gt", gt, "--per-image", b, "--top-k", "all")
    assert r.exit_code == 0, r.output
    ra, rb = list(csv.DictReader(a.open())), list(csv.DictReader(b.open()))
    for x, y in zip(ra, rb, strict=True):
        assert x["correct"] == y["correct"]
        if x["top1_iou"]:
            assert float(x["top1_iou"]) == pytest.approx(float(y["top1_iou"]), abs=1e-9)


def test_default_jaw(gt, tmp_path):
    doc = json.loads(json.dumps(PREDS))
    for e in doc["predictions"]:
        for g in e["grasps"]:
            assert g["h"] == g["w"] / 2 or e["image"] == "pcd0101"
            del g["h"]
    p = write_json(tmp_path / "noh.json", doc)
    r = run(p, "--gt", gt)
    assert r.exit_code == 1 and "missing field 'h'" in r.stderr and "--default-jaw" in r.stderr
    assert "entry 0 (image 'pcd0100'), grasp 0" in r.stderr
    # h = w/2 rebuilds pcd0100 and pcd0102 exactly (their h is w/2): same 2 right
    rep = json.loads(run(p, "--gt", gt, "--default-jaw", "0.5", "--json").stdout)
    assert rep["correct"] == 2


def test_image_name_with_folder_and_csv_ground_truth(tmp_path, preds):
    # The CSV writer stores images as images/<id>.png: entries name those files, one of them
    # behind folders of the predicting machine.
    gt_csv = ground_truth(tmp_path, "csv")
    doc = json.loads(preds.read_text())
    doc["predictions"][0]["image"] = "some/folder/pcd0100.png"
    doc["predictions"][2]["image"] = "pcd0102.png"
    p = write_json(tmp_path / "named.json", doc)
    rep = json.loads(run(p, "--gt", gt_csv, "--json").stdout)
    assert (rep["correct"], rep["ground_truth"]["format"]) == (2, "csv")
    # the Cornell image name is not a file of this ground truth
    r = run(preds, "--gt", gt_csv)
    assert r.exit_code == 1 and "entry 2 (image 'pcd0102r.png')" in r.stderr


def test_folder_of_predictions(gt, tmp_path):
    # The same predictions as a CSV dataset (scores kept) and a Cornell folder (no scores:
    # file order ranks; the second-ranked grasps are listed first here, so top-1 changes).
    samples = []
    for e in PREDS["predictions"]:
        sid = e["image"].removesuffix("r.png")
        rows = [(g["x"], g["y"], g["w"], g["h"], g["theta"]) for g in e["grasps"]]
        samples.append(Sample(sid, gs(*rows, score=[g["score"] for g in e["grasps"]])))
    with staged_dir(tmp_path / "pred_csv") as d:
        converters.write(Dataset(samples), d, "csv", WriteOptions(images="none"))
    rep = json.loads(run(tmp_path / "pred_csv", "--gt", gt, "--json").stdout)
    assert rep["correct"] == 2 and rep["predictions"]["grasps"] == 6
    flipped = [Sample(s.id, s.grasps[::-1]) for s in samples]
    with staged_dir(tmp_path / "pred_cornell") as d:
        converters.write(Dataset(flipped), d, "cornell", WriteOptions(images="none"))
    rep = json.loads(run(tmp_path / "pred_cornell", "--gt", gt, "--json").stdout)
    # now top-1: pcd0100 far away (wrong), pcd0101 θ + π (right), pcd0102 right, pcd0104 wrong
    assert rep["correct"] == 2
    per = tmp_path / "per.csv"
    run(tmp_path / "pred_cornell", "--gt", gt, "--per-image", per)
    right = [r["image"] for r in csv.DictReader(per.open()) if r["correct"] == "true"]
    assert right == ["pcd0101", "pcd0102"]


def test_unknown_image_error_and_ignore(gt, tmp_path):
    doc = json.loads(json.dumps(PREDS))
    doc["predictions"].append({"image": "pcd9999", "grasps": [grasp(1, 1, 2, 1, 0)]})
    p = write_json(tmp_path / "unknown.json", doc)
    r = run(p, "--gt", gt)
    assert r.exit_code == 1
    assert "entry 4 (image 'pcd9999')" in r.stderr and "not in the ground truth" in r.stderr
    assert "--ignore-unknown" in r.stderr and r.stdout.strip() == ""
    r = run(p, "--gt", gt, "--ignore-unknown", "--json")
    assert r.exit_code == 0
    assert "warning:" in r.stderr and "pcd9999" in r.stderr
    assert json.loads(r.stdout)["correct"] == 2


BAD = [
    (
        '{"predictions": [\n  {"image": "pcd0100", "grasps": []},\n  {"image": }\n]}',
        ["malformed JSON", "line 3, column 13"],
    ),
    (
        {"predictions": [{"image": "pcd0100", "grasps": [{"x": 1, "w": 2, "h": 1, "theta": 0}]}]},
        ["entry 0 (image 'pcd0100'), grasp 0", "missing field 'y'"],
    ),
    (
        '{"predictions": [{"image": "pcd0100", "grasps": []}, {"image": "pcd0101", "grasps": '
        '[{"x": 1, "y": 2, "w": 2, "h": 1, "theta": 0}, {"x": NaN, "y": 2, "w": 2, "h": 1, '
        '"theta": 0}]}]}',
        ["entry 1 (image 'pcd0101'), grasp 1", "x is nan"],
    ),
    (
        {"predictions": [{"image": "pcd0102", "grasps": [grasp(1, 2, -3, 1, 0)]}]},
        ["entry 0 (image 'pcd0102'), grasp 0", "negative size w = -3"],
    ),
    (
        {"predictions": [{"image": "pcd0102", "grasps": [grasp(1, 2, 3, -1, 0)]}]},
        ["entry 0 (image 'pcd0102'), grasp 0", "negative size h = -1"],
    ),
    (
        {"predictions": [{"image": "x.png", "grasps": []}]},
        ["entry 0 (image 'x.png')", "not in the ground truth"],
    ),
    (
        {
            "predictions": [
                {"image": "pcd0100", "grasps": []},
                {"image": "pcd0101", "grasps": []},
                {"image": "pcd0100r.png", "grasps": []},
            ]
        },
        ["entry 0 (image 'pcd0100') and entry 2 (image 'pcd0100r.png')", "sample 'pcd0100'"],
    ),
    ({"predictions": []}, ["no predictions", "empty"]),
    ([1, 2], ["expected a JSON object"]),
    (
        {"predictions": [], "angle_conventon": "image"},
        ["unknown top-level field 'angle_conventon'"],
    ),
    ({"angle_convention": "radians", "predictions": [{}]}, ["unknown angle_convention 'radians'"]),
    (
        {"predictions": [{"image": "pcd0100", "grasps": [{**grasp(1, 2, 3, 1, 0), "x": "1"}]}]},
        ["entry 0 (image 'pcd0100'), grasp 0", 'x must be a number, got "1"'],
    ),
    (
        {"predictions": [{"image": "pcd0100", "grasps": [{**grasp(1, 2, 3, 1, 0), "scroe": 1}]}]},
        ["entry 0 (image 'pcd0100'), grasp 0", "unknown field 'scroe'"],
    ),
    (
        {
            "predictions": [
                {"image": "pcd0100", "grasps": [grasp(1, 2, 3, 1, 0, 0.5), grasp(1, 2, 3, 1, 0)]}
            ]
        },
        ["entry 0 (image 'pcd0100'), grasp 1", "no score while other grasps"],
    ),
    ({"predictions": [{"grasps": []}]}, ["entry 0", "missing or empty field 'image'"]),
    ({"predictions": [{"image": "pcd0100"}]}, ["entry 0 (image 'pcd0100')", "'grasps'"]),
]


@pytest.mark.parametrize("doc,needles", BAD, ids=[n[0] for _, n in BAD])
def test_bad_input_is_a_clear_error(gt, tmp_path, doc, needles):
    p = write_json(tmp_path / "bad.json", doc)
    r = run(p, "--gt", gt)
    assert r.exit_code == 1, r.output
    err = r.stderr.strip().splitlines()[-1]  # after the progress lines
    assert err.startswith("error: ") and str(p) in err
    for n in needles:
        assert n in err
    assert r.stdout.strip() == ""  # no report


def test_usage_errors(gt, preds, tmp_path):
    assert run(preds, "--gt", gt, "--top-k", "0").exit_code == 2
    assert run(preds, "--gt", gt, "--top-k", "some").exit_code == 2
    assert run(preds, "--gt", gt, "--iou", "1.5").exit_code == 2
    assert run(preds, "--gt", gt, "--iou-mode", "pixels").exit_code == 2
    assert run(preds).exit_code == 2  # --gt is required
    assert run(preds, "--gt", gt, "--per-image", tmp_path).exit_code == 2


def test_help_documents_every_option():
    r = CliRunner().invoke(main, ["score", "--help"])
    assert r.exit_code == 0
    for opt in (
        "--gt",
        "--gt-format",
        "--iou",
        "--angle",
        "--top-k",
        "--iou-mode",
        "--per-image",
        "--json",
        "--default-jaw",
        "--ignore-unknown",
        "--gt-corners",
    ):
        assert opt in r.output
    # the ground truth's default shape depends on the mode, and the help says which
    flat = "".join(r.output.split())  # click wraps lines, at hyphens too
    assert "kept(thecornersasread;defaultwith--iou-modeexact)" in flat
    assert "asGG-CNN'sCornellloaderdoes;defaultwith--iou-moderaster" in flat


# -- the community's evaluation, written from its definition ------------------------------------
# GR-ConvNet's GraspRectangle.iou (utils/dataset_processing/grasp.py), as published: ground truth
# read by its Cornell loader (each corner [round(y), round(x)], Python's round: half to even);
# predictions drawn by Grasp.as_gr from (row, col), angle (counter-clockwise), length, width; the
# angle of a rectangle is that of its p0→p1 (atan2(−drow, dcol), folded into [−π/2, π/2)); more
# than 30° apart → IoU 0; else each polygon's pixels by skimage.draw.polygon (≥ 0.18): the
# lattice points from max(0, min) (truncated) to ceil(max) in rows and columns that its
# point_in_polygon (O'Rourke's crossing count, ray to the right, 1e-12 vertex tolerance) does not
# call outside; IoU = shared / either. Nothing below uses graspdata's kernels or reader.
def _lattice_of(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The polygon's pixels, each as row · 2**20 + col."""
    r0, r1 = int(max(0.0, rows.min())), math.ceil(rows.max())
    c0, c1 = int(max(0.0, cols.min())), math.ceil(cols.max())
    if r1 < r0 or c1 < c0:
        return np.zeros(0, int)
    rr, cc = np.meshgrid(np.arange(r0, r1 + 1), np.arange(c0, c1 + 1), indexing="ij")
    rr, cc = rr.ravel().astype(float), cc.ravel().astype(float)
    vertex = np.zeros(rr.size, bool)
    right = np.zeros(rr.size, int)
    left = np.zeros(rr.size, int)
    x1, y1 = cols[-1] - cc, rows[-1] - rr
    for i in range(len(rows)):
        x0, y0 = cols[i] - cc, rows[i] - rr
        vertex |= (np.abs(x0) < 1e-12) & (np.abs(y0) < 1e-12)
        with np.errstate(divide="ignore", invalid="ignore"):
            at = (x0 * y1 - x1 * y0) / (y1 - y0)
        right += ((y0 > 0) != (y1 > 0)) & (at > 0)
        left += ((y0 < 0) != (y1 < 0)) & (at < 0)
        x1, y1 = x0, y0
    keep = vertex | ((right % 2) != (left % 2)) | (right % 2 == 1)
    return (rr[keep].astype(int) << 20) + cc[keep].astype(int)


def _gr_angle(pts: np.ndarray) -> float:
    drow, dcol = pts[1, 0] - pts[0, 0], pts[1, 1] - pts[0, 1]
    return (math.atan2(-drow, dcol) + math.pi / 2) % math.pi - math.pi / 2


def _angle_ok(a: np.ndarray, b: np.ndarray) -> bool:
    return abs((_gr_angle(a) - _gr_angle(b) + math.pi / 2) % math.pi - math.pi / 2) <= math.pi / 6


def _as_gr(row, col, angle, length, width) -> np.ndarray:
    """(row, col) corners of a predicted grasp, GR-ConvNet's Grasp.as_gr."""
    xo, yo = math.cos(angle), math.sin(angle)
    r1, c1 = row + length / 2 * yo, col - length / 2 * xo
    r2, c2 = row - length / 2 * yo, col + length / 2 * xo
    hw = width / 2
    return np.array(
        [
            [r1 - hw * xo, c1 - hw * yo],
            [r2 - hw * xo, c2 - hw * yo],
            [r2 + hw * xo, c2 + hw * yo],
            [r1 + hw * xo, c1 + hw * yo],
        ]
    )


def _raster_iou(p: np.ndarray, g: np.ndarray) -> float:
    a, b = _lattice_of(p[:, 0], p[:, 1]), _lattice_of(g[:, 0], g[:, 1])
    union = np.union1d(a, b).size
    return np.intersect1d(a, b, assume_unique=True).size / union if union else 0.0


def _exact_iou(p: np.ndarray, g: np.ndarray) -> float:
    import shapely

    pa, pb = (shapely.make_valid(shapely.Polygon(q[:, ::-1])) for q in (p, g))
    inter = shapely.intersection(pa, pb).area
    return inter / (pa.area + pb.area - inter)


def _cornell_quads(path: Path, rounded: bool) -> list[np.ndarray]:
    """(row, col) corners of every rectangle of a Cornell file, read line by line."""
    vals = [[float(v) for v in ln.split()] for ln in path.read_text().splitlines() if ln.strip()]
    out = []
    for k in range(0, len(vals), 4):
        q = np.array([[y, x] for x, y in vals[k : k + 4]])
        out.append(np.array([[round(y), round(x)] for y, x in q], float) if rounded else q)
    return out


def _community_case(tmp: Path, n_img: int = 1000, seed: int = 9):
    """Ground truth written as Cornell files by the project's writer, hand-clicked-like (moved
    corners: whole pixels, 3-decimal fractions, exact halves, a few crossed or dented quads, some
    near the image's top-left edge, negatives beside them), and a predictions JSON (GG-CNN angle
    convention) whose best-scored grasp sits near the thresholds: shifted to an IoU near 0.25
    and, for a third, turned by 28°..32°."""
    rng = np.random.default_rng(seed)
    samples, entries = [], []
    for k in range(n_img):
        n = int(rng.integers(1, 5))
        edge = rng.random() < 0.08
        ctr = (
            rng.uniform(0, 25, (n, 2))
            if edge
            else rng.uniform(60, 420, 2) + rng.normal(0, 20, (n, 2))
        )
        w, h = rng.uniform(15, 45, n), rng.uniform(8, 25, n)
        theta = rng.uniform(0, np.pi, n)
        c = GraspSet.from_params(ctr[:, 0], ctr[:, 1], w, h, theta).corners
        c = c + rng.uniform(-1.5, 1.5, c.shape)
        style = rng.random()
        if style < 0.3:
            c = np.round(c)
        elif style < 0.45:
            c = np.floor(c) + 0.5  # halves: rounding half to even matters
        else:
            c = np.round(c, 3)
        if rng.random() < 0.05:  # one corner pulled far: dented or crossed
            c[rng.integers(n), rng.integers(4)] += rng.uniform(-15, 15, 2)
        labels = np.ones(n, bool)
        if rng.random() < 0.2:
            c = np.concatenate([c, c[:1] + 3.0])
            labels = np.append(labels, False)
        samples.append(Sample(f"pcd{100 + k:04d}", GraspSet.from_corners(c, label=labels)))

        j = int(rng.integers(n))
        g = GraspSet.from_corners(c[j : j + 1])
        a = rng.uniform(0, 2 * np.pi)
        extent = 1 / math.hypot(math.cos(a) / g.w[0], math.sin(a) / g.h[0])
        shift = extent * rng.uniform(0.4, 0.7)
        d = math.radians(rng.uniform(28, 32) if rng.random() < 0.33 else rng.uniform(-12, 12))
        top = [
            g.x[0] + shift * math.cos(a + g.theta[0]),
            g.y[0] + shift * math.sin(a + g.theta[0]),
            g.w[0] * rng.uniform(0.85, 1.15),
            g.h[0] * rng.uniform(0.85, 1.15),
            -(g.theta[0] + d),  # GG-CNN: counter-clockwise on screen
        ]
        rows = [top + [0.9]] + [
            [*rng.uniform(0, 480, 2), 30.0, 15.0, rng.uniform(-1.5, 1.5), rng.uniform(0, 0.8)]
            for _ in range(int(rng.integers(0, 3)))
        ]
        keys = ("x", "y", "w", "h", "theta", "score")
        entries.append(
            {
                "image": samples[-1].id,
                "grasps": [dict(zip(keys, map(float, r), strict=True)) for r in rows],
            }
        )
    dst = tmp / "community_gt"
    with staged_dir(dst) as stage:
        converters.write(Dataset(samples), stage, "cornell", WriteOptions(images="none"))
    preds = write_json(
        tmp / "community.json", {"angle_convention": "ggcnn", "predictions": entries}
    )
    return dst, preds, entries


def _reference(gt: Path, entries: list[dict], raster: bool) -> list[bool]:
    out = []
    for e in entries:
        top = max(e["grasps"], key=lambda g: g["score"])
        p = _as_gr(top["y"], top["x"], top["theta"], top["w"], top["h"])
        quads = _cornell_quads(gt / f"{e['image']}cpos.txt", rounded=raster)
        iou = _raster_iou if raster else _exact_iou
        out.append(any(_angle_ok(p, q) and iou(p, q) > 0.25 for q in quads))
    return out


@pytest.mark.slow
def test_defaults_reproduce_the_community_evaluation(tmp_path):
    gt, preds, entries = _community_case(tmp_path)
    assert len(entries) >= 1000

    def per_image(*opts):
        r = run(preds, "--gt", gt, "--json", *opts)
        assert r.exit_code == 0, r.output
        rep = json.loads(r.stdout)
        assert [row["image"] for row in rep["per_image"]] == [e["image"] for e in entries]
        return rep, [row["correct"] for row in rep["per_image"]]

    refs = {}
    for mode, corners in (("raster", "kept-rounded"), ("exact", "kept")):
        ref = refs[mode] = _reference(gt, entries, raster=mode == "raster")
        assert 0.3 < np.mean(ref) < 0.7  # decisions go both ways
        rep, got = per_image("--iou-mode", mode) if mode == "raster" else per_image()
        assert (rep["iou_mode"], rep["gt_corners"]) == (mode, corners)
        near = sum(abs(row["match_iou"] - 0.25) < 0.02 for row in rep["per_image"])
        assert near >= 100  # many images a hair from the threshold
        wrong = [e["image"] for e, a, b in zip(entries, got, ref, strict=True) if a != b]
        assert wrong == []
    # the case is sensitive: the rectangles of the five parameters decide images the other way
    _, rect = per_image("--iou-mode", "raster", "--gt-corners", "rect")
    assert sum(a != b for a, b in zip(rect, refs["raster"], strict=True)) >= 10
