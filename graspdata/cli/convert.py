"""``graspdata convert`` and ``graspdata detect``."""

from __future__ import annotations

from pathlib import Path

import click

from .. import converters
from ..errors import UsageError
from .common import (
    echo_json,
    handle_errors,
    jobs_option,
    json_option,
    loss_line,
    outside_hint,
    printable,
    progress_of,
    read_options,
    say,
    skip_lines,
    strict_option,
    verbosity,
)

_FORMATS = click.Choice(list(converters.FORMATS))
#: The flag of each writing option (jobs.convert.WRITE_OPTION_FORMATS).
_WRITE_FLAGS = {
    "cornell_style": "--cornell-style",
    "naming": "--naming",
    "angle_unit": "--out-angle-unit",
    "opening_edge": "--out-opening-edge",
    "classes": "--classes",
    "negative_class": "--negative-class",
    "split_fraction": "--split-fraction",
    "split_seed": "--seed",
    "split_csv": "--splits",
}


@click.command()
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@json_option
@handle_errors
def detect(path: Path, as_json: bool) -> None:
    """Print the format of the dataset at PATH (a folder or one annotation file).

    An unknown or ambiguous folder is an error (exit 2) that names the candidates.
    """
    fmt = converters.detect(path)
    if as_json:
        echo_json({"path": str(path), "format": fmt})
    else:
        click.echo(fmt)


@click.command()
@click.argument("src", type=click.Path(exists=True, path_type=Path))
@click.argument("dst", type=click.Path(path_type=Path))
@click.option("--from", "src_fmt", type=_FORMATS, help="Format of SRC (default: detected).")
@click.option("--to", "dst_fmt", type=_FORMATS, required=True, help="Format to write.")
@click.option(
    "--images",
    type=click.Choice(["copy", "link", "none"]),
    default="copy",
    show_default=True,
    help="Copy images (and depth/mask) into DST, symlink them, or write annotations only.",
)
@click.option(
    "--cornell-style",
    type=click.Choice(["plain", "original"]),
    default="plain",
    show_default=True,
    help="Cornell output: plain (LF) or original (CRLF, trailing space on lines 1-3).",
)
@click.option(
    "--naming",
    type=click.Choice(["keep", "cornell"]),
    default="keep",
    show_default=True,
    help="Cornell output: keep sample ids, or renumber pcd0000... in DST/01/ with mapping.csv "
    "so GG-CNN / GR-ConvNet loaders read DST unchanged.",
)
@click.option(
    "--out-angle-unit",
    type=click.Choice(["rad", "deg"]),
    default="rad",
    show_default=True,
    help="Unit of the XML <angle> values written.",
)
@click.option(
    "--out-opening-edge",
    type=click.Choice(["w", "h"]),
    default="w",
    show_default=True,
    help="XML edge to write the gripper opening along.",
)
@click.option(
    "--classes",
    help="YOLO-OBB output: class names in id order, comma-separated (default: the grasp "
    "names, sorted; unnamed grasps are 'grasp').",
)
@click.option(
    "--negative-class",
    metavar="NAME",
    help="YOLO-OBB / DOTA output: write negative grasps as class NAME (default: left out).",
)
@click.option(
    "--split-fraction",
    type=click.FloatRange(0, 1),
    help="YOLO-OBB output: put this share of the samples in the val split (see --seed).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of --split-fraction.")
@click.option(
    "--splits",
    "split_csv",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="YOLO-OBB output: CSV with columns sample,split (wins over --split-fraction).",
)
@read_options
@strict_option
@click.option("--overwrite", is_flag=True, help="Replace a non-empty DST.")
@jobs_option
@json_option
@handle_errors
def convert(
    src: Path,
    dst: Path,
    src_fmt: str | None,
    dst_fmt: str,
    images: str,
    cornell_style: str,
    naming: str,
    out_angle_unit: str,
    out_opening_edge: str,
    classes: str | None,
    negative_class: str | None,
    split_fraction: float | None,
    seed: int,
    split_csv: Path | None,
    read_opts: converters.ReadOptions,
    strict: bool,
    overwrite: bool,
    jobs: int,
    as_json: bool,
) -> None:
    """Convert the dataset at SRC into format --to in the folder DST.

    Reads every annotation file under SRC (recursively), reports every record it had to skip
    and why, and writes DST atomically: on any error DST is left as it was. SRC is never
    modified. Exit 0 on success, 1 on data errors (or any skip with --strict), 2 on usage
    errors.

    Example: graspdata convert labels/ cornell_out/ --to cornell --naming cornell
    """
    from ..jobs.convert import (
        ConvertOptions,
        StrictFailure,
        convert,
        unused_message,
        unused_options,
    )

    wopts = converters.WriteOptions(
        images=images,
        cornell_style=cornell_style,
        naming=naming,
        angle_unit=out_angle_unit,
        opening_edge=out_opening_edge,
        classes=None if classes is None else tuple(c.strip() for c in classes.split(",")),
        negative_class=negative_class,
        split_fraction=split_fraction,
        split_seed=seed,
        split_csv=split_csv,
    )
    unused = unused_options(dst_fmt, wopts)
    if unused:
        raise UsageError(unused_message(dst_fmt, {n: _WRITE_FLAGS[n] for n in unused}))
    opts = ConvertOptions(
        src=src,
        dst=dst,
        dst_fmt=dst_fmt,
        src_fmt=src_fmt,
        read=read_opts,
        write=wopts,
        strict=strict,
        overwrite=overwrite,
        jobs=jobs,
    )
    try:
        with progress_of("reading") as bar:
            rep = convert(opts, bar)
    except StrictFailure as e:
        _report(e.report, as_json)
        raise
    _report(rep, as_json)


def _report(rep, as_json: bool) -> None:
    out = rep.to_dict()
    if as_json:
        echo_json(out)
        return
    result = printable(f"wrote {rep.dst}" if rep.written else "nothing written")
    lost = loss_line(rep.grasps_written + rep.skipped, rep.skipped, rep.skips)
    if verbosity() < 0:  # the result, and one warning line when grasps were left out
        if rep.written:
            if lost:
                click.echo(lost, err=True)
            click.echo(result)
        return
    click.echo(
        printable(
            f"graspdata convert: {rep.src} ({rep.from_format}) -> {rep.dst} ({rep.to_format})"
        )
    )
    for key, label in [
        ("samples", "samples"),
        ("grasps_read", "grasps read"),
        ("grasps_written", "grasps written"),
        ("skipped", "grasps skipped"),
        ("files_left_out", "files left out"),
        ("files_written", "files written"),
        ("images_written", "images written"),
    ]:
        click.echo(f"  {label:<15} {out[key]}")
    if rep.skips:
        click.echo("skipped records" + ("" if verbosity() > 0 else " (by reason; -v: each)") + ":")
        click.echo("\n".join(skip_lines(rep.skips)))
        hint = outside_hint(rep.skips)
        if hint:
            click.echo(hint)
    for note in rep.notes:
        say(f"note: {note}")
    if lost and rep.written:
        click.echo(lost, err=True)
    click.echo(result)
