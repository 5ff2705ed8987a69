"""From head outputs to grasps: 3×3 max-pool peaks on the sigmoid heatmap, top K, a score
threshold, then offset, size and angle read at each peak. One grasp per peak, so no NMS.

Outputs are in input (network) pixels; :meth:`graspdata.train.data.Letterbox.inverse` maps them
back to the original image.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from .loss import gather


def decode_angle(a: torch.Tensor, encoding: str) -> torch.Tensor:
    """(…, 1|2) angle head values → θ in [0, π)."""
    if encoding == "theta":
        theta = a[..., 0]
    else:
        theta = torch.atan2(a[..., 1], a[..., 0]) / 2
    theta = torch.remainder(theta, math.pi)
    return torch.where(theta >= math.pi, torch.zeros_like(theta), theta)


@torch.no_grad()
def decode(
    out: dict,
    angle_encoding: str,
    k: int = 100,
    threshold: float = 0.0,
    stride: int = 4,
) -> list[torch.Tensor]:
    """One (N_i, 6) float tensor per image: x, y, w, h, θ, score, best score first, at most
    ``k`` rows, only scores ≥ ``threshold``."""
    heat = torch.sigmoid(out["hm"].float())
    b, _, H, W = heat.shape
    peaks = heat * (F.max_pool2d(heat, 3, 1, 1) == heat)
    scores, ind = peaks.reshape(b, -1).topk(min(k, H * W))
    off = gather(out["off"].float(), ind)
    size = gather(out["size"].float(), ind)
    theta = decode_angle(gather(out["angle"].float(), ind), angle_encoding)
    xs = ((ind % W).float() + off[..., 0]) * stride
    ys = ((ind // W).float() + off[..., 1]) * stride
    ws, hs = size[..., 0].abs() * stride, size[..., 1].abs() * stride
    rows = torch.stack([xs, ys, ws, hs, theta, scores], dim=-1)
    return [r[r[:, 5] >= threshold] for r in rows]
