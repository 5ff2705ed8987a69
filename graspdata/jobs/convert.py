"""Convert a dataset from one format to another (``graspdata convert``)."""

from __future__ import annotations

import errno
import os
from dataclasses import dataclass, field, fields
from pathlib import Path

from .. import converters
from ..converters.base import ReadOptions, WriteOptions
from ..errors import DataError, Skip, UsageError
from ..outputs import check_not_input, final_name, staged_dir
from . import Progress, as_paths, loss_reasons

#: The writing options that do something, and the formats they do it for (the others use
#: none but ``images``): any other given is a usage error, not silently ignored.
WRITE_OPTION_FORMATS = {
    "cornell_style": ("cornell",),
    "naming": ("cornell",),
    "angle_unit": ("labelimg2", "rolabelimg"),
    "opening_edge": ("labelimg2", "rolabelimg", "cvat"),
    "classes": ("yolo-obb",),
    "negative_class": ("yolo-obb", "dota"),
    "split_fraction": ("yolo-obb",),
    "split_seed": ("yolo-obb",),
    "split_csv": ("yolo-obb",),
}


def unused_message(fmt: str, names: dict[str, str]) -> str:
    """The usage error for the options ``names`` (name → how the caller spells it)."""
    where = {shown: ", ".join(WRITE_OPTION_FORMATS[n]) for n, shown in names.items()}
    if len(where) == 1:
        ((shown, formats),) = where.items()
        return f"{shown} does nothing when writing {fmt} (it applies to {formats})"
    told = "; ".join(f"{shown} applies to {formats}" for shown, formats in where.items())
    return f"{', '.join(where)} do nothing when writing {fmt} ({told})"


def unused_options(fmt: str, opts: WriteOptions) -> list[str]:
    """The writing options in ``opts`` set (not their default) that do nothing for ``fmt``."""
    default = WriteOptions()
    return [
        f.name
        for f in fields(WriteOptions)
        if f.name in WRITE_OPTION_FORMATS
        and fmt not in WRITE_OPTION_FORMATS[f.name]
        and getattr(opts, f.name) != getattr(default, f.name)
    ]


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
        """Grasps left out."""
        return sum(s.count for s in self.skips)

    @property
    def files_left_out(self) -> int:
        """Records that lost no grasp: images missing or outside, files the walk left out."""
        return sum(1 for s in self.skips if not s.count)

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
            "files_left_out": self.files_left_out,
            "files_written": self.files_written,
            "images_written": self.images_written,
            "skips": [skip_dict(s) for s in self.skips],
            "notes": list(self.notes),
            "written": self.written,
        }


class StrictFailure(DataError):
    """Nothing was written (``strict`` and something was left out, or not one grasp of the
    input could be written); ``report`` says what."""

    def __init__(self, message: str, file, report: ConvertReport):
        super().__init__(message, file)
        self.report = report


def _negative_notes(ds, src_fmt: str, opts: ConvertOptions) -> list[str]:
    """The notes on both sides of negatives written as a class: writing them so, and reading
    a format without negatives (its every grasp a positive) into one that has them."""
    notes = []
    negatives = ds.n_grasps - sum(int(s.grasps.label.sum()) for s in ds.samples)
    if opts.write.negative_class is not None and negatives:
        notes.append(
            f"{negatives} negative grasp(s) written as class {opts.write.negative_class!r}: "
            f"{opts.dst_fmt} has no negatives, so graspdata (and every other reader) reads "
            "them back as positive grasps of that class"
        )
    src, dst = converters.get(src_fmt), converters.get(opts.dst_fmt)
    if ds.n_grasps and not src.HOLDS_NEGATIVES and dst.HOLDS_NEGATIVES:
        # only classes whose name says they may have been negatives written as a class: a
        # note on every plain class would bury the one that matters
        counts: dict[str, int] = {}
        for s in ds.samples:
            for n in s.grasps.name.tolist():
                if n and "neg" in str(n).lower():
                    counts[str(n)] = counts.get(str(n), 0) + 1
        if counts:
            shown = ", ".join(f"{c} of class {n!r}" for n, c in sorted(counts.items()))
            notes.append(
                f"{src_fmt} holds no negative grasps: {shown} are written as positives (if "
                "they were negatives written as a class with `negative_class`, they are "
                "positives now)"
            )
    return notes


def _too_long(e: OSError, ds, stage: Path, dst: Path) -> DataError | None:
    """For a file name too long for the file system: a DataError naming the sample whose id
    made it (and that name in ``dst``, not the staging folder); else None."""
    if e.errno != errno.ENAMETOOLONG or e.filename is None:
        return None
    name = str(final_name(e.filename, stage, dst))
    rel = os.path.relpath(name, dst)
    hits = [s for s in ds.samples if s.id in rel]
    if not hits:
        return None
    s = max(hits, key=lambda s: len(s.id))
    shown = repr(s.id) if len(s.id) <= 60 else f"{s.id[:40]!r}... ({len(s.id)} characters)"
    return DataError(
        f"sample {shown}: its output file name ({len(os.path.basename(rel))} characters) "
        "is too long for the file system",
        s.annotation,
    )


def skip_dict(s: Skip) -> dict:
    return {"file": s.file, "line": s.line, "reason": s.reason, "count": s.count}


def convert(opts: ConvertOptions, progress: Progress = None) -> ConvertReport:
    """Read ``opts.src`` and write it as ``opts.dst_fmt`` into ``opts.dst``, atomically: on any
    error ``dst`` is left as it was. ``progress(done, total)``: annotation files read.
    Raises :class:`StrictFailure` when ``strict`` and a record is skipped, or when the input
    has grasps and none could be written; UsageError for a writing option that does nothing
    for ``dst_fmt`` (:data:`WRITE_OPTION_FORMATS`)."""
    unused = unused_options(opts.dst_fmt, opts.write)
    if unused:
        raise UsageError(unused_message(opts.dst_fmt, {n: f"`{n}`" for n in unused}))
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
        try:
            wrep = converters.write(ds, stage, opts.dst_fmt, opts.write)
        except OSError as e:
            named = _too_long(e, ds, stage, opts.dst)
            if named is None:
                raise
            raise named from e
        rep.skips += wrep.skips
        rep.notes = list(wrep.notes)
        rep.notes += _negative_notes(ds, src_fmt, opts)
        if opts.strict and wrep.skips:
            n = sum(s.count for s in wrep.skips)
            msg = f"{n} record(s) not written as {opts.dst_fmt} with `strict=True`; nothing written"
            raise StrictFailure(msg, opts.src, rep)
        if ds.n_grasps and not wrep.grasps:
            why = "; ".join(r for r, _ in loss_reasons(wrep.skips)[:2]) or "no reason given"
            msg = f"none of the {ds.n_grasps} grasps could be written as {opts.dst_fmt}: {why}"
            raise StrictFailure(msg + "; nothing written", opts.src, rep)
    if opts.write.images == "link" and wrep.images:
        rep.notes.append(
            f"{wrep.images} image(s) linked to their files under {opts.src}: a reader follows "
            f"links out of a dataset only into the folders it allows, so read {opts.dst} with "
            f"`images_dir={opts.src}`"
        )
    rep.grasps_written, rep.files_written, rep.images_written = wrep.grasps, wrep.files, wrep.images
    rep.written = True
    return rep
