"""Grasps from the pixel-wise output maps of the GG-CNN family (GG-CNN, GR-ConvNet): a quality
map, an angle map (or the cos 2θ / sin 2θ maps it comes from) and a width map, decoded the way
their ``detect_grasps`` does, and ``.npz`` files of such maps read as predictions.

Decoding: the peaks of the quality map (:func:`peaks`, the rule of scikit-image's
``peak_local_max`` with ``exclude_border=True``), each one grasp centred on its pixel (x = column,
y = row), angle and opening read at that pixel, score = quality there. Angles are in the
family's convention (radians, counter-clockwise on screen, :mod:`graspdata.angles` ``ggcnn``);
the width map is the opening w in pixels (``post_process_output`` has already multiplied the
network's output by 150 there), and the jaw h is w / 2 unless given.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import angles, npyfile
from .converters.base import MAX_VALUE, finite_rows
from .errors import DataError
from .schema import GraspSet

MIN_DISTANCE = 20
THRESHOLD = 0.2
DEFAULT_OPENING = 60.0  # the family's Grasp() default length when no width map is given
JAW_RATIO = 0.5
NPZ_KEYS = ("quality", "angle", "cos", "sin", "width", "jaw", "origin", "scale")


def peaks(
    quality: np.ndarray,
    min_distance: int = MIN_DISTANCE,
    threshold: float | None = THRESHOLD,
    num_peaks: int | None = 1,
) -> np.ndarray:
    """(row, col) of the peaks of ``quality``, best first, as ``peak_local_max(quality,
    min_distance, threshold_abs=threshold, num_peaks=num_peaks)`` finds them: pixels equal to
    the maximum of their (2·min_distance + 1)² window, strictly above ``threshold`` (None: the
    map's minimum), at least ``min_distance`` pixels from every edge; sorted by value (ties in
    row-major order), then greedily thinned so that no two kept peaks are closer than
    ``min_distance`` (Chebyshev distance); the first ``num_peaks`` (None: all). A constant map
    has no peaks."""
    import cv2

    q = np.asarray(quality, dtype=np.float64)
    if q.ndim != 2 or not q.size:
        raise ValueError(f"the quality map must be 2-D and not empty, got shape {q.shape}")
    md = int(min_distance)
    if md < 0:
        raise ValueError("min_distance must be ≥ 0")
    size = 2 * min(md, max(q.shape)) + 1  # a wider window sees the whole map all the same
    local_max = cv2.dilate(q, np.ones((size, size), np.uint8), borderType=cv2.BORDER_REPLICATE)
    mask = q == local_max
    if mask.all():
        return np.zeros((0, 2), dtype=np.int64)
    mask &= q > (q.min() if threshold is None else threshold)
    if md:
        mask[:md] = mask[-md:] = False
        mask[:, :md] = mask[:, -md:] = False
    rows, cols = np.nonzero(mask)  # row-major order
    if md > 1:
        keep = _spaced(rows, cols, md, q.shape[1])
        rows, cols = rows[keep], cols[keep]
    order = np.argsort(-q[rows, cols], kind="stable")
    cand = np.stack([rows[order], cols[order]], axis=1).astype(np.int64)
    return cand if num_peaks is None else cand[:num_peaks]


def _spaced(rows: np.ndarray, cols: np.ndarray, spacing: int, width: int) -> np.ndarray:
    """Which candidates (in row-major order) the greedy thinning of :func:`peaks` keeps.

    Two candidates closer than ``spacing`` lie in each other's window, so both are its maximum:
    they are equal. Only equal candidates compete, and those rank in row-major order, so
    thinning in row-major order keeps what thinning by value does. One pass per row: a
    candidate is free when no peak kept in the ``spacing - 1`` rows above lies within
    ``spacing - 1`` columns; the row's picks among the free ones are a chain (each the first
    free one ``spacing`` columns on), found by pointer doubling. Work: O(rows × width ×
    log width), whatever the plateaus and the number of peaks asked for."""
    keep = np.zeros(len(rows), dtype=bool)
    last = np.full(width, -spacing, dtype=np.int64)  # per column, the row of its last peak
    starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]]) if len(rows) else rows[:0]
    for a, b in zip(starts, np.r_[starts[1:], len(rows)][: len(starts)], strict=True):
        r, c = int(rows[a]), cols[a:b]
        near = np.r_[0, np.cumsum(last > r - spacing)]  # near[k]: recent peaks in columns < k
        blocked = near[np.minimum(c + spacing, width)] - near[np.maximum(c - spacing + 1, 0)]
        free = np.flatnonzero(blocked == 0)
        if len(free):
            picked = free[_chain(c[free], spacing)]
            keep[a + picked] = True
            last[c[picked]] = r
    return keep


def _chain(u: np.ndarray, spacing: int) -> np.ndarray:
    """Indices of the greedy picks from sorted ``u``: ``u[0]``, then each time the first
    value at least ``spacing`` past the last pick (pointer doubling: log₂ len(u) steps)."""
    n = len(u)
    jump = np.r_[np.searchsorted(u, u + spacing), n]  # n: no next pick
    on = np.zeros(n + 1, dtype=bool)
    on[0] = True
    reach = 1  # on holds the picks 0 .. reach - 1 of the chain
    while reach < n:
        on[jump[np.flatnonzero(on)]] = True
        jump = jump[jump]
        reach *= 2
    return np.flatnonzero(on[:n])


def angle_from_cos_sin(cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """The angle map of the family's cos 2θ / sin 2θ outputs: atan2(sin, cos) / 2."""
    return np.arctan2(np.asarray(sin, np.float64), np.asarray(cos, np.float64)) / 2.0


def from_maps(
    quality,
    angle=None,
    width=None,
    *,
    cos=None,
    sin=None,
    jaw=None,
    min_distance: int = MIN_DISTANCE,
    threshold: float | None = THRESHOLD,
    num_peaks: int | None = 1,
    convention: str = "ggcnn",
    origin: tuple[float, float] = (0.0, 0.0),
    scale: float = 1.0,
) -> GraspSet:
    """Grasps at the peaks of ``quality`` (see :func:`peaks`), best first, scored by it.

    ``angle`` (radians in ``convention``) or ``cos`` and ``sin`` (of twice the angle) give the
    angle; ``width`` the opening w in map pixels (None: 60, the family's default); ``jaw`` the
    jaw h, a number or a map (None: w / 2). Every map has the quality map's shape. ``origin``
    (x, y) and ``scale`` place map pixels in the image: x = origin_x + column / scale, sizes
    divided by ``scale`` too (a 300×300 crop of a 1024 image resized to 300: scale 300/1024).
    """
    q = np.asarray(quality, dtype=np.float64)
    if angle is None:
        if cos is None or sin is None:
            raise ValueError("give the angle map, or both the cos and sin maps")
        angle = angle_from_cos_sin(cos, sin)
    maps = {"angle": angle, "width": width, "jaw": jaw}
    for name, m in maps.items():
        if m is not None and np.ndim(m) == 2 and np.shape(m) != q.shape:
            raise ValueError(f"the {name} map has shape {np.shape(m)}, the quality map {q.shape}")
    if not np.isfinite(q).all():
        raise ValueError("the quality map holds NaN or infinite values")
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a finite number > 0, got {scale}")
    if not all(math.isfinite(v) for v in origin):
        raise ValueError(f"origin must be finite numbers, got {tuple(origin)}")
    pk = peaks(q, min_distance, threshold, num_peaks)
    r, c = pk[:, 0], pk[:, 1]

    def at(m, default):
        if m is None:
            return np.full(len(pk), default, dtype=np.float64)
        m = np.asarray(m, dtype=np.float64)
        return m[r, c] if m.ndim == 2 else np.broadcast_to(m, (len(pk),)).copy()

    w = at(width, DEFAULT_OPENING)
    h = JAW_RATIO * w if jaw is None else at(jaw, np.nan)
    a = at(angle, np.nan)
    phi = angles.get(convention).to_pivot(a)  # keeps the facing: corners as the family's
    x, y = origin[0] + c / scale, origin[1] + r / scale
    w, h = np.abs(w) / scale, np.abs(h) / scale
    bad = ~finite_rows(x, y, w, h, phi)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"the peak at row {r[i]}, column {c[i]} gives a grasp with a NaN, infinite or huge "
            f"value (x {x[i]}, y {y[i]}, w {w[i]}, h {h[i]}, angle {a[i]}; at most "
            f"±{MAX_VALUE:.0e})"
        )
    return GraspSet.from_params(x, y, w, h, phi, score=q[r, c])


def read_npz(path: Path, num_peaks: int | None = 1, **kw) -> GraspSet:
    """The grasps of one ``.npz`` file of maps (keys: ``NPZ_KEYS``; ``quality`` and ``angle`` or
    ``cos`` + ``sin`` required); a DataError naming the file for a bad one. ``kw``: the
    peak rule of :func:`from_maps`."""
    path = Path(path)
    arrays = npyfile.load_npz(path)
    unknown = sorted(set(arrays) - set(NPZ_KEYS))
    if unknown:
        raise DataError(f"unknown key {unknown[0]!r} (known: {', '.join(NPZ_KEYS)})", path)
    if "quality" not in arrays:
        raise DataError("no 'quality' map", path)
    if "angle" not in arrays and not {"cos", "sin"} <= set(arrays):
        raise DataError("no 'angle' map (nor both 'cos' and 'sin')", path)
    for k, a in arrays.items():
        if a.dtype.kind not in "biuf" or a.dtype.fields is not None:
            raise DataError(f"{k!r} has dtype {a.dtype}: expected real numbers", path)
    q = arrays["quality"]
    if q.ndim != 2:
        q = q.squeeze()
    origin = arrays.get("origin", np.zeros(2))
    if origin.shape != (2,):
        raise DataError(f"'origin' must hold 2 numbers (x, y), got shape {origin.shape}", path)
    scale = arrays.get("scale", np.ones(()))
    if scale.size != 1:
        raise DataError(f"'scale' must be one number, got shape {scale.shape}", path)
    try:
        return from_maps(
            q,
            _squeeze(arrays.get("angle")),
            _squeeze(arrays.get("width")),
            cos=_squeeze(arrays.get("cos")),
            sin=_squeeze(arrays.get("sin")),
            jaw=_squeeze(arrays.get("jaw")),
            num_peaks=num_peaks,
            origin=(float(origin[0]), float(origin[1])),
            scale=float(scale.item()),
            **kw,
        )
    except ValueError as e:
        raise DataError(str(e), path) from None


def _squeeze(a: np.ndarray | None) -> np.ndarray | None:
    """(1, H, W) or (1, 1, H, W), as a network writes them, → (H, W)."""
    return a if a is None or a.ndim <= 2 else a.squeeze()


def find_npz(path: Path) -> list[Path]:
    """``path`` itself (one .npz file) or the .npz files under a folder, sorted."""
    path = Path(path)
    if path.is_file():
        return [path]
    return sorted(p for p in path.rglob("*.npz") if p.is_file())
