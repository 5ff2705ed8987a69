"""Depth follows the image's geometry, nearest-neighbour, and is never blurred or recoloured."""

from __future__ import annotations

import albumentations as A
import cv2
import numpy as np
import pytest
from conftest import CORPUS

from graspdata import converters
from graspdata.augment import DefaultPipeline, GraspAugmenter
from graspdata.errors import DataError
from graspdata.imageio import read_image, read_plane
from graspdata.schema import GraspSet

NEAR, FAR = np.float32(0.5), np.float32(0.8)
DARK, BRIGHT = 40, 220


def step_scene(w=400, h=300, edge=200):
    """Left of column ``edge``: dark image, near depth; right: bright image, far depth."""
    img = np.full((h, w, 3), DARK, np.uint8)
    img[:, edge:] = BRIGHT
    depth = np.full((h, w), NEAR, np.float32)
    depth[:, edge:] = FAR
    return img, depth


AFFINE = dict(rotate=(30, 30), translate_px={"x": (20, 20), "y": (-10, -10)}, scale=(1.1, 1.1))


def test_step_edge_moves_with_the_image():
    img, depth = step_scene()
    aug = GraspAugmenter([A.Affine(**AFFINE, keep_ratio=True, p=1)])
    res = aug(img, GraspSet.empty(), depth, seed=0)
    d, im = res.depth, res.image[..., 0].astype(int)
    assert d.dtype == np.float32 and d.shape == im.shape
    # Nearest-neighbour: no depth value is invented (0 = the constant border).
    assert set(np.unique(d)) <= {0.0, NEAR, FAR}
    assert not np.array_equal(d, depth)  # it did move

    # Wherever the (bilinear) image is clearly on one side, the depth is on the same side.
    # "Clearly": the pixel and its 8 neighbours are all within 10 of that side's value (a lone
    # pixel can look dark where bright and the black border mix, e.g. 0.2·220 ≈ 40).
    def core(m):
        return cv2.erode(m.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)

    dark, bright = core(np.abs(im - DARK) <= 10), core(np.abs(im - BRIGHT) <= 10)
    outside = core(im <= 2)
    assert dark.sum() > 10_000 and bright.sum() > 10_000 and outside.sum() > 1_000
    assert (d[dark] == NEAR).all()
    assert (d[bright] == FAR).all()
    assert (d[outside] == 0).all()


def test_depth_is_never_blurred_or_sharpened():
    img, depth = step_scene()
    geo = [A.Affine(**AFFINE, keep_ratio=True, p=1)]
    pixel = [
        A.GaussianBlur(blur_limit=0, sigma_limit=(2.0, 2.0), p=1),
        A.Sharpen(alpha=(0.5, 0.5), p=1),
        A.RandomBrightnessContrast(p=1),
    ]
    plain = GraspAugmenter(geo)(img, GraspSet.empty(), depth, seed=5)
    full = GraspAugmenter(geo + pixel)(img, GraspSet.empty(), depth, seed=5)
    assert not np.array_equal(plain.image, full.image)  # the image was blurred
    np.testing.assert_array_equal(full.depth, plain.depth)  # the depth was not
    only_pixel = GraspAugmenter(pixel)(img, GraspSet.empty(), depth, seed=5)
    np.testing.assert_array_equal(only_pixel.depth, depth)


@pytest.fixture(scope="module")
def jacquard_sample():
    if not CORPUS.is_dir():
        pytest.skip(f"conformance corpus not found at {CORPUS}")
    s = converters.read(CORPUS / "jacquard", "jacquard").samples[0]
    assert s.depth is not None
    return s


def test_real_depth_samples_the_same_pixels_as_the_image(jacquard_sample):
    """On a real Jacquard depth map: an image made from the depth (quantised) and resampled
    with nearest-neighbour must equal the depth target quantised the same way, pixel for
    pixel — so depth and image are sampled at exactly the same source pixels."""
    depth = read_plane(jacquard_sample.depth)
    assert depth.dtype == np.float32
    lo, hi = float(depth.min()), float(depth.max())
    q = lambda d: np.round((d - lo) / (hi - lo) * 250).astype(np.uint8) + 1  # noqa: E731  0 = border
    img = np.repeat(q(depth)[..., None], 3, axis=2)
    t = A.Affine(**AFFINE, keep_ratio=True, interpolation=cv2.INTER_NEAREST, p=1)
    res = GraspAugmenter([t])(img, GraspSet.empty(), depth, seed=0)
    inside = res.image[..., 0] > 0
    assert inside.mean() > 0.5
    np.testing.assert_array_equal(q(res.depth)[inside], res.image[..., 0][inside])
    assert (res.depth[~inside] == 0).all()


def test_real_depth_default_pipeline_invents_no_values(jacquard_sample):
    s = jacquard_sample
    img, depth = read_image(s.image), read_plane(s.depth)
    mask = read_plane(s.mask, "mask")
    aug = GraspAugmenter(DefaultPipeline(blur_p=1.0))
    for seed in range(3):
        res = aug(img, s.grasps, depth, seed=seed, mask=mask)
        assert np.isin(res.depth, np.append(np.unique(depth), 0)).all()
        assert np.isin(res.mask, np.append(np.unique(mask), 0)).all()
        assert res.depth.shape == res.image.shape[:2] == res.mask.shape


def test_depth_size_must_match_the_image():
    img, depth = step_scene()
    with pytest.raises(DataError, match="depth is 399×300 but the image is 400×300"):
        GraspAugmenter([A.HorizontalFlip(p=1)])(img, GraspSet.empty(), depth[:, :-1], seed=0)
