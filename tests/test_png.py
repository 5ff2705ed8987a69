"""The fast PNG encoder (graspdata.png): lossless by two independent decoders (OpenCV's
libpng, Pillow's own), the Average filter against the PNG specification's per-byte formula,
valid chunk CRCs, and the fall-back to OpenCV where isal is missing."""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from graspdata import imageio, png

Image = pytest.importorskip("PIL.Image", reason="Pillow comes with the dev extra (matplotlib)")
pytestmark = pytest.mark.skipif(not png.available(), reason="isal has no wheel for this platform")

SHAPES = [(1, 1), (1, 9), (9, 1), (37, 53), (4, 5, 1), (6, 7, 3), (5, 3, 4), (1, 1, 3)]


def _array(shape, dtype, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, np.iinfo(dtype).max, size=shape, endpoint=True).astype(dtype)


def _cv2_decoded(data: bytes) -> np.ndarray:
    """OpenCV's decode, back in the encoder's channel order (RGB(A)), grey as H×W."""
    d = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if d.ndim == 3:
        d = d[..., [2, 1, 0]] if d.shape[2] == 3 else d[..., [2, 1, 0, 3]]
    return d


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: "x".join(map(str, s)))
def test_lossless_by_opencv(shape, dtype):
    a = _array(shape, dtype)
    d = _cv2_decoded(png.encode(a))
    assert d.dtype == dtype
    np.testing.assert_array_equal(d.reshape(a.shape), a)


@pytest.mark.parametrize(
    "shape,dtype,mode",
    [((8, 5), np.uint8, "L"), ((8, 5, 3), np.uint8, "RGB"), ((8, 5, 4), np.uint8, "RGBA")],
)
def test_lossless_by_pillow_with_its_mode(shape, dtype, mode):
    a = _array(shape, dtype, seed=1)
    im = Image.open(io.BytesIO(png.encode(a)))
    im.load()  # Pillow checks every chunk's CRC and the zlib stream's Adler-32 here
    assert im.mode == mode and im.size == (shape[1], shape[0])
    np.testing.assert_array_equal(np.asarray(im), a)


def test_sixteen_bit_grey_by_pillow():
    a = _array((6, 9), np.uint16, seed=2)
    im = Image.open(io.BytesIO(png.encode(a)))
    assert im.mode.startswith("I")  # 16-bit grey
    np.testing.assert_array_equal(np.asarray(im).astype(np.uint16), a)


def _chunks(data: bytes):
    assert data[:8] == png.SIGNATURE
    i = 8
    while i < len(data):
        (n,) = struct.unpack(">I", data[i : i + 4])
        kind, body = data[i + 4 : i + 8], data[i + 8 : i + 8 + n]
        (crc,) = struct.unpack(">I", data[i + 8 + n : i + 12 + n])
        yield kind, body, crc
        i += 12 + n


def _average_reference(rows: np.ndarray, bpp: int) -> bytes:
    """The PNG specification's Average filter, byte by byte: Raw(x) − floor((Raw(x−bpp) +
    Prior(x)) / 2) mod 256, 0 for a missing neighbour; each row led by filter type 3."""
    out = bytearray()
    h, n = rows.shape
    for y in range(h):
        out.append(3)
        for x in range(n):
            left = int(rows[y, x - bpp]) if x >= bpp else 0
            up = int(rows[y - 1, x]) if y > 0 else 0
            out.append((int(rows[y, x]) - (left + up) // 2) % 256)
    return bytes(out)


@pytest.mark.parametrize(
    "shape,dtype", [((7, 6, 3), np.uint8), ((5, 4), np.uint16), ((3, 3, 4), np.uint8)]
)
def test_filtered_rows_and_header_follow_the_specification(shape, dtype):
    a = _array(shape, dtype, seed=3)
    chunks = list(_chunks(png.encode(a)))
    assert [k for k, _, _ in chunks] == [b"IHDR", b"IDAT", b"IEND"]
    for kind, body, crc in chunks:
        assert crc == zlib.crc32(kind + body)
    w, h, depth, colour, comp, filt, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    ch = a.shape[2] if a.ndim == 3 else 1
    assert (w, h, depth) == (shape[1], shape[0], 8 * a.dtype.itemsize)
    assert colour == {1: 0, 3: 2, 4: 6}[ch] and (comp, filt, interlace) == (0, 0, 0)
    big_endian = a.astype(">u2") if dtype == np.uint16 else a
    rows = np.frombuffer(big_endian.tobytes(), np.uint8).reshape(h, -1)
    assert zlib.decompress(chunks[1][1]) == _average_reference(rows, ch * a.dtype.itemsize)


def test_views_are_encoded_as_their_values():
    base = _array((20, 30, 3), np.uint8, seed=4)
    for view in (base[::2, 5:], base[:, ::-1], base.transpose(1, 0, 2)):
        np.testing.assert_array_equal(_cv2_decoded(png.encode(view)), view)


def test_real_photos_round_trip_and_are_compressed(corpus):
    photos = sorted(Path(corpus, "cornell-release", "01").glob("pcd*r.png"))[:3]
    assert photos, "the corpus' Cornell release folder has its photos"
    for p in photos:
        rgb = imageio.read_image(p)
        data = png.encode(rgb)
        np.testing.assert_array_equal(_cv2_decoded(data), rgb)
        assert len(data) < 0.7 * rgb.nbytes  # a photo packs: not stored


@pytest.mark.parametrize(
    "arr,level",
    [
        (np.zeros((4, 4), np.float32), 1),
        (np.zeros((4, 4, 2), np.uint8), 1),
        (np.zeros((0, 4), np.uint8), 1),
        (np.zeros((4, 4), np.uint8), 0),
        (np.zeros((4, 4), np.uint8), 4),
    ],
    ids=["float", "two-channel", "empty", "level-0", "level-4"],
)
def test_what_it_refuses(arr, level):
    with pytest.raises(ValueError):
        png.encode(arr, level)


def test_encode_image_uses_it_for_levels_1_to_3_only():
    a = _array((16, 16, 3), np.uint8, seed=5)
    for level in (None, 1, 2, 3):
        assert imageio.encode_image(a, ".png", level=level) == png.encode(a, level or 1)
    for level in (0, 6):  # zlib through OpenCV: stored, or packed harder
        data = imageio.encode_image(a, ".png", level=level)
        assert data != png.encode(a)
        np.testing.assert_array_equal(_cv2_decoded(data), a)


def test_without_isal_opencv_encodes(monkeypatch):
    a = _array((16, 16, 3), np.uint8, seed=6)
    monkeypatch.setattr(png, "isal_zlib", None)
    assert not png.available()
    data = imageio.encode_image(a, ".png")
    np.testing.assert_array_equal(_cv2_decoded(data), a)
    with pytest.raises(RuntimeError, match="isal"):
        png.encode(a)
