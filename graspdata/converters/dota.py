"""DOTA v1.0 / v1.5: ``labelTxt/<stem>.txt`` beside ``images/<stem>.png``, one object a line
``x1 y1 x2 y2 x3 y3 x4 y4 category difficult`` in pixels, after the optional header lines
``imagesource:<source>`` and ``gsd:<metres a pixel>``.

Corners are kept in file order: p0→p1 is the opening. ``difficult`` is a whole number
(``0`` where a line has only 9 values, as DOTA_devkit reads it); every value is kept, as
DOTA_devkit (``parse_dota_poly`` keeps the text) and mmrotate (``int()``, an object ignored
only above ``diff_thr`` = 100) keep it: the ``difficult`` data column says it is not 0, the
``difficulty`` column holds the value, written back as read. The category is the grasp name.
The header is kept in the sample's meta and written back.

The writer writes ``labelTxt/<id>.txt`` and the images in ``images/``; negatives are left out
(counted) unless the writing option ``negative_class`` names a category for them; whitespace
in a name becomes ``-`` (a note); grasps without a name are ``grasp``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..dataset import Dataset, Sample
from ..errors import Skip
from ..outputs import atomic_write_text, safe_join
from ..schema import GraspSet
from .base import ReadOptions, WriteOptions, WriteReport, head_lines, source_of, walk_files
from .imageinfo import image_size
from .images import LEFT_OUT, image_names, locate, place_file
from .quad_text import first_non_number, format_rows, numbered_lines, numbers, quad_problems

NAME = "dota"
# What the files hold (see .protocol.Format).
HOLDS_NEGATIVES = False  # unless the writing option negative_class names a category
HOLDS_NAMES = True  # the category
HOLDS_SCORES = False
HOLDS_QUADS = True
HOLDS_DEPTH = False
HOLDS_MASKS = False
HOLDS_EMPTY = True  # a file with no object lines
ANGLE_UNIT = None  # corners only
DATA = ("difficult", "difficulty")  # (N,) bool, (N,) int64
LABELS, IMAGES = "labelTxt", "images"
UNNAMED = "grasp"
PLACES = 10  # decimals of a written pixel value
HEADER = re.compile(r"(imagesource|gsd):(.*)")
COUNTS = "expected 9 or 10 (x1 y1 x2 y2 x3 y3 x4 y4 category difficult)"


# -- detection ----------------------------------------------------------------------------------
def _in_label_folder(path: Path) -> bool:
    return any(p.startswith(LABELS) for p in Path(os.path.abspath(path)).parts[:-1])


def find(root: Path) -> list[Path]:
    """Every ``*.txt`` in a ``labelTxt*`` folder (``labelTxt``, ``labelTxt-v1.5``, ...) at or
    under ``root``; a named file whatever its folder."""
    root = Path(root)
    files = walk_files(root, "*.txt")
    if root.is_file():
        return files
    return [f for f in files if _in_label_folder(f)]


def _is_object(text: str) -> bool:
    toks = text.split()
    return (
        len(toks) in (9, 10)
        and numbers(toks[:8]) is not None
        and numbers(toks[8:9]) is None
        and (len(toks) == 9 or isinstance(_difficulty(toks[9]), int))
    )


def sniff(path: Path) -> bool:
    """One of the first non-blank lines (up to 8) is an object: 8 numbers, a category that
    is not a number (so never a YOLO-OBB line) and an optional difficult flag; the others may
    be header or bad lines (reading reports the bad ones)."""
    return any(map(_is_object, head_lines(path) or []))


# -- reading ------------------------------------------------------------------------------------
def _difficulty(token: str) -> int | str:
    """The difficult value of a token (a whole number within int64, as mmrotate's ``int()``
    reads it), or why it is none."""
    try:
        v = int(token) if len(token) <= 20 else None
    except ValueError:
        v = None
    if v is None or not -(2**63) <= v < 2**63:
        return f"difficult must be a whole number within int64, not {token[:20]!r}"
    return v


def read_file(
    path: Path, root: Path | None = None, opts: ReadOptions | None = None
) -> tuple[list[Sample], list[Skip]]:
    """One sample per label file, its id the file's stem; a Skip per bad line."""
    path = Path(path)
    root = path.parent if root is None else Path(root)
    opts = opts or ReadOptions()
    header: dict[str, str] = {}
    rows: list[tuple[int, list[float], str, int]] = []
    skips: list[Skip] = []
    for n, body in numbered_lines(path):
        if m := HEADER.fullmatch(body):
            header[m.group(1)] = m.group(2).strip()
            continue
        toks = body.split()
        why = None
        vals = numbers(toks[:8])
        level = _difficulty(toks[9]) if len(toks) == 10 else 0
        if len(toks) not in (9, 10):
            why = f"{len(toks)} values, {COUNTS}"
        elif vals is None:
            why = f"non-numeric coordinate {first_non_number(toks[:8])}"
        elif isinstance(level, str):
            why = level
        if why is not None or vals is None or isinstance(level, str):
            skips.append(Skip(str(path), why or "", n))
            continue
        rows.append((n, vals, toks[8], level))
    corners = np.array([r[1] for r in rows], dtype=np.float64).reshape(-1, 4, 2)
    why_bad = quad_problems(corners)
    bad = why_bad != ""
    skips += [Skip(str(path), str(why_bad[i]), rows[i][0]) for i in np.flatnonzero(bad)]
    keep = ~bad
    level = np.array([r[3] for r in rows], dtype=np.int64)[keep]
    grasps = GraspSet.from_corners(
        corners[keep],
        name=np.array([r[2] for r in rows], dtype=object)[keep],
        data={"difficult": level != 0, "difficulty": level},
    )
    image, img_skip = locate(path, root, opts, image_names(path.stem))
    meta: dict = {"dota_header": header} if header else {}
    if img_skip is not None:
        skips.append(img_skip)
        meta[LEFT_OUT] = True
    sample = Sample(
        path.stem, grasps, image=image, annotation=path, size=image_size(image), meta=meta
    )
    return [sample], sorted(skips, key=lambda s: s.line or 0)


# -- writing ------------------------------------------------------------------------------------
def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """``labelTxt/<id>.txt`` per sample (LF), its image in ``images/``."""
    opts = opts or WriteOptions()
    out = Path(out)
    rep = WriteReport()
    spaced = 0
    for s in ds.samples:
        g, src = s.grasps, str(s.annotation or s.id)
        names = np.where(g.name == "", UNNAMED, g.name).astype(object)
        keep = g.label.copy()
        if opts.negative_class is not None:
            names[~keep] = opts.negative_class
            keep[:] = True
        elif (~keep).any():
            why = "negative grasps: not stored (the writing option negative_class names a class)"
            rep.skips.append(Skip(source_of(s, False), why, count=int((~keep).sum())))
        finite = np.isfinite(g.corners).all(axis=(1, 2))
        if (keep & ~finite).any():
            rep.skips.append(Skip(src, "non-finite corners", count=int((keep & ~finite).sum())))
        keep &= finite
        cats = [re.sub(r"\s+", "-", str(n).strip()) or UNNAMED for n in names[keep]]
        spaced += sum(c != str(n) for c, n in zip(cats, names[keep], strict=True))
        flags = _levels(g)
        head = "".join(f"{k}:{v}\n" for k, v in s.meta.get("dota_header", {}).items())
        body = "".join(
            f"{r} {c} {d}\n"
            for r, c, d in zip(
                format_rows(g.corners[keep].reshape(-1, 8), PLACES),
                cats,
                flags[keep].tolist(),
                strict=True,
            )
        )
        atomic_write_text(safe_join(out, f"{LABELS}/{s.id}.txt"), head + body)
        rep.files += 1
        rep.grasps += len(cats)
        if s.image is not None and opts.images != "none":
            dst = safe_join(out, f"{IMAGES}/{s.id}{Path(s.image).suffix}")
            rep.images += int(place_file(Path(s.image), dst, opts.images))
    if spaced:
        rep.notes.append(f"{spaced} grasp name(s) with whitespace written with '-' in its place")
    if any(np.isfinite(s.grasps.score).any() for s in ds.samples):
        rep.notes.append("grasp scores are not stored in DOTA label files")
    if any(s.depth is not None or s.mask is not None for s in ds.samples):
        rep.notes.append("depth and mask images are not part of the DOTA layout")
    return rep


def _levels(g: GraspSet) -> np.ndarray:
    """The difficult value of each grasp: the ``difficulty`` column where the grasp is
    ``difficult`` by both columns' account (a value read from DOTA), else 1 for ``difficult``
    (what the XML formats read from ``<difficult>``), else 0."""
    n = len(g)
    diff = g.data.get("difficult")
    flags = np.zeros(n, bool) if diff is None else np.asarray(diff).astype(bool)
    level = g.data.get("difficulty")
    raw = np.zeros(n, np.int64) if level is None else np.asarray(level, dtype=np.int64)
    return np.where(flags, np.where(raw != 0, raw, 1), 0)
