"""The training loss L = L_k + μ_off·L_off + μ_size·L_size + μ_θ·L_θ (docs/conventions.md §6).

L_k is CenterNet's penalty-reduced focal loss (α = 2, β = 4) computed from the logits with
``logsigmoid`` (never from a clamped sigmoid: that saturates and freezes at ≈ 9.21). The
regression terms are L1 at the centre cells, averaged over the valid entries. With direct θ the
angle L1 is discontinuous at 0 ≡ π, as in the paper; ``sincos`` removes that.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class LossWeights:
    offset: float = 1.0
    size: float = 0.1
    angle: float = 1.0


def focal_loss(logits: torch.Tensor, gt: torch.Tensor, alpha: float = 2.0, beta: float = 4.0):
    """Sum over pixels of the CenterNet focal loss, divided by the number of peaks (≥ 1)."""
    logits, gt = logits.float(), gt.float()
    log_p = F.logsigmoid(logits)
    log_1mp = F.logsigmoid(-logits)
    p = torch.sigmoid(logits)
    pos = gt.eq(1).float()
    pos_loss = -((1 - p) ** alpha) * log_p * pos
    neg_loss = -((1 - gt) ** beta) * (p**alpha) * log_1mp * (1 - pos)
    n = pos.sum().clamp(min=1)
    return (pos_loss.sum() + neg_loss.sum()) / n


def gather(feat: torch.Tensor, ind: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) map and (B, K) flat indices → (B, K, C)."""
    b, c = feat.shape[:2]
    flat = feat.reshape(b, c, -1)
    return flat.gather(2, ind.unsqueeze(1).expand(b, c, ind.shape[1])).transpose(1, 2)


def reg_l1(pred: torch.Tensor, ind: torch.Tensor, mask: torch.Tensor, target: torch.Tensor):
    p = gather(pred.float(), ind)
    m = mask.unsqueeze(2).expand_as(p)
    return (F.l1_loss(p * m, target * m, reduction="sum")) / (m.sum() + 1e-4)


def dense_l1(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor):
    """L1 over every cell, weighted by ``weight`` (B, 1, H, W), averaged like :func:`reg_l1`:
    the weighted sum over cells and channels by the weights' sum times the channels."""
    wsum = weight.sum() * pred.shape[1]
    return (F.l1_loss(pred.float(), target, reduction="none") * weight).sum() / (wsum + 1e-4)


def total_loss(
    out: dict, batch: dict, w: LossWeights
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Scalar loss and its unweighted parts (detached, for the log; no device sync here)."""
    lk = focal_loss(out["hm"], batch["hm"])
    lo = reg_l1(out["off"], batch["ind"], batch["mask"], batch["off"])
    if "reg_w" in batch:  # gaussian regression (targets.py)
        ls = dense_l1(out["size"], batch["size_map"], batch["reg_w"])
        la = dense_l1(out["angle"], batch["angle_map"], batch["reg_w"])
    else:
        ls = reg_l1(out["size"], batch["ind"], batch["mask"], batch["size"])
        la = reg_l1(out["angle"], batch["ind"], batch["mask"], batch["angle"])
    loss = lk + w.offset * lo + w.size * ls + w.angle * la
    parts = {"hm": lk.detach(), "off": lo.detach(), "size": ls.detach(), "angle": la.detach()}
    return loss, parts
