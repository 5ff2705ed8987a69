"""Reading and writing image files (OpenCV, imported on first use): the one place that decodes
or encodes one. Colour images are RGB(A) in memory (albumentations' colour transforms and every
drawing expect it) and written back in the file's own channel order; grey images and
single-channel planes (depth, masks) are H×W; every read keeps the file's bit depth unless it
says otherwise. A JPEG's EXIF orientation is applied to every read, as OpenCV's ``imread``
applies it and ultralytics trains on it: pixels are as displayed, the same size as
:func:`graspdata.converters.imageinfo.image_size` reports (it is applied here, not left to
OpenCV, whose flags differ in what they turn). A missing, unreadable or undecodable file is
a DataError naming it, and OpenCV's own log lines are kept off stderr (the caller reports the
error once)."""

from __future__ import annotations

import io
import threading
from pathlib import Path

import numpy as np

from . import png
from .errors import DataError
from .outputs import atomic_write_bytes

#: The extensions of image files (lower case), in the order a search tries them.
IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
#: The extensions of depth images, in the order a search tries them (float32 TIFF first).
DEPTH_EXTS = (".tiff", ".tif", ".png")

#: Encoder defaults: fast lossless PNG (level 1), high-quality JPEG. PNG levels 1–3 are
#: ISA-L's deflate (:mod:`graspdata.png`) where ``isal`` is installed, else zlib's through
#: OpenCV; 0 stores the pixels, 4–9 are zlib's (smaller files, slower). TIFF is always written
#: uncompressed (what GG-CNN-style loaders read without extra codecs); WebP without a quality
#: is lossless.
PNG_LEVEL = 1
JPEG_QUALITY = 95
#: Bytes of a JPEG searched for its EXIF orientation and frame header in memory (APPn segments
#: are at most 64 KiB each and come first); the file is read again where they lie beyond.
HEADER_BYTES = 1 << 20

#: What each format keeps exactly: (dtypes, channel counts). OpenCV would silently saturate
#: anything else to 8 bits or drop the alpha channel. TIFF keeps every dtype OpenCV writes.
_KEEPS = {
    ".png": (("uint8", "uint16"), (1, 3, 4)),
    ".jpg": (("uint8",), (1, 3)),
    ".jpeg": (("uint8",), (1, 3)),
    ".bmp": (("uint8",), (1, 3, 4)),
    ".webp": (("uint8",), (1, 3, 4)),
}


class _QuietOpenCV:
    """Silence OpenCV's log while any thread is inside the block (its log level is
    process-wide: the first thread in saves it, the last one out restores it)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._inside = 0
        self._saved = 0

    def __enter__(self) -> None:
        import cv2

        log = cv2.utils.logging
        with self._lock:
            if self._inside == 0:
                self._saved = log.getLogLevel()
                log.setLogLevel(log.LOG_LEVEL_SILENT)
            self._inside += 1

    def __exit__(self, *exc) -> None:
        import cv2

        with self._lock:
            self._inside -= 1
            if self._inside == 0:
                cv2.utils.logging.setLogLevel(self._saved)


_quiet = _QuietOpenCV()


def _decode(path: str | Path | None, what: str, flags: int | None = None) -> np.ndarray:
    """The decoded file (``flags``: cv2.IMREAD_*, default unchanged)."""
    import cv2

    if path is None:
        raise DataError(f"sample has no {what} file")
    path = Path(path)
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except FileNotFoundError:
        raise DataError(f"{what} file not found", path) from None
    except OSError as e:
        raise DataError(f"cannot read {what} file ({e.strerror})", path) from None
    arr = None
    if data.size:
        flags = cv2.IMREAD_UNCHANGED if flags is None else flags | cv2.IMREAD_IGNORE_ORIENTATION
        with _quiet:
            arr = cv2.imdecode(data, flags)
    if arr is None:
        raise DataError(
            f"cannot read {what}: the file cannot be decoded (not an image, or truncated)", path
        )
    if data[:2].tobytes() == b"\xff\xd8":
        from .converters.imageinfo import header_of, read_header

        hdr = header_of(io.BytesIO(data[:HEADER_BYTES].tobytes())) or read_header(path)
        arr = oriented(arr, hdr.orientation if hdr is not None else 1)
    return arr


def oriented(arr: np.ndarray, orientation: int) -> np.ndarray:
    """The stored pixels ``arr`` (H×W or H×W×C) as displayed under an EXIF ``orientation``
    (1 as stored, 2 mirrored, 3 turned 180°, 4 flipped, 5 transposed, 6 turned 90°
    clockwise, 7 transversed, 8 turned 90° counter-clockwise): a contiguous copy where it
    changes anything."""
    if orientation in (5, 6, 7, 8):
        arr = arr.swapaxes(0, 1)  # 5 is this transpose; 6, 7, 8 are it followed by 2, 3, 4
        orientation -= 4
    if orientation in (2, 3):
        arr = arr[:, ::-1]
    if orientation in (3, 4):
        arr = arr[::-1]
    return np.ascontiguousarray(arr)


def read_image(path: str | Path | None, what: str = "image") -> np.ndarray:
    """H×W×3 RGB, H×W×4 RGBA or H×W grey, in the file's bit depth (uint8, uint16, float32
    TIFF, ...); a JPEG as displayed (its EXIF orientation applied). ``what`` names the file
    in errors."""
    import cv2

    img = _decode(path, what)
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)
    if img.ndim == 3 and img.shape[2] == 1:
        return img[:, :, 0]
    return img


def read_rgb8(path: str | Path | None, what: str = "image") -> np.ndarray:
    """H×W×3 uint8 RGB whatever the file holds (OpenCV's conversion: grey repeated, alpha
    dropped, 16-bit scaled to 8); a JPEG as displayed (its EXIF orientation applied)."""
    import cv2

    img = _decode(path, what, cv2.IMREAD_COLOR)
    return np.ascontiguousarray(img[..., ::-1])


def read_plane(path: str | Path | None, what: str = "depth") -> np.ndarray:
    """A single-channel map (depth, mask) as stored: float32 TIFF, 16-bit or 8-bit PNG. A
    multi-channel file is accepted when its channels are equal."""
    img = _decode(path, what)
    if img.ndim == 3:
        if img.shape[2] != 1 and not (img[..., :1] == img).all():
            raise DataError(f"{what} image has {img.shape[2]} different channels", path)
        img = img[:, :, 0]
    return img


def encode_image(
    arr: np.ndarray,
    suffix: str,
    colour: bool = True,
    level: int | None = None,
    quality: int | None = None,
) -> bytes:
    """``arr`` encoded for a file ending in ``suffix`` (".png", ".jpg", ".tiff", ".webp",
    ...). ``colour``: a 3- or 4-channel ``arr`` is RGB(A) (else it is written as given).
    ``level``: PNG level 0–9 (default :data:`PNG_LEVEL`; see there); ``quality``: JPEG or WebP
    quality 1–100 (default :data:`JPEG_QUALITY`; WebP lossless). A DataError for what the
    format cannot hold exactly (a float32 PNG, a 16-bit JPEG, RGBA JPEG), not a lossy copy."""
    import cv2

    suffix = suffix.lower()
    dtypes, channels = _KEEPS.get(suffix, ((arr.dtype.name,), (1, 3, 4)))
    n = arr.shape[2] if arr.ndim == 3 else 1
    if arr.dtype.name not in dtypes or n not in channels:
        raise DataError(
            f"a {suffix} file cannot hold a {arr.dtype} image with {n} channel(s) "
            f"({suffix} holds {' or '.join(dtypes)} with {', '.join(map(str, channels))})"
        )
    lvl = PNG_LEVEL if level is None else int(level)
    if suffix == ".png" and lvl in png.LEVELS and png.available() and (colour or n == 1):
        return png.encode(arr, lvl)
    if colour and arr.ndim == 3 and arr.shape[2] == 3:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
    elif colour and arr.ndim == 3 and arr.shape[2] == 4:
        arr = cv2.cvtColor(arr, cv2.COLOR_RGBA2BGRA)
    if suffix == ".png":
        # Without isal, or levels 0 and 4–9: one fixed filter (AVG) instead of libpng's
        # per-row choice and, at level 1, zlib's run-length strategy: measured
        # (bench/bench_augment.py --only encoders) 20 ms and 357 KiB for a 640×480 Cornell
        # photo at level 1, against 22 ms / 470 KiB with the UP filter and 38 ms / 444 KiB
        # with OpenCV's own filter choice.
        params = [
            cv2.IMWRITE_PNG_COMPRESSION,
            lvl,
            cv2.IMWRITE_PNG_FILTER,
            cv2.IMWRITE_PNG_FILTER_AVG,
            cv2.IMWRITE_PNG_STRATEGY,
            cv2.IMWRITE_PNG_STRATEGY_RLE if lvl == 1 else cv2.IMWRITE_PNG_STRATEGY_DEFAULT,
        ]
    elif suffix in (".jpg", ".jpeg"):
        params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY if quality is None else int(quality)]
    elif suffix in (".tif", ".tiff"):
        params = [cv2.IMWRITE_TIFF_COMPRESSION, cv2.IMWRITE_TIFF_COMPRESSION_NONE]
    elif suffix == ".webp" and quality is not None:
        params = [cv2.IMWRITE_WEBP_QUALITY, int(quality)]
    else:
        params = []
    try:
        with _quiet:
            ok, buf = cv2.imencode(suffix, np.ascontiguousarray(arr), params)
    except cv2.error as e:
        raise DataError(f"cannot encode a {arr.dtype} image as {suffix}: {e.msg}") from None
    if not ok:
        raise DataError(f"cannot encode a {arr.dtype} image as {suffix}")
    return buf.tobytes()


def write_image(
    path: str | Path,
    arr: np.ndarray,
    colour: bool = True,
    level: int | None = None,
    quality: int | None = None,
) -> None:
    """Write ``arr`` atomically to ``path``, encoded for its extension (see
    :func:`encode_image`); a DataError naming ``path`` when it cannot be encoded."""
    path = Path(path)
    try:
        data = encode_image(arr, path.suffix, colour, level, quality)
    except DataError as e:
        raise DataError(e.message, path) from None
    atomic_write_bytes(path, data)
