"""Grasps follow the image: markers drawn at every grasp corner are found again in the augmented
image where the augmented grasp's corners say (≤ 0.5 px), and θ, w, h change exactly as the
applied rotation / scale / flip demand (θ mod π within 0.5°, sizes within 1 %).

Geometry is real: grasps of a real Jacquard scene (1024×1024). Markers are Gaussian spots
(σ = 1.2 px) on a black RGBA canvas, one channel per corner index, so a corner-order mix-up
cannot pass; their intensity-weighted centroids are the measurement.
"""

from __future__ import annotations

import albumentations as A
import cv2
import numpy as np
import pytest
from conftest import CORPUS

from graspdata import converters
from graspdata.augment import DefaultPipeline, GraspAugmenter
from graspdata.augment.seeding import random_state
from graspdata.schema import GraspSet

SIGMA = 1.2
SPACING = 16.0  # px between markers of one channel (≥ 2·window even after ×1.2 scaling)
WINDOW = 5  # half-size of the centroid window, px
MARGIN = 8  # corners this close to the output border are not measured (spot cut off)
TOL_PX = 0.5
TOL_DEG = 0.5
TOL_REL = 0.01


@pytest.fixture(scope="module")
def scene():
    """Grasps of the first real Jacquard scene (module-scoped, so the corpus is read once)."""
    if not CORPUS.is_dir():
        pytest.skip(f"conformance corpus not found at {CORPUS}")
    ds = converters.read(CORPUS / "jacquard", "jacquard")
    s = ds.samples[0]
    return s.grasps, s.size


def well_separated(grasps: GraspSet, size: tuple[int, int]) -> GraspSet:
    """A subset of grasps whose same-index corners are all ≥ SPACING apart and inside the
    image by a margin (greedy, in file order)."""
    w, h = size
    chosen: list[int] = []
    for i, c in enumerate(grasps.corners):
        if (c < 40).any() or (c[:, 0] > w - 40).any() or (c[:, 1] > h - 40).any():
            continue
        if any((np.linalg.norm(grasps.corners[j] - c, axis=1) < SPACING).any() for j in chosen):
            continue
        chosen.append(i)
    return grasps[np.array(chosen)]


def marker_image(corners: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """H×W×4 uint8: channel k holds a Gaussian spot at corner k of every grasp."""
    w, h = size
    img = np.zeros((h, w, 4), np.float64)
    r = int(np.ceil(4 * SIGMA))
    for k in range(4):
        for x, y in corners[:, k]:
            x0, y0 = int(round(x)), int(round(y))
            ys, xs = np.mgrid[y0 - r : y0 + r + 1, x0 - r : x0 + r + 1]
            spot = 250 * np.exp(-((xs - x) ** 2 + (ys - y) ** 2) / (2 * SIGMA**2))
            img[ys, xs, k] = np.maximum(img[ys, xs, k], spot)
    return np.round(img).astype(np.uint8)


def find_markers(img: np.ndarray, k: int) -> np.ndarray:
    """Centroids (M, 2) of the spots in channel k: one per connected blob above a low
    threshold, weighted by intensity over a window around the blob's peak."""
    ch = img[:, :, k].astype(np.float64)
    n, labels, stats, _ = cv2.connectedComponentsWithStats((ch > 30).astype(np.uint8))
    out = []
    for lab in range(1, n):
        bx, by, bw, bh = stats[lab, :4]
        box = np.where(labels[by : by + bh, bx : bx + bw] == lab, ch[by : by + bh, bx : bx + bw], 0)
        py, px = np.unravel_index(np.argmax(box), box.shape)
        py, px = py + by, px + bx
        y0, y1 = max(py - WINDOW, 0), min(py + WINDOW + 1, ch.shape[0])
        x0, x1 = max(px - WINDOW, 0), min(px + WINDOW + 1, ch.shape[1])
        win = ch[y0:y1, x0:x1]
        gy, gx = np.mgrid[y0:y1, x0:x1]
        out.append(((gx * win).sum() / win.sum(), (gy * win).sum() / win.sum()))
    return np.array(out).reshape(-1, 2)


def assert_corners_on_markers(img: np.ndarray, corners: np.ndarray) -> int:
    """Every measurable corner of every grasp lies within TOL_PX of a marker of its own
    channel. Returns how many corners were measured."""
    h, w = img.shape[:2]
    measured = 0
    for k in range(4):
        found = find_markers(img, k)
        pts = corners[:, k]
        ok = (
            (pts[:, 0] >= MARGIN)
            & (pts[:, 0] < w - MARGIN)
            & (pts[:, 1] >= MARGIN)
            & (pts[:, 1] < h - MARGIN)
        )
        assert len(found) >= ok.sum()
        d = np.linalg.norm(pts[ok][:, None] - found[None], axis=-1).min(axis=1)
        assert d.max() <= TOL_PX, f"corner {k}: marker {d.max():.3f} px away"
        measured += int(ok.sum())
    return measured


def angle_diff_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a − b| folded mod π, in degrees."""
    d = np.mod(a - b, np.pi)
    return np.rad2deg(np.minimum(d, np.pi - d))


def check_params(before: GraspSet, after: GraspSet, rotate_deg: float, scale: float, flip=False):
    """θ', w', h' against the applied transform. albumentations' positive rotation turns the
    image counter-clockwise on screen, i.e. θ decreases in our clockwise-positive sense; a
    horizontal flip maps θ to π − θ, applied before the rotation."""
    theta = np.pi - before.theta if flip else before.theta
    expected = theta - np.deg2rad(rotate_deg)
    assert angle_diff_deg(after.theta, expected).max() <= TOL_DEG
    np.testing.assert_allclose(after.w, before.w * scale, rtol=TOL_REL)
    np.testing.assert_allclose(after.h, before.h * scale, rtol=TOL_REL)


def run(transforms, grasps, size, seed=0):
    aug = GraspAugmenter(transforms)
    img = marker_image(grasps.corners, size)
    res = aug(img, grasps, seed=seed)
    return res


@pytest.fixture(scope="module")
def grasps(scene):
    g, size = scene
    sub = well_separated(g, size)
    assert len(sub) >= 8  # enough real grasps to mean something
    return sub, size


def test_center_crop(grasps):
    g, size = grasps
    res = run([A.CenterCrop(height=700, width=800, p=1)], g, size)
    assert res.image.shape[:2] == (700, 800)
    kept = g[res.kept]
    # CenterCrop's offset: ((1024 - 800) // 2, (1024 - 700) // 2) = (112, 162)
    np.testing.assert_allclose(res.grasps.corners, kept.corners - [112, 162], atol=1e-3)
    assert assert_corners_on_markers(res.image, res.grasps.corners) >= 4 * 6
    check_params(kept, res.grasps, 0.0, 1.0)


@pytest.mark.parametrize("angle", [30.0, -75.0, 180.0])
def test_rotation(grasps, angle):
    g, size = grasps
    t = A.Affine(rotate=(angle, angle), border_mode=cv2.BORDER_CONSTANT, p=1)
    res = run([t], g, size)
    assert assert_corners_on_markers(res.image, res.grasps.corners) >= 4 * 6
    check_params(g[res.kept], res.grasps, angle, 1.0)


def test_translation(grasps):
    g, size = grasps
    t = A.Affine(translate_px={"x": (37, 37), "y": (-21, -21)}, p=1)
    res = run([t], g, size)
    kept = g[res.kept]
    # A pure integer translation: every corner moves by exactly (37, −21).
    np.testing.assert_allclose(res.grasps.corners, kept.corners + [37, -21], atol=1e-3)
    assert assert_corners_on_markers(res.image, res.grasps.corners) >= 4 * 6
    check_params(kept, res.grasps, 0.0, 1.0)


@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_scaling(grasps, scale):
    g, size = grasps
    t = A.Affine(scale=(scale, scale), keep_ratio=True, p=1)
    res = run([t], g, size)
    assert assert_corners_on_markers(res.image, res.grasps.corners) >= 4 * 6
    check_params(g[res.kept], res.grasps, 0.0, scale)


@pytest.mark.parametrize(
    "t",
    [
        A.GaussianBlur(blur_limit=0, sigma_limit=(1.5, 1.5), p=1),
        A.Sharpen(alpha=(0.5, 0.5), lightness=(1.0, 1.0), p=1),
    ],
    ids=["blur", "sharpen"],
)
def test_blur_and_sharpen_leave_grasps(grasps, t):
    g, size = grasps
    res = run([t], g, size)
    assert not np.array_equal(res.image, marker_image(g.corners, size))  # it did something
    np.testing.assert_allclose(res.grasps.corners, g.corners, atol=1e-3)
    assert assert_corners_on_markers(res.image, res.grasps.corners) == 4 * len(g)


def test_horizontal_flip_reverses_winding(grasps):
    g, size = grasps
    res = run([A.HorizontalFlip(p=1)], g, size)
    assert assert_corners_on_markers(res.image, res.grasps.corners) == 4 * len(g)
    # θ → π − θ, and the corner order still gives the same opening w and jaw h.
    check_params(g, res.grasps, 0.0, 1.0, flip=True)

    # Winding reversed: the signed area of the quad changes sign.
    def signed_area(c):
        x, y = c[..., 0], c[..., 1]
        return 0.5 * (x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y).sum(axis=-1)

    assert (np.sign(signed_area(res.grasps.corners)) == -np.sign(signed_area(g.corners))).all()


def _applied(aug, img, g, seed):
    """The parameters albumentations drew for this seed: the augmenter's own Compose, replayed
    with save_applied_params and the same random state."""
    h, w = img.shape[:2]
    c = aug.compose(w, h)
    c.save_applied_params = True
    c.set_random_state(*random_state(seed))
    n = len(g)
    out = c(
        image=img,
        keypoints=g.corners.reshape(-1, 2),
        grasp_index=np.repeat(np.arange(n), 4),
        corner_index=np.tile(np.arange(4), n),
    )
    c.save_applied_params = False
    return dict(out["applied_transforms"])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_default_pipeline_as_a_whole(grasps, seed):
    g, size = grasps
    pipe = DefaultPipeline(crop=(900, 860), blur_p=1.0)
    aug = GraspAugmenter(pipe)
    img = marker_image(g.corners, size)
    res = aug(img, g, seed=seed)
    applied = _applied(aug, img, g, seed)
    assert "CenterCrop" in applied and "Affine" in applied
    assert ("GaussianBlur" in applied) != ("Sharpen" in applied)  # one of the two
    rot, scale = applied["Affine"]["rotate"], applied["Affine"]["scale"]
    assert scale["x"] == scale["y"]
    assert res.image.shape[:2] == (860, 900)
    assert assert_corners_on_markers(res.image, res.grasps.corners) >= 4 * 4
    check_params(g[res.kept], res.grasps, rot, scale["x"])


def test_default_pipeline_draws_vary_with_seed(grasps):
    """The seeds above are not all the same draw: rotations differ."""
    g, size = grasps
    aug = GraspAugmenter(DefaultPipeline())
    img = marker_image(g.corners, size)
    rots = {round(_applied(aug, img, g, s)["Affine"]["rotate"], 6) for s in range(4)}
    assert len(rots) == 4
