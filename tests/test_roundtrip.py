"""Cross-format round trips on the corpus and on generated grasps: the same polygons (corners
within 1e-6 px, up to the corner the polygon starts at) and the same θ mod π."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspdata import converters as C
from graspdata.dataset import Dataset, Sample
from graspdata.schema import GraspSet

NONE = C.WriteOptions(images="none")


def _through(ds: Dataset, tmp: Path, *formats: str) -> Dataset:
    for i, fmt in enumerate(formats):
        out = tmp / f"{i}_{fmt}"
        C.write(ds, out, fmt, NONE)
        ds = C.read(out, fmt)
    return ds


def _polygon_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per grasp, the largest corner distance, minimised over where b's polygon starts
    (a grasp written with its facing folded starts at p2 instead of p0)."""
    gaps = [np.abs(a - np.roll(b, s, axis=1)).max(axis=(1, 2)) for s in range(4)]
    return np.min(gaps, axis=0)


def _theta_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.abs(a - b) % np.pi
    return np.minimum(d, np.pi - d)


def _by_name(ds: Dataset) -> dict[str, Sample]:
    return {s.id.rsplit("/", 1)[-1]: s for s in ds}


def _assert_same(before: Dataset, after: Dataset) -> None:
    a, b = _by_name(before), _by_name(after)
    assert sorted(a) == sorted(b)
    for k, s in a.items():
        ga, gb = s.grasps, b[k].grasps
        assert len(ga) == len(gb), k
        assert _polygon_gap(ga.corners, gb.corners).max(initial=0) < 1e-6, k
        assert _theta_gap(ga.theta, gb.theta).max(initial=0) < 1e-7, k


def test_labelimg2_cornell_labelimg2_on_the_corpus(corpus, tmp_path):
    ds = C.read(corpus / "labelimg2", "labelimg2")
    assert ds.n_grasps > 0
    _assert_same(ds, _through(ds, tmp_path, "cornell", "labelimg2"))


def test_rolabelimg_cornell_rolabelimg_on_the_corpus(corpus, tmp_path):
    ds = C.read(corpus / "rolabelimg", "rolabelimg")
    _assert_same(ds, _through(ds, tmp_path, "cornell", "rolabelimg"))


def test_jacquard_cornell_jacquard_on_the_corpus(corpus, tmp_path):
    ds = C.read(corpus / "jacquard", "jacquard")
    assert len(ds) == 30
    _assert_same(ds, _through(ds, tmp_path, "cornell", "jacquard"))


def test_cornell_through_csv_keeps_hand_clicked_quads(corpus, tmp_path):
    ds = C.read(corpus / "cornell", "cornell")
    after = _through(ds, tmp_path, "csv", "cornell")
    a, b = _by_name(ds), _by_name(after)
    for k, s in a.items():
        # not rectangles: compared corner by corner, in file order
        np.testing.assert_allclose(b[k].grasps.corners, s.grasps.corners, atol=1e-9)
        np.testing.assert_array_equal(b[k].grasps.label, s.grasps.label)


coord = st.floats(1, 1000, allow_nan=False)
size = st.floats(1, 300, allow_nan=False)


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.tuples(coord, coord, size, size, st.floats(0, 2 * np.pi)), min_size=1, max_size=6)
)
def test_generated_grasps_survive_labelimg2_cornell_jacquard(tmp_path_factory, rows):
    x, y, w, h, t = map(np.array, zip(*rows, strict=True))
    g = GraspSet.from_params(x, y, w, h, t)
    ds = Dataset([Sample("s0", g, size=(1024, 1024))])
    tmp = tmp_path_factory.mktemp("rt")
    for chain in (("labelimg2", "cornell", "labelimg2"), ("jacquard", "cornell", "jacquard")):
        _assert_same(ds, _through(ds, tmp / "_".join(chain), *chain))


@pytest.mark.parametrize("fmt", ["cornell", "labelimg2", "rolabelimg", "jacquard", "csv"])
def test_each_format_to_itself_on_the_corpus(corpus, tmp_path, fmt):
    folder = {
        "cornell": "cornell",
        "labelimg2": "labelimg2",
        "rolabelimg": "rolabelimg",
        "jacquard": "jacquard",
        "csv": "jacquard",
    }[fmt]
    ds = C.read(corpus / folder)
    if fmt == "csv":
        ds = _through(ds, tmp_path / "first", "csv")
    after = _through(ds, tmp_path, fmt)
    a, b = _by_name(ds), _by_name(after)
    assert sorted(a) == sorted(b)
    for k, s in a.items():
        exact = fmt in ("cornell", "csv")  # kept corners written as read
        tol = 1e-9 if exact else 1e-6
        if exact:
            np.testing.assert_allclose(b[k].grasps.corners, s.grasps.corners, atol=tol)
        else:
            assert _polygon_gap(s.grasps.corners, b[k].grasps.corners).max(initial=0) < tol
