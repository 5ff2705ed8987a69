"""``graspdata score PREDS --gt DATA``: the rectangle metric over a dataset."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import click

from .. import converters, predictions, scoring
from ..converters.base import ReadOptions
from ..errors import UsageError
from ..iou import IOU_MODES
from ..outputs import atomic_write_text
from .common import echo_json, handle_errors, jobs_option, json_option, read_options

_FORMATS = list(converters.FORMATS)
PER_IMAGE_COLUMNS = [
    "image",
    "gt_positive",
    "predictions",
    "correct",
    "top1_iou",
    "top1_angle_error_deg",
    "match_iou",
    "first_correct_rank",
]


def _top_k(ctx, param, value: str) -> int | None:
    v = str(value).strip().lower()
    if v == "all":
        return None
    try:
        k = int(v)
    except ValueError:
        k = 0
    if k < 1:
        raise click.BadParameter(f"{value!r}: give a whole number ≥ 1 or 'all'")
    return k


def _num(v: float) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


@click.command()
@click.argument("preds", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--gt",
    "gt_path",
    type=click.Path(exists=True, path_type=Path),
    required=True,
    help="Ground-truth dataset (folder or annotation file, any format graspdata reads).",
)
@click.option(
    "--gt-format", type=click.Choice(_FORMATS), help="Format of --gt (default: detected)."
)
@click.option(
    "--pred-format",
    type=click.Choice(["json", *_FORMATS]),
    help="Format of PREDS (default: json for a .json file, else detected like --gt).",
)
@click.option(
    "--iou",
    "iou_threshold",
    type=click.FloatRange(0, 1, max_open=True),
    default=scoring.IOU_THRESHOLD,
    show_default=True,
    help="A prediction is correct when its IoU with a positive ground truth is above this "
    "(strictly).",
)
@click.option(
    "--angle",
    "angle_deg",
    type=click.FloatRange(0, 90),
    default=30.0,
    show_default=True,
    help="... and its angle differs from that ground truth's by at most this many degrees "
    "(mod 180°, inclusive).",
)
@click.option(
    "--top-k",
    default="1",
    show_default=True,
    metavar="K|all",
    callback=_top_k,
    help="An image is correct when any of its K best-scored predictions is ('all': any). "
    "Without scores, file order ranks.",
)
@click.option(
    "--iou-mode",
    type=click.Choice(IOU_MODES),
    default="exact",
    show_default=True,
    help="exact: polygon IoU. raster: count integer pixel points inside or on each rectangle "
    "from 0 up, as the GG-CNN / GR-ConvNet evaluation does (for comparing with their numbers).",
)
@click.option(
    "--gt-corners",
    type=click.Choice(scoring.GT_CORNERS),
    help="Ground-truth shape: kept (the corners as read; default with --iou-mode exact), "
    "kept-rounded (each corner rounded to whole pixels, as GG-CNN's Cornell loader does; default "
    "with --iou-mode raster), rect (the rectangle of x, y, w, h, θ).",
)
@click.option(
    "--default-jaw",
    type=click.FloatRange(0, min_open=True),
    metavar="RATIO",
    help="Predictions may omit h: use h = RATIO·w (the GG-CNN family uses 0.5).",
)
@click.option(
    "--ignore-unknown",
    is_flag=True,
    help="Warn about (instead of failing on) predictions for images not in the ground truth.",
)
@click.option(
    "--per-image",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.csv",
    help="Also write one CSV row per ground-truth image (written atomically).",
)
@read_options
@jobs_option
@json_option
@handle_errors
def score(
    preds: Path,
    gt_path: Path,
    gt_format: str | None,
    pred_format: str | None,
    iou_threshold: float,
    angle_deg: float,
    top_k: int | None,
    iou_mode: str,
    gt_corners: str | None,
    default_jaw: float | None,
    ignore_unknown: bool,
    per_image: Path | None,
    read_opts: ReadOptions,
    jobs: int,
    as_json: bool,
) -> None:
    """Score the predicted grasps in PREDS against the ground truth --gt DATA.

    PREDS is a predictions JSON file (see docs/score.md) or a dataset in any format graspdata
    reads. For each image the best-scored prediction (or any of the --top-k best) is correct
    when some positive ground-truth grasp is within --angle degrees (mod 180°) and overlaps it
    with IoU > --iou. Accuracy = correct images / ground-truth images; images without a
    prediction count as failures and are listed.
    """
    gt_corners = gt_corners or scoring.DEFAULT_GT_CORNERS[iou_mode]
    if per_image is not None and per_image.exists() and per_image.is_dir():
        raise UsageError(f"--per-image {per_image} is a folder")
    click.echo(f"reading ground truth {gt_path} ...", err=True)
    gt = converters.read(gt_path, gt_format, read_opts, jobs=jobs)
    if gt.skips:
        click.echo(
            f"warning: ground truth: {len(gt.skips)} records skipped "
            f"({gt.n_skipped} grasps), first: {gt.skips[0]}",
            err=True,
        )
    click.echo(f"reading predictions {preds} ...", err=True)
    pr = predictions.read(preds, default_jaw, pred_format, jobs)
    by_id, warns = predictions.match(pr, gt, ignore_unknown)
    for w in pr.warnings + warns:
        click.echo(f"warning: {w}", err=True)

    report = scoring.score(
        {s.id: s.grasps for s in gt.samples},
        by_id,
        iou_threshold=iou_threshold,
        angle_threshold=math.radians(angle_deg),
        top_k=top_k,
        iou_mode=iou_mode,
        gt_corners=gt_corners,
    )
    if per_image is not None:
        atomic_write_text(per_image, per_image_csv(report))

    summary = {
        "images": report.images,
        "correct": report.n_correct,
        "accuracy": _num(report.accuracy),
        "iou_mode": iou_mode,
        "iou_threshold": iou_threshold,
        "angle_threshold_deg": angle_deg,
        "top_k": "all" if top_k is None else top_k,
        "gt_corners": gt_corners,
        "mean_top1_iou": _num(report.mean_top1_iou()),
        "mean_top1_angle_error_deg": _num(math.degrees(report.mean_top1_angle_error())),
        "accuracy_at_iou": {f"{t:.2f}": _num(a) for t, a in report.accuracy_at().items()},
        "missing": report.missing,
        "no_positive_gt": report.no_positive,
        "ignored_unknown": len(warns),
        "ground_truth": {
            "path": str(gt_path),
            "format": gt.format,
            "samples": len(gt),
            "skipped_records": len(gt.skips),
        },
        "predictions": {"path": str(preds), "entries": len(pr.entries), "grasps": pr.n_grasps},
        "per_image_csv": None if per_image is None else str(per_image),
        "per_image": per_image_rows(report),
    }
    if as_json:
        echo_json(summary)
        return
    click.echo(format_report(report, summary))


def format_report(report: scoring.ScoreReport, s: dict) -> str:
    """The printed report: counts, accuracy, top-1 means, the IoU-threshold table, missing."""
    k = "top-1" if report.top_k == 1 else f"any of top-{s['top_k']}"
    mode = "exact polygon" if report.iou_mode == "exact" else "raster pixel count"

    def pct(v):
        return "n/a" if v is None else f"{100 * v:.2f} %"

    def fmt(v, spec):
        return "n/a" if v is None else format(v, spec)

    lines = [
        f"ground truth  {s['ground_truth']['path']} ({s['ground_truth']['format']}, "
        f"{s['ground_truth']['samples']} images)",
        f"predictions   {s['predictions']['path']} ({s['predictions']['entries']} entries, "
        f"{s['predictions']['grasps']} grasps)",
        f"rule          {k}, IoU > {report.iou_threshold:g} ({mode}, ground truth "
        f"{report.gt_corners}), angle ≤ {s['angle_threshold_deg']:g}°",
        "",
        f"images        {s['images']}",
        f"correct       {s['correct']}",
        f"accuracy      {pct(s['accuracy'])}",
        f"top-1 mean best IoU     {fmt(s['mean_top1_iou'], '.4f')}",
        f"top-1 mean angle error  {fmt(s['mean_top1_angle_error_deg'], '.2f')}°",
        "",
        f"accuracy at IoU thresholds (angle ≤ {s['angle_threshold_deg']:g}°, {k}):",
    ]
    for t, a in s["accuracy_at_iou"].items():
        lines.append(f"  IoU > {t}   {pct(a)}")
    if report.missing:
        lines += [
            "",
            f"images without a prediction ({len(report.missing)}, counted as failures):",
            "  " + ", ".join(report.missing),
        ]
    if report.no_positive:
        lines += [
            "",
            f"images without a positive ground truth ({len(report.no_positive)}, "
            "cannot be correct):",
            "  " + ", ".join(report.no_positive),
        ]
    return "\n".join(lines)


def per_image_rows(report: scoring.ScoreReport) -> list[dict]:
    """One record per ground-truth image (PER_IMAGE_COLUMNS); None where a value does not
    exist (no prediction)."""
    rows = []
    for i, sid in enumerate(report.ids):
        has = bool(report.n_pred[i])
        vals = [
            sid,
            int(report.n_gt[i]),
            int(report.n_pred[i]),
            bool(report.correct[i]),
            _num(report.top1_iou[i]),
            _num(math.degrees(report.top1_angle_error[i])),
            _num(report.match_iou[i]) if has else None,
            int(report.first_correct[i]) or None,
        ]
        rows.append(dict(zip(PER_IMAGE_COLUMNS, vals, strict=True)))
    return rows


def _cell(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return ""
    return repr(v) if isinstance(v, float) else str(v)


def per_image_csv(report: scoring.ScoreReport) -> str:
    """The per-image records as CSV: empty cells for None, correct as true / false."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(PER_IMAGE_COLUMNS)
    for row in per_image_rows(report):
        w.writerow([_cell(v) for v in row.values()])
    return buf.getvalue()
