"""Quad geometry: the rectangle formula both ways, the rectangle test and its tolerance, areas."""

from __future__ import annotations

import numpy as np
import pytest

from graspdata import geometry as G
from graspdata import schema

# 4 × 2 box, p0→p1 along +x, p1→p2 along +y (the formula's own winding)
BOX = np.array([[[0, 0], [4, 0], [4, 2], [0, 2]]], dtype=float)


def test_corners_from_params_by_hand():
    # θ = π/2: u = w/2·(cos, sin) = (0, 2), v = h/2·(−sin, cos) = (−1, 0) around (10, 20)
    c = G.corners_from_params([10], [20], [4], [2], [np.pi / 2])
    np.testing.assert_allclose(c[0], [[11, 18], [11, 22], [9, 22], [9, 18]], atol=1e-12)


def test_corners_from_params_is_the_labelimg2_formula():
    # LabelImg2 / roLabelImg: p0 = (cx − w/2·cosα + h/2·sinα, cy − w/2·sinα − h/2·cosα), and
    # the other corners with the signs of w/2 and h/2 going (+, −), (+, +), (−, +).
    rng = np.random.default_rng(3)
    cx, cy, w, h, a = (
        rng.uniform(0, 500, 50),
        rng.uniform(0, 500, 50),
        *rng.uniform(1, 90, (2, 50)),
        rng.uniform(-7, 7, 50),
    )
    got = G.corners_from_params(cx, cy, w, h, a)
    for k, (su, sv) in enumerate([(-1, -1), (1, -1), (1, 1), (-1, 1)]):
        du, dv = su * w / 2, sv * h / 2
        np.testing.assert_allclose(got[:, k, 0], cx + du * np.cos(a) - dv * np.sin(a), atol=1e-9)
        np.testing.assert_allclose(got[:, k, 1], cy + du * np.sin(a) + dv * np.cos(a), atol=1e-9)


def test_corners_from_params_are_c_minus_u_minus_v_to_the_last_bit():
    # Written files keep their digits: each corner is (c ± u) ± v evaluated in that order,
    # u = w/2·(cos θ, sin θ), v = h/2·(−sin θ, cos θ); a length-1 centre broadcasts.
    rng = np.random.default_rng(4)
    x, y, w, h, t = rng.uniform(-500, 500, (5, 40))
    u = np.stack([np.cos(t) * (w / 2), np.sin(t) * (w / 2)], axis=-1)
    v = np.stack([-np.sin(t) * (h / 2), np.cos(t) * (h / 2)], axis=-1)
    c = np.stack([x, y], axis=-1)
    want = np.stack([c - u - v, c + u - v, c + u + v, c - u + v], axis=1)
    assert np.array_equal(G.corners_from_params(x, y, w, h, t), want)
    one = G.corners_from_params(x[:1], y[:1], w, h, t)
    assert np.array_equal(
        one, np.stack([c[:1] - u - v, c[:1] + u - v, c[:1] + u + v, c[:1] - u + v], axis=1)
    )


def test_params_round_trip():
    rng = np.random.default_rng(5)
    p = np.column_stack(
        [rng.uniform(-50, 700, 200), rng.uniform(-50, 500, 200), *rng.uniform(0.5, 80, (2, 200))]
    )
    theta = rng.uniform(0, np.pi, 200)
    back = G.params_from_corners(G.corners_from_params(*p.T, theta))
    np.testing.assert_allclose(np.column_stack(back[:4]), p, atol=1e-9)
    np.testing.assert_allclose(back[4], theta, atol=1e-9)


def test_schema_imports_the_same_functions():
    assert schema.corners_from_params is G.corners_from_params
    assert schema.params_from_corners is G.params_from_corners


def test_rect_deviation_by_hand_and_the_tolerance():
    # Moving p3 of BOX down by d: the centre moves d/4, w and h stay, so the rectangle is BOX
    # shifted by d/4 and p3 is 3d/4 from its corner (the other three d/4).
    for d in (1e-3, 2e-6, 1e-6):
        q = BOX.copy()
        q[0, 3, 1] += d
        assert G.rect_deviation(q)[0] == pytest.approx(0.75 * d, rel=1e-6)
    near, far = BOX.copy(), BOX.copy()
    near[0, 3, 1] += 1e-6  # 0.75e-6 px off
    far[0, 3, 1] += 2e-6  # 1.5e-6 px off
    assert G.is_rectangle(near)[0] and not G.is_rectangle(far)[0]
    assert G.is_rectangle(far, tol=2e-6)[0]


def test_either_winding_is_a_rectangle_and_keeps_its_winding():
    mirrored = BOX[:, ::-1].copy()  # p0 = (0, 2): p0→p1 along −y, p1→p2 along +x
    parallelogram = np.array([[[0, 0], [10, 0], [12, 4], [2, 4]]], dtype=float)
    quads = np.concatenate([BOX, mirrored, BOX[:, [1, 2, 3, 0]], parallelogram])
    assert G.is_rectangle(quads).tolist() == [True, True, True, False]
    # first_edge_rectangles gives each rectangle back as it is wound; corners_from_params of its
    # parameters winds the mirrored one the other way round (same points, other order)
    np.testing.assert_allclose(G.first_edge_rectangles(quads[:3]), quads[:3], atol=1e-12)
    again = G.corners_from_params(*G.params_from_corners(mirrored))
    assert not np.allclose(again, mirrored)
    np.testing.assert_allclose(np.sort(again[0], axis=0), np.sort(mirrored[0], axis=0), atol=1e-12)


def test_areas_of_a_dart_and_a_bow_tie():
    # dart (0,0),(4,0),(4,4),(2,1): shoelace ½|0 + 16 − 4 + 0| = 6, a simple polygon
    dart = np.array([[[0, 0], [4, 0], [4, 4], [2, 1]]], dtype=float)
    # bow tie (0,0),(6,4),(6,0),(0,2): lobes of area 2 and 8 around X = (2, 4/3); the shoelace
    # formula gives their difference
    bowtie = np.array([[[0, 0], [6, 4], [6, 0], [0, 2]]], dtype=float)
    quads = np.concatenate([BOX, dart, bowtie])
    assert G.is_convex(quads).tolist() == [True, False, False]
    np.testing.assert_allclose(G.shoelace_area(quads), [8, 6, 6])
    np.testing.assert_allclose(G.region_area(quads), [8, 6, 10])
    # counter-clockwise on screen is negative
    assert G.signed_area(BOX)[0] == 8 and G.signed_area(BOX[:, ::-1])[0] == -8
