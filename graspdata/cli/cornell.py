"""``graspdata cornell``: Cornell helpers; ``cornell depth`` makes depth TIFFs from point clouds."""

from __future__ import annotations

from pathlib import Path

import click

from ..limits import MAX_IMAGE_SIDE
from .common import echo_json, handle_errors, jobs_option, json_option, progress_of
from .synth import parse_size


@click.group()
def cornell() -> None:
    """Cornell grasping dataset helpers."""


@cornell.command()
@click.argument("src", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--out",
    "out",
    type=click.Path(path_type=Path),
    default=None,
    help="Write the TIFFs under this folder (same sub-folders as SRC) instead of "
    "beside each point cloud.",
)
@click.option(
    "--holes",
    type=click.Choice(["inpaint", "nan", "zero"]),
    default="inpaint",
    show_default=True,
    help="Pixels without a point: inpainted as GG-CNN does, NaN, or left 0.",
)
@click.option(
    "--size",
    default="640x480",
    show_default=True,
    help="Image size WIDTHxHEIGHT: a point's pixel is (index // WIDTH, index % WIDTH); "
    f"each side at most {MAX_IMAGE_SIDE}.",
)
@click.option(
    "--units",
    type=click.Choice(["m", "mm"]),
    default="m",
    show_default=True,
    help="Depth unit: metres (GG-CNN's: the clouds' millimetres / 1000) or mm as is.",
)
@click.option("--overwrite", is_flag=True, help="Replace existing pcdNNNNd.tiff files.")
@jobs_option
@json_option
@handle_errors
def depth(
    src: Path,
    out: Path | None,
    holes: str,
    size: str,
    units: str,
    overwrite: bool,
    jobs: int,
    as_json: bool,
) -> None:
    """Write pcdNNNNd.tiff (float32, uncompressed) from each pcdNNNN.txt point cloud in SRC.

    The value at a point's pixel is the Euclidean norm of (x, y, z), as GG-CNN's conversion
    computes it (in metres by default); pixels without a point are inpainted unless --holes
    says otherwise. A malformed point cloud is an error naming its file and line (exit 1).
    """
    from ..jobs.depth import DepthOptions
    from ..jobs.depth import depth as run

    opts = DepthOptions(
        src=src,
        out=out,
        holes=holes,
        size=parse_size(size),
        units=units,
        overwrite=overwrite,
        jobs=jobs,
    )
    with progress_of("depth") as bar:
        rep = run(opts, bar)
    if as_json:
        echo_json(rep.to_dict())
    else:
        click.echo(f"wrote {len(rep.written)} depth image(s) ({holes} holes, {units})")
