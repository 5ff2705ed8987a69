"""graspdata.imageio against OpenCV's own decoder and hand-made files: round trips of every
dtype and channel layout each format holds, RGB order on disk, encoder settings, and one
DataError naming the file (and nothing on stderr) for every file that cannot be read."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

import graspdata
from graspdata.converters.imageinfo import image_size, read_header
from graspdata.errors import DataError
from graspdata.imageio import (
    DEPTH_EXTS,
    IMAGE_EXTS,
    encode_image,
    read_image,
    read_plane,
    read_rgb8,
    write_image,
)

REPO = Path(__file__).resolve().parents[1]


def grey(dtype) -> np.ndarray:
    """A 24×32 grey image using the dtype's range (distinct values, a smooth ramp)."""
    ramp = np.add.outer(np.arange(24), np.arange(32)).astype(np.float64) / 54
    if np.issubdtype(dtype, np.floating):
        return (ramp * 1.5 + 0.25).astype(dtype)
    return np.round(ramp * np.iinfo(dtype).max).astype(dtype)


def colour(dtype, channels: int) -> np.ndarray:
    """Each channel a different image (so a channel swap shows); alpha never 0."""
    g = grey(dtype)
    planes = [g, g[::-1], g[:, ::-1], np.maximum(g[::-1, ::-1], g.max() // 2)][:channels]
    return np.ascontiguousarray(np.dstack(planes))


def cv2_bgr(rgb: np.ndarray) -> np.ndarray:
    """What OpenCV holds for an RGB(A) array: B, G, R(, A)."""
    return rgb[..., [2, 1, 0, 3][: rgb.shape[2]]]


# (extension, array) pairs each format keeps exactly
LOSSLESS = [
    (ext, name, arr)
    for ext, cases in {
        ".png": ["u8", "u16", "rgb8", "rgb16", "rgba8", "rgba16"],
        ".tiff": ["u8", "u16", "f32", "rgb8", "rgb16", "rgba8"],
        ".tif": ["f32"],
        ".bmp": ["u8", "rgb8"],
        ".webp": ["rgb8", "rgba8"],
    }.items()
    for name in cases
    for arr in [
        {
            "u8": lambda: grey(np.uint8),
            "u16": lambda: grey(np.uint16),
            "f32": lambda: grey(np.float32),
            "rgb8": lambda: colour(np.uint8, 3),
            "rgb16": lambda: colour(np.uint16, 3),
            "rgba8": lambda: colour(np.uint8, 4),
            "rgba16": lambda: colour(np.uint16, 4),
        }[name]()
    ]
]


@pytest.mark.parametrize(("ext", "name", "arr"), LOSSLESS, ids=[f"{e}-{n}" for e, n, _ in LOSSLESS])
def test_lossless_round_trip(tmp_path, ext, name, arr):
    path = tmp_path / f"a{ext}"
    write_image(path, arr)
    back = read_image(path)
    assert back.dtype == arr.dtype and back.shape == arr.shape
    np.testing.assert_array_equal(back, arr)
    # and OpenCV, reading the same file, sees B, G, R(, A): the file is in its own order
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(raw, arr if arr.ndim == 2 else cv2_bgr(arr))


def test_float32_depth_plane_round_trip(tmp_path):
    d = grey(np.float32)
    d[3, 4], d[5, 6] = np.nan, 0.0  # holes survive as they are
    write_image(tmp_path / "d.tiff", d)
    back = read_plane(tmp_path / "d.tiff")
    assert back.dtype == np.float32 and back.shape == d.shape
    np.testing.assert_array_equal(back, d)  # NaN == NaN for assert_array_equal


def test_grey_webp_is_stored_as_three_equal_channels_and_read_back_as_a_plane(tmp_path):
    g = grey(np.uint8)
    write_image(tmp_path / "g.webp", g)
    np.testing.assert_array_equal(read_image(tmp_path / "g.webp"), np.dstack([g, g, g]))
    np.testing.assert_array_equal(read_plane(tmp_path / "g.webp", "mask"), g)


@pytest.mark.parametrize("ext", [".jpg", ".jpeg"])
def test_jpeg_round_trip_is_close(tmp_path, ext):
    for arr in (grey(np.uint8), colour(np.uint8, 3)):
        write_image(tmp_path / f"a{ext}", arr)
        back = read_image(tmp_path / f"a{ext}")
        assert back.shape == arr.shape and back.dtype == np.uint8
        # quality 95 on a smooth ramp: a few grey levels at most
        assert np.abs(back.astype(int) - arr).max() <= 8


@pytest.mark.parametrize("ext", IMAGE_EXTS)
def test_pure_red_is_red_in_the_file(tmp_path, ext):
    red = np.zeros((8, 8, 3), np.uint8)
    red[..., 0] = 255
    data = encode_image(red, ext)
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert np.abs(bgr[4, 4].astype(int) - [0, 0, 255]).max() <= 2  # JPEG: near
    # the other way: a file OpenCV wrote as BGR (0, 0, 255) is read as RGB red
    assert cv2.imwrite(str(tmp_path / f"r{ext}"), bgr)
    rgb = read_image(tmp_path / f"r{ext}")
    assert np.abs(rgb[4, 4].astype(int) - [255, 0, 0]).max() <= 2
    np.testing.assert_array_equal(read_rgb8(tmp_path / f"r{ext}"), rgb)


def test_red_rgba_keeps_its_alpha_in_the_file():
    rgba = np.zeros((4, 4, 4), np.uint8)
    rgba[..., 0], rgba[..., 3] = 255, 128
    data = encode_image(rgba, ".png")
    bgra = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(bgra[0, 0], [0, 0, 255, 128])


def test_colour_false_writes_channels_as_given():
    arr = colour(np.uint8, 3)
    data = encode_image(arr, ".png", colour=False)
    np.testing.assert_array_equal(cv2.imdecode(np.frombuffer(data, np.uint8), -1), arr)


def test_png_level_and_jpeg_quality_are_applied():
    arr = colour(np.uint8, 3)
    stored = encode_image(arr, ".png", level=0)
    assert len(stored) > arr.nbytes  # zlib level 0 stores the rows (+ filter bytes) as they are
    assert len(encode_image(arr, ".png", level=9)) < len(stored) / 4  # a smooth ramp packs
    noise = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    small, fine = (encode_image(noise, ".jpg", quality=q) for q in (5, 100))
    assert len(small) < len(fine) / 2
    assert cv2.imdecode(np.frombuffer(stored, np.uint8), -1).shape == arr.shape
    assert cv2.imdecode(np.frombuffer(small, np.uint8), -1).shape == noise.shape
    lossy = encode_image(arr, ".webp", quality=5)
    assert len(lossy) < len(encode_image(arr, ".webp"))  # no quality: lossless (tested above)


def test_tiff_is_uncompressed():
    z = np.zeros((64, 64), np.float32)
    data = encode_image(z, ".tiff")
    assert len(data) >= z.nbytes  # any compression would pack 16 KiB of zeros into far less
    # and the IFD says so: tag 259 (Compression) = 1 (none)
    e = "<" if data[:2] == b"II" else ">"
    (ifd,) = struct.unpack(e + "I", data[4:8])
    (count,) = struct.unpack(e + "H", data[ifd : ifd + 2])
    tags = {}
    for k in range(count):
        tag, typ, _, val = struct.unpack(e + "HHIH", data[ifd + 2 + 12 * k : ifd + 12 + 12 * k])
        tags[tag] = val
    assert tags[259] == 1


@pytest.mark.parametrize(
    ("ext", "arr"),
    [
        (".png", grey(np.float32)),
        (".jpg", grey(np.uint16)),
        (".jpg", colour(np.uint8, 4)),
        (".bmp", colour(np.uint16, 3)),
        (".webp", grey(np.float32)),
    ],
    ids=["float-png", "u16-jpg", "rgba-jpg", "u16-bmp", "float-webp"],
)
def test_what_a_format_cannot_hold_is_refused_not_truncated(tmp_path, ext, arr):
    path = tmp_path / "sub" / f"x{ext}"
    with pytest.raises(DataError) as e:
        write_image(path, arr)
    assert e.value.file == str(path) and ext in e.value.message
    assert not path.parent.exists() or not any(path.parent.iterdir())


def test_write_is_atomic_and_makes_folders(tmp_path):
    path = tmp_path / "a" / "b" / "x.png"
    write_image(path, grey(np.uint8))
    write_image(path, grey(np.uint8)[::-1])  # replaced whole
    np.testing.assert_array_equal(read_image(path), grey(np.uint8)[::-1])
    assert os.listdir(path.parent) == ["x.png"]  # no temporary file left


@pytest.mark.parametrize(
    ("name", "content", "why"),
    [
        ("trunc.png", lambda: encode_image(colour(np.uint8, 3), ".png")[:300], "decoded"),
        ("trunc.tiff", lambda: encode_image(grey(np.float32), ".tiff")[:200], "decoded"),
        ("trunc.bmp", lambda: encode_image(colour(np.uint8, 3), ".bmp")[:500], "decoded"),
        ("text.png", lambda: b"this is not a PNG", "decoded"),
        ("empty.png", lambda: b"", "decoded"),
        ("missing.png", None, "not found"),
    ],
)
def test_unreadable_file_is_one_data_error_naming_it_and_silent(
    tmp_path, capfd, name, content, why
):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content())
    level = cv2.utils.logging.getLogLevel()
    for read in (read_image, read_plane, read_rgb8):
        with pytest.raises(DataError) as e:
            read(path)
        assert e.value.file == str(path) and why in e.value.message
        assert str(e.value).startswith(f"{path}: ") and "\n" not in str(e.value)
    assert capfd.readouterr().err == ""  # OpenCV's log lines (it has some for each) kept off
    assert cv2.utils.logging.getLogLevel() == level  # and its log level restored


def test_a_folder_is_a_data_error_naming_it(tmp_path):
    with pytest.raises(DataError) as e:
        read_image(tmp_path)
    assert e.value.file == str(tmp_path) and "cannot read image file" in e.value.message


def test_no_file_and_no_path():
    with pytest.raises(DataError, match="sample has no depth file"):
        read_plane(None, "depth")


def test_plane_with_different_channels_is_refused(tmp_path):
    write_image(tmp_path / "d.png", colour(np.uint8, 3))
    with pytest.raises(DataError, match="3 different channels") as e:
        read_plane(tmp_path / "d.png")
    assert e.value.file == str(tmp_path / "d.png")


def test_rgb8_converts_grey_16_bit_and_alpha(tmp_path):
    g16 = (grey(np.uint8).astype(np.uint16) * 256).astype(np.uint16)  # k·256 → k in 8 bits
    write_image(tmp_path / "g16.png", g16)
    out = read_rgb8(tmp_path / "g16.png")
    assert out.dtype == np.uint8 and out.shape == (*g16.shape, 3)
    np.testing.assert_array_equal(out, np.dstack([grey(np.uint8)] * 3))
    rgba = colour(np.uint8, 4)
    write_image(tmp_path / "a.png", rgba)
    np.testing.assert_array_equal(read_rgb8(tmp_path / "a.png"), rgba[..., :3])


def _jpeg_with_exif_orientation(arr: np.ndarray, orientation: int) -> bytes:
    """A JPEG with an APP1 Exif segment holding one tag: Orientation (0x0112)."""
    jpg = encode_image(arr, ".jpg")
    tiff = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 1)
    tiff += struct.pack("<HHIHH", 0x0112, 3, 1, orientation, 0) + struct.pack("<I", 0)
    body = b"Exif\x00\x00" + tiff
    return jpg[:2] + b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body + jpg[2:]


@pytest.mark.parametrize("orientation", range(1, 9))
def test_pixels_are_read_as_displayed_under_every_exif_orientation(tmp_path, orientation):
    """OpenCV's imread (IMREAD_COLOR applies the EXIF orientation) is the expectation: the same
    decoder, so the very same pixels, for read_rgb8 and read_image alike; the header size is
    the displayed one (width and height swapped for 5-8)."""
    arr = colour(np.uint8, 3)  # 24×32: a quarter turn makes it 32×24
    path = tmp_path / "turned.jpg"
    path.write_bytes(_jpeg_with_exif_orientation(arr, orientation))
    shown = cv2.imread(str(path), cv2.IMREAD_COLOR)[..., ::-1]
    assert shown.shape == ((32, 24, 3) if orientation >= 5 else (24, 32, 3))
    np.testing.assert_array_equal(read_rgb8(path), shown)
    np.testing.assert_array_equal(read_image(path), shown)
    assert image_size(path) == (shown.shape[1], shown.shape[0])
    assert read_header(path).orientation == orientation


def test_extension_lists():
    assert len(set(IMAGE_EXTS)) == len(IMAGE_EXTS)
    assert all(e == e.lower() and e.startswith(".") for e in IMAGE_EXTS)
    assert set(DEPTH_EXTS) <= set(IMAGE_EXTS) and DEPTH_EXTS[0] == ".tiff"


def test_package_exports_read_image_without_loading_opencv():
    assert graspdata.read_image is read_image
    code = "import sys, graspdata; graspdata.read_image; print('cv2' in sys.modules)"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.stdout.strip() == "False", out.stderr
