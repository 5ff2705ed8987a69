"""Cornell point clouds (``pcdNNNN.txt``, ASCII PCD v0.7) → depth images (``pcdNNNNd.tiff``).

The value is the one GG-CNN's ``generate_cornell_depth`` produces: at the pixel of each point
(row = index // width, col = index % width) the Euclidean norm of (x, y, z) divided by 1000
(the clouds are in millimetres; the depth is metres), 0 where no point falls; then holes are
inpainted as GG-CNN does it: pad one pixel (reflect-101 border), scale by the largest absolute
value into [−1, 1], ``cv2.inpaint`` Navier–Stokes with radius 1 on that float32 image, crop,
scale back. Points with a NaN coordinate count as no point. ``holes="zero"`` keeps the 0s,
``holes="nan"`` puts NaN there. Where several points share a pixel the last one in the file
wins (as in GG-CNN's loop).

Unlike GG-CNN's reader, which ignores every line it cannot parse, a malformed file (unknown
header line, missing ``x y z index`` fields, binary data, fewer or more point lines than
``POINTS``, a bad number, an index off the image) is a DataError naming the file and line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError, UsageError
from .base import walk_files
from .cornell_layout import CLOUD_NAME, CORNELL_SIZE

HOLES = ("inpaint", "zero", "nan")
_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS")


@dataclass(frozen=True)
class PointCloud:
    """``fields`` as the header names them; ``data`` (N, len(fields)) float64; ``first_line``
    the 1-based line of the first point (for error messages)."""

    fields: tuple[str, ...]
    data: np.ndarray
    first_line: int

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.fields.index(name)]


def read_pcd(path: Path) -> PointCloud:
    """Parse an ASCII PCD file with at least the fields x, y, z and index."""
    path = Path(path)
    try:
        text = path.read_bytes().decode("ascii")
    except UnicodeDecodeError as e:
        raise DataError(f"not an ASCII PCD file (byte {e.start})", path) from None
    lines = text.splitlines()
    header: dict[str, list[str]] = {}
    data_at = None
    for i, raw in enumerate(lines):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        key = key.upper()
        if key == "DATA":
            if [v.lower() for v in vals] != ["ascii"]:
                raise DataError(
                    f"DATA {' '.join(vals)!s}: only ASCII PCD is supported", path, i + 1
                )
            data_at = i
            break
        if key not in _KEYS and _is_number(key):
            raise DataError("wrong PCD header: no DATA line before the points", path, i + 1)
        if key not in _KEYS:
            raise DataError(f"wrong PCD header: unexpected line {line[:40]!r}", path, i + 1)
        header[key] = vals
    if data_at is None:
        raise DataError("wrong PCD header: no DATA line", path, len(lines) or None)
    fields = tuple(f.lower() for f in header.get("FIELDS", []))
    missing = [f for f in ("x", "y", "z", "index") if f not in fields]
    if missing:
        raise DataError(
            f"wrong PCD header: FIELDS lacks {' '.join(missing)}", path, _line_of(lines, "FIELDS")
        )
    counts = header.get("COUNT")
    if counts is not None and (len(counts) != len(fields) or any(c != "1" for c in counts)):
        raise DataError(
            "wrong PCD header: COUNT must be 1 for each field", path, _line_of(lines, "COUNT")
        )
    n_points = _header_int(header, "POINTS", lines, path)
    if n_points is None:
        w, h = _header_int(header, "WIDTH", lines, path), _header_int(header, "HEIGHT", lines, path)
        if w is None or h is None:
            raise DataError("wrong PCD header: no POINTS (nor WIDTH and HEIGHT)", path, data_at + 1)
        n_points = w * h
    body = lines[data_at + 1 :]
    while body and not body[-1].strip():
        body.pop()
    first = data_at + 2
    if len(body) < n_points:
        raise DataError(
            f"short data: POINTS says {n_points}, the file has {len(body)} point lines",
            path,
            first + len(body),
        )
    if len(body) > n_points:
        raise DataError(
            f"more point lines than POINTS ({n_points}): line {first + n_points} is extra",
            path,
            first + n_points,
        )
    nf = len(fields)
    counts_per_line = np.fromiter((len(b.split()) for b in body), dtype=np.int64, count=len(body))
    bad = np.flatnonzero(counts_per_line != nf)
    if bad.size:
        k = int(bad[0])
        raise DataError(
            f"point line has {counts_per_line[k]} values, FIELDS names {nf}", path, first + k
        )
    try:
        data = np.array(" ".join(body).split(), dtype=np.float64).reshape(-1, nf)
    except ValueError:
        for k, b in enumerate(body):
            try:
                [float(v) for v in b.split()]
            except ValueError:
                raise DataError(
                    f"not a number in point line {b.strip()[:60]!r}", path, first + k
                ) from None
        raise
    return PointCloud(fields, data, first)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _line_of(lines: list[str], key: str) -> int | None:
    for i, raw in enumerate(lines):
        if raw.strip().upper().startswith(key):
            return i + 1
    return None


def _header_int(header, key, lines, path) -> int | None:
    if key not in header:
        return None
    vals = header[key]
    if len(vals) != 1 or not vals[0].isdigit():
        raise DataError(
            f"wrong PCD header: {key} {' '.join(vals)!r} is not a count", path, _line_of(lines, key)
        )
    return int(vals[0])


def depth_from_cloud(
    cloud: PointCloud, size: tuple[int, int] = CORNELL_SIZE, scale: float = 0.001, path=None
) -> np.ndarray:
    """H×W float64: ‖(x, y, z)‖ · ``scale`` at each point's pixel, 0 where no point falls."""
    w, h = size
    idx = cloud.column("index")
    ok = (idx == np.floor(idx)) & (idx >= 0) & (idx < w * h)
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        raise DataError(
            f"point index {idx[k]:g} is not a pixel of a {w}x{h} image", path, cloud.first_line + k
        )
    xyz = np.stack([cloud.column(c) for c in "xyz"], axis=1)
    finite = np.isfinite(xyz).all(axis=1)  # NaN points (invalid returns) are holes
    norm = np.sqrt((xyz[finite] ** 2).sum(axis=1)) * scale
    flat = np.zeros(w * h, np.float64)
    pix = idx[finite].astype(np.int64)
    # Last point of a pixel wins: keep each pixel's last occurrence explicitly.
    rev_unique, rev_first = np.unique(pix[::-1], return_index=True)
    flat[rev_unique] = norm[::-1][rev_first]
    return flat.reshape(h, w)


def inpaint_holes(depth: np.ndarray, missing: float = 0.0) -> np.ndarray:
    """GG-CNN's hole filling, float32: pixels equal to ``missing`` are inpainted."""
    import cv2

    padded = cv2.copyMakeBorder(np.asarray(depth, np.float64), 1, 1, 1, 1, cv2.BORDER_DEFAULT)
    mask = (padded == missing).astype(np.uint8)
    scale = float(np.abs(padded).max())
    if not mask.any():
        return np.asarray(depth, np.float32)
    if scale == 0 or not np.isfinite(scale):
        raise ValueError("nothing to inpaint from: the image has no finite non-hole value")
    # float32 arithmetic throughout, as GG-CNN computes it (NumPy 1 casting).
    s32 = np.float32(scale)
    filled = cv2.inpaint(padded.astype(np.float32) / s32, mask, 1, cv2.INPAINT_NS)
    return filled[1:-1, 1:-1] * s32


def cloud_to_depth(
    path: Path,
    size: tuple[int, int] = CORNELL_SIZE,
    holes: str = "inpaint",
    scale: float = 0.001,
) -> np.ndarray:
    """The float32 depth image of one PCD file (see the module docstring)."""
    if holes not in HOLES:
        raise UsageError(f"holes must be one of {', '.join(HOLES)}, not {holes!r}")
    cloud = read_pcd(path)
    if len(cloud.data) == 0:
        raise DataError("no points: nothing to make a depth image from", path)
    d = depth_from_cloud(cloud, size, scale, path)
    if holes == "inpaint":
        try:
            return inpaint_holes(d)
        except ValueError as e:
            raise DataError(str(e), path) from None
    if holes == "nan":
        d[d == 0] = np.nan
    return d.astype(np.float32)


def depth_name(cloud: Path) -> str:
    """``pcd0100.txt`` → ``pcd0100d.tiff``."""
    return f"{Path(cloud).stem}d.tiff"


def find_clouds(src: Path) -> list[Path]:
    """``pcdNNNN.txt`` files under ``src`` (or ``src`` itself), sorted; never cpos/cneg."""
    return [p for p in walk_files(Path(src), "pcd*.txt") if CLOUD_NAME.fullmatch(p.name)]


def encode_pcd(xyz: np.ndarray, rgb: np.ndarray, index: np.ndarray) -> bytes:
    """ASCII PCD v0.7 bytes in Cornell's layout: fields ``x y z rgb index``, one point a line,
    (N, 3) ``xyz`` written to 0.1 (Cornell's millimetres), (N, 3) uint8 ``rgb`` packed into a
    float32 as PCL stores it, ``index`` the pixel (row · width + col)."""
    xyz = np.asarray(xyz, np.float64).reshape(-1, 3)
    c = np.asarray(rgb, np.uint8).reshape(-1, 3).astype(np.uint32)
    packed = ((c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]).view(np.float32)
    n = len(xyz)
    head = (
        "# .PCD v.7 - Point Cloud Data file format\nFIELDS x y z rgb index\nSIZE 4 4 4 4 4\n"
        f"TYPE F F F F U\nCOUNT 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        f"POINTS {n}\nDATA ascii\n"
    )
    index = np.asarray(index).reshape(-1)
    rows = (
        f"{a:.1f} {b:.1f} {z:.1f} {p:.9g} {int(i)}\n"
        for (a, b, z), p, i in zip(xyz, packed.tolist(), index, strict=True)
    )
    return (head + "".join(rows)).encode("ascii")
