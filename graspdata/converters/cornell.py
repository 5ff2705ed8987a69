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
"""

from __future__ import annotations

import csv
import io
import os
import re
import struct
import sys
from collections.abc import Iterable
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..dataset import Dataset, Sample
from ..errors import DataError, Skip, UsageError
from ..outputs import safe_join
from ..schema import GraspSet
from .base import (
    TOO_LARGE,
    ReadOptions,
    WriteOptions,
    WriteReport,
    finite_values,
    head_lines,
    read_lines,
    walk_files,
)
from .imageinfo import read_header
from .images import LEFT_OUT, locate, place_file

NAME = "cornell"

_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_SPECIAL = r"[+-]?(?:nan|inf(?:inity)?)"
_VALUE = re.compile(rf"(?:{_NUM}|(?i:{_SPECIAL}))")
_PAIR = re.compile(rf"{_VALUE.pattern}[ \t]+{_VALUE.pattern}")

_POS = re.compile(r"(.+)cpos\.txt")
_NEG = re.compile(r"(.+)cneg\.txt")
_IVALAB = re.compile(r"(.+)_annotations\.txt")
_POINT_CLOUD = re.compile(r"pcd\d+\.txt")
_CORNELL_ID = re.compile(r"pcd\d+")
_IMAGE_EXTS = (".png", ".jpg", ".jpeg")
_DEPTH_EXTS = (".tiff", ".tif", ".png")
CORNELL_SIZE = (640, 480)
_PLAIN_ID = re.compile(r"(?:01/)?[A-Za-z0-9_][A-Za-z0-9_.-]*")  # needs no safe_join check


# -- finding and sniffing -------------------------------------------------------------------


def _kind(path: Path) -> str | None:
    """Which layout a .txt file belongs to: "pos", "neg", "ivalab", "ocid" or None."""
    n = path.name
    if _POINT_CLOUD.fullmatch(n):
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


def sniff(path: Path) -> bool:
    """True when the first non-blank lines (up to 8) are each two numbers (or NaN)."""
    lines = head_lines(path)
    return bool(lines) and all(_PAIR.fullmatch(s) for s in lines)


# -- parsing --------------------------------------------------------------------------------

_PAIR_LINE = re.compile(rf"[ \t]*{_PAIR.pattern}")  # a right-stripped line holding one "x y"
_NUMBER_CHARS = b"0123456789.eE+-"
_KIND = {True: "positive grasps", False: "negative grasps"}


@dataclass(frozen=True)
class Rectangles:
    """The rectangles of one file: kept (N, 4, 2) corners, the 1-based first line of each in
    the file's own numbering, ``ends`` ((N, 4) str: what followed the numbers on each of the
    4 lines, trailing spaces and line end as read, e.g. ``" \\r\\n"``) and a Skip for every
    group left out."""

    corners: np.ndarray
    firsts: np.ndarray
    ends: np.ndarray
    skips: list[Skip]

    def kept(self, keep: np.ndarray) -> Rectangles:
        return replace(
            self, corners=self.corners[keep], firsts=self.firsts[keep], ends=self.ends[keep]
        )


def parse_lines(batches: Iterable[list[str]], file: str | Path) -> Rectangles:
    """Lines with their endings (in batches, as :func:`base.read_lines` gives them) → the
    rectangles. Blank lines are dropped before grouping; a group with a line that is not two
    numbers, with a NaN or inf, or cut short by the end of the file is skipped. Degenerate
    quads are judged later. Per batch: a few passes of C string methods and float(); per
    line only two floats, its number and a reference to its (shared) ending are kept."""
    rows, vals, ends = [], [], []
    why: dict[int, str] = {}  # 0-based line → reason, for the lines that are not a pair
    start = 0
    for lines in batches:
        bodies = list(map(str.rstrip, lines))
        tails = list(map(sys.intern, map(str.removeprefix, lines, bodies)))  # shared strs
        idx = np.arange(start, start + len(lines))
        start += len(lines)
        if "" in bodies:  # blank lines are dropped; the others keep their numbers
            keep = [i for i, b in enumerate(bodies) if b]
            bodies, tails, idx = [bodies[i] for i in keep], [tails[i] for i in keep], idx[keep]
        v = _plain_pairs(bodies)
        if v is None:  # some line is not a plain pair: line by line, to name it
            v = _pairs_line_by_line(bodies, idx, why)
        rows.append(idx)
        vals.append(v)
        ends.append(np.array(tails, dtype=object))
    if not rows:
        return Rectangles(np.zeros((0, 4, 2)), np.zeros(0, np.int64), np.zeros((0, 4), object), [])
    rows_a, vals_a, ends_a = (
        x[0] if len(x) == 1 else np.concatenate(x) for x in (rows, vals, ends)
    )
    del vals, ends
    pad = -len(rows_a) % 4
    if pad:  # a truncated last group: NaN corners, skipped below
        vals_a = np.concatenate([vals_a, np.full((pad, 2), np.nan)])
        ends_a = np.concatenate([ends_a, np.full(pad, "", object)])
    vals4, ends4, firsts = vals_a.reshape(-1, 4, 2), ends_a.reshape(-1, 4), rows_a[::4] + 1
    finite = finite_values(vals4)
    if finite.all():
        return Rectangles(vals4, firsts, ends4, [])
    keep = finite.all(axis=(1, 2))
    skips = []
    for g in np.flatnonzero(~keep).tolist():
        group = rows_a[4 * g : 4 * g + 4].tolist()
        skips.append(Skip(str(file), _group_why(group, why, vals4[g]), group[0] + 1, 1))
    return Rectangles(vals4[keep], firsts[keep], ends4[keep], skips)


def _pairs_line_by_line(bodies: list[str], idx: np.ndarray, why: dict[int, str]) -> np.ndarray:
    """(N, 2) values, NaN for a line that is not one ``x y`` pair (its reason put in ``why``
    under its 0-based line number ``idx[j]``)."""
    m = list(map(_PAIR_LINE.fullmatch, bodies))
    ok = np.fromiter((x is not None for x in m), bool, len(m))
    v = np.full((len(m), 2), np.nan)
    if ok.any():
        good = " ".join([b for b, x in zip(bodies, m, strict=True) if x])
        v[ok] = np.array(good.split(), np.float64).reshape(-1, 2)
    for j in np.flatnonzero(~ok).tolist():
        why[int(idx[j])] = _line_why(bodies[j], int(idx[j]) + 1)
    return v


def _plain_pairs(bodies: list[str]) -> np.ndarray | None:
    """(N, 2) values when every line is ``x y``, two plain decimals and one space (the real
    files), else None: tabs, other spacing, NaN, inf or anything else take the slow path.
    One check for all of it: with the number characters deleted, exactly one space per line
    must remain."""
    joined = "\n".join(bodies)
    if joined.encode().translate(None, _NUMBER_CHARS) != b" \n" * (len(bodies) - 1) + b" ":
        return None
    try:  # tokens of these characters: float() reads exactly what _VALUE accepts
        return np.array(list(map(float, joined.split())), np.float64).reshape(-1, 2)
    except ValueError:
        return None


def _line_why(body: str, line: int) -> str:
    """Why a non-blank line is not one ``x y`` pair."""
    toks = body.split()
    if len(toks) != 2:
        return f"line {line}: {len(toks)} values, expected 2 (x y)"
    for t in toks:
        if not _VALUE.fullmatch(t):
            return f"line {line}: non-numeric value {t[:20]!r}"
    return f"line {line}: the two values are not separated by spaces or tabs"


def _group_why(group: list[int], why: dict[int, str], values: np.ndarray) -> str:
    """The reason a group was skipped (only called for bad groups)."""
    for i in group:
        if i in why:
            return why[i]
    if len(group) < 4:
        return f"truncated rectangle: {len(group)} of 4 corner lines at the end of the file"
    if np.isnan(values).any():
        return "NaN corner"
    if np.isinf(values).any():
        return "infinite corner value"
    return TOO_LARGE


def parse_rectangles(text: str, file: str | Path) -> tuple[np.ndarray, np.ndarray, list[Skip]]:
    """Text of one file → (N, 4, 2) corners of the well-formed groups, the 1-based first line
    of each, and a Skip for every group left out (see :func:`parse_lines`)."""
    r = parse_lines([io.StringIO(text, newline="").readlines()], file)
    return r.corners, r.firsts, r.skips


def _degenerate(corners: np.ndarray) -> np.ndarray:
    """Quads whose w (first edge), h (second edge) or shoelace area is zero."""
    e0 = corners[:, 1] - corners[:, 0]
    e1 = corners[:, 2] - corners[:, 1]
    d0 = corners[:, 2] - corners[:, 0]
    d1 = corners[:, 3] - corners[:, 1]
    area2 = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0]  # a quad's area is |d0 × d1| / 2
    return (
        (np.hypot(e0[:, 0], e0[:, 1]) < 1e-9)
        | (np.hypot(e1[:, 0], e1[:, 1]) < 1e-9)
        | (np.abs(area2) < 1e-9)
    )


def read_corners(path: Path, edge: str = "first") -> Rectangles:
    """One annotation file, streamed → its kept rectangles (degenerate ones skipped too); an
    empty file has none and no skips. DataError for undecodable bytes. ``edge="literal"``
    rolls the corners so p1→p2 becomes the first edge (the ends stay with their lines)."""
    if edge not in ("first", "literal"):
        raise UsageError(f"cornell_edge must be 'first' or 'literal', not {edge!r}")
    r = parse_lines(read_lines(path), path)
    if edge == "literal":
        r = replace(r, corners=r.corners[:, [1, 2, 3, 0]])
    with np.errstate(over="ignore", invalid="ignore"):
        bad = _degenerate(r.corners)
    if bad.any():
        why = "degenerate rectangle (zero width, height or area)"
        skips = r.skips + [Skip(str(path), why, line=int(ln), count=1) for ln in r.firsts[bad]]
        skips.sort(key=lambda s: s.line or 0)
        r = replace(r.kept(~bad), skips=skips)
    return r


# -- reading --------------------------------------------------------------------------------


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
            look(f"{stem}r", _IMAGE_EXTS),
            look(f"{stem}d", _DEPTH_EXTS, what="depth image"),
            Path(neg) if os.path.isfile(neg) else None,
        )
    if k == "ivalab":
        base = n[: -len("_annotations.txt")]
        sid = base[:-1] if base.endswith("r") and _CORNELL_ID.fullmatch(base[:-1]) else base
        return (
            "ivalab",
            sid,
            look(base, _IMAGE_EXTS),
            look(f"{sid}d", _DEPTH_EXTS, what="depth image") if sid != base else None,
            None,
        )
    stem = path.stem
    return (
        "ocid",
        stem,
        look(stem, _IMAGE_EXTS, "rgb"),
        look(stem, _DEPTH_EXTS, "depth", "depth image"),
        None,
    )


def read_file(
    path: Path, root: Path | None = None, opts: ReadOptions | None = None
) -> tuple[list[Sample], list[Skip]]:
    """One sample: the key file's rectangles (positive; ``cneg`` keys negative) plus the
    sibling ``cneg.txt`` of a ``cpos.txt`` (negative)."""
    path = Path(path)
    edge = getattr(opts or ReadOptions(), "cornell_edge", "first")
    image_skips: dict[str, Skip] = {}
    layout, sid, image, depth, neg = _layout(path, root, opts or ReadOptions(), image_skips)
    is_neg_key = _NEG.fullmatch(path.name) is not None
    pos_file = None if is_neg_key else path
    if is_neg_key:
        sib = path.parent / f"{sid}cpos.txt"
        pos_file = sib if sib.is_file() else None
        neg = path
    skips = list(image_skips.values())
    grasps, ends, more, empty = _read_pair(pos_file, neg, edge)
    skips += more
    size = None
    if image is not None:
        hdr = read_header(image)
        if hdr is not None:
            size = hdr.size
        elif layout == "cornell" and _CORNELL_ID.fullmatch(sid):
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
            "positives": pos_file,
            "negatives": neg,
            "edge": edge,
            "line_ends": ends,
            **({"empty_files": empty} if empty else {}),
            **({LEFT_OUT: True} if "image" in image_skips else {}),
        },
    )
    return [sample], skips


def _read_pair(
    pos: Path | None, neg: Path | None, edge: str
) -> tuple[GraspSet, np.ndarray, list[Skip], dict[str, str]]:
    """The grasps of a sample's positives and negatives files (either may be None), the
    ends of their lines ((N, 4), per grasp), the skips, and the files that were empty (file →
    "positive grasps" / "negative grasps")."""
    parts: list[tuple[Path, bool, Rectangles]] = []
    empty: dict[str, str] = {}
    for f, label in ((pos, True), (neg, False)):
        if f is None:
            continue
        r = read_corners(f, edge)
        if not len(r.corners) and not r.skips:
            empty[str(f)] = _KIND[label]
        parts.append((f, label, r))
    if not parts:
        return GraspSet.empty(), np.zeros((0, 4), object), [], empty
    if len(parts) == 1:
        ((_, lab, r),) = parts
        corners, label, ends = r.corners, lab, r.ends
    else:
        corners = np.concatenate([r.corners for *_, r in parts])
        label = np.concatenate([np.full(len(r.corners), lab) for _, lab, r in parts])
        ends = np.concatenate([r.ends for *_, r in parts])
    skips = [s for *_, r in parts for s in r.skips]
    return GraspSet.from_corners(corners, label=label), ends, skips, empty


# -- writing --------------------------------------------------------------------------------


@lru_cache(maxsize=256)
def _template(n: int, style: str) -> str:
    if style == "original":
        return ("%s %s \r\n" * 3 + "%s %s\r\n") * n
    return "%s %s\n" * (4 * n)


def _recorded(ends: np.ndarray) -> tuple[str, set[str]]:
    """The template of one file from the ends its lines were read with, and the characters
    that follow a number in it. An end without a line break (a file's last line) is only
    kept last."""
    tails = ends.ravel().tolist()
    if not tails:
        return "", set()
    if any(not t.endswith(("\n", "\r")) for t in tails[:-1]):
        tails[:-1] = [t if t.endswith(("\n", "\r")) else t + "\r\n" for t in tails[:-1]]
    return "%s %s" + "%s %s".join(tails), {t[:1] or "\x00" for t in set(tails)}


def format_many(
    corner_sets: list[np.ndarray], style: str = "plain", ends: list | None = None
) -> list[str]:
    """The text of one file per (N, 4, 2) corner array. Each value is written with the fewest
    digits that read back as the very same float (Python's shortest round-trip form), so
    ``286.999`` stays ``286.999`` and a computed ``1/3`` keeps its 17 significant digits;
    integers without a decimal point, never an exponent, ``-0`` as ``0``. ``style`` "plain"
    (LF) or "original": each line ends as it was read (``ends``: per set None or its (N, 4)
    str ends, see :class:`Rectangles`), else as Cornell's own files do (CRLF, a trailing
    space after lines 1–3 of each group).

    All files are formatted as one string: ``str`` of a float has no trailing zero except the
    ``.0`` of integers, which one ``replace`` per separator cuts; values whose ``str`` would
    use an exponent (|v| < 1e-4 or ≥ 1e16) are formatted positionally, one by one."""
    if not corner_sets:
        return []
    sets = [np.asarray(c, dtype=np.float64).reshape(-1, 4, 2) for c in corner_sets]
    v = np.concatenate([c.ravel() for c in sets]) + 0.0  # + 0.0 turns -0.0 into 0.0
    values: list = v.tolist()
    a = np.abs(v)
    for i in np.flatnonzero((v != 0) & ((a < 1e-4) | (a >= 1e16))).tolist():
        values[i] = np.format_float_positional(values[i], unique=True, trim="-")
    seps = {" ", "\r", "\n"} if style == "original" else {" ", "\n"}
    templates = []
    for c, e in zip(sets, ends or [None] * len(sets), strict=True):
        if style == "original" and e is not None and len(e) == len(c):
            t, follow = _recorded(e)
            templates.append(t)
            seps |= follow
        else:
            templates.append(_template(len(c), style))
    text = ("\x00".join(templates) + "\x00") % tuple(values)
    for sep in sorted(seps):
        text = text.replace(".0" + sep, sep)
    return text.split("\x00")[:-1]


def format_rectangles(corners: np.ndarray, style: str = "plain") -> str:
    """The text of one file (see :func:`format_many`)."""
    return format_many([corners], style)[0]


def _tiff_info(path: Path) -> tuple[int, int, int, int] | None:
    """(compression, bits per sample, sample format, samples per pixel) of a TIFF's first
    image, from its header; None for anything that is not a readable classic TIFF."""
    try:
        with open(path, "rb") as f:
            data = f.read(65536)
    except OSError:
        return None
    if data[:4] not in (b"II*\x00", b"MM\x00*"):
        return None
    e = "<" if data[:2] == b"II" else ">"
    try:
        (off,) = struct.unpack(e + "I", data[4:8])
        if off + 2 > len(data):
            with open(path, "rb") as f:
                f.seek(off)
                data = b"\x00" * off + f.read(4096)
        (n,) = struct.unpack(e + "H", data[off : off + 2])
        tags = {}
        for k in range(n):
            tag, typ, cnt = struct.unpack(e + "HHI", data[off + 2 + 12 * k : off + 10 + 12 * k])
            raw = data[off + 10 + 12 * k : off + 14 + 12 * k]
            val = struct.unpack(e + "H", raw[:2])[0] if typ == 3 else struct.unpack(e + "I", raw)[0]
            tags[tag] = val
    except struct.error:
        return None
    # With several samples per pixel and 3 values, BitsPerSample is an offset: not float32 depth.
    return tags.get(259, 1), tags.get(258, 1), tags.get(339, 1), tags.get(277, 1)


def _encode_rgb(src: Path, dst: Path) -> tuple[int, int]:
    """Re-encode any image cv2 reads as an 8-bit 3-channel PNG; returns its (w, h)."""
    import cv2

    img = cv2.imread(str(src), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError("cannot decode image", src)
    if img.dtype == np.uint16:
        img = np.round(img / 257.0).astype(np.uint8)
    elif img.dtype != np.uint8:
        f = img.astype(np.float64)
        f = f * 255.0 if np.nanmax(f) <= 1.0 else f
        img = np.clip(np.nan_to_num(f), 0, 255).round().astype(np.uint8)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[..., 0]
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    dst.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(dst), img):
        raise DataError("cannot write image", dst)
    return img.shape[1], img.shape[0]


def _encode_depth(src: Path, dst: Path) -> None:
    """Re-encode a depth image as an uncompressed float32 TIFF (values kept)."""
    import cv2

    d = cv2.imread(str(src), cv2.IMREAD_UNCHANGED)
    if d is None:
        raise DataError("cannot decode depth image", src)
    if d.ndim == 3:
        d = d[..., 0]
    dst.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(dst), d.astype(np.float32), [cv2.IMWRITE_TIFF_COMPRESSION, 1]):
        raise DataError("cannot write depth image", dst)


def _place_image(src: Path, dst: Path, mode: str, cornell: bool) -> tuple[bool, tuple | None]:
    """Place an RGB image; under Cornell naming re-encode unless it is already an 8-bit RGB
    PNG (IHDR bit depth 8, colour type 2). Returns (placed, (w, h) where known)."""
    if mode == "none":
        hdr = read_header(src) if cornell else None
        return False, hdr.size if hdr else None
    if not Path(src).is_file():
        raise DataError("image file not found", src)
    hdr = read_header(src)
    if cornell and not (hdr and hdr.is_rgb8_png):
        return True, _encode_rgb(src, dst)
    return place_file(src, dst, mode), hdr.size if hdr else None


def _place_depth(src: Path, dst: Path, mode: str, cornell: bool) -> bool:
    if mode == "none":
        return False
    if not Path(src).is_file():
        raise DataError("depth file not found", src)
    if cornell and _tiff_info(src) != (1, 32, 3, 1):
        _encode_depth(src, dst)
        return True
    return place_file(src, dst, mode)


def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """Write every sample as ``<id>cpos.txt`` (when it has positives) and ``<id>cneg.txt``
    (when it has negatives), from the kept corners; see the module docstring for naming."""
    opts = opts or WriteOptions()
    if opts.cornell_style not in ("plain", "original"):
        raise UsageError(f"cornell_style must be 'plain' or 'original', not {opts.cornell_style!r}")
    if opts.naming not in ("keep", "cornell"):
        raise UsageError(f"naming must be 'keep' or 'cornell', not {opts.naming!r}")
    if opts.images not in ("copy", "link", "none"):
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
        base = f"{out}/{rel}" if _PLAIN_ID.fullmatch(rel) else str(safe_join(out, rel))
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
        ends = s.meta.get("line_ends") if original else None
        if ends is not None and len(ends) != len(g):
            ends = None  # the grasps are no longer the ones read: Cornell's own layout
        # "original" writes the files that were read empty as empty files again
        was_empty = set(s.meta.get("empty_files", {}).values()) if original else set()
        named += bool(len(g)) and bool((g.name != "").any())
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
            _flush(pending, opts.cornell_style, rep)
            pending, pending_n = [], 0
        size = s.size
        if s.image is not None:
            ext = ".png" if cornell else Path(s.image).suffix.lower()
            placed, got = _place_image(Path(s.image), Path(f"{base}r{ext}"), opts.images, cornell)
            rep.images += placed
            size = got or size  # the file the loaders will open wins over the annotation
        if s.depth is not None:
            ext = ".tiff" if cornell else Path(s.depth).suffix.lower()
            rep.images += _place_depth(Path(s.depth), Path(f"{base}d{ext}"), opts.images, cornell)
        masks += s.mask is not None and opts.images != "none"
        if cornell:
            if size is None:
                size_unknown += 1
            elif tuple(size) != CORNELL_SIZE:
                sizes_off.append(f"{s.id} ({size[0]}x{size[1]})")
            mapping.append((sid, s.id, _str(s.annotation), _str(s.image)))
    _flush(pending, opts.cornell_style, rep)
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


def _flush(pending: list[tuple[str, np.ndarray, np.ndarray | None]], style: str, rep) -> None:
    texts = format_many([c for _, c, _ in pending], style, [e for *_, e in pending])
    for (path, c, _), text in zip(pending, texts, strict=True):
        with open(path, "wb") as f:
            f.write(text.encode("ascii"))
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
