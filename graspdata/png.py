"""A fast lossless PNG encoder: one fixed filter computed with numpy and ISA-L's deflate
(the ``isal`` package), for the many images ``augment`` writes.

Measured (bench/bench_augment.py --only encoders, one 640×480 Cornell photo): ~4 ms and
~415 KiB, against ~20 ms and ~357 KiB for OpenCV's zlib at level 1 and ~3 ms and 902 KiB
stored (level 0). Without ``isal`` (a platform it has no wheel for) :func:`available` is False
and :mod:`graspdata.imageio` encodes with OpenCV instead. Writes 8- and 16-bit grey, RGB and
RGBA, non-interlaced, one IDAT chunk; every PNG reader decodes it.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

try:
    from isal import isal_zlib
except ImportError:  # no wheel for this platform
    isal_zlib = None  # type: ignore[assignment]

SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: The ISA-L levels used (ISA-L has 0–3; PNG level 0 means stored, so it stays OpenCV's): the
#: three measured within 1 % of each other in size and time.
LEVELS = (1, 2, 3)
_COLOUR_TYPE = {1: 0, 3: 2, 4: 6}  # channels → PNG colour type (grey, RGB, RGBA)
_AVERAGE = 3  # PNG filter type 3: each byte minus the mean of its left and upper neighbours


def available() -> bool:
    """Whether this encoder can run here (``isal`` is installed)."""
    return isal_zlib is not None


def _chunk(kind: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(data, zlib.crc32(kind))
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def _average_filtered(rows: np.ndarray, bpp: int) -> np.ndarray:
    """``rows`` (H, row bytes) with PNG's Average filter applied, a filter-type byte first on
    every row. floor((a + b) / 2) is computed in 8 bits as (a & b) + ((a ^ b) >> 1)."""
    h, n = rows.shape
    out = np.empty((h, n + 1), np.uint8)
    out[:, 0] = _AVERAGE
    body = out[:, 1:]
    mean = np.empty_like(rows)
    mean[0, :bpp] = 0  # first row: no upper row (0), first pixel: no left one (0)
    mean[0, bpp:] = rows[0, :-bpp] >> 1
    up = rows[:-1]
    mean[1:, :bpp] = up[:, :bpp] >> 1
    left, upper = rows[1:, :-bpp], up[:, bpp:]
    np.bitwise_and(left, upper, out=mean[1:, bpp:])
    mean[1:, bpp:] += (left ^ upper) >> 1
    np.subtract(rows, mean, out=body)
    return out


def encode(arr: np.ndarray, level: int = 1) -> bytes:
    """``arr`` (H×W grey, H×W×1, H×W×3 RGB or H×W×4 RGBA; uint8 or uint16) as PNG bytes.
    ``level``: ISA-L level 1–3. ValueError for any other array or level; RuntimeError when
    ``isal`` is not installed (see :func:`available`)."""
    if isal_zlib is None:
        raise RuntimeError("the fast PNG encoder needs the isal package")
    if level not in LEVELS:
        raise ValueError(f"ISA-L level must be one of {LEVELS}, not {level}")
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in _COLOUR_TYPE or arr.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"cannot write a {arr.dtype} array of shape {arr.shape} as PNG")
    h, w, ch = arr.shape
    if h == 0 or w == 0:
        raise ValueError(f"cannot write an empty {w}×{h} image as PNG")
    depth = 8 * arr.dtype.itemsize
    data = np.ascontiguousarray(arr, dtype=">u2" if depth == 16 else np.uint8)
    rows = data.view(np.uint8).reshape(h, w * ch * arr.dtype.itemsize)
    raw = _average_filtered(rows, ch * arr.dtype.itemsize)
    header = struct.pack(">IIBBBBB", w, h, depth, _COLOUR_TYPE[ch], 0, 0, 0)
    idat = isal_zlib.compress(raw, level)
    return SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b"")
