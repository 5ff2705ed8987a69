"""Grasps predicted with a trained checkpoint, written as the predictions JSON file
(``graspdata predict``); with camera intrinsics, a gripper pose for each."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .. import converters, predictions
from ..converters.base import ReadOptions
from ..errors import DataError, UsageError
from ..imageio import IMAGE_EXTS
from ..outputs import atomic_write_text, check_not_input
from . import Progress, as_paths

#: (id, image path, depth path or None): one image to predict on.
Item = tuple[str, Path, Path | None]


@dataclass(frozen=True)
class PredictOptions:
    """``fmt``: ``inputs`` is a dataset of this format, or "images" (a folder of images or
    one image); None: a dataset when a format is detected, else images. ``top_k`` grasps
    per image of heatmap score at least ``threshold``; ``batch`` images per forward pass;
    ``threads``: torch CPU threads (None: torch's). ``intrinsics`` (and ``extrinsics``):
    JSON files of :mod:`graspdata.pose`, for a gripper pose per grasp. ``out`` None: nothing
    is written, the report's ``document`` holds the predictions."""

    checkpoint: Path
    inputs: Path
    out: Path | None
    fmt: str | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    top_k: int = 10
    threshold: float = 0.0
    batch: int = 8
    threads: int | None = None
    intrinsics: Path | None = None
    extrinsics: Path | None = None
    overwrite: bool = False

    def __post_init__(self) -> None:
        as_paths(self, "checkpoint", "inputs", "out", "intrinsics", "extrinsics")


@dataclass
class PredictReport:
    """``frame`` and ``without_pose`` (grasps without a pose, by reason): None without
    intrinsics. ``document``: the predictions JSON document (:func:`predictions.to_json`)."""

    out: Path | None
    images: int
    grasps: int
    frame: str | None = None
    without_pose: dict[str, int] | None = None
    document: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        out = None if self.out is None else str(self.out)
        res: dict = {"images": self.images, "grasps": self.grasps, "out": out}
        if self.without_pose is not None:
            res["without_pose"] = dict(self.without_pose)
        return res


def predict(opts: PredictOptions, progress: Progress = None) -> PredictReport:
    """Predict on every input image and write ``opts.out`` atomically. ``progress(done,
    total)`` in images, after each batch is read."""
    if opts.out is not None:
        check_not_input(opts.out, opts.checkpoint, opts.inputs, opts.intrinsics, opts.extrinsics)
    if opts.out is not None and opts.out.exists() and not opts.overwrite:
        raise UsageError(f"output {opts.out} exists (use `overwrite=True` to replace it)")
    if opts.extrinsics is not None and opts.intrinsics is None:
        raise UsageError("`extrinsics` needs `intrinsics`")
    items = inputs(opts.inputs, opts.fmt, opts.read)
    K = T = None
    if opts.intrinsics is not None:
        from ..pose import read_extrinsics, read_intrinsics

        K = read_intrinsics(opts.intrinsics)
        T = read_extrinsics(opts.extrinsics) if opts.extrinsics is not None else None
        need_depth(items, opts.inputs, "gripper poses need")
    import torch

    from ..train.predict import (
        checkpoint_crop,
        image_batches,
        load_checkpoint,
        model_from_checkpoint,
        predict_batches,
    )

    if opts.threads:
        torch.set_num_threads(opts.threads)
    device = "cuda" if torch.cuda.is_available() else "cpu"
    ckpt = load_checkpoint(opts.checkpoint)
    model = model_from_checkpoint(ckpt, opts.checkpoint, device)
    channels = model.config.channels
    if channels != "rgb":
        need_depth(items, opts.inputs, f"this checkpoint's {channels} input needs")
    tick = None if progress is None else lambda n: progress(n, len(items))
    preds = predict_batches(
        model,
        image_batches(
            items,
            int(ckpt["input_size"]),
            opts.batch,
            tick,
            channels,
            checkpoint_crop(ckpt, opts.checkpoint),
        ),
        k=opts.top_k,
        threshold=opts.threshold,
        device=device,
    )
    poses = frame = None
    if K is not None:
        from ..pose import sample_poses

        depth_of = {sid: d for sid, _, d in items if d is not None}
        poses = {sid: sample_poses(g, depth_of[sid], K, T) for sid, g in preds.items()}
        frame = "base" if T is not None else "camera"
    doc = predictions.to_json(preds, poses, frame or "camera")
    if opts.out is not None:
        atomic_write_text(opts.out, predictions.dumps(doc))
    return PredictReport(
        opts.out,
        images=len(preds),
        grasps=sum(len(g) for g in preds.values()),
        frame=frame,
        without_pose=None if poses is None else predictions.without_pose(poses),
        document=doc,
    )


def need_depth(items: list[Item], inputs: Path, what: str) -> None:
    """DataError naming the first sample without a depth file."""
    lost = [sid for sid, _, d in items if d is None]
    if lost:
        raise DataError(
            f"{what} depth images: sample {lost[0]!r} has no depth file "
            f"({len(lost)} of {len(items)} have none; bare images never have one)",
            inputs,
        )


def inputs(path: Path, fmt: str | None, read_opts: ReadOptions | None = None) -> list[Item]:
    """The images to predict on: a dataset's samples, or image files (ids: their paths
    relative to ``path``)."""
    if fmt is None:
        if path.is_file() and path.suffix.lower() in IMAGE_EXTS:
            fmt = "images"
        else:
            try:
                fmt = converters.detect(path)
            except UsageError:
                fmt = "images"
    if fmt != "images":
        ds = converters.read(path, fmt, read_opts)
        lost = [s.id for s in ds.samples if s.image is None]
        if lost:
            raise DataError(f"sample {lost[0]!r} has no image file ({len(lost)} such)", path)
        if not ds.samples:
            raise DataError("no samples found", path)
        return [
            (s.id, Path(s.image), None if s.depth is None else Path(s.depth))
            for s in ds.samples
            if s.image is not None
        ]
    if path.is_file():
        return [(path.name, path, None)]
    files = sorted(
        p
        for p in path.rglob("*")
        if p.is_file() and p.suffix.lower() in IMAGE_EXTS and not p.name.startswith(".")
    )
    if not files:
        raise DataError(f"no images ({', '.join(IMAGE_EXTS)}) and no dataset found", path)
    return [(p.relative_to(path).as_posix(), p, None) for p in files]
