"""Hand-made hostile inputs for the arrays, JSON files and CSV files graspdata reads (issue 22,
items 1 and 2): each is one `error:` line naming the file, the documented exit code, no
traceback, nothing written and nothing allocated beyond what the file really holds."""

from __future__ import annotations

import io
import json
import time
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import run, with_depth
from test_reliability import one_error

from graspdata import limits, npyfile, predictions
from graspdata.converters.base import parse_json
from graspdata.converters.split_assign import read_split_csv
from graspdata.errors import DataError, UsageError
from graspdata.maps import peaks
from graspdata.pose import NOT_FINITE, Intrinsics, grasp_poses, read_extrinsics, read_intrinsics
from graspdata.schema import GraspSet
from graspdata.train.splits import object_ids

TERABYTE_SHAPE = (10**12 // 56, 7)  # float64 rows: about 1 TB declared


def npy_header(shape, dtype="<f8") -> bytes:
    """The bytes of a ``.npy`` header declaring ``shape`` of ``dtype``, without data."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": dtype, "fortran_order": False, "shape": shape}
    )
    return buf.getvalue()


def nothing_written(out: Path) -> bool:
    return not out.exists() or not any(out.iterdir())


# -- .npy: GraspNet rectangle labels --------------------------------------------------------------
def graspnet_file(root: Path, data: bytes) -> Path:
    p = root / "scene_0000" / "kinect" / "rect" / "0000.npy"
    p.parent.mkdir(parents=True)
    p.write_bytes(data)
    return p


@pytest.mark.parametrize(
    "make, expect",
    [
        (lambda: npy_header(TERABYTE_SHAPE) + bytes(56), "lying about its size"),
        (lambda: npy_header((10, 7)) + bytes(8 * 70 - 1), "cut short"),
        (lambda: npy_header((10, 7), "|O") + bytes(80), "pickled"),
        (lambda: b"\x93NUMPY\x01\x00" + b"\xff\xff" + b"{", "not a NumPy .npy array"),
        (lambda: npy_header((-1, 7)) + bytes(56), "negative dimension"),
    ],
    ids=["terabyte-shape", "one-byte-short", "object-dtype", "header-cut", "negative"],
)
def test_npy_that_lies_is_one_line_and_nothing_written(tmp_path, make, expect):
    f = graspnet_file(tmp_path / "src", make())
    out = tmp_path / "out"
    r = run("convert", tmp_path / "src", out, "--from", "graspnet", "--to", "csv")
    line = one_error(r, 1)
    assert str(f) in line and expect in line, line
    assert nothing_written(out)


def test_npy_header_declaring_a_terabyte_allocates_nothing(tmp_path):
    p = tmp_path / "big.npy"
    p.write_bytes(npy_header(TERABYTE_SHAPE) + bytes(1000))
    tracemalloc.start()
    try:
        with pytest.raises(DataError, match="declares shape"):
            npyfile.load_npy(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20, peak  # far below the terabyte, and below the 1 KB file's own data


def test_npy_reader_gives_the_array_np_save_wrote(tmp_path):
    a = np.arange(21, dtype=np.float32).reshape(3, 7)
    for arr in (a, np.asfortranarray(a), a[:0]):
        np.save(tmp_path / "a.npy", arr)
        got = npyfile.load_npy(tmp_path / "a.npy")
        np.testing.assert_array_equal(got, arr)
        assert got.dtype == arr.dtype


# -- .npz: output maps --------------------------------------------------------------------------
def gt_folder(root: Path) -> Path:
    """A one-sample CSV ground truth whose sample is 'a'."""
    root.mkdir(parents=True)
    (root / "grasps.csv").write_text("sample,x,y,w,h,theta\na,30,30,20,10,0\n")
    return root


def npz_bytes(members: dict[str, bytes], method=zipfile.ZIP_STORED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", method) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def real_npz(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


Q = np.zeros((60, 60))
Q[30, 30] = 1.0
GOOD_NPZ = real_npz(quality=Q, angle=np.zeros_like(Q))


@pytest.mark.parametrize(
    "data, expect",
    [
        (
            npz_bytes({"quality.npy": npy_header((100_000, 100_000)) + bytes(64)}),
            "member 'quality': cut short or lying about its size",
        ),
        (
            npz_bytes({"quality.npy": npy_header((0, 10**30))}),
            "member 'quality': no array can have the declared shape",
        ),
        (GOOD_NPZ[: len(GOOD_NPZ) // 2], "not a readable .npz file"),
        (GOOD_NPZ[:-30], "not a readable .npz file"),
        (real_npz(quality=Q, angle=Q, scale=np.array([1.0, 2.0])), "'scale' must be one number"),
        (real_npz(quality=Q, angle=Q, scale=np.array(np.inf)), "scale must be a finite number"),
        (real_npz(quality=Q, angle=Q, origin=np.array([0, 1e300])), "huge value"),
        (real_npz(quality=Q.astype(str), angle=Q), "'quality' has dtype <U"),
        (real_npz(quality=np.zeros((0, 0)), angle=np.zeros((0, 0))), "not empty"),
    ],
    ids=[
        "lying-member",
        "zero-by-huge",
        "truncated-half",
        "truncated-directory",
        "scale-not-scalar",
        "scale-infinite",
        "origin-huge",
        "string-map",
        "empty-map",
    ],
)
def test_hostile_npz_is_one_line_naming_the_file(tmp_path, data, expect):
    gt = gt_folder(tmp_path / "gt")
    maps = tmp_path / "maps"
    maps.mkdir()
    (maps / "a.npz").write_bytes(data)
    r = run("score", maps, "--gt", gt, "--pred-format", "maps")
    line = one_error(r, 1)
    assert "a.npz" in line and expect in line, line


def test_npz_member_over_the_limit_is_refused_before_reading(tmp_path, monkeypatch):
    # A deflated member of zeros: tiny on disk, 2 MB inflated; the limit (lowered to 1 MB
    # here, 1 GiB by default) is checked against the member's header before reading it.
    p = tmp_path / "bomb.npz"
    big = np.zeros((512, 512), np.float64)
    p.write_bytes(npz_bytes({"quality.npy": _npy_bytes(big)}, zipfile.ZIP_DEFLATED))
    assert p.stat().st_size < 20_000
    monkeypatch.setattr(limits, "MAX_ARRAY_BYTES", 1 << 20)
    with pytest.raises(DataError, match="too large"):
        npyfile.load_npz(p)
    monkeypatch.setattr(limits, "MAX_ARRAY_BYTES", 4 << 20)
    np.testing.assert_array_equal(npyfile.load_npz(p)["quality"], big)


def test_npz_member_declaring_80_gb_allocates_nothing(tmp_path):
    p = tmp_path / "lie.npz"
    p.write_bytes(npz_bytes({"quality.npy": npy_header((100_000, 100_000)) + bytes(64)}))
    tracemalloc.start()
    try:
        with pytest.raises(DataError, match="declares shape"):
            npyfile.load_npz(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20, peak


def _npy_bytes(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


# -- peak finding on plateaus -------------------------------------------------------------------
def test_plateau_map_peaks_are_fast_whatever_top_k():
    q = np.full((1000, 1000), 0.5)
    q[0, 0] = 0.0  # not constant: every other pixel is a candidate peak
    start = time.perf_counter()
    pk = peaks(q, 20, 0.2, None)
    took = time.perf_counter() - start
    # the old greedy loop compared each of ~920,000 candidates with every kept peak: hours
    assert took < 10, took
    # by hand: candidates span rows and columns 20..979; row-major thinning keeps every 20th
    assert len(pk) == 48 * 48
    assert pk[:3].tolist() == [[20, 20], [20, 40], [20, 60]]


def test_peaks_without_candidates_or_with_a_huge_spacing_are_empty_not_errors():
    q = np.random.default_rng(0).random((30, 40))  # all below 1.0
    assert peaks(q, 20, 1.0, None).shape == (0, 2)
    # a window wider than the map is the whole map (no (2·10⁹+1)² kernel is made), and no
    # pixel lies 10⁹ from every edge
    tracemalloc.start()
    try:
        assert peaks(q, 10**9, 0.0, None).shape == (0, 2)
        assert tracemalloc.get_traced_memory()[1] < 1 << 20
    finally:
        tracemalloc.stop()


# -- JSON inputs ----------------------------------------------------------------------------------
GRASP = '{"x": 1, "y": 2, "w": 3, "h": 4, "theta": 0}'


def preds_text(x: str) -> str:
    return (
        '{"predictions": [{"image": "a", "grasps": ['
        + GRASP.replace('"x": 1', '"x": ' + x)
        + "]}]}"
    )


@pytest.mark.parametrize(
    "text, expect",
    [
        (preds_text("9223372036854775808"), "integer 9223372036854775808 is beyond the 64-bit"),
        (preds_text("-9223372036854775809"), "beyond the 64-bit range"),
        (preds_text("1e400"), "number 1e400 is beyond the floating-point range"),
        (preds_text("1." + "0" * 3000), "a number of 3002 characters"),
        (preds_text("1e300"), "x is 1e+300 (must be a finite number within ±1e+15)"),
        (preds_text("Infinity"), "x is inf"),
        ('{"predictions": ' + "[" * 100 + "]" * 100 + "}", "nested too deeply (more than 64"),
    ],
    ids=[
        "int64-plus-one",
        "int64-minus-one",
        "float-overflow",
        "3000-digits",
        "huge",
        "inf",
        "deep",
    ],
)
def test_predictions_json_numbers_and_nesting(tmp_path, text, expect):
    p = tmp_path / "preds.json"
    p.write_text(text)
    r = run("score", p, "--gt", gt_folder(tmp_path / "gt"))
    line = one_error(r, 1)
    assert "preds.json" in line and expect in line, line


def test_json_nesting_error_names_the_line_and_ignores_brackets_in_strings():
    deep = '{"a": "[[[[",\n "b":\n' + "[" * 65 + "]" * 65 + "}"
    with pytest.raises(DataError, match=r"f.json:3: JSON nested too deeply"):
        parse_json(deep, "f.json")
    ok = json.dumps({"s": "[" * 500 + '\\"' + "{" * 500, "t": [[[1]]]})
    assert parse_json(ok, "f.json")["t"] == [[[1]]]
    assert parse_json("[" * 64 + "]" * 64, "f.json") is not None  # the limit itself is allowed
    # int64's own bounds and long but ordinary floats are read as Python reads them
    edge = "[9223372036854775807, -9223372036854775808, 0.12345678901234567890123, 1e-300]"
    assert parse_json(edge, "f.json") == json.loads(edge)


@pytest.mark.parametrize(
    "doc, expect",
    [
        ('{"fx": 0, "fy": 1, "cx": 1, "cy": 1}', "fx must be a positive number"),
        ('{"fx": 1, "fy": -2, "cx": 1, "cy": 1}', "fy must be a positive number"),
        ('{"fx": Infinity, "fy": 1, "cx": 1, "cy": 1}', "fx must be a positive number"),
        ('{"fx": NaN, "fy": 1, "cx": 1, "cy": 1}', "fx must be a positive number"),
        ('{"fx": 1, "fy": 1, "cx": -Infinity, "cy": 1}', "cx and cy must be finite"),
        ('{"fx": 1e999, "fy": 1, "cx": 1, "cy": 1}', "beyond the floating-point range"),
        ('{"fx": 1, "fy": 1, "cx": 1, "cy": ' + "7" * 5000 + "}", "a number of 5000 characters"),
        ('{"fx": 1, "fy": 1, "cx": 1, "cy": 1, "width": 1e20, "height": 5}', "whole numbers"),
        ('{"fx": 1, "fy": 1, "cx": 1, "cy": 1, "width": Infinity, "height": 5}', "whole numbers"),
        ('{"fx": 1, "fy": 1, "cx": 1, "cy": 1, "width": 640.5, "height": 480}', "whole numbers"),
        ('{"fx": "600", "fy": 1, "cx": 1, "cy": 1}', 'fx must be a number, got "600"'),
        ("[" * 70 + "]" * 70, "nested too deeply"),
        (
            '{"fx": 1, "fy": 1, "cx": 1, "cy": 1, "depth": "' + "z" * 10**6 + '"}',
            "one of z, range$",
        ),
        ('{"fx": 1, "fy": 1, "cx": 1, "cy": 1, "depth": ["z"]}', "depth must be one of z, range"),
    ],
)
def test_hostile_intrinsics_are_one_data_error_naming_the_file(tmp_path, doc, expect):
    f = tmp_path / "K.json"
    f.write_text(doc)
    with pytest.raises(DataError, match=expect) as e:
        read_intrinsics(f)
    assert str(e.value).startswith(f"{f}:") and "\n" not in str(e.value)


def rot_z(a: float) -> list[list[float]]:
    c, s = np.cos(a), np.sin(a)
    return [[c, -s, 0, 0.5], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]


@pytest.mark.parametrize(
    "rows, expect",
    [
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1, 0], [0, 0, 0, 1]], "not a rotation"),  # det −1
        ([[1.001, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "not a rotation"),
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0.01, 1]], "last row"),
        ([[1, 0, 0, 1e300], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "finite numbers of at most"),
        ([[1, 0, 0, "0"], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "4 rows of 4 numbers"),
        ([[1, 0, 0, True], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "4 rows of 4 numbers"),
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], "4 rows of 4 numbers"),
    ],
    ids=["reflection", "scaled", "projective", "huge-translation", "string", "bool", "3x4"],
)
def test_extrinsics_must_be_a_rigid_transform(tmp_path, rows, expect):
    f = tmp_path / "T.json"
    f.write_text(json.dumps({"camera_to_base": rows}))
    with pytest.raises(DataError, match=expect) as e:
        read_extrinsics(f)
    assert str(e.value).startswith(f"{f}:")


def test_extrinsics_within_the_tolerance_are_read(tmp_path):
    f = tmp_path / "T.json"
    rows = np.array(rot_z(0.3))
    rows[:3, :3] += 2e-5  # a calibration printed to 5 decimals
    f.write_text(json.dumps({"camera_to_base": rows.tolist()}))
    np.testing.assert_array_equal(read_extrinsics(f), rows)


def test_a_pose_from_extreme_intrinsics_is_refused_never_written_as_infinity():
    g = GraspSet.from_params([40.0, 10.0], [30.0, 20.0], [20.0, 20.0], [10.0, 10.0], [0.3, 0.0])
    depth = np.full((48, 64), 0.7)
    K = Intrinsics(fx=1e-320, fy=1e-320, cx=0.0, cy=0.0)  # positive, finite: X = x·Z/fx = inf
    p = grasp_poses(g, depth, K)
    assert p.reason.tolist() == [NOT_FINITE, NOT_FINITE]
    assert p.to_json(0) is None and p.to_json(1) is None
    text = predictions.dumps(predictions.to_json({"a": g}, {"a": p}))
    assert "Infinity" not in text and "NaN" not in text
    doc = json.loads(text)
    assert doc["meta"]["pose"]["without_pose"] == {NOT_FINITE: 2}
    # an ordinary camera on the same grasps: both poses valid (the check does not over-reach)
    assert grasp_poses(g, depth, Intrinsics(500.0, 500.0, 32.0, 24.0)).valid.all()


@pytest.fixture(scope="module")
def untrained(tmp_path_factory) -> Path:
    """A graspdata checkpoint of an untrained ResNet18 at 64 px (made in well under a second:
    its predictions are arbitrary, which is all a test of the pose output needs)."""
    import torch

    from graspdata.train.checkpoint import CKPT_FORMAT
    from graspdata.train.model import GRCenterNet, ModelConfig

    torch.manual_seed(0)
    cfg = ModelConfig("resnet18", "none", "conv", "theta")
    state = GRCenterNet(cfg).state_dict()
    path = tmp_path_factory.mktemp("ckpt") / "c.pt"
    ck = {"format": CKPT_FORMAT, "model_config": cfg.to_dict(), "state_dict": state}
    torch.save({**ck, "input_size": 64}, path)
    return path


def test_predict_with_extreme_intrinsics_writes_no_infinity(untrained, sample_data, tmp_path):
    data = with_depth(sample_data, tmp_path / "data")
    K = tmp_path / "K.json"
    K.write_text(json.dumps({"fx": 1e-320, "fy": 1e-320, "cx": 0, "cy": 0}))
    out = tmp_path / "p.json"
    args = ("--top-k", "2", "--threshold", "0", "--threads", "1")
    r = run("predict", untrained, data, "--out", out, "--intrinsics", K, *args)
    assert r.exit_code == 0, r.output
    assert "24 without: pose not finite" in r.output, r.output
    text = out.read_text()
    assert "Infinity" not in text and "NaN" not in text
    doc = json.loads(text)
    assert doc["meta"]["pose"]["without_pose"] == {NOT_FINITE: 24}
    assert all(g["pose"] is None for e in doc["predictions"] for g in e["grasps"])


@pytest.mark.parametrize(
    "K",
    [
        {"fx": 0, "fy": 1, "cx": 1, "cy": 1},
        {"fx": 1, "fy": 1, "cx": 1, "cy": 1, "width": 1e20, "height": 1},
    ],
    ids=["zero-focal", "huge-size"],
)
def test_predict_with_bad_intrinsics_is_one_line_and_writes_nothing(
    untrained, sample_data, tmp_path, K
):
    data = with_depth(sample_data, tmp_path / "data")
    f = tmp_path / "K.json"
    f.write_text(json.dumps(K))
    out = tmp_path / "p.json"
    line = one_error(run("predict", untrained, data, "--out", out, "--intrinsics", f), 1)
    assert str(f) in line
    assert not out.exists()


def test_predictions_with_a_nan_are_refused_not_written(tmp_path):
    g = GraspSet.from_params([np.nan], [1.0], [2.0], [1.0], [0.0])
    with pytest.raises(DataError, match="NaN or infinite value: nothing written"):
        predictions.write(tmp_path / "p.json", {"a": g})
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize(
    "data, expect",
    [
        (b"[" * 100 + b"]" * 100, "nested too deeply (more than 64"),
        (b'{"transform": 9223372036854775808}', "beyond the 64-bit range"),
    ],
    ids=["deep", "int64"],
)
def test_pipeline_json_numbers_and_nesting_are_usage_errors(tmp_path, sample_data, data, expect):
    p = tmp_path / "pipe.json"
    p.write_bytes(data)
    out = tmp_path / "out"
    r = run("augment", sample_data / "cornell", out, "--pipeline", p)
    line = one_error(r, 2)
    assert "pipe.json" in line and expect in line, line
    assert not out.exists()


# -- checkpoints --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "fields, expect",
    [
        ({"input_size": 2**70}, "input size is not a multiple of 32 at most 2048"),
        ({"input_size": -(10**30)}, "input size is not a multiple of 32 at most 2048"),
        ({"model_config": {"head_channels": 10**30}}, "'head_channels' must be an integer"),
        ({"model_config": {"head_channels": 0}}, "'head_channels' must be an integer"),
        ({"model_config": {"head_channels": True}}, "'head_channels' must be an integer"),
        ({"model_config": {"backbone": "x" * 1_000_000}}, "'backbone' must be a short name"),
        ({"model_config": {"decoder": 7}}, "'decoder' must be a short name"),
    ],
    ids=["huge-size", "negative-size", "huge-channels", "zero-channels", "bool", "long", "int"],
)
def test_checkpoint_config_values_are_bounded(tmp_path, sample_data, fields, expect):
    import torch

    from graspdata.train.checkpoint import CKPT_FORMAT

    ck = {"format": CKPT_FORMAT, "model_config": {}, "state_dict": {}, "input_size": 64}
    ck.update(fields)
    torch.save(ck, tmp_path / "c.pt")
    out = tmp_path / "p.json"
    r = run("predict", tmp_path / "c.pt", sample_data / "cornell" / "pcd0000r.png", "--out", out)
    line = one_error(r, 1)
    assert "c.pt" in line and expect in line and len(line) < 300, line
    assert not out.exists()


# -- CSV mapping files (--splits, --objects) ----------------------------------------------------
@pytest.mark.parametrize(
    "text, expect",
    [
        ("sample,split\na,train\nb," + "x" * 200_000 + "\n", ":3: not a readable CSV record"),
        ('sample,split\na,"' + "x\n" * 70_000 + '"\n', ":2: not a readable CSV record"),
        ("", ":1: needs a header with columns sample,split"),
        ("sample,fold\na,1\n", ":1: needs a header with columns sample,split"),
        ("sample,split\na,train\nb\n", ":3: 1 field; the header has 2"),
        ("sample,split\na,train,x\n", ":2: 3 fields; the header has 2"),
        ("sample,split\na,\n", ":2: empty split"),
        ("sample,split\na,train\na,val\n", ":3: sample 'a' given twice"),
    ],
    ids=["huge-field", "huge-quoted", "empty", "no-column", "short", "long", "blank", "twice"],
)
def test_split_csv_faults_name_file_and_line(tmp_path, text, expect):
    f = tmp_path / "splits.csv"
    f.write_text(text)
    src = gt_folder(tmp_path / "src")
    out = tmp_path / "out"
    r = run("convert", src, out, "--to", "yolo-obb", "--images", "none", "--splits", f)
    line = one_error(r, 1)
    assert f"{f}{expect}" in line, line
    assert nothing_written(out)


def test_split_csv_reads_what_it_should(tmp_path):
    f = tmp_path / "s.csv"
    f.write_text('\ufeffsample,split\na,train\n"b,c",val\na,train\n')
    assert read_split_csv(f) == {"a": "train", "b,c": "val"}
    with pytest.raises(UsageError, match="no such file"):
        read_split_csv(tmp_path / "missing.csv")


def test_objects_csv_with_a_huge_field_is_one_data_error(tmp_path):
    from graspdata.dataset import Sample

    f = tmp_path / "objects.csv"
    f.write_text("sample,object\na," + "m" * 200_000 + "\n")
    with pytest.raises(DataError, match="objects.csv:2: not a readable CSV record"):
        object_ids([Sample("a", GraspSet.empty())], f)
