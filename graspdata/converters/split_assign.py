"""Which split (``train``, ``val``, ...) each sample is written to, for the formats whose
layout has splits (YOLO-OBB): from a CSV ``sample,split``, else a seeded random share in
``val``, else the split the sample was read from, else ``train``."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..dataset import Sample
from ..errors import DataError, UsageError
from .base import WriteOptions

DEFAULT = "train"
VAL = "val"


def read_split_csv(path: Path) -> dict[str, str]:
    """sample id → split name from a CSV with the header ``sample,split``."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            if not reader.fieldnames or not {"sample", "split"} <= set(reader.fieldnames):
                raise DataError("a split CSV needs a header with columns sample,split", path, 1)
            table: dict[str, str] = {}
            for row in reader:
                split = (row["split"] or "").strip()
                if not split:
                    raise DataError(f"sample {row['sample']!r}: empty split", path, reader.line_num)
                table[row["sample"]] = split
    except FileNotFoundError:
        raise UsageError(f"{path}: no such split CSV (`split_csv`)") from None
    except UnicodeDecodeError:
        raise DataError("not UTF-8 text", path) from None
    return table


def assign(samples: Sequence[Sample], opts: WriteOptions) -> list[str]:
    """The split of each sample (see the module docstring)."""
    if opts.split_csv is not None:
        table = read_split_csv(Path(opts.split_csv))
        lost = [s.id for s in samples if s.id not in table]
        if lost:
            raise DataError(
                f"{len(lost)} sample(s) have no split, e.g. {lost[0]!r}", opts.split_csv
            )
        return [table[s.id] for s in samples]
    if opts.split_fraction is not None:
        f = opts.split_fraction
        if not 0 <= f <= 1:
            raise UsageError(f"`split_fraction` must lie in [0, 1], not {f}")
        order = np.random.default_rng(opts.split_seed).permutation(len(samples))
        val = set(order[: round(f * len(samples))].tolist())
        return [VAL if i in val else DEFAULT for i in range(len(samples))]
    return [str(s.meta.get("split") or DEFAULT) for s in samples]
