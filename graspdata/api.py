"""The top-level shortcuts ``graspdata.read``, ``graspdata.write`` and ``graspdata.score``
(loaded on first use, so ``import graspdata`` stays light)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from .converters.base import ReadOptions, WriteOptions, WriteReport
from .dataset import Dataset
from .schema import GraspSet
from .scoring import IOU_THRESHOLD, ScoreReport


def read(path, fmt: str | None = None, jobs: int = 1, **options) -> Dataset:
    """Read a dataset folder or annotation file (format detected when ``fmt`` is None);
    ``options``: the fields of :class:`~graspdata.converters.base.ReadOptions`."""
    from . import converters

    return converters.read(Path(path), fmt, ReadOptions(**options), jobs=jobs)


def write(ds: Dataset, out, fmt: str, overwrite: bool = False, **options) -> WriteReport:
    """Write ``ds`` in format ``fmt`` into the folder ``out``, atomically (a non-empty ``out``
    needs ``overwrite=True``); ``options``: the fields of
    :class:`~graspdata.converters.base.WriteOptions`."""
    from . import converters
    from .outputs import staged_dir

    with staged_dir(Path(out), overwrite=overwrite) as stage:
        return converters.write(ds, stage, fmt, WriteOptions(**options))


def score(
    preds,
    gt,
    iou_threshold: float = IOU_THRESHOLD,
    angle_deg: float = 30.0,
    top_k: int | None = 1,
    iou_mode: str = "exact",
    default_jaw: float | None = None,
    **kw,
) -> ScoreReport:
    """The rectangle metric of ``preds`` against ``gt``. Each is a Dataset (the negative grasps
    of a predictions Dataset are left out), a mapping sample id → GraspSet, or a path (``gt``:
    a dataset; ``preds``: a predictions JSON file, ``.npz`` maps or a dataset, matched to
    ``gt`` by sample id or image file name); ``kw``: the rest of
    :func:`graspdata.scoring.score` (``gt_corners``, ``table_thresholds``)."""
    from . import predictions, scoring

    truth = read(gt) if isinstance(gt, (str, Path)) else gt
    gt_map = _by_id(truth)
    pred_map: Mapping[str, GraspSet]
    if isinstance(preds, (str, Path)):
        if not isinstance(truth, Dataset):
            truth = Dataset([_sample(i, g) for i, g in gt_map.items()])
        pr = predictions.read(Path(preds), default_jaw, num_peaks=top_k)
        pred_map, _ = predictions.match(pr, truth)
    elif isinstance(preds, Dataset):  # negative-labelled grasps are no predictions
        pred_map = {s.id: s.grasps.positives() for s in preds.samples}
    else:
        pred_map = preds
    return scoring.score(
        gt_map,
        pred_map,
        iou_threshold=iou_threshold,
        angle_threshold=math.radians(angle_deg),
        top_k=top_k,
        iou_mode=iou_mode,
        **kw,
    )


def _by_id(x) -> Mapping[str, GraspSet]:
    if isinstance(x, Dataset):
        return {s.id: s.grasps for s in x.samples}
    return x


def _sample(sid: str, g: GraspSet):
    from .dataset import Sample

    return Sample(sid, g)
