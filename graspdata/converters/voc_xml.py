"""Pascal-VOC XML with rotated boxes, as LabelImg2 and roLabelImg read and write it.

Both dialects are read by one reader (auto-detected per file); ``labelimg2`` and ``rolabelimg``
are thin modules over :func:`read_file` and :func:`write`. Parsing is lxml with entity
expansion, DTD loading and network access off, and a resolver that loads nothing; a DOCTYPE with
an internal or external subset and XInclude are refused (see :func:`parse`).

Reading: ``<robndbox>`` (cx, cy, w, h, angle α) → corners with the tools' own formula
(docs/conventions.md §1, θ = α), built from α itself so the facing (α in [0, 2π)) stays;
θ = α mod π. ``<bndbox>`` → a θ = 0 grasp with corners (xmin, ymin), (xmax, ymin), (xmax, ymax),
(xmin, ymax). An object with both is read from ``<robndbox>``.

Writing uses string templates, not a DOM, for speed. Cannot: keep unknown elements of the
source file (``<pose>``, ``<source>`` and anything else are written with the tools' defaults).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
from lxml import etree

from ..dataset import Dataset, Sample
from ..errors import DataError, Skip, UsageError
from ..outputs import atomic_write_bytes, safe_join
from ..schema import GraspSet, wrap_pi
from .base import (
    TOO_LARGE,
    ReadOptions,
    WriteOptions,
    WriteReport,
    finite_rows,
    finite_values,
    source_of,
    walk_files,
)
from .imageinfo import read_header
from .images import IMAGE_EXTS, LEFT_OUT, place_file, voc_image
from .numbers import plain_decimals

DIALECTS = ("labelimg2", "rolabelimg")
TWO_PI = 2.0 * np.pi
ANGLE_EPS = 1e-5  # an angle up to 2π + this is still radians (rounding in 6-decimal files)
HEAD_BYTES = 65536  # sniff / dialect_of look at this much of a file
DECIMALS = 10  # places written for robndbox values (the tools write 4–6; 10 keeps
# chains through other formats within 1e-6 px at any box size)
RECT_TOL = 1e-5  # px: kept corners further than this from the written rectangle → a note


class _NoExternal(etree.Resolver):
    """Answers every request for an external DTD or entity with an empty document, so that no
    file or URL is opened whatever libxml2 is asked to load (a second line of defence: the
    options below already load nothing, and such documents are refused)."""

    def resolve(self, system_url, public_id, context):
        return self.resolve_string("", context)


def _parser() -> etree.XMLParser:
    # collect_ids stays at its default: collect_ids=False makes libxml2 (2.14) load external DTDs.
    p = etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        huge_tree=False,
        remove_blank_text=True,
        remove_comments=True,
        remove_pis=True,
    )
    p.resolvers.add(_NoExternal())
    return p


_PARSER = _parser()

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
# safe parsing


def parse(path: Path) -> etree._Element:
    """The root element of ``path``; DataError for an unreadable or empty file, an XML syntax
    error (with its line; an undeclared entity is one), a DOCTYPE with an internal or external
    subset (DTD, entities: refused in any encoding, before parsing where the bytes show it) and
    an XInclude element. Nothing but ``path`` is ever opened."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise DataError(f"cannot read the file: {e.strerror or e}", path) from None
    body = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    if not body.strip():
        raise DataError("empty file", path)
    i = data.find(b"<!DOCTYPE")
    if i >= 0 and not _BARE_DOCTYPE.match(data, i):
        raise DataError(_DOCTYPE_MSG, path, data.count(b"\n", 0, i) + 1)
    try:
        root = etree.fromstring(data, _PARSER)
    except etree.XMLSyntaxError as e:
        raise DataError(f"XML syntax error: {e.msg}", path, e.lineno) from None
    tree = root.getroottree()
    if tree.docinfo.internalDTD is not None and not _is_bare(tree):
        # A DOCTYPE in an encoding the byte scan cannot read (UTF-16, UTF-7, ...).
        raise DataError(_DOCTYPE_MSG, path)
    inc = next(root.iter(*_XINCLUDE), None)
    if inc is not None:
        raise DataError("XInclude element: refused (never followed)", path, inc.sourceline)
    return root


_BARE_DOCTYPE = re.compile(rb"<!DOCTYPE\s+[^\s\[>]+\s*>")
_XINCLUDE = ("{http://www.w3.org/2001/XInclude}*", "{http://www.w3.org/2003/XInclude}*")
_DOCTYPE_MSG = (
    "DOCTYPE with an internal or external subset (a DTD, entities): refused, nothing read "
    "(it could make the reader open other files or explode in size)"
)


def _is_bare(tree: etree._ElementTree) -> bool:
    """Whether the document's DOCTYPE is ``<!DOCTYPE name>``: no SYSTEM/PUBLIC id, no subset."""
    info = tree.docinfo
    bare = f"<!DOCTYPE {info.root_name}>"
    return info.doctype == bare and etree.tostring(tree).startswith(bare.encode() + b"\n")


# ---------------------------------------------------------------------------------------------
# reading

_RO_KEYS = ("cx", "cy", "w", "h", "angle")
_BB_KEYS = ("xmin", "ymin", "xmax", "ymax")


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
    otherwise); the format modules pass their own name."""
    opts = opts or ReadOptions()
    _check_read_opts(opts)
    path = Path(path)
    top = parse(path)
    if top.tag != "annotation":
        raise DataError(f"root element is <{top.tag}>, not <annotation>", path, top.sourceline)
    fpath = str(path)
    skips: list[Skip] = []
    folder = filename_el = path_el = size_el = None
    objects = []
    for c in top:
        tag = c.tag
        if tag == "object":
            objects.append(c)
        elif tag == "filename" and filename_el is None:
            filename_el = c
        elif tag == "folder" and folder is None:
            folder = c
        elif tag == "path" and path_el is None:
            path_el = c
        elif tag == "size" and size_el is None:
            size_el = c

    rows, is_bb, boxes, names, difficult, truncated, found = _objects(
        objects, opts.bndbox == "grasp", fpath, skips
    )
    lines = [b.getparent().sourceline for b in boxes]
    arr = np.array(rows, dtype=np.float64).reshape(-1, 5)
    bb = np.array(is_bb, dtype=bool)
    ok = _check_rows(arr, bb, lines, boxes, opts.angle_unit == "deg", path, skips)
    if not ok.all():
        arr, bb = arr[ok], bb[ok]
        names, difficult, truncated = (
            [v for v, k in zip(col, ok, strict=True) if k] for col in (names, difficult, truncated)
        )
    if len(skips) > 1:
        skips.sort(key=lambda k: k.line or 0)
    grasps = _grasps(arr, bb, names, opts.opening_edge == "h")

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
        "dialect": found or dialect,
        "folder": folder.text if folder is not None else None,
        "filename": filename,
        "path": path_text,
        "depth": depth,
        "verified": top.get("verified") == "yes",
        "bndbox": bb,
        "difficult": np.array(difficult, dtype=bool),
        "truncated": np.array(truncated, dtype=bool),
    }
    if image_skip is not None:
        meta[LEFT_OUT] = True
    sample = Sample(id=path.stem, grasps=grasps, image=image, annotation=path, size=size, meta=meta)
    return [sample], skips


def _objects(objects, keep_bb: bool, fpath: str, skips: list[Skip]):
    """One pass over the ``<object>`` elements: raw rows (cx, cy, w, h, α) or (xmin, ymin,
    xmax, ymax, 0), unchecked; objects without a readable box become Skips. The dialect the
    objects show is None when there are none."""
    rows: list[tuple[float, ...]] = []
    is_bb: list[bool] = []
    boxes: list[etree._Element] = []
    names: list[str] = []
    difficult: list[bool] = []
    truncated: list[bool] = []
    has_type = has_extra = False
    for obj in objects:
        kids = {c.tag: c for c in obj}
        if "type" in kids:
            has_type = True
        if "extra" in kids:
            has_extra = True
        ro = kids.get("robndbox")
        try:
            if ro is not None:
                row = _box_row(ro, _RO_KEYS, "robndbox", obj.sourceline)
                box, el = False, ro
            elif "bndbox" in kids:
                el = kids["bndbox"]
                row = (*_box_row(el, _BB_KEYS, "bndbox", obj.sourceline), 0.0)
                if not keep_bb:
                    skips.append(
                        Skip(
                            fpath, "axis-aligned <bndbox> left out (bndbox='skip')", obj.sourceline
                        )
                    )
                    continue
                box = True
            else:
                raise _BadObject("object has neither <robndbox> nor <bndbox>", obj.sourceline)
        except _BadObject as e:
            skips.append(Skip(fpath, e.reason, e.line))
            continue
        rows.append(row)
        is_bb.append(box)
        boxes.append(el)
        n = kids.get("name")
        names.append("" if n is None or n.text is None else n.text)
        d = kids.get("difficult")
        difficult.append(d is not None and d.text != "0" and _flag(d))
        t = kids.get("truncated")
        truncated.append(t is not None and t.text != "0" and _flag(t))
    dialect = None if not objects else "rolabelimg" if has_type and not has_extra else "labelimg2"
    return rows, is_bb, boxes, names, difficult, truncated, dialect


def _box_row(box: etree._Element, keys, tag: str, line: int | None) -> tuple[float, ...]:
    """The box's values in ``keys`` order; a clean box takes the fast path, anything else
    :func:`_slow_row`, which says what is wrong."""
    v = {c.tag: c.text for c in box}
    try:
        return tuple(float(v[k]) for k in keys)
    except (KeyError, TypeError, ValueError):
        return _slow_row(box, keys, tag, line)


def _slow_row(box: etree._Element, keys, tag: str, line: int | None) -> tuple[float, ...]:
    """The values of ``box`` with a precise reason (missing, empty, not a number)."""
    v = {c.tag: c for c in box}  # the last of a repeated value, as the fast path
    return tuple(_number(v.get(k), k, tag, line) for k in keys)


def _check_rows(arr, bb, lines, boxes, deg: bool, path: Path, skips: list[Skip]) -> np.ndarray:
    """Vectorised checks of the raw rows: finite and within ±MAX_VALUE (``finite_rows``),
    positive size; radians at
    most 2π (else a DataError). Converts degrees to radians in place. Returns the rows to
    keep."""
    any_bb = bool(bb.any())
    if deg:
        arr[~bb, 4] = np.deg2rad(arr[~bb, 4])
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
                i = int(np.argmax(big))
                el = [c for c in boxes[i] if c.tag == "angle"][-1]  # the value read
                raise DataError(
                    f"<angle> {el.text.strip()[:40]} is above 2π radians: the file may hold "
                    "degrees (read it with the angle unit deg)",
                    path,
                    el.sourceline,
                )
    ok = finite & pos
    for i in np.flatnonzero(~ok):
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


# Corner signs along u (w/2) and v (h/2) for p0..p3: docs/conventions.md §1, the tools' own formula.
_SU = np.array([-1.0, 1.0, 1.0, -1.0])
_SV = np.array([-1.0, -1.0, 1.0, 1.0])


def tool_corners(cx, cy, w, h, a) -> np.ndarray:
    """(N, 4, 2) corners as LabelImg2 / roLabelImg build them from (cx, cy, w, h, α):
    p0 = (cx − w/2·cosα + h/2·sinα, cy − w/2·sinα − h/2·cosα), and likewise."""
    c, s = np.cos(a), np.sin(a)
    hw, hh = (w / 2)[:, None], (h / 2)[:, None]
    du, dv = hw * _SU, hh * _SV
    out = np.empty((len(cx), 4, 2))
    out[:, :, 0] = cx[:, None] + du * c[:, None] - dv * s[:, None]
    out[:, :, 1] = cy[:, None] + du * s[:, None] + dv * c[:, None]
    return out


def _grasps(rows: np.ndarray, is_bb: np.ndarray, names: list[str], opening_h: bool) -> GraspSet:
    """Rows (cx, cy, w, h, α) for rotated boxes, (xmin, ymin, xmax, ymax, 0) for axis-aligned
    ones → a GraspSet in file order."""
    n = rows.shape[0]
    cx, cy, w, h, a = rows.T.copy()
    if is_bb.any():
        x0, y0, x1, y1 = rows[is_bb, :4].T
        cx[is_bb], cy[is_bb] = (x0 + x1) / 2, (y0 + y1) / 2
        w[is_bb], h[is_bb] = x1 - x0, y1 - y0
    corners = tool_corners(cx, cy, w, h, a)
    if is_bb.any():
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
    )


# ---------------------------------------------------------------------------------------------
# writing

_INVALID_XML = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")
_ESCAPE = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;", "\r": "&#13;"})


def _esc(text: str) -> str:
    return text.translate(_ESCAPE)


def _tpl(text: str, indent: str) -> str:
    return text.replace("|", indent)


_HEAD = """<annotation{verified}>
|<folder>{folder}</folder>
|<filename>{filename}</filename>
{path}|<source>
||<database>Unknown</database>
|</source>
|<size>
||<width>{width}</width>
||<height>{height}</height>
||<depth>{depth}</depth>
|</size>
|<segmented>0</segmented>
"""
_OBJ = """|<object>
||<type>{type}</type>
||<name>{name}</name>
||<pose>Unspecified</pose>
||<truncated>{truncated}</truncated>
||<difficult>{difficult}</difficult>
"""
_RO = """||<robndbox>
|||<cx>{}</cx>
|||<cy>{}</cy>
|||<w>{}</w>
|||<h>{}</h>
|||<angle>{}</angle>
||</robndbox>
"""
_BB = """||<bndbox>
|||<xmin>{}</xmin>
|||<ymin>{}</ymin>
|||<xmax>{}</xmax>
|||<ymax>{}</ymax>
||</bndbox>
"""
_TEMPLATES = {
    # dialect: (head, object start, robndbox, bndbox, object end)
    "labelimg2": tuple(_tpl(t, "\t") for t in (_HEAD, _OBJ, _RO, _BB, "||<extra/>\n|</object>\n")),
    "rolabelimg": tuple(_tpl(t, "  ") for t in (_HEAD, _OBJ, _RO, _BB, "|</object>\n")),
}


def _check_write_opts(opts: WriteOptions, dialect: str) -> None:
    if dialect not in DIALECTS:
        raise ValueError(f"unknown XML dialect {dialect!r}")
    if opts.angle_unit not in ("rad", "deg"):
        raise UsageError(f"angle unit must be rad or deg, not {opts.angle_unit!r}")
    if opts.opening_edge not in ("w", "h"):
        raise UsageError(f"opening edge must be w or h, not {opts.opening_edge!r}")
    if opts.images not in ("copy", "link", "none"):
        raise UsageError(f"images must be copy, link or none, not {opts.images!r}")


def image_header(path: Path | None) -> tuple[int, int, int] | None:
    """(width, height, depth) as the tools store ``<size>``: depth 1 for grayscale, else 3."""
    hdr = read_header(path)
    if hdr is None:
        return None
    return hdr.width, hdr.height, 1 if hdr.channels in (1, 2) else 3


def _xml_corners(g: GraspSet, opening_h: bool) -> np.ndarray:
    """Corners in the XML's frame: with the opening along h the XML p0→p1 is the grasp's
    last edge p3→p0 (the inverse of reading)."""
    c = g.corners
    return np.roll(c, 1, axis=1) if opening_h else c


def _rect_mismatch(p: np.ndarray, cx, cy, w, h, a) -> np.ndarray:
    """Per grasp: whether the kept corners are not the rectangle written (either winding)."""
    r = tool_corners(cx, cy, w, h, a)
    d1 = np.abs(r - p).max(axis=(1, 2))
    # The other winding (p1→p2 along -v): the same polygon, its corners p3, p2, p1, p0.
    d2 = np.abs(r - p[:, ::-1]).max(axis=(1, 2))
    return np.minimum(d1, d2) > RECT_TOL


def _integer_boxes(p: np.ndarray) -> np.ndarray:
    """Per grasp: corners exactly (xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax) with
    integer values and a positive size."""
    x, y = p[..., 0], p[..., 1]
    return (
        (x[:, 0] == x[:, 3])
        & (x[:, 1] == x[:, 2])
        & (y[:, 0] == y[:, 1])
        & (y[:, 2] == y[:, 3])
        & (x[:, 1] > x[:, 0])
        & (y[:, 2] > y[:, 1])
        & np.all(p == np.round(p), axis=(1, 2))
    )


def _meta_column(meta: dict, key: str, n_all: int, keep: np.ndarray) -> np.ndarray:
    col = meta.get(key)
    if col is None or len(col) != n_all:
        return np.zeros(int(keep.sum()), dtype=bool)
    return np.asarray(col, dtype=bool)[keep]


def _clean(text: str, report: _Notes) -> str:
    if _INVALID_XML.search(text):
        report.bad_chars += 1
        text = _INVALID_XML.sub("\ufffd", text)
    return _esc(text)


class _Notes:
    def __init__(self) -> None:
        self.non_rect = 0
        self.bad_chars = 0
        self.no_size = 0


def write(
    ds: Dataset, out: Path, opts: WriteOptions | None = None, dialect: str = "labelimg2"
) -> WriteReport:
    """Write one ``<sample id>.xml`` per sample into ``out`` (images beside it per
    ``opts.images``), as ``dialect``'s tool writes it. Negative grasps are skipped (counted)."""
    opts = opts or WriteOptions()
    _check_write_opts(opts, dialect)
    out = Path(out)
    head_t, obj_t, ro_t, bb_t, end_t = _TEMPLATES[dialect]
    l2 = dialect == "labelimg2"
    deg = opts.angle_unit == "deg"
    opening_h = opts.opening_edge == "h"
    period = TWO_PI if l2 else np.pi
    report = WriteReport()
    notes = _Notes()
    placed: dict[Path, Path] = {}
    # Samples written without their image keep <id>.xml: reserve those names first.
    taken = {
        safe_join(out, f"{s.id}.xml")
        for s in ds.samples
        if s.image is None or opts.images == "none"
    }
    for s in ds.samples:
        g_all = s.grasps
        keep = np.asarray(g_all.label, dtype=bool)
        n_neg = int((~keep).sum())
        if n_neg:
            report.skips.append(
                Skip(
                    source_of(s, False),
                    "negative grasp: XML holds positives only",
                    None,
                    n_neg,
                )
            )
        g = g_all[keep]
        from_xml = s.meta.get("dialect") in DIALECTS
        meta = s.meta if from_xml else {}
        n_all = len(g_all)
        was_bb = _meta_column(meta, "bndbox", n_all, keep)
        difficult = _meta_column(meta, "difficult", n_all, keep)
        truncated = _meta_column(meta, "truncated", n_all, keep)

        p = _xml_corners(g, opening_h)
        cx, cy = p[:, :, 0].mean(axis=1), p[:, :, 1].mean(axis=1)
        e0, e1 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 1]
        w, h = np.hypot(e0[:, 0], e0[:, 1]), np.hypot(e1[:, 0], e1[:, 1])
        a = np.arctan2(e0[:, 1], e0[:, 0])
        notes.non_rect += int(_rect_mismatch(p, cx, cy, w, h, a).sum())
        a = np.mod(a, period)
        a = np.where(a >= period, 0.0, a)
        if deg:
            a = np.rad2deg(a)
        as_bb = was_bb & _integer_boxes(p)

        xml_path, image_name = _names(s, out, opts.images != "none", dialect, placed, taken)
        if image_name is not None:
            dst = xml_path.parent / image_name
            if dst not in placed:
                if place_file(Path(s.image), dst, opts.images):
                    report.images += 1
                placed[dst] = Path(s.image)
        text = _render(
            s,
            g,
            p,
            (cx, cy, w, h, a),
            as_bb,
            difficult,
            truncated,
            image_name,
            meta,
            dialect,
            notes,
            (head_t, obj_t, ro_t, bb_t, end_t),
        )
        data = text.encode("utf-8") if l2 else text.encode("ascii", "xmlcharrefreplace")
        atomic_write_bytes(xml_path, data)
        report.files += 1
        report.grasps += len(g)

    if notes.non_rect:
        report.notes.append(
            f"{notes.non_rect} grasps were not exact rectangles (e.g. hand-clicked Cornell "
            "quads): written as the rectangle of their first edge (centre = mean of the corners, "
            "w = |p1-p0|, h = |p2-p1|, angle = direction of p0->p1)"
        )
    if notes.bad_chars:
        report.notes.append(
            f"{notes.bad_chars} names or paths held characters XML 1.0 cannot store: "
            "written as U+FFFD"
        )
    if notes.no_size:
        report.notes.append(
            f"{notes.no_size} samples have no known image size: <width>/<height> written as 0"
        )
    return report


def tool_stem(image_name: str, dialect: str) -> str:
    """The name (without ``.xml``) under which ``dialect``'s tool looks for the annotation of
    an image beside it: LabelImg2 cuts the extension (``os.path.splitext``), roLabelImg the
    path at its first dot (``split(".")[0]``, of the whole path: folders must have none)."""
    return image_name.split(".")[0] if dialect == "rolabelimg" else os.path.splitext(image_name)[0]


def _names(
    s: Sample, out: Path, place: bool, dialect: str, placed: dict[Path, Path], taken: set[Path]
) -> tuple[Path, str | None]:
    """(XML path, image name beside it) for one sample. With its image written, the image is
    named after the sample, ``<id><ext>``, and the XML ``<id>.xml``, so that the tool finds it
    and the sample id survives a round trip (an id the tool's rule would cut, such as a dotted
    one for roLabelImg, falls back to the image's own name); else ``<id>.xml``, with the
    image's name in ``<filename>``. Adds the XML path to ``taken``; ``placed`` (image path →
    source) is the caller's."""
    own = safe_join(out, f"{s.id}.xml")
    if s.image is None:
        return own, None
    src = Path(s.image)
    if not place:
        name = src.name
        if placed.get(own.parent / name, src) != src:
            # Another sample's image has this name here: name this one after its XML.
            name = own.stem + src.suffix
            if placed.get(own.parent / name, src) != src:
                raise DataError(f"two images would be written as {name}", src)
        return own, name
    for name in (own.stem + src.suffix, src.name):
        stem = tool_stem(name, dialect)
        xml = own.parent / f"{stem}.xml"
        if stem and placed.get(own.parent / name, src) == src and xml not in taken:
            taken.add(xml)
            return xml, name
    raise DataError(
        f"two samples' annotations would be written as {xml.name} beside their images", src
    )


def _name_text(name) -> str:
    """A grasp name as text: None and NaN (an empty CSV cell) are no name."""
    if isinstance(name, str):
        return name
    if name is None or (isinstance(name, float) and name != name):
        return ""
    return str(name)


def _render(
    s: Sample,
    g: GraspSet,
    p: np.ndarray,
    params,
    as_bb,
    difficult,
    truncated,
    image_name,
    meta,
    dialect,
    notes: _Notes,
    templates,
) -> str:
    head_t, obj_t, ro_t, bb_t, end_t = templates
    l2 = dialect == "labelimg2"
    size, depth = s.size, meta.get("depth")
    if size is None or depth is None:
        hdr = image_header(s.image)
        if hdr is not None:
            size = size or hdr[:2]
            depth = depth or hdr[2]
    if size is None:
        notes.no_size += 1
        size = (0, 0)
    if l2:
        filename = image_name or meta.get("filename") or s.id.rsplit("/", 1)[-1]
        verified = ' verified="yes"' if meta.get("verified") else ""
    else:
        stem = image_name or meta.get("filename") or s.id.rsplit("/", 1)[-1]
        root, ext = os.path.splitext(stem)
        filename = root if ext.lower() in IMAGE_EXTS else stem
        verified = ' verified="yes"' if meta.get("verified") else ' verified="no"'
    ind = "\t" if l2 else "  "
    path_text = meta.get("path") or image_name
    if path_text:
        path_line = f"{ind}<path>{_clean(path_text, notes)}</path>\n"
    else:
        path_line = "" if l2 else f"{ind}<path/>\n"
    folder = meta.get("folder") or (Path(s.image).parent.name if s.image is not None else "")
    parts = [
        head_t.format(
            verified=verified,
            folder=_clean(folder or "Unknown", notes),
            filename=_clean(filename, notes),
            path=path_line,
            width=int(size[0]),
            height=int(size[1]),
            depth=int(depth or 3),
        )
    ]
    numbers = plain_decimals(np.stack(params, axis=1), DECIMALS, point=True).tolist()
    for i in range(len(g)):
        name = _name_text(g.name[i])
        name = _clean(name, notes) if name else "grasp"
        if as_bb[i]:
            parts.append(
                obj_t.format(
                    type="bndbox",
                    name=name,
                    truncated=int(truncated[i]),
                    difficult=int(difficult[i]),
                )
            )
            c = p[i]
            parts.append(bb_t.format(int(c[0, 0]), int(c[0, 1]), int(c[2, 0]), int(c[2, 1])))
        else:
            parts.append(
                obj_t.format(
                    type="robndbox",
                    name=name,
                    truncated=int(truncated[i]),
                    difficult=int(difficult[i]),
                )
            )
            parts.append(ro_t.format(*numbers[i]))
        parts.append(end_t)
    parts.append("</annotation>\n")
    return "".join(parts)
