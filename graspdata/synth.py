"""Synthetic grasp scenes with known answers: shapes on textured tables, valid and invalid grasps.

A scene has 1–5 non-overlapping objects (bars, boxes, discs, L-shapes) at random poses and
sizes on a textured background (noise, gradient or stripes). Every positive grasp is valid for
its shape: its opening (p0→p1) runs across the object's narrow axis, a little wider than the
object, so that both jaws (the two ``h`` edges) lie outside every object and the opening line
crosses its own object. Negatives (``negatives=True``) are invalid: opening along the long
axis, or narrower than the object, so that a jaw lies inside it. Depth is a tilted table
plane with each object's flat top ``height`` metres nearer the camera.

Scene ``i`` of seed ``s`` depends only on (s, i): the first scenes of a larger set are the same
scenes; ``negatives`` adds grasps to the same scenes (they draw from a stream of their own).
Same seed → identical arrays and identical file bytes.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .converters.pointcloud import encode_pcd
from .dataset import Dataset, Sample
from .errors import UsageError
from .geometry import corners_from_params
from .imageio import write_image
from .schema import GraspSet

SHAPES = ("bar", "box", "disc", "lshape")
_SHIFT = 4  # sub-pixel bits for cv2 polygon drawing
_GAP = 3  # px kept free between one object's grasps and any other object


@dataclass(frozen=True)
class SceneObject:
    """One object: ``kind``, centre (x, y) px, ``angle`` of its local x axis (radians,
    clockwise on screen), ``polygon`` (K×2 image px), ``height`` above the table (m)."""

    kind: str
    center: tuple[float, float]
    angle: float
    polygon: np.ndarray
    height: float


@dataclass(frozen=True, eq=False)
class Scene:
    """``image`` H×W×3 uint8 RGB; ``depth`` H×W float32 metres (None unless asked);
    ``labels`` H×W uint8, 0 = table, k = objects[k-1]; ``grasps`` name = object kind;
    ``owner`` (N,) the 1-based object index of each grasp."""

    image: np.ndarray
    depth: np.ndarray | None
    labels: np.ndarray
    grasps: GraspSet
    owner: np.ndarray
    objects: list[SceneObject] = field(default_factory=list)

    @property
    def size(self) -> tuple[int, int]:
        return int(self.image.shape[1]), int(self.image.shape[0])


# -- shapes in their own frame (centred at the origin, long axis along local x) ---------------
# Grasps are rows (x, y, w, h, theta, label) in the local frame.


def _rect(length: float, width: float) -> np.ndarray:
    a, b = length / 2, width / 2
    return np.array([[-a, -b], [a, -b], [a, b], [-a, b]])


def _across(rng, ts, y0, width, theta_local, jaw, axis="x") -> np.ndarray:
    """Positives across a straight strip of ``width``: centres at ``ts`` along the strip."""
    k = len(ts)
    clear = np.maximum(3.0, rng.uniform(0.12, 0.3, k) * width)
    jitter = np.deg2rad(rng.uniform(-3, 3, k))
    cx, cy = (ts, np.full(k, y0)) if axis == "x" else (np.full(k, y0), ts)
    return np.stack(
        [cx, cy, width + 2 * clear, np.full(k, jaw), theta_local + jitter, np.ones(k)], axis=1
    )


def _strip_negatives(rng, length, width, x0, y0, axis, jaw) -> list[np.ndarray]:
    """Invalid grasps on a strip of ``length`` × ``width`` centred (x0, y0) along ``axis``:
    opening along the strip (jaws inside it), or narrower than the strip."""
    out = []
    along = 0.0 if axis == "x" else np.pi / 2
    across = along + np.pi / 2
    reach = width / 2 + max(3.0, 0.2 * width)  # jaw distance from centre for a strip-wide opening
    room = length / 2 - reach - 2
    if room > 0:
        t = rng.uniform(-room, room)
        cx, cy = (x0 + t, y0) if axis == "x" else (x0, y0 + t)
        out.append(np.array([cx, cy, 2 * reach, jaw, along, 0.0]))
    t = rng.uniform(-(length / 2 - jaw), length / 2 - jaw)
    cx, cy = (x0 + t, y0) if axis == "x" else (x0, y0 + t)
    out.append(np.array([cx, cy, rng.uniform(0.3, 0.7) * width, jaw, across, 0.0]))
    return out


def _bar_like(rng, length, width, neg):
    poly = _rect(length, width)
    jaw = max(4.0, rng.uniform(0.4, 0.6) * width)
    k = int(rng.integers(3, 6)) if length > 3 * width else int(rng.integers(2, 4))
    span = length / 2 - jaw / 2 - 2
    ts = np.linspace(-span, span, k) if k > 1 else np.zeros(1)
    rows = [_across(rng, ts, 0.0, width, np.pi / 2, jaw)]
    if neg is not None:
        rows.append(np.stack(_strip_negatives(neg, length, width, 0.0, 0.0, "x", jaw)))
    return poly, np.concatenate(rows)


def _bar(rng, s, neg):
    return _bar_like(rng, rng.uniform(0.30, 0.48) * s, rng.uniform(0.06, 0.10) * s, neg)


def _box(rng, s, neg):
    width = rng.uniform(0.12, 0.18) * s
    return _bar_like(rng, width * rng.uniform(1.4, 1.8), width, neg)


def _disc(rng, s, neg):
    r = rng.uniform(0.06, 0.10) * s
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    poly = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    k = int(rng.integers(3, 5))
    thetas = rng.uniform(0, np.pi) + np.arange(k) * np.pi / k
    clear = np.maximum(3.0, rng.uniform(0.1, 0.25, k) * r)
    jaw = max(4.0, rng.uniform(0.4, 0.7) * r)
    rows = [
        np.stack(
            [np.zeros(k), np.zeros(k), 2 * r + 2 * clear, np.full(k, jaw), thetas, np.ones(k)],
            axis=1,
        )
    ]
    if neg is not None:
        rows.append(
            np.array([[0.0, 0.0, neg.uniform(0.3, 0.7) * 2 * r, jaw, neg.uniform(0, np.pi), 0.0]])
        )
    return poly, np.concatenate(rows)


def _lshape(rng, s, neg):
    """Two arms of thickness t meeting at a corner; grasps across each arm beyond the joint."""
    t = rng.uniform(0.06, 0.09) * s
    a1, a2 = rng.uniform(0.24, 0.36, 2) * s
    poly = np.array([[0, 0], [a1, 0], [a1, t], [t, t], [t, a2], [0, a2]]) - [a1 / 2, a2 / 2]
    ox, oy = -a1 / 2, -a2 / 2
    jaw = max(4.0, rng.uniform(0.4, 0.6) * t)
    rows = []
    for arm, axis in ((a1, "x"), (a2, "y")):
        # The opening's jaws reach t/2 + clear (≤ 0.3 t) from the arm's axis, so a grasp centred
        # beyond the joint by more than t + 0.3 t + jaw/2 keeps its jaws off the other arm.
        lo, hi = 1.3 * t + jaw / 2 + 2, arm - jaw / 2 - 2
        if hi < lo:
            continue
        k = 2 if hi - lo > jaw else 1
        ts = np.linspace(lo, hi, k) if k > 1 else np.array([(lo + hi) / 2])
        if axis == "x":
            rows.append(_across(rng, ts + ox, oy + t / 2, t, np.pi / 2, jaw, "x"))
        else:
            rows.append(_across(rng, ts + oy, ox + t / 2, t, 0.0, jaw, "y"))
        if neg is not None:
            # The free part of the arm, beyond the joint: a strip of length arm − t.
            mid = (t + arm) / 2
            strip = arm - t
            if axis == "x":
                rows.append(
                    np.stack(_strip_negatives(neg, strip, t, ox + mid, oy + t / 2, "x", jaw))
                )
            else:
                rows.append(
                    np.stack(_strip_negatives(neg, strip, t, ox + t / 2, oy + mid, "y", jaw))
                )
    if not rows:
        return _bar(rng, s, neg)
    return poly, np.concatenate(rows)


_MAKERS = {"bar": _bar, "box": _box, "disc": _disc, "lshape": _lshape}
_HEIGHTS = {"bar": (0.02, 0.05), "box": (0.03, 0.08), "disc": (0.01, 0.04), "lshape": (0.02, 0.04)}


# -- background -----------------------------------------------------------------------------


def _colour(rng) -> np.ndarray:
    return rng.uniform(20, 235, 3)


def _background(rng, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """H×W×3 uint8 texture (smooth noise, a linear gradient or stripes between two colours)
    and its mean colour."""
    import cv2

    c0, c1 = _colour(rng), _colour(rng)
    kind = rng.integers(3)
    if kind == 0:
        small = rng.random((max(2, h // 40), max(2, w // 40))).astype(np.float32)
        t = np.clip(cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC), 0, 1)
    else:
        a = rng.uniform(0, np.pi)
        xs = np.arange(w, dtype=np.float32) * np.float32(np.cos(a))
        ys = np.arange(h, dtype=np.float32) * np.float32(np.sin(a))
        proj = ys[:, None] + xs[None, :]
        if kind == 1:
            t = (proj - proj.min()) / max(float(proj.max() - proj.min()), 1.0)
        else:
            period = rng.uniform(0.04, 0.12) * min(w, h)
            t = 0.5 + 0.5 * np.sin(proj * np.float32(2 * np.pi / period))
    # c0 + (c1 − c0)·t per channel lies between two colours, so the saturating cast is exact.
    d = c1 - c0
    chans = [cv2.convertScaleAbs(t, alpha=float(d[k]), beta=float(c0[k])) for k in (0, 1, 2)]
    return cv2.merge(chans), c0 + (c1 - c0) * float(t.mean())


def _contrasting(rng, bg_mean: np.ndarray) -> np.ndarray:
    for _ in range(8):
        c = _colour(rng)
        if np.abs(c - bg_mean).sum() > 150:
            return c
    return 255.0 - bg_mean


# -- scenes -----------------------------------------------------------------------------------


def _fixed(points: np.ndarray) -> np.ndarray:
    return np.round(points * (1 << _SHIFT)).astype(np.int32)


def _to_image(local: np.ndarray, center, angle) -> np.ndarray:
    ca, sa = np.cos(angle), np.sin(angle)
    rot = np.array([[ca, -sa], [sa, ca]])
    return local @ rot.T + np.asarray(center)


def make_scene(
    rng: np.random.Generator | int,
    size: tuple[int, int] = (640, 480),
    negatives: bool = False,
    depth: bool = False,
    objects: tuple[int, int] = (2, 4),
    shapes: tuple[str, ...] = SHAPES,
    noise: float = 3.0,
) -> Scene:
    """One scene of ``size`` (w, h). ``objects`` is the (min, max) number tried; objects that
    find no free place after a few tries are left out (at least one is always placed)."""
    import cv2

    if isinstance(rng, (int, np.integer)):
        rng = np.random.default_rng(int(rng))
    w, h = int(size[0]), int(size[1])
    if w < 32 or h < 32:
        raise UsageError(f"scene size {w}x{h} is too small (32x32 at least)")
    bad = set(shapes) - set(SHAPES)
    if bad or not shapes:
        raise UsageError(f"unknown shapes {sorted(bad)}; known: {', '.join(SHAPES)}")
    s = min(w, h)
    image, bg_mean = _background(rng, w, h)  # uint8: cv2 antialiases only 8-bit images
    labels = np.zeros((h, w), np.uint8)
    reserved = np.zeros((h, w), np.uint8)
    placed: list[SceneObject] = []
    grasp_rows, owners = [], []
    # Negatives draw from their own stream, so --negatives adds grasps to the same scenes.
    neg_rng = np.random.default_rng(int(rng.integers(1 << 62)))
    neg = neg_rng if negatives else None
    n_target = int(rng.integers(objects[0], objects[1] + 1))
    for _ in range(n_target):
        kind = str(shapes[int(rng.integers(len(shapes)))])
        for attempt in range(25):
            scale = 1.0 if attempt < 15 else 0.7
            poly_l, rows = _MAKERS[kind](rng, s * scale, neg)
            pos = rows[rows[:, 5] > 0]
            pts = np.concatenate([poly_l, corners_from_params(*pos[:, :5].T).reshape(-1, 2)])
            reach = float(np.hypot(pts[:, 0], pts[:, 1]).max()) + _GAP + 1
            if 2 * reach >= min(w, h) - 2:
                continue
            cx = rng.uniform(reach, w - 1 - reach)
            cy = rng.uniform(reach, h - 1 - reach)
            angle = rng.uniform(0, 2 * np.pi)
            poly = _to_image(poly_l, (cx, cy), angle)
            rects = _to_image(
                corners_from_params(*pos[:, :5].T).reshape(-1, 2), (cx, cy), angle
            ).reshape(-1, 4, 2)
            # Reserve the object, its positive grasps and a gap, in a window around them.
            x0, y0 = max(int(cx - reach) - 1, 0), max(int(cy - reach) - 1, 0)
            x1, y1 = min(int(cx + reach) + 2, w), min(int(cy + reach) + 2, h)
            win = reserved[y0:y1, x0:x1]
            mine = np.zeros_like(win)
            shapes_fx = [_fixed(p - (x0, y0)) for p in (poly, *rects)]
            cv2.fillPoly(mine, shapes_fx, 1, cv2.LINE_8, _SHIFT)
            cv2.polylines(mine, shapes_fx, True, 1, 2 * _GAP + 1, cv2.LINE_8, _SHIFT)
            if np.any(mine & win):
                continue
            win |= mine
            k = len(placed) + 1
            lo, hi = _HEIGHTS[kind]
            placed.append(SceneObject(kind, (cx, cy), angle, poly, float(rng.uniform(lo, hi))))
            colour = _contrasting(rng, bg_mean)
            cv2.fillPoly(image, [_fixed(poly)], colour.tolist(), cv2.LINE_AA, _SHIFT)
            cv2.polylines(
                image, [_fixed(poly)], True, (colour * 0.6).tolist(), 1, cv2.LINE_AA, _SHIFT
            )
            cv2.fillPoly(labels, [_fixed(poly)], k, cv2.LINE_8, _SHIFT)
            g = rows.copy()
            g[:, :2] = _to_image(rows[:, :2], (cx, cy), angle)
            g[:, 4] = rows[:, 4] + angle
            grasp_rows.append(g)
            owners.append(np.full(len(g), k))
            break
    if not placed:
        raise UsageError(f"no object fits a {w}x{h} scene")
    if noise > 0:
        grain = rng.standard_normal((h, w, 1), dtype=np.float32) * np.float32(noise)
        image = np.clip(image + np.rint(grain).astype(np.int16), 0, 255).astype(np.uint8)
    rows = np.concatenate(grasp_rows)
    owner = np.concatenate(owners)
    kinds = np.array([o.kind for o in placed], dtype=object)[owner - 1]
    x, y, gw, gh, theta = rows[:, :5].T
    grasps = GraspSet.from_params(x, y, gw, gh, theta, label=rows[:, 5] > 0, name=kinds)
    dep = _depth(rng, w, h, labels, placed) if depth else None
    return Scene(image, dep, labels, grasps, owner, placed)


def _depth(rng, w, h, labels, objects) -> np.ndarray:
    """Table plane d0 + gx·x + gy·y (metres), objects' flat tops nearer by their height."""
    d0 = rng.uniform(0.55, 0.75)
    gx, gy = rng.uniform(-0.04, 0.04, 2) / max(w, h)
    xs = (np.arange(w, dtype=np.float32) - np.float32(w / 2)) * np.float32(gx)
    ys = (np.arange(h, dtype=np.float32) - np.float32(h / 2)) * np.float32(gy) + np.float32(d0)
    heights = np.array([0.0] + [o.height for o in objects], np.float32)
    d = ys[:, None] + xs[None, :] - heights[labels]
    d += rng.standard_normal((h, w), dtype=np.float32) * np.float32(0.0005)
    return d


def scene_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of scene ``index`` of ``seed`` (independent of how many scenes are made)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def scenes(n: int, seed: int = 0, start: int = 0, **kwargs) -> Iterator[Scene]:
    """Scenes ``start`` … ``start + n − 1`` of ``seed`` in memory (``make_scene`` options)."""
    for i in range(start, start + n):
        yield make_scene(scene_rng(seed, i), **kwargs)


def sample_id(index: int) -> str:
    """Cornell-style ids (pcd0000, pcd0001, …) so every writer's naming rules accept them."""
    return f"pcd{index:04d}"


def scene_cloud(depth: np.ndarray, image: np.ndarray) -> bytes:
    """A Cornell-style point cloud (ASCII PCD, millimetres) of a scene: one point per pixel on
    its camera ray (pinhole, focal 525 px per 640 px of width, centred) at range ``depth``, so
    ``graspdata cornell depth`` gives the depth back (to 0.1 mm)."""
    h, w = depth.shape
    f = 525.0 * w / 640
    rows, cols = np.mgrid[0:h, 0:w]
    ray = np.stack([(cols - (w - 1) / 2) / f, (rows - (h - 1) / 2) / f, np.ones((h, w))], -1)
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    xyz = ray * (np.asarray(depth, np.float64) * 1000.0)[..., None]
    return encode_pcd(xyz.reshape(-1, 3), image.reshape(-1, 3), np.arange(h * w))


def synth_dataset(
    folder: Path,
    n: int,
    seed: int = 0,
    size: tuple[int, int] = (640, 480),
    negatives: bool = False,
    depth: bool = False,
    masks: bool = False,
    png_level: int | None = None,
    progress=None,
    clouds: bool = False,
    **kwargs,
) -> Dataset:
    """Write ``n`` scenes' images (``<id>.png``, ``<id>d.tiff``, ``<id>_mask.png``; with
    ``clouds`` the point cloud ``<id>.txt``, see :func:`scene_cloud`) into ``folder`` and return
    the Dataset that describes them (format "synth", no annotation files: write it with
    :func:`graspdata.converters.write`). ``progress(i)`` is called after each scene. Other
    keywords go to :func:`make_scene`."""
    from .outputs import atomic_write_bytes

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ds = Dataset(format="synth", root=folder)
    for i in range(n):
        sc = make_scene(
            scene_rng(seed, i), size=size, negatives=negatives, depth=depth or clouds, **kwargs
        )
        sid = sample_id(i)
        img = folder / f"{sid}.png"
        write_image(img, sc.image, level=png_level)
        dpath = mpath = None
        if depth or clouds:
            assert sc.depth is not None  # make_scene makes it when asked
            dm = sc.depth
        if depth:
            dpath = folder / f"{sid}d.tiff"
            write_image(dpath, dm)
        if masks:
            mpath = folder / f"{sid}_mask.png"
            write_image(mpath, sc.labels, level=png_level)
        if clouds:
            atomic_write_bytes(folder / f"{sid}.txt", scene_cloud(dm, sc.image))
        meta = {"synth": {"seed": seed, "index": i, "objects": [o.kind for o in sc.objects]}}
        ds.samples.append(Sample(sid, sc.grasps, img, dpath, mpath, None, sc.size, meta))
        if progress is not None:
            progress(i)
    return ds
