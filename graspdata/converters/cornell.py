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
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..dataset import Dataset, Sample
from ..errors import DataError, Skip, UsageError
from ..outputs import safe_join
from ..schema import GraspSet
from .base import (
    ReadOptions,
    WriteOptions,
    WriteReport,
    head_lines,
    read_text,
    walk_files,
)
from .imageinfo import read_header
from .images import LEFT_OUT, locate, place_file

NAME = "cornell"

_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_SPECIAL = r"[+-]?(?:nan|inf(?:inity)?)"
_VALUE = re.compile(rf"(?:{_NUM}|(?i:{_SPECIAL}))")
_PAIR = re.compile(rf"{_VALUE.pattern}[ \t]+{_VALUE.pattern}")
_CLEAN_FILE = re.compile(
    rf"(?:[ \t]*{_PAIR.pattern}[ \t]*\r?\n)*[ \t]*{_PAIR.pattern}[ \t]*(?:\r?\n)?"
)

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


def parse_rectangles(text: str, file: str | Path) -> tuple[np.ndarray, np.ndarray, list[Skip]]:
    """Text of one file → (N, 4, 2) corners of the well-formed groups, the 1-based first line
    of each in the file's own numbering, and a Skip (at the group's first line) for every group
    left out. Blank lines are dropped before grouping. Degenerate quads are judged later."""
    stripped: list[str] | None = None
    if _CLEAN_FILE.fullmatch(text):  # the usual case: every line one "x y" pair
        vals = np.array(text.split(), dtype=np.float64).reshape(-1, 2)
        rows = np.arange(len(vals))
        ok = np.ones(len(vals), bool)
    else:
        stripped = [ln.strip() for ln in text.splitlines()]
        rows = np.array([i for i, s in enumerate(stripped) if s], dtype=np.int64)
        ok = np.fromiter((_PAIR.fullmatch(stripped[i]) is not None for i in rows), bool, len(rows))
        vals = np.full((len(rows), 2), np.nan)
        if ok.any():
            good = " ".join([stripped[i] for i in rows[ok]])
            vals[ok] = np.array(good.split(), dtype=np.float64).reshape(-1, 2)
    n = len(rows)
    n_groups = -(-n // 4)
    pad = n_groups * 4 - n
    ok4 = np.concatenate([ok, np.zeros(pad, bool)]).reshape(n_groups, 4)
    vals4 = np.concatenate([vals, np.full((pad, 2), np.nan)]).reshape(n_groups, 4, 2)
    keep = ok4.all(axis=1) & np.isfinite(vals4).all(axis=(1, 2))
    firsts = rows[::4] + 1
    skips = []
    if not keep.all():
        stripped = stripped or [ln.strip() for ln in text.splitlines()]
        for g in np.flatnonzero(~keep).tolist():
            lines = rows[4 * g : 4 * g + 4].tolist()
            skips.append(Skip(str(file), _why(stripped, lines), line=lines[0] + 1, count=1))
    return vals4[keep], firsts[keep], skips


def _why(stripped: list[str], lines: list[int]) -> str:
    """The reason a group was skipped (only called for bad groups)."""
    for i in lines:
        toks = stripped[i].split()
        if len(toks) != 2:
            return f"line {i + 1}: {len(toks)} values, expected 2 (x y)"
        for t in toks:
            if not _VALUE.fullmatch(t):
                return f"line {i + 1}: non-numeric value {t[:20]!r}"
    if len(lines) < 4:
        return f"truncated rectangle: {len(lines)} of 4 corner lines at the end of the file"
    if any("nan" in stripped[i].lower() for i in lines):
        return "NaN corner"
    return "infinite corner value"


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


def read_corners(path: Path, edge: str = "first") -> tuple[np.ndarray, list[Skip]]:
    """One annotation file → its kept (N, 4, 2) corners and the Skips; DataError for an empty
    or undecodable file. ``edge="literal"`` rolls the corners so p1→p2 becomes the first edge."""
    if edge not in ("first", "literal"):
        raise UsageError(f"cornell_edge must be 'first' or 'literal', not {edge!r}")
    if os.path.getsize(path) == 0:  # 0 bytes: nothing labelled (or no negatives)
        return np.zeros((0, 4, 2)), []
    corners, firsts, skips = parse_rectangles(read_text(path), path)
    if edge == "literal":
        corners = corners[:, [1, 2, 3, 0]]
    bad = _degenerate(corners)
    if bad.any():
        why = "degenerate rectangle (zero width, height or area)"
        skips = skips + [Skip(str(path), why, line=int(ln), count=1) for ln in firsts[bad]]
        skips.sort(key=lambda s: s.line or 0)
        corners = corners[~bad]
    return corners, skips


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
    parts, labels, skips = [], [], list(image_skips.values())
    for f, label in ((pos_file, True), (neg, False)):
        if f is None:
            continue
        c, s = read_corners(f, edge)
        parts.append(c)
        labels.append(np.full(len(c), label))
        skips += s
    corners = np.concatenate(parts) if parts else np.zeros((0, 4, 2))
    label = np.concatenate(labels) if labels else np.zeros(0, bool)
    size = None
    if image is not None:
        hdr = read_header(image)
        if hdr is not None:
            size = hdr.size
        elif layout == "cornell" and _CORNELL_ID.fullmatch(sid):
            size = CORNELL_SIZE
    sample = Sample(
        id=sid,
        grasps=GraspSet.from_corners(corners, label=label),
        image=image,
        depth=depth,
        annotation=path,
        size=size,
        meta={"layout": layout, "positives": pos_file, "negatives": neg, "edge": edge}
        | ({LEFT_OUT: True} if "image" in image_skips else {}),
    )
    return [sample], skips


# -- writing --------------------------------------------------------------------------------


@lru_cache(maxsize=256)
def _template(n: int, style: str) -> str:
    if style == "original":
        return ("%s %s \r\n" * 3 + "%s %s\r\n") * n
    return "%s %s\n" * (4 * n)


def format_many(corner_sets: list[np.ndarray], style: str = "plain") -> list[str]:
    """The text of one file per (N, 4, 2) corner array. Each value is written with the fewest
    digits that read back as the very same float (Python's shortest round-trip form), so
    ``286.999`` stays ``286.999`` and a computed ``1/3`` keeps its 17 significant digits;
    integers without a decimal point, never an exponent, ``-0`` as ``0``. ``style`` "plain"
    (LF) or "original" (CRLF, a trailing space after lines 1–3 of each group).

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
    text = "\x00".join(_template(len(c), style) for c in sets) % tuple(values)
    for sep in (" ", "\r", "\n") if style == "original" else (" ", "\n"):
        text = text.replace(".0" + sep, sep)
    return text.split("\x00")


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
    rep = WriteReport()
    made: set[str] = set()
    mapping: list[tuple[str, str, str, str]] = []
    width = max(4, len(str(max(len(ds.samples) - 1, 0))))
    no_grasps, no_pos, masks, named, sizes_off, size_unknown = [], [], 0, 0, [], 0
    pending: list[tuple[str, np.ndarray]] = []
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
        if len(g) == 0:
            no_grasps.append(s.id)
        named += bool(len(g)) and bool((g.name != "").any())
        for label, suffix in ((True, "cpos.txt"), (False, "cneg.txt")):
            sel = finite & (g.label == label)
            n = int(sel.sum())
            if n == 0 and (len(g) or not label):  # no grasps at all: an empty cpos.txt
                if label:
                    no_pos.append(s.id)
                continue
            pending.append((f"{base}{suffix}", c[sel]))
            pending_n += n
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


def _flush(pending: list[tuple[str, np.ndarray]], style: str, rep: WriteReport) -> None:
    texts = format_many([c for _, c in pending], style)
    for (path, c), text in zip(pending, texts, strict=True):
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
