"""GG-CNN-style output maps → grasps: the peak rule of scikit-image's peak_local_max (against a
loop written from its documented rule), the family's angle sign and rectangle (their
``Grasp.as_gr`` formula written out here), and ``graspdata score --pred-format maps``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

from graspdata import converters
from graspdata.converters.base import WriteOptions
from graspdata.dataset import Dataset, Sample
from graspdata.maps import from_maps, peaks
from graspdata.predictions import from_maps as public_from_maps
from graspdata.schema import GraspSet


def gaussian(shape, row, col, sigma=4.0, peak=0.9):
    r, c = np.mgrid[: shape[0], : shape[1]]
    return peak * np.exp(-((r - row) ** 2 + (c - col) ** 2) / (2 * sigma**2))


def as_gr(row, col, angle, length, width):
    """The family's Grasp.as_gr corners, (row, col) pairs → (x, y)."""
    xo, yo = math.cos(angle), math.sin(angle)
    y1, x1 = row + length / 2 * yo, col - length / 2 * xo
    y2, x2 = row - length / 2 * yo, col + length / 2 * xo
    pts = [
        (y1 - width / 2 * xo, x1 - width / 2 * yo),
        (y2 - width / 2 * xo, x2 - width / 2 * yo),
        (y2 + width / 2 * xo, x2 + width / 2 * yo),
        (y1 + width / 2 * xo, x1 + width / 2 * yo),
    ]
    return np.array([(x, y) for y, x in pts])


def test_single_peak_gives_the_familys_grasp():
    q = gaussian((100, 120), 40, 55)
    ang = np.full(q.shape, 0.3)  # counter-clockwise: the opening points up-right
    width = np.full(q.shape, 50.0)
    g = from_maps(q, ang, width)
    assert len(g) == 1
    assert (g.x[0], g.y[0]) == (55.0, 40.0)
    assert g.w[0] == pytest.approx(50.0) and g.h[0] == pytest.approx(25.0)
    assert g.theta[0] == pytest.approx(math.pi - 0.3)  # clockwise on screen
    assert g.score[0] == pytest.approx(0.9)
    # the same rectangle as theirs, corner for corner, p0→p1 the opening
    np.testing.assert_allclose(g.corners[0], as_gr(40, 55, 0.3, 50, 25), atol=1e-9)
    assert public_from_maps is from_maps


def test_cos_sin_maps_and_jaw():
    q = gaussian((80, 80), 30, 44)
    a = -0.7
    g = from_maps(q, cos=np.cos(2 * a) * np.ones(q.shape), sin=np.sin(2 * a) * np.ones(q.shape))
    assert g.theta[0] == pytest.approx(0.7)  # −0.7 counter-clockwise = 0.7 clockwise
    assert g.w[0] == 60 and g.h[0] == 30  # Grasp()'s defaults without a width map
    g = from_maps(q, np.zeros(q.shape), np.full(q.shape, 40.0), jaw=12.0)
    assert g.h[0] == 12.0 and g.theta[0] == 0.0


def test_origin_and_scale_place_the_map_in_the_image():
    q = gaussian((60, 60), 30, 25)
    g = from_maps(q, np.zeros(q.shape), np.full(q.shape, 30.0), origin=(100, 200), scale=0.5)
    assert (g.x[0], g.y[0], g.w[0], g.h[0]) == (150.0, 260.0, 60.0, 30.0)


def test_peak_rule():
    q = np.zeros((100, 120))
    q[50, 50], q[50, 60], q[50, 85] = 0.9, 0.8, 0.7  # 10 px: suppressed; 35 px: kept
    q[10, 50] = 0.95  # within 20 px of the top edge: excluded
    q[75, 25] = 0.2  # not strictly above the threshold
    np.testing.assert_array_equal(peaks(q, num_peaks=None), [[50, 50], [50, 85]])
    np.testing.assert_array_equal(peaks(q, num_peaks=1), [[50, 50]])
    q[50, 85], q[50, 75] = 0.0, 0.7  # 15 px from the 0.8, which is no peak but still outranks it
    np.testing.assert_array_equal(peaks(q, num_peaks=None), [[50, 50]])
    q[75, 25] = 0.21
    assert [75, 25] in peaks(q, num_peaks=None).tolist()
    assert len(peaks(np.full((60, 60), 0.5), num_peaks=None)) == 0  # a constant map
    p = np.zeros((60, 60))
    p[30, 30] = p[30, 31] = 0.5  # a plateau: one peak, the first in row-major order
    np.testing.assert_array_equal(peaks(p, num_peaks=None), [[30, 30]])


def reference_peaks(q, md, thr, n):
    """peak_local_max's rule written as loops: window maximum (edges replicated), strictly
    above the threshold, not within md of an edge; by value (stable); greedy spacing."""
    h, w = q.shape
    pad = np.pad(q, md, mode="edge")
    is_max = np.array(
        [
            [q[r, c] == pad[r : r + 2 * md + 1, c : c + 2 * md + 1].max() for c in range(w)]
            for r in range(h)
        ]
    )
    if is_max.all():
        return np.zeros((0, 2), int)
    cand = [
        (r, c)
        for r in range(md, h - md)
        for c in range(md, w - md)
        if is_max[r, c] and q[r, c] > thr
    ]
    cand.sort(key=lambda rc: -q[rc])
    kept: list = []
    for rc in cand:
        if md <= 1 or all(max(abs(rc[0] - k[0]), abs(rc[1] - k[1])) >= md for k in kept):
            kept.append(rc)
    return np.array(kept[:n], dtype=int).reshape(-1, 2)


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 10_000),
    st.integers(1, 5),
    st.sampled_from([0.0, 1.0, 2.0]),
    st.sampled_from([1, 3, None]),
)
def test_peaks_match_the_documented_rule(seed, md, thr, n):
    rng = np.random.default_rng(seed)
    q = rng.integers(0, 4, size=(24, 30)).astype(float)  # few values: plateaus and ties
    np.testing.assert_array_equal(peaks(q, md, thr, n), reference_peaks(q, md, thr, n))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 9), st.sampled_from([2, 5, 9]))
def test_peaks_on_wide_plateaus_match_the_documented_rule(seed, md, block):
    """Plateaus wider than the spacing (blocks of equal values), where the row-by-row
    thinning must keep exactly what the greedy loop over all candidates keeps."""
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 3, size=(60 // block + 1, 70 // block + 1)).astype(float)
    q = np.kron(small, np.ones((block, block)))[:60, :70]
    for n in (None, 2):
        np.testing.assert_array_equal(peaks(q, md, 0.5, n), reference_peaks(q, md, 0.5, n))


def test_bad_maps_are_value_errors():
    q = gaussian((40, 40), 20, 20)
    with pytest.raises(ValueError, match="cos and sin"):
        from_maps(q)
    with pytest.raises(ValueError, match="width map has shape"):
        from_maps(q, np.zeros(q.shape), np.zeros((10, 10)))
    q[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        from_maps(q, np.zeros(q.shape))


# -- graspdata score --pred-format maps ------------------------------------------------------
def write_gt(tmp: Path) -> Path:
    g1 = GraspSet.from_params(55, 40, 50, 25, math.pi - 0.3)
    g2 = GraspSet.from_params(30, 30, 40, 20, 0.0)
    ds = Dataset([Sample("a", g1), Sample("b", g2)])
    converters.write(ds, tmp / "gt", "csv", WriteOptions(images="none"))
    return tmp / "gt"


def test_score_reads_a_folder_of_maps(tmp_path):
    gt = write_gt(tmp_path)
    maps = tmp_path / "maps"
    maps.mkdir()
    q = gaussian((100, 120), 40, 55)
    np.savez(maps / "a.npz", quality=q, angle=np.full(q.shape, 0.3), width=np.full(q.shape, 50))
    # b: right place, turned 45° (counter-clockwise) → wrong; maps as (1, H, W), cos/sin
    q = gaussian((60, 60), 30, 30)[None]
    a = math.pi / 4
    np.savez(
        maps / "b.npz",
        quality=q,
        cos=np.cos(2 * a) + 0 * q,
        sin=np.sin(2 * a) + 0 * q,
        width=np.full(q.shape, 40.0),
    )
    code, out = run_cli("score", maps, "--gt", gt, "--pred-format", "maps", "--json")
    assert code == 0, out
    rep = json.loads(out[out.index("{") :])
    assert rep["images"] == 2 and rep["correct"] == 1
    rows = {r["image"]: r for r in rep["per_image"]}
    assert rows["a"]["correct"] and not rows["b"]["correct"]
    assert rows["b"]["top1_angle_error_deg"] == pytest.approx(45.0)
    assert rep["predictions"]["grasps"] == 2
    code, out = run_cli("score", maps, "--gt", gt, "--json")  # detected: a folder of maps
    assert code == 0 and json.loads(out[out.index("{") :])["correct"] == 1


def test_bad_npz_is_one_line_naming_the_file(tmp_path):
    gt = write_gt(tmp_path)
    maps = tmp_path / "maps"
    maps.mkdir()
    np.savez(maps / "a.npz", quality=np.zeros((5, 5)), widht=np.zeros((5, 5)))
    code, out = run_cli("score", maps, "--gt", gt, "--pred-format", "maps")
    assert code == 1
    assert "a.npz" in out and "unknown key 'widht'" in out and "Traceback" not in out
    (maps / "a.npz").write_bytes(b"not a zip")
    code, out = run_cli("score", maps, "--gt", gt, "--pred-format", "maps")
    assert code == 1 and "a.npz" in out and "not a readable .npz" in out
