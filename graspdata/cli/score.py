"""``graspdata score PREDS --gt DATA``: the rectangle metric over a dataset."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .. import converters, scoring
from ..converters.base import ReadOptions
from ..errors import UsageError
from .common import (
    echo_json,
    flag_text,
    handle_errors,
    jobs_option,
    json_option,
    pred_options,
    printable,
    progress_of,
    read_options,
    rule_options,
    verbosity,
)

_FORMATS = list(converters.FORMATS)


@click.command()
@click.argument("preds", type=click.Path(exists=True, allow_dash=True, path_type=Path))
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
    "--gt-corners",
    type=click.Choice(scoring.GT_CORNERS),
    help="Ground-truth shape: kept (the corners as read; default with --iou-mode exact), "
    "kept-rounded (each corner rounded to whole pixels, as GG-CNN's Cornell loader does; default "
    "with --iou-mode raster), rect (the rectangle of x, y, w, h, θ).",
)
@click.option(
    "--per-image",
    type=click.Path(dir_okay=False, path_type=Path),
    metavar="FILE.csv",
    help="Also write one CSV row per ground-truth image (written atomically).",
)
@pred_options
@rule_options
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

    PREDS is a predictions JSON file (see docs/score.md; - reads it from stdin) or a dataset
    in any format graspdata reads. For each image the best-scored prediction (or any of the
    --top-k best) is correct when some positive ground-truth grasp is within --angle degrees
    (mod 180°) and overlaps it with IoU > --iou. Accuracy = correct images / ground-truth
    images; images without a prediction count as failures and are listed.
    """
    from ..jobs.score import ScoreOptions
    from ..jobs.score import score as run

    text = None
    if str(preds) == "-":
        if pred_format not in (None, "json"):
            raise UsageError("PREDS - (stdin) is a predictions JSON; --pred-format json only")
        text = sys.stdin.read()
        preds = Path("<stdin>")
    opts = ScoreOptions(
        preds=preds,
        preds_text=text,
        gt=gt_path,
        gt_fmt=gt_format,
        pred_fmt=pred_format,
        iou_threshold=iou_threshold,
        angle_deg=angle_deg,
        top_k=top_k,
        iou_mode=iou_mode,
        gt_corners=gt_corners,
        default_jaw=default_jaw,
        ignore_unknown=ignore_unknown,
        per_image=per_image,
        read=read_opts,
        jobs=jobs,
    )
    with progress_of("reading ground truth") as bar:
        rep = run(
            opts,
            bar,
            notify=lambda line: bar.echo(printable(flag_text(line))) if verbosity() >= 0 else None,
        )
    if as_json:
        echo_json(rep.to_dict())
    elif verbosity() < 0:
        s = rep.summary
        acc = "n/a" if s["accuracy"] is None else f"{100 * s['accuracy']:.2f} %"
        click.echo(f"accuracy {acc} ({s['correct']}/{s['images']} images)")
    else:
        click.echo(format_report(rep.metric, rep.summary))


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
    return "\n".join(printable(line) for line in lines)
