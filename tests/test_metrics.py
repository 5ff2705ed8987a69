"""Rotated-rectangle IoU (exact and raster), angle difference, and rectangle-metric scoring."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import shapely
from conftest import gs
from hypothesis import given, settings
from hypothesis import strategies as st

from graspdata import iou as iou_kernels
from graspdata import metrics as M
from graspdata.errors import DataError
from graspdata.geometry import is_convex
from graspdata.schema import GraspSet, corners_from_params

SQRT2 = math.sqrt(2)


def rect(x, y, w, h, theta=0.0) -> np.ndarray:
    """One rectangle's corners, (1, 4, 2)."""
    return corners_from_params([x], [y], [w], [h], [theta])


def box(x0, y0, x1, y1) -> np.ndarray:
    """Axis-aligned box [x0, x1] × [y0, y1] as corners."""
    return np.array([[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]], dtype=float)


def one(a, b, mode="exact") -> float:
    return float(M.iou(a, b, mode)[0])


def correct(pred: GraspSet, gt: GraspSet, **rule) -> bool:
    """Whether one predicted grasp is correct against ``gt`` (one image) under the match rule."""
    return bool(M.score({"s": gt}, {"s": pred}, **rule).correct[0])


# -- hand-computed exact IoU --------------------------------------------------------------------
def test_identical_is_one():
    a = rect(30, 40, 50, 20, 0.7)
    assert one(a, a) == pytest.approx(1.0, abs=1e-12)


def test_disjoint_is_zero():
    # [0,2]² and [5,7]² share nothing
    assert one(box(0, 0, 2, 2), box(5, 5, 7, 7)) == 0.0


def test_contained():
    # 2×2 inside 4×4: inter = 4, union = 16 → 0.25
    assert one(box(0, 0, 4, 4), box(1, 1, 3, 3)) == pytest.approx(0.25, abs=1e-12)


def test_half_overlapping_axis_aligned():
    # [0,2]×[0,2] and [1,3]×[0,2]: inter = 1·2 = 2, union = 4 + 4 − 2 = 6 → 1/3
    assert one(box(0, 0, 2, 2), box(1, 0, 3, 2)) == pytest.approx(1 / 3, abs=1e-12)


def test_two_squares_at_45_degrees():
    # Side-2 squares on one centre, one turned 45°: the turned one's corners (at √2 from the
    # centre) poke past the other's sides (at 1) by √2 − 1; each cut-off corner is a right
    # isosceles triangle of height √2 − 1, base 2(√2 − 1), area (√2 − 1)².
    # inter = 4 − 4(√2 − 1)² = 8√2 − 8; union = 8 − inter = 16 − 8√2;
    # IoU = (8√2 − 8) / (16 − 8√2) = (√2 − 1) / (√2(√2 − 1)) = 1/√2.
    a, b = rect(0, 0, 2, 2, 0.0), rect(0, 0, 2, 2, np.pi / 4)
    assert one(a, b) == pytest.approx(1 / SQRT2, abs=1e-12)
    inter = 8 * SQRT2 - 8
    assert float(M.polygon_area(a)[0]) + float(M.polygon_area(b)[0]) - inter == pytest.approx(
        16 - 8 * SQRT2
    )


def test_touching_edges_is_zero():
    # [0,2]² and [2,4]×[0,2] share only the segment x = 2: area 0
    assert one(box(0, 0, 2, 2), box(2, 0, 4, 2)) == 0.0
    # touching at one corner only
    assert one(box(0, 0, 2, 2), box(2, 2, 4, 4)) == 0.0


def test_zero_area_grasp_no_nan_no_warning():
    a = np.concatenate([rect(5, 5, 0, 4), rect(5, 5, 4, 0), rect(5, 5, 0, 0), rect(5, 5, 0, 0)])
    b = np.concatenate([rect(5, 5, 4, 4), rect(5, 5, 4, 4), rect(5, 5, 4, 4), rect(5, 5, 0, 0)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = M.iou(a, b)
        m = M.iou_matrix(a, b)
        r = M.score(
            {"s": GraspSet.from_params(5, 5, 4, 4, 0)},
            {"s": GraspSet.from_params(5, 5, 0, 0, 0)},
        )
    assert v.tolist() == [0.0, 0.0, 0.0, 0.0]
    assert np.isfinite(m).all() and (m[:, 3] == 0).all()
    assert r.n_correct == 0 and r.top1_iou.tolist() == [0.0]


def test_exactly_quarter_iou_fails_strict_threshold():
    # [0,5]×[0,1] and [3,8]×[0,1]: inter = 2·1 = 2, union = 5 + 5 − 2 = 8 → exactly 0.25
    a, b = box(0, 0, 5, 1), box(3, 0, 8, 1)
    assert one(a, b) == 0.25
    ga, gb = GraspSet.from_corners(a), GraspSet.from_corners(b)
    assert not correct(ga, gb)
    assert correct(ga, gb, iou_threshold=0.2499)


def test_graspset_uses_rect_corners_not_kept():
    # A hand-clicked quad (p2 pulled in); the metric uses the five parameters' rectangle.
    quad = np.array([[[0, 0], [10, 0], [9, 5], [0, 5]]], dtype=float)
    g = GraspSet.from_corners(quad)
    assert one(g, g.rect_corners) == pytest.approx(1.0)
    assert one(g, quad) < 1.0


# -- angles --------------------------------------------------------------------------------------
def test_angle_diff_wraps_mod_pi():
    # 179° vs 1°: 178° mod 180° is 178°, i.e. 2° the other way round
    assert np.rad2deg(M.angle_diff(np.deg2rad(179), np.deg2rad(1))) == pytest.approx(2.0)
    assert np.rad2deg(M.angle_diff(np.deg2rad(10), np.deg2rad(100))) == pytest.approx(90.0)
    assert M.angle_diff(0.3, 0.3 + np.pi) == pytest.approx(0.0, abs=1e-12)
    d = M.angle_diff(np.linspace(-10, 10, 101), 0.37)
    assert (d >= 0).all() and (d <= np.pi / 2).all()


def test_exactly_30_degrees_passes():
    # θ = 0.061 and θ + π/6: in floating point their difference comes out 1 ulp (1.1e-16) above
    # π/6, so a bare ≤ would fail; the rule's tolerance lets "30° in radians" pass.
    theta = 0.061
    assert M.angle_diff(theta + np.pi / 6, theta) > np.pi / 6
    gt = GraspSet.from_params(50, 50, 40, 20, theta)
    for delta in (np.deg2rad(30), np.pi / 6, -np.pi / 6):
        pred = GraspSet.from_params(50, 50, 40, 20, theta + delta)
        assert correct(pred, gt), delta
    # the same boxes a hair past 30° do not match
    pred = GraspSet.from_params(50, 50, 40, 20, theta + np.deg2rad(30.001))
    assert not correct(pred, gt)


def test_thresholds_are_parameters():
    gt = GraspSet.from_params(50, 50, 40, 20, 0.0)
    pred = GraspSet.from_params(50, 50, 40, 20, np.deg2rad(20))
    assert correct(pred, gt)
    assert not correct(pred, gt, angle_threshold=np.deg2rad(15))
    assert not correct(pred, gt, iou_threshold=0.99)


def test_only_positive_ground_truth_counts():
    gt = GraspSet.from_params(50, 50, 40, 20, 0.0, label=[False])
    pred = GraspSet.from_params(50, 50, 40, 20, 0.0)
    assert not correct(pred, gt)


# -- properties ----------------------------------------------------------------------------------
coord = st.floats(-100, 100, allow_nan=False, allow_subnormal=False)
size = st.one_of(st.just(0.0), st.floats(0.01, 80, allow_subnormal=False))
angle = st.floats(0, 2 * np.pi, allow_nan=False, allow_subnormal=False)
offset = st.floats(-40, 40, allow_nan=False, allow_subnormal=False)


@st.composite
def pairs(draw, n=8):
    """n rectangle pairs, the second near the first so most overlap."""
    a, b = [], []
    for _ in range(n):
        x, y = draw(coord), draw(coord)
        a.append((x, y, draw(size), draw(size), draw(angle)))
        b.append((x + draw(offset), y + draw(offset), draw(size), draw(size), draw(angle)))
    return np.array(a), np.array(b)


def corners(p: np.ndarray) -> np.ndarray:
    return corners_from_params(*p.T)


def shapely_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    pa, pb = shapely.polygons(a), shapely.polygons(b)
    inter = shapely.area(shapely.intersection(pa, pb))
    union = shapely.area(pa) + shapely.area(pb) - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


@settings(max_examples=150, deadline=None)
@given(pairs())
def test_exact_agrees_with_shapely(ab):
    a, b = corners(ab[0]), corners(ab[1])
    np.testing.assert_allclose(M.iou(a, b), shapely_iou(a, b), rtol=0, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(pairs())
def test_iou_symmetric_bounded_and_self_one(ab):
    a, b = corners(ab[0]), corners(ab[1])
    for mode in M.IOU_MODES:
        v = M.iou(a, b, mode)
        np.testing.assert_allclose(v, M.iou(b, a, mode), atol=1e-12)
        assert ((v >= 0) & (v <= 1)).all()
    positive = (ab[0][:, 2] > 0) & (ab[0][:, 3] > 0)
    np.testing.assert_allclose(M.iou(a, a)[positive], 1.0, atol=1e-12)
    assert (M.iou(a, a)[~positive] == 0).all()


@settings(max_examples=100, deadline=None)
@given(pairs(), angle, coord, coord)
def test_iou_invariant_under_common_rotation_and_translation(ab, phi, tx, ty):
    pa, pb = ab[0].copy(), ab[1].copy()
    rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    moved = []
    for p in (pa, pb):
        q = p.copy()
        q[:, :2] = p[:, :2] @ rot.T + [tx, ty]
        q[:, 4] = p[:, 4] + phi
        moved.append(q)
    before = M.iou(corners(pa), corners(pb))
    after = M.iou(corners(moved[0]), corners(moved[1]))
    np.testing.assert_allclose(after, before, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(pairs())
def test_theta_plus_pi_is_the_same_grasp(ab):
    pa, pb = ab
    turned = pa.copy()
    turned[:, 4] += np.pi
    for mode in M.IOU_MODES:
        np.testing.assert_allclose(
            M.iou(corners(turned), corners(pb), mode),
            M.iou(corners(pa), corners(pb), mode),
            atol=1e-9 if mode == "exact" else 0,
        )


def test_pairwise_matches_elementwise_and_far_pairs_are_zero():
    rng = np.random.default_rng(3)
    n, m = 40, 30
    pa = np.column_stack(
        [
            rng.uniform(0, 200, n),
            rng.uniform(0, 200, n),
            rng.uniform(5, 50, (n, 2)),
            rng.uniform(0, np.pi, n),
        ]
    )
    pb = np.column_stack(
        [
            rng.uniform(0, 200, m),
            rng.uniform(0, 200, m),
            rng.uniform(5, 50, (m, 2)),
            rng.uniform(0, np.pi, m),
        ]
    )
    a, b = corners(pa), corners(pb)
    for mode in M.IOU_MODES:
        mat = M.iou_matrix(a, b, mode)
        ii, jj = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
        ref = M.iou(a[ii.ravel()], b[jj.ravel()], mode).reshape(n, m)
        np.testing.assert_allclose(mat, ref, atol=1e-12)
        assert 0 < (mat > 0).sum() < mat.size  # both overlapping and far pairs present
    far = M.iou_matrix(rect(0, 0, 10, 10), rect(1000, 1000, 10, 10))
    assert far.tolist() == [[0.0]]


def test_elementwise_large_batch_crosses_chunks():
    rng = np.random.default_rng(4)
    n = iou_kernels._CHUNK * 2 + 17
    x, y = rng.uniform(0, 100, n), rng.uniform(0, 100, n)
    w, h = rng.uniform(5, 30, n), rng.uniform(5, 30, n)
    a = corners_from_params(x, y, w, h, rng.uniform(0, 3, n))
    b = corners_from_params(
        x + rng.normal(0, 5, n),
        y + rng.normal(0, 5, n),
        rng.uniform(5, 30, n),
        rng.uniform(5, 30, n),
        rng.uniform(0, 3, n),
    )
    idx = rng.choice(n, 300, replace=False)
    np.testing.assert_allclose(M.iou(a, b)[idx], shapely_iou(a[idx], b[idx]), atol=1e-9)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="NaN"):
        M.iou(np.full((1, 4, 2), np.nan), rect(0, 0, 1, 1))
    with pytest.raises(ValueError, match="as many"):
        M.iou(rect(0, 0, 1, 1), np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match="iou_mode"):
        M.iou(rect(0, 0, 1, 1), rect(0, 0, 1, 1), mode="pixels")


# -- raster mode (hand-counted lattice points) ----------------------------------------------------
def test_raster_square_holds_nine_points():
    # corners (0,0),(2,0),(2,2),(0,2), closed boundary: rows 0,1,2 × cols 0,1,2 = 9 points
    assert M.lattice_points(box(0, 0, 2, 2)).tolist() == [9]
    assert one(box(0, 0, 2, 2), box(0, 0, 2, 2), "raster") == 1.0


def test_raster_diamond_counts_boundary_points():
    # |x − 2| + |y − 2| ≤ 2: rows 0..4 hold 1, 3, 5, 3, 1 points = 13 (8 of them on the edges)
    d = np.array([[[2, 0], [4, 2], [2, 4], [0, 2]]], dtype=float)
    assert M.lattice_points(d).tolist() == [13]


def test_raster_half_pixel_square():
    # [0.5, 2.5]² contains cols 1, 2 × rows 1, 2 = 4 points
    assert M.lattice_points(box(0.5, 0.5, 2.5, 2.5)).tolist() == [4]


def test_raster_clips_negative_coordinates():
    # x in [−1, 1], y in [0, 2]: cols −1, 0, 1 × rows 0..2 = 9 points, but the canvas starts at
    # col 0, so col −1 is lost: 2 × 3 = 6
    part = box(-1, 0, 1, 2)
    assert M.lattice_points(part).tolist() == [6]
    # against [0,2]²: both hold cols 0, 1 × rows 0..2 (6), union 9 → 6/9; exactly 1/3
    assert one(part, box(0, 0, 2, 2), "raster") == pytest.approx(6 / 9)
    assert one(part, box(0, 0, 2, 2)) == pytest.approx(1 / 3)
    # entirely at negative coordinates: no points, IoU 0 (not NaN)
    assert one(box(-5, -5, -1, -1), box(-5, -5, -1, -1), "raster") == 0.0


def test_raster_half_overlap_and_touching_differ_from_exact():
    # [0,2]² (9 points) and [1,3]×[0,2] (9): shared cols 1, 2 × rows 0..2 = 6, union 12 → 0.5
    assert one(box(0, 0, 2, 2), box(1, 0, 3, 2), "raster") == 0.5
    # touching at x = 2: the shared column holds 3 points, union 9 + 9 − 3 = 15 → 0.2
    assert one(box(0, 0, 2, 2), box(2, 0, 4, 2), "raster") == pytest.approx(0.2)


def test_raster_zero_area_grasp_counts_its_segment():
    # the family counts lattice points on a segment too: (0,1)-(4,1) holds 5 points
    seg = rect(2, 1, 4, 0)
    assert M.lattice_points(seg).tolist() == [5]
    # against [0,4]×[0,2] (15 points): all 5 shared → 5/15
    assert one(seg, box(0, 0, 4, 2), "raster") == pytest.approx(1 / 3)


def test_raster_matches_brute_force_point_test():
    # Independent count: shapely's covers() on every lattice point of the canvas.
    rng = np.random.default_rng(7)
    n = 60
    p = np.column_stack(
        [
            rng.uniform(-8, 30, n),
            rng.uniform(-8, 30, n),
            rng.uniform(0.5, 20, n),
            rng.uniform(0.5, 12, n),
            rng.uniform(0, np.pi, n),
        ]
    )
    c = corners(p)
    gx, gy = np.meshgrid(np.arange(60), np.arange(60))
    pts = shapely.points(gx.ravel(), gy.ravel())
    cover = np.array([shapely.covers(shapely.polygons(ci), pts) for ci in c])
    assert M.lattice_points(c).tolist() == cover.sum(axis=1).tolist()
    i, j = np.triu_indices(n, 1)
    inter = (cover[i] & cover[j]).sum(axis=1)
    union = (cover[i] | cover[j]).sum(axis=1)
    ref = np.where(union > 0, inter / np.maximum(union, 1), 0.0)
    np.testing.assert_allclose(M.iou(c[i], c[j], "raster"), ref, atol=1e-12)


# -- scoring -------------------------------------------------------------------------------------
def test_score_top1_topk_missing_and_negatives():
    gt = {
        "a": gs((10, 10, 20, 10, 0), (100, 100, 20, 10, 0)),
        "b": gs((50, 50, 20, 10, 1.0)),
        "c": gs((50, 50, 20, 10, 1.0), label=[False]),  # negatives only
        "d": gs((50, 50, 20, 10, 0)),  # no prediction at all
    }
    preds = {
        # best score first: a cross on the first GT (IoU 1/3 at 90°: wrong), then a near hit
        "a": gs((10, 10, 20, 10, np.pi / 2), (100, 100, 20, 10, 0.1), score=[0.9, 0.5]),
        "b": gs((50, 50, 20, 10, 1.0 + np.pi)),
        "c": gs((50, 50, 20, 10, 1.0)),
    }
    r = M.score(gt, preds)
    assert r.ids == ["a", "b", "c", "d"]
    assert r.correct.tolist() == [False, True, False, False]
    assert (r.images, r.n_correct, r.accuracy) == (4, 1, 0.25)
    assert r.missing == ["d"] and r.no_positive == ["c"]
    assert r.n_pred.tolist() == [2, 1, 1, 0] and r.n_gt.tolist() == [2, 1, 0, 1]
    # top-1 of "a": 20×10 crossed by 10×20 on one centre: inter 10·10 = 100, union 300 → 1/3
    assert r.top1_iou[0] == pytest.approx(1 / 3)
    assert np.rad2deg(r.top1_angle_error[0]) == pytest.approx(90)
    assert np.isnan(r.top1_iou[2:]).all()
    assert r.mean_top1_iou() == pytest.approx((1 / 3 + 1) / 2)
    # any of the best two: "a" is now right with its second grasp
    r2 = M.score(gt, preds, top_k=2)
    assert r2.correct.tolist() == [True, True, False, False]
    assert r2.first_correct.tolist() == [2, 1, 0, 0]
    assert M.score(gt, preds, top_k=None).correct.tolist() == r2.correct.tolist()


def test_score_ranks_by_score_then_file_order():
    gt = {"s": gs((50, 50, 40, 20, 0))}
    good, bad = (50, 50, 40, 20, 0), (150, 150, 40, 20, 0)
    assert M.score(gt, {"s": gs(bad, good, score=[0.1, 0.8])}).n_correct == 1
    assert M.score(gt, {"s": gs(good, bad, score=[0.1, 0.8])}).n_correct == 0
    # no scores: file order is the rank
    assert M.score(gt, {"s": gs(good, bad)}).n_correct == 1
    assert M.score(gt, {"s": gs(bad, good)}).n_correct == 0


def test_score_accuracy_table_and_thresholds():
    # pred shifted by 4 px along w: inter (40 − 4)·20 = 720, union 800 + 800 − 720 = 880
    # → IoU 720/880 = 0.8182; a second image at IoU 1/3 (crossed, but angle 0 vs 0)
    gt = {"p": gs((50, 50, 40, 20, 0)), "q": gs((50, 50, 20, 10, 0))}
    preds = {"p": gs((54, 50, 40, 20, 0)), "q": gs((50, 50, 10, 20, 0))}
    r = M.score(gt, preds)
    assert r.match_iou == pytest.approx([720 / 880, 1 / 3])
    table = r.accuracy_at()
    assert list(table) == [0.25, 0.30, 0.35, 0.40, 0.45, 0.50]
    assert table[0.25] == 1.0 and table[0.30] == 1.0 and table[0.35] == 0.5
    assert M.score(gt, preds, iou_threshold=0.5).n_correct == 1


def test_score_rejects_unknown_ids_and_bad_options():
    gt = {"s": gs((50, 50, 40, 20, 0))}
    with pytest.raises(DataError, match="'t'"):
        M.score(gt, {"t": gs((50, 50, 40, 20, 0))})
    with pytest.raises(ValueError):
        M.score(gt, {}, top_k=0)
    with pytest.raises(ValueError):
        M.score(gt, {}, gt_corners="raw")


def test_score_kept_corners_and_rounding():
    # A hand-clicked quad whose rectangle (five parameters) differs from the kept corners.
    quad = np.array([[[10.4, 10.4], [30.6, 10.4], [30.6, 20.6], [10.4, 20.6]]])
    gt = {"s": GraspSet.from_corners(quad)}
    pred = {"s": GraspSet.from_corners(quad)}
    assert M.score(gt, pred, gt_corners="kept").top1_iou[0] == pytest.approx(1.0)
    # rounded corners [10, 31] × [10, 21]: area 21·11 = 231, the prediction 20.2·10.2 = 206.04
    # lies inside it → IoU 206.04 / 231
    r = M.score(gt, pred, gt_corners="kept-rounded")
    assert r.top1_iou[0] == pytest.approx(206.04 / 231)


def test_default_gt_corners_follow_the_mode():
    # The hand-clicked quad above: exact scores it as read (IoU 1 with itself), raster rounds it
    # (its 21 × 11 lattice points hold the prediction's 20 × 10 of x ∈ 11..30, y ∈ 11..20)
    quad = np.array([[[10.4, 10.4], [30.6, 10.4], [30.6, 20.6], [10.4, 20.6]]])
    gt, pred = {"s": GraspSet.from_corners(quad)}, {"s": GraspSet.from_corners(quad)}
    r = M.score(gt, pred)
    assert (r.gt_corners, r.top1_iou[0]) == ("kept", pytest.approx(1.0))
    r = M.score(gt, pred, iou_mode="raster")
    assert r.gt_corners == "kept-rounded"
    assert r.top1_iou[0] == pytest.approx(20 * 10 / (22 * 12))


def test_kept_rounded_takes_the_angle_of_the_rounded_corners():
    # p0 = (10.5, 10.5), p1 = (20.4, 15.6): as read the opening points atan(5.1 / 9.9) = 27.3°
    # from the x axis. Rounded half to even (Python's round, as in GG-CNN's loader) p0 is
    # (10, 10), p1 (20, 16): atan(6 / 10) = 30.96°, past 30° from a prediction at 0°. (Rounded
    # half up, p0 would be (11, 11): atan(5 / 9) = 29.05°, a match.)
    quad = np.array([[[10.5, 10.5], [20.4, 15.6], [15.2, 25.6], [5.2, 20.6]]])
    g = GraspSet.from_corners(quad)
    pred = {"s": GraspSet.from_params(g.x, g.y, 11, 11, 0.0)}
    kept = M.score({"s": g}, pred, gt_corners="kept")
    assert np.rad2deg(kept.top1_angle_error[0]) == pytest.approx(np.rad2deg(np.arctan2(5.1, 9.9)))
    assert kept.n_correct == 1 and kept.top1_iou[0] > 0.5
    for mode in M.IOU_MODES:
        r = M.score({"s": g}, pred, gt_corners="kept-rounded", iou_mode=mode)
        assert np.rad2deg(r.top1_angle_error[0]) == pytest.approx(np.rad2deg(np.arctan2(6, 10)))
        assert r.n_correct == 0 and r.top1_iou[0] > 0.5


# -- quads that are not convex -------------------------------------------------------------------
# A dart: (0,0) → (4,0) → (4,4) → (2,1), reflex at (2,1). Shoelace area
# ½·(0 + 16 + (4·1 − 2·4) + 0) = 6. Its lattice points, row by row (left edge x = 2y below row 1,
# x = 2 + ⅔(y − 1) above, right edge x = 4): rows 0..4 hold 5, 3, 2, 1, 1 = 12.
DART = np.array([[[0, 0], [4, 0], [4, 4], [2, 1]]], dtype=float)
# A bow tie: (0,0) → (6,4) → (6,0) → (0,2). Edges y = 2x/3 and y = 2 − x/3 cross at X = (2, 4/3).
# Lobes (0,0),(2,4/3),(0,2): area ½·2·2 = 2, and (2,4/3),(6,4),(6,0): ½·4·4 = 8; together 10
# (the shoelace formula gives their difference, 6). Lattice points: the left lobe holds
# (0,0), (0,1), (1,1), (0,2) = 4; the right one rows 0..4: 1, 4 (x 3..6), 4, 2 (x 5, 6), 1 = 12;
# X is no lattice point, so 16.
BOWTIE = np.array([[[0, 0], [6, 4], [6, 0], [0, 2]]], dtype=float)


def test_dart_both_argument_orders():
    # inside [0,4]² (area 16, 25 points): exact 6/16, raster 12/25
    square = box(0, 0, 4, 4)
    assert M.polygon_area(DART).tolist() == [6.0] and M.lattice_points(DART).tolist() == [12]
    for a, b in ((DART, square), (square, DART)):
        assert one(a, b) == pytest.approx(6 / 16, abs=1e-12)
        assert one(a, b, "raster") == pytest.approx(12 / 25)
    # [2,6]×[0,4] cuts the dart at x = 2: (2,0),(4,0),(4,4),(2,1), area ½·(16 − 4 − 2) = 5,
    # union 6 + 16 − 5 = 17. (Clipping the square by the dart's four half-planes would give 2.)
    right = box(2, 0, 6, 4)
    assert one(right, DART) == pytest.approx(5 / 17, abs=1e-12)
    assert one(DART, right) == pytest.approx(5 / 17, abs=1e-12)
    # shared points: the dart's at x ≥ 2: rows 0..4 hold 3, 3, 2, 1, 1 = 10; union 12 + 25 − 10
    assert one(right, DART, "raster") == pytest.approx(10 / 27)


def test_bowtie_is_its_two_lobes():
    frame = box(0, 0, 6, 4)  # area 24, 7 × 5 = 35 points, holds the whole bow tie
    assert M.polygon_area(BOWTIE) == pytest.approx([10.0])
    assert float(shapely.area(shapely.make_valid(shapely.polygons(BOWTIE[0])))) == 10.0
    assert M.lattice_points(BOWTIE).tolist() == [16]
    for a, b in ((BOWTIE, frame), (frame, BOWTIE)):
        assert one(a, b) == pytest.approx(10 / 24, abs=1e-12)
        assert one(a, b, "raster") == pytest.approx(16 / 35)
    assert one(BOWTIE, BOWTIE) == pytest.approx(1.0) and one(BOWTIE, BOWTIE, "raster") == 1.0
    # the right lobe alone, the triangle (2,4/3),(6,4),(6,0): 8 / 10 exact, 12 / 16 raster
    lobe = np.array([[[2, 4 / 3], [6, 4], [6, 0], [6, 0]]])
    assert one(lobe, BOWTIE) == pytest.approx(0.8, abs=1e-12)
    assert one(lobe, BOWTIE, "raster") == pytest.approx(12 / 16)
    # scored as kept ground truth, not refused
    r = M.score({"s": GraspSet.from_corners(BOWTIE)}, {"s": GraspSet.from_corners(frame)})
    assert r.top1_iou[0] == pytest.approx(10 / 24)


def hand_clicked(rng, n: int, jitter: float) -> np.ndarray:
    """Rectangles with every corner moved by up to ``jitter`` px: many not convex, some crossed."""
    p = np.column_stack(
        [rng.uniform(5, 40, (n, 2)), rng.uniform(2, 20, (n, 2)), rng.uniform(0, np.pi, n)]
    )
    return corners(p) + rng.uniform(-jitter, jitter, (n, 4, 2))


def test_general_quads_agree_with_shapely():
    # shapely's exact intersection of make_valid polygons (a crossed quad: its two lobes), and
    # its covers() on every lattice point for the raster count
    rng = np.random.default_rng(11)
    a, b = hand_clicked(rng, 400, 6.0), hand_clicked(rng, 400, 6.0)
    kinds = is_convex(a) & is_convex(b)
    assert 40 < (~kinds).sum() < 400  # both kinds present
    pa = shapely.make_valid(shapely.polygons(a))
    pb = shapely.make_valid(shapely.polygons(b))
    inter = shapely.area(shapely.intersection(pa, pb))
    ref = inter / (shapely.area(pa) + shapely.area(pb) - inter)
    np.testing.assert_allclose(M.iou(a, b), ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(M.polygon_area(a), shapely.area(pa), atol=1e-9)
    gx, gy = np.meshgrid(np.arange(60), np.arange(60))
    pts = shapely.points(gx.ravel(), gy.ravel())
    k = 120
    ca = np.array([shapely.covers(p, pts) for p in pa[:k]])
    cb = np.array([shapely.covers(p, pts) for p in pb[:k]])
    assert M.lattice_points(a[:k]).tolist() == ca.sum(axis=1).tolist()
    ref = (ca & cb).sum(axis=1) / np.maximum((ca | cb).sum(axis=1), 1)
    np.testing.assert_allclose(M.iou(a[:k], b[:k], "raster"), ref, atol=1e-12)
    # pairwise goes the same way
    np.testing.assert_allclose(M.iou_matrix(a[:30], b[:30]).diagonal(), M.iou(a[:30], b[:30]))


def test_score_no_images():
    r = M.score({}, {})
    assert r.images == 0 and math.isnan(r.accuracy)
