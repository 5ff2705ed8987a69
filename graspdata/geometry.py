"""Quad geometry: the five parameters ↔ four corners, "is this quad a rectangle", areas, and the
split of a quad that is not convex into convex pieces. (N, 4, 2) corner arrays throughout.

The rectangle formula (docs/conventions.md §1): x right, y down; ``w`` is the length of the first
edge p0→p1, ``h`` that of p1→p2, ``theta`` the direction of p0→p1. From the parameters,
p0, p1, p2, p3 = c − u − v, c + u − v, c + u + v, c − u + v with u = w/2 · (cos θ, sin θ) and
v = h/2 · (−sin θ, cos θ) (the LabelImg2 / roLabelImg formula); from corners, the centre is the
corner mean, w and θ come from p0→p1 and h from p1→p2 (the first-edge rule).

Hand-clicked quads need not be convex. One with a reflex corner is split along the diagonal from
that corner into two triangles; a self-crossing one (a "bow tie") is the two triangles between
its crossing edges and their crossing point (the region of the even-odd rule, which
scikit-image's ``draw.polygon`` fills and ``shapely.make_valid`` makes of it). Each such region
is two convex pieces minus the segment or point they share, so any measure known for convex
quads (area, lattice points) extends to it: :func:`piecewise`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

RECT_TOL = 1e-6  # px: a quad whose corners are all this close to its rectangle is a rectangle


def wrap_pi(theta: np.ndarray | float) -> np.ndarray:
    """Fold angles into [0, π): θ and θ + π are the same grasp."""
    t = np.mod(np.asarray(theta, dtype=np.float64), np.pi)
    # np.mod can return π itself for tiny negative inputs; fold that back to 0.
    return np.where(t >= np.pi, 0.0, t)


# -- parameters ↔ corners ---------------------------------------------------------------------
_SIGN_U = np.array([-1.0, 1.0, 1.0, -1.0])  # corner k's sign of u (along) and v (across)
_SIGN_V = np.array([-1.0, -1.0, 1.0, 1.0])


def corners_from_params(
    x: np.ndarray, y: np.ndarray, w: np.ndarray, h: np.ndarray, theta: np.ndarray
) -> np.ndarray:
    """(N,) parameter arrays → (N, 4, 2) corners p0..p3 (docs/conventions.md §1)."""
    x, y, w, h, theta = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (x, y, w, h, theta))
    cos, sin = np.cos(theta), np.sin(theta)
    ux, uy, vx, vy = cos * (w / 2), sin * (w / 2), -sin * (h / 2), cos * (h / 2)
    same = x.shape == y.shape == ux.shape  # the usual case; broadcast_shapes costs µs
    out = np.empty((*(x.shape if same else np.broadcast_shapes(x.shape, y.shape, ux.shape)), 4, 2))
    # p_k = (c ± u) ± v: the very floats of c - u - v, c + u - v, ... (a sign is exact)
    out[:, :, 0] = x[:, None] + _SIGN_U * ux[:, None] + _SIGN_V * vx[:, None]
    out[:, :, 1] = y[:, None] + _SIGN_U * uy[:, None] + _SIGN_V * vy[:, None]
    return out


def params_from_corners(corners: np.ndarray) -> tuple[np.ndarray, ...]:
    """(N, 4, 2) corners → (x, y, w, h, theta): centre = mean, first-edge rule for w and θ."""
    c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    centre = c.mean(axis=1)
    e0 = c[:, 1] - c[:, 0]
    e1 = c[:, 2] - c[:, 1]
    w = np.hypot(e0[:, 0], e0[:, 1])
    h = np.hypot(e1[:, 0], e1[:, 1])
    theta = wrap_pi(np.arctan2(e0[:, 1], e0[:, 0]))
    return centre[:, 0], centre[:, 1], w, h, theta


# -- is it a rectangle ------------------------------------------------------------------------
def _first_edge_frame(c: np.ndarray) -> tuple[np.ndarray, ...]:
    """Centre, half-edge vector a = w/2 along p0→p1, half-edge vector b = h/2 across it (to
    the left of p0→p1, +90° from +x towards +y) and the side (±1) p1→p2 actually turns to.
    A zero-length first edge is taken along +x."""
    centre = c.mean(axis=1)
    e0, e1 = c[:, 1] - c[:, 0], c[:, 2] - c[:, 1]
    w = np.linalg.norm(e0, axis=-1)
    h = np.linalg.norm(e1, axis=-1)
    u = np.divide(e0, w[:, None], out=np.tile([1.0, 0.0], (len(c), 1)), where=w[:, None] > 0)
    n = np.stack([-u[:, 1], u[:, 0]], axis=-1)
    side = np.where((e1 * n).sum(axis=-1) < 0, -1.0, 1.0)
    return centre, u * (w / 2)[:, None], n * (h / 2)[:, None], side


def _rectangle(centre: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack([centre - a - b, centre + a - b, centre + a + b, centre - a + b], axis=1)


def first_edge_rectangles(corners: np.ndarray) -> np.ndarray:
    """The exact rectangle each quad's first-edge rule describes, keeping the quad's winding
    (unlike :func:`corners_from_params`, which always winds one way: a mirrored grasp keeps its
    mirror)."""
    c = np.asarray(corners, dtype=np.float64)
    centre, a, b, side = _first_edge_frame(c)
    return _rectangle(centre, a, b * side[:, None])


def rect_deviation(corners: np.ndarray) -> np.ndarray:
    """(N,) px: how far each quad is from the rectangle its first-edge rule describes — the
    largest corner distance to that rectangle, for the nearer of the two windings (a clockwise
    or counter-clockwise rectangle is 0)."""
    c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    if len(c) == 0:
        return np.zeros(0)
    centre, a, b, _ = _first_edge_frame(c)
    devs = [np.linalg.norm(c - _rectangle(centre, a, s * b), axis=2).max(axis=1) for s in (1, -1)]
    return np.minimum(*devs)


def is_rectangle(corners: np.ndarray, tol: float = RECT_TOL) -> np.ndarray:
    """(N,) bool: the quad is a rectangle (either winding) within ``tol`` px at every corner."""
    return rect_deviation(corners) <= tol


# -- areas and convexity ----------------------------------------------------------------------
def signed_area(c: np.ndarray) -> np.ndarray:
    """Shoelace area of (N, K, 2) polygons, positive for x→y turning (clockwise on screen)."""
    x, y = c[..., 0], c[..., 1]
    return 0.5 * (x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y).sum(axis=-1)


def shoelace_area(c: np.ndarray) -> np.ndarray:
    """|shoelace| of (N, K, 2) polygons, whatever the winding: the area of a convex (or simple)
    one; for a self-crossing quad the difference of its two lobes (see :func:`region_area`)."""
    return np.abs(signed_area(c))


def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(q − p) × (r − p) of (..., 2) points: > 0 where p, q, r turn x→y."""
    return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
        r[..., 0] - p[..., 0]
    )


def is_convex(c: np.ndarray) -> np.ndarray:
    """(n,) True where the quad is convex: its diagonals meet (each has the other two corners
    on its two sides, or on it). A convex quad taken for a dented one (rounding) only costs
    time: its pieces make the same region."""
    p0, p1, p2, p3 = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
    return (orient(p0, p2, p1) * orient(p0, p2, p3) <= 0) & (
        orient(p1, p3, p0) * orient(p1, p3, p2) <= 0
    )


def convex_pieces(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each quad as signed convex pieces: (n, 3, 4, 2) quads and (n, 3) signs, the region's
    indicator being Σ sign · piece's. A convex quad is itself (+1, then two 0s); one with a
    reflex corner r is the triangles (r, r+1, r+2) and (r, r+2, r+3) less their diagonal; a
    self-crossing one the triangles on either side of the crossing point X less X. Triangles
    repeat a corner; the diagonal is (r, r, r+2, r+2); X is four times X."""
    n = c.shape[0]
    pieces = np.repeat(c[:, None], 3, axis=1)
    sign = np.zeros((n, 3))
    sign[:, 0] = 1.0
    bad = np.flatnonzero(~is_convex(c))
    if bad.size == 0:
        return pieces, sign
    q = c[bad]
    p0, p1, p2, p3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    d = [orient(p2, p3, p0), orient(p2, p3, p1), orient(p0, p1, p2), orient(p0, p1, p3)]
    cross02 = (d[0] * d[1] < 0) & (d[2] * d[3] < 0)  # edge p0p1 crosses edge p2p3
    g = [orient(p3, p0, p1), orient(p3, p0, p2), orient(p1, p2, p3), orient(p1, p2, p0)]
    cross13 = (g[0] * g[1] < 0) & (g[2] * g[3] < 0)  # edge p1p2 crosses edge p3p0
    crossing = cross02 | cross13
    # roll so that the crossing edges are p0p1 and p2p3, or the reflex corner is p0
    turn = orient(np.roll(q, 1, axis=1), q, np.roll(q, -1, axis=1))  # at each corner
    reflex = np.argmin(turn * np.sign(signed_area(q))[:, None], axis=1)
    shift = np.where(crossing, cross13.astype(int), reflex)
    r = q[np.arange(bad.size)[:, None], (np.arange(4)[None] + shift[:, None]) % 4]
    r0, r1, r2, r3 = r[:, 0], r[:, 1], r[:, 2], r[:, 3]
    a, b = orient(r2, r3, r0), orient(r2, r3, r1)
    t = (a / np.where(crossing, a - b, 1.0))[:, None]  # a, b of opposite signs where crossing
    x = r0 + t * (r1 - r0)
    lobes = np.stack([[r0, x, r3, r3], [x, r1, r2, r2], [x, x, x, x]])  # (3, 4, m, 2)
    halves = np.stack([[r0, r1, r2, r2], [r0, r2, r3, r3], [r0, r0, r2, r2]])
    tri = np.where(crossing[None, None, :, None], lobes, halves).transpose(2, 0, 1, 3)
    pieces[bad] = tri
    sign[bad] = [1.0, 1.0, -1.0]
    return pieces, sign


def piecewise(c: np.ndarray, measure: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """(n,) ``measure`` of each quad's region, ``measure`` being an additive measure of convex
    quads (area, lattice points): convex quads are measured directly, the others as
    Σ sign · measure over :func:`convex_pieces`."""
    ok = is_convex(c)
    if ok.all():
        return measure(c)
    direct = measure(c[ok])
    p, sign = convex_pieces(c[~ok])
    split = (sign * measure(p.reshape(-1, 4, 2)).reshape(sign.shape)).sum(axis=1)
    out = np.zeros(c.shape[0], direct.dtype)
    out[ok] = direct
    out[~ok] = split
    return out


def region_area(c: np.ndarray) -> np.ndarray:
    """Area of each quad's region (a self-crossing one: the sum of its two lobes)."""
    return piecewise(c, shoelace_area)
