"""``graspdata report DATA [--preds PREDS]``: one self-contained HTML page about a dataset."""

from __future__ import annotations

from pathlib import Path

import click

from .. import converters
from ..converters.base import ReadOptions
from .common import (
    echo_json,
    handle_errors,
    jobs_option,
    json_option,
    pred_options,
    printable,
    progress_of,
    read_options,
    rule_options,
    say,
)


@click.command()
@click.argument("data", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    default="report.html",
    show_default=True,
    help="The HTML file to write (atomically).",
)
@click.option(
    "--from", "src_fmt", type=click.Choice(list(converters.FORMATS)), help="Format of DATA."
)
@click.option(
    "--preds",
    type=click.Path(exists=True, path_type=Path),
    help="Predictions to score against DATA (a predictions JSON file or a dataset, as for score).",
)
@click.option(
    "--max-images",
    type=click.IntRange(0),
    default=200,
    show_default=True,
    help="At most this many thumbnails in the gallery, the problems and the failures each.",
)
@pred_options
@rule_options
@read_options
@jobs_option
@json_option
@handle_errors
def report(
    data: Path,
    out: Path,
    src_fmt: str | None,
    preds: Path | None,
    pred_format: str | None,
    max_images: int,
    iou_threshold: float,
    angle_deg: float,
    top_k: int | None,
    iou_mode: str,
    default_jaw: float | None,
    ignore_unknown: bool,
    read_opts: ReadOptions,
    jobs: int,
    as_json: bool,
) -> None:
    """Write one self-contained HTML page about DATA: summary and plots, the validate
    problems with thumbnails, a gallery; with --preds the score report, accuracy curves, a
    sortable per-image table and the failures, worst first. The page needs no network and
    opens from disk."""
    from ..jobs.report import ReportOptions
    from ..jobs.report import report as run
    from ..jobs.score import ScoreOptions

    so = None
    if preds is not None:
        so = ScoreOptions(
            preds=preds,
            gt=data,
            gt_fmt=src_fmt,
            pred_fmt=pred_format,
            iou_threshold=iou_threshold,
            angle_deg=angle_deg,
            top_k=top_k,
            iou_mode=iou_mode,
            default_jaw=default_jaw,
            ignore_unknown=ignore_unknown,
            read=read_opts,
            jobs=jobs,
        )
    opts = ReportOptions(data, out, src_fmt, read_opts, so, max_images, jobs=jobs)
    with progress_of("thumbnails") as bar:
        rep = run(opts, bar, say)
    if as_json:
        echo_json(rep.to_dict())
        return
    d = rep.to_dict()
    for line in d["notes"]:
        say(f"note: {line}")
    click.echo(
        printable(f"wrote {out}") + f" ({d['bytes'] / 1e6:.2f} MB): {d['samples']} samples, "
        f"{d['problems']['total']} problems, {d['gallery']['shown']} in the gallery"
        + ("" if rep.score is None else f", accuracy {_pct(rep.score['accuracy'])}")
    )


def _pct(v) -> str:
    return "n/a" if v is None else f"{100 * v:.2f} %"
