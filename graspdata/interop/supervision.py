"""GraspSet ⇄ ``supervision.Detections`` (Roboflow supervision, the ``supervision`` extra).

A grasp becomes an oriented detection: its four corners (in their kept order, p0→p1 the
opening) in ``data["xyxyxyxy"]`` (N×4×2, supervision's oriented-box key), the axis-aligned box
around them in ``xyxy``, its name in ``data["class_name"]`` with ``class_id`` the index of the
name among the set's distinct names (sorted), its score as ``confidence`` (None when no grasp
has one), and ``data["label"]`` (True = positive). ``data`` columns of the set, and ``sample``
where the set has sample ids, travel in ``data`` too. An axis-aligned detection without
corners reads back as a θ = 0 grasp.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..schema import GraspSet

if TYPE_CHECKING:
    import supervision as sv

CORNERS = "xyxyxyxy"
NAMES = "class_name"
RESERVED = (CORNERS, NAMES, "label", "sample")


def _sv():
    try:
        import supervision
    except ModuleNotFoundError as e:
        if e.name != "supervision":
            raise
        raise ModuleNotFoundError(
            "supervision is not installed: pip install 'graspdata[supervision]'",
            name="supervision",
        ) from None
    return supervision


def to_supervision(g: GraspSet) -> sv.Detections:
    """``g`` as oriented detections (see the module docstring)."""
    sv = _sv()
    taken = [k for k in g.data if k in RESERVED]
    if taken:
        raise ValueError(f"data column {taken[0]!r} clashes with a key the adapter writes")
    names = np.asarray(g.name, dtype=str)
    classes, class_id = np.unique(names, return_inverse=True)
    has_score = bool(np.isfinite(g.score).any())
    data: dict[str, np.ndarray] = {
        CORNERS: g.corners.copy(),
        NAMES: names,
        "label": g.label.copy(),
        **{k: v.copy() for k, v in g.data.items()},
    }
    if any(g.sample):
        data["sample"] = np.asarray(g.sample, dtype=str)
    return sv.Detections(
        xyxy=_envelope(g.corners),
        confidence=g.score.copy() if has_score else None,
        class_id=class_id.astype(int).reshape(-1),
        data=data,
    )


def _envelope(corners: np.ndarray) -> np.ndarray:
    """(N, 4) x_min, y_min, x_max, y_max around each grasp's corners."""
    if not len(corners):
        return np.zeros((0, 4))
    return np.concatenate([corners.min(axis=1), corners.max(axis=1)], axis=1)


def from_supervision(det: sv.Detections) -> GraspSet:
    """Grasps from detections: corners from ``data["xyxyxyxy"]`` (N×4×2 or N×8), else the
    ``xyxy`` boxes as θ = 0 rectangles (p0 top-left, p1 top-right); names from
    ``data["class_name"]``, else the ``class_id`` as text; scores from ``confidence``."""
    data = {k: np.asarray(v) for k, v in (det.data or {}).items()}
    n = len(det)
    if CORNERS in data:
        corners = data.pop(CORNERS).astype(np.float64).reshape(n, 4, 2)
    else:
        x1, y1, x2, y2 = np.asarray(det.xyxy, dtype=np.float64).reshape(n, 4).T
        corners = np.stack([(x1, y1), (x2, y1), (x2, y2), (x1, y2)]).transpose(2, 0, 1)
    if NAMES in data:
        name = data.pop(NAMES).astype(object)
    elif det.class_id is not None:
        name = np.asarray(det.class_id).astype(str).astype(object)
    else:
        name = None
    label = data.pop("label").astype(bool) if "label" in data else None
    sample = data.pop("sample").astype(object) if "sample" in data else None
    return GraspSet.from_corners(
        corners, label=label, name=name, score=det.confidence, sample=sample, data=data
    )
