"""GraspNet-1Billion rectangle labels (``graspnet``): arrays written by hand in the release's
layout, checked against graspnetAPI's own rectangle (``RectGrasp.to_opencv_image``: corners
centre ± axis ± normal, axis = open − centre, normal = (−axis_y, axis_x) scaled to h/2), bad
input (shape, dtype, pickles, rows), detection, writing, and round trips with Cornell and
LabelImg2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import (
    GRASP_ROWS,
    assert_cross_format_round_trips,
    assert_every_command_reads,
    polygon_gap,
    run_cli,
    write_png,
)
from hypothesis import given, settings

from graspdata import converters as C
from graspdata.converters import graspnet
from graspdata.dataset import Dataset, Sample
from graspdata.errors import DataError
from graspdata.schema import GraspSet

CAMERA = Path("scenes/scene_0003/kinect")
ROWS = np.array(
    [
        # cx, cy, open x, open y, height, score, object id
        [100.0, 80.0, 110.0, 80.0, 6.0, 0.9, 12.0],
        [200.0, 150.0, 200.0, 130.0, 8.0, 0.3, 0.0],
        [50.0, 60.0, 44.0, 52.0, 4.0, 0.5, -1.0],
    ],
    dtype=np.float32,
)


def _api_corners(row) -> np.ndarray:
    """graspnetAPI's p1..p4 for one row (its drawing code, written out)."""
    c, o, h = np.array(row[:2], float), np.array(row[2:4], float), float(row[4])
    axis = o - c
    normal = np.array([-axis[1], axis[0]])
    normal = normal / np.linalg.norm(normal) * h / 2
    return np.array([c + normal + axis, c + normal - axis, c - normal - axis, c - normal + axis])


def _dataset(root: Path, rows=ROWS, ann="0000", images=True) -> Path:
    cam = root / CAMERA
    (cam / "rect").mkdir(parents=True, exist_ok=True)
    np.save(cam / "rect" / f"{ann}.npy", rows)
    if images:
        write_png(cam / "rgb" / f"{ann}.png", 256, 192)
        write_png(cam / "depth" / f"{ann}.png", 256, 192, channels=1)
        write_png(cam / "label" / f"{ann}.png", 256, 192, channels=1)
    return cam / "rect" / f"{ann}.npy"


def test_hand_written_array_reads_as_graspnetapi_draws_it(tmp_path):
    _dataset(tmp_path)
    ds = C.read(tmp_path)
    assert ds.format == "graspnet"
    (s,) = ds.samples
    assert s.id == "scenes/scene_0003/kinect/0000"
    cam = tmp_path / CAMERA
    assert (s.image, s.depth, s.mask) == (
        cam / "rgb/0000.png",
        cam / "depth/0000.png",
        cam / "label/0000.png",
    )
    assert s.size == (256, 192)
    g = s.grasps
    for k, row in enumerate(ROWS):
        api = _api_corners(row)
        # our p0..p3 are graspnetAPI's p3, p4, p1, p2: the same rectangle, same winding
        np.testing.assert_allclose(g.corners[k], api[[2, 3, 0, 1]], atol=1e-5)
    np.testing.assert_allclose(g.w, [20, 40, 20])  # twice |open − centre|
    np.testing.assert_allclose(g.h, [6, 8, 4])
    np.testing.assert_allclose(g.theta, [0, np.pi / 2, np.arctan2(-8, -6) % np.pi])
    # p0→p1 points at the open point (the facing is kept)
    np.testing.assert_allclose(g.direction[1], 3 * np.pi / 2)
    np.testing.assert_allclose(g.score, ROWS[:, 5], rtol=1e-6)
    assert list(g.name) == ["12", "0", ""]
    assert ds.skips == []


def test_bad_rows_are_counted_skips_with_their_row(tmp_path):
    rows = np.array(
        [
            [10, 10, 20, 10, 4, 0.5, 1],
            [np.nan, 10, 20, 10, 4, 0.5, 1],
            [10, 10, 10, 10, 4, 0.5, 1],
            [10, 10, 20, 10, 0, 0.5, 1],
            [10, 10, 20, 10, 4, np.inf, 1],
            [10, 10, 20, 10, 4, 0.5, np.nan],
            [1e300, 10, 20, 10, 4, 0.5, 1],
            [10, 10, 20, 10, 4, np.nan, 1],  # no score: kept
        ]
    )
    p = _dataset(tmp_path, rows, images=False)
    samples, skips = graspnet.read_file(p, tmp_path)
    assert len(samples[0].grasps) == 2 and np.isnan(samples[0].grasps.score[1])
    assert [(k.reason, k.count) for k in skips] == [
        ("row 1: NaN or infinite value in cx, cy, ox, oy or height", 1),
        ("row 2: open point = centre (no opening)", 1),
        ("row 3: non-positive height", 1),
        ("row 4: infinite score", 1),
        ("row 5: object id not a finite number", 1),
        ("row 6: value beyond ±1e+15: not a usable coordinate (it would overflow)", 1),
    ]
    assert all(k.file == str(p) for k in skips)


class _Boom:
    def __reduce__(self):
        return (Path.touch, (Path(self.target),))


def _pickled(path: Path, target: Path) -> None:
    """An object .npy whose unpickling would create ``target``."""
    b = _Boom()
    b.target = str(target)
    arr = np.empty(1, dtype=object)
    arr[0] = b
    np.save(path, arr, allow_pickle=True)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: np.save(p, np.zeros((3, 6), np.float32)), r"shape \(3, 6\): expected \(N, 7\)"),
        (lambda p: np.save(p, np.zeros(7, np.float32)), r"shape \(7,\): expected \(N, 7\)"),
        (lambda p: np.save(p, np.zeros((2, 7), np.complex64)), "dtype complex64"),
        (lambda p: np.save(p, np.zeros((2, 7), "U3")), "dtype <U3"),
        (lambda p: p.write_bytes(b"not an array"), "not a NumPy .npy array"),
        (lambda p: p.write_bytes(np.lib.format.magic(1, 0)), "not a NumPy .npy array"),
    ],
)
def test_bad_arrays_are_one_line_errors_naming_the_file(tmp_path, make, message):
    p = tmp_path / "rect" / "0000.npy"
    p.parent.mkdir()
    make(p)
    with pytest.raises(DataError, match=message) as e:
        graspnet.read_file(p)
    assert e.value.file == str(p)
    assert not graspnet.sniff(p)
    code, out = run_cli("stats", p, "--from", "graspnet")
    assert code == 1 and "Traceback" not in out and str(p) in out


def test_truncated_array_is_an_error(tmp_path):
    p = tmp_path / "rect" / "0000.npy"
    p.parent.mkdir()
    np.save(p, np.ones((50, 7)))
    p.write_bytes(p.read_bytes()[:-40])
    with pytest.raises(DataError, match="cut short"):
        graspnet.read_file(p)


def test_pickled_array_is_refused_and_never_unpickled(tmp_path):
    p = tmp_path / "rect" / "0000.npy"
    p.parent.mkdir()
    target = tmp_path / "unpickled"
    _pickled(p, target)
    np.load(p, allow_pickle=True)  # the file does what it says: unpickling creates target
    assert target.exists()
    target.unlink()
    with pytest.raises(DataError, match="pickled .npy"):
        graspnet.read_file(p)
    assert not graspnet.sniff(p)
    code, out = run_cli("convert", p.parent, tmp_path / "out", "--from", "graspnet", "--to", "csv")
    assert code == 1 and "pickled" in out
    assert not target.exists()


def test_missing_images_leave_the_sample_without_them(tmp_path):
    _dataset(tmp_path / "src", images=False)
    (s,) = C.read(tmp_path / "src").samples
    assert s.image is None and s.depth is None and s.mask is None
    code, out = run_cli("convert", tmp_path / "src", tmp_path / "o", "--to", "cornell", "--strict")
    assert code == 1 and "no image file found" in out
    code, out = run_cli("validate", tmp_path / "src")
    assert "[missing-image] no image file found" in out


def test_sniff_and_find(tmp_path):
    p = _dataset(tmp_path, images=False)
    np.save(tmp_path / "other.npy", np.zeros((2, 7)))  # not under rect/: not a label file
    np.save(tmp_path / CAMERA / "camK.npy", np.eye(3))
    assert graspnet.find(tmp_path) == [p]
    assert graspnet.sniff(p) and not graspnet.sniff(tmp_path / CAMERA / "camK.npy")
    assert C.detect(tmp_path) == "graspnet"


def test_writer_layout_and_values(tmp_path):
    png = tmp_path / "src.png"
    write_png(png, 32, 24)
    g = GraspSet.from_params(
        [10, 20], [12, 30], [8, 6], [3, 2], [0.5, 4.0], name=["7", "cup"], score=[0.8, np.nan]
    )
    neg = GraspSet.from_params([5], [5], [4], [2], [0.0], label=[False])
    ds = Dataset([Sample("scenes/scene_0001/realsense/0042", GraspSet.concat([g, neg]), image=png)])
    rep = C.write(ds, tmp_path / "out", "graspnet", C.WriteOptions(images="copy"))
    cam = tmp_path / "out" / "scenes/scene_0001/realsense"
    a = np.load(cam / "rect" / "0042.npy", allow_pickle=False)
    assert a.dtype == np.float64 and a.shape == (2, 7)
    want_open = (
        [10 + 4 * np.cos(0.5), 12 + 4 * np.sin(0.5)],
        [20 + 3 * np.cos(4.0), 30 + 3 * np.sin(4.0)],
    )
    np.testing.assert_allclose(a[:, 2:4], want_open, atol=1e-12)
    np.testing.assert_allclose(a[:, [0, 1, 4, 6]], [[10, 12, 3, 7], [20, 30, 2, -1]])
    assert a[0, 5] == 0.8 and np.isnan(a[1, 5])
    assert (cam / "rgb" / "0042.png").is_file()
    assert [k.count for k in rep.skips] == [1]
    assert any("not integer object ids" in n for n in rep.notes)
    assert any("no score" in n for n in rep.notes)
    back = C.read(tmp_path / "out").samples[0]
    assert back.id == ds.samples[0].id and list(back.grasps.name) == ["7", ""]


@settings(max_examples=25, deadline=None)
@given(GRASP_ROWS)
def test_round_trips_with_cornell_and_labelimg2_keep_polygons(tmp_path_factory, rows):
    assert_cross_format_round_trips(rows, (1280, 720), "graspnet", tmp_path_factory.mktemp("rt"))


def test_cli_converts_a_hand_written_array_to_cornell_and_labelimg2_and_back(tmp_path):
    src = tmp_path / "graspnet"
    _dataset(src)
    want = C.read(src).samples[0]
    for fmt in ("cornell", "labelimg2"):
        code, out = run_cli("convert", src, tmp_path / fmt, "--to", fmt)
        assert code == 0, out
        code, out = run_cli("convert", tmp_path / fmt, tmp_path / f"{fmt}_gn", "--to", "graspnet")
        assert code == 0, out
        (back,) = C.read(tmp_path / f"{fmt}_gn").samples
        assert back.image is not None
        assert polygon_gap(want.grasps.corners, back.grasps.corners) < 1e-6


def test_every_command_reads_it(tmp_path):
    src = tmp_path / "graspnet"
    _dataset(src)
    assert_every_command_reads(src, tmp_path)


def test_real_labelimg2_files_through_graspnet(corpus, tmp_path):
    ds = C.read(corpus / "labelimg2", "labelimg2")
    C.write(ds, tmp_path / "gn", "graspnet", C.WriteOptions(images="none"))
    back = {s.id.rsplit("/", 1)[-1]: s for s in C.read(tmp_path / "gn")}
    for s in ds.samples:
        b = back[s.id.rsplit("/", 1)[-1]].grasps
        # the facing (LabelImg2 angles up to 2π) is kept: same corners in the same order
        np.testing.assert_allclose(b.corners, s.grasps.corners, atol=1e-6)
