"""roLabelImg (cgvict) XML: reads both XML dialects, writes roLabelImg's (2-space indent,
``<type>`` first in each object, ``&#NNNN;`` for non-ASCII, filename without extension, angle
mod π). The shared reader and writer live in :mod:`graspdata.converters.voc_xml`."""

from __future__ import annotations

from pathlib import Path

from ..dataset import Dataset
from . import voc_xml
from .base import WriteOptions, WriteReport
from .voc_xml import dialect_of, find, read_file, sniff

NAME = "rolabelimg"

__all__ = ["NAME", "dialect_of", "find", "read_file", "sniff", "write"]


def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """One roLabelImg XML per sample in ``out`` (see docs/xml.md)."""
    return voc_xml.write(ds, out, opts, dialect=NAME)
