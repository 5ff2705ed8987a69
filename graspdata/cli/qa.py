"""``graspdata stats`` and ``validate``: look at a dataset before trusting it."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click

from .. import converters
from ..converters.base import ReadOptions
from .common import (
    EXIT_DATA,
    echo_json,
    flag_text,
    handle_errors,
    jobs_option,
    json_option,
    outside_hint,
    printable,
    progress_of,
    read_options,
    say,
    skip_lines,
    verbosity,
)


def data_options(fn):
    """--from and the reading options every QA command shares."""
    fn = read_options(fn)
    return click.option(
        "--from",
        "src_fmt",
        type=click.Choice(list(converters.FORMATS)),
        help="Format of DATA (default: detected).",
    )(fn)


@click.command()
@click.argument("data", type=click.Path(exists=True, path_type=Path))
@data_options
@click.option(
    "--plot",
    "plot_dir",
    type=click.Path(file_okay=False, path_type=Path),
    metavar="DIR",
    help="Also write the plots (θ rose, w against h, centres, grasps per image) as PNGs into "
    "DIR (needs the plots extra).",
)
@jobs_option
@json_option
@handle_errors
def stats(
    data: Path,
    src_fmt: str | None,
    plot_dir: Path | None,
    read_opts: ReadOptions,
    jobs: int,
    as_json: bool,
) -> None:
    """Summarise DATA: samples, grasps per sample, positives / negatives, w, h and θ
    distributions (terminal histograms), how far quads are from rectangles, what the reader
    skipped."""
    from ..outputs import check_not_input
    from ..qa import render_histogram
    from ..qa import stats as compute

    if plot_dir is not None:
        check_not_input(plot_dir, data, read_opts.images_dir)
    with progress_of("reading") as bar:
        ds = converters.read(data, src_fmt, read_opts, jobs, progress=bar)
    st = compute(ds)
    st["path"] = str(data)
    if plot_dir is not None:
        from ..plots import dataset_plots, write_plots

        written = write_plots(dataset_plots(ds), plot_dir)
        click.echo(printable(f"wrote {len(written)} plots into {plot_dir}"), err=True)
    if as_json:
        echo_json(st)
        return
    per = st["grasps_per_sample"]
    counts = (
        f"samples {st['samples']}  grasps {st['grasps']}  positive {st['positives']}  "
        f"negative {st['negatives']}"
    )
    if verbosity() < 0:
        click.echo(printable(f"{data} ({st['format']}): {counts}"))
        return
    lines = [
        printable(f"{data} ({st['format']})"),
        f"  {counts}",
        f"  grasps per sample: min {per['min']}  median {per['median']:g}  max {per['max']}"
        f"  (samples without grasps: {st['samples_without_grasps']})",
        f"  images {st['images']['with_image']}  depth {st['images']['with_depth']}  sizes "
        + (", ".join(f"{k} ({v})" for k, v in st["images"]["sizes"].items()) or "unknown"),
    ]
    for key, title, fmt in (
        ("w", "w: opening (px)", "{:8.1f}"),
        ("h", "h: jaw (px)", "{:8.1f}"),
        ("theta", "θ (degrees here; stored as radians in [0, π))", "{:8.1f}"),
        ("non_rectangularity", "distance from a rectangle (px)", "{:8.3f}"),
    ):
        s = st["theta_deg"] if key == "theta" else st[key]
        lines.append("")
        if not s.get("n"):
            lines.append(f"{title}: no values")
            continue
        lines.append(
            f"{title}: median {s['median']:.3g}  mean {s['mean']:.3g}  "
            f"min {s['min']:.3g}  max {s['max']:.3g}"
        )
        hist = st[key]["histogram"]
        if key == "theta":  # degrees read better on a terminal: 15° bins
            hist = {**st["theta"]["histogram"], "edges": [e * 180 / math.pi for e in hist["edges"]]}
        lines.extend(render_histogram(hist, fmt=fmt))
    if st["non_rectangularity"].get("n"):
        lines.append(
            f"  quads more than 1 px from a rectangle: {st['non_rectangularity']['over_1px']}"
        )
    sk = st["skipped"]
    lines.append("")
    lines.append(f"skipped by the reader: {sk['records']} record(s), {sk['grasps']} grasp(s)")
    lines.extend(skip_lines(ds.skips))
    hint = outside_hint(ds.skips)
    if hint:
        lines.append(hint)
    click.echo("\n".join(lines))


@click.command()
@click.argument("data", type=click.Path(exists=True, path_type=Path))
@data_options
@click.option(
    "--tolerance",
    type=click.FloatRange(0),
    default=2.0,
    show_default=True,
    help="PX a kept quad may be from a rectangle before it is reported.",
)
@click.option(
    "--decode", is_flag=True, help="Decode every image (default: read image headers only)."
)
@click.option(
    "--fail-on",
    type=click.Choice(["error", "warning"]),
    default="error",
    show_default=True,
    help="Lowest level that makes the exit status 1.",
)
@json_option
@handle_errors
def validate(
    data: Path,
    src_fmt: str | None,
    read_opts: ReadOptions,
    tolerance: float,
    decode: bool,
    fail_on: str,
    as_json: bool,
) -> None:
    """List every problem in DATA with its file (and line): unreadable files or images,
    skipped records, centres outside the image, degenerate grasps, quads far from a
    rectangle, duplicates, w/h swapped against the majority, angles that look like the other
    unit. Exit 1 when anything at error level (or --fail-on level) is found."""
    from ..qa import CODES, ERROR, WARNING, count_levels, read_for_validation
    from ..qa import validate as check

    with progress_of("reading") as bar:
        ds, problems = read_for_validation(data, src_fmt, read_opts, bar)
    problems += check(ds, tolerance, decode, read_opts.angle_unit)
    counts = count_levels(problems)
    failed = counts[ERROR] > 0 or (fail_on == WARNING and counts[WARNING] > 0)
    if as_json:
        echo_json(
            {
                "path": str(data),
                "format": ds.format,
                "samples": len(ds),
                "errors": counts[ERROR],
                "warnings": counts[WARNING],
                "problems": [{**p.to_dict(), "message": flag_text(p.message)} for p in problems],
                "codes": {code: flag_text(text) for code, text in CODES.items()},
            }
        )
    else:
        for p in problems:
            if p.level == ERROR or verbosity() >= 0:
                click.echo(printable(flag_text(str(p))))
        hint = outside_hint(ds.skips)
        if hint:
            say(hint)
        click.echo(
            printable(f"{data} ({ds.format}): ") + f"{len(ds)} samples, {counts[ERROR]} error(s), "
            f"{counts[WARNING]} warning(s)",
            err=bool(problems),
        )
    if failed:
        sys.exit(EXIT_DATA)
