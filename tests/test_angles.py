"""Angle conventions against hand-worked values, and every A → B → A round trip."""

import itertools

import numpy as np
import pytest
from click.testing import CliRunner

from graspdata import angles as A
from graspdata.cli import main

PI = np.pi


@pytest.mark.parametrize(
    "value, src, dst, expected",
    [
        # LabelImg2 writes 2π − 0.5 = 5.783185 for a box turned 0.5 rad counter-clockwise;
        # as a grasp that is 5.783185 − π = 2.641592 (mod π)
        (5.783185, "labelimg2", "image", 5.783185 - PI),
        (90.0, "clock-deg", "image", PI / 2),  # heading at 3 o'clock: w edge vertical
        (350.0, "clock-deg", "labelimg2", np.radians(350)),  # facing kept
        (-45.0, "jacquard", "image", 3 * PI / 4),  # clockwise −45° = 135° folded into [0, π)
        (3 * PI / 4, "image", "jacquard", -45.0),
        (PI / 6, "image", "ggcnn", -PI / 6),  # GG-CNN counts counter-clockwise
        (3 * PI / 4, "image", "ggcnn", PI / 4),  # −3π/4 wrapped into [−π/2, π/2)
        (PI / 4, "image", "opencv", 45.0),
        (-30.0, "opencv", "image", 5 * PI / 6),
        (2.0, "image", "le90", 2.0 - PI),
        (-0.5, "le135", "image", PI - 0.5),
        (3.0, "image", "le135", 3.0 - PI),  # 3.0 > 3π/4 = 2.356, folded to 3.0 − π
        (2.0, "image", "rolabelimg", 2.0),
        (PI / 6, "image", "torchvision", -30.0),  # torchvision counts counter-clockwise
        (-150.0, "torchvision", "image", 5 * PI / 6),
        (0.3, "image", "oc-0x", 0.3),
        (0.0, "image", "oc-0x", PI),  # the half turn (0, π]: π means "swap w and h"
    ],
)
def test_hand_worked_conversions(value, src, dst, expected):
    assert A.convert([value], src, dst)[0] == pytest.approx(expected, abs=1e-9)


def test_box_level_le90_swaps_to_long_edge():
    # w = 5 < h = 10 at θ = 0.3: the long edge points at 0.3 + π/2 = 1.8708, in [−π/2, π/2)
    # that is 1.8708 − π = −1.2708
    w, h, a = A.box_to("le90", [5.0], [10.0], [0.3])
    assert (w[0], h[0]) == (10.0, 5.0)
    assert a[0] == pytest.approx(0.3 + PI / 2 - PI)
    w, h, a = A.box_to("le90", [10.0], [5.0], [0.3])
    assert (w[0], h[0], a[0]) == (10.0, 5.0, pytest.approx(0.3))


def test_box_level_oc_quarter_fold():
    # θ = 0.1: folding into [−π/2, 0) subtracts π/2, which lands on the h edge → swap
    w, h, a = A.box_to("oc", [10.0, 10.0], [5.0, 5.0], [0.1, 1.7])
    np.testing.assert_allclose(w, [5, 10])
    np.testing.assert_allclose(h, [10, 5])
    np.testing.assert_allclose(a, [0.1 - PI / 2, 1.7 - PI])  # 1.7 − π: same edge, no swap


def test_box_level_oc_0x_range_is_open_at_zero():
    # θ = 0: mmrotate 0.x wants (0, π/2], so the box turns to its h edge at π/2 (swapped)
    w, h, a = A.box_to("oc-0x", [10.0, 10.0, 10.0], [5.0, 5.0, 5.0], [0.0, PI / 2, 1.7])
    np.testing.assert_allclose(w, [5, 10, 5])
    np.testing.assert_allclose(h, [10, 5, 10])
    np.testing.assert_allclose(a, [PI / 2, PI / 2, 1.7 - PI / 2])
    assert A.needs_swap([PI, PI / 2, 0.0], "oc-0x").tolist() == [True, False, True]


def _mmrotate0_poly2obb_oc(corners):
    """mmrotate 0.x poly2obb_np_oc: cv2.minAreaRect, then turned into (0°, 90°]."""
    import cv2

    (x, y), (w, h), a = cv2.minAreaRect(corners.astype(np.float32))
    while not 0 < a <= 90:
        if a == -90:
            a += 180
        else:
            a += 90
            w, h = h, w
    return w, h, np.radians(a)


def _mmrotate0_obb2poly_oc(x, y, w, h, a):
    """mmrotate 0.x obb2poly_np_oc: the four corners of (x, y, w, h, a)."""
    wx, wy = w / 2 * np.cos(a), w / 2 * np.sin(a)
    hx, hy = -h / 2 * np.sin(a), h / 2 * np.cos(a)
    return np.array(
        [
            [x - wx - hx, y - wy - hy],
            [x + wx - hx, y + wy - hy],
            [x + wx + hx, y + wy + hy],
            [x - wx + hx, y - wy + hy],
        ]
    )


def test_oc_0x_matches_mmrotate_0x():
    from graspdata.schema import corners_from_params

    rng = np.random.default_rng(3)
    for _ in range(100):
        w, h, t = rng.uniform(5, 80), rng.uniform(5, 80), rng.uniform(0, PI)
        w2, h2, a = (v[0] for v in A.box_to("oc-0x", [w], [h], [t]))
        corners = corners_from_params(100.0, 50.0, w, h, t)
        mw, mh, ma = _mmrotate0_poly2obb_oc(corners)
        if min(abs(a), abs(a - PI / 2)) > 1e-3:  # away from the range's ends (float32 there)
            assert (w2, h2, a) == (
                pytest.approx(mw, abs=1e-3),
                pytest.approx(mh, abs=1e-3),
                pytest.approx(ma, abs=1e-5),
            )
        back = _mmrotate0_obb2poly_oc(100.0, 50.0, w2, h2, a)
        np.testing.assert_allclose(_as_set(back), _as_set(corners), atol=1e-9)


def _torchvision_cxcywhr_to_xyxyxyxy(cx, cy, w, h, r):
    """torchvision's box_convert cxcywhr → xywhr → xyxyxyxy (degrees, counter-clockwise)."""
    c, s = np.cos(np.radians(r)), np.sin(np.radians(r))
    x1, y1 = cx - w / 2 * c - h / 2 * s, cy - h / 2 * c + w / 2 * s
    x3, y3 = x1 + w * c, y1 - w * s
    x2, y2 = x3 + h * s, y3 + h * c
    x4, y4 = x1 + h * s, y1 + h * c
    return np.array([[x1, y1], [x3, y3], [x2, y2], [x4, y4]])


def test_torchvision_matches_its_box_convert():
    from graspdata.schema import corners_from_params

    rng = np.random.default_rng(4)
    for _ in range(50):
        w, h, t = rng.uniform(5, 80), rng.uniform(5, 80), rng.uniform(0, PI)
        w2, h2, r = (v[0] for v in A.box_to("torchvision", [w], [h], [t]))
        ours = corners_from_params(10.0, 20.0, w, h, t)
        theirs = _torchvision_cxcywhr_to_xyxyxyxy(10.0, 20.0, w2, h2, r)
        np.testing.assert_allclose(_as_set(theirs), _as_set(ours), atol=1e-9)
        # and their xyxyxyxy → xywhr angle, atan2(y1 − y3, x3 − x1), of their own corners
        (x1, y1), (x3, y3) = theirs[0], theirs[1]
        assert np.degrees(np.arctan2(y1 - y3, x3 - x1)) == pytest.approx(r)


def _as_set(c):
    return np.sort(
        np.round(np.asarray(c), 9).reshape(-1, 4, 2).view(complex).reshape(-1, 4), axis=1
    )


def _polygon(w, h, t):
    from graspdata.schema import corners_from_params

    c = corners_from_params(np.zeros_like(w), np.zeros_like(w), w, h, t)
    # compare as point sets: sort the corners of each rectangle
    return np.sort(np.round(c, 9).reshape(-1, 4, 2).view(complex).reshape(-1, 4), axis=1)


@pytest.mark.parametrize("conv", list(A.CONVENTIONS))
def test_box_round_trip_gives_the_same_polygon(conv):
    rng = np.random.default_rng(0)
    w, h = rng.uniform(1, 50, 200), rng.uniform(1, 50, 200)
    t = rng.uniform(0, PI, 200)
    w2, h2, a = A.box_to(conv, w, h, t)
    w3, h3, t3 = A.box_from(conv, w2, h2, a)
    np.testing.assert_allclose(_polygon(w3, h3, t3), _polygon(w, h, t), atol=1e-7)
    c = A.get(conv)
    lo = c.start
    assert np.all((a >= lo - 1e-12) & (a < lo + c.period + 1e-12))
    if c.long_edge:
        assert np.all(w2 >= h2)


PAIRS = list(itertools.product(A.CONVENTIONS, repeat=2))


def _canonical(conv, n=100):
    c = A.get(conv)
    rng = np.random.default_rng(1)
    return rng.uniform(c.start, c.start + c.period, n)


def _same_grasp_angle(a, b, conv):
    """Equal as grasp angles: difference a multiple of π (in the convention's unit)."""
    half = 180.0 if A.get(conv).unit == "deg" else PI
    d = np.mod(np.asarray(a) - np.asarray(b), half)
    return np.minimum(d, half - d)


@pytest.mark.parametrize("src, dst", PAIRS)
def test_every_angle_round_trip_is_the_identity(src, dst):
    v = _canonical(src)
    back = A.convert(A.convert(v, src, dst), dst, src)
    assert np.all(_same_grasp_angle(back, v, src) < 1e-9)
    # exactly the same numbers whenever dst keeps at least src's range (no facing folded)
    if (
        A.get(dst).period * (PI / 180 if A.get(dst).unit == "deg" else 1)
        >= (A.get(src).period * (PI / 180 if A.get(src).unit == "deg" else 1)) - 1e-12
        and not A.get(src).quarter
    ):
        np.testing.assert_allclose(back, v, atol=1e-9)


def test_cli_prints_one_value_per_line_and_round_trips():
    r = CliRunner().invoke(main, ["angles", "--from", "jacquard", "--to", "image", "-45", "30"])
    assert r.exit_code == 0, r.output
    vals = [float(x) for x in r.output.split()]
    assert vals == pytest.approx([3 * PI / 4, PI / 6])
    r2 = CliRunner().invoke(
        main, ["angles", "--from", "image", "--to", "jacquard", *map(str, vals)]
    )
    assert [float(x) for x in r2.output.split()] == pytest.approx([-45.0, 30.0])


def test_cli_lists_every_convention():
    r = CliRunner().invoke(main, ["angles", "--list"])
    assert r.exit_code == 0
    names = [line.split()[0] for line in r.output.splitlines()]
    assert names == list(A.CONVENTIONS) and {"torchvision", "oc-0x", "oc"} <= set(names)


def test_cli_unknown_convention_is_a_usage_error():
    r = CliRunner().invoke(main, ["angles", "--from", "nope", "--to", "image", "1"])
    assert r.exit_code == 2
    assert "nope" in r.output
