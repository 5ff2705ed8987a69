"""Cornell point clouds → depth TIFFs: hand-written PCD files, GG-CNN's hole filling, errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from graspdata.cli import main
from graspdata.converters.pointcloud import cloud_to_depth, find_clouds, inpaint_holes, read_pcd
from graspdata.errors import DataError

HEADER = """# .PCD v.7 - Point Cloud Data file format
FIELDS x y z rgb index
SIZE 4 4 4 4 4
TYPE F F F F U
COUNT 1 1 1 1 1
WIDTH {n}
HEIGHT 1
VIEWPOINT 0 0 0 1 0 0 0
POINTS {n}
DATA ascii
"""


def _pcd(path: Path, points: list[str], n: int | None = None, header: str = HEADER) -> Path:
    path.write_text(header.format(n=len(points) if n is None else n) + "\n".join(points) + "\n")
    return path


# Points in millimetres as Cornell stores them; the last field is the pixel index.
POINTS = [
    "1000 2000 2000 0 0",  # ‖·‖ = 3000 mm → 3.0 m at index 0 = (row 0, col 0)
    "3000 4000 0 0 5",  # 5000 mm → 5.0 m at index 5 = (row 1, col 1) for width 4
    "0 0 1000 0 6",  # index 6 = (row 1, col 2): overwritten by the next line
    "0 0 4000 0 6",  # last point of a pixel wins → 4.0 m
    "0 0 2000 4.8e-39 11",  # index 11 = (row 2, col 3); rgb packed float as Cornell has it
]


def test_values_at_expected_pixels(tmp_path):
    f = _pcd(tmp_path / "pcd0100.txt", POINTS)
    d = cloud_to_depth(f, size=(4, 3), holes="zero")
    expected = np.zeros((3, 4), np.float32)
    expected[0, 0], expected[1, 1], expected[1, 2], expected[2, 3] = 3.0, 5.0, 4.0, 2.0
    assert d.dtype == np.float32
    np.testing.assert_array_equal(d, expected)
    dn = cloud_to_depth(f, size=(4, 3), holes="nan")
    assert np.isnan(dn).sum() == 12 - 4
    np.testing.assert_array_equal(dn[~np.isnan(dn)], d[d != 0])
    mm = cloud_to_depth(f, size=(4, 3), holes="zero", scale=1.0)
    assert mm[1, 1] == 5000.0


def test_cornell_pixel_layout_by_cli(tmp_path):
    # Default 640x480: index 1300 = 2·640 + 20 → (row 2, col 20); 641 → (row 1, col 1).
    _pcd(tmp_path / "pcd0101.txt", ["0 600 800 0 1300", "0 0 700 0 641"])
    r = CliRunner().invoke(main, ["cornell", "depth", str(tmp_path), "--holes", "zero", "-q"])
    assert r.exit_code == 0, r.output
    out = tmp_path / "pcd0101d.tiff"
    data = out.read_bytes()
    d = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert d.dtype == np.float32 and d.shape == (480, 640)
    assert d[2, 20] == pytest.approx(1.0)  # ‖(0, 600, 800)‖ = 1000 mm
    assert d[1, 1] == pytest.approx(0.7)
    assert np.count_nonzero(d) == 2
    assert d.tobytes() in data  # uncompressed: the raw float32 rows are in the file


def _ggcnn_reference(img: np.ndarray) -> np.ndarray:
    """GG-CNN's DepthImage.inpaint as its code reads: pad 1 px (BORDER_DEFAULT), mask the
    zeros, divide by the largest absolute value, cv2.inpaint NS radius 1, crop, multiply
    (float32 arithmetic: GG-CNN ran under NumPy 1, whose float32 / scalar stays float32)."""
    p = cv2.copyMakeBorder(img, 1, 1, 1, 1, cv2.BORDER_DEFAULT)
    mask = (p == 0).astype(np.uint8)
    s = np.float32(np.abs(p).max())
    out = cv2.inpaint(p.astype(np.float32) / s, mask, 1, cv2.INPAINT_NS)
    return out[1:-1, 1:-1] * s


def test_inpaint_matches_ggcnn_procedure_and_fills_flat_regions():
    rng = np.random.default_rng(0)
    img = rng.uniform(0.5, 0.8, (30, 40))
    img[rng.random((30, 40)) < 0.1] = 0
    img[0, :5] = 0  # holes on the border too
    got = inpaint_holes(img)
    assert got.dtype == np.float32 and not (got == 0).any()
    np.testing.assert_allclose(got, _ggcnn_reference(img), rtol=1e-6)
    # Non-hole pixels keep their value (up to float32).
    np.testing.assert_allclose(got[img > 0], img[img > 0], rtol=1e-6)
    # A flat table with holes is filled with the table's value.
    flat = np.full((20, 20), 0.7)
    flat[5:8, 5:9] = 0
    flat[19, 0] = 0
    np.testing.assert_allclose(inpaint_holes(flat), 0.7, rtol=1e-5)


def test_default_is_inpaint(tmp_path):
    f = _pcd(tmp_path / "pcd0102.txt", [f"0 0 700 0 {i}" for i in range(12) if i != 6])
    d = cloud_to_depth(f, size=(4, 3))
    assert d[1, 2] == pytest.approx(0.7, rel=1e-5)


def _error(path: Path) -> DataError:
    with pytest.raises(DataError) as e:
        cloud_to_depth(path, size=(4, 3))
    return e.value


def test_malformed_header_is_an_error_with_line(tmp_path):
    bad = HEADER.replace("FIELDS x y z rgb index", "FIELDS x y z rgb")
    e = _error(_pcd(tmp_path / "pcd0001.txt", ["0 0 1 0"], header=bad))
    assert "FIELDS lacks index" in e.message and e.line == 2
    assert e.file.endswith("pcd0001.txt")
    e = _error(_pcd(tmp_path / "pcd0002.txt", POINTS, header="hello world\n" + HEADER))
    assert "unexpected line" in e.message and e.line == 1
    e = _error(_pcd(tmp_path / "pcd0003.txt", POINTS, header=HEADER.replace("ascii", "binary")))
    assert "ASCII" in e.message and e.line == 10
    e = _error(_pcd(tmp_path / "pcd0004.txt", POINTS, header=HEADER.replace("DATA ascii\n", "")))
    assert "no DATA" in e.message


def test_short_and_bad_data_are_errors_with_line(tmp_path):
    # 10 header lines; points start on line 11.
    e = _error(_pcd(tmp_path / "pcd0005.txt", POINTS[:3], n=5))
    assert "short data" in e.message and e.line == 14
    e = _error(_pcd(tmp_path / "pcd0006.txt", POINTS, n=4))
    assert "more point lines" in e.message and e.line == 15
    e = _error(_pcd(tmp_path / "pcd0007.txt", [POINTS[0], "1 2 x 0 3", POINTS[1]]))
    assert "not a number" in e.message and e.line == 12
    e = _error(_pcd(tmp_path / "pcd0008.txt", [POINTS[0], "1 2 3 0"]))
    assert "4 values" in e.message and e.line == 12
    e = _error(_pcd(tmp_path / "pcd0009.txt", [POINTS[0], "1 2 3 0 12"]))  # 12 ≥ 4·3
    assert "not a pixel" in e.message and e.line == 12


def test_cli_error_names_file_and_line_and_writes_nothing(tmp_path):
    _pcd(tmp_path / "pcd0010.txt", POINTS[:2], n=3)
    r = CliRunner().invoke(main, ["cornell", "depth", str(tmp_path), "--size", "4x3", "-q"])
    assert r.exit_code == 1
    assert "pcd0010.txt:13" in r.output and "short data" in r.output
    assert not list(tmp_path.glob("*.tiff"))


def test_cli_out_folder_overwrite_and_file_selection(tmp_path):
    src = tmp_path / "src"
    (src / "01").mkdir(parents=True)
    _pcd(src / "01" / "pcd0100.txt", POINTS)
    (src / "01" / "pcd0100cpos.txt").write_text("1 2\n3 4\n5 6\n7 8\n")
    assert find_clouds(src) == [src / "01" / "pcd0100.txt"]
    run = CliRunner().invoke
    args = ["cornell", "depth", str(src), "--size", "4x3", "--out", str(tmp_path / "o"), "-q"]
    assert run(main, args).exit_code == 0
    assert (tmp_path / "o" / "01" / "pcd0100d.tiff").is_file()
    assert not list(src.rglob("*.tiff"))  # the input folder is untouched
    r = run(main, args)
    assert r.exit_code == 2 and "--overwrite" in r.output
    assert run(main, [*args, "--overwrite"]).exit_code == 0


def test_read_pcd_fields(tmp_path):
    c = read_pcd(_pcd(tmp_path / "pcd0200.txt", POINTS))
    assert c.fields == ("x", "y", "z", "rgb", "index")
    assert c.data.shape == (5, 5) and c.first_line == 11
    np.testing.assert_array_equal(c.column("index"), [0, 5, 6, 6, 11])
