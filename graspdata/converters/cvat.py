"""CVAT for images 1.1 XML: one ``annotations.xml`` holds every image of a task.

``<image id name width height>`` elements, each with ``<box label xtl ytl xbr ybr rotation
occluded z_order>`` (rotation in degrees, clockwise on screen, about the box centre; CVAT
rotates the corners tl, tr, br, bl of the unrotated box) and four-point ``<polygon
points="x,y;…">``. A rotated box is exactly the grasp schema's rectangle: centre = the box
centre, ``w`` = xbr − xtl (the top edge tl→tr, the opening), ``h`` = ybr − ytl, θ = rotation.
A polygon's corners are read in file order (p0→p1 the opening). ``occluded``, ``z_order`` and
whether a grasp was a polygon are the grasps' ``data`` columns ``occluded``, ``z_order`` and
``polygon``. Parsed with :func:`.xmlsafe.parse` (no DTD, no entities).
"""

from __future__ import annotations

import os
import re
from collections import Counter
from pathlib import Path

import numpy as np
from lxml import etree

from ..dataset import Dataset, Sample
from ..errors import DataError, Skip, UsageError
from ..geometry import RECT_TOL, corners_from_params, params_from_corners
from ..imageio import IMAGE_EXTS
from ..outputs import atomic_write_bytes, safe_join
from ..schema import GraspSet
from .base import (
    TOO_LARGE,
    ReadOptions,
    WriteOptions,
    WriteReport,
    finite_values,
    source_of,
    walk_files,
)
from .imageinfo import image_size, read_header
from .images import LEFT_OUT, image_names, locate, place_file
from .numbers import plain_decimals
from .voc_write import _INVALID_XML
from .xmlsafe import parse

NAME = "cvat"
# What the file holds (see .protocol.Format).
HOLDS_NEGATIVES = False
HOLDS_NAMES = True
HOLDS_SCORES = False
HOLDS_QUADS = True  # a quad that is not a rectangle is written as a <polygon>
HOLDS_DEPTH = False
HOLDS_MASKS = False
HOLDS_EMPTY = True
ANGLE_UNIT = "deg"
DATA = ("occluded", "z_order", "polygon")
FILENAME = "annotations.xml"
IMAGES_DIR = "images"
DEFAULT_LABEL = "grasp"
DECIMALS = 10  # CVAT writes 2; 10 keeps chains through other formats within 1e-6 px
HEAD_BYTES = 65536

_ROOT_RE = re.compile(
    rb"^(?:\xef\xbb\xbf)?\s*(?:<\?xml[^>]*\?>\s*)?(?:<!--.*?-->\s*)*"
    rb"(?:<!DOCTYPE[^>\[]*>\s*)?(?:<!--.*?-->\s*)*<annotations[\s>]",
    re.S,
)
_CVAT_CHILD = re.compile(rb"<(?:version|meta|image)[\s>]")
_BOX_KEYS = ("xtl", "ytl", "xbr", "ybr")


# -- finding and sniffing -------------------------------------------------------------------------
def sniff(path: Path) -> bool:
    """Root element ``<annotations>`` and, in the first 64 KiB, a ``<version>``, ``<meta>`` or
    ``<image>`` (no parse). Pascal-VOC files have the root ``<annotation>``."""
    try:
        with open(path, "rb") as f:
            head = f.read(HEAD_BYTES)
    except OSError:
        return False
    m = _ROOT_RE.match(head)
    return bool(m and _CVAT_CHILD.search(head, m.end()))


def find(root: Path) -> list[Path]:
    """Every ``*.xml`` under ``root`` that :func:`sniff` takes for CVAT; a named file whatever
    it holds (reading it then says what is wrong)."""
    root = Path(root)
    files = walk_files(root, "*.xml")
    return files if root.is_file() else [p for p in files if sniff(p)]


# -- reading --------------------------------------------------------------------------------------
class _Bad(Exception):
    """One shape that cannot be a grasp, and why."""


def _number(el: etree._Element, key: str, default: str | None = None) -> float:
    text = el.get(key, default)
    if text is None:
        raise _Bad(f"<{el.tag}> has no {key}")
    try:
        v = float(text)
    except ValueError:
        raise _Bad(f"<{el.tag}> {key} {text.strip()[:40]!r} is not a number") from None
    if not finite_values(v):
        what = TOO_LARGE if np.isfinite(v) else "not a finite number"
        raise _Bad(f"<{el.tag}> {key} {text.strip()[:40]}: {what}")
    return v


def _box(el: etree._Element) -> tuple[float, ...]:
    """(cx, cy, w, h, θ in radians) of a rotated box: its corners tl, tr, br, bl turned
    clockwise by ``rotation`` degrees about the centre are the schema's formula's."""
    x0, y0, x1, y1 = (_number(el, k) for k in _BOX_KEYS)
    rot = _number(el, "rotation", "0")
    if not (x1 > x0 and y1 > y0):
        raise _Bad(f"<box> {x0:g},{y0:g} to {x1:g},{y1:g} has no positive size")
    return (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0, np.radians(rot)


def _polygon(el: etree._Element) -> np.ndarray:
    text = el.get("points")
    if text is None:
        raise _Bad("<polygon> has no points")
    pairs = [p for p in text.strip().split(";") if p.strip()]
    if len(pairs) != 4:
        raise _Bad(f"<polygon> has {len(pairs)} points; a grasp needs 4")
    shown = repr(text.strip()[:60])
    values = [p.split(",") for p in pairs]
    if any(len(v) != 2 for v in values):
        raise _Bad(f"<polygon> points {shown} are not x,y pairs")
    try:
        pts = np.array([[float(v) for v in xy] for xy in values], dtype=np.float64)
    except ValueError:
        raise _Bad(f"<polygon> points {shown} are not x,y numbers") from None
    if not finite_values(pts).all():
        raise _Bad(f"<polygon> points: a value is not finite or {TOO_LARGE}")
    _, _, w, h, _ = params_from_corners(pts[None])
    if not (w[0] > 0 and h[0] > 0):
        raise _Bad("<polygon> has a zero-length first or second edge")
    return pts


def _int_attr(el: etree._Element, key: str) -> int:
    """A whole-number attribute (0 where absent) within int64, as CVAT writes it (Datumaro
    reads it with ``int()``)."""
    text = el.get(key, "0")
    try:
        v = int(text) if len(text) <= 40 else None
    except ValueError:
        v = None
    if v is None or not -(2**63) <= v < 2**63:
        raise _Bad(f"<{el.tag}> {key} {text.strip()[:40]!r} is not a whole number within int64")
    return v


def _size(el: etree._Element, path: Path, skips: list[Skip]) -> tuple[int, int] | None:
    try:
        w, h = int(el.get("width", "0")), int(el.get("height", "0"))
    except ValueError:
        why = f"<image> width/height {el.get('width')!r}/{el.get('height')!r}: size unknown"
        skips.append(Skip(str(path), why, el.sourceline, 0))
        return None
    return (w, h) if w > 0 and h > 0 else None


def _sample_id(name: str) -> str:
    """The name without its image extension; only its file name where it is absolute or
    climbs out with ``..`` (an id names output paths)."""
    parts = name.replace("\\", "/").split("/")
    if name.startswith(("/", "\\")) or ".." in parts or ":" in parts[0]:
        name = parts[-1]
    stem, ext = os.path.splitext(name)
    return stem if ext.lower() in IMAGE_EXTS else name


def read_file(
    path: Path, root: Path | None = None, opts: ReadOptions | None = None
) -> tuple[list[Sample], list[Skip]]:
    """One sample per ``<image>``; a Skip (file, line) for every shape left out and for every
    ``<track>`` (CVAT for video)."""
    path = Path(path)
    opts = opts or ReadOptions()
    if opts.opening_edge not in ("w", "h"):
        raise UsageError(f"opening edge must be w or h, not {opts.opening_edge!r}")
    top = parse(path)
    if top.tag != "annotations":
        raise DataError(f"root element is <{top.tag}>, not <annotations>", path, top.sourceline)
    skips: list[Skip] = []
    images = []
    for el in top:
        if el.tag == "image":
            images.append(el)
        elif el.tag == "track":
            why = "<track> (CVAT for video) not read: export the task as CVAT for images"
            skips.append(Skip(str(path), why, el.sourceline, max(len(el), 1)))
    samples = []
    for el, sid in zip(images, _ids(images), strict=True):
        if not el.get("name"):
            skips.append(Skip(str(path), "<image> has no name: left out", el.sourceline, len(el)))
            continue
        samples.append(_sample(el, sid, path, root, opts, skips))
    return samples, skips


def _ids(images: list[etree._Element]) -> list[str]:
    """Each ``<image>``'s sample id: its name without the image extension; where that repeats,
    qualified by the image's ``subset`` as ``<subset>/<id>`` (a project export, whose subsets
    may hold the same names: CVAT's importer and Datumaro key an item by (subset, name));
    where it still repeats, the name with its extension (qualified likewise)."""
    names = [el.get("name") or "" for el in images]
    subsets = [_subset(el) for el in images]
    stems = [_sample_id(n) for n in names]
    twice = Counter(stems)
    ids = [f"{u}/{s}" if twice[s] > 1 and u else s for s, u in zip(stems, subsets, strict=True)]
    twice = Counter(ids)
    return [
        (f"{u}/{n}" if u else n) if twice[i] > 1 else i
        for i, n, u in zip(ids, names, subsets, strict=True)
    ]


def _subset(el: etree._Element) -> str:
    """The ``subset`` of an ``<image>`` of a project export ("" where none), slashes and a
    bare ``..`` made harmless: it becomes a folder of output paths."""
    subset = re.sub(r"[/\\]", "_", (el.get("subset") or "").strip())
    return "" if subset in (".", "..") else subset


def _sample(
    el: etree._Element,
    sid: str,
    path: Path,
    root: Path | None,
    opts: ReadOptions,
    skips: list[Skip],
) -> Sample:
    boxes: list[tuple[float, ...]] = []
    quads: list[np.ndarray] = []
    names, occluded, z_order, polygon = [], [], [], []
    for shape in el:
        try:
            if shape.tag not in ("box", "polygon"):
                raise _Bad(f"<{shape.tag}> is not a grasp (a <box> or 4-point <polygon>)")
            z = _int_attr(shape, "z_order")
            if shape.tag == "box":
                boxes.append(_box(shape))
            else:
                quads.append(_polygon(shape))
        except _Bad as e:
            skips.append(Skip(str(path), f"{e}: left out", shape.sourceline))
            continue
        names.append(shape.get("label") or "")
        occluded.append(shape.get("occluded") == "1")
        z_order.append(z)
        polygon.append(shape.tag == "polygon")
    is_poly = np.array(polygon, dtype=bool)
    c = np.zeros((len(polygon), 4, 2))
    c[~is_poly] = corners_from_params(*np.array(boxes, dtype=np.float64).reshape(-1, 5).T)
    c[is_poly] = np.array(quads, dtype=np.float64).reshape(-1, 4, 2)
    if opts.opening_edge == "h":
        c = np.roll(c, -1, axis=1)  # the opening is the second edge: start the corners there
    data = {
        "occluded": np.array(occluded, dtype=bool),
        "z_order": np.array(z_order, dtype=np.int64),
        "polygon": is_poly,
    }
    grasps = GraspSet.from_corners(c, name=np.array(names, dtype=object), data=data)
    name = el.get("name", "")
    subset = el.get("subset")
    wanted = [name, *([f"{IMAGES_DIR}/{subset}/{name}"] if subset else []), f"{IMAGES_DIR}/{name}"]
    image, skip = locate(path, root, opts, [n for w in wanted for n in image_names(w)])
    meta: dict = {"cvat_name": name}
    if _subset(el):
        meta["split"] = _subset(el)  # what YOLO-OBB writes as its split folder
    if skip is not None:
        skips.append(skip)
        meta[LEFT_OUT] = True
    size = _size(el, path, skips) or image_size(image)
    return Sample(id=sid, grasps=grasps, image=image, annotation=path, size=size, meta=meta)


# -- writing --------------------------------------------------------------------------------------
def _text(value: str, bad: list[int]) -> str:
    """``value`` with characters XML 1.0 cannot hold replaced by U+FFFD (counted in ``bad``)."""
    if _INVALID_XML.search(value):
        bad[0] += 1
        return _INVALID_XML.sub("\ufffd", value)
    return value


def _image_name(s: Sample, place: bool, used: set[str]) -> str:
    """The ``<image name>``: with the image written, ``<id><ext>`` (under ``images/``); else the
    name it was read with, or the image's own file name, or the id; ``<id><ext>`` where that
    name is taken."""
    ext = Path(s.image).suffix if s.image is not None else ""
    own = f"{s.id}{ext}"
    if place or s.image is None:
        name = own if s.image is not None else s.meta.get("cvat_name") or s.id
    else:
        name = s.meta.get("cvat_name") or Path(s.image).name
    if name in used:
        name = own
    if name in used:
        raise DataError(f"two samples would both be written as <image name={name!r}>")
    used.add(name)
    return name


def _boxes(c: np.ndarray, polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per grasp: whether it is written as a rotated ``<box>`` (its corners are the box
    formula's, in its winding, within RECT_TOL; it was not read as a polygon), and the box
    values (xtl, ytl, xbr, ybr, rotation in degrees in [0, 360))."""
    x, y, w, h, _ = params_from_corners(c)
    e0 = c[:, 1] - c[:, 0]
    a = np.arctan2(e0[:, 1], e0[:, 0])
    box = (np.abs(corners_from_params(x, y, w, h, a) - c) <= RECT_TOL).all(axis=(1, 2))
    deg = np.mod(np.degrees(a), 360.0)
    deg = np.where(deg >= 360.0, 0.0, deg)
    values = np.stack([x - w / 2, y - h / 2, x + w / 2, y + h / 2, deg], axis=1)
    return box & ~polygon, values


def _column(g: GraspSet, key: str, dtype) -> np.ndarray:
    col = g.data.get(key)
    return np.zeros(len(g), dtype=dtype) if col is None else np.asarray(col, dtype=dtype)


def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """``annotations.xml`` in ``out`` with a ``<meta>`` block naming every label (what CVAT
    needs to import it), images under ``images/`` per ``opts.images``. Negatives are skipped
    (counted)."""
    opts = opts or WriteOptions()
    if opts.opening_edge not in ("w", "h"):
        raise UsageError(f"opening edge must be w or h, not {opts.opening_edge!r}")
    out = Path(out)
    rep = WriteReport()
    place = opts.images != "none"
    used: set[str] = set()
    bad = [0]
    no_size = 0
    labels: dict[str, None] = {}
    top = etree.Element("annotations")
    etree.SubElement(top, "version").text = "1.1"
    meta = etree.SubElement(top, "meta")
    task = etree.SubElement(meta, "task")
    etree.SubElement(task, "name").text = "graspdata"
    etree.SubElement(task, "size").text = str(len(ds.samples))
    etree.SubElement(task, "mode").text = "annotation"
    etree.SubElement(task, "overlap").text = "0"
    label_el = etree.SubElement(task, "labels")
    for i, s in enumerate(ds.samples):
        neg = ~s.grasps.label
        if neg.any():
            why = "negative grasp: CVAT holds positives only"
            rep.skips.append(Skip(source_of(s, False), why, None, int(neg.sum())))
        g = s.grasps[~neg]
        name = _image_name(s, place, used)
        if place and s.image is not None:
            rep.images += int(
                place_file(Path(s.image), safe_join(out, f"{IMAGES_DIR}/{name}"), opts.images)
            )
        size = s.size
        if size is None:
            hdr = read_header(s.image)
            size = hdr.size if hdr is not None else None
        if size is None:
            no_size += 1
        img = etree.SubElement(top, "image", id=str(i), name=_text(name, bad))
        img.set("width", str(size[0] if size else 0))
        img.set("height", str(size[1] if size else 0))
        c = np.roll(g.corners, 1, axis=1) if opts.opening_edge == "h" else g.corners
        box, values = _boxes(c, _column(g, "polygon", bool))
        nums = plain_decimals(values, DECIMALS, point=True).tolist()
        pts = plain_decimals(c.reshape(-1, 8), DECIMALS, point=True).tolist()
        occluded, z_order = _column(g, "occluded", bool), _column(g, "z_order", np.int64)
        for k in range(len(g)):
            name_k = g.name[k]  # None or NaN (an empty CSV cell) is no name
            label = _text(name_k, bad) if isinstance(name_k, str) and name_k else DEFAULT_LABEL
            labels.setdefault(label)
            attrs = {"label": label, "source": "manual", "occluded": str(int(occluded[k]))}
            if box[k]:
                attrs.update(zip((*_BOX_KEYS, "rotation"), nums[k], strict=True))
                tag = "box"
            else:
                p = pts[k]
                attrs["points"] = ";".join(f"{p[j]},{p[j + 1]}" for j in range(0, 8, 2))
                tag = "polygon"
            attrs["z_order"] = str(int(z_order[k]))
            etree.SubElement(img, tag, attrs)
        rep.grasps += len(g)
    for label in labels or {DEFAULT_LABEL: None}:
        el = etree.SubElement(label_el, "label")
        etree.SubElement(el, "name").text = label
        etree.SubElement(el, "type").text = "any"
        etree.SubElement(el, "attributes")
    data = etree.tostring(top, xml_declaration=True, encoding="utf-8", pretty_print=True)
    atomic_write_bytes(safe_join(out, FILENAME), data)
    rep.files = 1
    if bad[0]:
        rep.notes.append(f"{bad[0]} names held characters XML 1.0 cannot store: written as U+FFFD")
    if no_size:
        rep.notes.append(f"{no_size} samples have no known image size: width/height written as 0")
    return rep
