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


def test_cli_unknown_convention_is_a_usage_error():
    r = CliRunner().invoke(main, ["angles", "--from", "nope", "--to", "image", "1"])
    assert r.exit_code == 2
    assert "nope" in r.output
