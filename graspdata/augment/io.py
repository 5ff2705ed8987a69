"""Decoding and encoding the images of a sample (OpenCV): RGB(A) or grey images, depth maps,
object masks. Colour images are handled as RGB in memory (albumentations' colour transforms
expect it) and written back in the file's own channel order by OpenCV."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..errors import DataError

#: Encoder settings: fast lossless PNG (zlib level 1), uncompressed float TIFF (what
#: GG-CNN-style loaders read without extra codecs), high-quality JPEG for JPEG sources.
PNG_LEVEL = 1
JPEG_QUALITY = 95


def _decode(path: Path | None, what: str) -> np.ndarray:
    if path is None:
        raise DataError(f"sample has no {what} file")
    path = Path(path)
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except FileNotFoundError:
        raise DataError(f"{what} file not found", path) from None
    except OSError as e:
        raise DataError(f"cannot read {what} file ({e.strerror})", path) from None
    arr = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if arr is None:
        raise DataError(f"{what} file cannot be decoded (not an image, or truncated)", path)
    return arr


def read_image(path: Path) -> np.ndarray:
    """H×W×3 RGB, H×W×4 RGBA or H×W grey, in the file's bit depth."""
    img = _decode(path, "image")
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)
    if img.ndim == 3 and img.shape[2] == 1:
        return img[:, :, 0]
    return img


def read_plane(path: Path, what: str = "depth") -> np.ndarray:
    """A single-channel map (depth, mask) as stored: float32 TIFF, 16-bit or 8-bit PNG."""
    img = _decode(path, what)
    if img.ndim == 3:
        if img.shape[2] != 1 and not (img[..., :1] == img).all():
            raise DataError(f"{what} image has {img.shape[2]} different channels", path)
        img = img[:, :, 0]
    return img


def encode(arr: np.ndarray, suffix: str, colour: bool = True) -> bytes:
    """Encode ``arr`` for a file ending in ``suffix`` (".png", ".jpg", ".tiff", ...).
    ``colour``: ``arr`` is RGB(A) (converted to OpenCV's BGR(A) order first)."""
    suffix = suffix.lower()
    if colour and arr.ndim == 3 and arr.shape[2] == 3:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
    elif colour and arr.ndim == 3 and arr.shape[2] == 4:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGBA2BGRA)
    if suffix == ".png":
        # One fixed filter (UP) instead of libpng's per-row choice: measured 9 ms against 15 ms
        # for a 640×480 photo, same size.
        params = [
            cv2.IMWRITE_PNG_COMPRESSION,
            PNG_LEVEL,
            cv2.IMWRITE_PNG_FILTER,
            cv2.IMWRITE_PNG_FILTER_UP,
        ]
    elif suffix in (".jpg", ".jpeg"):
        params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
    elif suffix in (".tif", ".tiff"):
        params = [cv2.IMWRITE_TIFF_COMPRESSION, cv2.IMWRITE_TIFF_COMPRESSION_NONE]
    else:
        params = []
    try:
        ok, buf = cv2.imencode(suffix, np.ascontiguousarray(arr), params)
    except cv2.error as e:
        raise DataError(f"cannot encode a {arr.dtype} image as {suffix}: {e.msg}") from None
    if not ok:
        raise DataError(f"cannot encode a {arr.dtype} image as {suffix}")
    return buf.tobytes()
