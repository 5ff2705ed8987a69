"""Checkpoint files, the one place that reads and writes them: a run's ``last.pt`` (weights,
optimizer and scaler state, run progress) and ``best.pt`` (the same less the optimizer and
scaler: it is for inference). Anything that is not a graspdata checkpoint is refused with a
clear error naming the file."""

from __future__ import annotations

import io
from dataclasses import fields
from pathlib import Path
from typing import Any

import torch

from ..errors import DataError, UsageError
from ..limits import MAX_CHANNELS, MAX_IMAGE_SIDE, MAX_INPUT_SIZE
from ..outputs import atomic_write_bytes
from .model import STRIDE, GRCenterNet, ModelConfig, check_input_size, load_model_state
from .presets import TrainConfig

CKPT_FORMAT = "graspdata-grcenternet/1"


def save_checkpoint(path: Path, ckpt: dict) -> None:
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    atomic_write_bytes(Path(path), buf.getvalue())


def load_failure(e: Exception) -> str:
    """Why ``torch.load`` refused a file, in one line (torch's own message runs to ten, and
    for a file it cannot unpickle advises loading it unsafely)."""
    why = (str(e).strip().splitlines() or [""])[0]
    if "weights_only" in why:
        why = "not written by torch.save, or it holds more than tensors and plain values"
    return f"{type(e).__name__}: {why[:200]}"


def load_checkpoint(path: Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{path}: no such checkpoint file")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for a file that is not a checkpoint
        raise DataError(f"not a torch checkpoint ({load_failure(e)})", path) from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != CKPT_FORMAT:
        raise DataError(
            f"not a graspdata G-RCenterNet checkpoint (expected format {CKPT_FORMAT!r}; a bare "
            "backbone state dict goes to training's `backbone_weights`)",
            path,
        )
    _check_fields(ckpt, path)
    checkpoint_crop(ckpt, path)
    return ckpt


def checkpoint_crop(ckpt: dict, path: str | Path) -> tuple[int, int] | None:
    """The centred (w, h) crop the network was trained on (None: whole images; checkpoints
    written before crops existed have none). DataError for anything else."""
    crop = ckpt.get("crop")
    if crop is None:
        return None
    if (
        not isinstance(crop, (list, tuple))
        or len(crop) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in crop)
        or not all(0 < v <= MAX_IMAGE_SIDE for v in crop)
    ):
        raise DataError(f"checkpoint crop must be two integers in 1..{MAX_IMAGE_SIDE}", path)
    return int(crop[0]), int(crop[1])


def _check_fields(ckpt: dict, path: Path) -> None:
    """The fields prediction and export use, with their types and bounds: a crafted or damaged
    file is one DataError (a model config value that is not a short name or a bounded
    integer, an input size beyond its bound, a weight that is not a tensor)."""
    for key, kind in (("model_config", dict), ("state_dict", dict), ("input_size", int)):
        v = ckpt.get(key)
        if not isinstance(v, kind) or isinstance(v, bool):
            raise DataError(f"checkpoint field {key!r} is missing or not a {kind.__name__}", path)
    size = ckpt["input_size"]
    if not 0 < size <= MAX_INPUT_SIZE:  # before check_input_size prints a huge number
        raise DataError(
            f"checkpoint input size is not a multiple of 32 at most {MAX_INPUT_SIZE}", path
        )
    try:
        check_input_size(size)
    except ValueError as e:
        raise DataError(f"checkpoint {e}", path) from None
    for name, f in ((f.name, f) for f in fields(ModelConfig)):
        v = ckpt["model_config"].get(name, f.default)
        if f.type in ("int", int):
            if not isinstance(v, int) or isinstance(v, bool) or not 0 < v <= MAX_CHANNELS:
                raise DataError(
                    f"checkpoint model config {name!r} must be an integer in 1..{MAX_CHANNELS}",
                    path,
                )
        elif not isinstance(v, str) or len(v) > 64:
            raise DataError(f"checkpoint model config {name!r} must be a short name", path)
    bad = [k for k, v in ckpt["state_dict"].items() if not isinstance(v, torch.Tensor)]
    if bad:
        raise DataError(f"checkpoint weight {str(bad[0])[:80]!r} is not a tensor", path)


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


def save_run(
    out: Path,
    cfg: TrainConfig,
    model: GRCenterNet,
    run: dict[str, Any],
    opt: torch.optim.Optimizer,
    scaler: torch.amp.GradScaler,
    best: bool,
) -> None:
    """Write ``out/last.pt`` and, when ``best``, ``out/best.pt``; ``run`` is the run's progress
    (epoch, step, best accuracy, elapsed seconds, history) that ``--resume`` continues from."""
    ck: dict[str, Any] = {
        "format": CKPT_FORMAT,
        "model_config": cfg.model.to_dict(),
        "train_config": cfg.to_dict(),
        "input_size": cfg.input_size,
        "crop": None if cfg.crop is None else list(cfg.crop),
        "stride": STRIDE,
        "state_dict": model.state_dict(),
        "run": run,
    }
    if best:
        save_checkpoint(out / "best.pt", ck)
    ck["optimizer"] = opt.state_dict()
    ck["scaler"] = scaler.state_dict() if scaler.is_enabled() else {}
    save_checkpoint(out / "last.pt", ck)


def resume_run(
    path: Path,
    cfg: TrainConfig,
    model: GRCenterNet,
    opt: torch.optim.Optimizer,
    scaler: torch.amp.GradScaler,
) -> dict[str, Any]:
    """Load a ``last.pt``'s weights, optimizer and scaler state into ``model``, ``opt`` and
    ``scaler``; returns its run progress. UsageError when it was trained as another
    architecture or at another input size than ``cfg`` asks for."""
    ck = load_checkpoint(path)
    if (
        ModelConfig.from_dict(ck["model_config"]) != cfg.model
        or ck["input_size"] != cfg.input_size
        or checkpoint_crop(ck, path) != cfg.crop
    ):
        raise UsageError(
            f"`resume`: {path} was trained as {ck['model_config']} at "
            f"{ck['input_size']} px (crop {ck.get('crop')}); this command asks for "
            f"{cfg.model.to_dict()} at {cfg.input_size} px (crop {cfg.crop})"
        )
    load_model_state(model, ck["state_dict"], str(path))
    opt.load_state_dict(ck["optimizer"])
    if ck.get("scaler"):
        scaler.load_state_dict(ck["scaler"])
    return ck["run"]
