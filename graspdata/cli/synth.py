"""``graspdata synth``: a synthetic dataset with known grasps, written in any format."""

from __future__ import annotations

import shutil
import tempfile
from collections import Counter
from pathlib import Path

import click

from .. import converters
from ..converters.base import WriteOptions
from ..errors import UsageError
from ..limits import MAX_IMAGE_SIDE, check_image_size
from ..outputs import safe_join, staged_dir
from .common import echo_json, handle_errors, json_option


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


def _why(skips) -> dict[str, int]:
    """Grasps a writer left out, by reason."""
    out: Counter[str] = Counter()
    for sk in skips:
        out[sk.reason] += sk.count
    return dict(out)


_KEEPS_DEPTH = ("cornell", "jacquard")  # formats whose layout has depth and mask files


def _place_extras(ds, stage: Path, fmt: str) -> str:
    """Depth and mask files for a format with no place for them: OUT/depth/, OUT/masks/."""
    for s in ds.samples:
        for src, sub in ((s.depth, "depth"), (s.mask, "masks")):
            if src is not None:
                dst = safe_join(stage, f"{sub}/{Path(src).name}")
                dst.parent.mkdir(exist_ok=True)
                shutil.copyfile(src, dst)
    return f"the {fmt} format has no depth or mask files: they are in depth/ and masks/"


@click.command()
@click.argument("out", type=click.Path(path_type=Path))
@click.option(
    "--n", "n", type=click.IntRange(1), default=10, show_default=True, help="Number of scenes."
)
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
@click.option("-q", "--quiet", is_flag=True, help="No progress on stderr.")
@json_option
@handle_errors
def synth(
    out: Path,
    n: int,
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
    quiet: bool,
    as_json: bool,
) -> None:
    """Write N synthetic scenes with known grasps into OUT, in format FORMAT.

    Scenes hold bars, boxes, discs and L-shapes on textured backgrounds; every positive grasp
    opens across the object's narrow axis, a little wider than the object (both jaws off the
    object); --negatives adds invalid ones (opening along the long axis, or too narrow).
    Scene i depends only on (SEED, i). Sample ids are pcd0000, pcd0001, ...
    """
    from ..synth import synth_dataset

    wh = parse_size(size)
    rng_objects = _parse_range(objects)
    shape_list = tuple(s.strip() for s in shapes.split(",") if s.strip())
    step = max(1, n // 10)

    def progress(i: int) -> None:
        if not quiet and ((i + 1) % step == 0 or i + 1 == n):
            click.echo(f"synth: {i + 1}/{n} scenes", err=True)

    out.parent.mkdir(parents=True, exist_ok=True)
    with staged_dir(out, overwrite) as stage:
        tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.images-"))
        try:
            # Named like OUT, so formats that record the image folder (XML <folder>) record
            # OUT's name, not a temporary one: the bytes depend on the seed only.
            ds = synth_dataset(
                tmp / out.name,
                n,
                seed,
                wh,
                negatives=negatives,
                depth=depth,
                masks=masks,
                png_level=png_level,
                progress=progress,
                objects=rng_objects,
                shapes=shape_list,
                noise=noise,
                clouds=clouds,
            )
            rep = converters.write(ds, stage, fmt, WriteOptions(images="copy"))
            if fmt not in _KEEPS_DEPTH and (depth or masks):
                rep.notes.append(_place_extras(ds, stage, fmt))
            for s in ds.samples if clouds else ():
                shutil.copyfile(tmp / out.name / f"{s.id}.txt", safe_join(stage, f"{s.id}.txt"))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    g = ds.grasps()
    summary = {
        "out": str(out),
        "format": fmt,
        "samples": len(ds),
        "grasps": len(g),
        "positives": int(g.label.sum()),
        "negatives": int((~g.label).sum()),
        "files": rep.files,
        "images": rep.images,
        "seed": seed,
        "size": list(wh),
        "notes": rep.notes,
        "grasps_written": rep.grasps,
        "not_written": sum(s.count for s in rep.skips),
        "not_written_why": _why(rep.skips),
    }
    if as_json:
        echo_json(summary)
        return
    click.echo(
        f"wrote {summary['samples']} scenes, {summary['positives']} positive and "
        f"{summary['negatives']} negative grasps, as {fmt} into {out}"
    )
    for why, count in summary["not_written_why"].items():
        click.echo(f"note: {count} grasp(s) not written by the {fmt} writer: {why}", err=True)
    for note in rep.notes:
        click.echo(f"note: {note}", err=True)
