"""Training targets for one image, in numpy: Gaussian centre heatmap, and the offset, size and
angle to regress at each centre cell.

Coordinates: a grasp centre (x, y) in input pixels lies in output cell (⌊x/s⌋, ⌊y/s⌋) with
offset (x/s − ⌊x/s⌋, y/s − ⌊y/s⌋); sizes are w/s, h/s (s = stride 4); the angle target is θ
(``theta``) or (cos 2θ, sin 2θ) (``sincos``). One grasp per cell: when several positive grasps
fall in the same cell (Jacquard repeats a grasp with several jaw sizes) the first one is kept.
Negative grasps are not targets. Centres outside the map are dropped.

``regression="gaussian"`` also supervises size and angle at every cell of each grasp's
Gaussian, weighted by its value there (the grasp whose Gaussian is highest owns a cell), as
TTFNet does (Liu et al., "Training-Time-Friendly Network for Real-Time Object Detection",
AAAI 2020): some 25 supervised cells a grasp instead of one. The offset stays at the centre
cell (elsewhere it would leave [0, 1)); decoding still reads the peak's cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..schema import GraspSet


@dataclass(frozen=True)
class TargetConfig:
    stride: int = 4
    max_objects: int = 256
    min_overlap: float = 0.7
    min_radius: int = 1
    angle_encoding: str = "theta"
    regression: str = "centre"  # or "gaussian": size and angle over each grasp's Gaussian


def gaussian_radius(w: np.ndarray, h: np.ndarray, min_overlap: float = 0.7) -> np.ndarray:
    """Largest corner shift r keeping IoU ≥ ``min_overlap`` with the (w, h) box, over CornerNet's
    three cases, with the quadratics solved exactly (smaller root):

    - both corners shifted diagonally by r: (w−r)(h−r)(1+o) ≥ 2o·wh
      → r² − (w+h)r + wh(1−o)/(1+o) ≥ 0;
    - box shrunk by r each side: (w−2r)(h−2r) ≥ o·wh → 4r² − 2(w+h)r + (1−o)wh ≥ 0;
    - box grown by r each side: wh ≥ o(w+2r)(h+2r) → 4o·r² + 2o(w+h)r − (1−o)wh ≤ 0.
    """
    w, h, o = np.asarray(w, np.float64), np.asarray(h, np.float64), min_overlap
    s = w + h
    r1 = (s - np.sqrt(np.maximum(s**2 - 4 * w * h * (1 - o) / (1 + o), 0))) / 2
    r2 = (2 * s - np.sqrt(np.maximum(4 * s**2 - 16 * (1 - o) * w * h, 0))) / 8
    r3 = (-2 * o * s + np.sqrt(4 * o**2 * s**2 + 16 * o * (1 - o) * w * h)) / (8 * o)
    return np.minimum(np.minimum(r1, r2), r3)


def draw_gaussians(
    hm: np.ndarray, cx: np.ndarray, cy: np.ndarray, radius: np.ndarray
) -> np.ndarray | None:
    """Splat exp(−d²/2σ²), σ = (2r+1)/6, at integer centres into ``hm`` (H, W), keeping the max
    where they overlap. Vectorised over grasps with one window of the largest diameter.
    Returns the owner of each cell (H, W): the first grasp whose value there is the max, −1
    outside every Gaussian (None when there is no grasp)."""
    if len(cx) == 0:
        return None
    H, W = hm.shape
    rmax = int(radius.max())
    d = np.arange(-rmax, rmax + 1)
    dy, dx = np.meshgrid(d, d, indexing="ij")  # (D, D)
    sigma = (2 * radius + 1) / 6.0
    val = np.exp(-(dx[None] ** 2 + dy[None] ** 2) / (2 * sigma[:, None, None] ** 2))
    r = radius[:, None, None]
    inside = (np.abs(dx[None]) <= r) & (np.abs(dy[None]) <= r)
    px = cx[:, None, None] + dx[None]
    py = cy[:, None, None] + dy[None]
    ok = inside & (px >= 0) & (px < W) & (py >= 0) & (py < H)
    py, px, v = py[ok], px[ok], val[ok].astype(hm.dtype)
    np.maximum.at(hm, (py, px), v)
    k = np.broadcast_to(np.arange(len(cx))[:, None, None], ok.shape)[ok]
    top = v == hm[py, px]
    owner = np.full((H, W), len(cx), np.int64)
    np.minimum.at(owner, (py[top], px[top]), k[top])
    owner[owner == len(cx)] = -1
    return owner


def encode_angle(theta: np.ndarray, encoding: str) -> np.ndarray:
    theta = np.asarray(theta, np.float64)
    if encoding == "theta":
        return theta[:, None]
    return np.stack([np.cos(2 * theta), np.sin(2 * theta)], axis=1)


def build_targets(grasps: GraspSet, out_size: tuple[int, int], cfg: TargetConfig) -> dict:
    """Targets for grasps in input pixels. ``out_size`` = (W, H) of the output map.

    Returns numpy arrays: ``hm`` (1, H, W) float32, ``ind`` (K,) int64 (y·W + x), ``mask`` (K,)
    float32, ``off`` (K, 2), ``size`` (K, 2), ``angle`` (K, 1|2) float32; with ``gaussian``
    regression also ``reg_w`` (1, H, W), ``size_map`` (2, H, W) and ``angle_map`` (1|2, H, W).
    """
    Wo, Ho = out_size
    K, s = cfg.max_objects, cfg.stride
    g = grasps[grasps.label] if len(grasps) else grasps
    cx, cy = g.x / s, g.y / s
    ix, iy = np.floor(cx).astype(np.int64), np.floor(cy).astype(np.int64)
    keep = (ix >= 0) & (ix < Wo) & (iy >= 0) & (iy < Ho) & (g.w > 0) & (g.h > 0)
    cell = iy * Wo + ix
    first = np.zeros(len(g), bool)
    if keep.any():
        _, pos = np.unique(cell[keep], return_index=True)
        first[np.flatnonzero(keep)[np.sort(pos)]] = True
    sel = np.flatnonzero(first)[:K]
    n = len(sel)
    w, h = g.w[sel] / s, g.h[sel] / s
    radius = np.maximum(np.floor(gaussian_radius(w, h, cfg.min_overlap)), cfg.min_radius)
    hm = np.zeros((Ho, Wo), np.float32)
    owner = draw_gaussians(hm, ix[sel], iy[sel], radius.astype(np.int64))
    a = 1 if cfg.angle_encoding == "theta" else 2
    t: dict[str, np.ndarray] = {
        "hm": hm[None],
        "ind": np.zeros(K, np.int64),
        "mask": np.zeros(K, np.float32),
        "off": np.zeros((K, 2), np.float32),
        "size": np.zeros((K, 2), np.float32),
        "angle": np.zeros((K, a), np.float32),
    }
    t["ind"][:n] = cell[sel]
    t["mask"][:n] = 1
    t["off"][:n] = np.stack([cx[sel] - ix[sel], cy[sel] - iy[sel]], axis=1)
    t["size"][:n] = np.stack([w, h], axis=1)
    t["angle"][:n] = encode_angle(g.theta[sel], cfg.angle_encoding)
    if cfg.regression == "gaussian":
        t.update(dense_targets(hm, owner, t["size"][:n], t["angle"][:n]))
    return t


def dense_targets(
    hm: np.ndarray, owner: np.ndarray | None, size: np.ndarray, angle: np.ndarray
) -> dict[str, np.ndarray]:
    """``reg_w`` (1, H, W): the heatmap itself (at each cell the highest Gaussian value of any
    grasp, 0 outside them all), and each cell's owner's ``size_map`` (2, H, W) and
    ``angle_map`` (A, H, W); ``owner`` as :func:`draw_gaussians` returns it."""
    H, W = hm.shape
    size_map = np.zeros((2, H, W), np.float32)
    angle_map = np.zeros((angle.shape[1], H, W), np.float32)
    if owner is not None:
        has = owner >= 0
        size_map[:, has] = size[owner[has]].T
        angle_map[:, has] = angle[owner[has]].T
    return {"reg_w": hm[None].copy(), "size_map": size_map, "angle_map": angle_map}
