"""Writing Pascal-VOC XML with rotated boxes, as LabelImg2 and roLabelImg write it.

String templates, not a DOM, for speed. The grasps' ``data`` columns ``difficult``,
``truncated`` (``<difficult>``, ``<truncated>``) and ``bndbox`` (an integer axis-aligned box
is written as ``<bndbox>`` again) are written where present, else 0 / ``<robndbox>``. Cannot:
keep unknown elements of the source file (``<pose>``, ``<source>`` and anything else are
written with the tools' defaults).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..dataset import Dataset, Sample
from ..errors import DataError, Skip, UsageError
from ..geometry import RECT_TOL
from ..outputs import safe_join, write_new
from ..schema import GraspSet
from .base import WriteOptions, WriteReport, source_of
from .imageinfo import read_header
from .images import IMAGE_EXTS, IMAGE_MODES, place_file
from .numbers import plain_decimal_strings
from .voc_read import DIALECTS, TWO_PI, tool_corners

# What the XML files hold (see .protocol.Format); labelimg2 and rolabelimg declare these.
HOLDS_NEGATIVES = False
HOLDS_NAMES = True
HOLDS_SCORES = False
HOLDS_QUADS = False
HOLDS_DEPTH = False
HOLDS_MASKS = False
HOLDS_EMPTY = True
ANGLE_UNIT = "rad"  # the default; WriteOptions.angle_unit "deg" writes degrees
DATA = ("bndbox", "difficult", "truncated")

DECIMALS = 10  # places written for robndbox values (the tools write 4–6; 10 keeps
# chains through other formats within 1e-6 px at any box size)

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
||<type>{}</type>
||<name>{}</name>
||<pose>Unspecified</pose>
||<truncated>{}</truncated>
||<difficult>{}</difficult>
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
    if opts.images not in IMAGE_MODES:
        raise UsageError(f"images must be copy, link or none, not {opts.images!r}")


def image_header(path: Path | None) -> tuple[int, int, int] | None:
    """(width, height, depth) as the tools store ``<size>``: depth 1 for grayscale, else 3."""
    hdr = read_header(path)
    if hdr is None:
        return None
    return hdr.width, hdr.height, 1 if hdr.channels in (1, 2) else 3


def _xml_corners(c: np.ndarray, opening_h: bool) -> np.ndarray:
    """Corners in the XML's frame: with the opening along h the XML p0→p1 is the grasp's
    last edge p3→p0 (the inverse of reading)."""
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


def _flags(g: GraspSet, key: str) -> np.ndarray:
    """The grasps' bool ``data`` column ``key``; all False where they have none."""
    col = g.data.get(key)
    return np.zeros(len(g), dtype=bool) if col is None else np.asarray(col, dtype=bool)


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
    how = _How(dialect, opts.opening_edge == "h", opts.angle_unit == "deg")
    report = WriteReport()
    notes = _Notes()
    placed: dict[Path, Path] = {}
    pending: list[tuple] = []  # samples whose numbers are formatted and files written together
    pending_n = 0
    folders: set[str] = set()
    # Samples written without their image keep <id>.xml: reserve those names first.
    taken = {
        safe_join(out, f"{s.id}.xml")
        for s in ds.samples
        if s.image is None or opts.images == "none"
    }
    for s in ds.samples:
        g_all = s.grasps
        keep = np.asarray(g_all.label | HOLDS_NEGATIVES, dtype=bool)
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
        g = g_all if not n_neg else g_all[keep]
        from_xml = s.meta.get("dialect") in DIALECTS
        meta = s.meta if from_xml else {}
        xml_path, image_name = _names(s, out, opts.images != "none", dialect, placed, taken)
        if image_name is not None:
            assert s.image is not None  # _names gives an image name only for an image
            dst = xml_path.parent / image_name
            if dst not in placed:
                if place_file(Path(s.image), dst, opts.images):
                    report.images += 1
                placed[dst] = Path(s.image)
        pending.append((xml_path, s, g, image_name, meta))
        pending_n += len(g)
        if pending_n >= _BATCH:
            _flush(pending, how, notes, report, folders)
            pending, pending_n = [], 0
    _flush(pending, how, notes, report, folders)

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


_BATCH = 50_000  # grasps whose numbers are formatted at once (bounds the joint string)


class _How:
    """What a write does with every sample: the dialect, the opening edge, the angle unit."""

    def __init__(self, dialect: str, opening_h: bool, deg: bool):
        self.dialect, self.opening_h, self.deg = dialect, opening_h, deg
        self.period = TWO_PI if dialect == "labelimg2" else np.pi
        self.templates = _TEMPLATES[dialect]
        _, obj, ro, bb, end = self.templates
        self.objects = obj + ro + end, obj + bb + end  # an object in one format each


def _flush(pending: list[tuple], how: _How, notes: _Notes, report: WriteReport, folders):
    """The ``pending`` samples' boxes computed and their numbers formatted at once (one array
    for all), then each one's file written plainly (the output folder is staged: its rename
    is the atomic step)."""
    if not pending:
        return
    gs = [g for _, _, g, _, _ in pending]
    p = _xml_corners(np.concatenate([g.corners for g in gs]), how.opening_h)
    was_bb, difficult, truncated = (np.concatenate([_flags(g, k) for g in gs]) for k in DATA)
    cx, cy = p[:, :, 0].mean(axis=1), p[:, :, 1].mean(axis=1)
    e0, e1 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 1]
    w, h = np.hypot(e0[:, 0], e0[:, 1]), np.hypot(e1[:, 0], e1[:, 1])
    a = np.arctan2(e0[:, 1], e0[:, 0])
    notes.non_rect += int(_rect_mismatch(p, cx, cy, w, h, a).sum())
    a = np.mod(a, how.period)
    a = np.where(a >= how.period, 0.0, a)
    if how.deg:
        a = np.rad2deg(a)
    as_bb = was_bb & _integer_boxes(p)
    numbers = plain_decimal_strings(np.stack((cx, cy, w, h, a), axis=1), DECIMALS, point=True)
    at = 0
    for xml_path, s, g, image_name, meta in pending:
        n = len(g)
        cut = slice(at, at + n)
        text = _render(
            s,
            g,
            p[cut],
            numbers[5 * at : 5 * (at + n)],
            (as_bb[cut], difficult[cut], truncated[cut]),
            image_name,
            meta,
            how,
            notes,
        )
        at += n
        if how.dialect == "labelimg2":
            data = text.encode("utf-8")
        else:
            data = text.encode("ascii", "xmlcharrefreplace")
        write_new(xml_path, data, folders)
        report.files += 1
        report.grasps += n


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
    numbers: list[str],
    flags: tuple[np.ndarray, np.ndarray, np.ndarray],
    image_name,
    meta,
    how: _How,
    notes: _Notes,
) -> str:
    """One file's text: ``p`` the XML corners of ``g``, ``numbers`` their five values each,
    ``flags`` (written as ``<bndbox>``, difficult, truncated)."""
    head_t, obj_t, ro_t, bb_t, end_t = how.templates
    as_bb, difficult, truncated = flags
    l2 = how.dialect == "labelimg2"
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
    ro_obj, bb_obj = how.objects
    rows = zip(
        g.name.tolist(),
        as_bb.tolist(),
        truncated.astype(int).tolist(),
        difficult.astype(int).tolist(),
        strict=True,
    )
    for i, (raw, bb, trunc, diff) in enumerate(rows):
        name = _name_text(raw)
        name = _clean(name, notes) if name else "grasp"
        if bb:
            c = p[i]
            box = (int(c[0, 0]), int(c[0, 1]), int(c[2, 0]), int(c[2, 1]))
            parts.append(bb_obj.format("bndbox", name, trunc, diff, *box))
        else:
            parts.append(ro_obj.format("robndbox", name, trunc, diff, *numbers[5 * i : 5 * i + 5]))
    parts.append("</annotation>\n")
    return "".join(parts)
