"""The Python conveniences: compact repr / HTML views, the lazy top-level read / write /
score, Dataset.filter / subset / ds[id], the DataFrame round trip and the score DataFrame."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from conftest import gs

import graspdata
from graspdata import converters, predictions
from graspdata.dataset import Dataset, Sample
from graspdata.errors import UsageError
from graspdata.scoring import PER_IMAGE_COLUMNS


@pytest.fixture
def ds(sample_data):
    return graspdata.read(sample_data / "cornell")


def test_reprs_are_short_and_count_right(ds):
    text = repr(ds)
    assert len(text) < 200, text  # 45,719 characters before
    assert f"{len(ds)} samples" in text and f"{ds.n_grasps} grasps" in text
    s = ds[0]
    pos = int(s.grasps.label.sum())
    expect = f"{len(s.grasps)} grasps ({pos} positive, {len(s.grasps) - pos} negative)"
    assert expect in repr(s) and repr(s).startswith(f"Sample({s.id!r}, ")
    g = gs((1, 2, 3, 4, 0), (5, 6, 7, 8, 0), score=[0.25, 0.5]).replace(name=["cup", "cup"])
    assert repr(g) == "GraspSet(2 grasps (2 positive, 0 negative), scores 0.25–0.5, names 'cup')"
    assert repr(gs()) == "GraspSet(0 grasps)"


def test_html_is_a_small_escaped_table():
    bad = "<b>x</b>&"
    g = gs(*[(i, i, 4, 2, 0) for i in range(20)]).replace(name=[bad] * 20)
    ds = Dataset([Sample(bad, g)])
    for page in (g._repr_html_(), ds[0]._repr_html_(), ds._repr_html_()):
        assert "<b>x" not in page and "&lt;b&gt;x&lt;/b&gt;&amp;" in page
    assert g._repr_html_().count("<tr>") == 1 + 8  # the header and the first 8 rows
    assert "… 12 more" in g._repr_html_()


def test_import_graspdata_stays_light():
    code = (
        "import sys, graspdata; "
        "print(sorted(m for m in ('pandas', 'cv2', 'graspdata.converters', 'graspdata.api') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    assert graspdata.read is graspdata.api.read


def test_top_level_write_then_read_round_trips(ds, tmp_path):
    rep = graspdata.write(ds, tmp_path / "out", "csv", images="none")
    assert rep.grasps == ds.n_grasps
    back = graspdata.read(tmp_path / "out")
    np.testing.assert_allclose(back.grasps().corners, ds.grasps().corners)
    with pytest.raises(UsageError, match="overwrite=True"):
        graspdata.write(ds, tmp_path / "out", "csv", images="none")
    graspdata.write(
        ds.subset(["pcd0001"]),
        tmp_path / "out",
        "csv",
        images="none",
        overwrite=True,
    )
    assert [s.id for s in graspdata.read(tmp_path / "out")] == ["pcd0001"]


def test_top_level_score_takes_datasets_mappings_and_paths(ds, sample_data, tmp_path):
    with_pos = sum(bool(s.grasps.label.any()) for s in ds)
    assert graspdata.score(ds, ds).n_correct == with_pos
    # a prediction turned 90° is wrong at any IoU
    turned = {s.id: s.grasps.positives()[:1] for s in ds}
    turned = {k: g.with_corners(np.roll(g.corners, 1, axis=1)) for k, g in turned.items()}
    assert graspdata.score(turned, ds).n_correct == 0
    path = tmp_path / "preds.json"
    predictions.write(path, {s.id: s.grasps.positives() for s in ds})
    rep = graspdata.score(path, sample_data / "cornell", angle_deg=10)
    assert rep.n_correct == with_pos and rep.angle_threshold == pytest.approx(math.radians(10))


def test_filter_subset_and_lookup_by_id(ds):
    big = ds.filter(lambda s: len(s.grasps) > 8)
    assert [s.id for s in big] == [s.id for s in ds.samples if len(s.grasps) > 8]
    assert big.format == ds.format and big.root == ds.root
    sub = ds.subset(["pcd0003", "pcd0001"])
    assert [s.id for s in sub] == ["pcd0003", "pcd0001"]
    assert ds["pcd0002"] is ds.samples[2] and ds[2] is ds.samples[2]
    with pytest.raises(KeyError, match="nope"):
        ds["nope"]
    with pytest.raises(KeyError, match="nope"):
        ds.subset(["pcd0001", "nope"])


def test_dataframe_round_trip(ds):
    df = ds.to_dataframe()
    assert df["label"].dtype == bool
    assert int(df["label"].sum()) == int(ds.grasps().label.sum())
    back = Dataset.from_dataframe(df)
    kept = [s for s in ds if len(s.grasps)]  # a sample without grasps has no row
    assert [s.id for s in back] == [s.id for s in kept]
    for a, b in zip(back, kept, strict=True):
        np.testing.assert_array_equal(a.grasps.corners, b.grasps.corners)
        np.testing.assert_array_equal(a.grasps.label, b.grasps.label)
        assert a.grasps.name.tolist() == b.grasps.name.tolist()
        np.testing.assert_array_equal(a.grasps.score, b.grasps.score)
        assert a.image == b.image


def test_from_dataframe_reads_the_csv_formats_labels(ds, tmp_path):
    graspdata.write(ds, tmp_path / "csv", "csv", images="none")
    df = pd.read_csv(tmp_path / "csv" / "grasps.csv", keep_default_na=False, na_values=[""])
    assert set(df["label"]) == {"positive", "negative"}
    ours = Dataset.from_dataframe(df)
    theirs = converters.read(tmp_path / "csv")
    np.testing.assert_allclose(ours.grasps().corners, theirs.grasps().corners)
    np.testing.assert_array_equal(ours.grasps().label, theirs.grasps().label)
    with pytest.raises(ValueError, match="maybe"):
        Dataset.from_dataframe(df.assign(label="maybe"))


def test_score_report_dataframe(ds):
    preds = {s.id: s.grasps.positives()[:1] for s in ds.samples[:8]}
    rep = graspdata.score(preds, ds)
    df = rep.to_dataframe()
    assert list(df.columns) == PER_IMAGE_COLUMNS and len(df) == len(ds)
    assert int(df["correct"].sum()) == rep.n_correct
    assert df["predictions"].tolist() == [1] * 8 + [0] * (len(ds) - 8)
    assert df["match_iou"].iloc[8:].isna().all()  # no prediction: no value
