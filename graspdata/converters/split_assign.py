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
from .base import WriteOptions, not_utf8

DEFAULT = "train"
VAL = "val"


def read_mapping_csv(path: Path, column: str, option: str) -> dict[str, str]:
    """sample id → ``column`` from a CSV with the header ``sample,<column>`` (the file of
    ``option``, named when it is missing). A DataError naming the file and line, never a
    traceback, for an empty file, a missing column, a row with too few or too many fields, an
    empty cell, one sample given two values, bytes that are not UTF-8 or a field over the csv
    module's size limit."""
    want = ("sample", column)
    table: dict[str, str] = {}
    first: dict[str, int] = {}
    reader = None
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            if not reader.fieldnames or not set(want) <= set(reader.fieldnames):
                raise DataError(f"needs a header with columns {','.join(want)}", path, 1)
            for row in reader:
                line = reader.line_num
                extra = row.pop(None, None)  # type: ignore[call-overload]
                if extra or None in row.values():
                    n = sum(v is not None for v in row.values()) + len(extra or ())
                    raise DataError(
                        f"{n} field{'s' * (n != 1)}; the header has {len(reader.fieldnames)}",
                        path,
                        line,
                    )
                sample, value = row["sample"], row[column].strip()
                if not sample or not value:
                    raise DataError(f"empty {'sample' if not sample else column}", path, line)
                if table.get(sample, value) != value:
                    raise DataError(
                        f"sample {sample!r} given twice ({column} {table[sample]!r} on line "
                        f"{first[sample]}, {value!r} here)",
                        path,
                        line,
                    )
                table[sample] = value
                first.setdefault(sample, line)
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file (`{option}`)") from None
    except UnicodeDecodeError:
        raise not_utf8(path) from None
    except csv.Error as e:
        at = None if reader is None else reader.line_num + 1  # where the failing record starts
        raise DataError(f"not a readable CSV record ({e})", path, at) from None
    except OSError as e:
        raise DataError(f"cannot read the file: {e.strerror or e}", path) from None
    return table


def read_split_csv(path: Path) -> dict[str, str]:
    """sample id → split name from a CSV with the header ``sample,split``."""
    return read_mapping_csv(path, "split", "split_csv")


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
