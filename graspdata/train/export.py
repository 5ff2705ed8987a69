"""Export a trained G-RCenterNet to ONNX, with the preprocessing and decoding it expects
written into the model's metadata (``metadata_props``, keys ``graspdata.*``).

The graph takes ``input`` (N, C, S, S) float32, already letterboxed and normalised, and
returns the four raw head maps ``hm`` (logits; sigmoid them), ``off``, ``size`` and ``angle``
at stride 4; :func:`graspdata.train.decode.decode` (or the rule in the metadata) turns them into
grasps. Needs the ``onnx`` package (``pip install graspdata[onnx]``).
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import torch

from ..errors import UsageError
from ..outputs import atomic_write_bytes
from .checkpoint import CKPT_FORMAT, load_checkpoint, model_from_checkpoint
from .data import MEAN, PAD_VALUE, STD
from .model import STRIDE

OUTPUTS = ("hm", "off", "size", "angle")
LETTERBOX = (
    "scale s = S / max(W, H); resize to (round(W·s), round(H·s)) (colour: INTER_AREA when "
    "shrinking, else INTER_LINEAR; depth: INTER_NEAREST); centre on an S×S canvas, padding "
    "left = (S − new_w) // 2, top = (S − new_h) // 2, filled with the pad values; a point maps "
    "as x' = (x + 0.5)·(new_w / W) − 0.5 + left (and likewise y)"
)
DEPTH = (
    "holes (<= 0 or NaN) inpainted (OpenCV Navier-Stokes, radius 1), then "
    "clip(d - mean(d), -1, 1) per image (metres); letterboxed nearest-neighbour, padded with 0"
)
DECODE = (
    "p = sigmoid(hm); peaks where p equals its 3x3 max-pool; top K; for a peak at cell (i, j): "
    "x = (j + off[0])·4, y = (i + off[1])·4, w = |size[0]|·4, h = |size[1]|·4, "
    "theta = angle[0] mod pi (theta), or atan2(angle[1], angle[0]) / 2 mod pi (sincos); "
    "ignore peaks whose cell centre ((j + 0.5)·4, (i + 0.5)·4) lies in the padding; map back "
    "through the inverse letterbox"
)


class _Outputs(torch.nn.Module):
    """The model with its head dict as a tuple in OUTPUTS order (ONNX outputs are positional)."""

    def __init__(self, model: torch.nn.Module):
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor):
        out = self.model(x)
        return tuple(out[k] for k in OUTPUTS)


def metadata(ckpt: dict) -> dict[str, str]:
    """The ``graspdata.*`` metadata entries for a checkpoint (all strings)."""
    cfg = ckpt["model_config"]
    channels = cfg.get("channels", "rgb")
    order = {"rgb": ["R", "G", "B"], "depth": ["D"], "rgbd": ["R", "G", "B", "D"]}[channels]
    return {
        "graspdata.format": CKPT_FORMAT,
        "graspdata.input_size": str(int(ckpt["input_size"])),
        # the centred (w, h) region of each image letterboxed to the input (null: all of it)
        "graspdata.crop": json.dumps(ckpt.get("crop")),
        "graspdata.channels": channels,
        "graspdata.channel_order": json.dumps(order),
        "graspdata.rgb_scale": "1/255",
        "graspdata.mean": json.dumps([round(float(m), 6) for m in MEAN]),
        "graspdata.std": json.dumps([round(float(s), 6) for s in STD]),
        "graspdata.rgb_normalisation": "(rgb / 255 - mean) / std, RGB order (not BGR)",
        "graspdata.pad_value_rgb": json.dumps(list(PAD_VALUE)),
        "graspdata.depth_normalisation": DEPTH,
        "graspdata.letterbox": LETTERBOX,
        "graspdata.stride": str(STRIDE),
        "graspdata.angle_encoding": cfg["angle_encoding"],
        "graspdata.outputs": json.dumps(list(OUTPUTS)),
        "graspdata.decode": DECODE,
        "graspdata.model_config": json.dumps(cfg, sort_keys=True),
    }


def export_onnx(checkpoint: Path, out: Path, opset: int = 17) -> dict[str, str]:
    """Write the checkpoint's network as ONNX to ``out`` (atomically); returns its metadata."""
    try:
        import onnx
    except ImportError:
        raise UsageError(
            "ONNX export needs the onnx package: pip install graspdata[onnx]"
        ) from None
    ckpt = load_checkpoint(checkpoint)
    model = model_from_checkpoint(ckpt, checkpoint)
    size = int(ckpt["input_size"])
    x = torch.zeros(1, model.config.in_channels, size, size)
    buf = io.BytesIO()
    # The TorchScript exporter: the torch.export-based one (torch's default since 2.9) needs
    # the onnxscript package, which the onnx extra does not pull in.
    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore", "You are using the legacy TorchScript", DeprecationWarning
        )
        _export(model, x, buf, opset)
    proto = onnx.load_from_string(buf.getvalue())
    meta = metadata(ckpt)
    for k, v in meta.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = k, v
    proto.producer_name = "graspdata"
    onnx.checker.check_model(proto)
    atomic_write_bytes(Path(out), proto.SerializeToString())
    return meta


def _export(model: torch.nn.Module, x: torch.Tensor, buf: io.BytesIO, opset: int) -> None:
    torch.onnx.export(
        _Outputs(model),
        (x,),
        buf,  # type: ignore[arg-type]  # torch.onnx.export writes to a file object too (its docs)
        input_names=["input"],
        output_names=list(OUTPUTS),
        dynamic_axes={"input": {0: "batch"}, **{k: {0: "batch"} for k in OUTPUTS}},
        opset_version=opset,
        dynamo=False,
    )
