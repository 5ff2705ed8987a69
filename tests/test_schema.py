"""The five-parameter schema against the formulas of docs/conventions.md §1, computed by hand."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from graspdata.schema import GraspSet, corners_from_params, params_from_corners, wrap_pi


def test_corners_at_theta_zero():
    # c = (10, 20), w = 8, h = 4, θ = 0: u = (1, 0), v = (0, 1)
    # p0 = c - 4u - 2v = (6, 18); p1 = c + 4u - 2v = (14, 18); p2 = (14, 22); p3 = (6, 22)
    c = corners_from_params([10], [20], [8], [4], [0.0])
    assert c.shape == (1, 4, 2)
    np.testing.assert_allclose(c[0], [[6, 18], [14, 18], [14, 22], [6, 22]], atol=1e-12)


def test_corners_at_quarter_turn():
    # θ = π/2: u = (0, 1), v = (-1, 0)
    # p0 = c - 4u - 2v = (10 + 2, 20 - 4) = (12, 16); p1 = c + 4u - 2v = (12, 24)
    # p2 = c + 4u + 2v = (8, 24); p3 = c - 4u + 2v = (8, 16)
    c = corners_from_params([10], [20], [8], [4], [np.pi / 2])
    np.testing.assert_allclose(c[0], [[12, 16], [12, 24], [8, 24], [8, 16]], atol=1e-12)


def test_params_from_a_hand_clicked_quad():
    # A real Cornell rectangle (pcd0100r_annotations.txt, first group):
    # (262, 271) (315, 276) (312.1435, 306.2794) (259.1435, 301.2794)
    q = np.array([[262, 271], [315, 276], [312.1435, 306.2794], [259.1435, 301.2794]], float)
    x, y, w, h, t = params_from_corners(q[None])
    # centre = mean: x = (262+315+312.1435+259.1435)/4 = 287.071775
    assert x[0] == pytest.approx(287.071775)
    assert y[0] == pytest.approx((271 + 276 + 306.2794 + 301.2794) / 4)
    # w = |p1 - p0| = hypot(53, 5); h = |p2 - p1| = hypot(-2.8565, 30.2794)
    assert w[0] == pytest.approx(np.hypot(53, 5))
    assert h[0] == pytest.approx(np.hypot(-2.8565, 30.2794))
    # θ = atan2(5, 53) ≈ 0.09405 rad (≈ 5.39°, clockwise on screen)
    assert t[0] == pytest.approx(np.arctan2(5, 53))


def test_winding_does_not_change_parameters():
    # clockwise on screen vs counter-clockwise, first edge the same opening edge
    cw = np.array([[0, 0], [4, 0], [4, 2], [0, 2]], float)
    ccw = np.array([[0, 2], [4, 2], [4, 0], [0, 0]], float)
    a = GraspSet.from_corners(cw[None])
    b = GraspSet.from_corners(ccw[None])
    np.testing.assert_allclose(a.params, [[2, 1, 4, 2, 0]])
    np.testing.assert_allclose(b.params, a.params)


def test_theta_folds_into_half_open_range_but_corners_keep_facing():
    # p0 → p1 pointing left: atan2(0, -4) = π, folded to 0
    g = GraspSet.from_corners(np.array([[[4, 0], [0, 0], [0, 2], [4, 2]]], float))
    assert g.theta[0] == 0.0
    assert g.direction[0] == pytest.approx(np.pi)
    g2 = GraspSet.from_params(0, 0, 4, 2, 3 * np.pi / 2)
    assert g2.theta[0] == pytest.approx(np.pi / 2)
    assert g2.direction[0] == pytest.approx(3 * np.pi / 2)  # p0 → p1 points up (y down)


def test_wrap_pi_never_returns_pi():
    t = wrap_pi(np.array([-1e-18, np.pi, 2 * np.pi, -np.pi / 2]))
    assert np.all((t >= 0) & (t < np.pi))
    np.testing.assert_allclose(t, [0, 0, 0, np.pi / 2], atol=1e-15)


finite = st.floats(-1e4, 1e4, allow_nan=False)
size = st.floats(0.01, 1e3, allow_nan=False)


@given(finite, finite, size, size, st.floats(-10, 10, allow_nan=False))
def test_params_corners_round_trip(x, y, w, h, t):
    g = GraspSet.from_params(x, y, w, h, t)
    back = GraspSet.from_corners(g.corners)
    np.testing.assert_allclose(back.params[:, :4], [[x, y, w, h]], rtol=1e-9, atol=1e-7)
    d = abs(back.theta[0] - wrap_pi(t))
    assert min(d, np.pi - d) < 1e-7


def test_columns_indexing_concat_and_replace():
    g = GraspSet.from_params(
        [1, 2, 3], [0, 0, 0], 4, 2, 0, label=[True, False, True], name=["a", "b", "c"]
    )
    assert len(g) == 3
    assert list(g.positives().name) == ["a", "c"]
    assert list(g.negatives().x) == [2]
    assert np.isnan(g.score).all()
    both = GraspSet.concat([g, g[1]])
    assert len(both) == 4 and list(both.name) == ["a", "b", "c", "b"]
    s = g.replace(score=[0.1, 0.2, 0.3])
    np.testing.assert_allclose(s.score, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(s.corners, g.corners)
    with pytest.raises(ValueError):
        g.replace(x=[0, 0, 0])
    with pytest.raises(ValueError):
        GraspSet.from_params([1, 2], 0, 4, 2, 0, name=["a", "b", "c"])


def test_with_corners_keeps_attributes():
    g = GraspSet.from_params([5], [5], 4, 2, 0, label=[False], name=["n"], score=[0.5])
    moved = g.with_corners(g.corners + 10)
    assert moved.x[0] == 15 and moved.label[0] == np.False_ and moved.name[0] == "n"
    assert moved.score[0] == 0.5
