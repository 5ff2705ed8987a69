"""ResNet18/34/50/101 and MobileNetV2 feature extractors as plain torch modules.

Module and parameter names follow torchvision's exactly (``conv1``, ``bn1``, ``layer1.0.conv1``,
``layer1.0.downsample.0``, ``features.3.conv.1.0``, ...), so a torchvision ImageNet checkpoint
saved locally loads with :func:`load_backbone_weights` and strict key matching. Nothing is
downloaded. The classifier (``fc`` / ``classifier``) is not built: its keys in a checkpoint are
the only ones :func:`load_backbone_weights` lets through unused.

Each backbone exposes ``stem(x)`` (stride 4 for ResNet, 2 for MobileNetV2), ``body(x)`` (the rest,
to stride 32), ``stem_channels``, ``out_channels`` and ``first_conv`` (the state-dict key of the
first convolution, whose input channels are ``in_channels``: 3, or 1 / 4 with depth).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from ..errors import DataError, UsageError
from .choices import BACKBONES

CLASSIFIER_PREFIXES = {"resnet": ("fc.",), "mobilenet": ("classifier.",)}


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, inplanes: int, planes: int, stride: int = 1, downsample=None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        idt = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + idt)


class Bottleneck(nn.Module):
    """ResNet v1.5 bottleneck (stride on the 3×3 conv), as torchvision."""

    expansion = 4

    def __init__(self, inplanes: int, planes: int, stride: int = 1, downsample=None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.conv3 = nn.Conv2d(planes, planes * 4, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(planes * 4)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        idt = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return self.relu(out + idt)


_RESNET: dict[str, tuple[type[BasicBlock] | type[Bottleneck], tuple[int, ...]]] = {
    "resnet18": (BasicBlock, (2, 2, 2, 2)),
    "resnet34": (BasicBlock, (3, 4, 6, 3)),
    "resnet50": (Bottleneck, (3, 4, 6, 3)),
    "resnet101": (Bottleneck, (3, 4, 23, 3)),
}


class ResNet(nn.Module):
    first_conv = "conv1.weight"

    def __init__(self, name: str, in_channels: int = 3):
        super().__init__()
        block, layers = _RESNET[name]
        self.name = name
        self.inplanes = 64
        self.conv1 = nn.Conv2d(in_channels, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        self.layer1 = self._make_layer(block, 64, layers[0], 1)
        self.layer2 = self._make_layer(block, 128, layers[1], 2)
        self.layer3 = self._make_layer(block, 256, layers[2], 2)
        self.layer4 = self._make_layer(block, 512, layers[3], 2)
        self.stem_channels = 64
        self.out_channels = 512 * block.expansion
        _init(self)

    def _make_layer(
        self, block: type[BasicBlock] | type[Bottleneck], planes: int, blocks: int, stride: int
    ) -> nn.Sequential:
        down = None
        if stride != 1 or self.inplanes != planes * block.expansion:
            down = nn.Sequential(
                nn.Conv2d(self.inplanes, planes * block.expansion, 1, stride, bias=False),
                nn.BatchNorm2d(planes * block.expansion),
            )
        mods = [block(self.inplanes, planes, stride, down)]
        self.inplanes = planes * block.expansion
        mods += [block(self.inplanes, planes) for _ in range(1, blocks)]
        return nn.Sequential(*mods)

    def stem(self, x: torch.Tensor) -> torch.Tensor:
        return self.maxpool(self.relu(self.bn1(self.conv1(x))))

    def body(self, x: torch.Tensor) -> torch.Tensor:
        return self.layer4(self.layer3(self.layer2(self.layer1(x))))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(self.stem(x))


def _conv_bn_act(cin: int, cout: int, k: int = 3, stride: int = 1, groups: int = 1):
    """torchvision's Conv2dNormActivation layout: a Sequential of conv (0), BN (1), ReLU6 (2)."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, k, stride, (k - 1) // 2, groups=groups, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU6(inplace=True),
    )


class InvertedResidual(nn.Module):
    def __init__(self, inp: int, oup: int, stride: int, expand: int):
        super().__init__()
        hidden = inp * expand
        self.use_res_connect = stride == 1 and inp == oup
        layers = [] if expand == 1 else [_conv_bn_act(inp, hidden, 1)]
        layers += [
            _conv_bn_act(hidden, hidden, 3, stride, groups=hidden),
            nn.Conv2d(hidden, oup, 1, bias=False),
            nn.BatchNorm2d(oup),
        ]
        self.conv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv(x) if self.use_res_connect else self.conv(x)


# t (expansion), c (channels), n (repeats), s (first stride) — MobileNetV2 at width 1.0
_MBV2 = (
    (1, 16, 1, 1),
    (6, 24, 2, 2),
    (6, 32, 3, 2),
    (6, 64, 4, 2),
    (6, 96, 3, 1),
    (6, 160, 3, 2),
    (6, 320, 1, 1),
)


class MobileNetV2(nn.Module):
    first_conv = "features.0.0.weight"

    def __init__(self, in_channels: int = 3):
        super().__init__()
        self.name = "mobilenet_v2"
        feats: list[nn.Module] = [_conv_bn_act(in_channels, 32, 3, 2)]
        cin = 32
        for t, c, n, s in _MBV2:
            for i in range(n):
                feats.append(InvertedResidual(cin, c, s if i == 0 else 1, t))
                cin = c
        feats.append(_conv_bn_act(cin, 1280, 1))
        self.features = nn.Sequential(*feats)
        self.stem_channels = 32
        self.out_channels = 1280
        _init(self)

    def stem(self, x: torch.Tensor) -> torch.Tensor:
        return self.features[0](x)

    def body(self, x: torch.Tensor) -> torch.Tensor:
        return self.features[1:](x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(self.stem(x))


Backbone = ResNet | MobileNetV2


def _init(m: nn.Module) -> None:
    for mod in m.modules():
        if isinstance(mod, nn.Conv2d):
            nn.init.kaiming_normal_(mod.weight, mode="fan_out", nonlinearity="relu")
        elif isinstance(mod, nn.BatchNorm2d):
            nn.init.ones_(mod.weight)
            nn.init.zeros_(mod.bias)


def build_backbone(name: str, in_channels: int = 3) -> Backbone:
    if name in _RESNET:
        return ResNet(name, in_channels)
    if name == "mobilenet_v2":
        return MobileNetV2(in_channels)
    raise UsageError(f"unknown backbone {name!r}; known: {', '.join(BACKBONES)}")


def load_backbone_weights(backbone: Backbone, path: Path) -> None:
    """Load a torchvision-style state dict with strict key and shape matching.

    Every backbone key must be present with the same shape; ``num_batches_tracked`` may be
    absent (old torchvision checkpoints have none). The only keys allowed beyond the backbone's
    are the classifier's (``fc.*`` / ``classifier.*``). A ``{"state_dict": ...}`` wrapper is
    unwrapped; a ``module.`` (DataParallel) prefix is not stripped — it is a mismatch.

    RGB weights load into a backbone with depth input: the depth filter of the first
    convolution starts as the mean of its three RGB filters (RGB-D: RGB filters kept, depth
    appended; depth alone: the mean only).
    """
    path = Path(path)
    try:
        sd = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError as e:
        raise UsageError(f"{path}: no such backbone weights file") from e
    except Exception as e:  # torch raises many types for a file that is not a checkpoint
        from .checkpoint import load_failure  # checkpoint imports this module

        raise DataError(f"not a torch checkpoint ({load_failure(e)})", path) from e
    if isinstance(sd, dict) and "state_dict" in sd and isinstance(sd["state_dict"], dict):
        sd = sd["state_dict"]
    if not isinstance(sd, dict) or not all(isinstance(v, torch.Tensor) for v in sd.values()):
        raise DataError("not a state dict (a mapping of parameter names to tensors)", path)
    own = backbone.state_dict()
    first = backbone.first_conv
    if first in sd and sd[first].ndim == 4 and sd[first].shape[1] == 3:
        rgb = sd[first]
        depth = rgb.mean(dim=1, keepdim=True)
        sd = {
            **sd,
            first: {1: depth, 3: rgb, 4: torch.cat([rgb, depth], dim=1)}.get(
                own[first].shape[1], rgb
            ),
        }
    family = "mobilenet" if backbone.name.startswith("mobilenet") else "resnet"
    extra_ok = CLASSIFIER_PREFIXES[family]
    missing = [k for k in own if k not in sd and not k.endswith("num_batches_tracked")]
    unexpected = [k for k in sd if k not in own and not k.startswith(extra_ok)]
    shapes = [
        f"{k}: file {tuple(sd[k].shape)} vs model {tuple(own[k].shape)}"
        for k in own
        if k in sd and sd[k].shape != own[k].shape
    ]
    if missing or unexpected or shapes:
        parts = []
        for title, items in (("missing", missing), ("unexpected", unexpected), ("shape", shapes)):
            if items:
                more = f" (+{len(items) - 5} more)" if len(items) > 5 else ""
                parts.append(f"{len(items)} {title}: {', '.join(items[:5])}{more}")
        raise DataError(
            f"weights do not match torchvision's {backbone.name}: " + "; ".join(parts), path
        )
    backbone.load_state_dict({k: sd[k] for k in own if k in sd}, strict=False)
