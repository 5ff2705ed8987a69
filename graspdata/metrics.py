"""The rectangle metric, importable from one place. The code lives in two modules:

- :mod:`graspdata.iou`: the rotated-rectangle IoU of quads, ``exact`` (polygon clipping) and
  ``raster`` (GG-CNN / GR-ConvNet lattice count), and the sizes they measure;
- :mod:`graspdata.scoring`: the angle difference, the match rule, per-image top-k scoring and the
  :class:`ScoreReport`.

Quad geometry itself (corners, areas, convexity) is in :mod:`graspdata.geometry`.
"""

from .iou import IOU_MODES, RASTER_TOL, iou, iou_matrix, lattice_points, polygon_area
from .scoring import (
    ANGLE_THRESHOLD,
    ANGLE_TOL,
    DEFAULT_GT_CORNERS,
    GT_CORNERS,
    IOU_THRESHOLD,
    TABLE_THRESHOLDS,
    ScoreReport,
    angle_diff,
    rank_order,
    score,
)

__all__ = [
    "ANGLE_THRESHOLD",
    "ANGLE_TOL",
    "DEFAULT_GT_CORNERS",
    "GT_CORNERS",
    "IOU_MODES",
    "IOU_THRESHOLD",
    "RASTER_TOL",
    "TABLE_THRESHOLDS",
    "ScoreReport",
    "angle_diff",
    "iou",
    "iou_matrix",
    "lattice_points",
    "polygon_area",
    "rank_order",
    "score",
]
