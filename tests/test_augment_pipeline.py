"""Pipelines: refusal rules (each with the pitfall it guards against shown where it can be),
JSON loading, the run-time rectangle guard, dropping and counting, seeding."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import Counter

import albumentations as A
import cv2
import numpy as np
import pytest
from albumentations.core.transforms_interface import DualTransform
from albumentations.core.type_definitions import Targets

from graspdata.augment import (
    DefaultPipeline,
    GraspAugmenter,
    RefusedTransform,
    check_transforms,
    from_dict,
    load_pipeline,
    sample_seed,
)
from graspdata.errors import UsageError
from graspdata.schema import GraspSet


class MaskOnlyWarp(DualTransform):
    """A spatial transform that moves images and masks but not keypoints."""

    _targets = (Targets.IMAGE, Targets.MASK)

    def apply(self, img, **params):
        return np.roll(img, 5, axis=1)


REFUSED = [
    (A.Rotate(limit=30, border_mode=cv2.BORDER_REFLECT_101, p=1), "BORDER_REFLECT_101"),
    (A.Affine(translate_px=10, border_mode=cv2.BORDER_REFLECT, p=1), "BORDER_REFLECT"),
    (A.Affine(shear=10, p=1), "shear"),
    (A.Affine(scale=(0.8, 1.2), p=1), "keep_ratio=False"),
    (A.Perspective(p=1), "perspective"),
    (A.SafeRotate(p=1), "parallelogram"),
    (A.RandomResizedCrop(size=(200, 200), p=1), "aspect ratio"),
    (A.MotionBlur(p=1), "allow_shifted"),
    (A.MotionBlur(allow_shifted=False, p=1), "direction_range"),
    (A.ElasticTransform(p=1), "non-rigid"),
    (A.GridDistortion(p=1), "non-rigid"),
    (MaskOnlyWarp(p=1), "not keypoint-aware"),
]


@pytest.mark.parametrize("t,why", REFUSED, ids=[type(t).__name__ for t, _ in REFUSED])
def test_refused(t, why):
    with pytest.raises(RefusedTransform, match=why):
        check_transforms([A.HorizontalFlip(p=0.5), t], "my.json")
    with pytest.raises(RefusedTransform):  # the augmenter refuses it too
        GraspAugmenter([t])


def test_refusal_names_the_file_and_the_nested_step():
    pipe = [A.CenterCrop(100, 100), A.OneOf([A.GaussianBlur(), A.MotionBlur()], p=0.5)]
    with pytest.raises(RefusedTransform) as e:
        check_transforms(pipe, "aug.json")
    msg = str(e.value)
    assert msg.startswith("aug.json: refused step [1] OneOf > [1] MotionBlur")
    assert "shifts image content" in msg
    assert isinstance(e.value, UsageError)  # exit code 2


ACCEPTED = [
    A.CenterCrop(100, 100),
    A.Affine(rotate=(-180, 180), scale=(0.9, 1.1), keep_ratio=True, p=1),
    A.Affine(rotate=(-30, 30), p=1),  # keep_ratio=False is harmless without scaling
    A.Rotate(limit=180, p=1),
    A.HorizontalFlip(),
    A.VerticalFlip(),
    A.RandomRotate90(),
    A.GaussianBlur(),
    A.Sharpen(),
    A.MotionBlur(allow_shifted=False, direction_range=(0, 0)),
    A.RandomBrightnessContrast(),
    A.PadIfNeeded(600, 600, border_mode=cv2.BORDER_CONSTANT),
]


@pytest.mark.parametrize("t", ACCEPTED, ids=[type(t).__name__ for t in ACCEPTED])
def test_accepted(t):
    check_transforms([t])


def test_default_pipeline_is_accepted_and_as_documented():
    steps = DefaultPipeline().build(640, 480)
    check_transforms(steps)
    names = [type(t).__name__ for t in steps]
    assert names == ["CenterCrop", "Affine", "OneOf"]
    crop, affine = steps[0], steps[1]
    assert (crop.height, crop.width) == (480, 480)  # centred square of the shorter side
    assert affine.keep_ratio and affine.border_mode == cv2.BORDER_CONSTANT
    assert affine.rotate == (-180, 180)


def test_reflect_border_really_duplicates_keypoints():
    """The pitfall behind the refusal, on albumentations itself: with a reflected border, one
    grasp's four corners come back as more than four keypoints."""
    c = A.Compose(
        [
            A.Affine(
                translate_px={"x": (60, 60), "y": (0, 0)}, border_mode=cv2.BORDER_REFLECT_101, p=1
            )
        ],
        keypoint_params=A.KeypointParams(format="xy", remove_invisible=False),
    )
    corners = GraspSet.from_params([30], [50], [20], [10], [0.3]).corners.reshape(-1, 2)
    out = c(image=np.zeros((100, 100, 3), np.uint8), keypoints=corners)
    assert len(out["keypoints"]) > 4


def test_runtime_guard_catches_aspect_changes():
    """Resize to another aspect ratio passes the static rules (it depends on the image) but
    turns rotated rectangles into parallelograms: refused on the first sample."""
    g = GraspSet.from_params([100], [80], [40], [20], [0.6])
    img = np.zeros((160, 200, 3), np.uint8)
    with pytest.raises(UsageError, match="distorts grasp rectangles"):
        GraspAugmenter([A.Resize(300, 200)])(img, g, seed=0)
    # Same aspect ratio (half size): accepted, and w, h halve: 40·0.5 = 20, 20·0.5 = 10.
    res = GraspAugmenter([A.Resize(80, 100)])(img, g, seed=0)
    np.testing.assert_allclose([res.grasps.w[0], res.grasps.h[0]], [20, 10], rtol=1e-3)


def test_translation_pushes_a_grasp_out_and_it_is_counted():
    # Image 200 wide; the first grasp's centre at x = 150 moves to 150 + 80 = 230 ≥ 200.
    g = GraspSet.from_params([150, 40, 60], [50, 50, 90], [30, 30, 30], [10, 10, 10], [0, 1, 2])
    img = np.zeros((120, 200, 3), np.uint8)
    t = A.Affine(translate_px={"x": (80, 80), "y": (0, 0)}, p=1)
    res = GraspAugmenter([t])(img, g, seed=0)
    assert res.dropped == 1
    assert list(res.kept) == [1, 2]
    np.testing.assert_allclose(res.grasps.x, [120, 140])  # 40 + 80, 60 + 80


def test_grasps_keep_corners_outside_the_image():
    """Only the centre decides: a grasp at the edge keeps all four corners, some outside."""
    g = GraspSet.from_params([5], [50], [30], [10], [0.0])  # corners at x = −10 and 20
    res = GraspAugmenter([A.HorizontalFlip(p=1)])(np.zeros((100, 100), np.uint8), g, seed=0)
    assert res.dropped == 0 and len(res.grasps) == 1
    assert res.grasps.corners[0, :, 0].max() > 100 - 1  # flipped: 99 − (−10) = 109


def test_non_finite_corners_are_dropped_and_counted():
    c = GraspSet.from_params([50, 60], [50, 40], [20, 20], [10, 10], [0, 0]).corners.copy()
    c[1, 0] = np.nan
    g = GraspSet.from_corners(c, label=[True, False], name=["a", "b"])
    res = GraspAugmenter([A.HorizontalFlip(p=1)])(np.zeros((100, 100), np.uint8), g, seed=0)
    assert res.dropped == 1 and list(res.grasps.name) == ["a"]


def test_labels_names_scores_travel_with_their_grasps():
    g = GraspSet.from_params(
        [150, 40, 60],
        [50, 50, 90],
        [30, 30, 30],
        [10, 10, 10],
        [0, 1, 2],
        label=[True, False, True],
        name=["a", "b", "c"],
        score=[0.1, 0.2, 0.3],
    )
    t = A.Affine(translate_px={"x": (80, 80), "y": (0, 0)}, p=1)
    res = GraspAugmenter([t])(np.zeros((120, 200, 3), np.uint8), g, seed=0)
    assert list(res.grasps.name) == ["b", "c"]
    assert list(res.grasps.label) == [False, True]
    np.testing.assert_array_equal(res.grasps.score, [0.2, 0.3])


def test_rectangles_stay_exact_rectangles_and_clicked_quads_stay_as_moved():
    from graspdata.geometry import first_edge_rectangles

    rect = GraspSet.from_params([300.25], [200.5], [60], [20], [0.7]).corners[0]
    quad = rect + [[0, 0], [0.8, -0.3], [0, 0], [-0.5, 0.4]]  # a hand-clicked, skewed quad
    g = GraspSet.from_corners(np.stack([rect, quad]))
    t = A.Affine(rotate=(33, 33), scale=(1.1, 1.1), keep_ratio=True, p=1)
    res = GraspAugmenter([t])(np.zeros((400, 600, 3), np.uint8), g, seed=0)
    dev = np.abs(first_edge_rectangles(res.grasps.corners) - res.grasps.corners).max(axis=(1, 2))
    assert dev[0] < 1e-9  # float32 keypoint rounding removed
    assert dev[1] > 0.3  # the clicked quad keeps its shape (0.5–0.8 px offsets, ×1.1)
    # Snapping moves corners by rounding noise only: (x, y, w, h) as albumentations moved them.
    np.testing.assert_allclose(res.grasps.w[0], 66.0, rtol=1e-5)  # 60 × 1.1
    np.testing.assert_allclose(res.grasps.h[0], 22.0, rtol=1e-5)  # 20 × 1.1


def test_json_round_trip_gives_the_same_output(tmp_path):
    steps = DefaultPipeline(crop=(300, 200)).build(400, 300)
    path = tmp_path / "pipe.json"
    path.write_text(json.dumps(A.to_dict(A.Compose(steps))))
    loaded = load_pipeline(path)
    assert [type(t).__name__ for t in loaded.transforms] == ["CenterCrop", "Affine", "OneOf"]
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (300, 400, 3), dtype=np.uint8)
    g = GraspSet.from_params([200, 180], [150, 120], [40, 30], [20, 10], [0.2, 1.3])
    a = GraspAugmenter(DefaultPipeline(crop=(300, 200)))(img, g, seed=11)
    b = GraspAugmenter(loaded)(img, g, seed=11)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.grasps.corners, b.grasps.corners)


def test_json_refusal_and_bad_files(tmp_path):
    bad = tmp_path / "blur.json"
    bad.write_text(json.dumps(A.to_dict(A.Compose([A.MotionBlur(p=1)]))))
    with pytest.raises(RefusedTransform, match=r"blur\.json: refused step \[0\] MotionBlur"):
        load_pipeline(bad)
    broken = tmp_path / "broken.json"
    broken.write_text('{"transform": \n {')
    with pytest.raises(UsageError, match=r"broken\.json:2: malformed JSON"):
        load_pipeline(broken)
    with pytest.raises(UsageError, match="no 'transform' key"):
        from_dict({"hello": 1}, "x.json")
    with pytest.raises(UsageError, match="albumentations cannot build"):
        from_dict({"transform": {"__class_fullname__": "NoSuchTransform"}}, "x.json")


def test_single_transform_dict_is_accepted():
    p = from_dict(A.to_dict(A.HorizontalFlip(p=1))["transform"], "one.json")
    assert [type(t).__name__ for t in p.transforms] == ["HorizontalFlip"]


def test_default_pipeline_options_are_validated():
    with pytest.raises(UsageError, match="rotate"):
        DefaultPipeline(rotate=200)
    with pytest.raises(UsageError, match="scale"):
        DefaultPipeline(scale=(1.2, 0.8))
    with pytest.raises(UsageError, match="probability"):
        DefaultPipeline(blur_p=1.5)


# -- seeding ------------------------------------------------------------------------------------
def test_same_seed_same_output_other_seed_other_output():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 255, (240, 320, 3), dtype=np.uint8)
    g = GraspSet.from_params([160], [120], [40], [20], [0.5])
    aug = GraspAugmenter(DefaultPipeline())
    a, b, c = aug(img, g, seed=3), aug(img, g, seed=3), aug(img, g, seed=4)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.grasps.corners, b.grasps.corners)
    assert not np.array_equal(a.grasps.corners, c.grasps.corners)
    # A fresh augmenter (as in another worker process) gives the same result too.
    d = GraspAugmenter(DefaultPipeline())(img, g, seed=3)
    np.testing.assert_array_equal(a.image, d.image)


def test_augmenter_pickles_for_worker_processes():
    import pickle

    rng = np.random.default_rng(2)
    img = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    g = GraspSet.from_params([80], [60], [40], [20], [0.5])
    aug = GraspAugmenter(DefaultPipeline())
    a = aug(img, g, seed=8)
    b = pickle.loads(pickle.dumps(aug))(img, g, seed=8)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.grasps.corners, b.grasps.corners)


def test_transforms_draw_independently():
    """albumentations' set_random_seed(s) gives every child the same stream, so two p=0.5
    steps fire together or not at all; our shared random state must give all four combinations
    in roughly equal shares."""
    aug = GraspAugmenter([A.GaussianBlur(p=0.5), A.Sharpen(p=0.5)])
    img = np.zeros((32, 32, 3), np.uint8)
    img[16, 16] = 255
    c = aug.compose(32, 32)
    c.save_applied_params = True
    from graspdata.augment.seeding import random_state

    combos = Counter()
    for s in range(400):
        c.set_random_state(*random_state(sample_seed(0, "x", s)))
        out = c(image=img, keypoints=np.zeros((0, 2)), grasp_index=[], corner_index=[])
        combos[tuple(name for name, _ in out["applied_transforms"])] += 1
    assert len(combos) == 4
    assert min(combos.values()) > 60  # 100 expected each; 60 is > 4.5 σ below


@pytest.mark.slow
def test_sample_seed_is_stable_across_processes():
    here = sample_seed(7, "01/pcd0100", 2)
    code = (
        "from graspdata.augment.seeding import sample_seed; print(sample_seed(7, '01/pcd0100', 2))"
    )
    for hashseed in ("1", "2"):
        out = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            env={"PYTHONHASHSEED": hashseed, "PATH": ""},
        )
        assert int(out.stdout) == here
    assert len({sample_seed(7, "a", k) for k in range(100)} | {sample_seed(8, "a", 0)}) == 101


def test_no_torch_import_and_no_update_check():
    """albumentations would import torch (when installed) and ask pypi.org for updates; and
    a process that does not augment (the parent of augment's workers) does not import it."""
    code = (
        "import os, sys, graspdata.augment.pipeline, graspdata.jobs.augment; "
        "print('albumentations' in sys.modules); "
        "from graspdata.augment import GraspAugmenter; "
        "print('torch' in sys.modules, os.environ.get('NO_ALBUMENTATIONS_UPDATE'), "
        "'albumentations' in sys.modules)"
    )
    env = {k: v for k, v in os.environ.items() if k != "NO_ALBUMENTATIONS_UPDATE"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env
    )
    assert out.stdout.split() == ["False", "False", "1", "True"]
