"""``graspdata augment``: augmented copies of a dataset, images and grasps together."""

from __future__ import annotations

from pathlib import Path

import click

from .. import converters
from ..errors import UsageError
from ..limits import MAX_IMAGE_SIDE
from .common import (
    echo_json,
    handle_errors,
    jobs_option,
    json_option,
    loss_line,
    parse_crop,
    printable,
    progress_of,
    read_options,
    say,
    skip_lines,
    verbosity,
)

_FORMATS = click.Choice(list(converters.FORMATS))
_DEFAULT_ONLY = (
    "crop",
    "rotate",
    "translate",
    "scale",
    "blur_p",
    "blur_sigma",
    "sharpen_alpha",
    "flip",
)


@click.command()
@click.argument("src", type=click.Path(exists=True, path_type=Path))
@click.argument("dst", type=click.Path(path_type=Path))
@click.option(
    "--copies",
    "-n",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Augmented copies of every sample (written as <id>_aug0 … <id>_aug<N-1>).",
)
@click.option(
    "--seed",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Run seed; the same seed gives byte-identical output whatever -j.",
)
@click.option("--from", "src_fmt", type=_FORMATS, help="Format of SRC (default: detected).")
@click.option("--to", "dst_fmt", type=_FORMATS, help="Format to write (default: SRC's format).")
@click.option(
    "--pipeline",
    "pipeline_file",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="albumentations JSON pipeline (A.to_dict / A.save) instead "
    "of the default; steps that break grasp geometry are refused.",
)
@click.option(
    "--crop",
    help="Default pipeline: centre crop WIDTHxHEIGHT or SIDE, each side at most "
    f"{MAX_IMAGE_SIDE} [default: the centred square of the shorter side].",
)
@click.option(
    "--rotate",
    type=click.FloatRange(0, 180),
    help="Default pipeline: rotation range ±DEG [default: 180].",
)
@click.option(
    "--translate",
    type=click.FloatRange(0, 1, max_open=True),
    help="Default pipeline: translation range ± this fraction of each side [default: 0.1].",
)
@click.option(
    "--scale",
    type=(float, float),
    help="Default pipeline: uniform scale range MIN MAX [default: 0.9 1.1].",
)
@click.option(
    "--blur-p",
    type=click.FloatRange(0, 1),
    help="Default pipeline: probability of blur-or-sharpen [default: 0.5].",
)
@click.option(
    "--blur-sigma",
    type=(float, float),
    help="Default pipeline: Gaussian blur σ range MIN MAX in pixels [default: 0.5 1.5].",
)
@click.option(
    "--sharpen-alpha",
    type=(float, float),
    help="Default pipeline: sharpen strength range MIN MAX in [0, 1] [default: 0.2 0.5].",
)
@click.option(
    "--flip",
    type=click.FloatRange(0, 1),
    help="Default pipeline: probability of a horizontal flip [default: 0, as in the paper].",
)
@click.option(
    "--image-format",
    type=click.Choice(["png", "jpg", "webp"]),
    help="Encode the new images as this [default: each source image's own]. png and webp "
    "are lossless; jpg, and webp with --quality, are lossy. Depth and masks keep theirs.",
)
@click.option(
    "--png-level",
    type=click.IntRange(0, 9),
    help="PNG compression: 1-3 ISA-L's fast deflate, 4-9 zlib's (smaller, slower), 0 stores "
    "(largest) [default: 1].",
)
@click.option(
    "--quality",
    type=click.IntRange(1, 100),
    help="JPEG quality [default: 95]; WebP: lossy at this quality [default: lossless].",
)
@click.option(
    "--preview",
    type=click.IntRange(min=1),
    metavar="N",
    help="Write no dataset: DST is one PNG, the first N samples before and after (copy 0, as "
    "this command writes it) with their grasps drawn.",
)
@click.option("--overwrite", is_flag=True, help="Replace a non-empty DST.")
@read_options
@jobs_option
@json_option
@handle_errors
def augment(
    src: Path,
    dst: Path,
    copies: int,
    seed: int,
    src_fmt: str | None,
    dst_fmt: str | None,
    pipeline_file: Path | None,
    preview: int | None,
    image_format: str | None,
    png_level: int | None,
    quality: int | None,
    overwrite: bool,
    jobs: int,
    as_json: bool,
    read_opts: converters.ReadOptions,
    **default_opts,
) -> None:
    """Write COPIES augmented copies of every sample of SRC into DST.

    Images, depth and object masks move with the grasps: grasp corners are carried as
    keypoints and the grasps rebuilt from them; depth and masks take the geometric steps only,
    nearest-neighbour, never blurred. Grasps whose centre leaves the image are dropped and
    counted. The default pipeline is the paper's: centre crop, rotation, translation, uniform
    scaling, then blur or sharpen. DST appears whole or not at all.
    """
    from ..augment.pipeline import DefaultPipeline, Pipeline, load_pipeline
    from ..augment.sample import Encoding
    from ..jobs.augment import AugmentOptions, start_workers_early
    from ..jobs.augment import augment as run

    if preview is None:  # the workers' fork server imports while this process reads SRC
        start_workers_early(jobs)

    given = {k: v for k, v in default_opts.items() if k in _DEFAULT_ONLY and v is not None}
    if pipeline_file is not None:
        if given:
            names = ", ".join("--" + k.replace("_", "-") for k in given)
            raise UsageError(f"{names}: options of the default pipeline, not of --pipeline")
        pipeline: Pipeline = load_pipeline(pipeline_file)
    else:
        if "crop" in given:
            given["crop"] = parse_crop(given["crop"])
        pipeline = DefaultPipeline(**given)
    if preview is not None:
        _preview(src, dst, pipeline, preview, seed, src_fmt, read_opts, overwrite, as_json)
        return
    opts = AugmentOptions(
        src=src,
        dst=dst,
        pipeline=pipeline,
        copies=copies,
        seed=seed,
        src_fmt=src_fmt,
        dst_fmt=dst_fmt,
        read=read_opts,
        jobs=jobs,
        overwrite=overwrite,
        encoding=Encoding(image_format and f".{image_format}", png_level, quality),
    )
    with progress_of("augmenting") as bar:
        rep = run(opts, bar)
    if as_json:
        echo_json(rep.to_dict())
        return
    click.echo(
        printable(
            f"{rep.samples_in} samples × {rep.copies} cop{'y' if rep.copies == 1 else 'ies'} → "
            f"{rep.samples_out} samples "
            f"({rep.to_format}) in {dst}: {rep.grasps_out} grasps, {rep.dropped} dropped "
            "(centre left the image)"
        )
    )
    if rep.samples_out:
        say(
            f"{rep.image_bytes / rep.samples_out / 1024:.0f} KiB per image; "
            f"{rep.samples_out / rep.seconds['total']:.0f} samples/s"
        )
    if rep.read_skipped:
        say(f"{rep.read_skipped} records skipped while reading {src}")
    if rep.write_skipped:
        say(f"{rep.write_skipped} grasps the {rep.to_format} format cannot store:")
        if verbosity() >= 0:
            click.echo("\n".join(skip_lines(rep.skips)), err=True)
        else:  # -q: still one line
            total = rep.grasps_out + rep.write_skipped
            click.echo(loss_line(total, rep.write_skipped, rep.skips), err=True)
    for note in rep.notes:
        say(f"note: {note}")


def _preview(src, dst, pipeline, n, seed, src_fmt, read_opts, overwrite, as_json) -> None:
    from ..jobs.augment_preview import PreviewOptions, preview

    rep = preview(
        PreviewOptions(src, dst, pipeline, n, seed, src_fmt, read_opts, overwrite=overwrite)
    )
    if as_json:
        echo_json(rep.to_dict())
        return
    click.echo(
        printable(
            f"wrote {dst}: {len(rep.samples)} samples before and after, {rep.grasps_before} → "
            f"{rep.grasps_after} grasps ({rep.dropped} dropped: centre left the image)"
        )
    )
