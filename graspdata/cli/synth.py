"""``graspdata synth``: a synthetic dataset with known grasps, written in any format."""

from __future__ import annotations

from pathlib import Path

import click

from .. import converters
from ..errors import UsageError
from ..limits import MAX_IMAGE_SIDE, check_image_size
from .common import echo_json, handle_errors, json_option, printable, progress_of, say


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' → (640, 480); each side at most ``limits.MAX_IMAGE_SIDE``."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"size must be WIDTHxHEIGHT (e.g. 640x480), not {text!r}") from None
    if w <= 0 or h <= 0:
        raise UsageError(f"size must be positive, not {text!r}")
    return check_image_size("size", (w, h))


def _parse_range(text: str) -> tuple[int, int]:
    try:
        lo, _, hi = text.partition("-")
        lo_i, hi_i = int(lo), int(hi or lo)
    except ValueError:
        raise UsageError(f"--objects must be N or MIN-MAX (e.g. 2-4), not {text!r}") from None
    if not 1 <= lo_i <= hi_i:
        raise UsageError(f"--objects needs 1 <= MIN <= MAX, not {text!r}")
    return lo_i, hi_i


@click.command()
@click.argument("out", type=click.Path(path_type=Path))
@click.option(
    "-n",
    "--scenes",
    "n",
    type=click.IntRange(1),
    default=10,
    show_default=True,
    help="Number of scenes.",
)
@click.option("--n", "n_old", type=click.IntRange(1), hidden=True)  # the old name of -n
@click.option(
    "--seed",
    type=int,
    default=0,
    show_default=True,
    help="Random seed: the same seed gives byte-identical output.",
)
@click.option(
    "--size",
    default="640x480",
    show_default=True,
    help=f"Image size WIDTHxHEIGHT (each side at most {MAX_IMAGE_SIDE}).",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(list(converters.FORMATS)),
    default="cornell",
    show_default=True,
    help="Annotation format to write (through the converters).",
)
@click.option("--negatives", is_flag=True, help="Add invalid (negative) grasps too.")
@click.option(
    "--depth",
    is_flag=True,
    help="Write a float32 depth image per scene (metres; table plane + objects).",
)
@click.option("--masks", is_flag=True, help="Write an object-label mask PNG per scene.")
@click.option(
    "--clouds",
    is_flag=True,
    help="Write a Cornell-style ASCII point cloud OUT/pcdNNNN.txt per scene (millimetres).",
)
@click.option(
    "--objects",
    "objects",
    default="2-4",
    show_default=True,
    help="Objects tried per scene, N or MIN-MAX (those that do not fit are left out).",
)
@click.option(
    "--shapes",
    default="bar,box,disc,lshape",
    show_default=True,
    help="Comma-separated object shapes to draw from.",
)
@click.option(
    "--noise",
    type=click.FloatRange(0),
    default=3.0,
    show_default=True,
    help="Per-pixel image grain (standard deviation in grey levels; 0 for none).",
)
@click.option(
    "--png-level",
    type=click.IntRange(0, 9),
    default=None,
    help="PNG compression level 0-9 (default: OpenCV's, the fastest).",
)
@click.option("--overwrite", is_flag=True, help="Replace a non-empty OUT.")
@json_option
@handle_errors
def synth(
    out: Path,
    n: int,
    n_old: int | None,
    seed: int,
    size: str,
    fmt: str,
    negatives: bool,
    depth: bool,
    masks: bool,
    clouds: bool,
    objects: str,
    shapes: str,
    noise: float,
    png_level: int | None,
    overwrite: bool,
    as_json: bool,
) -> None:
    """Write N synthetic scenes with known grasps into OUT, in format FORMAT.

    Scenes hold bars, boxes, discs and L-shapes on textured backgrounds; every positive grasp
    opens across the object's narrow axis, a little wider than the object (both jaws off the
    object); --negatives adds invalid ones (opening along the long axis, or too narrow).
    Scene i depends only on (SEED, i). Sample ids are pcd0000, pcd0001, ...
    """
    from ..jobs.synth import SynthOptions
    from ..jobs.synth import synth as run

    opts = SynthOptions(
        out=out,
        n=n if n_old is None else n_old,
        seed=seed,
        size=parse_size(size),
        fmt=fmt,
        negatives=negatives,
        depth=depth,
        masks=masks,
        clouds=clouds,
        objects=_parse_range(objects),
        shapes=tuple(s.strip() for s in shapes.split(",") if s.strip()),
        noise=noise,
        png_level=png_level,
        overwrite=overwrite,
    )
    with progress_of("synth") as bar:
        rep = run(opts, bar)
    if as_json:
        echo_json(rep.to_dict())
        return
    click.echo(
        printable(
            f"wrote {rep.samples} scenes, {rep.positives} positive and "
            f"{rep.negatives} negative grasps, as {fmt} into {out}"
        )
    )
    for why, count in rep.not_written_why.items():
        say(f"note: {count} grasp(s) not written by the {fmt} writer: {why}")
    for note in rep.notes:
        say(f"note: {note}")
