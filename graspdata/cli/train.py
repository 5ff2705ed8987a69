"""``graspdata train``: the reference G-RCenterNet (docs/train.md).

torch is imported inside the command bodies only, so ``graspdata --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path

import click

from .. import converters
from ..errors import UsageError
from ..limits import MAX_INPUT_SIZE
from ..train import choices
from .common import (
    echo_json,
    handle_errors,
    json_option,
    parse_crop,
    progress_of,
    read_options,
    verbosity,
)

_FORMATS = click.Choice(list(converters.FORMATS))


def _crop(value: str | None) -> tuple[int, int] | None:
    try:
        return parse_crop(value)
    except UsageError as e:
        raise click.BadParameter(str(e).removeprefix("--crop: ")) from None


@click.command()
@click.argument("data", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--out",
    "out",
    type=click.Path(path_type=Path),
    required=True,
    help="Run folder: config.json, last.pt, best.pt, log.csv, log.json, curves.png.",
)
@click.option("--from", "fmt", type=_FORMATS, help="Format of DATA (default: detected).")
@click.option(
    "--preset",
    type=click.Choice(choices.PRESETS),
    default="paper",
    show_default=True,
    help="paper: the published protocol; cornell: real Cornell-like data on a small budget "
    "(ResNet18, a 320x320 centre crop at 256 px, warm-up and cosine over the budget, quarter "
    "turns, gaussian regression); smoke: tiny and CPU-quick; synthetic: the benchmark's. "
    "Every option below overrides it.",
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
@click.option(
    "--crop",
    callback=lambda ctx, param, v: _crop(v),
    help="Letterbox the centred WIDTHxHEIGHT (or SIDE) region of each image in place of the "
    "whole image, in training and predict alike (recorded in the checkpoint): objects centred "
    "in a wide frame, as in Cornell, get more of the network's pixels.",
)
@click.option("--batch", "batch_size", type=click.IntRange(1), help="Global batch size.")
@click.option("--epochs", type=click.IntRange(1), help="Epochs.")
@click.option("--lr", type=click.FloatRange(min=0, min_open=True), help="Adam learning rate.")
@click.option("--weight-decay", type=click.FloatRange(min=0), help="Adam weight decay.")
@click.option(
    "--schedule",
    type=click.Choice(["constant", "cosine"]),
    help="Learning-rate schedule: constant, or cosine to 1 % of --lr over the run's budget "
    "(the epochs' steps, or --time-limit when that ends the run sooner).",
)
@click.option(
    "--warmup-steps",
    type=click.IntRange(0),
    help="Linear learning-rate warm-up over the first N steps (0).",
)
@click.option(
    "--curriculum",
    type=click.FloatRange(0, 1),
    help="Fraction of the budget trained with quarter turns and flips in place of the default "
    "pipeline's free rotation (0: never; 1: throughout).",
)
@click.option(
    "--bn-batches",
    type=click.IntRange(0),
    help="Training batches over which BatchNorm statistics are re-estimated before each "
    "validation and checkpoint (16; 0: off, the running averages as trained).",
)
@click.option(
    "--regression",
    type=click.Choice(["centre", "gaussian"]),
    help="Where size and angle are regressed: at each grasp's centre cell (centre: CenterNet, "
    "the paper) or over its Gaussian, weighted (gaussian: TTFNet's, more cells to learn from).",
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
    "--val-every-steps",
    type=click.IntRange(1),
    help="Also validate (and save) every N optimizer steps, mid-epoch too.",
)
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
@click.option(
    "--time-clock",
    type=click.Choice(["wall", "cpu"]),
    help="What --time-limit counts: wall time (default) or this process's CPU time (for "
    "budgets that a shared machine's load does not change).",
)
@click.option("--amp/--no-amp", default=None, help="Mixed precision on CUDA (default on).")
@click.option(
    "--channels-last/--no-channels-last",
    default=None,
    help="channels-last memory format, on CUDA and CPU (default on).",
)
@click.option(
    "--pictures",
    type=click.IntRange(0),
    help="Validation images drawn with their predictions at each validation, into "
    "--out/val_images/ (4; 0: none).",
)
@click.option(
    "--tensorboard/--no-tensorboard",
    default=None,
    help="Also write the log's scalars to --out/tensorboard/ (needs the tensorboard extra).",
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

    Prints one line per epoch (loss, validation accuracy by the rectangle metric) to stderr,
    with a progress bar through each epoch on a terminal, and at the end the run folder and
    its best checkpoint.
    Under `torchrun --nproc_per_node N` it trains with DistributedDataParallel (gloo on CPU,
    nccl on CUDA); only rank 0 writes.
    """
    from ..jobs.train import TrainOptions
    from ..jobs.train import train as run

    opts = TrainOptions(
        data=data,
        out=out,
        fmt=fmt,
        preset=preset,
        config=options,
        split=split,
        folds=folds,
        fold=fold,
        objects=objects,
        object_regex=object_regex,
        val_data=val_data,
        val_from=val_from,
        resume=resume,
        overwrite=overwrite,
        read=read_opts,
    )
    with progress_of("training", transient=True) as bar:
        rep = run(
            opts, notify=lambda line: bar.echo(line) if verbosity() >= 0 else None, progress=bar
        )
    if as_json:
        echo_json(rep.to_dict())
        return
    s = rep.to_dict()
    best = (
        ""
        if s.get("best_acc") is None
        else f" (val acc {100 * s['best_acc']:.1f}% at epoch {s['best_epoch']})"
    )
    click.echo(f"run folder {out}: best checkpoint {out / 'best.pt'}{best}, last {out / 'last.pt'}")
