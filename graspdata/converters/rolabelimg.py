"""roLabelImg (cgvict) XML: reads both XML dialects, writes roLabelImg's (2-space indent,
``<type>`` first in each object, ``&#NNNN;`` for non-ASCII, filename without extension, angle
mod π). The shared reader and writer live in :mod:`.voc_read` and :mod:`.voc_write`."""

from __future__ import annotations

from pathlib import Path

from ..dataset import Dataset, Sample
from ..errors import Skip
from . import voc_read, voc_write
from .base import ReadOptions, WriteOptions, WriteReport
from .voc_read import dialect_of, find, sniff
from .voc_write import (
    ANGLE_UNIT,
    DATA,
    HOLDS_DEPTH,
    HOLDS_EMPTY,
    HOLDS_MASKS,
    HOLDS_NAMES,
    HOLDS_NEGATIVES,
    HOLDS_QUADS,
    HOLDS_SCORES,
)

NAME = "rolabelimg"

__all__ = [
    "ANGLE_UNIT",
    "DATA",
    "HOLDS_DEPTH",
    "HOLDS_EMPTY",
    "HOLDS_MASKS",
    "HOLDS_NAMES",
    "HOLDS_NEGATIVES",
    "HOLDS_QUADS",
    "HOLDS_SCORES",
    "NAME",
    "dialect_of",
    "find",
    "read_file",
    "sniff",
    "write",
]


def read_file(
    path: Path, root: Path | None = None, opts: ReadOptions | None = None
) -> tuple[list[Sample], list[Skip]]:
    """One XML file of either dialect; a file without objects reads as this dialect."""
    return voc_read.read_file(path, root, opts, dialect=NAME)


def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """One roLabelImg XML per sample in ``out`` (see docs/xml.md)."""
    return voc_write.write(ds, out, opts, dialect=NAME)
