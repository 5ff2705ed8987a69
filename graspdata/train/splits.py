"""Train / validation splits: image-wise or object-wise k-fold, reproducible from a seed.

Object ids come from a CSV mapping (columns ``sample,object``) or from a regular expression on
the sample id whose first group is the object (default: Jacquard's ``<scene>_<object>``).
Folds are ``np.array_split`` of a seeded permutation of the images (or of the sorted objects).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..dataset import Sample
from ..errors import DataError, UsageError

DEFAULT_OBJECT_REGEX = r"^\d+_(.+)$"


def object_ids(
    samples: Sequence[Sample], mapping: Path | None = None, regex: str = DEFAULT_OBJECT_REGEX
) -> list[str]:
    if mapping is not None:
        table = read_object_csv(Path(mapping))
        lost = [s.id for s in samples if s.id not in table]
        if lost:
            raise DataError(f"{len(lost)} samples have no object, e.g. {lost[0]!r}", mapping)
        return [table[s.id] for s in samples]
    try:
        pat = re.compile(regex)
    except re.error as e:
        raise UsageError(f"`object_regex` {regex!r}: {e}") from None
    out = []
    for s in samples:
        m = pat.search(s.id)
        if not m or not m.groups():
            raise UsageError(
                f"sample {s.id!r} does not match `object_regex` {regex!r} (its first group is "
                "the object id); give `objects` CSV with columns sample,object"
            )
        out.append(m.group(1))
    return out


def read_object_csv(path: Path) -> dict[str, str]:
    """sample id → object id from a CSV with the header ``sample,object``."""
    from ..converters.split_assign import read_mapping_csv

    return read_mapping_csv(path, "object", "objects")


def kfold(
    samples: Sequence[Sample],
    split: str,
    folds: int,
    fold: int,
    seed: int = 0,
    objects: list[str] | None = None,
) -> tuple[list[int], list[int]]:
    """(train indices, validation indices). ``split``: "image", "object" or "none"."""
    n = len(samples)
    if split == "none":
        return list(range(n)), []
    if folds < 2 or not 0 <= fold < folds:
        raise UsageError(f"`fold` must be in 0..{folds - 1} and `folds` ≥ 2")
    rng = np.random.default_rng(seed)
    if split == "image":
        if n < folds:
            raise UsageError(f"{n} images cannot make {folds} folds")
        val = np.array_split(rng.permutation(n), folds)[fold]
    elif split == "object":
        if objects is None:
            raise ValueError("object split needs object ids")
        uniq = sorted(set(objects))
        if len(uniq) < folds:
            raise UsageError(f"{len(uniq)} objects cannot make {folds} folds")
        chosen = {uniq[i] for i in np.array_split(rng.permutation(len(uniq)), folds)[fold]}
        val = np.array([i for i, o in enumerate(objects) if o in chosen], dtype=np.int64)
    else:
        raise UsageError(f"unknown split {split!r}; known: image, object, none")
    vset = set(val.tolist())
    return [i for i in range(n) if i not in vset], sorted(vset)
