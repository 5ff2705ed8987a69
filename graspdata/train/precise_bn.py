"""Precise BatchNorm: re-estimate the running statistics of every BatchNorm layer for the
current weights before they are evaluated or saved.

During training a BatchNorm layer normalises with each batch's own statistics but keeps for
inference an exponential average (momentum 0.1) of past batches, taken under past weights.
Early in training the weights move faster than that average follows, and the gap compounds
over some 30 layers: measured on 8 real Cornell images, eval-mode validation read 12.5 % for
weights that score 100 % once their statistics are re-estimated. Here the statistics are reset
and recomputed as an equal-weight average over a few batches in train mode, without gradients
(Wu & Johnson, "Rethinking 'Batch' in BatchNorm", 2021, §3).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable

import torch

_BN = torch.nn.modules.batchnorm._BatchNorm


@torch.no_grad()
def recompute_bn_stats(
    model: torch.nn.Module,
    batches: Iterable[torch.Tensor],
    device: str = "cpu",
    channels_last: bool = False,
) -> int:
    """Replace the running mean and variance of every BatchNorm layer of ``model`` by their
    average over ``batches`` (network inputs) under the current weights; returns the number of
    batches used (0 leaves the statistics as they were). The model's train/eval mode and each
    layer's momentum are restored; the weights are not touched."""
    layers = [m for m in model.modules() if isinstance(m, _BN) and m.track_running_stats]
    if not layers:
        return 0
    it = iter(batches)
    first = next(it, None)
    if first is None:
        return 0
    was_training = model.training
    saved = [(m, m.momentum) for m in layers]
    for m in layers:
        m.reset_running_stats()
        m.momentum = None  # cumulative average: every batch counts the same
    model.train()
    n = 0
    try:
        for x in itertools.chain([first], it):
            x = x.to(device, non_blocking=True)
            if channels_last:
                x = x.contiguous(memory_format=torch.channels_last)
            model(x)
            n += 1
    finally:
        for m, momentum in saved:
            m.momentum = momentum
        model.train(was_training)
    return n
