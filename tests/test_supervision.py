"""GraspSet ⇄ supervision.Detections: a round trip, and supervision's own OBB helpers (its
envelope and its oriented IoU) agreeing with what the adapter and graspdata compute."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import gs

from graspdata.iou import iou_pairs
from graspdata.schema import GraspSet

sv = pytest.importorskip("supervision", reason="the supervision extra is not installed")


def grasps() -> GraspSet:
    g = gs((50, 40, 30, 10, 0.3), (52, 41, 28, 12, 0.5), (150, 90, 40, 20, 2.0))
    return g.replace(
        name=["cup", "bowl", "cup"],
        score=[0.9, 0.4, 0.7],
        label=[True, False, True],
        sample=["a", "a", "b"],
        data={"difficult": np.array([0, 1, 0])},
    )


def test_round_trip_keeps_every_column():
    g = grasps()
    det = g.to_supervision()
    assert isinstance(det, sv.Detections) and len(det) == 3
    assert det.class_id.tolist() == [1, 0, 1]  # index among the sorted names bowl, cup
    np.testing.assert_array_equal(det.confidence, g.score)
    back = GraspSet.from_supervision(det)
    np.testing.assert_array_equal(back.corners, g.corners)
    np.testing.assert_allclose(back.params, g.params)
    assert back.name.tolist() == ["cup", "bowl", "cup"]
    assert back.label.tolist() == [True, False, True]
    assert back.sample.tolist() == ["a", "a", "b"]
    np.testing.assert_array_equal(back.data["difficult"], [0, 1, 0])


def test_xyxy_is_supervisions_envelope_of_the_corners():
    det = grasps().to_supervision()
    np.testing.assert_allclose(det.xyxy, sv.xyxyxyxy_to_xyxy(det.data["xyxyxyxy"]))


def test_supervisions_oriented_iou_agrees_with_ours():
    g = grasps()
    det = g.to_supervision()
    theirs = sv.oriented_box_iou_batch(det.data["xyxyxyxy"], det.data["xyxyxyxy"])
    i, j = np.triu_indices(len(g), 1)
    ones = np.ones(i.size, bool)
    ours = iou_pairs(g.corners[i], g.corners[j], ones, ones, "exact")
    assert ours[0] > 0.3  # the two overlapping grasps
    np.testing.assert_allclose(theirs[i, j], ours, atol=1e-4)


def test_supervision_indexing_carries_the_grasp_columns():
    det = grasps().to_supervision()
    kept = GraspSet.from_supervision(det[det.confidence > 0.5])
    assert kept.name.tolist() == ["cup", "cup"] and kept.score.tolist() == [0.9, 0.7]


def test_no_scores_and_axis_aligned_detections():
    det = gs((10, 20, 8, 4, 0.0)).to_supervision()
    assert det.confidence is None
    assert np.isnan(GraspSet.from_supervision(det).score).all()
    boxes = sv.Detections(xyxy=np.array([[10.0, 20.0, 40.0, 30.0]]), class_id=np.array([3]))
    g = GraspSet.from_supervision(boxes)
    assert g.params.tolist() == [[25.0, 25.0, 30.0, 10.0, 0.0]]
    assert g.name.tolist() == ["3"] and g.label.tolist() == [True]


def test_clashing_data_column_is_a_value_error():
    g = gs((10, 20, 8, 4, 0.0)).replace(data={"class_name": np.array(["x"])})
    with pytest.raises(ValueError, match="class_name"):
        g.to_supervision()


def test_missing_supervision_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "supervision", None)
    with pytest.raises(ModuleNotFoundError, match=r"graspdata\[supervision\]"):
        gs((10, 20, 8, 4, 0.0)).to_supervision()
