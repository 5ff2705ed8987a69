"""From a planar grasp (a rectangle in image pixels) and a depth image to a gripper pose.

Pinhole camera, OpenCV frame (x right, y down, z forward along the optical axis), pixel
centres at integer coordinates (the frame of the grasp schema and of OpenCV calibration).
For each grasp:

- ``depth``: the **median** of the valid depth values (finite and > 0, after ``depth_scale``)
  at the pixels whose centres lie inside the rectangle (the centre's own pixel for a rectangle
  too thin to cover a pixel centre). Holes and the background around a thin
  object pull a mean, not a median; a rectangle with no valid pixel has no pose (``reason``
  says why). With ``depth_kind="range"`` (distance from the camera centre, as GG-CNN's Cornell
  depth images store it) each pixel's range is first turned into its z along its own ray.
- ``position``: the centre back-projected at that depth, X = (x − cx)·Z/fx, Y = (y − cy)·Z/fy.
- orientation: the approach is the optical axis (0, 0, 1); the closing axis is the image
  direction θ (p0→p1) carried to the plane Z = const, (cos θ / fx, sin θ / fy, 0) normalised;
  ``yaw`` is its angle from the camera x axis towards y (θ itself when fx = fy), in [0, π).
  ``rotation`` has the columns (closing axis, jaw axis = approach × closing, approach).
- ``width``: the opening w measured on that plane: w·Z·‖(cos θ / fx, sin θ / fy)‖ metres. On a
  tilted surface the jaws travel further than this (it is the projection parallel to the image).

A 4×4 camera-to-base transform T (p_base = T · p_cam, e.g. a hand–eye calibration result)
moves position and rotation into the robot's base frame; ``yaw`` stays the camera-frame angle.
The depth image must be registered to the colour image the grasps were found in.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DataError
from .schema import GraspSet

DEPTH_KINDS = ("z", "range")
#: Reasons a grasp gets no pose.
NO_DEPTH = "no valid depth inside the rectangle"
OUTSIDE = "rectangle outside the depth image"
#: Largest translation (metres) of a camera-to-base transform.
MAX_TRANSLATION = 1e6
NOT_FINITE = "pose not finite (extreme intrinsics, depth or transform)"
#: Largest number of (grasp, pixel) cells gathered at once.
_CHUNK_CELLS = 4_000_000


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels; depth in metres = stored value × ``depth_scale``.
    ``size`` (width, height), when given, is checked against the depth image."""

    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale: float = 1.0
    depth_kind: str = "z"
    size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "depth_scale"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v}")
        if not (math.isfinite(self.cx) and math.isfinite(self.cy)):
            raise ValueError("cx and cy must be finite numbers")
        if self.depth_kind not in DEPTH_KINDS:
            raise ValueError(
                f"depth must be one of {', '.join(DEPTH_KINDS)}, not {self.depth_kind!r}"
            )


@dataclass(frozen=True)
class Poses:
    """One row a grasp. Rows without a pose (``valid`` False) hold NaN and a ``reason``."""

    position: np.ndarray  # (N, 3) metres
    rotation: np.ndarray  # (N, 3, 3) columns: closing axis, jaw axis, approach
    yaw: np.ndarray  # (N,) radians, camera frame, [0, π)
    width: np.ndarray  # (N,) metres
    depth: np.ndarray  # (N,) metres, the median z inside the rectangle
    reason: np.ndarray  # (N,) object: "" where valid
    frame: str = "camera"

    @property
    def valid(self) -> np.ndarray:
        return self.reason == ""

    def __len__(self) -> int:
        return len(self.reason)

    def to_json(self, i: int) -> dict | None:
        """The ``pose`` object of grasp ``i`` (see docs/train.md), or None."""
        if not self.valid[i]:
            return None
        r = self.rotation[i]
        return {
            "frame": self.frame,
            "position": [float(v) for v in self.position[i]],
            "rotation": [[float(v) for v in row] for row in r],
            "approach": [float(v) for v in r[:, 2]],
            "closing": [float(v) for v in r[:, 0]],
            "yaw": float(self.yaw[i]),
            "width": float(self.width[i]),
            "depth": float(self.depth[i]),
        }


def median_depth(
    grasps: GraspSet, depth: np.ndarray, K: Intrinsics
) -> tuple[np.ndarray, np.ndarray]:
    """(N,) median valid z (metres, NaN where none) at the pixel centres inside each grasp's
    rectangle (the centre's pixel where the rectangle covers no pixel centre), and (N,) the
    number of those pixels inside the image."""
    d = np.asarray(depth, np.float64)
    H, W = d.shape
    z = d * K.depth_scale
    if K.depth_kind == "range":
        u = (np.arange(W) - K.cx) / K.fx
        v = (np.arange(H) - K.cy) / K.fy
        z = z / np.sqrt(1.0 + u[None] ** 2 + v[:, None] ** 2)
    z = np.where(np.isfinite(z) & (z > 0), z, np.nan)
    n = len(grasps)
    med, covered = np.full(n, np.nan), np.zeros(n, np.int64)
    if not n:
        return med, covered
    corners = grasps.rect_corners
    lo = np.clip(np.ceil(corners.min(axis=1)), 0, [W, H]).astype(np.int64)  # (N, 2) x, y
    hi = np.clip(np.floor(corners.max(axis=1)) + 1, 0, [W, H]).astype(np.int64)
    ext = np.maximum(hi - lo, 0)
    u_dir = np.stack([np.cos(grasps.theta), np.sin(grasps.theta)], axis=1)
    v_dir = np.stack([-u_dir[:, 1], u_dir[:, 0]], axis=1)
    centre = np.stack([grasps.x, grasps.y], axis=1)
    tol = 1e-9 * np.maximum(1.0, np.abs(centre).max(axis=1))
    start = 0
    while start < n:  # chunks of grasps whose padded pixel boxes fit _CHUNK_CELLS
        stop = start + 1
        while (
            stop < n
            and (stop + 1 - start) * ext[start : stop + 1].prod(axis=1).max() <= _CHUNK_CELLS
        ):
            stop += 1
        sl = slice(start, stop)
        bw, bh = max(int(ext[sl, 0].max()), 1), max(int(ext[sl, 1].max()), 1)
        xs = lo[sl, 0, None] + np.arange(bw)  # (n, bw)
        ys = lo[sl, 1, None] + np.arange(bh)  # (n, bh)
        in_box = (xs < hi[sl, 0, None])[:, None, :] & (ys < hi[sl, 1, None])[:, :, None]
        dx = xs[:, None, :] - centre[sl, 0, None, None]
        dy = ys[:, :, None] - centre[sl, 1, None, None]
        a = dx * u_dir[sl, 0, None, None] + dy * u_dir[sl, 1, None, None]
        b = dx * v_dir[sl, 0, None, None] + dy * v_dir[sl, 1, None, None]
        t = tol[sl, None, None]
        inside = (
            in_box
            & (np.abs(a) <= grasps.w[sl, None, None] / 2 + t)
            & (np.abs(b) <= grasps.h[sl, None, None] / 2 + t)
        )
        vals = z[np.minimum(ys, H - 1)[:, :, None], np.minimum(xs, W - 1)[:, None, :]]
        vals = np.where(inside, vals, np.nan).reshape(stop - start, -1)
        covered[sl] = inside.reshape(stop - start, -1).sum(axis=1)
        some = np.isfinite(vals).any(axis=1)
        if some.any():
            med[np.arange(start, stop)[some]] = np.nanmedian(vals[some], axis=1)
        start = stop
    # A rectangle narrower than a pixel may cover no pixel centre: use the centre's pixel.
    ci, cj = np.rint(grasps.x).astype(np.int64), np.rint(grasps.y).astype(np.int64)
    tiny = (covered == 0) & (ci >= 0) & (ci < W) & (cj >= 0) & (cj < H)
    covered[tiny] = 1
    med[tiny] = z[cj[tiny], ci[tiny]]
    return med, covered


def grasp_poses(
    grasps: GraspSet,
    depth: np.ndarray,
    K: Intrinsics,
    camera_to_base: np.ndarray | None = None,
) -> Poses:
    """The gripper pose of every grasp (see the module docstring); grasps in the pixels of
    ``depth`` (H×W)."""
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth must be an H×W image, got shape {depth.shape}")
    H, W = depth.shape
    if K.size is not None and tuple(K.size) != (W, H):
        raise ValueError(
            f"the intrinsics are for {K.size[0]}×{K.size[1]} images, the depth is {W}×{H}"
        )
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # judged below
        z, covered = median_depth(grasps, depth, K)
        c, s = np.cos(grasps.theta) / K.fx, np.sin(grasps.theta) / K.fy
        norm = np.hypot(c, s)
        closing = np.stack([c / norm, s / norm, np.zeros_like(c)], axis=1)
        approach = np.broadcast_to([0.0, 0.0, 1.0], closing.shape)
        jaw = np.cross(approach, closing)
        rot = np.stack([closing, jaw, approach], axis=2)
        pos = np.stack([(grasps.x - K.cx) * z / K.fx, (grasps.y - K.cy) * z / K.fy, z], axis=1)
        yaw = np.mod(np.arctan2(closing[:, 1], closing[:, 0]), np.pi)
        width = grasps.w * z * norm
        frame = "camera"
        if camera_to_base is not None:
            T = np.asarray(camera_to_base, np.float64)
            pos = pos @ T[:3, :3].T + T[:3, 3]
            rot = T[:3, :3] @ rot
            frame = "base"
        finite = (
            np.isfinite(pos).all(axis=1)
            & np.isfinite(rot).all(axis=(1, 2))
            & np.isfinite(yaw)
            & np.isfinite(width)
        )
    reason = np.where(covered == 0, OUTSIDE, np.where(np.isnan(z), NO_DEPTH, "")).astype(object)
    reason[(reason == "") & ~finite] = NOT_FINITE
    bad = reason != ""
    pos[bad], rot[bad] = np.nan, np.nan
    return Poses(pos, rot, yaw, width, z, reason, frame)


# -- the JSON files ----------------------------------------------------------------------------
def read_intrinsics(path: Path) -> Intrinsics:
    """``{"fx", "fy", "cx", "cy"[, "depth_scale", "depth", "width", "height"]}``: focal
    lengths and depth scale positive and finite, the principal point finite, the size whole
    positive numbers; a DataError naming the file otherwise."""
    from .converters.base import is_json_number, read_json

    doc = read_json(Path(path))
    if not isinstance(doc, dict):
        raise DataError('expected a JSON object {"fx": ..., "fy": ..., "cx": ..., "cy": ...}', path)
    known = {"fx", "fy", "cx", "cy", "depth_scale", "depth", "width", "height"}
    extra = sorted(set(doc) - known)
    if extra:
        raise DataError(f"unknown field {extra[0]!r} (known: {', '.join(sorted(known))})", path)
    for k in ("fx", "fy", "cx", "cy"):
        if k not in doc:
            raise DataError(f"missing field {k!r}", path)
    for k in ("fx", "fy", "cx", "cy", "depth_scale", "width", "height"):
        if k in doc and not is_json_number(doc[k]):
            raise DataError(f"{k} must be a number, got {json.dumps(doc[k])[:40]}", path)
    if ("width" in doc) != ("height" in doc):
        raise DataError("give both width and height, or neither", path)
    if doc.get("depth", "z") not in DEPTH_KINDS:  # before Intrinsics echoes a huge value
        raise DataError(f"depth must be one of {', '.join(DEPTH_KINDS)}", path)
    size = None
    if "width" in doc:
        w, h = doc["width"], doc["height"]
        if not all(math.isfinite(v) and v == int(v) and 0 < v < 2**31 for v in (w, h)):
            raise DataError(f"width and height must be positive whole numbers, got {w}, {h}", path)
        size = (int(w), int(h))
    try:
        return Intrinsics(
            float(doc["fx"]),
            float(doc["fy"]),
            float(doc["cx"]),
            float(doc["cy"]),
            float(doc.get("depth_scale", 1.0)),
            doc.get("depth", "z"),
            size,
        )
    except ValueError as e:
        raise DataError(str(e), path) from None


#: How far from orthonormal (any entry of RᵀR − I) and from 0 0 0 1 a rigid transform may be.
RIGID_TOLERANCE = 1e-4


def read_extrinsics(path: Path) -> np.ndarray:
    """``{"camera_to_base": 4×4 rows}``: a rigid transform (rotation orthonormal within
    RIGID_TOLERANCE, determinant +1, last row 0 0 0 1); a DataError naming the file otherwise."""
    from .converters.base import is_json_number, read_json

    doc = read_json(Path(path))
    if not isinstance(doc, dict) or "camera_to_base" not in doc:
        raise DataError('expected a JSON object {"camera_to_base": [[4 numbers] × 4]}', path)
    rows = doc["camera_to_base"]
    if not (
        isinstance(rows, list)
        and len(rows) == 4
        and all(isinstance(r, list) and len(r) == 4 and all(map(is_json_number, r)) for r in rows)
    ):
        raise DataError("camera_to_base must be 4 rows of 4 numbers", path)
    T = np.array(rows, dtype=np.float64)
    if not (np.isfinite(T).all() and np.abs(T).max() <= MAX_TRANSLATION):
        raise DataError(
            f"camera_to_base must hold finite numbers of at most {MAX_TRANSLATION:.0e}", path
        )
    R = T[:3, :3]
    if np.abs(T[3] - [0, 0, 0, 1]).max() > RIGID_TOLERANCE:
        raise DataError(f"camera_to_base's last row must be 0 0 0 1, got {T[3].tolist()}", path)
    if np.abs(R.T @ R - np.eye(3)).max() > RIGID_TOLERANCE or np.linalg.det(R) < 0:
        raise DataError(
            "camera_to_base's rotation part is not a rotation (orthonormal within "
            f"{RIGID_TOLERANCE:g}, determinant +1)",
            path,
        )
    return T


def sample_poses(
    grasps: GraspSet, depth_file: Path, K: Intrinsics, camera_to_base: np.ndarray | None = None
) -> Poses:
    """:func:`grasp_poses` with the depth read from ``depth_file``; DataError naming it."""
    from .imageio import read_plane

    try:
        return grasp_poses(grasps, read_plane(depth_file, "depth"), K, camera_to_base)
    except ValueError as e:
        raise DataError(str(e), depth_file) from None
