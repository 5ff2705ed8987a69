"""Training the reference G-RCenterNet on a dataset (``graspdata train``): read, split into
training and validation, prepare the run folder, train (:mod:`graspdata.train.loop`)."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import converters
from ..converters.base import ReadOptions
from ..dataset import Dataset
from ..errors import DataError, UsageError
from ..outputs import check_not_input, check_parents
from . import Progress, as_paths


@dataclass(frozen=True)
class TrainOptions:
    """``config``: fields of the ``preset`` to replace (:func:`graspdata.train.presets.preset`;
    None values keep the preset's). Validation: ``val_data`` (read as ``val_from``) when given,
    else fold ``fold`` of a ``folds``-fold ``split`` of ``data`` ("image", "object": objects
    from the ``objects`` CSV, else group 1 of ``object_regex`` on the sample id; "none")."""

    data: Path
    out: Path
    fmt: str | None = None
    preset: str = "paper"
    config: dict[str, Any] = field(default_factory=dict)
    split: str = "image"
    folds: int = 5
    fold: int = 0
    objects: Path | None = None
    object_regex: str = r"^\d+_(.+)$"
    val_data: Path | None = None
    val_from: str | None = None
    resume: bool = False
    overwrite: bool = False
    read: ReadOptions = field(default_factory=ReadOptions)

    def __post_init__(self) -> None:
        as_paths(self, "data", "out", "objects", "val_data")


@dataclass
class TrainReport:
    """The run's summary, as written to its log.json (best accuracy, epochs, time)."""

    summary: dict

    def to_dict(self) -> dict:
        return self.summary


def train(
    opts: TrainOptions, notify: Callable[[str], None] | None = None, progress: Progress = None
) -> TrainReport:
    """Train into the run folder ``opts.out``. ``notify(line)``: what was read (said once
    under torchrun) and each epoch's row (None: stderr); ``progress(done, total)``: images
    decoded up front, then the steps of each epoch."""
    check_parents(opts.out)  # before torch and the reading, not after them
    # only the run's own files are replaced in --out, so it may hold other things
    check_not_input(opts.out, opts.data, opts.val_data, opts.objects, opts.read.images_dir)
    from ..train.loop import prepare_out, stderr
    from ..train.loop import train as run
    from ..train.presets import preset as make_preset
    from ..train.splits import kfold, object_ids

    try:
        cfg = make_preset(opts.preset, **opts.config)
    except TypeError as e:
        raise UsageError(str(e)) from None
    ds = _read(opts.data, opts.fmt, "training", opts.read, notify)
    if opts.val_data is not None:
        val = _read(opts.val_data, opts.val_from, "validation", opts.read, notify)
        train_s, val_s = ds.samples, val.samples
    else:
        objs = None
        if opts.split == "object":
            objs = object_ids(ds.samples, opts.objects, opts.object_regex)
        tr, va = kfold(ds.samples, opts.split, opts.folds, opts.fold, cfg.seed, objs)
        train_s, val_s = [ds.samples[i] for i in tr], [ds.samples[i] for i in va]
    prepare_out(opts.out, opts.resume, opts.overwrite)
    log = stderr if notify is None else notify
    return TrainReport(run(train_s, val_s, cfg, opts.out, opts.resume, log=log, progress=progress))


def _read(path: Path, fmt: str | None, what: str, read_opts: ReadOptions, notify) -> Dataset:
    ds = converters.read(path, fmt, read_opts)
    if not ds.samples:
        raise DataError(f"no samples found in the {what} data", path)
    msg = f"{what}: {len(ds)} samples, {ds.n_grasps} grasps ({ds.format})"
    if ds.skips:
        msg += f"; {ds.n_skipped} records skipped, e.g. {ds.skips[0]}"
    if notify is not None and os.environ.get("RANK", "0") == "0":  # under torchrun, say it once
        notify(msg)
    return ds
