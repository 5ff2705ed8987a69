"""YOLO-OBB (ultralytics): ``labels/<split>/<stem>.txt`` beside ``images/<split>/<stem>.*``, one
object a line ``class x1 y1 x2 y2 x3 y3 x4 y4`` with the corners as fractions of the image
width and height, and a ``data.yaml`` whose ``names`` map class ids to names.

A tenth value on a line is a score (``yolo predict ... save_txt save_conf``). Corners are kept
in file order: p0→p1 is the opening. Reading needs each image's size (its header): a label file
whose image is not found takes the size from the reading option ``image_sizes`` (by sample id
or image stem), else its objects are left out, counted. Without a YAML (a prediction folder)
the class id is the grasp name.

The writer writes ``labels/<split>/<id>.txt``, the images beside in ``images/<split>/`` and
``data.yaml`` (``train``, ``val``, ``names``; no ``path``, so ultralytics takes the YAML's
folder as the root); negatives are left out unless ``negative_class`` names a class for them;
corners outside the image are left out (ultralytics rejects a whole file for one).
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from itertools import chain
from pathlib import Path

import numpy as np

from ..dataset import Dataset, Sample
from ..errors import DataError, Skip
from ..imageio import read_image
from ..outputs import atomic_write_text, safe_join
from ..schema import GraspSet
from . import split_assign, yamlsafe
from .base import ReadOptions, WriteOptions, WriteReport, head_lines, source_of, walk_files
from .imageinfo import image_size
from .images import LEFT_OUT, image_names, pick, place_file, search
from .quad_text import (
    NUMBER,
    first_non_number,
    format_rows,
    numbered_lines,
    numbers,
    quad_problems,
    shortest,
)

NAME = "yolo-obb"
# What the files hold (see .protocol.Format).
HOLDS_NEGATIVES = False  # unless the writing option negative_class names a class for them
HOLDS_NAMES = True  # the class names
HOLDS_SCORES = True  # a tenth value
HOLDS_QUADS = True
HOLDS_DEPTH = False
HOLDS_MASKS = False
HOLDS_EMPTY = True  # an empty label file (a background image)
ANGLE_UNIT = None  # corners only
DATA: tuple[str, ...] = ()
LABELS, IMAGES, YAML = "labels", "images", "data.yaml"
UNNAMED = "grasp"  # the class of grasps without a name
MAX_CLASS = 2**63 - 1  # class ids are int64
_WHOLE = re.compile(r"[+-]?\d{1,19}")
MAX_NAME = 200  # characters of a class name in data.yaml
COUNTS = "expected 9 (class x1 y1 x2 y2 x3 y3 x4 y4) or 10 (and a score)"


# -- detection ----------------------------------------------------------------------------------
def _split_path(path: Path | str) -> tuple[list[str], int | None]:
    """The absolute path's parts (strings: this runs for every file) and the index of its
    last ``labels`` folder, or None."""
    parts = os.path.abspath(path).split(os.sep)
    hits = [i for i, p in enumerate(parts[:-1]) if p == LABELS]
    return parts, (hits[-1] if hits else None)


def find(root: Path) -> list[Path]:
    """Every ``*.txt`` in a ``labels`` folder (or below one) at or under ``root``; a named
    file whatever its folder."""
    root = Path(root)
    files = walk_files(root, "*.txt")
    if root.is_file():
        return files
    return [f for f in files if _split_path(f)[1] is not None]


def _is_line(text: str) -> bool:
    """A class id, 8 fractions of :func:`in_frame` and an optional score."""
    toks = text.split()
    if len(toks) not in (9, 10) or isinstance(class_id(toks[0]), str):
        return False
    vals = numbers(toks[1:])
    return vals is not None and bool(in_frame(np.array([vals[:8]]))[0])


def class_id(token: str) -> int | str:
    """The class id a token names, or why it names none. As ultralytics reads it
    (``ultralytics/data/utils.py`` verify_image_label: the line's values parsed as float32,
    the class column cast to int): ``0.0``, ``+1`` and ``1e1`` are whole ids; ``0.5``, ``-1``,
    a value beyond int64 or of thousands of digits are not."""
    if not NUMBER.fullmatch(token):
        return f"class id {token[:20]!r} is not a number"
    v = int(token) if _WHOLE.fullmatch(token) else float(token)  # exact where it can be
    if not (0 <= v <= MAX_CLASS and v == int(v)):
        return f"class id {token[:20]!r} is not a whole number in 0..{MAX_CLASS}"
    return int(v)


def in_frame(frac: np.ndarray) -> np.ndarray:
    """(N,) whether ultralytics keeps each row of (N, 8) corner fractions
    (``ultralytics/data/utils.py`` verify_image_label: a polygon becomes its enclosing box
    ``segments2boxes``, whose centre x, y, width and height, in float32, must all lie in
    [0, 1]). So a corner slightly outside the image is kept when the box's centre and size are
    inside: ``-0.01 0.2 0.4 0.2 0.4 0.4 -0.01 0.4`` is kept, ``-0.3 … 0.2 …`` (centre x < 0) is
    not."""
    xy = np.asarray(frac, dtype=np.float32).reshape(-1, 4, 2)
    lo, hi = xy.min(axis=1), xy.max(axis=1)
    box = np.concatenate([(lo + hi) / np.float32(2), hi - lo], axis=1)
    return np.asarray(((box >= 0) & (box <= 1)).all(axis=1))


def sniff(path: Path) -> bool:
    """One of the first non-blank lines (up to 8) is a class id and 8 fractions (see
    :func:`in_frame`)
    (a DOTA line of pixels, or one whose category is a number, is not), with or without a
    score; the others may be bad lines (reading reports them)."""
    return any(map(_is_line, head_lines(path) or []))


# -- data.yaml ----------------------------------------------------------------------------------
def _yaml_of(path: Path, top: Path) -> Path | None:
    """The dataset YAML nearest the label file: ``data.yaml``, else the one ``*.yaml`` /
    ``*.yml`` in a folder, looking from the file's folder up to ``top``."""
    folder = Path(os.path.abspath(path)).parent
    top = Path(os.path.abspath(top))
    while True:
        names = _yaml_files(str(folder), os.stat(folder).st_mtime_ns)
        if YAML in names:
            return folder / YAML
        if len(names) == 1:
            return folder / names[0]
        if len(names) > 1:
            raise DataError(f"several YAML files and no {YAML}: {', '.join(names)}", folder)
        if folder == top or folder == folder.parent or not folder.is_relative_to(top):
            return None
        folder = folder.parent


@lru_cache(maxsize=64)
def _yaml_files(folder: str, mtime_ns: int) -> tuple[str, ...]:
    """The YAML files of a folder (cached by its modification time: a labels folder is
    listed once, not once per label file)."""
    return tuple(
        sorted(
            e.name
            for e in os.scandir(folder)
            if e.name.endswith((".yaml", ".yml")) and e.is_file() and not e.name.startswith(".")
        )
    )


def class_names(yaml_path: Path) -> dict[int, str]:
    """A dataset YAML's ``names`` (a list, or a mapping of whole ids to names)."""
    st = os.stat(yaml_path)
    return _names(str(yaml_path), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=64)
def _names(path: str, mtime_ns: int, size: int) -> dict[int, str]:
    doc = yamlsafe.load(path)
    names = doc.get("names") if isinstance(doc, dict) else None
    if isinstance(names, list):
        names = dict(enumerate(names))
    if not isinstance(names, dict) or not names:
        raise DataError("no `names` (a list or a mapping of class ids to names)", path)
    out: dict[int, str] = {}
    for k, v in names.items():
        if not isinstance(k, int) or isinstance(k, bool) or not 0 <= k <= MAX_CLASS:
            raise DataError(f"`names` keys must be whole class ids 0..{MAX_CLASS} (0: cup)", path)
        if isinstance(v, bool) or not isinstance(v, str | int) or len(str(v)) > MAX_NAME:
            why = f"must be a name of at most {MAX_NAME} characters, not {repr(v)[:40]}"
            raise DataError(f"`names` of class {k} {why}", path)
        out[k] = str(v)
    return out


# -- reading ------------------------------------------------------------------------------------
def _dataset_root(path: Path, root: Path) -> Path:
    """The folder that holds ``labels/`` (and ``images/``) when ``root`` lies in it, else
    ``root``: images may be read from there."""
    parts, i = _split_path(path)
    if i is None:
        return root
    top = os.sep.join(parts[:i]) or os.sep
    real = os.path.abspath(root)
    return Path(top) if real == top or real.startswith(top.rstrip(os.sep) + os.sep) else root


def split_of(path: Path) -> str | None:
    """The folders between ``labels`` and the file (``train``), or None."""
    parts, i = _split_path(path)
    return None if i is None else "/".join(parts[i + 1 : -1]) or None


def _image(path: Path, root: Path, opts: ReadOptions) -> tuple[Path | None, Skip | None]:
    """``images/`` in place of the last ``labels`` of the label's path, then the usual search
    (see :mod:`.images`)."""
    names = image_names(path.stem)
    parts, i = _split_path(path)
    mirror: list[str] = []
    if i is not None:
        folder = os.sep.join([*parts[:i], IMAGES, *parts[i + 1 : -1]])
        mirror = [os.path.join(folder, n) for n in names]
    cands = chain(mirror, search(path, root, opts, names))
    return pick(cands, path, _dataset_root(path, root), opts)


def _size(image: Path | None) -> tuple[int, int] | None:
    """(width, height) from the header; other formats (TIFF, WebP) are decoded."""
    if image is None:
        return None
    size = image_size(image)
    if size is None:
        try:
            h, w = read_image(image).shape[:2]
        except DataError:
            return None
        size = (int(w), int(h))
    return size


def _parse(path: Path, names: dict[int, str] | None, yaml_path: Path | None):
    """(line, class id, 8 fractions, score) of every well-formed line, and a Skip for each
    other line."""
    rows: list[tuple[int, int, list[float], float]] = []
    skips: list[Skip] = []
    for n, body in numbered_lines(path):
        toks = body.split()
        why = None
        vals = numbers(toks[1:])
        cls = class_id(toks[0])
        if len(toks) not in (9, 10):
            why = f"{len(toks)} values, {COUNTS}"
        elif isinstance(cls, str):
            why = cls
        elif vals is None:
            why = f"non-numeric value {first_non_number(toks[1:])}"
        elif names is not None and cls not in names:
            why = f"class id {cls} is not in the names of {yaml_path}"
        if why is not None or vals is None or isinstance(cls, str):
            skips.append(Skip(str(path), why or "", n))
            continue
        rows.append((n, cls, vals[:8], vals[8] if len(vals) == 9 else np.nan))
    inside = in_frame(np.array([r[2] for r in rows], dtype=np.float64).reshape(-1, 8))
    why = (
        "enclosing box outside [0, 1] (values are fractions of the image width and height; "
        "its centre and size must lie in [0, 1], as ultralytics checks)"
    )
    skips += [Skip(str(path), why, r[0]) for r, ok in zip(rows, inside, strict=True) if not ok]
    return [r for r, ok in zip(rows, inside, strict=True) if ok], skips


def read_file(
    path: Path, root: Path | None = None, opts: ReadOptions | None = None
) -> tuple[list[Sample], list[Skip]]:
    """One sample per label file, its id the file's stem (``split`` in its meta); a Skip per
    bad line, and one for all the file's objects when the image size is unknown."""
    path = Path(path)
    root = path.parent if root is None else Path(root)
    opts = opts or ReadOptions()
    yaml_path = _yaml_of(path, _dataset_root(path, root))
    names = None if yaml_path is None else class_names(yaml_path)
    rows, skips = _parse(path, names, yaml_path)
    sid = path.stem
    image, img_skip = _image(path, root, opts)
    if img_skip is not None:
        skips.append(img_skip)
    given = opts.image_sizes or {}
    size = _size(image) or given.get(sid)
    if rows and size is None:
        what = f"size of image {image} unknown" if image else "no image found"
        skips.append(
            Skip(
                str(path),
                f"{what} to scale the fractions by (nor a size for {sid!r} from the "
                f"ground truth): its {len(rows)} object(s) left out",
                None,
                len(rows),
            )
        )
        return [], skips
    lines = np.array([r[0] for r in rows], dtype=np.int64)
    frac = np.array([r[2] for r in rows], dtype=np.float64).reshape(-1, 4, 2)
    corners = frac * np.asarray(size or (1, 1), dtype=np.float64)
    why = quad_problems(corners)
    bad = why != ""
    skips += [Skip(str(path), str(why[i]), int(lines[i])) for i in np.flatnonzero(bad)]
    keep = ~bad
    ids = [r[1] for r, k in zip(rows, keep, strict=True) if k]
    grasps = GraspSet.from_corners(
        corners[keep],
        name=np.array([names[c] if names else str(c) for c in ids], dtype=object),
        score=np.array([r[3] for r in rows], dtype=np.float64)[keep],
    )
    meta: dict = {}
    if (split := split_of(path)) is not None:
        meta["split"] = split
    if img_skip is not None:
        meta[LEFT_OUT] = True
    sample = Sample(sid, grasps, image=image, annotation=path, size=size, meta=meta)
    return [sample], sorted(skips, key=lambda s: s.line or 0)


# -- writing ------------------------------------------------------------------------------------
def _class_of(g: GraspSet, opts: WriteOptions) -> np.ndarray:
    """Each grasp's class name: its name (UNNAMED where none), ``negative_class`` for a
    negative where it is set, "" for a negative left out."""
    names = np.where(g.name == "", UNNAMED, g.name).astype(object)
    names[~g.label] = opts.negative_class or ""
    return names


def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """``labels/<split>/<id>.txt`` per sample, its image in ``images/<split>/``, and
    ``data.yaml``; see the module docstring for what is left out."""
    import yaml

    opts = opts or WriteOptions()
    out = Path(out)
    rep = WriteReport()
    splits = split_assign.assign(ds.samples, opts)
    classes = [c for s in ds.samples for c in set(_class_of(s.grasps, opts).tolist()) if c]
    order = list(opts.classes) if opts.classes is not None else sorted(set(classes))
    ids = {c: i for i, c in enumerate(order)}
    scored = 0
    stems = _stems(ds.samples, splits)
    for s, split, stem in zip(ds.samples, splits, stems, strict=True):
        g, src = s.grasps, str(s.annotation or s.id)
        cls = _class_of(g, opts)
        keep = cls != ""
        if (~keep).any():
            why = "negative grasps: not stored (the writing option negative_class names a class)"
            rep.skips.append(Skip(source_of(s, False), why, count=int((~keep).sum())))
        unknown = keep & ~np.isin(cls, order)
        if unknown.any():
            shown = ", ".join(sorted(set(cls[unknown].tolist())))
            why = f"class name(s) {shown} not in the writing option classes"
            rep.skips.append(Skip(src, why, count=int(unknown.sum())))
        keep &= ~unknown
        size = _size(s.image) or s.size
        if size is None and keep.any():
            why = "image size unknown (no image header, no size): the sample is left out"
            rep.skips.append(Skip(src, why, count=int(keep.sum())))
            continue
        wh = np.asarray(size or (1, 1), dtype=np.float64)
        c = g.corners
        finite = np.isfinite(c).all(axis=(1, 2))
        if (keep & ~finite).any():
            rep.skips.append(Skip(src, "non-finite corners", count=int((keep & ~finite).sum())))
        keep &= finite
        with np.errstate(invalid="ignore"):
            inside = ((c >= -1e-6) & (c <= wh + 1e-6)).all(axis=(1, 2))
        if (keep & ~inside).any():
            why = "corner outside the image (YOLO-OBB fractions must lie in [0, 1])"
            rep.skips.append(Skip(src, why, count=int((keep & ~inside).sum())))
        keep &= inside
        frac = np.clip(c[keep] / wh, 0.0, 1.0).reshape(-1, 8)
        score = g.score[keep]
        has = np.isfinite(score)
        scored += int(has.sum())
        txt = shortest(np.where(has, score, 0.0)).tolist()
        tail = [f" {t}" if h else "" for t, h in zip(txt, has.tolist(), strict=True)]
        lines = [
            f"{ids[k]} {r}{t}\n"
            for k, r, t in zip(cls[keep].tolist(), format_rows(frac), tail, strict=True)
        ]
        atomic_write_text(safe_join(out, f"{LABELS}/{split}/{stem}.txt"), "".join(lines))
        rep.files += 1
        rep.grasps += len(lines)
        if s.image is not None and opts.images != "none":
            dst = safe_join(out, f"{IMAGES}/{split}/{stem}{Path(s.image).suffix}")
            rep.images += int(place_file(Path(s.image), dst, opts.images))
    doc = _yaml_doc(sorted(set(splits)), order, rep)
    atomic_write_text(out / YAML, yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    rep.files += 1
    if scored:
        rep.notes.append(
            f"{scored} grasp(s) written with a score (a tenth value, as `yolo predict` "
            "save_conf writes): ultralytics training reads 9 values a line"
        )
    if any(s.depth is not None or s.mask is not None for s in ds.samples):
        rep.notes.append("depth and mask images are not part of the YOLO-OBB layout")
    return rep


def _stems(samples: list[Sample], splits: list[str]) -> list[str]:
    """Each sample's name under ``labels/<split>/``: its id, less the ``labels/<split>/``
    prefix that reading gives a stem found in two splits (so that what graspdata writes,
    graspdata reads back with the same ids). DataError for two samples that would then
    write one file."""
    from ..outputs import output_key

    stems: list[str] = []
    seen: dict[str, Sample] = {}
    for s, split in zip(samples, splits, strict=True):
        read_in = s.meta.get("split")
        prefix = f"{LABELS}/{read_in}/"
        stem = s.id[len(prefix) :] if read_in and s.id.startswith(prefix) else s.id
        first = seen.setdefault(output_key(f"{split}/{stem}"), s)
        if first is not s:
            raise DataError(
                f"samples {first.id!r} and {s.id!r} would both be written as "
                f"{LABELS}/{split}/{stem}.txt (give them different splits: `split_csv`)"
            )
        stems.append(stem)
    return stems


def _yaml_doc(splits: list[str], order: list[str], rep: WriteReport) -> dict:
    """``data.yaml``: every split as ``<split>: images/<split>``; ``train`` and ``val`` are
    required, so a missing ``val`` points at the training images (a note)."""
    doc: dict = {s: f"{IMAGES}/{s}" for s in splits}
    if "train" not in doc:
        doc = {"train": doc.get("val", f"{IMAGES}/train"), **doc}
    if "val" not in doc:
        doc["val"] = doc["train"]
        rep.notes.append(
            "no validation split (the writing option split_fraction makes one): "
            f"data.yaml's val is {doc['val']}"
        )
    doc["names"] = dict(enumerate(order))
    return doc
