"""G-RCenterNet: backbone → attention after the stem → rest of the backbone → attention after
the last stage → decoder (stride 4) → four heads. Every Table 1 variant is an ``ModelConfig``:

| variant | attention | decoder |
|---|---|---|
| plain CenterNet | none | conv |
| + CBAM | cbam | conv |
| + improved CBAM | eca-cbam | conv |
| + GSConv | none | gsconv |
| G-RCenterNet (both) | eca-cbam | gsconv |
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import torch
from torch import nn

from ..errors import DataError
from ..limits import MAX_INPUT_SIZE
from .attention import ATTENTIONS, build_attention
from .backbones import BACKBONES, build_backbone
from .choices import CHANNELS
from .decoder import DECODERS, Decoder
from .heads import Heads

STRIDE = 4


@dataclass(frozen=True)
class ModelConfig:
    backbone: str = "resnet50"
    attention: str = "eca-cbam"
    decoder: str = "gsconv"
    angle_encoding: str = "theta"
    head_channels: int = 64
    channels: str = "rgb"  # network input: rgb (3), depth (1) or rgbd (4, RGB then depth)

    def __post_init__(self) -> None:
        for name, value, known in (
            ("backbone", self.backbone, BACKBONES),
            ("attention", self.attention, ATTENTIONS),
            ("decoder", self.decoder, DECODERS),
            ("angle_encoding", self.angle_encoding, ("theta", "sincos")),
            ("channels", self.channels, CHANNELS),
        ):
            if value not in known:
                raise ValueError(f"unknown {name} {value!r}; known: {', '.join(known)}")

    @property
    def in_channels(self) -> int:
        return CHANNELS[self.channels]

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ModelConfig:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


class GRCenterNet(nn.Module):
    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        self.backbone = build_backbone(config.backbone, config.in_channels)
        self.att_stem = build_attention(config.attention, self.backbone.stem_channels)
        self.att_out = build_attention(config.attention, self.backbone.out_channels)
        self.decoder = Decoder(self.backbone.out_channels, config.decoder)
        self.heads = Heads(self.decoder.out_channels, config.angle_encoding, config.head_channels)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The decoder's map (B, 64, H/4, W/4)."""
        x = self.att_stem(self.backbone.stem(x))
        x = self.att_out(self.backbone.body(x))
        return self.decoder(x)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.heads(self.features(x))


def check_input_size(size: int) -> None:
    if size % 32 or size < 32:
        raise ValueError(f"input size must be a positive multiple of 32 (stride 32), got {size}")
    if size > MAX_INPUT_SIZE:
        raise ValueError(f"input size {size} is too large; at most {MAX_INPUT_SIZE}")


def load_model_state(model: GRCenterNet, state: dict, source: str) -> None:
    """Load a checkpoint's weights, with a clear error when it is another architecture."""
    own = model.state_dict()
    missing = [k for k in own if k not in state]
    unexpected = [k for k in state if k not in own]
    shapes = [k for k in own if k in state and state[k].shape != own[k].shape]
    if missing or unexpected or shapes:
        bad = (missing + unexpected + shapes)[:3]
        raise DataError(
            f"checkpoint weights do not fit {model.config}: {len(missing)} missing, "
            f"{len(unexpected)} unexpected, {len(shapes)} of another shape (e.g. {', '.join(bad)})",
            source,
        )
    model.load_state_dict(state)
