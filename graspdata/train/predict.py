"""Checkpoints and inference: load a run's checkpoint (refusing anything else with a clear
error), predict the top-K grasps of images in their original pixels."""

from __future__ import annotations

import io
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import torch

from ..errors import DataError, UsageError
from ..outputs import atomic_write_bytes
from ..schema import GraspSet
from .data import Letterbox, load_frame, to_tensor
from .decode import decode
from .model import STRIDE, GRCenterNet, ModelConfig, check_input_size, load_model_state

CKPT_FORMAT = "graspdata-grcenternet/1"


def save_checkpoint(path: Path, ckpt: dict) -> None:
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    atomic_write_bytes(Path(path), buf.getvalue())


def load_checkpoint(path: Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{path}: no such checkpoint file")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for a file that is not a checkpoint
        raise DataError(f"not a torch checkpoint ({type(e).__name__}: {e})", path) from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != CKPT_FORMAT:
        raise DataError(
            f"not a graspdata G-RCenterNet checkpoint (expected format {CKPT_FORMAT!r}; a bare "
            "backbone state dict goes to training's `backbone_weights`)",
            path,
        )
    _check_fields(ckpt, path)
    return ckpt


def _check_fields(ckpt: dict, path: Path) -> None:
    """The fields prediction uses, with their types: a crafted or damaged file is a DataError."""
    for key, kind in (("model_config", dict), ("state_dict", dict), ("input_size", int)):
        v = ckpt.get(key)
        if not isinstance(v, kind) or isinstance(v, bool):
            raise DataError(f"checkpoint field {key!r} is missing or not a {kind.__name__}", path)
    try:
        check_input_size(ckpt["input_size"])
    except ValueError as e:
        raise DataError(f"checkpoint {e}", path) from None
    bad = [k for k, v in ckpt["state_dict"].items() if not isinstance(v, torch.Tensor)]
    if bad:
        raise DataError(f"checkpoint weight {str(bad[0])!r} is not a tensor", path)


def checkpoint_config(ckpt: dict, source: str | Path) -> ModelConfig:
    """The architecture a checkpoint names (DataError when it names none)."""
    try:
        return ModelConfig.from_dict(ckpt["model_config"])
    except (KeyError, TypeError, ValueError, UsageError) as e:
        raise DataError(f"checkpoint has no valid model config ({e})", source) from e


def model_from_checkpoint(ckpt: dict, source: str | Path, device: str = "cpu") -> GRCenterNet:
    """Build the architecture the checkpoint names and load its weights into it."""
    config = checkpoint_config(ckpt, source)
    try:
        model = GRCenterNet(config)
    except (TypeError, ValueError, UsageError) as e:
        raise DataError(f"checkpoint has no valid model config ({e})", source) from e
    load_model_state(model, ckpt["state_dict"], str(source))
    return model.to(device).eval()


def init_from_checkpoint(model: GRCenterNet, path: Path) -> None:
    """Start ``model`` from all the weights (heads included) of a graspdata checkpoint of the
    same architecture; DataError listing what differs otherwise. Input size may differ."""
    ckpt = load_checkpoint(path)
    other = checkpoint_config(ckpt, path)
    if other != model.config:
        a, b = other.to_dict(), model.config.to_dict()
        diff = ", ".join(f"{k} {a[k]} (this run: {b[k]})" for k in a if a[k] != b[k])
        raise DataError(f"cannot start from this checkpoint, another architecture: {diff}", path)
    load_model_state(model, ckpt["state_dict"], str(path))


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
    b, _, H, W = hm.shape
    cx = (torch.arange(W, device=hm.device) + 0.5) * STRIDE
    cy = (torch.arange(H, device=hm.device) + 0.5) * STRIDE
    rows = []
    for lb in lbs:
        (px, py), (nw, nh) = lb.pad, lb.new
        rows.append(((cy >= py) & (cy < py + nh))[:, None] & ((cx >= px) & (cx < px + nw))[None])
    return torch.stack(rows)[:, None]


def image_batches(
    items: Sequence[tuple[str, Path | None, Path | None]],
    size: int,
    batch: int,
    progress: Callable[[int], None] | None = None,
    channels: str = "rgb",
):
    """Read, letterbox and batch (id, image path, depth path or None) triples: the channels
    the model takes (see :func:`graspdata.train.data.load_frame`)."""
    for i in range(0, len(items), batch):
        chunk = items[i : i + batch]
        ids, xs, lbs = [], [], []
        for sid, path, depth in chunk:
            img, d, lb = load_frame(sid, path, depth, channels, size, where=path or depth)
            ids.append(sid)
            xs.append(to_tensor(img, d))
            lbs.append(lb)
        if progress is not None:
            progress(i + len(chunk))
        yield ids, torch.stack(xs), lbs
