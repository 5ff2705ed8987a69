"""``graspdata predict``: grasps from a trained checkpoint (docs/train.md).

torch is imported inside the job only, so ``graspdata --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path

import click

from .. import converters
from ..errors import UsageError
from ..predictions import dumps
from .common import echo_json, handle_errors, json_option, progress_of, read_options


@click.command()
@click.argument("checkpoint", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("inputs", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--out",
    "out",
    type=click.Path(dir_okay=False, allow_dash=True, path_type=Path),
    required=True,
    help="Predictions JSON to write (the file `graspdata score` reads); - for stdout.",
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
    from ..jobs.predict import PredictOptions
    from ..jobs.predict import predict as run

    to_stdout = str(out) == "-"
    if to_stdout and as_json:
        raise UsageError("--out - and --json both print to stdout: give one")
    opts = PredictOptions(
        checkpoint=checkpoint,
        inputs=inputs,
        out=None if to_stdout else out,
        fmt=fmt,
        read=read_opts,
        top_k=top_k,
        threshold=threshold,
        batch=batch,
        threads=threads,
        intrinsics=intrinsics,
        extrinsics=extrinsics,
        overwrite=overwrite,
    )
    with progress_of("predicting") as bar:
        rep = run(opts, bar)
    if to_stdout:
        click.echo(dumps(rep.document), nl=False)
    where = "stdout" if to_stdout else out
    msg = f"wrote {rep.grasps} grasps for {rep.images} images to {where}"
    if rep.without_pose is not None:
        missing = rep.without_pose
        msg += f"; {rep.grasps - sum(missing.values())} with a pose ({rep.frame} frame)"
        msg += "".join(f"; {c} without: {r}" for r, c in sorted(missing.items()))
    click.echo(msg, err=True)
    if as_json:
        echo_json(rep.to_dict())
