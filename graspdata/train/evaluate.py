"""Validation during training: the rectangle metric over the whole validation set, each rank
scoring its share and the counts summed over ranks."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import torch

from .. import scoring
from . import dist
from .data import GraspTorchDataset, Letterbox, to_tensor
from .model import GRCenterNet
from .predict import predict_batches
from .presets import TrainConfig

STRICT_IOU, STRICT_ANGLE = 0.5, math.radians(15)  # the strict accuracy's thresholds


def evaluate(
    model: GRCenterNet,
    ds: GraspTorchDataset,
    info: dist.DistInfo,
    cfg: TrainConfig,
    batch: int,
) -> dict:
    """Rectangle-metric accuracy (top-1, IoU > 0.25, ≤ 30°), the strict one (IoU > 0.5,
    ≤ 15°), and the top-1 prediction's mean IoU and angle error (degrees) against its best
    ground truth, over the whole validation set; each rank scores its share, the sums are
    summed over ranks."""
    mine = list(range(info.rank, len(ds), info.world))
    cuda = info.device.startswith("cuda")
    preds = predict_batches(
        model,
        letterboxed_batches(ds, mine, batch),
        k=1,
        device=info.device,
        channels_last=cfg.channels_last,
        amp=cfg.amp and cuda,
    )
    gt = {ds.samples[j].id: ds.samples[j].grasps for j in mine}
    rep = scoring.score(gt, preds, iou_mode=cfg.iou_mode)
    strict = scoring.score(
        gt, preds, iou_mode=cfg.iou_mode, iou_threshold=STRICT_IOU, angle_threshold=STRICT_ANGLE
    )
    # the means `graspdata score` reports (over images with a finite value), summed over ranks
    iou = rep.top1_iou[np.isfinite(rep.top1_iou)]
    ang = np.degrees(rep.top1_angle_error[np.isfinite(rep.top1_angle_error)])
    ok, ok_strict, n, iou_sum, n_iou, ang_sum, n_ang = dist.all_sum(
        [
            rep.n_correct,
            strict.n_correct,
            rep.images,
            float(iou.sum()),
            iou.size,
            float(ang.sum()),
            ang.size,
        ],
        info,
    )
    return {
        "val_acc": ok / n,
        "val_acc_strict": ok_strict / n,
        "val_iou": iou_sum / n_iou if n_iou else None,  # None: no image had a prediction
        "val_angle_err": ang_sum / n_ang if n_ang else None,
        "val_images": int(n),
    }


def letterboxed_batches(
    ds: GraspTorchDataset, idx: list[int], batch: int
) -> Iterator[tuple[list[str], torch.Tensor, list[Letterbox]]]:
    """The letterboxed samples ``idx`` of ``ds`` in batches: (ids, images, letterboxes)."""
    for i in range(0, len(idx), batch):
        chunk = idx[i : i + batch]
        items = [ds.letterbox(j) for j in chunk]
        yield (
            [ds.samples[j].id for j in chunk],
            torch.stack([to_tensor(im, d) for im, d, _ in items]),
            [lb for _, _, lb in items],
        )
