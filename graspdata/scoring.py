"""Scoring with the rectangle metric: angle difference, the match rule, top-k per image and the
:class:`ScoreReport`. The IoU kernels it uses are in :mod:`graspdata.iou`.

The match rule (docs/conventions.md §4): a predicted grasp is correct when some positive
ground truth has an angle difference (mod π) ≤ ``angle`` (inclusive, ``ANGLE_TOL`` of slack for
values given in radians) and IoU > ``iou`` (strict).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import DataError
from .geometry import is_convex
from .iou import check_mode, iou_pairs
from .schema import GraspSet

IOU_THRESHOLD = 0.25
ANGLE_THRESHOLD = np.pi / 6  # 30°
ANGLE_TOL = 1e-9  # rad: 30° converted to radians still passes as "≤ 30°"
TABLE_THRESHOLDS = (0.25, 0.30, 0.35, 0.40, 0.45, 0.50)
GT_CORNERS = ("rect", "kept", "kept-rounded")
# what each mode's users compare against: exact, the quads as annotated; raster, GG-CNN's Cornell
# loader (each kept corner rounded to whole pixels)
DEFAULT_GT_CORNERS = {"exact": "kept", "raster": "kept-rounded"}


# -- angles ----------------------------------------------------------------------------------
def angle_diff(a, b) -> np.ndarray:
    """Difference of grasp angles (radians) modulo π, in [0, π/2]: 179° vs 1° is 2°."""
    d = np.mod(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64), np.pi)
    return np.minimum(d, np.pi - d)


# -- scoring ---------------------------------------------------------------------------------
@dataclass
class ScoreReport:
    """Per-image results (arrays in ground-truth order) and the rule that produced them.

    ``top1_iou`` is the best IoU of the top-ranked prediction against any positive ground
    truth (any angle) and ``top1_angle_error`` its angle difference to that ground truth
    (ties, e.g. no overlap at all, go to the nearest centre); NaN where there is no prediction
    or no positive ground truth. ``match_iou`` is the best IoU among angle-matching pairs of
    the top-k predictions (0 when none), so "correct at threshold t" is ``match_iou > t``.
    ``first_correct`` is the 1-based rank of the first correct prediction, 0 when none.
    ``match_angle`` is the smallest angle difference among the top-k predictions' pairs with
    IoU > ``iou_threshold`` (inf when none), so "correct at angle a" is ``match_angle ≤ a``.
    """

    ids: list[str]
    n_gt: np.ndarray
    n_pred: np.ndarray
    correct: np.ndarray
    top1_iou: np.ndarray
    top1_angle_error: np.ndarray
    match_iou: np.ndarray
    first_correct: np.ndarray
    iou_threshold: float
    angle_threshold: float
    top_k: int | None
    iou_mode: str
    gt_corners: str = "rect"
    table_thresholds: tuple[float, ...] = TABLE_THRESHOLDS
    match_angle: np.ndarray | None = None

    @property
    def images(self) -> int:
        return len(self.ids)

    @property
    def n_correct(self) -> int:
        return int(self.correct.sum())

    @property
    def accuracy(self) -> float:
        return self.n_correct / self.images if self.images else float("nan")

    @property
    def missing(self) -> list[str]:
        """Ground-truth images without any prediction (each counted as a failure)."""
        return [i for i, n in zip(self.ids, self.n_pred, strict=True) if n == 0]

    @property
    def no_positive(self) -> list[str]:
        """Ground-truth images without a positive grasp (they cannot be correct)."""
        return [i for i, n in zip(self.ids, self.n_gt, strict=True) if n == 0]

    def accuracy_at(self, thresholds: Sequence[float] | None = None) -> dict[float, float]:
        """Accuracy at other IoU thresholds (same angle rule and top-k)."""
        ts = self.table_thresholds if thresholds is None else thresholds
        if not self.images:
            return {float(t): float("nan") for t in ts}
        return {float(t): float((self.match_iou > t).mean()) for t in ts}

    def accuracy_at_angle(self, thresholds: Sequence[float]) -> dict[float, float]:
        """Accuracy at other angle thresholds in radians (same IoU rule and top-k)."""
        if not self.images or self.match_angle is None:
            return {float(t): float("nan") for t in thresholds}
        return {float(t): float((self.match_angle <= t + ANGLE_TOL).mean()) for t in thresholds}

    def mean_top1_iou(self) -> float:
        v = self.top1_iou[np.isfinite(self.top1_iou)]
        return float(v.mean()) if v.size else float("nan")

    def mean_top1_angle_error(self) -> float:
        """Radians."""
        v = self.top1_angle_error[np.isfinite(self.top1_angle_error)]
        return float(v.mean()) if v.size else float("nan")

    def rows(self) -> list[dict]:
        """One record per ground-truth image (``PER_IMAGE_COLUMNS``, angles in degrees); None
        where a value does not exist (no prediction, no positive ground truth)."""
        out = []
        for i, sid in enumerate(self.ids):
            has = bool(self.n_pred[i])
            vals = [
                sid,
                int(self.n_gt[i]),
                int(self.n_pred[i]),
                bool(self.correct[i]),
                _finite(self.top1_iou[i]),
                _finite(np.degrees(self.top1_angle_error[i])),
                _finite(self.match_iou[i]) if has else None,
                int(self.first_correct[i]) or None,
            ]
            out.append(dict(zip(PER_IMAGE_COLUMNS, vals, strict=True)))
        return out

    def to_dataframe(self):
        """:meth:`rows` as a pandas DataFrame, one row per image (NaN where None)."""
        import pandas as pd

        return pd.DataFrame(self.rows(), columns=PER_IMAGE_COLUMNS)


PER_IMAGE_COLUMNS = [
    "image",
    "gt_positive",
    "predictions",
    "correct",
    "top1_iou",
    "top1_angle_error_deg",
    "match_iou",
    "first_correct_rank",
]


def _finite(v) -> float | None:
    return float(v) if np.isfinite(v) else None


def rank_order(score: np.ndarray) -> np.ndarray:
    """Indices from best to worst: higher score first, NaN scores last, ties in file order."""
    s = np.asarray(score, dtype=np.float64)
    return np.argsort(np.where(np.isnan(s), np.inf, -s), kind="stable")


def _gt_shapes(g: GraspSet, how: str) -> tuple[GraspSet, np.ndarray]:
    """The ground truth as scored and its corners. "kept-rounded" rebuilds every grasp from
    its rounded corners (its angle too, as GG-CNN's loader does); np.round rounds half to even,
    as Python's round() there does."""
    if how == "rect":
        return g, g.rect_corners
    if how == "kept-rounded":
        g = g.with_corners(np.round(g.corners))
    return g, g.corners


def score(
    gt: Mapping[str, GraspSet],
    preds: Mapping[str, GraspSet],
    iou_threshold: float = IOU_THRESHOLD,
    angle_threshold: float = ANGLE_THRESHOLD,
    top_k: int | None = 1,
    iou_mode: str = "exact",
    gt_corners: str | None = None,
    table_thresholds: Sequence[float] = TABLE_THRESHOLDS,
) -> ScoreReport:
    """Score ``preds`` (image id → predicted grasps) against ``gt`` (image id → ground truth).

    Predictions are ranked by ``score`` (NaN last, ties in their given order); the best
    ``top_k`` (None: all) of each image are tried against its positive ground truths. Every
    ground-truth image counts, with or without predictions. ``gt_corners``: "rect" (the five
    parameters' rectangles), "kept" (the corners as read) or "kept-rounded" (rounded to integer
    pixels, as the GG-CNN family's Cornell loader does); None: ``DEFAULT_GT_CORNERS`` of the
    mode. A prediction id that is not in ``gt`` is a DataError.
    """
    check_mode(iou_mode)
    gt_corners = DEFAULT_GT_CORNERS[iou_mode] if gt_corners is None else gt_corners
    if gt_corners not in GT_CORNERS:
        raise ValueError(f"unknown gt_corners {gt_corners!r}; known: {', '.join(GT_CORNERS)}")
    if top_k is not None and top_k < 1:
        raise ValueError("top_k must be at least 1 (or None for all)")
    unknown = [k for k in preds if k not in gt]
    if unknown:
        raise DataError(f"prediction for image {unknown[0]!r} that is not in the ground truth")
    ids = list(gt)
    n_img = len(ids)

    pos_sets = [gt[i].positives() for i in ids]
    pred_sets = []
    for i in ids:
        p = preds.get(i)
        if p is None or len(p) == 0:
            pred_sets.append(GraspSet.empty())
            continue
        order = rank_order(p.score)
        pred_sets.append(p[order if top_k is None else order[:top_k]])
    n_gt = np.array([len(g) for g in pos_sets], dtype=np.int64)
    n_used = np.array([len(p) for p in pred_sets], dtype=np.int64)
    n_pred = np.array([len(preds.get(i, ())) for i in ids], dtype=np.int64)

    P = GraspSet.concat(pred_sets)
    G = GraspSet.concat(pos_sets)
    G, gc = _gt_shapes(G, gt_corners)
    pc = P.rect_corners
    g_convex = np.ones(len(G), bool) if gt_corners == "rect" else is_convex(gc)

    # every (prediction, positive ground truth) pair of every image, without a Python loop
    n_pairs = n_used * n_gt
    img = np.repeat(np.arange(n_img), n_pairs)
    pair_start = np.concatenate([[0], np.cumsum(n_pairs)[:-1]]) if n_img else np.zeros(0, int)
    within = np.arange(img.size) - pair_start[img]
    p_local = within // np.maximum(n_gt[img], 1)
    g_local = within % np.maximum(n_gt[img], 1)
    p_start = np.concatenate([[0], np.cumsum(n_used)[:-1]]) if n_img else np.zeros(0, int)
    g_start = np.concatenate([[0], np.cumsum(n_gt)[:-1]]) if n_img else np.zeros(0, int)
    pi = p_start[img] + p_local
    gi = g_start[img] + g_local

    ious = iou_pairs(pc[pi], gc[gi], np.ones(pi.size, bool), g_convex[gi], iou_mode)
    adiff = angle_diff(P.theta[pi], G.theta[gi])
    ok = adiff <= angle_threshold + ANGLE_TOL

    match_iou = np.zeros(n_img)
    np.maximum.at(match_iou, img[ok], ious[ok])
    correct = match_iou > iou_threshold
    hit = ok & (ious > iou_threshold)
    first = np.full(n_img, np.iinfo(np.int64).max)
    np.minimum.at(first, img[hit], p_local[hit] + 1)
    first = np.where(first == np.iinfo(np.int64).max, 0, first)
    over = ious > iou_threshold
    match_angle = np.full(n_img, np.inf)
    np.minimum.at(match_angle, img[over], adiff[over])

    # top-1 prediction: best IoU at any angle, and the angle error to that ground truth
    top1_iou = np.full(n_img, np.nan)
    top1_err = np.full(n_img, np.nan)
    t = np.flatnonzero(p_local == 0)
    if t.size:
        dist = np.hypot(P.x[pi[t]] - G.x[gi[t]], P.y[pi[t]] - G.y[gi[t]])
        order = np.lexsort((dist, -ious[t], img[t]))
        t = t[order]
        first_of_img = np.concatenate([[True], img[t][1:] != img[t][:-1]])
        best = t[first_of_img]
        top1_iou[img[best]] = ious[best]
        top1_err[img[best]] = adiff[best]

    return ScoreReport(
        ids=ids,
        n_gt=n_gt,
        n_pred=n_pred,
        correct=correct,
        top1_iou=top1_iou,
        top1_angle_error=top1_err,
        match_iou=match_iou,
        first_correct=first,
        iou_threshold=float(iou_threshold),
        angle_threshold=float(angle_threshold),
        top_k=top_k,
        iou_mode=iou_mode,
        gt_corners=gt_corners,
        table_thresholds=tuple(float(x) for x in table_thresholds),
        match_angle=match_angle,
    )
