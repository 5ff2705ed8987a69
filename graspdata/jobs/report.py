"""A dataset (and optionally its predictions' scores) as one self-contained HTML page
(``graspdata report``).

The page's size and the time to make it grow with ``max_images`` (thumbnails are drawn only
for the samples shown; the per-image and problem lists hold at most ROWS_PER_IMAGE times as
many rows), not with the dataset: reading, ``stats``, ``validate`` and scoring are array work.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import converters, htmlpage, plots, qa, scoring, viz
from ..converters.base import ReadOptions
from ..dataset import Dataset, Sample
from ..errors import UsageError
from ..outputs import atomic_write_text, check_not_input
from ..schema import GraspSet
from . import Progress, as_paths
from .score import ScoreOptions
from .score import score as run_score

ROWS_PER_IMAGE = 10  # table rows and problem lines per allowed thumbnail
ANGLES_DEG = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 45.0, 60.0, 90.0)
IOUS = tuple(round(0.05 * i, 2) for i in range(1, 19))  # 0.05 … 0.90
THUMB = 320  # px: the longest side of a thumbnail


def _picture(sample: Sample, preds: GraspSet | None = None, **kw) -> str:
    """A thumbnail of the sample (:func:`graspdata.viz.render`, no depth panel) as a URI."""
    pic = viz.render(sample, preds, size=THUMB, depth=False, **kw)
    return htmlpage.jpeg_uri(pic.image)


@dataclass(frozen=True)
class ReportOptions:
    """``score``: score predictions too (its ``gt`` must be ``data``; its reading options are
    ``read``). ``max_images``: at most this many thumbnails in each of the gallery, the
    problems and the failure gallery. ``tolerance``: :func:`graspdata.qa.validate`'s."""

    data: Path
    out: Path = Path("report.html")
    src_fmt: str | None = None
    read: ReadOptions = field(default_factory=ReadOptions)
    score: ScoreOptions | None = None
    max_images: int = 200
    tolerance: float = 2.0
    jobs: int = 1

    def __post_init__(self) -> None:
        as_paths(self, "data", "out")
        if self.max_images < 0:
            raise UsageError(f"`max_images` must be 0 or more, not {self.max_images}")


@dataclass
class ReportReport:
    out: Path
    bytes: int
    stats: dict
    problems: dict
    gallery: dict
    score: dict | None = None
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "out": str(self.out),
            "bytes": self.bytes,
            "format": self.stats["format"],
            "samples": self.stats["samples"],
            "grasps": self.stats["grasps"],
            "problems": self.problems,
            "gallery": self.gallery,
            "score": self.score,
            "notes": list(self.notes),
        }


def report(
    opts: ReportOptions, progress: Progress = None, notify: Callable[[str], None] | None = None
) -> ReportReport:
    """Read, summarise, validate (and score), draw the thumbnails, write ``opts.out``
    atomically. ``progress(done, total)``: once per thumbnail drawn; ``notify``: the score
    job's warnings."""
    if opts.out.is_dir():
        raise UsageError(f"`out` {opts.out} is a folder")
    preds = None if opts.score is None else opts.score.preds
    check_not_input(opts.out, opts.data, preds, opts.read.images_dir)
    ds = converters.read(opts.data, opts.src_fmt, opts.read, jobs=opts.jobs)
    st = qa.stats(ds)
    st["path"] = str(opts.data)
    problems = qa.validate(ds, opts.tolerance, False, opts.read.angle_unit)
    sc = run_score(opts.score, notify=notify, gt_data=ds) if opts.score is not None else None
    by_id = {s.id: s for s in ds.samples}
    budget = opts.max_images
    gallery = ds.samples[:budget]
    shown_problems = [p for p in problems if p.sample in by_id][:budget]
    failures = _failures(sc.metric)[:budget] if sc is not None else []
    total = len(gallery) + len(shown_problems) + len(failures)
    done = [0]

    def tick() -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], total)

    sections = [_summary(ds, st)]
    sections.append(_problems(problems, shown_problems, by_id, budget, tick))
    sections.append(_gallery(ds, gallery, problems, tick))
    nav = [("summary", "Summary"), ("problems", "Problems"), ("gallery", "Gallery")]
    score_info = None
    if sc is not None:
        assert opts.score is not None
        sections.append(_scores(sc, opts.score, ds, failures, budget, tick))
        nav += [("score", "Scores"), ("failures", "Failures")]
        score_info = {
            "images": sc.summary["images"],
            "correct": sc.summary["correct"],
            "accuracy": sc.summary["accuracy"],
            "failures": int((~sc.metric.correct).sum()),
            "failures_shown": len(failures),
        }
    html = htmlpage.page(f"graspdata report: {opts.data}", nav, sections)
    atomic_write_text(opts.out, html)
    counts = qa.count_levels(problems)
    return ReportReport(
        out=opts.out,
        bytes=len(html.encode("utf-8")),
        stats=st,
        problems={"total": len(problems), **counts, "shown": len(shown_problems)},
        gallery={"shown": len(gallery), "left_out": len(ds) - len(gallery)},
        score=score_info,
        notes=[f"reading skipped {len(ds.skips)} record(s) ({ds.n_skipped} grasps)"]
        if ds.skips
        else [],
    )


# -- sections ----------------------------------------------------------------------------------


def _summary(ds: Dataset, st: dict) -> str:
    sizes = ", ".join(f"{k} ({v})" for k, v in st["images"]["sizes"].items()) or "unknown"
    names = ", ".join(f"{k} ({v})" for k, v in st["names"].items()) or "none"
    sk = st["skipped"]
    rows = [
        ("format", "format detected", st["format"]),
        ("samples", "samples", st["samples"]),
        ("grasps", "grasps", st["grasps"]),
        ("positives", "positive", st["positives"]),
        ("negatives", "negative", st["negatives"]),
        ("samples_without_grasps", "samples without grasps", st["samples_without_grasps"]),
        ("with_image", "samples with an image", st["images"]["with_image"]),
        ("sizes", "image sizes", sizes),
        ("names", "names", names),
        ("skipped_records", "skipped records", sk["records"]),
        ("skipped_grasps", "grasps in skipped records", sk["grasps"]),
    ]
    body = htmlpage.counts(rows)
    if sk["by_reason"]:
        body += "<ul>" + "".join(
            f"<li>{n} × {htmlpage.escape(r)}</li>" for r, n in list(sk["by_reason"].items())[:20]
        )
        body += "</ul>"
    figs = "".join(
        htmlpage.png(data, plots.DATASET_PLOTS[name])
        for name, data in plots.dataset_plots(ds).items()
    )
    return htmlpage.section("summary", "Summary", body + f'<div class="plots">{figs}</div>')


def _problems(problems, shown, by_id: dict[str, Sample], budget: int, tick) -> str:
    counts = qa.count_levels(problems)
    head = htmlpage.counts(
        [
            ("problems", "problems", len(problems)),
            ("errors", "errors", counts[qa.ERROR]),
            ("warnings", "warnings", counts[qa.WARNING]),
        ]
    )
    pics = {id(p): _thumb(by_id[p.sample], p.grasps, tick) for p in shown}
    groups: dict[tuple[str, str], list] = {}
    for p in problems:
        groups.setdefault((p.level, p.code), []).append(p)
    order = {qa.ERROR: 0, qa.WARNING: 1, qa.INFO: 2}
    lines = max(budget * ROWS_PER_IMAGE, 1)
    parts = []
    for (level, code), ps in sorted(groups.items(), key=lambda kv: (order[kv[0][0]], kv[0][1])):
        items = []
        for p in ps[:lines]:
            where = p.file if p.line is None else f"{p.file}:{p.line}"
            img = pics.get(id(p), "")
            items.append(
                f'<li class="problem" data-sample="{htmlpage.escape(p.sample or "")}">{img} '
                f"<code>{htmlpage.escape(where)}</code> {htmlpage.escape(p.message)}</li>"
            )
        more = htmlpage.note(f"{len(ps) - lines} more not listed") if len(ps) > lines else ""
        what = htmlpage.escape(qa.CODES.get(code, "").replace("`", ""))
        parts.append(
            f'<details open class="{level}" data-code="{code}"><summary><b>{level}</b> '
            f"[{code}] × {len(ps)}: {what}</summary>"
            f"<ul>{''.join(items)}</ul>{more}</details>"
        )
    if not problems:
        parts.append(htmlpage.note("validate found nothing to report"))
    left = len([p for p in problems if p.sample in by_id]) - len(shown)
    if left > 0:
        parts.append(htmlpage.note(f"thumbnails for the first {len(shown)} problems only"))
    return htmlpage.section("problems", "Problems", head + "".join(parts))


def _thumb(sample: Sample, highlight: tuple[int, ...], tick) -> str:
    uri = _picture(sample, highlight=highlight)
    tick()
    return f'<img class="thumb" src="{uri}" alt="{htmlpage.escape(sample.id)}">'


def _gallery(ds: Dataset, samples: list[Sample], problems, tick) -> str:
    codes_of: dict[str, set[str]] = {}
    for p in problems:
        if p.sample is not None:
            codes_of.setdefault(p.sample, set()).add(p.code)
    tiles = []
    for s in samples:
        names = sorted({str(n) for n in s.grasps.name if n})
        codes = sorted(codes_of.get(s.id, ()))
        caption = f"{s.id} ({len(s.grasps)} grasps)"
        attrs = {"id": s.id, "names": " ".join(names), "problems": " ".join(codes)}
        tiles.append(htmlpage.tile(_picture(s), caption, attrs))
        tick()
    all_codes = sorted({p.code for p in problems if p.sample is not None})
    options = "".join(f'<option value="{c}">{c}</option>' for c in all_codes)
    controls = (
        '<p><input id="gallery-filter" type="search" placeholder="filter by id or name"> '
        f'<select id="gallery-problem"><option value="">any problem or none</option>{options}'
        f'</select> showing <span id="gallery-shown">{len(samples)}</span> of {len(samples)}</p>'
    )
    left = len(ds) - len(samples)
    body = controls + f'<div class="grid">{"".join(tiles)}</div>'
    if left:
        body += htmlpage.note(f"{left} more samples not shown (the first {len(samples)} are)")
    return htmlpage.section("gallery", "Gallery", body)


def _failures(m: scoring.ScoreReport) -> list[int]:
    """Indices of the images that are not correct, worst first: no prediction, then by top-1
    IoU from lowest (ties in ground-truth order)."""
    bad = np.flatnonzero(~m.correct)
    key = np.where(np.isnan(m.top1_iou[bad]), -1.0, m.top1_iou[bad])
    return bad[np.argsort(key, kind="stable")].tolist()


def _scores(sc, so: ScoreOptions, ds: Dataset, failures: list[int], budget: int, tick) -> str:
    s, m = sc.summary, sc.metric
    pct = "n/a" if s["accuracy"] is None else f"{100 * s['accuracy']:.2f} %"
    k = "all" if so.top_k is None else so.top_k
    head = htmlpage.counts(
        [
            ("images", "images", s["images"]),
            ("correct", "correct", s["correct"]),
            ("accuracy", "accuracy", pct),
            ("rule", "rule", f"top-{k}, IoU > {m.iou_threshold:g}, angle ≤ {so.angle_deg:g}°"),
            ("mean_top1_iou", "top-1 mean best IoU", _fmt(s["mean_top1_iou"], ".4f")),
            ("mean_top1_angle_error_deg", "top-1 mean angle error (°)",
             _fmt(s["mean_top1_angle_error_deg"], ".2f")),
            ("missing", "images without a prediction", len(s["missing"])),
            ("no_positive_gt", "images without a positive ground truth", len(s["no_positive_gt"])),
            ("entries", "prediction entries", s["predictions"]["entries"]),
            ("pred_grasps", "predicted grasps", s["predictions"]["grasps"]),
        ]
    )  # fmt: skip
    at_iou = m.accuracy_at(IOUS)
    at_angle = list(m.accuracy_at_angle([math.radians(a) for a in ANGLES_DEG]).values())
    curves = htmlpage.png(
        plots.accuracy_curve(list(at_iou), list(at_iou.values()), "IoU threshold (IoU > t)"),
        "accuracy against the IoU threshold",
    ) + htmlpage.png(
        plots.accuracy_curve(ANGLES_DEG, at_angle, "angle threshold (°)"),
        "accuracy against the angle threshold",
    )
    rows_cap = max(budget * ROWS_PER_IMAGE, 1)
    rows = s["per_image"][:rows_cap]
    tbl = htmlpage.table(
        [
            ("image", "text"),
            ("positive GT", "num"),
            ("predictions", "num"),
            ("top-1 IoU", "num"),
            ("angle error (°)", "num"),
            ("correct", "num"),
        ],
        [
            [r["image"], r["gt_positive"], r["predictions"], r["top1_iou"],
             r["top1_angle_error_deg"], r["correct"]]
            for r in rows
        ],
        "per-image",
        ("" if r["correct"] else "wrong" for r in rows),
    )  # fmt: skip
    if len(s["per_image"]) > rows_cap:
        tbl += htmlpage.note(f"{len(s['per_image']) - rows_cap} more images not listed")
    body = head + f'<div class="plots">{curves}</div><h3>Per image</h3>{tbl}'
    return htmlpage.section("score", "Scores", body) + _failure_gallery(sc, so, ds, failures, tick)


def _failure_gallery(sc, so: ScoreOptions, ds: Dataset, failures: list[int], tick) -> str:
    m = sc.metric
    by_id = {x.id: x for x in ds.samples}
    rule = viz.Rule(so.iou_threshold, math.radians(so.angle_deg), so.iou_mode)
    tiles = []
    for i in failures:
        sid = m.ids[i]
        pred = sc.preds.get(sid, GraspSet.empty())
        n_top = len(pred) if so.top_k is None else so.top_k
        uri = _picture(by_id[sid], pred, top=n_top, rule=rule)
        iou, err = m.top1_iou[i], math.degrees(m.top1_angle_error[i])
        if not len(pred):
            caption = f"{sid}: no prediction"
        elif not math.isfinite(iou):
            caption = f"{sid}: no positive ground truth"
        else:
            caption = f"{sid}: top-1 IoU {iou:.2f}, angle error {err:.0f}°"
        tiles.append(htmlpage.tile(uri, caption, {"id": sid}))
        tick()
    n_fail = int((~m.correct).sum())
    body = htmlpage.note(
        "ground truth blue; predictions green where correct, red where not; worst first"
    )
    body += f'<div class="grid">{"".join(tiles)}</div>'
    if n_fail > len(failures):
        body += htmlpage.note(f"{n_fail - len(failures)} more failures not shown")
    if not n_fail:
        body += htmlpage.note("every image is correct")
    return htmlpage.section("failures", f"Failures ({n_fail})", body)


def _fmt(v, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)
