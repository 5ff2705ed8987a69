"""Images under Cornell naming: what the GG-CNN / GR-ConvNet loaders open is an 8-bit RGB
PNG (``pcdNNNNr.png``) and an uncompressed float32 TIFF (``pcdNNNNd.tiff``); other images are
re-encoded, depth values kept as they are (only the dtype becomes float32)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..imageio import read_image, write_image
from .imageinfo import read_header
from .images import place_file


def _tiff_info(path: Path) -> tuple[int, int, int, int] | None:
    """(compression, bits per sample, sample format, samples per pixel) of a TIFF's first
    image, from its header; None for anything that is not a readable classic TIFF."""
    try:
        with open(path, "rb") as f:
            data = f.read(65536)
    except OSError:
        return None
    if data[:4] not in (b"II*\x00", b"MM\x00*"):
        return None
    e = "<" if data[:2] == b"II" else ">"
    try:
        (off,) = struct.unpack(e + "I", data[4:8])
        if off + 2 > len(data):
            with open(path, "rb") as f:
                f.seek(off)
                data = b"\x00" * off + f.read(4096)
        (n,) = struct.unpack(e + "H", data[off : off + 2])
        tags = {}
        for k in range(n):
            tag, typ, cnt = struct.unpack(e + "HHI", data[off + 2 + 12 * k : off + 10 + 12 * k])
            raw = data[off + 10 + 12 * k : off + 14 + 12 * k]
            val = struct.unpack(e + "H", raw[:2])[0] if typ == 3 else struct.unpack(e + "I", raw)[0]
            tags[tag] = val
    except struct.error:
        return None
    # With several samples per pixel and 3 values, BitsPerSample is an offset: not float32 depth.
    return tags.get(259, 1), tags.get(258, 1), tags.get(339, 1), tags.get(277, 1)


def _encode_rgb(src: Path, dst: Path) -> tuple[int, int]:
    """Re-encode any image OpenCV reads as an 8-bit 3-channel PNG; returns its (w, h)."""
    import cv2

    img = read_image(src)
    if img.dtype == np.uint16:
        img = np.round(img / 257.0).astype(np.uint8)
    elif img.dtype != np.uint8:
        f = img.astype(np.float64)
        f = f * 255.0 if np.nanmax(f) <= 1.0 else f
        img = np.clip(np.nan_to_num(f), 0, 255).round().astype(np.uint8)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2RGB)
    dst.parent.mkdir(parents=True, exist_ok=True)
    write_image(dst, img)
    return img.shape[1], img.shape[0]


def _encode_depth(src: Path, dst: Path) -> None:
    """Re-encode a depth image as an uncompressed float32 TIFF (values kept)."""
    d = read_image(src, "depth image")
    if d.ndim == 3:
        d = d[..., 0]
    dst.parent.mkdir(parents=True, exist_ok=True)
    write_image(dst, d.astype(np.float32))


def place_image(src: Path, dst: Path, mode: str, cornell: bool) -> tuple[bool, tuple | None]:
    """Place an RGB image; under Cornell naming re-encode unless it is already an 8-bit RGB
    PNG (IHDR bit depth 8, colour type 2). Returns (placed, (w, h) where known)."""
    if mode == "none":
        hdr = read_header(src) if cornell else None
        return False, hdr.size if hdr else None
    if not Path(src).is_file():
        raise DataError("image file not found", src)
    hdr = read_header(src)
    if cornell and not (hdr and hdr.is_rgb8_png):
        return True, _encode_rgb(src, dst)
    return place_file(src, dst, mode), hdr.size if hdr else None


def place_depth(src: Path, dst: Path, mode: str, cornell: bool) -> bool:
    if mode == "none":
        return False
    if not Path(src).is_file():
        raise DataError("depth file not found", src)
    if cornell and _tiff_info(src) != (1, 32, 3, 1):
        _encode_depth(src, dst)
        return True
    return place_file(src, dst, mode)
