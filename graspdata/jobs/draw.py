"""Grasps (and predictions) drawn on the images (``graspdata draw``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import converters, scoring
from ..converters.base import ReadOptions
from ..errors import UsageError
from . import Progress, as_paths


@dataclass(frozen=True)
class DrawOptions:
    """``limit``: the first N samples only. ``preds``: a predictions JSON file or dataset
    (``default_jaw``: h = ratio·w where a prediction has no h); the ``top_k`` best (None:
    all) are drawn,
    each coloured by the scoring rule (``iou_threshold``, ``angle_deg``, ``iou_mode``, as
    :func:`graspdata.scoring.score`); ``failures_only``: only the samples that rule counts
    as wrong (none of the top ``top_k`` correct), worst first (``limit`` then keeps the N
    worst). ``max_grasps``: at most N grasps of each kind a picture. ``depth``: a depth panel
    beside the RGB where the sample has depth. ``width``: pictures resized to this width.
    ``legend``: a caption and legend band below each picture and the sheet. ``sheet``: also
    contact_sheet.png, ``sheet_cols`` wide, of the first ``sheet_max``."""

    data: Path
    out: Path
    src_fmt: str | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    limit: int | None = None
    preds: Path | None = None
    default_jaw: float | None = None
    top_k: int | None = 1
    iou_threshold: float = scoring.IOU_THRESHOLD
    angle_deg: float = 30.0
    iou_mode: str = "exact"
    failures_only: bool = False
    negatives: bool = True
    max_grasps: int | None = None
    palette: str = "default"
    depth: bool = True
    width: int | None = None
    legend: bool = True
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
    #: With predictions: samples the rule counts as correct, and as wrong (of those read).
    correct: int | None = None
    wrong: int | None = None

    def to_dict(self) -> dict:
        return {
            "out": str(self.out),
            "drawn": len(self.drawn),
            "files": list(self.drawn),
            "contact_sheet": self.contact_sheet,
            "correct": self.correct,
            "wrong": self.wrong,
            "notes": list(self.notes),
        }


def worst_first(report: scoring.ScoreReport) -> list[int]:
    """Indices of the images ``report`` counts as wrong, worst first: lowest best IoU among
    angle-matching predictions, then lowest top-1 IoU (no prediction at all first); ties in
    dataset order."""
    wrong = np.flatnonzero(~report.correct)
    top1 = np.nan_to_num(report.top1_iou[wrong], nan=-1.0)
    return [int(i) for i in wrong[np.lexsort((top1, report.match_iou[wrong]))]]


def draw(opts: DrawOptions, progress: Progress = None) -> DrawReport:
    """Write OUT/<id>.png per sample (and contact_sheet.png), atomically."""
    from ..imageio import write_image
    from ..outputs import check_not_input, safe_join, staged_dir
    from ..schema import GraspSet
    from ..viz import PALETTES, Rule, contact_sheet, render, stack_band

    check_not_input(opts.out, opts.data, opts.preds, opts.read.images_dir, folder=True)
    if opts.failures_only and opts.preds is None:
        raise UsageError("`failures_only` needs predictions to judge (`preds`)")
    if opts.palette not in PALETTES:
        raise UsageError(f"unknown palette {opts.palette!r}; known: {', '.join(PALETTES)}")
    ds = converters.read(opts.data, opts.src_fmt, opts.read)
    samples = ds.samples
    rep = DrawReport(opts.out, opts.sheet)
    if ds.skips:
        rep.notes.append(
            f"{len(ds.skips)} record(s) ({ds.n_skipped} grasps) skipped while reading "
            f"{opts.data}, first: {ds.skips[0]}"
        )
    rule = Rule(opts.iou_threshold, math.radians(opts.angle_deg), opts.iou_mode)
    pred_map: dict[str, GraspSet] | None = None
    if opts.preds is not None:
        from ..predictions import match
        from ..predictions import read as read_predictions

        preds = read_predictions(opts.preds, opts.default_jaw)
        pred_map, warnings = match(preds, ds, ignore_unknown=True)
        rep.notes.extend(warnings)
        judged = scoring.score(
            {s.id: s.grasps for s in samples},
            pred_map,
            rule.iou,
            rule.angle,
            top_k=opts.top_k,
            iou_mode=rule.iou_mode,
        )
        rep.correct, rep.wrong = judged.n_correct, judged.images - judged.n_correct
        if opts.failures_only:
            samples = [samples[i] for i in worst_first(judged)]
    samples = samples[: opts.limit] if opts.limit else samples
    if not samples:
        what = "no wrong samples" if opts.failures_only else "no samples"
        raise UsageError(f"{opts.data}: {what} to draw")
    thumbs: list = []
    captions: list[str] = []
    colours: list = []
    legend: list = []
    unmatched = 0
    pal = PALETTES[opts.palette]

    def picture(s, p, width):
        return render(
            s,
            p,
            top=opts.top_k,
            negatives=opts.negatives,
            palette=opts.palette,
            max_grasps=opts.max_grasps,
            depth=opts.depth,
            rule=rule,
            width=width,
        )

    with staged_dir(opts.out, opts.overwrite) as stage:
        for i, s in enumerate(samples):
            p = None
            if pred_map is not None:
                p = pred_map.get(s.id)
                if p is None:
                    unmatched += 1
                    p = GraspSet.empty()
            pic = picture(s, p, opts.width)
            if pic.why:
                rep.notes.append(f"{s.id}: {pic.why} (drawn on a blank canvas)")
            rep.notes.extend(pic.notes)
            rel = f"{s.id}.png"
            img = pic.with_band() if opts.legend else pic.image
            write_image(safe_join(stage, rel), img)
            rep.drawn.append(rel)
            if opts.sheet and len(thumbs) < opts.sheet_max:
                tile = picture(s, p, 320)  # drawn at tile size: lines stay crisp
                thumbs.append(tile.image)
                captions.append(tile.title)
                if tile.correct is not None:
                    colours.append(pal.correct.jaw if tile.correct.any() else pal.wrong.jaw)
                legend += [e for e in tile.legend if e[0] not in {n for n, _ in legend}]
            if progress is not None:
                progress(i + 1, len(samples))
        if opts.sheet:
            sheet = contact_sheet(thumbs, captions, opts.sheet_cols, colours=colours or None)
            if opts.legend:
                sheet = stack_band(sheet, [], legend)
            write_image(stage / "contact_sheet.png", sheet)
    if unmatched:
        rep.notes.append(f"{unmatched} sample(s) have no predictions in {opts.preds}")
    return rep
