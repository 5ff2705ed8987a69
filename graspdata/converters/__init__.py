"""The registry: every format graspdata reads and writes, ``detect()``, and ``read()`` /
``write()`` for any of them. Format modules are imported on first use.

Each format is one module that implements :class:`.protocol.Format` (its name, ``find``,
``sniff``, ``read_file``, ``write`` and its capabilities). Adding a format is exactly: write
the module ``graspdata/converters/<name>.py`` and add the line ``"<name>":
"graspdata.converters.<name>"`` to :data:`FORMATS`; the tests check that every registered
module satisfies the protocol.
"""

from __future__ import annotations

import importlib
import os
from collections import Counter
from collections.abc import Callable
from dataclasses import replace
from itertools import islice
from pathlib import Path
from typing import cast

from .. import workers
from ..dataset import Dataset, Sample
from ..errors import DataError, Skip, UsageError
from ..outputs import output_key
from .base import ReadOptions, WriteOptions, WriteReport, walk_skips
from .images import Listing, unplaced
from .protocol import Format

FORMATS: dict[str, str] = {
    "cornell": "graspdata.converters.cornell",
    "labelimg2": "graspdata.converters.labelimg2",
    "rolabelimg": "graspdata.converters.rolabelimg",
    "jacquard": "graspdata.converters.jacquard",
    "csv": "graspdata.converters.csv",
    "cvat": "graspdata.converters.cvat",
    "graspnet": "graspdata.converters.graspnet",
    "yolo-obb": "graspdata.converters.yolo_obb",
    "dota": "graspdata.converters.dota",
}

__all__ = [
    "FORMATS",
    "Format",
    "ReadOptions",
    "WriteOptions",
    "WriteReport",
    "detect",
    "get",
    "read",
    "write",
]


def get(name: str) -> Format:
    """The format module called ``name``."""
    if name not in FORMATS:
        raise UsageError(f"unknown format {name!r}; known: {', '.join(FORMATS)}")
    return cast(Format, importlib.import_module(FORMATS[name]))


def detect(path: Path, sniff_limit: int = 5) -> str:
    """The one format whose files are under ``path``; UsageError naming the candidates when
    there are several or none. Files are sniffed (a few per format), not just named."""
    return _detect(Path(path), sniff_limit)[0]


def _detect(path: Path, sniff_limit: int = 5) -> tuple[str, list[Path]]:
    """:func:`detect`, with the format's files (each ``find`` walks the tree once)."""
    if not path.exists():
        raise UsageError(f"{path}: no such file or folder")
    listed: dict = {}  # find function → its files (the XML formats share one)
    found: dict[str, list[Path]] = {}
    for name in FORMATS:
        mod = get(name)
        if mod.find not in listed:
            listed[mod.find] = mod.find(path)
        files = listed[mod.find]
        if files and any(mod.sniff(f) for f in files[:sniff_limit]):
            found[name] = files
    if {"labelimg2", "rolabelimg"} <= set(found):
        # Same files seen by both XML readers: the first 50 files whose objects show a dialect
        # decide (files without objects do not; with none deciding, LabelImg2).
        from .voc_read import dialect_of

        shown = (d for d in map(dialect_of, found["labelimg2"]) if d is not None)
        dialects = Counter(islice(shown, 50))
        found.pop("rolabelimg" if dialects["labelimg2"] >= dialects["rolabelimg"] else "labelimg2")
    if len(found) == 1:
        return next(iter(found.items()))
    if not found:
        raise UsageError(f"{path}: no annotation files of a known format ({', '.join(FORMATS)})")
    cands = ", ".join(f"{k} ({len(v)} files)" for k, v in found.items())
    raise UsageError(f"{path}: ambiguous, several formats found: {cands}; choose one with `fmt`")


def _read_chunk(args) -> list[tuple[list[Sample], list[Skip]]]:
    name, files, root, opts = args
    mod = get(name)
    return [mod.read_file(f, root, opts) for f in files]


def read(
    path: Path,
    fmt: str | None = None,
    opts: ReadOptions | None = None,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> Dataset:
    """Read every annotation file of format ``fmt`` (detected when None) under ``path``.

    Sample ids that repeat across folders are made unique by prefixing their folder relative
    to ``path``. Every file the walk leaves out is a Skip of 0 grasps (see ``base.walk``).
    Raises DataError for a file that cannot be read at all, UsageError when ``path`` holds no
    file of ``fmt`` and DataError when its files hold no sample, both saying what ``path``
    looks like. ``progress(done, total)``: annotation files read so far.
    """
    path = Path(path)
    if fmt is None:
        fmt, files = _detect(path)
    else:
        files = get(fmt).find(path)
    opts = opts or ReadOptions()
    if opts.listing is None:
        opts = replace(opts, listing=Listing())
    if not files:
        raise UsageError(f"{path}: no {fmt} annotation files; {_looks_like(path)}")
    root = path if path.is_dir() else path.parent
    if jobs > 1 and len(files) > 64:
        n = max(1, len(files) // (jobs * 4))
        chunks = [(fmt, files[i : i + n], root, opts) for i in range(0, len(files), n)]
        results = []
        with workers.pool(jobs) as ex:
            for part in ex.map(_read_chunk, chunks):
                results.extend(part)
                if progress is not None:
                    progress(len(results), len(files))
    else:
        mod, results = get(fmt), []
        for f in files:
            results.append(mod.read_file(f, root, opts))
            if progress is not None:
                progress(len(results), len(files))
    ds = Dataset(format=fmt, root=root)
    ds.skips.extend(walk_skips(path))
    for samples, skips in results:
        ds.samples.extend(samples)
        ds.skips.extend(skips)
    if not ds.samples:
        looks = _looks_like(path)
        raise DataError(
            f"no samples in {len(files)} {fmt} file(s) ({len(ds.skips)} records left out)"
            + ("" if looks == f"it looks like {fmt}" else f"; {looks}"),
            path,
        )
    _unique_ids(ds, root)
    return ds


def _looks_like(path: Path) -> str:
    """What :func:`detect` sees at ``path``, for an error message."""
    try:
        return f"it looks like {detect(path)}"
    except UsageError as e:
        return str(e).removeprefix(f"{path}: ")


def _unique_ids(ds: Dataset, root: Path) -> None:
    counts = Counter(s.id for s in ds.samples)
    if all(c == 1 for c in counts.values()):
        return
    renamed = []
    for s in ds.samples:
        if counts[s.id] > 1 and s.annotation is not None:
            # abspath, not resolve: a file reached through a linked folder stays under root
            rel = Path(os.path.abspath(s.annotation)).parent.relative_to(os.path.abspath(root))
            s = replace(s, id=f"{rel.as_posix()}/{s.id}")
        renamed.append(s)
    ds.samples = renamed
    dup = [k for k, v in Counter(s.id for s in ds.samples).items() if v > 1]
    if dup:
        raise DataError(f"sample id {dup[0]!r} appears more than once", root)


def write(ds: Dataset, out: Path, fmt: str, opts: WriteOptions | None = None) -> WriteReport:
    """Write ``ds`` in format ``fmt`` into the folder ``out`` (use ``outputs.staged_dir``).
    DataError, before anything is written, for two samples whose ids name one output path.
    With images copied or linked, a sample whose image file is missing is a Skip."""
    opts = opts or WriteOptions()
    if not (fmt == "cornell" and opts.naming == "cornell"):  # that naming renumbers
        _distinct_paths(ds)
    ds, missing = unplaced(ds, opts.images)
    rep = get(fmt).write(ds, Path(out), opts)
    rep.skips[:0] = missing
    return rep


def _distinct_paths(ds: Dataset) -> None:
    seen: dict[str, Sample] = {}
    for s in ds.samples:
        try:
            key = output_key(s.id)
        except DataError:
            continue  # the writer refuses or skips such an id itself, with its own message
        first = seen.setdefault(key, s)
        if first is not s:
            raise DataError(
                f"samples {first.id!r} ({first.annotation}) and {s.id!r} ({s.annotation}) "
                f"would both be written as {key!r}"
            )
