"""``graspdata draw``: grasps (and predictions) drawn on the images."""

from __future__ import annotations

from pathlib import Path

import click

from ..converters.base import ReadOptions
from ..viz import PALETTES
from .common import echo_json, handle_errors, json_option, printable, progress_of, rule_options, say
from .qa import data_options


@click.command()
@click.argument("data", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--out",
    "out",
    type=click.Path(path_type=Path),
    required=True,
    help="Folder for the PNGs (one per sample, plus contact_sheet.png).",
)
@data_options
@click.option(
    "--limit", type=click.IntRange(1), default=None, help="Draw only the first N samples."
)
@click.option(
    "--preds",
    type=click.Path(exists=True, path_type=Path),
    help='Predictions: the JSON file of docs/score.md ({"predictions": [{"image", "grasps"}]}) '
    "or a dataset folder; ground truth is drawn blue, the top predictions red.",
)
@rule_options
@click.option("--top", "top_alias", type=click.IntRange(1), hidden=True)  # the old name
@click.option(
    "--failures-only",
    is_flag=True,
    help="With --preds: draw only the samples score counts as wrong, worst first (--limit N: "
    "the N worst).",
)
@click.option(
    "--max-grasps",
    type=click.IntRange(1),
    default=None,
    help="At most N grasps of each kind a picture, spread over the image (crowded scenes).",
)
@click.option(
    "--palette",
    type=click.Choice(list(PALETTES)),
    default="default",
    show_default=True,
    help="colourblind: Okabe-Ito colours (vermillion / sky-blue grasps; ground truth yellow, "
    "correct blue, wrong vermillion).",
)
@click.option(
    "--depth/--no-depth",
    default=True,
    show_default=True,
    help="A depth panel (colour-mapped, holes white) beside the RGB where the sample has depth.",
)
@click.option(
    "--width",
    type=click.IntRange(16),
    default=None,
    help="Draw each picture this many px wide (depth panel included; default: the image's).",
)
@click.option(
    "--legend/--no-legend",
    default=True,
    show_default=True,
    help="A caption and legend band below each picture and the contact sheet.",
)
@click.option("--no-negatives", is_flag=True, help="Leave negative grasps out.")
@click.option(
    "--sheet/--no-sheet", default=True, show_default=True, help="Also write contact_sheet.png."
)
@click.option(
    "--sheet-cols",
    type=click.IntRange(1),
    default=4,
    show_default=True,
    help="Columns of the contact sheet.",
)
@click.option(
    "--sheet-max",
    type=click.IntRange(1),
    default=48,
    show_default=True,
    help="Samples on the contact sheet (the first N drawn).",
)
@click.option("--overwrite", is_flag=True, help="Replace a non-empty OUT.")
@json_option
@handle_errors
def draw(
    data: Path,
    out: Path,
    src_fmt: str | None,
    read_opts: ReadOptions,
    limit: int | None,
    preds: Path | None,
    default_jaw: float | None,
    top_k: int | None,
    top_alias: int | None,
    iou_threshold: float,
    angle_deg: float,
    iou_mode: str,
    failures_only: bool,
    max_grasps: int | None,
    palette: str,
    depth: bool,
    width: int | None,
    legend: bool,
    no_negatives: bool,
    sheet: bool,
    sheet_cols: int,
    sheet_max: int,
    overwrite: bool,
    as_json: bool,
) -> None:
    """Draw each sample's grasps into OUT/<id>.png: jaw edges red, opening edges green, centre
    yellow (negatives: magenta jaws, grey opening), each line on a dark outline. With --preds:
    ground truth blue, each of the --top-k predictions green when score's rule counts it
    correct and red when not, its score and IoU in the caption."""
    from ..jobs.draw import DrawOptions
    from ..jobs.draw import draw as run

    opts = DrawOptions(
        data=data,
        out=out,
        src_fmt=src_fmt,
        read=read_opts,
        limit=limit,
        preds=preds,
        default_jaw=default_jaw,
        top_k=top_alias or top_k,
        iou_threshold=iou_threshold,
        angle_deg=angle_deg,
        iou_mode=iou_mode,
        failures_only=failures_only,
        negatives=not no_negatives,
        max_grasps=max_grasps,
        palette=palette,
        depth=depth,
        width=width,
        legend=legend,
        sheet=sheet,
        sheet_cols=sheet_cols,
        sheet_max=sheet_max,
        overwrite=overwrite,
    )
    with progress_of("drawing") as bar:
        rep = run(opts, bar)
    if as_json:
        echo_json(rep.to_dict())
    else:
        click.echo(
            printable(f"drew {len(rep.drawn)} sample(s) into {out}")
            + (" (+ contact_sheet.png)" if sheet else "")
        )
        if rep.correct is not None:
            click.echo(f"by score's rule: {rep.correct} correct, {rep.wrong} wrong")
        for n in rep.notes:
            say(f"note: {n}")
