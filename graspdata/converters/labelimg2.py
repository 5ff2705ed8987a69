"""LabelImg2 (chinakook) XML: reads both XML dialects, writes LabelImg2's (TAB indent,
``<extra/>`` after each box, raw UTF-8, angle mod 2π) plus ``<type>`` so roLabelImg loads it
too. The shared reader and writer live in :mod:`graspdata.converters.voc_xml`."""

from __future__ import annotations

from pathlib import Path

from ..dataset import Dataset
from . import voc_xml
from .base import WriteOptions, WriteReport
from .voc_xml import dialect_of, find, read_file, sniff

NAME = "labelimg2"

__all__ = ["NAME", "dialect_of", "find", "read_file", "sniff", "write"]


def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """One LabelImg2 XML per sample in ``out`` (see docs/xml.md)."""
    return voc_xml.write(ds, out, opts, dialect=NAME)
