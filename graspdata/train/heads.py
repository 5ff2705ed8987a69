"""The four prediction heads (3×3 conv, ReLU, 1×1 conv) on the decoder's 64-channel map.

Init matters (docs/conventions.md §6): with a default init on the last layer the heatmap starts
saturated, ``clamp(sigmoid, 1e-4)`` has zero gradient there and the loss freezes at
−ln 1e-4 ≈ 9.21. Every head's last layer starts at std 0.001, bias 0; the heatmap bias starts at
−2.19 (sigmoid ≈ 0.1, the CenterNet prior).
"""

from __future__ import annotations

import torch
from torch import nn

HEATMAP_BIAS = -2.19


def angle_channels(encoding: str) -> int:
    """1 for the paper's direct θ, 2 for (cos 2θ, sin 2θ)."""
    if encoding not in ("theta", "sincos"):
        raise ValueError(f"unknown angle encoding {encoding!r}; known: theta, sincos")
    return 1 if encoding == "theta" else 2


class Head(nn.Sequential):
    def __init__(self, cin: int, cout: int, mid: int = 64, bias: float = 0.0):
        first, last = nn.Conv2d(cin, mid, 3, 1, 1), nn.Conv2d(mid, cout, 1)
        super().__init__(first, nn.ReLU(inplace=True), last)
        assert first.bias is not None and last.bias is not None  # Conv2d's default bias=True
        nn.init.kaiming_normal_(first.weight, mode="fan_out", nonlinearity="relu")
        nn.init.zeros_(first.bias)
        nn.init.normal_(last.weight, std=0.001)
        nn.init.constant_(last.bias, bias)


class Heads(nn.Module):
    """Outputs a dict: ``hm`` (1, logits), ``off`` (2), ``size`` (2: w, h in output-map pixels),
    ``angle`` (1 or 2)."""

    def __init__(self, cin: int = 64, angle_encoding: str = "theta", mid: int = 64):
        super().__init__()
        self.hm = Head(cin, 1, mid, HEATMAP_BIAS)
        self.off = Head(cin, 2, mid)
        self.size = Head(cin, 2, mid)
        self.angle = Head(cin, angle_channels(angle_encoding), mid)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return {"hm": self.hm(x), "off": self.off(x), "size": self.size(x), "angle": self.angle(x)}
