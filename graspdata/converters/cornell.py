"""Cornell grasping rectangles: ``pcdNNNNcpos.txt`` / ``pcdNNNNcneg.txt``, and the same
4-lines-per-rectangle protocol under ivalab's (``*_annotations.txt``) and OCID_grasp's
(``Annotations/*.txt``) names.

Each rectangle is four lines ``x y`` (its corners, kept in file order). Blank lines are dropped
before grouping (GG-CNN's reader would shift every later rectangle). A group with a NaN, a
non-numeric token, a wrong token count, a truncated end or a zero width/height/area is skipped
and reported. ``cornell_edge="literal"`` reads the Cornell readme's way (the first edge is a
jaw plate) by rolling the corners one place, so the kept first edge is the opening.

The writer writes the kept corners; ``naming="cornell"`` lays the output out for the GG-CNN /
GR-ConvNet loaders (``ROOT/01/pcdNNNN{cpos.txt,r.png,d.tiff}`` and ``mapping.csv``), re-encoding
images to 8-bit RGB PNG and depth to uncompressed float32 TIFF where the source is not already.
It cannot convert depth units: values are kept as they are, only the dtype becomes float32.

The text format is :mod:`.cornell_text`, which files make a sample :mod:`.cornell_layout`, the
re-encoding of images :mod:`.cornell_images`.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

from ..dataset import Dataset, Sample
from ..errors import Skip, UsageError
from ..outputs import is_plain, safe_join, write_new
from ..schema import GraspSet
from .base import ReadOptions, WriteOptions, WriteReport, head_lines
from .cornell_images import place_depth, place_image
from .cornell_layout import CORNELL_ID, CORNELL_SIZE, find, sample_files
from .cornell_text import PAIR, Rectangles, format_many, read_corners
from .imageinfo import read_header
from .images import IMAGE_MODES, LEFT_OUT

NAME = "cornell"
# What the files hold (see .protocol.Format).
HOLDS_NEGATIVES = True
HOLDS_NAMES = False
HOLDS_SCORES = False
HOLDS_QUADS = True
HOLDS_DEPTH = True
HOLDS_MASKS = False
HOLDS_EMPTY = True  # an empty cpos.txt
ANGLE_UNIT = None  # corners only
DATA = ("line_ends",)  # (N, 4) str: what followed the numbers on each line, as read

_KIND = {True: "positive grasps", False: "negative grasps"}

__all__ = ["NAME", "find", "read_file", "sniff", "write"]


def sniff(path: Path) -> bool:
    """True when the first non-blank lines (up to 8) are each two numbers (or NaN)."""
    lines = head_lines(path)
    return lines is not None and bool(lines) and all(PAIR.fullmatch(s) for s in lines)


# -- reading --------------------------------------------------------------------------------


def read_file(
    path: Path, root: Path | None = None, opts: ReadOptions | None = None
) -> tuple[list[Sample], list[Skip]]:
    """One sample: the key file's rectangles (positive; ``cneg`` keys negative) plus the
    sibling ``cneg.txt`` of a ``cpos.txt`` (negative)."""
    path = path if isinstance(path, Path) else Path(path)
    edge = getattr(opts or ReadOptions(), "cornell_edge", "first")
    image_skips: dict[str, Skip] = {}
    files = sample_files(path, root, opts or ReadOptions(), image_skips)
    layout, sid, image, depth = files.layout, files.id, files.image, files.depth
    skips = list(image_skips.values())
    grasps, more, empty = _read_pair(files.positives, files.negatives, edge)
    skips += more
    size = None
    if image is not None:
        hdr = read_header(image)
        if hdr is not None:
            size = hdr.size
        elif layout == "cornell" and CORNELL_ID.fullmatch(sid):
            size = CORNELL_SIZE
    sample = Sample(
        id=sid,
        grasps=grasps,
        image=image,
        depth=depth,
        annotation=path,
        size=size,
        meta={
            "layout": layout,
            "positives": files.positives,
            "negatives": files.negatives,
            "edge": edge,
            **({"empty_files": empty} if empty else {}),
            **({LEFT_OUT: True} if "image" in image_skips else {}),
        },
    )
    return [sample], skips


def _read_pair(
    pos: Path | None, neg: Path | None, edge: str
) -> tuple[GraspSet, list[Skip], dict[str, str]]:
    """The grasps of a sample's positives and negatives files (either may be None), with the
    ends of their lines as the ``line_ends`` data column ((N, 4) str), the skips, and the files
    that were empty (file → "positive grasps" / "negative grasps")."""
    parts: list[tuple[Path, bool, Rectangles]] = []
    empty: dict[str, str] = {}
    for f, positive in ((pos, True), (neg, False)):
        if f is None:
            continue
        r = read_corners(f, edge)
        if not len(r.corners) and not r.skips:
            empty[str(f)] = _KIND[positive]
        parts.append((f, positive, r))
    if not parts:
        no_ends = {"line_ends": np.zeros((0, 4), object)}
        return GraspSet.from_corners(np.zeros((0, 4, 2)), data=no_ends), [], empty
    if len(parts) == 1:
        ((_, lab, r),) = parts
        corners, label, ends = r.corners, np.full(len(r.corners), lab), r.ends
    else:
        corners = np.concatenate([r.corners for *_, r in parts])
        label = np.concatenate([np.full(len(r.corners), lab) for _, lab, r in parts])
        ends = np.concatenate([r.ends for *_, r in parts])
    skips = [s for *_, r in parts for s in r.skips]
    return GraspSet.from_corners(corners, label=label, data={"line_ends": ends}), skips, empty


# -- writing --------------------------------------------------------------------------------


def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """Write every sample as ``<id>cpos.txt`` (when it has positives) and ``<id>cneg.txt``
    (when it has negatives), from the kept corners; see the module docstring for naming."""
    opts = opts or WriteOptions()
    if opts.cornell_style not in ("plain", "original"):
        raise UsageError(f"cornell_style must be 'plain' or 'original', not {opts.cornell_style!r}")
    if opts.naming not in ("keep", "cornell"):
        raise UsageError(f"naming must be 'keep' or 'cornell', not {opts.naming!r}")
    if opts.images not in IMAGE_MODES:
        raise UsageError(f"images must be 'copy', 'link' or 'none', not {opts.images!r}")
    out = Path(out)
    cornell = opts.naming == "cornell"
    original = opts.cornell_style == "original"
    rep = WriteReport()
    made: set[str] = set()
    mapping: list[tuple[str, str, str, str]] = []
    width = max(4, len(str(max(len(ds.samples) - 1, 0))))
    no_grasps, no_pos, masks, named, sizes_off, size_unknown = [], [], 0, 0, [], 0
    pending: list[tuple[str, np.ndarray, np.ndarray | None]] = []
    pending_n = 0
    for i, s in enumerate(ds.samples):
        sid = f"pcd{i:0{width}d}" if cornell else s.id
        rel = f"01/{sid}" if cornell else sid
        base = f"{out}/{rel}" if is_plain(rel) else str(safe_join(out, rel))
        parent = os.path.dirname(base)
        if parent not in made:
            os.makedirs(parent, exist_ok=True)
            made.add(parent)
        g = s.grasps
        c = g.corners
        finite = np.isfinite(c).all(axis=(1, 2))
        if not finite.all():
            n_bad = int((~finite).sum())
            why = "non-finite corner value: not writable"
            rep.skips.append(Skip(str(s.annotation or s.id), why, None, n_bad))
        ends = g.data.get("line_ends") if original else None  # else Cornell's own layout
        # "original" writes the files that were read empty as empty files again
        was_empty = set(s.meta.get("empty_files", {}).values()) if original else set()
        named += not HOLDS_NAMES and bool(len(g)) and bool((g.name != "").any())
        for label, suffix in ((True, "cpos.txt"), (False, "cneg.txt")):
            sel = finite & (g.label == label)
            n = int(sel.sum())
            # a sample without any grasp keeps an empty cpos.txt (so it is not lost); files
            # read empty are written empty again in original style
            if n == 0 and (len(g) or not label) and _KIND[label] not in was_empty:
                if label:
                    no_pos.append(s.id)
                continue
            pending.append((f"{base}{suffix}", c[sel], None if ends is None else ends[sel]))
            pending_n += n
        if not len(g):
            no_grasps.append(s.id)
        if pending_n >= _BATCH:
            _flush(pending, opts.cornell_style, rep, made)
            pending, pending_n = [], 0
        size = s.size
        if s.image is not None:
            ext = ".png" if cornell else Path(s.image).suffix.lower()
            placed, got = place_image(Path(s.image), Path(f"{base}r{ext}"), opts.images, cornell)
            rep.images += placed
            size = got or size  # the file the loaders will open wins over the annotation
        if s.depth is not None:
            ext = ".tiff" if cornell else Path(s.depth).suffix.lower()
            rep.images += place_depth(Path(s.depth), Path(f"{base}d{ext}"), opts.images, cornell)
        masks += not HOLDS_MASKS and s.mask is not None and opts.images != "none"
        if cornell:
            if size is None:
                size_unknown += 1
            elif tuple(size) != CORNELL_SIZE:
                sizes_off.append(f"{s.id} ({size[0]}x{size[1]})")
            mapping.append((sid, s.id, _str(s.annotation), _str(s.image)))
    _flush(pending, opts.cornell_style, rep, made)
    if cornell:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["new_id", "original_id", "original_annotation", "original_image"])
        w.writerows(mapping)
        (out / "mapping.csv").write_text(buf.getvalue(), encoding="utf-8")
        rep.files += 1
    _notes(rep, cornell, no_grasps, no_pos, masks, named, sizes_off, size_unknown)
    return rep


_BATCH = 50_000  # rectangles formatted together (bounds the size of the joint string)


def _flush(
    pending: list[tuple[str, np.ndarray, np.ndarray | None]], style: str, rep, made: set[str]
) -> None:
    """Format the pending files at once and write each plainly (the output folder is staged)."""
    texts = format_many([c for _, c, _ in pending], style, [e for *_, e in pending])
    for (path, c, _), text in zip(pending, texts, strict=True):
        write_new(path, text.encode("ascii"), made)
        rep.files += 1
        rep.grasps += len(c)


def _str(p) -> str:
    return "" if p is None else str(p)


def _examples(ids: list[str], k: int = 5) -> str:
    more = f", ... ({len(ids) - k} more)" if len(ids) > k else ""
    return ", ".join(ids[:k]) + more


def _notes(rep, cornell, no_grasps, no_pos, masks, named, sizes_off, size_unknown) -> None:
    if no_grasps:
        rep.notes.append(
            f"{len(no_grasps)} sample(s) without grasps: written as an empty cpos.txt "
            f"({_examples(no_grasps)})"
        )
    if no_pos and cornell:
        rep.notes.append(
            f"{len(no_pos)} sample(s) with negatives only: no cpos.txt, so GG-CNN/GR-ConvNet "
            f"loaders will not see them ({_examples(no_pos)})"
        )
    if sizes_off:
        rep.notes.append(
            f"{len(sizes_off)} image(s) are not 640x480, which the GG-CNN/GR-ConvNet Cornell "
            f"loaders assume when cropping: {_examples(sizes_off)}"
        )
    if size_unknown:
        rep.notes.append(
            f"{size_unknown} sample(s) of unknown image size: check they are 640x480 for the "
            "GG-CNN/GR-ConvNet loaders"
        )
    if masks:
        rep.notes.append(f"{masks} mask image(s) not written: the Cornell layout has no masks")
    if named:
        rep.notes.append(
            f"{named} sample(s) have grasp names (object labels): the Cornell format keeps none"
        )
