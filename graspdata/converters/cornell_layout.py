"""The Cornell folder layouts: which files make a sample.

``cornell``: ``pcdNNNNcpos.txt`` (positives), ``pcdNNNNcneg.txt`` (negatives),
``pcdNNNNr.png`` (image), ``pcdNNNNd.tiff`` (depth) side by side; ``ivalab``:
``<name>_annotations.txt`` beside ``<name>.png``; ``OCID``: ``Annotations/<name>.txt`` with
``rgb/<name>.png`` and ``depth/<name>.png``. Point clouds (``pcdNNNN.txt``) are never
annotation files.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import Skip
from ..imageio import DEPTH_EXTS, IMAGE_EXTS
from .base import ReadOptions, walk_files
from .images import locate, may_hold

_POS = re.compile(r"(.+)cpos\.txt")
_NEG = re.compile(r"(.+)cneg\.txt")
_IVALAB = re.compile(r"(.+)_annotations\.txt")
CLOUD_NAME = re.compile(r"pcd\d+\.txt")
CORNELL_ID = re.compile(r"pcd\d+")
CORNELL_SIZE = (640, 480)  # the loaders' assumption (GG-CNN / GR-ConvNet crop at it)


@dataclass(frozen=True)
class SampleFiles:
    """The files of one sample (None where it has no such file). ``layout``: "cornell",
    "ivalab" or "ocid"."""

    layout: str
    id: str
    image: Path | None
    depth: Path | None
    positives: Path | None
    negatives: Path | None


def _kind(path: Path) -> str | None:
    """Which layout a .txt file belongs to: "pos", "neg", "ivalab", "ocid" or None."""
    n = path.name
    if CLOUD_NAME.fullmatch(n):
        return None
    if _POS.fullmatch(n):
        return "pos"
    if _NEG.fullmatch(n):
        return "neg"
    if _IVALAB.fullmatch(n):
        return "ivalab"
    if path.parent.name == "Annotations" and (path.parent.parent / "rgb").is_dir():
        return "ocid"
    return None


def find(root: Path) -> list[Path]:
    """One key file per sample, sorted: ``*cpos.txt`` (or ``*cneg.txt`` where there is no
    cpos), ``*_annotations.txt``, and ``Annotations/*.txt`` beside an ``rgb/`` folder (OCID).
    Point clouds ``pcdNNNN.txt`` and editor backups are never listed."""
    keys: list[Path] = []
    negs: list[Path] = []
    pos_stems: set[tuple[Path, str]] = set()
    for p in walk_files(Path(root), "*.txt"):
        k = _kind(p)
        if k == "neg":
            negs.append(p)
            continue
        if k == "pos":
            pos_stems.add((p.parent, p.name[: -len("cpos.txt")]))
        if k is not None:
            keys.append(p)
    keys += [p for p in negs if (p.parent, p.name[: -len("cneg.txt")]) not in pos_stems]
    return sorted(keys)


def sample_files(
    path: Path, root: Path | None, opts: ReadOptions, skips: dict[str, Skip]
) -> SampleFiles:
    """The files of the sample whose key file (see :func:`find`) is ``path``: positives are
    the key itself (a ``cneg.txt`` key: its sibling ``cpos.txt``, where there is one),
    negatives the sibling ``cneg.txt`` of a ``cpos.txt`` key (or the ``cneg.txt`` key). In
    ``skips`` (by "image", "depth image") a Skip for a file found where it may not be read."""
    layout, sid, image, depth, neg = _layout(path, root, opts, skips)
    pos: Path | None = path
    if _NEG.fullmatch(path.name):
        sib = path.parent / f"{sid}cpos.txt"
        pos, neg = (sib if sib.is_file() else None), path
    return SampleFiles(layout, sid, image, depth, pos, neg)


def _layout(
    path: Path, root: Path | None, opts: ReadOptions, skips: dict[str, Skip]
) -> tuple[str, str, Path | None, Path | None, Path | None]:
    """(layout, sample id, image, depth, negatives file) for a key file; in ``skips`` (by
    "image", "depth image") a Skip for a file found where it may not be read."""
    n, d = path.name, path.parent

    def look(stem: str, exts: tuple[str, ...], folder: str | None = None, what: str = "image"):
        siblings = [folder] if folder else []
        found, skip = locate(path, root, opts, [stem + e for e in exts], siblings, what)
        if skip:
            skips[what] = skip
        return found

    k = _kind(path) or "pos"
    if k in ("pos", "neg"):
        stem = n[: -len("cpos.txt")]
        neg = f"{d}/{stem}cneg.txt"
        return (
            "cornell",
            stem,
            look(f"{stem}r", IMAGE_EXTS),
            look(f"{stem}d", DEPTH_EXTS, what="depth image"),
            Path(neg)
            if may_hold(opts, str(d), f"{stem}cneg.txt") and os.path.isfile(neg)
            else None,
        )
    if k == "ivalab":
        base = n[: -len("_annotations.txt")]
        sid = base[:-1] if base.endswith("r") and CORNELL_ID.fullmatch(base[:-1]) else base
        return (
            "ivalab",
            sid,
            look(base, IMAGE_EXTS),
            look(f"{sid}d", DEPTH_EXTS, what="depth image") if sid != base else None,
            None,
        )
    stem = path.stem
    return (
        "ocid",
        stem,
        look(stem, IMAGE_EXTS, "rgb"),
        look(stem, DEPTH_EXTS, "depth", "depth image"),
        None,
    )
