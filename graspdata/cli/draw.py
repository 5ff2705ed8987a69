"""``graspdata draw``: grasps (and predictions) drawn on the images."""

from __future__ import annotations

from pathlib import Path

import click

from ..converters.base import ReadOptions
from .common import echo_json, handle_errors, json_option, progress_of, say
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
@click.option(
    "--default-jaw",
    type=click.FloatRange(0, min_open=True),
    default=None,
    help="With --preds: h = RATIO·w for predictions without h (GG-CNN uses 0.5).",
)
@click.option(
    "--top",
    type=click.IntRange(1),
    default=1,
    show_default=True,
    help="With --preds: how many of the best-scoring predictions to draw.",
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
    top: int,
    no_negatives: bool,
    sheet: bool,
    sheet_cols: int,
    sheet_max: int,
    overwrite: bool,
    as_json: bool,
) -> None:
    """Draw each sample's grasps into OUT/<id>.png: jaw edges red, opening edges green, centre
    yellow (negatives: magenta jaws, grey opening). With --preds: ground truth blue, the top
    predictions red, as in G-RCenterNet's Figure 9."""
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
        top=top,
        negatives=not no_negatives,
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
            f"drew {len(rep.drawn)} sample(s) into {out}"
            + (" (+ contact_sheet.png)" if sheet else "")
        )
        for n in rep.notes:
            say(f"note: {n}")
