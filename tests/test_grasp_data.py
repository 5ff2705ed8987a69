"""GraspSet.data: extra per-grasp columns, checked at construction and carried with the grasps;
and the formats that read and write them (XML flags, Cornell line ends, CSV: not stored)."""

from __future__ import annotations

from dataclasses import replace

import albumentations as A
import numpy as np
import pytest

from graspdata import converters
from graspdata.augment.augmenter import GraspAugmenter
from graspdata.converters.base import WriteOptions
from graspdata.converters.csv import COLUMNS
from graspdata.dataset import Dataset
from graspdata.schema import GraspSet


def three(**data) -> GraspSet:
    return GraspSet.from_params([10, 20, 30], [5, 5, 5], [8, 8, 8], [4, 4, 4], [0, 0, 0], data=data)


def test_a_column_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match="'difficult' has 2 values for 3 grasps"):
        three(difficult=[True, False])
    with pytest.raises(ValueError, match="'x' has a scalar for 3 grasps"):
        three(x=1)
    with pytest.raises(ValueError, match="'d' has 4 values for 3 grasps"):
        GraspSet.from_corners(np.zeros((3, 4, 2)), data={"d": np.zeros(4)})


def test_the_dict_is_the_sets_own():
    given = {"d": [True, False, True]}
    g = three(**given)
    given["d"] = [False]  # changing the caller's dict afterwards leaves the set alone
    assert g.data["d"].tolist() == [True, False, True] and g.data["d"].dtype == bool


@pytest.mark.parametrize(
    ("index", "rows"),
    [
        (1, [1]),
        (slice(1, None), [1, 2]),
        (np.array([True, False, True]), [0, 2]),
        (np.array([2, 0]), [2, 0]),
    ],
)
def test_subsetting_carries_the_columns(index, rows):
    ends = np.array([["a"] * 4, ["b"] * 4, ["c"] * 4], dtype=object)
    g = three(d=[True, False, True], line_ends=ends)[index]
    assert g.data["d"].tolist() == [[True, False, True][r] for r in rows]
    assert g.data["line_ends"][:, 0].tolist() == ["abc"[r] for r in rows]
    assert g.data["line_ends"].shape == (len(rows), 4)


def test_with_corners_positives_and_replace_keep_the_columns():
    g = three(d=[True, False, True])
    g = g.replace(label=[True, False, True])
    assert g.data["d"].tolist() == [True, False, True]
    moved = g.with_corners(g.corners + 100)
    assert moved.data["d"].tolist() == [True, False, True] and moved.x[0] == 110
    assert g.positives().data["d"].tolist() == [True, True]
    assert g.negatives().data["d"].tolist() == [False]
    assert g.replace(data={}).data == {}
    with pytest.raises(ValueError, match="1 values for 3 grasps"):
        g.replace(data={"d": [True]})


def test_concat_fills_a_missing_key_with_its_dtypes_missing_value():
    a = three(b=[True] * 3, i=[7, 8, 9], f=[0.5] * 3, s=np.array(["ab", "c", "d"]))
    a = a.replace(data={**a.data, "o": np.array([["x"] * 4] * 3, dtype=object)})
    b = GraspSet.from_params([1], [1], [2], [2], [0])  # no data at all
    g = GraspSet.concat([a, b, a[:1]])
    assert len(g) == 5 and list(g.data) == ["b", "i", "f", "s", "o"]
    assert g.data["b"].tolist() == [True, True, True, False, True]
    assert g.data["i"].tolist() == [7, 8, 9, 0, 7]
    np.testing.assert_array_equal(g.data["f"], [0.5, 0.5, 0.5, np.nan, 0.5])
    assert g.data["s"].tolist() == ["ab", "c", "d", "", "ab"]
    assert g.data["o"].shape == (5, 4) and g.data["o"][3].tolist() == [None] * 4
    assert g.data["o"][4].tolist() == ["x"] * 4
    # strings of other widths are one dtype; the set without any data concatenates to none
    w = GraspSet.concat([three(s=np.array(["a", "b", "c"])), three(s=np.array(["long"] * 3))])
    assert w.data["s"].tolist() == ["a", "b", "c", "long", "long", "long"]
    assert GraspSet.concat([b, b]).data == {}


def test_concat_refuses_a_key_whose_dtype_or_shape_differs():
    with pytest.raises(ValueError, match="'d' has different dtypes or shapes"):
        GraspSet.concat([three(d=[True] * 3), three(d=[1, 2, 3])])
    with pytest.raises(ValueError, match="'e' has different dtypes or shapes"):
        GraspSet.concat([three(e=np.zeros((3, 4))), three(e=np.zeros((3, 2)))])


def test_dataset_grasps_carries_the_columns(tmp_path):
    (tmp_path / "pcd0100cpos.txt").write_bytes(b"0 0 \r\n4 0 \r\n4 2 \r\n0 2\r\n")
    (tmp_path / "pcd0101cpos.txt").write_bytes(b"0 0\n4 0\n4 2\n0 2\n")
    g = converters.read(tmp_path, "cornell").grasps()
    assert g.data["line_ends"].tolist() == [[" \r\n"] * 3 + ["\r\n"], ["\n"] * 4]


def test_the_augmenter_carries_the_columns_of_the_grasps_it_keeps():
    # As in test_translation_pushes_a_grasp_out: the first grasp leaves the image.
    g = GraspSet.from_params(
        [150, 40, 60], [50, 50, 90], [30, 30, 30], [10, 10, 10], [0, 1, 2], data={"d": [1, 2, 3]}
    )
    t = A.Affine(translate_px={"x": (80, 80), "y": (0, 0)}, p=1)
    res = GraspAugmenter([t])(np.zeros((120, 200, 3), np.uint8), g, seed=0)
    assert res.grasps.data["d"].tolist() == [2, 3]


XML = """<annotation>
  <filename>a.png</filename>
  <size><width>100</width><height>80</height><depth>3</depth></size>
{}</annotation>
"""
RO = """  <object><name>g</name><truncated>{t}</truncated><difficult>{d}</difficult>
    <robndbox><cx>40</cx><cy>30</cy><w>20</w><h>10</h><angle>0.5</angle></robndbox>
  </object>
"""
BB = """  <object><name>b</name><truncated>{t}</truncated><difficult>{d}</difficult>
    <bndbox><xmin>10</xmin><ymin>20</ymin><xmax>30</xmax><ymax>40</ymax></bndbox>
  </object>
"""


def xml_sample(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    objs = RO.format(t=1, d=0) + BB.format(t=0, d=1) + RO.format(t=1, d=1)
    (src / "a.xml").write_text(XML.format(objs))
    return converters.read(src, "labelimg2")


@pytest.mark.parametrize("fmt", ["labelimg2", "rolabelimg"])
def test_xml_flags_are_columns_and_are_written_back(tmp_path, fmt):
    ds = xml_sample(tmp_path)
    (s,) = ds.samples
    assert s.grasps.data["truncated"].tolist() == [True, False, True]
    assert s.grasps.data["difficult"].tolist() == [False, True, True]
    assert s.grasps.data["bndbox"].tolist() == [False, True, False]
    assert not {"truncated", "difficult", "bndbox"} & set(s.meta)
    # a subset (negatives dropped by the writer, others taken away before): the flags of the
    # grasps that are written, not zeros or another grasp's
    g = s.grasps[[1, 2, 0]].replace(label=[True, True, False])
    sub = Dataset(samples=[replace(s, grasps=g)])
    out = tmp_path / fmt
    converters.write(sub, out, fmt, WriteOptions(images="none"))
    (back,) = converters.read(out, fmt).samples
    assert back.grasps.data["truncated"].tolist() == [False, True]
    assert back.grasps.data["difficult"].tolist() == [True, True]
    assert back.grasps.data["bndbox"].tolist() == [True, False]


def test_csv_does_not_store_the_columns(tmp_path):
    """Decision: the CSV's columns are fixed (docs/jacquard_csv.md), so extras are dropped."""
    ds = xml_sample(tmp_path)
    out = tmp_path / "csv"
    converters.write(ds, out, "csv", WriteOptions(images="none"))
    header = (out / "grasps.csv").read_text().splitlines()[0]
    assert header.split(",") == COLUMNS
    (back,) = converters.read(out, "csv").samples
    assert len(back.grasps) == 3 and back.grasps.data == {}
