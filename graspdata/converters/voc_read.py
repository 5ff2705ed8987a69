"""Reading Pascal-VOC XML with rotated boxes, as LabelImg2 and roLabelImg write it.

Both dialects are read by one reader (auto-detected per file); ``labelimg2`` and ``rolabelimg``
are thin format modules over :func:`read_file` and :func:`.voc_write.write`. Files are parsed
with :func:`.xmlsafe.iterparse`.

``<robndbox>`` (cx, cy, w, h, angle α) → corners with the tools' own formula
(docs/conventions.md §1, θ = α), built from α itself so the facing (α in [0, 2π)) stays;
θ = α mod π. ``<bndbox>`` → a θ = 0 grasp with corners (xmin, ymin), (xmax, ymin), (xmax, ymax),
(xmin, ymax). An object with both is read from ``<robndbox>``. Each grasp's ``<difficult>``,
``<truncated>`` and whether it was a ``<bndbox>`` are the grasps' ``data`` columns
``difficult``, ``truncated`` and ``bndbox`` (bool).
"""

from __future__ import annotations

import operator
import re
from pathlib import Path

import numpy as np
from lxml import etree

from ..dataset import Sample
from ..errors import DataError, Skip, UsageError
from ..geometry import corners_from_params
from ..schema import GraspSet, wrap_pi
from .base import (
    MAX_VALUE,
    TOO_LARGE,
    ReadOptions,
    finite_rows,
    finite_values,
    walk_files,
)
from .images import LEFT_OUT, voc_image
from .xmlsafe import iterparse

DIALECTS = ("labelimg2", "rolabelimg")
TWO_PI = 2.0 * np.pi
ANGLE_EPS = 1e-5  # an angle up to 2π + this is still radians (rounding in 6-decimal files)
HEAD_BYTES = 65536  # sniff / dialect_of look at this much of a file

# ---------------------------------------------------------------------------------------------
# finding and sniffing


def find(root: Path) -> list[Path]:
    """Every ``*.xml`` under ``root`` (recursively, sorted, no editor backups)."""
    return walk_files(Path(root), "*.xml")


_ROOT_RE = re.compile(
    rb"^(?:\xef\xbb\xbf)?\s*(?:<\?xml[^>]*\?>\s*)?(?:<!--.*?-->\s*)*"
    rb"(?:<!DOCTYPE[^>\[]*>\s*)?(?:<!--.*?-->\s*)*<annotation[\s>/]",
    re.S,
)
_OBJECT_RE = re.compile(rb"<object[\s>]")
_BOX_RE = re.compile(rb"<(?:ro)?bndbox[\s>]")
_TYPE_RE = re.compile(rb"<type[\s>]")
_EXTRA_RE = re.compile(rb"<extra[\s>/]")
_FILENAME_RE = re.compile(rb"<filename[\s>/]")
_SIZE_RE = re.compile(rb"<size[\s>/]")


def _head(path: Path) -> bytes:
    with open(path, "rb") as f:
        return f.read(HEAD_BYTES)


def sniff(path: Path) -> bool:
    """Root element ``<annotation>`` and, in the first 64 KiB (no parse), an ``<object>`` with
    ``<robndbox>`` or ``<bndbox>``, or no ``<object>`` at all but ``<filename>`` and ``<size>``
    (an image with nothing labelled). Cannot see a first object that starts beyond that."""
    try:
        head = _head(path)
    except OSError:
        return False
    if not _ROOT_RE.match(head):
        return False
    m = _OBJECT_RE.search(head)
    if m is None:
        return bool(_FILENAME_RE.search(head) and _SIZE_RE.search(head))
    return bool(_BOX_RE.search(head, m.end()))


def dialect_of(path: Path) -> str | None:
    """``"rolabelimg"`` when the objects carry ``<type>`` (and no LabelImg2 ``<extra>``),
    ``"labelimg2"`` for other objects, None for a file without objects (undecided: it reads
    with the folder's dialect). Looks at the first 64 KiB only. ``<extra>`` decides for files
    that carry both, such as graspdata's own LabelImg2 output (which adds ``<type>``)."""
    try:
        head = _head(path)
    except OSError:
        return None
    m = _OBJECT_RE.search(head)
    if m is None:
        return None
    if _TYPE_RE.search(head, m.end()) and not _EXTRA_RE.search(head, m.end()):
        return "rolabelimg"
    return "labelimg2"


# ---------------------------------------------------------------------------------------------
# reading

_RO_KEYS = ("cx", "cy", "w", "h", "angle")
_BB_KEYS = ("xmin", "ymin", "xmax", "ymax")
_GETTERS = {k: operator.itemgetter(*k) for k in (_RO_KEYS, _BB_KEYS)}  # values in key order


class _BadObject(Exception):
    def __init__(self, reason: str, line: int | None):
        self.reason, self.line = reason, line


def _number(el: etree._Element | None, key: str, box: str, line: int | None) -> float:
    if el is None:
        raise _BadObject(f"<{box}> has no <{key}>", line)
    text = el.text
    try:
        v = float(text)
    except (TypeError, ValueError):
        shown = "empty" if not (text or "").strip() else repr(text.strip()[:40])
        raise _BadObject(f"<{box}> <{key}> is {shown}, not a number", el.sourceline) from None
    if not np.isfinite(v):
        raise _BadObject(f"<{box}> <{key}> is {text.strip()}, not a finite number", el.sourceline)
    return v


def _children(el: etree._Element) -> dict[str, etree._Element]:
    out: dict[str, etree._Element] = {}
    for c in el:
        out.setdefault(c.tag, c)
    return out


def _flag(el: etree._Element | None) -> bool:
    if el is None or not el.text:
        return False
    try:
        return float(el.text) != 0
    except ValueError:
        return False


def _size_value(el: etree._Element | None, path: Path) -> int | None:
    if el is None or el.text is None or not el.text.strip():
        return None
    try:
        v = float(el.text)
    except ValueError:
        raise DataError(
            f"<{el.tag}> is {el.text.strip()[:40]!r}, not a number", path, el.sourceline
        ) from None
    if not np.isfinite(v) or v < 0 or v != int(v):
        raise DataError(
            f"<{el.tag}> is {el.text.strip()[:40]!r}, not a pixel count", path, el.sourceline
        )
    return int(v)


def _check_read_opts(opts: ReadOptions) -> None:
    if opts.angle_unit not in ("rad", "deg"):
        raise UsageError(f"angle unit must be rad or deg, not {opts.angle_unit!r}")
    if opts.opening_edge not in ("w", "h"):
        raise UsageError(f"opening edge must be w or h, not {opts.opening_edge!r}")
    if opts.bndbox not in ("grasp", "skip"):
        raise UsageError(f"bndbox must be grasp or skip, not {opts.bndbox!r}")


def _filename(el: etree._Element | None, path: Path) -> str | None:
    if el is None or el.text is None or not el.text.strip():
        return None
    name = el.text.strip()
    if "/" in name or "\\" in name or name in (".", ".."):
        raise DataError(
            f"<filename> {name[:80]!r} has path components; only a file name beside the "
            "annotation is accepted",
            path,
            el.sourceline,
        )
    return name


def read_file(
    path: Path,
    root: Path | None = None,
    opts: ReadOptions | None = None,
    dialect: str = "labelimg2",
) -> tuple[list[Sample], list[Skip]]:
    """One XML file (either dialect) → one Sample and a Skip for every object left out.
    ``dialect``: the ``meta["dialect"]`` of a file without objects (its own objects decide
    otherwise); the format modules pass their own name. The file is streamed: each
    ``<object>`` is read into columns as it ends, so memory follows the grasps, not the tree."""
    opts = opts or ReadOptions()
    _check_read_opts(opts)
    path = path if isinstance(path, Path) else Path(path)
    fpath = str(path)
    skips: list[Skip] = []
    first: dict[str, etree._Element] = {}  # the first <folder>, <filename>, <path>, <size>
    cols = _Columns(opts.bndbox == "grasp", opts.angle_unit == "deg", fpath, skips)
    elements = iterparse(path, "annotation", _TOP_TAGS)
    top = next(elements)
    verified = top.get("verified") == "yes"
    for el in elements:
        if el.tag == "object":
            cols.add(el)
        else:
            first.setdefault(el.tag, el)

    arr = np.array(cols.rows, dtype=np.float64).reshape(-1, 5)
    bb = np.array(cols.is_bb, dtype=bool)
    ok = _check_rows(arr, bb, cols.lines, cols.big_angles, opts.angle_unit == "deg", path, skips)
    names, difficult, truncated = cols.names, cols.difficult, cols.truncated
    if not ok.all():
        arr, bb = arr[ok], bb[ok]
        keep = np.flatnonzero(ok).tolist()
        names = [names[i] for i in keep]
        difficult = [difficult[i] for i in keep]
        truncated = [truncated[i] for i in keep]
    if len(skips) > 1:
        skips.sort(key=lambda k: k.line or 0)
    flags = {
        "bndbox": bb,
        "difficult": np.array(difficult, dtype=bool),
        "truncated": np.array(truncated, dtype=bool),
    }
    grasps = _grasps(arr, bb, names, opts.opening_edge == "h", flags)

    folder, filename_el, path_el, size_el = (first.get(t) for t in _TOP_TAGS[1:])
    filename = _filename(filename_el, path)
    path_text = path_el.text if path_el is not None else None
    image, image_skip = voc_image(path, root, opts, filename, path_text)
    if image_skip is not None:
        skips.append(image_skip)
    width = height = depth = None
    if size_el is not None:
        s = _children(size_el)
        width = _size_value(s.get("width"), path)
        height = _size_value(s.get("height"), path)
        depth = _size_value(s.get("depth"), path)
    size = (width, height) if width and height else None
    meta = {
        "dialect": cols.dialect() or dialect,
        "folder": folder.text if folder is not None else None,
        "filename": filename,
        "path": path_text,
        "depth": depth,
        "verified": verified,
    }
    if image_skip is not None:
        meta[LEFT_OUT] = True
    sample = Sample(id=path.stem, grasps=grasps, image=image, annotation=path, size=size, meta=meta)
    return [sample], skips


_TOP_TAGS = ("object", "folder", "filename", "path", "size")


class _Columns:
    """The ``<object>`` elements read so far, as columns: raw rows (cx, cy, w, h, α) or
    (xmin, ymin, xmax, ymax, 0), unchecked, with each object's line; objects without a
    readable box become Skips. ``big_angles``: row → (text, line) of each radian angle above
    2π, kept for the error message."""

    def __init__(self, keep_bb: bool, deg: bool, fpath: str, skips: list[Skip]):
        self.keep_bb, self.deg, self.fpath, self.skips = keep_bb, deg, fpath, skips
        self.rows: list[tuple[float, ...]] = []
        self.is_bb: list[bool] = []
        self.lines: list[int | None] = []
        self.names: list[str] = []
        self.difficult: list[bool] = []
        self.truncated: list[bool] = []
        self.big_angles: dict[int, tuple[str, int | None]] = {}
        self.seen = self.has_type = self.has_extra = False

    def add(self, obj: etree._Element) -> None:
        self.seen = True
        kids = {c.tag: c for c in obj}
        if "type" in kids:
            self.has_type = True
        if "extra" in kids:
            self.has_extra = True
        ro = kids.get("robndbox")
        try:
            if ro is not None:
                row = _box_row(ro, _RO_KEYS, "robndbox", obj.sourceline)
                box = False
                if not self.deg and abs(row[4]) > TWO_PI + ANGLE_EPS:
                    el = [c for c in ro if c.tag == "angle"][-1]  # the value read
                    self.big_angles[len(self.rows)] = ((el.text or "").strip(), el.sourceline)
            elif "bndbox" in kids:
                row = (*_box_row(kids["bndbox"], _BB_KEYS, "bndbox", obj.sourceline), 0.0)
                if not self.keep_bb:
                    reason = "axis-aligned <bndbox> left out (bndbox='skip')"
                    self.skips.append(Skip(self.fpath, reason, obj.sourceline))
                    return
                box = True
            else:
                raise _BadObject("object has neither <robndbox> nor <bndbox>", obj.sourceline)
        except _BadObject as e:
            self.skips.append(Skip(self.fpath, e.reason, e.line))
            return
        self.rows.append(row)
        self.is_bb.append(box)
        self.lines.append(obj.sourceline)
        n = kids.get("name")
        self.names.append("" if n is None or n.text is None else n.text)
        d = kids.get("difficult")
        self.difficult.append(d is not None and d.text != "0" and _flag(d))
        t = kids.get("truncated")
        self.truncated.append(t is not None and t.text != "0" and _flag(t))

    def dialect(self) -> str | None:
        """The dialect the objects show; None when there are none."""
        if not self.seen:
            return None
        return "rolabelimg" if self.has_type and not self.has_extra else "labelimg2"


def _box_row(box: etree._Element, keys, tag: str, line: int | None) -> tuple[float, ...]:
    """The box's values in ``keys`` order; a clean box takes the fast path, anything else
    :func:`_slow_row`, which says what is wrong."""
    v = {c.tag: c.text for c in box}
    try:
        return tuple(map(float, _GETTERS[keys](v)))
    except (KeyError, TypeError, ValueError):
        return _slow_row(box, keys, tag, line)


def _slow_row(box: etree._Element, keys, tag: str, line: int | None) -> tuple[float, ...]:
    """The values of ``box`` with a precise reason (missing, empty, not a number)."""
    v = {c.tag: c for c in box}  # the last of a repeated value, as the fast path
    return tuple(_number(v.get(k), k, tag, line) for k in keys)


def _check_rows(arr, bb, lines, big_angles, deg: bool, path: Path, skips: list[Skip]) -> np.ndarray:
    """Vectorised checks of the raw rows: finite and within ±MAX_VALUE (``finite_rows``),
    positive size; radians at
    most 2π (else a DataError). Converts degrees to radians in place. Returns the rows to
    keep."""
    any_bb = bool(bb.any())
    if deg:
        arr[~bb, 4] = np.deg2rad(arr[~bb, 4])
    if not any_bb and _all_good(arr, deg):
        return np.ones(len(arr), bool)
    with np.errstate(invalid="ignore"):
        finite = finite_rows(arr)
        if any_bb:
            pos = np.where(
                bb,
                (arr[:, 2] > arr[:, 0]) & (arr[:, 3] > arr[:, 1]),
                (arr[:, 2] > 0) & (arr[:, 3] > 0),
            )
        else:
            pos = (arr[:, 2] > 0) & (arr[:, 3] > 0)
        if not deg:
            big = finite & (np.abs(arr[:, 4]) > TWO_PI + ANGLE_EPS)
            if big.any():
                first = int(np.argmax(big))
                text, line = big_angles[first]
                bound = "above 2π" if arr[first, 4] > 0 else "below -2π"
                raise DataError(
                    f"<angle> {text[:40]} is {bound} radians: the file may hold "
                    "degrees (read it with `angle_unit='deg'`)",
                    path,
                    line,
                )
    ok = finite & pos
    for i in np.flatnonzero(~ok).tolist():
        x, keys, tag = (
            arr[i],
            (_BB_KEYS if bb[i] else _RO_KEYS),
            ("bndbox" if bb[i] else "robndbox"),
        )
        if not finite[i]:
            bad, val = next((k, v) for k, v in zip(keys, x, strict=False) if not finite_values(v))
            what = f": {TOO_LARGE}" if np.isfinite(val) else " is not a finite number"
            reason = f"<{tag}> <{bad}>{what}"
        elif bb[i]:
            reason = f"<bndbox> {x[0]:g},{x[1]:g} to {x[2]:g},{x[3]:g} has no positive size"
        else:
            reason = f"<robndbox> size w={x[2]:g} h={x[3]:g} is not positive"
        skips.append(Skip(str(path), reason, lines[i]))
    return ok


def _all_good(arr: np.ndarray, deg: bool) -> bool:
    """Whether every row (cx, cy, w, h, α) passes :func:`_check_rows` (a few reductions; a
    NaN anywhere is False): then nothing is skipped and no angle is above 2π."""
    if not len(arr):
        return False
    a = np.abs(arr)
    if not (a.max() <= MAX_VALUE and arr[:, 2:4].min() > 0):
        return False
    return deg or bool(a[:, 4].max() <= TWO_PI + ANGLE_EPS)


def tool_corners(cx, cy, w, h, a) -> np.ndarray:
    """(N, 4, 2) corners as LabelImg2 / roLabelImg build them from (cx, cy, w, h, α):
    p0 = (cx − w/2·cosα + h/2·sinα, cy − w/2·sinα − h/2·cosα), and likewise, which is the
    grasp schema's own formula with θ = α."""
    return corners_from_params(cx, cy, w, h, a)


def _grasps(
    rows: np.ndarray, is_bb: np.ndarray, names: list[str], opening_h: bool, data: dict
) -> GraspSet:
    """Rows (cx, cy, w, h, α) for rotated boxes, (xmin, ymin, xmax, ymax, 0) for axis-aligned
    ones → a GraspSet in file order, with the per-grasp ``data`` columns."""
    n = rows.shape[0]
    cx, cy, w, h, a = rows.T.copy()
    any_bb = bool(is_bb.any())
    if any_bb:
        x0, y0, x1, y1 = rows[is_bb, :4].T
        cx[is_bb], cy[is_bb] = (x0 + x1) / 2, (y0 + y1) / 2
        w[is_bb], h[is_bb] = x1 - x0, y1 - y0
    corners = tool_corners(cx, cy, w, h, a)
    if any_bb:
        corners[is_bb] = rows[is_bb][:, [[0, 1], [2, 1], [2, 3], [0, 3]]]
    if opening_h:
        # The opening is the XML h edge p1→p2: start the corners there (same polygon).
        corners = np.roll(corners, -1, axis=1)
        w, h, a = h, w, a + np.pi / 2
    return GraspSet(
        corners=corners,
        x=cx,
        y=cy,
        w=w,
        h=h,
        theta=wrap_pi(a),
        label=np.ones(n, dtype=bool),
        name=np.array(names, dtype=object).reshape(n),
        score=np.full(n, np.nan),
        sample=np.full(n, "", dtype=object),
        data=data,
    )
