"""Convert a dataset from one format to another (``graspdata convert``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .. import converters
from ..converters.base import ReadOptions, WriteOptions
from ..errors import DataError, Skip
from ..outputs import check_not_input, staged_dir
from . import Progress, as_paths


@dataclass(frozen=True)
class ConvertOptions:
    """``src_fmt`` None: detected. ``strict``: any skipped record fails the job, nothing
    written. ``overwrite``: replace a non-empty ``dst``. ``jobs``: reader processes."""

    src: Path
    dst: Path
    dst_fmt: str
    src_fmt: str | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    write: WriteOptions = field(default_factory=WriteOptions)
    strict: bool = False
    overwrite: bool = False
    jobs: int = 1

    def __post_init__(self) -> None:
        as_paths(self, "src", "dst")


@dataclass
class ConvertReport:
    src: Path
    dst: Path
    from_format: str
    to_format: str
    samples: int
    grasps_read: int
    skips: list[Skip]
    grasps_written: int = 0
    files_written: int = 0
    images_written: int = 0
    notes: list[str] = field(default_factory=list)
    written: bool = False

    @property
    def skipped(self) -> int:
        return sum(s.count for s in self.skips)

    def to_dict(self) -> dict:
        return {
            "src": str(self.src),
            "dst": str(self.dst),
            "from": self.from_format,
            "to": self.to_format,
            "samples": self.samples,
            "grasps_read": self.grasps_read,
            "grasps_written": self.grasps_written,
            "skipped": self.skipped,
            "files_written": self.files_written,
            "images_written": self.images_written,
            "skips": [skip_dict(s) for s in self.skips],
            "notes": list(self.notes),
            "written": self.written,
        }


class StrictFailure(DataError):
    """``strict`` and something was left out: nothing was written; ``report`` says what."""

    def __init__(self, message: str, file, report: ConvertReport):
        super().__init__(message, file)
        self.report = report


def skip_dict(s: Skip) -> dict:
    return {"file": s.file, "line": s.line, "reason": s.reason, "count": s.count}


def convert(opts: ConvertOptions, progress: Progress = None) -> ConvertReport:
    """Read ``opts.src`` and write it as ``opts.dst_fmt`` into ``opts.dst``, atomically: on any
    error ``dst`` is left as it was. ``progress(done, total)``: annotation files read.
    Raises :class:`StrictFailure` when ``strict`` and a record is skipped."""
    check_not_input(opts.dst, opts.src, opts.write.split_csv, opts.read.images_dir, folder=True)
    src_fmt = opts.src_fmt or converters.detect(opts.src)
    ds = converters.read(opts.src, src_fmt, opts.read, jobs=opts.jobs, progress=progress)
    rep = ConvertReport(
        opts.src, opts.dst, src_fmt, opts.dst_fmt, len(ds), ds.n_grasps, list(ds.skips)
    )
    if opts.strict and ds.skips:
        msg = f"{ds.n_skipped} record(s) skipped with `strict=True`; nothing written"
        raise StrictFailure(msg, opts.src, rep)
    with staged_dir(opts.dst, overwrite=opts.overwrite) as stage:
        wrep = converters.write(ds, stage, opts.dst_fmt, opts.write)
        rep.skips += wrep.skips
        rep.notes = list(wrep.notes)
        if opts.strict and wrep.skips:
            n = sum(s.count for s in wrep.skips)
            msg = f"{n} record(s) not written as {opts.dst_fmt} with `strict=True`; nothing written"
            raise StrictFailure(msg, opts.src, rep)
    rep.grasps_written, rep.files_written, rep.images_written = wrep.grasps, wrep.files, wrep.images
    rep.written = True
    return rep
