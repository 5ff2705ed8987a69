"""The upsampling decoder: three stages from stride 32 to stride 4 (16×16 → 128×128 at 512 px).

Each stage is a feature conv module, then a 4×4 stride-2 transposed conv + BN + ReLU. The
feature module is CenterNet's 3×3 conv + BN + ReLU (``conv``) or GSConv (``gsconv``, Li et al.
2022): a dense 3×3 conv to c/2 channels, a 5×5 depthwise conv on that, concatenation of both,
channel shuffle. Stage widths default to 256, 128, 64, so the map the heads see has 64
channels.
"""

from __future__ import annotations

import torch
from torch import nn

from .choices import DECODERS


def conv_bn_relu(cin: int, cout: int, k: int = 3, groups: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, k, 1, k // 2, groups=groups, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def channel_shuffle(x: torch.Tensor, groups: int = 2) -> torch.Tensor:
    """Interleave channel groups: with 2 groups, [a0 a1 .. b0 b1 ..] → [a0 b0 a1 b1 ..]."""
    b, c, h, w = x.shape
    return x.view(b, groups, c // groups, h, w).transpose(1, 2).reshape(b, c, h, w)


class GSConv(nn.Module):
    def __init__(self, cin: int, cout: int, k: int = 3):
        super().__init__()
        if cout % 2:
            raise ValueError(f"GSConv needs an even number of output channels, got {cout}")
        half = cout // 2
        self.dense = conv_bn_relu(cin, half, k)
        self.depthwise = conv_bn_relu(half, half, 5, groups=half)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a = self.dense(x)
        return channel_shuffle(torch.cat([a, self.depthwise(a)], dim=1), 2)


class Decoder(nn.Module):
    def __init__(self, cin: int, kind: str = "conv", widths: tuple[int, ...] = (256, 128, 64)):
        super().__init__()
        if kind not in DECODERS:
            raise ValueError(f"unknown decoder {kind!r}; known: {', '.join(DECODERS)}")
        stages = []
        for cout in widths:
            feat = conv_bn_relu(cin, cout) if kind == "conv" else GSConv(cin, cout)
            up = nn.ConvTranspose2d(cout, cout, 4, 2, 1, bias=False)
            stages.append(nn.Sequential(feat, up, nn.BatchNorm2d(cout), nn.ReLU(inplace=True)))
            cin = cout
        self.stages = nn.Sequential(*stages)
        self.out_channels = widths[-1]
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.stages(x)
