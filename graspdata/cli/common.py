"""What every command shares: error handling with exit codes, JSON output, report printing."""

from __future__ import annotations

import contextlib
import functools
import json
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import click

from ..errors import GraspdataError, Interrupted, UsageError, from_os_error
from ..jobs import loss_reasons, reason_key
from .progress import Bar, wanted

EXIT_OK, EXIT_DATA, EXIT_USAGE = 0, 1, 2


# Optional dependencies: the extra of pyproject.toml that installs each.
_EXTRAS = {
    "torch": "train",
    "onnx": "onnx",
    "onnxruntime": "onnx",
    "matplotlib": "plots",
    "supervision": "supervision",
    "tensorboard": "tensorboard",
}


def handle_errors(fn: Callable) -> Callable:
    """Turn graspdata errors into one `error:` line on stderr and the documented exit code:
    1 for data errors, 2 for usage errors; an OSError becomes one of these (see
    :func:`~graspdata.errors.from_os_error`). SIGINT / SIGTERM end the command through
    :class:`~graspdata.errors.Interrupted` (staging folders are removed on the way out), exit
    130 / 143. Other exceptions are bugs and keep their traceback."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        with _signals_raise():
            try:
                res = fn(*args, **kwargs)
                say(f"took {time.perf_counter() - t0:.2f} s", level=1)
                return res
            except ModuleNotFoundError as e:
                extra = _EXTRAS.get((e.name or "").split(".")[0])
                if extra is None:
                    raise
                err = UsageError(
                    f"this command needs {e.name}, which is not installed: pip install "
                    f"'graspdata[{extra}]' (from a checkout: pip install -e '.[{extra}]')"
                )
            except OSError as e:
                err = from_os_error(e)
            except ValueError as e:
                if "null byte" not in str(e):  # a path with a NUL: os.* raise ValueError
                    raise
                err = UsageError("a path contains a NUL character")
            except GraspdataError as e:
                err = e
            except (KeyboardInterrupt, Interrupted) as e:
                signum = getattr(e, "signum", signal.SIGINT)
                click.echo(f"error: interrupted ({signal.Signals(signum).name})", err=True)
                sys.exit(128 + signum)
        click.echo(f"error: {printable(flag_text(str(err)))}", err=True)
        sys.exit(EXIT_USAGE if isinstance(err, UsageError) else EXIT_DATA)

    return wrapper


def _raise_interrupted(signum: int, frame) -> None:
    raise Interrupted(signum)


@contextlib.contextmanager
def _signals_raise() -> Iterator[None]:
    """While the command runs, SIGINT and SIGTERM raise Interrupted in the main thread (the
    previous handlers come back afterwards). Elsewhere than the main thread: nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


_OUTPUT = "graspdata.output"  # click ctx.meta key (shared by the group and its commands)


def _remember(key: str):
    def store(ctx: click.Context, param: click.Parameter, value) -> None:
        if value is not None and (value or key == "progress"):  # unset: keep the group's
            ctx.meta.setdefault(_OUTPUT, {})[key] = value

    return store


def output_options() -> list[click.Option]:
    """-q / -v / --progress: on the group and (through :func:`add_output_options`) on every
    command; they only record themselves in the click context."""
    return [
        click.Option(
            ["-q", "--quiet"],
            is_flag=True,
            expose_value=False,
            callback=_remember("quiet"),
            help="Print only errors and the result.",
        ),
        click.Option(
            ["-v", "--verbose"],
            is_flag=True,
            expose_value=False,
            callback=_remember("verbose"),
            help="Also print timings and per-file detail (every skipped record).",
        ),
        click.Option(
            ["--progress/--no-progress"],
            default=None,
            expose_value=False,
            callback=_remember("progress"),
            help="Progress bar on stderr [default: when stderr is a terminal].",
        ),
    ]


def add_output_options(cmd: click.Command) -> click.Command:
    """Give ``cmd`` (and a group's sub-commands) the options of :func:`output_options`,
    once."""
    if isinstance(cmd, click.Group):
        for sub in cmd.commands.values():
            add_output_options(sub)
    if not any(p.name == "quiet" for p in cmd.params):
        cmd.params.extend(output_options())
    return cmd


def _output() -> dict:
    ctx = click.get_current_context(silent=True)
    return {} if ctx is None else ctx.meta.get(_OUTPUT, {})


def verbosity() -> int:
    """-1 with -q, 1 with -v, else 0 (-q wins)."""
    out = _output()
    return -1 if out.get("quiet") else 1 if out.get("verbose") else 0


def say(message: str, level: int = 0) -> None:
    """``message`` (:func:`flag_text`, :func:`printable`) on stderr when the verbosity is at
    least ``level`` (0: not with -q; 1: only with -v)."""
    if verbosity() >= level:
        click.echo(printable(flag_text(message)), err=True)


@contextlib.contextmanager
def progress_of(label: str, transient: bool = False) -> Iterator[Bar]:
    """The command's progress bar (a job's ``progress`` callback) for a block, its line ended
    when the block ends; drawn only where :func:`~graspdata.cli.progress.wanted` and not -q."""
    bar = Bar(label, verbosity() >= 0 and wanted(_output().get("progress")), transient)
    try:
        yield bar
    finally:
        bar.close()


def skip_lines(skips, verbose: bool | None = None, examples: int = 2) -> list[str]:
    """Skipped records, one line per reason (records, grasps lost, the first ``examples``
    files), reasons that differ only in a name, path or number counted as one; every
    record, one a line, when ``verbose`` (default: -v given). Names are :func:`printable`."""
    if verbose is None:
        verbose = verbosity() > 0
    if verbose:
        return [
            f"  {printable(flag_text(str(s)))}" + (f" ({s.count} grasps)" if s.count != 1 else "")
            for s in skips
        ]
    by: dict[str, list] = {}
    for s in skips:
        by.setdefault(reason_key(s.reason), []).append(s)
    lines = []
    for group in sorted(by.values(), key=lambda g: -len(g)):
        grasps = sum(s.count for s in group)
        where = [s.file if s.line is None else f"{s.file}:{s.line}" for s in group]
        seen = list(dict.fromkeys(where))
        eg = ", ".join(seen[:examples]) + (", ..." if len(seen) > examples else "")
        alike = all(s.reason == group[0].reason for s in group)
        reason = group[0].reason + ("" if alike else " (the first of these)")
        line = f"{len(group):5d} record(s), {grasps} grasp(s): {flag_text(reason)} (e.g. {eg})"
        lines.append("  " + printable(line))
    return lines


def loss_line(read: int, lost: int, skips) -> str | None:
    """The one warning line ``-q`` still prints when grasps were left out ("145 of 378
    grasps not written: negative grasps, ..."): the reasons that lost most grasps first."""
    if lost <= 0:
        return None
    top = [flag_text(r) for r, _ in loss_reasons(skips)]
    why = "; ".join(top[:2]) + ("; ..." if len(top) > 2 else "")
    return printable(f"warning: {lost} of {read} grasps not written: {why}")


def printable(text: str) -> str:
    """``text`` with line breaks and other control characters escaped (``\\n``, ``\\x1b``),
    so that no file name or id in a message can forge a line of output."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def echo_json(obj: Any) -> None:
    click.echo(json.dumps(obj, indent=2, default=str))


json_option = click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
jobs_option = click.option(
    "-j",
    "--jobs",
    type=click.IntRange(1),
    default=1,
    show_default=True,
    help="Worker processes.",
)
strict_option = click.option(
    "--strict", is_flag=True, help="Fail (exit 1, nothing written) if any record is skipped."
)


#: Library messages name the option that gets past them as a keyword in backticks
#: (`overwrite=True`, `angle_unit='deg'`, `object_regex`); the CLI shows its flag instead.
FLAGS = {
    "allow_outside_images": "--allow-outside-images",
    "angle_unit": "--angle-unit",
    "backbone_weights": "--backbone-weights",
    "classes": "--classes",
    "default_jaw": "--default-jaw",
    "extrinsics": "--extrinsics",
    "failures_only": "--failures-only",
    "fmt": "--from",
    "fold": "--fold",
    "folds": "--folds",
    "ignore_unknown": "--ignore-unknown",
    "images_dir": "--images-dir",
    "intrinsics": "--intrinsics",
    "lr": "--lr",
    "negative_class": "--negative-class",
    "object_regex": "--object-regex",
    "objects": "--objects",
    "overwrite": "--overwrite",
    "per_image": "--per-image",
    "preds": "--preds",
    "resume": "--resume",
    "split_csv": "--splits",
    "split_fraction": "--split-fraction",
    "strict": "--strict",
    "tolerance": "--tolerance",
}
_KEYWORD = re.compile(r"`(\w+)(?:=([^`]*))?`")


def flag_text(text: str) -> str:
    """``text`` (a library message) with each backticked keyword of FLAGS as its flag:
    `overwrite=True` → --overwrite, `angle_unit='deg'` → --angle-unit deg, `fold` → --fold."""

    def flag(m: re.Match) -> str:
        name, value = m.groups()
        if name not in FLAGS:
            return m.group(0)
        if value is None or value == "True":
            return FLAGS[name]
        return f"{FLAGS[name]} {value.strip(chr(39))}"

    return _KEYWORD.sub(flag, text)


def outside_hint(skips) -> str | None:
    """The CLI's hint for skips of images outside the dataset folder, or None."""
    from ..converters.images import OUTSIDE

    if any(OUTSIDE in s.reason for s in skips):
        return "hint: --allow-outside-images reads them, --images-dir DIR allows one more folder"
    return None


def _with_options(fn: Callable, options: list[Callable]) -> Callable:
    """``fn`` decorated by ``options``, shown in ``--help`` in the order listed."""
    for option in reversed(options):
        fn = option(fn)
    return fn


def read_options(fn: Callable) -> Callable:
    """The reading options of every command that reads a dataset; the command receives them
    as one ``read_opts`` (a :class:`~graspdata.converters.base.ReadOptions`)."""
    from ..converters.base import ReadOptions

    @functools.wraps(fn)
    def wrapper(
        *args,
        angle_unit,
        opening_edge,
        bndbox,
        cornell_edge,
        images_dir,
        allow_outside_images,
        **kwargs,
    ):
        ro = ReadOptions(
            angle_unit=angle_unit,
            opening_edge=opening_edge,
            bndbox=bndbox,
            cornell_edge=cornell_edge,
            images_dir=images_dir,
            allow_outside_images=allow_outside_images,
        )
        return fn(*args, read_opts=ro, **kwargs)

    options = [
        click.option(
            "--angle-unit",
            type=click.Choice(["rad", "deg"]),
            default="rad",
            show_default=True,
            help="Unit of the XML <angle> values read (the tools write radians).",
        ),
        click.option(
            "--opening-edge",
            type=click.Choice(["w", "h"]),
            default="w",
            show_default=True,
            help="XML edge the annotator drew along the gripper opening (h: swap w/h, turn θ 90°).",
        ),
        click.option(
            "--bndbox",
            type=click.Choice(["grasp", "skip"]),
            default="grasp",
            show_default=True,
            help="Axis-aligned XML <bndbox> objects: read as θ = 0 grasps, or skip them (counted).",
        ),
        click.option(
            "--cornell-edge",
            type=click.Choice(["first", "literal"]),
            default="first",
            show_default=True,
            help="Cornell: first edge = gripper opening (GG-CNN, GR-ConvNet), or the Cornell "
            "readme's literal reading (first edge = a jaw plate).",
        ),
        click.option(
            "--images-dir",
            type=click.Path(exists=True, file_okay=False, path_type=Path),
            help="Also look for images (and depth, mask) in DIR, after the usual places "
            "(docs/images.md).",
        ),
        click.option(
            "--allow-outside-images",
            is_flag=True,
            help="Read images that lie (or whose symlinks point) outside the dataset folder "
            "and --images-dir.",
        ),
    ]
    return _with_options(wrapper, options)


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


def rule_options(fn: Callable) -> Callable:
    """The scoring rule of :func:`graspdata.scoring.score`, the same flags and help in every
    command that judges predictions: ``iou_threshold``, ``angle_deg``, ``top_k`` (None for
    'all'), ``iou_mode`` and ``default_jaw``."""
    from .. import scoring
    from ..iou import IOU_MODES

    options = [
        click.option(
            "--iou",
            "iou_threshold",
            type=click.FloatRange(0, 1, max_open=True),
            default=scoring.IOU_THRESHOLD,
            show_default=True,
            help="A prediction is correct when its IoU with a positive ground truth is above "
            "this (strictly).",
        ),
        click.option(
            "--angle",
            "angle_deg",
            type=click.FloatRange(0, 90),
            default=30.0,
            show_default=True,
            help="... and its angle differs from that ground truth's by at most this many "
            "degrees (mod 180°, inclusive).",
        ),
        click.option(
            "--top-k",
            default="1",
            show_default=True,
            metavar="K|all",
            callback=_top_k,
            help="An image is correct when any of its K best-scored predictions is ('all': "
            "any); pictures show these K. Without scores, file order ranks.",
        ),
        click.option(
            "--iou-mode",
            type=click.Choice(IOU_MODES),
            default="exact",
            show_default=True,
            help="exact: polygon IoU. raster: count integer pixel points inside or on each "
            "rectangle from 0 up, as the GG-CNN / GR-ConvNet evaluation does (for comparing "
            "with their numbers).",
        ),
        click.option(
            "--default-jaw",
            type=click.FloatRange(0, min_open=True),
            metavar="RATIO",
            help="Predictions may omit h: use h = RATIO·w (the GG-CNN family uses 0.5).",
        ),
    ]
    return _with_options(fn, options)


def pred_options(fn: Callable) -> Callable:
    """How a predictions argument is read and matched: ``pred_format`` and
    ``ignore_unknown``."""
    from .. import converters

    options = [
        click.option(
            "--pred-format",
            type=click.Choice(["json", "maps", *converters.FORMATS]),
            help="Format of the predictions (default: json for a .json file, maps for .npz "
            "output maps of the GG-CNN family, else detected like a dataset).",
        ),
        click.option(
            "--ignore-unknown",
            is_flag=True,
            help="Warn about (instead of failing on) predictions for images not in the ground "
            "truth.",
        ),
    ]
    return _with_options(fn, options)


def parse_crop(value: str | None) -> tuple[int, int] | None:
    """``--crop WIDTHxHEIGHT`` or ``SIDE`` as (width, height); UsageError otherwise."""
    if value is None:
        return None
    try:
        parts = [int(v) for v in value.lower().split("x")]
    except ValueError:
        parts = []
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2 or min(parts) < 1:
        raise UsageError(f"--crop: expected WIDTHxHEIGHT or SIDE in pixels, got {value!r}")
    return parts[0], parts[1]
