"""``graspdata cornell``: Cornell helpers; ``cornell depth`` makes depth TIFFs from point clouds."""

from __future__ import annotations

from pathlib import Path

import click

from .. import workers
from ..errors import UsageError
from ..limits import MAX_IMAGE_SIDE
from .common import echo_json, handle_errors, jobs_option, json_option
from .synth import parse_size


@click.group()
def cornell() -> None:
    """Cornell grasping dataset helpers."""


def _convert(args: tuple[Path, Path, tuple[int, int], str, float]) -> str:
    from ..outputs import atomic_write_bytes
    from ..pointcloud import cloud_to_depth, encode_tiff_float

    src, dst, size, holes, scale = args
    d = cloud_to_depth(src, size, holes, scale)
    atomic_write_bytes(dst, encode_tiff_float(d))
    return str(dst)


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
@click.option("-q", "--quiet", is_flag=True, help="No progress on stderr.")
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
    quiet: bool,
    jobs: int,
    as_json: bool,
) -> None:
    """Write pcdNNNNd.tiff (float32, uncompressed) from each pcdNNNN.txt point cloud in SRC.

    The value at a point's pixel is the Euclidean norm of (x, y, z), as GG-CNN's conversion
    computes it (in metres by default); pixels without a point are inpainted unless --holes
    says otherwise. A malformed point cloud is an error naming its file and line (exit 1).
    """
    from ..pointcloud import depth_name, find_clouds

    wh = parse_size(size)
    clouds = find_clouds(src)
    if not clouds:
        raise UsageError(f"{src}: no pcdNNNN.txt point clouds found")
    root = src if src.is_dir() else src.parent
    jobs_list = []
    for c in clouds:
        rel = c.parent.relative_to(root)
        dst_dir = c.parent if out is None else out / rel
        dst = dst_dir / depth_name(c)
        if dst.exists() and not overwrite:
            raise UsageError(f"{dst} exists (use --overwrite to replace it)")
        jobs_list.append((c, dst, wh, holes, 0.001 if units == "m" else 1.0))
    done = []
    step = max(1, len(jobs_list) // 20)

    def tick(i: int) -> None:
        if not quiet and ((i + 1) % step == 0 or i + 1 == len(jobs_list)):
            click.echo(f"cornell depth: {i + 1}/{len(jobs_list)}", err=True)

    if jobs > 1 and len(jobs_list) > 1:
        with workers.pool(jobs) as ex:
            for i, r in enumerate(ex.map(_convert, jobs_list)):
                done.append(r)
                tick(i)
    else:
        for i, j in enumerate(jobs_list):
            done.append(_convert(j))
            tick(i)
    if as_json:
        echo_json({"written": done, "holes": holes, "units": units})
    else:
        click.echo(f"wrote {len(done)} depth image(s) ({holes} holes, {units})")
