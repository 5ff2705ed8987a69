"""Cornell depth images from point clouds (``graspdata cornell depth``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .. import workers
from ..errors import UsageError
from . import Progress, as_paths


@dataclass(frozen=True)
class DepthOptions:
    """``out`` None: each TIFF beside its point cloud, else under ``out`` in the same
    sub-folders. ``holes``: "inpaint", "nan" or "zero". ``units``: "m" or "mm". ``size``:
    (width, height) of the image a point's index is read in."""

    src: Path
    out: Path | None = None
    holes: str = "inpaint"
    size: tuple[int, int] = (640, 480)
    units: str = "m"
    overwrite: bool = False
    jobs: int = 1

    def __post_init__(self) -> None:
        as_paths(self, "src", "out")


@dataclass
class DepthReport:
    holes: str
    units: str
    written: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"written": list(self.written), "holes": self.holes, "units": self.units}


def _convert(args: tuple[Path, Path, tuple[int, int], str, float]) -> str:
    from ..converters.pointcloud import cloud_to_depth
    from ..imageio import write_image

    src, dst, size, holes, scale = args
    write_image(dst, cloud_to_depth(src, size, holes, scale))  # float32, uncompressed TIFF
    return str(dst)


def depth(opts: DepthOptions, progress: Progress = None) -> DepthReport:
    """Write pcdNNNNd.tiff (float32) for each pcdNNNN.txt under ``opts.src``; nothing is
    written when a TIFF exists and ``overwrite`` is off."""
    from ..converters.pointcloud import depth_name, find_clouds

    clouds = find_clouds(opts.src)
    if not clouds:
        raise UsageError(f"{opts.src}: no pcdNNNN.txt point clouds found")
    root = opts.src if opts.src.is_dir() else opts.src.parent
    scale = 0.001 if opts.units == "m" else 1.0
    tasks = []
    for c in clouds:
        dst_dir = c.parent if opts.out is None else opts.out / c.parent.relative_to(root)
        dst = dst_dir / depth_name(c)
        if dst.exists() and not opts.overwrite:
            raise UsageError(f"{dst} exists (use `overwrite=True` to replace it)")
        tasks.append((c, dst, opts.size, opts.holes, scale))
    rep = DepthReport(opts.holes, opts.units)
    if opts.jobs > 1 and len(tasks) > 1:
        with workers.pool(opts.jobs) as ex:
            _collect(ex.map(_convert, tasks), rep, len(tasks), progress)
    else:
        _collect(map(_convert, tasks), rep, len(tasks), progress)
    return rep


def _collect(results, rep: DepthReport, total: int, progress: Progress) -> None:
    for r in results:
        rep.written.append(r)
        if progress is not None:
            progress(len(rep.written), total)
