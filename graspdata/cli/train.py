"""``graspdata train`` and ``graspdata predict``: the reference G-RCenterNet (docs/train.md).

torch is imported inside the command bodies only, so ``graspdata --help`` stays fast.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path

import click

from .. import converters
from ..errors import DataError, UsageError
from ..limits import MAX_INPUT_SIZE
from ..train import choices
from .common import echo_json, handle_errors, json_option, read_options

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_FORMATS = click.Choice(list(converters.FORMATS))


def _read(path: Path, fmt: str | None, what: str, read_opts: converters.ReadOptions):
    ds = converters.read(path, fmt, read_opts)
    if not ds.samples:
        raise DataError(f"no samples found in the {what} data", path)
    msg = f"{what}: {len(ds)} samples, {ds.n_grasps} grasps ({ds.format})"
    if ds.skips:
        msg += f"; {ds.n_skipped} records skipped, e.g. {ds.skips[0]}"
    if os.environ.get("RANK", "0") == "0":  # under torchrun, say it once
        click.echo(msg, err=True)
    return ds


@click.command()
@click.argument("data", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--out",
    "out",
    type=click.Path(path_type=Path),
    required=True,
    help="Run folder: config.json, last.pt, best.pt, log.csv, log.json.",
)
@click.option("--from", "fmt", type=_FORMATS, help="Format of DATA (default: detected).")
@click.option(
    "--preset",
    type=click.Choice(choices.PRESETS),
    default="paper",
    show_default=True,
    help="paper: the published protocol; smoke: tiny and CPU-quick; synthetic: the "
    "benchmark's. Every option below overrides it.",
)
@click.option("--backbone", type=click.Choice(choices.BACKBONES), help="Feature extractor.")
@click.option(
    "--attention",
    type=click.Choice(choices.ATTENTIONS),
    help="none, cbam (CBAM) or eca-cbam (the paper's improved CBAM), after the stem "
    "and after the last stage.",
)
@click.option(
    "--decoder",
    type=click.Choice(choices.DECODERS),
    help="Feature module of the 3 upsampling stages: conv (CenterNet) or gsconv.",
)
@click.option(
    "--angle-encoding",
    type=click.Choice(choices.ANGLE_ENCODINGS),
    help="theta: regress θ directly (the paper); sincos: (cos 2θ, sin 2θ), continuous.",
)
@click.option(
    "--channels",
    type=click.Choice(list(choices.CHANNELS)),
    help="Network input: rgb (default), depth or rgbd (RGB then depth), from each sample's "
    "depth file; recorded in the checkpoint for predict.",
)
@click.option(
    "--backbone-weights",
    type=click.Path(exists=True, dir_okay=False),
    help="A local torchvision ImageNet state dict for the backbone (strict keys).",
)
@click.option(
    "--init",
    type=click.Path(exists=True, dir_okay=False),
    help="Start from all the weights (heads too) of a graspdata checkpoint of the same "
    "architecture; a new run, unlike --resume.",
)
@click.option(
    "--input-size",
    type=int,
    help=f"Network input side (multiple of 32, at most {MAX_INPUT_SIZE}); images are "
    "letterboxed to it.",
)
@click.option("--batch", "batch_size", type=click.IntRange(1), help="Global batch size.")
@click.option("--epochs", type=click.IntRange(1), help="Epochs.")
@click.option("--lr", type=click.FloatRange(min=0, min_open=True), help="Adam learning rate.")
@click.option("--weight-decay", type=click.FloatRange(min=0), help="Adam weight decay.")
@click.option(
    "--schedule",
    type=click.Choice(["constant", "cosine"]),
    help="Learning-rate schedule over the epochs.",
)
@click.option("--mu-off", type=click.FloatRange(min=0), help="Weight of the offset L1 (1).")
@click.option("--mu-size", type=click.FloatRange(min=0), help="Weight of the size L1 (0.1).")
@click.option("--mu-angle", type=click.FloatRange(min=0), help="Weight of the angle L1 (1).")
@click.option(
    "--augment/--no-augment",
    default=None,
    help="On-the-fly augmentation with graspdata.augment (default on).",
)
@click.option(
    "--pipeline",
    "augment_pipeline",
    type=click.Path(exists=True, dir_okay=False),
    help="albumentations JSON pipeline instead of the paper's default.",
)
@click.option(
    "--split",
    type=click.Choice(choices.SPLITS),
    default="image",
    show_default=True,
    help="k-fold split of DATA into train / validation (ignored with --val).",
)
@click.option("--folds", type=click.IntRange(2), default=5, show_default=True, help="k.")
@click.option(
    "--fold",
    type=click.IntRange(0),
    default=0,
    show_default=True,
    help="Which fold (0-based) validates.",
)
@click.option(
    "--objects",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="CSV with columns sample,object for --split object.",
)
@click.option(
    "--object-regex",
    default=r"^\d+_(.+)$",
    show_default=True,
    help="For --split object without --objects: group 1 of this on the sample id is "
    "the object (default: Jacquard's <scene>_<object>).",
)
@click.option(
    "--val",
    "val_data",
    type=click.Path(exists=True, path_type=Path),
    help="A separate validation dataset (then all of DATA trains).",
)
@click.option("--val-from", type=_FORMATS, help="Format of --val (default: detected).")
@click.option("--val-every", type=click.IntRange(1), help="Validate every N epochs (1).")
@click.option(
    "--iou-mode",
    type=click.Choice(["exact", "raster"]),
    help="IoU of the validation metric (see graspdata score).",
)
@click.option("--seed", type=int, help="Seed for init, shuffling, splits and augmentation (0).")
@click.option(
    "--cache/--no-cache",
    default=None,
    help="Decode and letterbox all images once, up front, and keep them in memory "
    "(default on; off for data sets larger than memory: then decoded every epoch).",
)
@click.option("--workers", type=click.IntRange(0), help="DataLoader worker processes (0).")
@click.option(
    "--threads",
    type=click.IntRange(1),
    help="torch CPU threads (default: torch's; under torchrun on CPU: cores / processes).",
)
@click.option(
    "--time-limit",
    "time_limit_min",
    type=click.FloatRange(min=0, min_open=True),
    help="Stop after this many minutes (evaluates and saves first).",
)
@click.option("--amp/--no-amp", default=None, help="Mixed precision on CUDA (default on).")
@click.option(
    "--channels-last/--no-channels-last",
    default=None,
    help="channels-last memory format on CUDA (default on).",
)
@click.option("--resume", is_flag=True, help="Continue the run in --out from its last.pt.")
@click.option("--overwrite", is_flag=True, help="Replace the run files in a non-empty --out.")
@read_options
@json_option
@handle_errors
def train(
    data: Path,
    out: Path,
    fmt,
    preset,
    split,
    folds,
    fold,
    objects,
    object_regex,
    val_data,
    val_from,
    resume,
    overwrite,
    as_json,
    read_opts,
    **options,
) -> None:
    """Train G-RCenterNet on DATA (any format graspdata reads) into the run folder --out.

    Prints one line per epoch (loss, validation accuracy by the rectangle metric) to stderr.
    Under `torchrun --nproc_per_node N` it trains with DistributedDataParallel (gloo on CPU,
    nccl on CUDA); only rank 0 writes.
    """
    from ..train.loop import prepare_out
    from ..train.loop import train as run
    from ..train.presets import preset as make_preset
    from ..train.splits import kfold, object_ids

    try:
        cfg = make_preset(preset, **options)
    except TypeError as e:
        raise UsageError(str(e)) from None
    ds = _read(data, fmt, "training", read_opts)
    if val_data is not None:
        train_s, val_s = ds.samples, _read(val_data, val_from, "validation", read_opts).samples
    else:
        objs = object_ids(ds.samples, objects, object_regex) if split == "object" else None
        tr, va = kfold(ds.samples, split, folds, fold, cfg.seed, objs)
        train_s, val_s = [ds.samples[i] for i in tr], [ds.samples[i] for i in va]
    prepare_out(out, resume, overwrite)
    summary = run(train_s, val_s, cfg, out, resume=resume)
    if as_json:
        echo_json(summary)


@click.command()
@click.argument("checkpoint", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("inputs", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--out",
    "out",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="Predictions JSON to write (the file `graspdata score` reads).",
)
@click.option(
    "--from",
    "fmt",
    type=click.Choice([*converters.FORMATS, "images"]),
    help="INPUTS is a dataset of this format, or 'images' (a folder of images or one "
    "image). Default: a dataset when a format is detected, else images.",
)
@click.option(
    "--top-k",
    type=click.IntRange(1),
    default=10,
    show_default=True,
    help="Grasps kept per image (peaks, best first).",
)
@click.option(
    "--threshold",
    type=click.FloatRange(0, 1),
    default=0.0,
    show_default=True,
    help="Minimum heatmap score of a kept grasp.",
)
@click.option(
    "--batch", type=click.IntRange(1), default=8, show_default=True, help="Images per forward pass."
)
@click.option("--threads", type=click.IntRange(1), help="torch CPU threads.")
@click.option(
    "--intrinsics",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Camera intrinsics JSON (fx, fy, cx, cy, depth_scale): add a gripper pose to every "
    "grasp from the samples' depth images (docs/train.md).",
)
@click.option(
    "--extrinsics",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="JSON with a 4×4 camera_to_base transform: poses in the robot's base frame.",
)
@click.option("--overwrite", is_flag=True, help="Replace an existing --out file.")
@read_options
@json_option
@handle_errors
def predict(
    checkpoint: Path,
    inputs: Path,
    out: Path,
    fmt,
    top_k,
    threshold,
    batch,
    threads,
    intrinsics,
    extrinsics,
    overwrite,
    as_json,
    read_opts,
) -> None:
    """Predict grasps for INPUTS (a dataset or images) with a trained CHECKPOINT.

    Writes {"predictions": [{"image": ID, "grasps": [{"x", "y", "w", "h", "theta",
    "score"}]}]} in original image pixels, θ in radians (clockwise on screen, [0, π)). ID is
    the sample id for a dataset, the image path relative to INPUTS for images. With
    --intrinsics every grasp also gets a "pose" (null where its rectangle has no valid depth).
    """
    if out.exists() and not overwrite:
        raise UsageError(f"output {out} exists (use --overwrite to replace it)")
    if extrinsics is not None and intrinsics is None:
        raise UsageError("--extrinsics needs --intrinsics")
    items = _inputs(inputs, fmt, read_opts)
    K = T = None
    if intrinsics is not None:
        from ..pose import read_extrinsics, read_intrinsics

        K = read_intrinsics(intrinsics)
        T = read_extrinsics(extrinsics) if extrinsics is not None else None
        _need_depth(items, inputs, "gripper poses need")
    import torch

    from ..outputs import atomic_write_text
    from ..train.predict import (
        image_batches,
        load_checkpoint,
        model_from_checkpoint,
        predict_batches,
    )

    if threads:
        torch.set_num_threads(threads)
    device = "cuda" if torch.cuda.is_available() else "cpu"
    ckpt = load_checkpoint(checkpoint)
    model = model_from_checkpoint(ckpt, checkpoint, device)
    channels = model.config.channels
    if channels != "rgb":
        _need_depth(items, inputs, f"this checkpoint's {channels} input needs")

    def progress(n: int) -> None:
        click.echo(f"  {n}/{len(items)} images", err=True)

    preds = predict_batches(
        model,
        image_batches(items, int(ckpt["input_size"]), batch, progress, channels),
        k=top_k,
        threshold=threshold,
        device=device,
    )
    entries, missing = [], Counter()
    depth_of = {sid: d for sid, _, d in items}
    for sid, g in preds.items():
        rows = [
            {
                "x": float(g.x[i]),
                "y": float(g.y[i]),
                "w": float(g.w[i]),
                "h": float(g.h[i]),
                "theta": float(g.theta[i]),
                "score": float(g.score[i]),
            }
            for i in range(len(g))
        ]
        if K is not None:
            from ..pose import sample_poses

            poses = sample_poses(g, depth_of[sid], K, T)
            for i, row in enumerate(rows):
                row["pose"] = poses.to_json(i)
            missing.update(r for r in poses.reason if r)
        entries.append({"image": sid, "grasps": rows})
    doc: dict = {"predictions": entries}
    if K is not None:
        frame = "base" if T is not None else "camera"
        doc["meta"] = {"pose": {"frame": frame, "without_pose": dict(missing)}}
    atomic_write_text(out, json.dumps(doc, indent=1) + "\n")
    n = sum(len(e["grasps"]) for e in entries)
    msg = f"wrote {n} grasps for {len(preds)} images to {out}"
    if K is not None:
        msg += f"; {n - missing.total()} with a pose ({frame} frame)"
        msg += "".join(f"; {c} without: {r}" for r, c in sorted(missing.items()))
    click.echo(msg, err=True)
    if as_json:
        res = {"images": len(preds), "grasps": n, "out": str(out)}
        if K is not None:
            res["without_pose"] = dict(missing)
        echo_json(res)


def _need_depth(items: list[tuple[str, Path, Path | None]], inputs: Path, what: str) -> None:
    """DataError naming the first sample without a depth file."""
    lost = [sid for sid, _, d in items if d is None]
    if lost:
        raise DataError(
            f"{what} depth images: sample {lost[0]!r} has no depth file "
            f"({len(lost)} of {len(items)} have none; bare images never have one)",
            inputs,
        )


def _inputs(path: Path, fmt: str | None, read_opts) -> list[tuple[str, Path, Path | None]]:
    """(id, image path, depth path or None): a dataset's samples, or image files."""
    if fmt is None:
        if path.is_file() and path.suffix.lower() in IMAGE_SUFFIXES:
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
        return [(s.id, Path(s.image), s.depth and Path(s.depth)) for s in ds.samples]
    if path.is_file():
        return [(path.name, path, None)]
    files = sorted(
        p
        for p in path.rglob("*")
        if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith(".")
    )
    if not files:
        raise DataError(f"no images ({', '.join(IMAGE_SUFFIXES)}) and no dataset found", path)
    return [(p.relative_to(path).as_posix(), p, None) for p in files]
