"""Inference: predict the top-K grasps of images in their original pixels (checkpoints are
read by :mod:`graspdata.train.checkpoint`)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import torch

from ..schema import GraspSet
from .checkpoint import checkpoint_crop, load_checkpoint, model_from_checkpoint
from .data import Letterbox, load_frame, to_tensor
from .decode import decode
from .model import STRIDE, GRCenterNet

# Re-exported for `graspdata predict` (graspdata/cli/train.py), which imports them from here.
__all__ = [
    "checkpoint_crop",
    "content_mask",
    "image_batches",
    "load_checkpoint",
    "model_from_checkpoint",
    "predict_batches",
]


@torch.no_grad()
def predict_batches(
    model: GRCenterNet,
    batches: Iterable[tuple[Sequence[str], torch.Tensor, Sequence[Letterbox]]],
    k: int = 100,
    threshold: float = 0.0,
    device: str = "cpu",
    channels_last: bool = False,
    amp: bool = False,
) -> dict[str, GraspSet]:
    """Image id → predicted grasps (original pixels, ``score`` set, best first)."""
    model.eval()
    enc = model.config.angle_encoding
    out: dict[str, GraspSet] = {}
    for ids, x, lbs in batches:
        x = x.to(device, non_blocking=True)
        if channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        with torch.autocast("cuda", enabled=amp and device.startswith("cuda")):
            heads = model(x)
        heads["hm"] = heads["hm"].float().masked_fill(~content_mask(lbs, heads["hm"]), -1e4)
        rows = decode(heads, enc, k=k, threshold=threshold, stride=STRIDE)
        for sid, r, lb in zip(ids, rows, lbs, strict=True):
            out[sid] = lb.inverse(r.cpu().numpy(), sid)
    return out


def content_mask(lbs: Sequence[Letterbox], hm: torch.Tensor) -> torch.Tensor:
    """(B, 1, H, W) bool: output cells whose centres fall inside each image (not its padding)."""
    H, W = hm.shape[-2:]
    cx = (torch.arange(W, device=hm.device) + 0.5) * STRIDE
    cy = (torch.arange(H, device=hm.device) + 0.5) * STRIDE
    return torch.stack([lb.inside(cx[None, :], cy[:, None]) for lb in lbs])[:, None]


def image_batches(
    items: Sequence[tuple[str, Path | None, Path | None]],
    size: int,
    batch: int,
    progress: Callable[[int], None] | None = None,
    channels: str = "rgb",
    crop: tuple[int, int] | None = None,
):
    """Read, letterbox and batch (id, image path, depth path or None) triples: the channels
    the model takes, the centred ``crop`` it was trained on (see
    :func:`graspdata.train.data.load_frame`)."""
    for i in range(0, len(items), batch):
        chunk = items[i : i + batch]
        ids, xs, lbs = [], [], []
        for sid, path, depth in chunk:
            img, d, lb = load_frame(
                sid, path, depth, channels, size, where=path or depth, crop=crop
            )
            ids.append(sid)
            xs.append(to_tensor(img, d))
            lbs.append(lb)
        if progress is not None:
            progress(i + len(chunk))
        yield ids, torch.stack(xs), lbs
