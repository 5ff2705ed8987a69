"""The rectangle metric: rotated-rectangle Jaccard index, angle difference, per-image scoring.

Rectangles are (N, 4, 2) corner arrays, (x, y) = (column, row) in pixels, or GraspSets (whose
``rect_corners``, the exact rectangles of the five parameters, are used). Two IoU modes:

- ``exact``: polygon IoU, each pair's intersection clipped (Sutherland–Hodgman against the four
  half-planes of the other rectangle) and measured with the shoelace formula, all in numpy.
  Zero-area quads give IoU 0.
- ``raster``: the GG-CNN / GR-ConvNet count. A polygon covers the integer lattice points
  (row = y, col = x) inside or on it, with row ≥ 0 and col ≥ 0 (scikit-image ≥ 0.18
  ``draw.polygon`` on a canvas that starts at 0). IoU = shared points / points of either. Lattice
  points on segments count too, so a zero-area grasp covers points here, as it does there. A
  point within ``RASTER_TOL`` (1e-9 px) of an edge counts as on it, so rounding in cos/sin does
  not flip it; scikit-image decides such points by its own rounding.

Hand-clicked quads need not be convex. A quad with a reflex corner is split along the diagonal
from that corner into two triangles; a self-crossing quad (a "bow tie") covers the two triangles
between its crossing edges and their crossing point (the region of the even-odd rule, which
scikit-image's ``draw.polygon`` fills, and the polygon ``shapely.make_valid`` makes of it). Each
such region is two convex pieces minus the segment or point they share, so both modes keep the
convex kernels: |A ∩ B| = Σ ± |piece ∩ piece|.

The match rule (docs/conventions.md §4): a predicted grasp is correct when some positive
ground truth has an angle difference (mod π) ≤ ``angle`` (inclusive, ``ANGLE_TOL`` of slack for
values given in radians) and IoU > ``iou`` (strict).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .errors import DataError
from .schema import GraspSet

IOU_THRESHOLD = 0.25
ANGLE_THRESHOLD = np.pi / 6  # 30°
ANGLE_TOL = 1e-9  # rad: 30° converted to radians still passes as "≤ 30°"
RASTER_TOL = 1e-9  # px: a lattice point this close to an edge is on it (rounding of cos/sin)
TABLE_THRESHOLDS = (0.25, 0.30, 0.35, 0.40, 0.45, 0.50)
IOU_MODES = ("exact", "raster")
GT_CORNERS = ("rect", "kept", "kept-rounded")
# what each mode's users compare against: exact, the quads as annotated; raster, GG-CNN's Cornell
# loader (each kept corner rounded to whole pixels)
DEFAULT_GT_CORNERS = {"exact": "kept", "raster": "kept-rounded"}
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


def _signed_area(c: np.ndarray) -> np.ndarray:
    """Shoelace area of (N, K, 2) polygons, positive for x→y turning (clockwise on screen)."""
    x, y = c[..., 0], c[..., 1]
    return 0.5 * (x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y).sum(axis=-1)


def _area(c: np.ndarray) -> np.ndarray:
    """Shoelace area of convex (or simple) quads, whatever the winding."""
    return np.abs(_signed_area(c))


def polygon_area(corners) -> np.ndarray:
    """Area of each quadrilateral, whatever its winding (a self-crossing one: its two lobes)."""
    return _size(_corners(corners), "exact")


def _bounding_circles(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    centre = c.mean(axis=1)
    radius = np.sqrt(((c - centre[:, None]) ** 2).sum(axis=-1).max(axis=1))
    return centre, radius


def _divide(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """num / den, 0 where den == 0 (no warning)."""
    out = np.zeros(np.broadcast(num, den).shape)
    np.divide(num, den, out=out, where=den > 0)
    return out


# -- angles ----------------------------------------------------------------------------------
def angle_diff(a, b) -> np.ndarray:
    """Difference of grasp angles (radians) modulo π, in [0, π/2]: 179° vs 1° is 2°."""
    d = np.mod(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64), np.pi)
    return np.minimum(d, np.pi - d)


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
    orient = np.sign(_signed_area(b))[:, None]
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
    area_a, area_b = _area(a), _area(b)
    inter = _exact_inter(a, b, area_a, area_b)
    return _divide(inter, area_a + area_b - inter)


# -- raster IoU ------------------------------------------------------------------------------
def _halfplanes(c: np.ndarray) -> np.ndarray:
    """(n, 4, 3) rows (A, B, C) of a convex quad: a point is inside or on it (within
    ``RASTER_TOL``) ⇔ A·x + B·y ≤ C for all four. A zero-area quad (a segment or a point) is
    taken with either winding: its two opposite edges pin the points to its line, the bounding
    box does the rest."""
    orient = np.sign(_signed_area(c))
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
    return _size(_corners(corners), "raster")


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
def _orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(q − p) × (r − p) of (..., 2) points: > 0 where p, q, r turn x→y."""
    return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
        r[..., 0] - p[..., 0]
    )


def _convex(c: np.ndarray) -> np.ndarray:
    """(n,) True where the quad is convex: its diagonals meet (each has the other two corners
    on its two sides, or on it). A convex quad taken for a dented one (rounding) only costs
    time: its pieces make the same region."""
    p0, p1, p2, p3 = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
    return (_orient(p0, p2, p1) * _orient(p0, p2, p3) <= 0) & (
        _orient(p1, p3, p0) * _orient(p1, p3, p2) <= 0
    )


def _convexity(a, c: np.ndarray) -> np.ndarray:
    """``_convex`` of ``a``'s corners ``c``; all True, unchecked, for a GraspSet (whose
    rectangles are used)."""
    return np.ones(c.shape[0], bool) if isinstance(a, GraspSet) else _convex(c)


def _pieces(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each quad as signed convex pieces: (n, 3, 4, 2) quads and (n, 3) signs, the region's
    indicator being Σ sign · piece's. A convex quad is itself (+1, then two 0s); one with a
    reflex corner r is the triangles (r, r+1, r+2) and (r, r+2, r+3) less their diagonal; a
    self-crossing one the triangles on either side of the crossing point X less X. Triangles
    repeat a corner; the diagonal is (r, r, r+2, r+2); X is four times X."""
    n = c.shape[0]
    pieces = np.repeat(c[:, None], 3, axis=1)
    sign = np.zeros((n, 3))
    sign[:, 0] = 1.0
    bad = np.flatnonzero(~_convex(c))
    if bad.size == 0:
        return pieces, sign
    q = c[bad]
    p0, p1, p2, p3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    d = [_orient(p2, p3, p0), _orient(p2, p3, p1), _orient(p0, p1, p2), _orient(p0, p1, p3)]
    cross02 = (d[0] * d[1] < 0) & (d[2] * d[3] < 0)  # edge p0p1 crosses edge p2p3
    g = [_orient(p3, p0, p1), _orient(p3, p0, p2), _orient(p1, p2, p3), _orient(p1, p2, p0)]
    cross13 = (g[0] * g[1] < 0) & (g[2] * g[3] < 0)  # edge p1p2 crosses edge p3p0
    crossing = cross02 | cross13
    # roll so that the crossing edges are p0p1 and p2p3, or the reflex corner is p0
    turn = _orient(np.roll(q, 1, axis=1), q, np.roll(q, -1, axis=1))  # at each corner
    reflex = np.argmin(turn * np.sign(_signed_area(q))[:, None], axis=1)
    shift = np.where(crossing, cross13.astype(int), reflex)
    r = q[np.arange(bad.size)[:, None], (np.arange(4)[None] + shift[:, None]) % 4]
    r0, r1, r2, r3 = r[:, 0], r[:, 1], r[:, 2], r[:, 3]
    a, b = _orient(r2, r3, r0), _orient(r2, r3, r1)
    t = (a / np.where(crossing, a - b, 1.0))[:, None]  # a, b of opposite signs where crossing
    x = r0 + t * (r1 - r0)
    lobes = np.stack([[r0, x, r3, r3], [x, r1, r2, r2], [x, x, x, x]])  # (3, 4, m, 2)
    halves = np.stack([[r0, r1, r2, r2], [r0, r2, r3, r3], [r0, r0, r2, r2]])
    tri = np.where(crossing[None, None, :, None], lobes, halves).transpose(2, 0, 1, 3)
    pieces[bad] = tri
    sign[bad] = [1.0, 1.0, -1.0]
    return pieces, sign


def _size(c: np.ndarray, mode: str) -> np.ndarray:
    """Area (exact) or lattice points (raster, int) of each quad's region."""
    each = _area if mode == "exact" else _lattice_points
    out = np.zeros(c.shape[0], np.float64 if mode == "exact" else np.int64)
    ok = _convex(c)
    if ok.all():
        return each(c)
    out[ok] = each(c[ok])
    p, sign = _pieces(c[~ok])
    out[~ok] = (sign * each(p.reshape(-1, 4, 2)).reshape(sign.shape)).sum(axis=1)
    return out


def _general_pairs(a: np.ndarray, b: np.ndarray, mode: str) -> np.ndarray:
    """IoU of pairs with a quad that is not convex: Σ ± over their pieces' pairs."""
    n = a.shape[0]
    pa, sa = _pieces(a)
    pb, sb = _pieces(b)
    w = sa[:, :, None] * sb[:, None, :]
    k, i, j = np.nonzero(w)
    x, y = pa[k, i], pb[k, j]
    if mode == "exact":
        part = _exact_inter(x, y, _area(x), _area(y))
    else:
        part = _raster_inter(x, y, _lattice_points(x), _lattice_points(y))
    inter = np.bincount(k, weights=w[k, i, j] * part, minlength=n)
    union = _size(a, mode) + _size(b, mode) - inter
    return _divide(inter, union)


def _pairs(a, b, convex_a, convex_b, mode: str, na=None, nb=None) -> np.ndarray:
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
def _check_mode(mode: str) -> None:
    if mode not in IOU_MODES:
        raise ValueError(f"unknown iou_mode {mode!r}; known: {', '.join(IOU_MODES)}")


def iou(a, b, mode: str = "exact") -> np.ndarray:
    """Element-wise Jaccard index of N pairs: a[i] against b[i] (GraspSets or (N, 4, 2))."""
    _check_mode(mode)
    ca, cb = _corners(a), _corners(b)
    if ca.shape != cb.shape:
        raise ValueError(f"iou needs as many rectangles on both sides ({len(ca)} vs {len(cb)})")
    return _pairs(ca, cb, _convexity(a, ca), _convexity(b, cb), mode)


def iou_matrix(a, b, mode: str = "exact") -> np.ndarray:
    """Pairwise Jaccard index, (N, M). Only pairs whose bounding circles (exact) or lattice
    bounding boxes (raster) meet are computed; the others are 0 at no cost."""
    _check_mode(mode)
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
        out[i, j] = _pairs(ca[i], cb[j], ka[i], kb[j], mode)
    else:
        na, nb = lattice_points(ca), lattice_points(cb)
        lo_a, hi_a = ca.min(axis=1), ca.max(axis=1)
        lo_b, hi_b = cb.min(axis=1), cb.max(axis=1)
        meet = (np.maximum(lo_a[:, None], lo_b[None]) <= np.minimum(hi_a[:, None], hi_b[None])).all(
            axis=-1
        )
        i, j = np.nonzero(meet)
        out[i, j] = _pairs(ca[i], cb[j], ka[i], kb[j], mode, na[i], nb[j])
    return out


def matches(
    pred: GraspSet,
    gt: GraspSet,
    iou_threshold: float = IOU_THRESHOLD,
    angle_threshold: float = ANGLE_THRESHOLD,
    mode: str = "exact",
) -> np.ndarray:
    """(N,) bool: whether each predicted grasp matches some positive grasp of ``gt``."""
    pos = gt.positives()
    if len(pred) == 0 or len(pos) == 0:
        return np.zeros(len(pred), dtype=bool)
    ok = angle_diff(pred.theta[:, None], pos.theta[None]) <= angle_threshold + ANGLE_TOL
    return (ok & (iou_matrix(pred, pos, mode) > iou_threshold)).any(axis=1)


# -- scoring ---------------------------------------------------------------------------------
@dataclass
class ScoreReport:
    """Per-image results (arrays in ground-truth order) and the rule that produced them.

    ``top1_iou`` is the best IoU of the top-ranked prediction against any positive ground
    truth (any angle) and ``top1_angle_error`` its angle difference to that ground truth
    (ties, e.g. no overlap at all, go to the nearest centre); NaN where there is no prediction
    or no positive ground truth. ``match_iou`` is the best IoU among angle-matching pairs of
    the top-k predictions (0 when none), so "correct at threshold t" is ``match_iou > t``.
    ``first_correct`` is the 1-based rank of the first correct prediction, 0 when none.
    """

    ids: list[str]
    n_gt: np.ndarray
    n_pred: np.ndarray
    correct: np.ndarray
    top1_iou: np.ndarray
    top1_angle_error: np.ndarray
    match_iou: np.ndarray
    first_correct: np.ndarray
    iou_threshold: float
    angle_threshold: float
    top_k: int | None
    iou_mode: str
    gt_corners: str = "rect"
    table_thresholds: tuple[float, ...] = TABLE_THRESHOLDS
    extra: dict = field(default_factory=dict)

    @property
    def images(self) -> int:
        return len(self.ids)

    @property
    def n_correct(self) -> int:
        return int(self.correct.sum())

    @property
    def accuracy(self) -> float:
        return self.n_correct / self.images if self.images else float("nan")

    @property
    def missing(self) -> list[str]:
        """Ground-truth images without any prediction (each counted as a failure)."""
        return [i for i, n in zip(self.ids, self.n_pred, strict=True) if n == 0]

    @property
    def no_positive(self) -> list[str]:
        """Ground-truth images without a positive grasp (they cannot be correct)."""
        return [i for i, n in zip(self.ids, self.n_gt, strict=True) if n == 0]

    def accuracy_at(self, thresholds: Sequence[float] | None = None) -> dict[float, float]:
        """Accuracy at other IoU thresholds (same angle rule and top-k)."""
        ts = self.table_thresholds if thresholds is None else thresholds
        if not self.images:
            return {float(t): float("nan") for t in ts}
        return {float(t): float((self.match_iou > t).mean()) for t in ts}

    def mean_top1_iou(self) -> float:
        v = self.top1_iou[np.isfinite(self.top1_iou)]
        return float(v.mean()) if v.size else float("nan")

    def mean_top1_angle_error(self) -> float:
        """Radians."""
        v = self.top1_angle_error[np.isfinite(self.top1_angle_error)]
        return float(v.mean()) if v.size else float("nan")


def rank_order(score: np.ndarray) -> np.ndarray:
    """Indices from best to worst: higher score first, NaN scores last, ties in file order."""
    s = np.asarray(score, dtype=np.float64)
    return np.argsort(np.where(np.isnan(s), np.inf, -s), kind="stable")


def _gt_shapes(g: GraspSet, how: str) -> tuple[GraspSet, np.ndarray]:
    """The ground truth as scored and its corners. "kept-rounded" rebuilds every grasp from
    its rounded corners (its angle too, as GG-CNN's loader does); np.round rounds half to even,
    as Python's round() there does."""
    if how == "rect":
        return g, g.rect_corners
    if how == "kept-rounded":
        g = g.with_corners(np.round(g.corners))
    return g, g.corners


def score(
    gt: Mapping[str, GraspSet],
    preds: Mapping[str, GraspSet],
    iou_threshold: float = IOU_THRESHOLD,
    angle_threshold: float = ANGLE_THRESHOLD,
    top_k: int | None = 1,
    iou_mode: str = "exact",
    gt_corners: str | None = None,
    table_thresholds: Sequence[float] = TABLE_THRESHOLDS,
) -> ScoreReport:
    """Score ``preds`` (image id → predicted grasps) against ``gt`` (image id → ground truth).

    Predictions are ranked by ``score`` (NaN last, ties in their given order); the best
    ``top_k`` (None: all) of each image are tried against its positive ground truths. Every
    ground-truth image counts, with or without predictions. ``gt_corners``: "rect" (the five
    parameters' rectangles), "kept" (the corners as read) or "kept-rounded" (rounded to integer
    pixels, as the GG-CNN family's Cornell loader does); None: ``DEFAULT_GT_CORNERS`` of the
    mode. A prediction id that is not in ``gt`` is a DataError.
    """
    _check_mode(iou_mode)
    gt_corners = DEFAULT_GT_CORNERS[iou_mode] if gt_corners is None else gt_corners
    if gt_corners not in GT_CORNERS:
        raise ValueError(f"unknown gt_corners {gt_corners!r}; known: {', '.join(GT_CORNERS)}")
    if top_k is not None and top_k < 1:
        raise ValueError("top_k must be at least 1 (or None for all)")
    unknown = [k for k in preds if k not in gt]
    if unknown:
        raise DataError(f"prediction for image {unknown[0]!r} that is not in the ground truth")
    ids = list(gt)
    n_img = len(ids)

    pos_sets = [gt[i].positives() for i in ids]
    pred_sets = []
    for i in ids:
        p = preds.get(i)
        if p is None or len(p) == 0:
            pred_sets.append(GraspSet.empty())
            continue
        order = rank_order(p.score)
        pred_sets.append(p[order if top_k is None else order[:top_k]])
    n_gt = np.array([len(g) for g in pos_sets], dtype=np.int64)
    n_used = np.array([len(p) for p in pred_sets], dtype=np.int64)
    n_pred = np.array([len(preds.get(i, ())) for i in ids], dtype=np.int64)

    P = GraspSet.concat(pred_sets)
    G = GraspSet.concat(pos_sets)
    G, gc = _gt_shapes(G, gt_corners)
    pc = P.rect_corners
    g_convex = np.ones(len(G), bool) if gt_corners == "rect" else _convex(gc)

    # every (prediction, positive ground truth) pair of every image, without a Python loop
    n_pairs = n_used * n_gt
    img = np.repeat(np.arange(n_img), n_pairs)
    pair_start = np.concatenate([[0], np.cumsum(n_pairs)[:-1]]) if n_img else np.zeros(0, int)
    within = np.arange(img.size) - pair_start[img]
    p_local = within // np.maximum(n_gt[img], 1)
    g_local = within % np.maximum(n_gt[img], 1)
    p_start = np.concatenate([[0], np.cumsum(n_used)[:-1]]) if n_img else np.zeros(0, int)
    g_start = np.concatenate([[0], np.cumsum(n_gt)[:-1]]) if n_img else np.zeros(0, int)
    pi = p_start[img] + p_local
    gi = g_start[img] + g_local

    ious = _pairs(pc[pi], gc[gi], np.ones(pi.size, bool), g_convex[gi], iou_mode)
    adiff = angle_diff(P.theta[pi], G.theta[gi])
    ok = adiff <= angle_threshold + ANGLE_TOL

    match_iou = np.zeros(n_img)
    np.maximum.at(match_iou, img[ok], ious[ok])
    correct = match_iou > iou_threshold
    hit = ok & (ious > iou_threshold)
    first = np.full(n_img, np.iinfo(np.int64).max)
    np.minimum.at(first, img[hit], p_local[hit] + 1)
    first = np.where(first == np.iinfo(np.int64).max, 0, first)

    # top-1 prediction: best IoU at any angle, and the angle error to that ground truth
    top1_iou = np.full(n_img, np.nan)
    top1_err = np.full(n_img, np.nan)
    t = np.flatnonzero(p_local == 0)
    if t.size:
        dist = np.hypot(P.x[pi[t]] - G.x[gi[t]], P.y[pi[t]] - G.y[gi[t]])
        order = np.lexsort((dist, -ious[t], img[t]))
        t = t[order]
        first_of_img = np.concatenate([[True], img[t][1:] != img[t][:-1]])
        best = t[first_of_img]
        top1_iou[img[best]] = ious[best]
        top1_err[img[best]] = adiff[best]

    return ScoreReport(
        ids=ids,
        n_gt=n_gt,
        n_pred=n_pred,
        correct=correct,
        top1_iou=top1_iou,
        top1_angle_error=top1_err,
        match_iou=match_iou,
        first_correct=first,
        iou_threshold=float(iou_threshold),
        angle_threshold=float(angle_threshold),
        top_k=top_k,
        iou_mode=iou_mode,
        gt_corners=gt_corners,
        table_thresholds=tuple(float(x) for x in table_thresholds),
    )
