"""Rotated-rectangle Jaccard index (IoU) of quads, in two modes; the scoring that uses it is in
:mod:`graspdata.scoring`.

Rectangles are (N, 4, 2) corner arrays, (x, y) = (column, row) in pixels, or GraspSets (whose
``rect_corners``, the exact rectangles of the five parameters, are used).

- ``exact``: polygon IoU, each pair's intersection clipped (Sutherland–Hodgman against the four
  half-planes of the other rectangle) and measured with the shoelace formula, all in numpy.
  Zero-area quads give IoU 0.
- ``raster``: the GG-CNN / GR-ConvNet count. A polygon covers the integer lattice points
  (row = y, col = x) inside or on it, with row ≥ 0 and col ≥ 0 (scikit-image ≥ 0.18
  ``draw.polygon`` on a canvas that starts at 0). IoU = shared points / points of either. Lattice
  points on segments count too, so a zero-area grasp covers points here, as it does there. A
  point within ``RASTER_TOL`` (1e-9 px) of an edge counts as on it, so rounding in cos/sin does
  not flip it; scikit-image decides such points by its own rounding.

A quad that is not convex is split into convex pieces (:func:`graspdata.geometry.convex_pieces`)
so that both modes keep the convex kernels: |A ∩ B| = Σ ± |piece ∩ piece|.
"""

from __future__ import annotations

import numpy as np

from .geometry import (
    convex_pieces,
    is_convex,
    piecewise,
    region_area,
    shoelace_area,
    signed_area,
)
from .schema import GraspSet

IOU_MODES = ("exact", "raster")
RASTER_TOL = 1e-9  # px: a lattice point this close to an edge is on it (rounding of cos/sin)
_CHUNK = 8192  # pairs per vectorised block: temporaries stay in cache (measured: 4k-16k best)
_RASTER_CHUNK = 512  # pairs per block in raster mode (one row per pixel row each)


# -- helpers ---------------------------------------------------------------------------------
def _corners(a) -> np.ndarray:
    if isinstance(a, GraspSet):
        return a.rect_corners
    c = np.asarray(a, dtype=np.float64)
    if c.ndim == 2 and c.shape == (4, 2):
        c = c[None]
    if c.ndim != 3 or c.shape[1:] != (4, 2):
        raise ValueError(f"expected (N, 4, 2) corners, got shape {c.shape}")
    if not np.isfinite(c).all():
        raise ValueError("corners contain NaN or infinite values")
    return c


def polygon_area(corners) -> np.ndarray:
    """Area of each quadrilateral, whatever its winding (a self-crossing one: its two lobes)."""
    return region_area(_corners(corners))


def _bounding_circles(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    centre = c.mean(axis=1)
    radius = np.sqrt(((c - centre[:, None]) ** 2).sum(axis=-1).max(axis=1))
    return centre, radius


def _divide(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """num / den, 0 where den == 0 (no warning)."""
    out = np.zeros(np.broadcast(num, den).shape)
    np.divide(num, den, out=out, where=den > 0)
    return out


# -- exact IoU -------------------------------------------------------------------------------
def _intersection_area(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Area of a ∩ b for (n, 4, 2) convex quads: a clipped by b's four edges.

    The clipped polygon lives in (n, W) coordinate arrays whose first ``count`` slots hold its
    vertices in order; the slots after them repeat the first vertex, so each row is a closed
    polygon with zero-length edges that neither cross a clip line nor add area.
    """
    n = a.shape[0]
    origin = a.mean(axis=1, keepdims=True)  # local coordinates: fewer digits lost
    px, py = a[..., 0] - origin[..., 0], a[..., 1] - origin[..., 1]
    bx, by = b[..., 0] - origin[..., 0], b[..., 1] - origin[..., 1]
    orient = np.sign(signed_area(b))[:, None]
    count = np.full((n, 1), 4)
    for k in range(4):
        ex, ey = bx[:, k, None], by[:, k, None]
        dx = (bx[:, (k + 1) % 4, None] - ex) * orient
        dy = (by[:, (k + 1) % 4, None] - ey) * orient
        width = px.shape[1]
        # signed distance (times |d|) of every vertex to the clip line; ≥ 0 is inside
        s = dx * (py - ey) - dy * (px - ex)
        sn = np.roll(s, -1, axis=1)
        inside = s >= 0
        keep = inside & (np.arange(width)[None, :] < count)
        cross = inside != (sn >= 0)  # never on a zero-length edge: both ends alike
        t = s / np.where(cross, s - sn, 1.0)  # s - sn ≠ 0 where it crosses
        ix = px + t * (np.roll(px, -1, axis=1) - px)
        iy = py + t * (np.roll(py, -1, axis=1) - py)
        # output order: vertex i (if inside), then the crossing on edge i → i+1
        m = keep.astype(np.int64) + cross
        incl = np.cumsum(m, axis=1)
        pos_v = incl - m
        count = incl[:, -1:]
        wn = max(int(count.max(initial=0)), 1)
        base = np.arange(n)[:, None] * wn
        fv = (base + pos_v)[keep]
        fc = (base + pos_v + keep)[cross]
        ox, oy = np.zeros(n * wn), np.zeros(n * wn)
        ox[fv], oy[fv] = px[keep], py[keep]
        ox[fc], oy[fc] = ix[cross], iy[cross]
        ox, oy = ox.reshape(n, wn), oy.reshape(n, wn)
        pad = np.arange(wn)[None, :] >= count
        px = np.where(pad, ox[:, :1], ox)
        py = np.where(pad, oy[:, :1], oy)
    terms = px * np.roll(py, -1, axis=1) - np.roll(px, -1, axis=1) * py
    return 0.5 * np.abs(terms.sum(axis=1))


def _exact_inter(a: np.ndarray, b: np.ndarray, area_a: np.ndarray, area_b: np.ndarray):
    """Intersection areas of (n, 4, 2) convex quads, 0 where either has no area."""
    out = np.zeros(a.shape[0])
    ca, ra = _bounding_circles(a)
    cb, rb = _bounding_circles(b)
    near = ((ca - cb) ** 2).sum(axis=1) <= (ra + rb) ** 2
    todo = np.flatnonzero(near & (area_a > 0) & (area_b > 0))
    for s in range(0, todo.size, _CHUNK):
        i = todo[s : s + _CHUNK]
        inter = _intersection_area(a[i], b[i])
        # clipping error can leave inter a hair above min(area): keep IoU within [0, 1]
        out[i] = np.minimum(inter, np.minimum(area_a[i], area_b[i]))
    return out


def _exact_pairs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    if a.shape[0] == 0:
        return np.zeros(0)
    area_a, area_b = shoelace_area(a), shoelace_area(b)
    inter = _exact_inter(a, b, area_a, area_b)
    return _divide(inter, area_a + area_b - inter)


# -- raster IoU ------------------------------------------------------------------------------
def _halfplanes(c: np.ndarray) -> np.ndarray:
    """(n, 4, 3) rows (A, B, C) of a convex quad: a point is inside or on it (within
    ``RASTER_TOL``) ⇔ A·x + B·y ≤ C for all four. A zero-area quad (a segment or a point) is
    taken with either winding: its two opposite edges pin the points to its line, the bounding
    box does the rest."""
    orient = np.sign(signed_area(c))
    orient = np.where(orient == 0, 1.0, orient)[:, None]
    q = np.roll(c, -1, axis=1)
    dx = (q[..., 0] - c[..., 0]) * orient
    dy = (q[..., 1] - c[..., 1]) * orient
    slack = RASTER_TOL * np.hypot(dx, dy)
    return np.stack([dy, -dx, dy * c[..., 0] - dx * c[..., 1] + slack], axis=-1)


def _lattice_count(
    hp: np.ndarray, xlo: np.ndarray, xhi: np.ndarray, ylo: np.ndarray, yhi: np.ndarray
) -> np.ndarray:
    """Lattice points (col, row) with xlo ≤ col ≤ xhi and ylo ≤ row ≤ yhi (integers, bounds
    already clipped at 0) satisfying every half-plane of ``hp`` (n, K, 3)."""
    n = ylo.shape[0]
    total = np.zeros(n, dtype=np.int64)
    span = np.maximum(yhi - ylo + 1, 0).astype(np.int64)
    step = _RASTER_CHUNK
    for s in range(0, n, step):
        sl = slice(s, s + step)
        width = int(span[sl].max(initial=0))
        if width == 0:
            continue
        rows = ylo[sl, None] + np.arange(width)[None, :]
        lo = np.broadcast_to(xlo[sl, None], rows.shape)
        hi = np.broadcast_to(xhi[sl, None], rows.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            for k in range(hp.shape[1]):
                a, b, c = hp[sl, k, 0, None], hp[sl, k, 1, None], hp[sl, k, 2, None]
                bound = (c - b * rows) / a  # A = 0: ±inf or NaN, masked out below
                lo = np.maximum(lo, np.where(a < 0, bound, -np.inf))
                hi = np.minimum(hi, np.where(a > 0, bound, np.inf))
                # a horizontal edge (A = 0) keeps whole rows (B·row ≤ C) or none
                hi = np.where((a == 0) & (b * rows > c), -np.inf, hi)
            k = np.floor(hi) - np.ceil(lo) + 1
        live = np.arange(width)[None, :] < span[sl, None]
        total[sl] = np.where(live & (k > 0), k, 0).sum(axis=1).astype(np.int64)
    return total


def _boxes(c: np.ndarray) -> tuple[np.ndarray, ...]:
    """Lattice bounding box of each quad, clipped at 0 (the canvas origin): xlo, xhi, ylo, yhi."""
    lo = np.maximum(np.ceil(c.min(axis=1) - RASTER_TOL), 0.0)
    hi = np.floor(c.max(axis=1) + RASTER_TOL)
    return lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1]


def lattice_points(corners) -> np.ndarray:
    """Number of lattice points (row ≥ 0, col ≥ 0) inside or on each quadrilateral."""
    return piecewise(_corners(corners), _lattice_points)


def _lattice_points(c: np.ndarray) -> np.ndarray:
    """Lattice points of convex quads."""
    return _lattice_count(_halfplanes(c), *_boxes(c))


def _raster_inter(a: np.ndarray, b: np.ndarray, na: np.ndarray, nb: np.ndarray) -> np.ndarray:
    """Shared lattice points of (n, 4, 2) convex quads holding ``na`` and ``nb`` points."""
    out = np.zeros(a.shape[0], dtype=np.int64)
    ba, bb = _boxes(a), _boxes(b)
    xlo, ylo = np.maximum(ba[0], bb[0]), np.maximum(ba[2], bb[2])
    xhi, yhi = np.minimum(ba[1], bb[1]), np.minimum(ba[3], bb[3])
    i = np.flatnonzero((xlo <= xhi) & (ylo <= yhi) & (na > 0) & (nb > 0))
    hp = np.concatenate([_halfplanes(a[i]), _halfplanes(b[i])], axis=1)
    out[i] = _lattice_count(hp, xlo[i], xhi[i], ylo[i], yhi[i])
    return out


def _raster_pairs(a: np.ndarray, b: np.ndarray, na=None, nb=None) -> np.ndarray:
    if a.shape[0] == 0:
        return np.zeros(0)
    na = _lattice_points(a) if na is None else na
    nb = _lattice_points(b) if nb is None else nb
    inter = _raster_inter(a, b, na, nb)
    return _divide(inter.astype(float), (na + nb - inter).astype(float))


# -- quads that are not convex ----------------------------------------------------------------
def _convexity(a, c: np.ndarray) -> np.ndarray:
    """``is_convex`` of ``a``'s corners ``c``; all True, unchecked, for a GraspSet (whose
    rectangles are used)."""
    return np.ones(c.shape[0], bool) if isinstance(a, GraspSet) else is_convex(c)


def _size(c: np.ndarray, mode: str) -> np.ndarray:
    """Area (exact) or lattice points (raster, int) of each quad's region."""
    return region_area(c) if mode == "exact" else piecewise(c, _lattice_points)


def _general_pairs(a: np.ndarray, b: np.ndarray, mode: str) -> np.ndarray:
    """IoU of pairs with a quad that is not convex: Σ ± over their pieces' pairs."""
    n = a.shape[0]
    pa, sa = convex_pieces(a)
    pb, sb = convex_pieces(b)
    w = sa[:, :, None] * sb[:, None, :]
    k, i, j = np.nonzero(w)
    x, y = pa[k, i], pb[k, j]
    if mode == "exact":
        part = _exact_inter(x, y, shoelace_area(x), shoelace_area(y))
    else:
        part = _raster_inter(x, y, _lattice_points(x), _lattice_points(y))
    inter = np.bincount(k, weights=w[k, i, j] * part, minlength=n)
    union = _size(a, mode) + _size(b, mode) - inter
    return _divide(inter, union)


def iou_pairs(a, b, convex_a, convex_b, mode: str, na=None, nb=None) -> np.ndarray:
    """Element-wise IoU of quads whose convexity is given: convex pairs take the fast kernel."""
    ok = convex_a & convex_b
    good = slice(None) if ok.all() else np.flatnonzero(ok)
    if mode == "exact":
        fast = _exact_pairs(a[good], b[good])
    else:
        na, nb = (None if v is None else v[good] for v in (na, nb))
        fast = _raster_pairs(a[good], b[good], na, nb)
    if isinstance(good, slice):
        return fast
    out = np.zeros(a.shape[0])
    out[good] = fast
    rest = np.flatnonzero(~ok)
    out[rest] = _general_pairs(a[rest], b[rest], mode)
    return out


# -- public IoU ------------------------------------------------------------------------------
def check_mode(mode: str) -> None:
    if mode not in IOU_MODES:
        raise ValueError(f"unknown iou_mode {mode!r}; known: {', '.join(IOU_MODES)}")


def iou(a, b, mode: str = "exact") -> np.ndarray:
    """Element-wise Jaccard index of N pairs: a[i] against b[i] (GraspSets or (N, 4, 2))."""
    check_mode(mode)
    ca, cb = _corners(a), _corners(b)
    if ca.shape != cb.shape:
        raise ValueError(f"iou needs as many rectangles on both sides ({len(ca)} vs {len(cb)})")
    return iou_pairs(ca, cb, _convexity(a, ca), _convexity(b, cb), mode)


def iou_matrix(a, b, mode: str = "exact") -> np.ndarray:
    """Pairwise Jaccard index, (N, M). Only pairs whose bounding circles (exact) or lattice
    bounding boxes (raster) meet are computed; the others are 0 at no cost."""
    check_mode(mode)
    ca, cb = _corners(a), _corners(b)
    out = np.zeros((ca.shape[0], cb.shape[0]))
    if out.size == 0:
        return out
    # each quad checked once here, not once per pair
    ka, kb = _convexity(a, ca), _convexity(b, cb)
    if mode == "exact":
        pa, ra = _bounding_circles(ca)
        pb, rb = _bounding_circles(cb)
        d2 = ((pa[:, None] - pb[None]) ** 2).sum(axis=-1)
        i, j = np.nonzero(d2 <= (ra[:, None] + rb[None]) ** 2)
        out[i, j] = iou_pairs(ca[i], cb[j], ka[i], kb[j], mode)
    else:
        na, nb = lattice_points(ca), lattice_points(cb)
        lo_a, hi_a = ca.min(axis=1), ca.max(axis=1)
        lo_b, hi_b = cb.min(axis=1), cb.max(axis=1)
        meet = (np.maximum(lo_a[:, None], lo_b[None]) <= np.minimum(hi_a[:, None], hi_b[None])).all(
            axis=-1
        )
        i, j = np.nonzero(meet)
        out[i, j] = iou_pairs(ca[i], cb[j], ka[i], kb[j], mode, na[i], nb[j])
    return out
