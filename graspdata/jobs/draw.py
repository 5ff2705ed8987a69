"""Grasps (and predictions) drawn on the images (``graspdata draw``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .. import converters
from ..converters.base import ReadOptions
from ..errors import UsageError
from . import Progress, as_paths


@dataclass(frozen=True)
class DrawOptions:
    """``limit``: the first N samples only. ``preds``: a predictions JSON file or dataset
    (``default_jaw``: h = ratio·w where a prediction has no h); the ``top`` best are drawn.
    ``sheet``: also contact_sheet.png, ``sheet_cols`` wide, of the first ``sheet_max``."""

    data: Path
    out: Path
    src_fmt: str | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    limit: int | None = None
    preds: Path | None = None
    default_jaw: float | None = None
    top: int = 1
    negatives: bool = True
    sheet: bool = True
    sheet_cols: int = 4
    sheet_max: int = 48
    overwrite: bool = False

    def __post_init__(self) -> None:
        as_paths(self, "data", "out", "preds")


@dataclass
class DrawReport:
    out: Path
    contact_sheet: bool
    drawn: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "out": str(self.out),
            "drawn": len(self.drawn),
            "contact_sheet": self.contact_sheet,
            "notes": list(self.notes),
        }


def draw(opts: DrawOptions, progress: Progress = None) -> DrawReport:
    """Write OUT/<id>.png per sample (and contact_sheet.png), atomically."""
    from ..imageio import write_image
    from ..outputs import check_src_dst, safe_join, staged_dir
    from ..schema import GraspSet
    from ..viz import contact_sheet, draw_sample

    check_src_dst(opts.data, opts.out)
    ds = converters.read(opts.data, opts.src_fmt, opts.read)
    samples = ds.samples[: opts.limit] if opts.limit else ds.samples
    if not samples:
        raise UsageError(f"{opts.data}: no samples to draw")
    rep = DrawReport(opts.out, opts.sheet)
    thumbs: list = []
    captions: list[str] = []
    pred_map = None
    if opts.preds is not None:
        from ..predictions import match
        from ..predictions import read as read_predictions

        preds = read_predictions(opts.preds, opts.default_jaw)
        pred_map, warnings = match(preds, ds, ignore_unknown=True)
        rep.notes.extend(warnings)
    unmatched = 0
    with staged_dir(opts.out, opts.overwrite) as stage:
        for i, s in enumerate(samples):
            p = None
            if pred_map is not None:
                p = pred_map.get(s.id)
                if p is None:
                    unmatched += 1
                    p = GraspSet.empty()
            img, why = draw_sample(s, p, opts.top, negatives=opts.negatives)
            if why:
                rep.notes.append(f"{s.id}: {why} (drawn on a blank canvas)")
            rel = f"{s.id}.png"
            write_image(safe_join(stage, rel), img)
            rep.drawn.append(rel)
            if opts.sheet and len(thumbs) < opts.sheet_max:
                thumbs.append(img)
                captions.append(s.id)
            if progress is not None:
                progress(i + 1, len(samples))
        if opts.sheet:
            sheet = contact_sheet(thumbs, captions, opts.sheet_cols)
            write_image(stage / "contact_sheet.png", sheet)
    if unmatched:
        rep.notes.append(f"{unmatched} sample(s) have no predictions in {opts.preds}")
    return rep
