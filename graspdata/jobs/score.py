"""Predictions scored against a ground-truth dataset by the rectangle metric
(``graspdata score``)."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import converters, predictions, scoring
from ..converters.base import ReadOptions
from ..converters.imageinfo import image_size
from ..dataset import Dataset
from ..errors import UsageError
from ..outputs import atomic_write_text, check_not_input, check_parents
from . import Progress, as_paths


@dataclass(frozen=True)
class ScoreOptions:
    """``preds``: a predictions JSON file, ``.npz`` output maps or a dataset (``pred_fmt``:
    "json", "maps" or a format; None: json for a .json file, maps for a .npz file, else
    detected); maps give ``top_k`` grasps each (all their peaks for None). ``top_k`` None:
    any prediction may be the correct one. ``gt_corners`` None: the default of ``iou_mode``.
    ``per_image``: also write the per-image CSV there. ``preds_text``: the predictions JSON
    itself, already read (``preds`` then only names it). The rest:
    :func:`graspdata.scoring.score`."""

    preds: Path
    gt: Path
    gt_fmt: str | None = None
    pred_fmt: str | None = None
    iou_threshold: float = scoring.IOU_THRESHOLD
    angle_deg: float = 30.0
    top_k: int | None = 1
    iou_mode: str = "exact"
    gt_corners: str | None = None
    default_jaw: float | None = None
    ignore_unknown: bool = False
    per_image: Path | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    jobs: int = 1
    preds_text: str | None = None

    def __post_init__(self) -> None:
        as_paths(self, "preds", "gt", "per_image")


@dataclass
class ScoreReport:
    """``summary``: what ``--json`` prints; ``metric``: the metric's own report; ``preds``:
    the predictions matched to each ground-truth sample id."""

    metric: scoring.ScoreReport
    summary: dict
    preds: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return self.summary


def score(
    opts: ScoreOptions,
    progress: Progress = None,
    notify: Callable[[str], None] | None = None,
    gt_data: Dataset | None = None,
) -> ScoreReport:
    """Read both sides, match predictions to samples, score. ``notify(line)``: what is being
    read and each warning, as it happens. ``progress(done, total)``: ground-truth files read.
    ``gt_data``: the ground truth already read (from ``opts.gt`` with ``opts.read``), not read
    again."""
    say = notify or (lambda line: None)
    gt_corners = opts.gt_corners or scoring.DEFAULT_GT_CORNERS[opts.iou_mode]
    if opts.per_image is not None and opts.per_image.is_dir():
        raise UsageError(f"`per_image` {opts.per_image} is a folder")
    if opts.per_image is not None:
        check_not_input(opts.per_image, opts.preds, opts.gt, opts.read.images_dir)
        check_parents(opts.per_image)  # before the reading, not after it
    gt = gt_data
    if gt is None:
        say(f"reading ground truth {opts.gt} ...")
        gt = converters.read(opts.gt, opts.gt_fmt, opts.read, jobs=opts.jobs, progress=progress)
    if gt.skips:
        say(
            f"warning: ground truth: {len(gt.skips)} records skipped "
            f"({gt.n_skipped} grasps), first: {gt.skips[0]}"
        )
    say(f"reading predictions {opts.preds} ...")
    if opts.preds_text is not None:
        pr = predictions.read_json(opts.preds, opts.default_jaw, opts.preds_text)
    else:
        pr = predictions.read(
            opts.preds,
            opts.default_jaw,
            opts.pred_fmt,
            opts.jobs,
            opts.top_k,
            _with_sizes(opts.read, gt),
        )
    by_id, warns = predictions.match(pr, gt, opts.ignore_unknown)
    degrees = _degrees_warning(opts, pr)
    for w in pr.warnings + warns + ([degrees] if degrees else []):
        say(f"warning: {w}")
    report = scoring.score(
        {s.id: s.grasps for s in gt.samples},
        by_id,
        iou_threshold=opts.iou_threshold,
        angle_threshold=math.radians(opts.angle_deg),
        top_k=opts.top_k,
        iou_mode=opts.iou_mode,
        gt_corners=gt_corners,
    )
    if opts.per_image is not None:
        atomic_write_text(opts.per_image, per_image_csv(report))
    summary = {
        "images": report.images,
        "correct": report.n_correct,
        "accuracy": _num(report.accuracy),
        "iou_mode": opts.iou_mode,
        "iou_threshold": opts.iou_threshold,
        "angle_threshold_deg": opts.angle_deg,
        "top_k": "all" if opts.top_k is None else opts.top_k,
        "gt_corners": gt_corners,
        "mean_top1_iou": _num(report.mean_top1_iou()),
        "mean_top1_angle_error_deg": _num(math.degrees(report.mean_top1_angle_error())),
        "accuracy_at_iou": {f"{t:.2f}": _num(a) for t, a in report.accuracy_at().items()},
        "missing": report.missing,
        "no_positive_gt": report.no_positive,
        "ignored_unknown": len(warns),
        "ground_truth": {
            "path": str(opts.gt),
            "format": gt.format,
            "samples": len(gt),
            "skipped_records": len(gt.skips),
        },
        "predictions": {
            "path": str(opts.preds),
            "entries": len(pr.entries),
            "grasps": pr.n_grasps,
        },
        "per_image_csv": None if opts.per_image is None else str(opts.per_image),
        "per_image": report.rows(),
    }
    return ScoreReport(report, summary, by_id)


def _degrees_warning(opts: ScoreOptions, pr: predictions.Predictions) -> str | None:
    """A warning when the angles of a predictions JSON in a radians convention look like
    degrees, by the rule ``validate`` applies to XML files
    (:func:`graspdata.qa.degrees_in_radians`), on the values as the file holds them."""
    from ..angles import CONVENTIONS
    from ..converters.base import parse_json, read_json
    from ..qa import degrees_in_radians

    fmt = opts.pred_fmt or ("json" if opts.preds.suffix.lower() == ".json" else None)
    if opts.preds_text is None and fmt != "json":
        return None
    if CONVENTIONS[pr.angle_convention].unit != "rad":
        return None
    text = opts.preds_text
    doc: Any = read_json(opts.preds) if text is None else parse_json(text, opts.preds)
    raw = [g["theta"] for item in doc["predictions"] for g in item["grasps"]]
    seen = degrees_in_radians(np.asarray(raw, dtype=np.float64))
    if seen is None:
        return None
    return (
        f"{opts.preds}: {seen}, but angle_convention {pr.angle_convention!r} is in radians: "
        "are the angles degrees? (name a degrees convention in the file: "
        '"jacquard" is `image` in degrees)'
    )


def _with_sizes(ro: ReadOptions, gt: Dataset) -> ReadOptions:
    """``ro`` with the ground truth's image sizes by sample id and image stem: a prediction
    folder of labels only (YOLO-OBB) scales its fractions by them. Image headers are read only
    for the ids a reader asks about (JSON predictions ask none)."""
    known: dict[str, tuple[int, int] | Path] = {}
    for s in gt.samples:
        where = s.size or (None if s.image is None else Path(s.image))
        if where is not None:
            known[s.id] = where
            if s.image is not None:
                known.setdefault(Path(s.image).stem, where)
    known.update(ro.image_sizes or {})
    return replace(ro, image_sizes=_HeaderSizes(known))


class _HeaderSizes(Mapping[str, tuple[int, int]]):
    """Sizes by key, each a size or an image whose header is read on first lookup."""

    def __init__(self, known: dict[str, tuple[int, int] | Path]):
        self._known = known

    def __getitem__(self, key: str) -> tuple[int, int]:
        v = self._known[key]
        if isinstance(v, Path):
            size = image_size(v)
            if size is None:
                raise KeyError(key)
            self._known[key] = v = size
        return v

    def __iter__(self) -> Iterator[str]:
        return iter(self._known)

    def __len__(self) -> int:
        return len(self._known)


def _num(v: float) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def _cell(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return ""
    return repr(v) if isinstance(v, float) else str(v)


def per_image_csv(report: scoring.ScoreReport) -> str:
    """The per-image records as CSV: empty cells for None, correct as true / false."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(scoring.PER_IMAGE_COLUMNS)
    for row in report.rows():
        w.writerow([_cell(v) for v in row.values()])
    return buf.getvalue()
