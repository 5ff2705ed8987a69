"""Synthetic scenes: determinism, grasp validity checked from the object masks, sizes, depth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from conftest import tree

from graspdata import converters
from graspdata.cli import main
from graspdata.imageio import encode_image
from graspdata.synth import SHAPES, make_scene, scene_rng, scenes


def _samples(a: np.ndarray, b: np.ndarray, step: float = 0.5) -> np.ndarray:
    """Points every ``step`` px on the segment a→b (both ends included)."""
    n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
    t = np.linspace(0, 1, n)[:, None]
    return a + t * (b - a)


def _labels_at(labels: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Label of the pixel each point falls in (pixel (c, r) covers [c-0.5, c+0.5) around it,
    as cv2 draws); points off the image count as table (0)."""
    h, w = labels.shape
    c = np.floor(pts[:, 0] + 0.5).astype(int)
    r = np.floor(pts[:, 1] + 0.5).astype(int)
    inside = (c >= 0) & (c < w) & (r >= 0) & (r < h)
    out = np.zeros(len(pts), dtype=labels.dtype)
    out[inside] = labels[r[inside], c[inside]]
    return out


def _jaw_points(corners: np.ndarray) -> np.ndarray:
    # Jaws are the two h edges: p1→p2 and p3→p0 (docs/conventions.md §1).
    return np.concatenate([_samples(corners[1], corners[2]), _samples(corners[3], corners[0])])


def _opening_points(corners: np.ndarray) -> np.ndarray:
    # The opening line joins the jaws' midpoints through the centre.
    return _samples((corners[3] + corners[0]) / 2, (corners[1] + corners[2]) / 2)


SCENES = [
    make_scene(scene_rng(11, i), size=size, negatives=True, depth=True)
    for i, size in enumerate([(320, 240)] * 30 + [(640, 480)] * 6 + [(200, 300)] * 4)
]


def test_positive_grasps_are_valid_for_their_object():
    checked = 0
    for sc in SCENES:
        pos = sc.grasps.label
        for c, k in zip(sc.grasps.corners[pos], sc.owner[pos], strict=False):
            jaws = _labels_at(sc.labels, _jaw_points(c))
            assert (jaws == 0).all(), "a jaw touches an object"
            opening = _labels_at(sc.labels, _opening_points(c))
            assert (opening == k).any(), "the opening line misses its object"
            checked += 1
    assert checked > 300  # 40 scenes × ≥ 2 objects × ≥ 2 grasps, with margin


def test_negative_grasps_are_invalid():
    n = 0
    for sc in SCENES:
        neg = ~sc.grasps.label
        for c, k in zip(sc.grasps.corners[neg], sc.owner[neg], strict=False):
            jaws = _labels_at(sc.labels, _jaw_points(c))
            assert (jaws == k).any(), "a negative grasp has both jaws off its object"
            n += 1
    assert n > 40


def test_every_shape_occurs_and_each_object_has_several_positives():
    kinds = {o.kind for sc in SCENES for o in sc.objects}
    assert kinds == set(SHAPES)
    for sc in SCENES:
        for k in range(1, len(sc.objects) + 1):
            assert sc.grasps.label[sc.owner == k].sum() >= 2


def test_objects_do_not_overlap():
    for sc in SCENES:
        h, w = sc.labels.shape
        masks = []
        for o in sc.objects:
            m = np.zeros((h, w), np.uint8)
            cv2.fillPoly(m, [np.round(o.polygon * 16).astype(np.int32)], 1, cv2.LINE_8, 4)
            masks.append(m.astype(bool))
        for i in range(len(masks)):
            for j in range(i + 1, len(masks)):
                assert not (masks[i] & masks[j]).any()
        # Each object's label pixels are its own polygon (nothing painted over it).
        for k, m in enumerate(masks, start=1):
            assert ((sc.labels == k) == m).all()


def test_grasps_and_objects_inside_the_image():
    for sc in SCENES:
        w, h = sc.size
        assert sc.image.shape == (h, w, 3) and sc.image.dtype == np.uint8
        assert sc.labels.shape == (h, w)
        c = sc.grasps.corners[sc.grasps.label]
        assert (c[..., 0] >= 0).all() and (c[..., 0] <= w - 1).all()
        assert (c[..., 1] >= 0).all() and (c[..., 1] <= h - 1).all()


def test_opening_is_a_little_wider_than_the_object():
    # The chord the opening line cuts through its object (points on the object × spacing) is
    # shorter than the opening w, and w exceeds it by a little: ≤ 1.7 × chord + 2 px.
    for sc in SCENES:
        pos = sc.grasps.label
        for c, k, w in zip(sc.grasps.corners[pos], sc.owner[pos], sc.grasps.w[pos], strict=False):
            pts = _opening_points(c)
            chord = (_labels_at(sc.labels, pts) == k).sum() * np.hypot(*(pts[1] - pts[0]))
            assert chord < w <= 1.7 * chord + 2


def test_depth_is_table_plane_with_objects_nearer():
    for sc in SCENES[:10]:
        d = sc.depth
        assert d.dtype == np.float32 and d.shape == sc.labels.shape
        table = sc.labels == 0
        # Fit a plane to the table pixels: residuals are the 0.5 mm noise only.
        yy, xx = np.nonzero(table)
        a = np.stack([xx, yy, np.ones_like(xx)], axis=1).astype(np.float64)
        coef, *_ = np.linalg.lstsq(a, d[table].astype(np.float64), rcond=None)
        assert np.std(d[table] - a @ coef) < 0.001
        assert 0.5 < coef[2] < 0.8
        yy, xx = np.mgrid[0 : d.shape[0], 0 : d.shape[1]]
        plane = coef[0] * xx + coef[1] * yy + coef[2]
        for k, o in enumerate(sc.objects, start=1):
            drop = np.median(plane[sc.labels == k] - d[sc.labels == k])
            assert drop == pytest.approx(o.height, abs=0.001)


def test_scene_depends_only_on_seed_and_index():
    a = list(scenes(3, seed=5, size=(160, 120), negatives=True))
    b = list(scenes(2, seed=5, start=1, size=(160, 120), negatives=True))
    for x, y in zip(a[1:], b, strict=False):
        assert np.array_equal(x.image, y.image)
        assert np.array_equal(x.grasps.corners, y.grasps.corners)
    c = make_scene(scene_rng(6, 1), size=(160, 120), negatives=True)
    assert not np.array_equal(a[1].image, c.image)


@pytest.mark.parametrize("fmt", ["cornell", "labelimg2"])
def test_cli_same_seed_gives_identical_bytes(tmp_path, fmt):
    if fmt not in converters.FORMATS:
        pytest.fail(f"format {fmt} is not registered")
    run = CliRunner().invoke
    args = ["--n", "4", "--size", "160x120", "--format", fmt, "--negatives", "--depth", "-q"]
    # XML records the image folder's name: the same OUT name in three places.
    for name, seed in (("a", "7"), ("b", "7"), ("c", "8")):
        r = run(main, ["synth", str(tmp_path / name / "ds"), "--seed", seed, *args])
        assert r.exit_code == 0, r.output
    a, b, c = (tree(tmp_path / n / "ds") for n in "abc")
    assert a == b
    assert set(a) == set(c) and a != c
    left = [p for n in "abc" for p in (tmp_path / n).iterdir() if p.name != "ds"]
    assert not left  # no temporary folder is left behind


def test_written_dataset_agrees_with_images(tmp_path):
    out = tmp_path / "ds"
    r = CliRunner().invoke(
        main,
        [
            "synth",
            str(out),
            "--n",
            "3",
            "--seed",
            "2",
            "--size",
            "200x150",
            "--negatives",
            "--depth",
            "--format",
            "cornell",
            "-q",
        ],
    )
    assert r.exit_code == 0, r.output
    ds = converters.read(out, "cornell")
    assert len(ds) == 3 and not ds.skips
    expected = list(scenes(3, seed=2, size=(200, 150), negatives=True, depth=True))
    for s, sc in zip(ds, expected, strict=False):
        img = cv2.imread(str(s.image), cv2.IMREAD_UNCHANGED)
        assert img.shape == (150, 200, 3)
        assert np.array_equal(img[..., ::-1], sc.image)
        dep = cv2.imread(str(s.depth), cv2.IMREAD_UNCHANGED)
        assert dep.dtype == np.float32 and np.array_equal(dep, sc.depth)
        # Cornell keeps positives in cpos and negatives in cneg; 6 decimals written.
        for lab in (True, False):
            got = s.grasps.corners[s.grasps.label == lab]
            want = sc.grasps.corners[sc.grasps.label == lab]
            np.testing.assert_allclose(got, want, atol=1e-5)


def test_depth_tiff_is_uncompressed_float32():
    d = np.arange(12, dtype=np.float32).reshape(3, 4) / 7
    data = encode_image(d, ".tiff")
    # Uncompressed: the raw float32 bytes appear verbatim in the file.
    assert d.tobytes() in data
    back = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.float32 and np.array_equal(back, d)


def test_bad_options_are_usage_errors(tmp_path):
    run = CliRunner().invoke
    for extra in (["--size", "12"], ["--shapes", "cube"], ["--objects", "3-1"], ["--size", "8x8"]):
        r = run(main, ["synth", str(tmp_path / "x"), "--n", "1", *extra])
        assert r.exit_code == 2, (extra, r.output)
        assert not (tmp_path / "x").exists()


def test_negatives_add_grasps_to_the_same_scenes():
    for i in range(5):
        a = make_scene(scene_rng(3, i), size=(320, 240))
        b = make_scene(scene_rng(3, i), size=(320, 240), negatives=True)
        assert np.array_equal(a.image, b.image)
        assert not (~a.grasps.label).any() and (~b.grasps.label).any()
        np.testing.assert_array_equal(b.grasps.corners[b.grasps.label], a.grasps.corners)


def test_clouds_give_back_the_depth_through_cornell_depth(tmp_path):
    # The cloud of a scene, turned into depth by `graspdata cornell depth` (GG-CNN's ‖xyz‖/1000),
    # is the scene's own --depth TIFF, to the cloud's 0.1 mm; its colours are the image's.
    run = CliRunner().invoke
    common = ["--n", "2", "--seed", "5", "--size", "48x40", "-q"]
    assert run(main, ["synth", str(tmp_path / "c"), "--clouds", *common]).exit_code == 0
    assert run(main, ["synth", str(tmp_path / "d"), "--depth", *common]).exit_code == 0
    r = run(main, ["cornell", "depth", str(tmp_path / "c"), "--size", "48x40", "-q"])
    assert r.exit_code == 0, r.output
    for sid in ("pcd0000", "pcd0001"):
        got = cv2.imread(str(tmp_path / "c" / f"{sid}d.tiff"), cv2.IMREAD_UNCHANGED)
        want = cv2.imread(str(tmp_path / "d" / f"{sid}d.tiff"), cv2.IMREAD_UNCHANGED)
        assert got.shape == (40, 48)
        np.testing.assert_allclose(got, want, atol=1e-4)
        lines = (tmp_path / "c" / f"{sid}.txt").read_text().splitlines()
        row, col = 7, 30  # the point of pixel (row 7, col 30) is line 10 + 7·48 + 30
        x, y, z, rgb, index = lines[10 + row * 48 + col].split()
        assert int(index) == row * 48 + col
        packed = int(np.float32(rgb).view(np.uint32))
        img = cv2.imread(str(tmp_path / "c" / f"{sid}r.png"))[..., ::-1]
        assert [packed >> 16 & 255, packed >> 8 & 255, packed & 255] == img[row, col].tolist()
