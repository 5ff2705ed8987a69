"""Attention blocks: CBAM (Woo et al. 2018) and the paper's improved CBAM.

Improved CBAM (``eca-cbam``): channel attention from the average- and max-pooled channel
descriptors through ONE shared 1-D convolution across channels (ECA's idea, replacing CBAM's
fully connected layers), summed, sigmoid; then CBAM's spatial attention (channel mean and max →
7×7 conv → sigmoid). Plain CBAM (``cbam``) uses the shared two-layer MLP with reduction 16.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from .choices import ATTENTIONS


def eca_kernel_size(channels: int, gamma: float = 2.0, b: float = 1.0) -> int:
    """ECA's adaptive kernel: t = int(|log2 C + b| / γ), made odd by adding 1 when even.

    C = 64: (6 + 1) / 2 = 3.5 → 3; C = 2048: (11 + 1) / 2 = 6 → 7; C = 512: 5.
    """
    t = int(abs((math.log2(channels) + b) / gamma))
    return t if t % 2 else t + 1


class ECAChannelAttention(nn.Module):
    def __init__(self, channels: int):
        super().__init__()
        self.kernel_size = eca_kernel_size(channels)
        self.conv = nn.Conv1d(1, 1, self.kernel_size, padding=self.kernel_size // 2, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c = x.shape[:2]
        avg = x.mean(dim=(2, 3)).view(b, 1, c)
        mx = x.amax(dim=(2, 3)).view(b, 1, c)
        att = torch.sigmoid(self.conv(avg) + self.conv(mx)).view(b, c, 1, 1)
        return x * att


class MLPChannelAttention(nn.Module):
    def __init__(self, channels: int, reduction: int = 16):
        super().__init__()
        hidden = max(1, channels // reduction)
        self.mlp = nn.Sequential(
            nn.Conv2d(channels, hidden, 1, bias=False),
            nn.ReLU(inplace=True),
            nn.Conv2d(hidden, channels, 1, bias=False),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        avg = x.mean(dim=(2, 3), keepdim=True)
        mx = x.amax(dim=(2, 3), keepdim=True)
        return x * torch.sigmoid(self.mlp(avg) + self.mlp(mx))


class SpatialAttention(nn.Module):
    def __init__(self, kernel_size: int = 7):
        super().__init__()
        self.conv = nn.Conv2d(2, 1, kernel_size, padding=kernel_size // 2, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        desc = torch.cat([x.mean(dim=1, keepdim=True), x.amax(dim=1, keepdim=True)], dim=1)
        return x * torch.sigmoid(self.conv(desc))


class CBAM(nn.Module):
    """Channel then spatial attention; ``channel="eca"`` gives the paper's improved CBAM."""

    def __init__(self, channels: int, channel: str = "eca"):
        super().__init__()
        self.channel = (
            ECAChannelAttention(channels) if channel == "eca" else MLPChannelAttention(channels)
        )
        self.spatial = SpatialAttention(7)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.spatial(self.channel(x))


def build_attention(kind: str, channels: int) -> nn.Module:
    if kind == "none":
        return nn.Identity()
    if kind == "cbam":
        return CBAM(channels, channel="mlp")
    if kind == "eca-cbam":
        return CBAM(channels, channel="eca")
    raise ValueError(f"unknown attention {kind!r}; known: {', '.join(ATTENTIONS)}")
