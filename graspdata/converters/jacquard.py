"""Jacquard grasp files: ``<scene>_<object>_grasps.txt``, one grasp a line ``x;y;θ;w;h``.

θ is in degrees, positive clockwise on screen (our sense), ``w`` the opening, ``h`` the jaw;
the real files use CRLF and repeat (x, y, θ, w) with several jaws. Each file is paired with
``<id>_RGB.png``, ``<id>_perfect_depth.tiff`` (else ``<id>_stereo_depth.tiff``) and
``<id>_mask.png`` beside it.

The format cannot store negative grasps, names, scores or non-rectangular quads: the writer
skips negatives (counted) and writes a quad as its first-edge rectangle (a note). GG-CNN drops
the last character of every line, so every line written ends with CRLF, the last one too.
"""

from __future__ import annotations

from itertools import repeat
from pathlib import Path

import numpy as np

from .. import angles
from ..dataset import Dataset, Sample
from ..errors import DataError, Skip
from ..geometry import RECT_TOL, corners_from_params
from ..imageio import encode_image, read_image
from ..outputs import atomic_write_bytes, safe_join, write_new
from ..schema import GraspSet
from .base import (
    TOO_LARGE,
    ReadOptions,
    WriteOptions,
    WriteReport,
    finite_rows,
    finite_values,
    head_lines,
    read_lines,
    source_of,
    walk_files,
)
from .imageinfo import PNG_SIGNATURE, image_size
from .images import LEFT_OUT, locate, place_file
from .numbers import plain_decimal_strings

NAME = "jacquard"
# What the files hold (see .protocol.Format).
HOLDS_NEGATIVES = False
HOLDS_NAMES = False
HOLDS_SCORES = False
HOLDS_QUADS = False
HOLDS_DEPTH = True
HOLDS_MASKS = True
HOLDS_EMPTY = False
ANGLE_UNIT = "deg"
DATA: tuple[str, ...] = ()
IMAGE_SUFFIX = ".png"  # the one image format written (<id>_RGB.png); others are re-encoded
SUFFIX = "_grasps.txt"
DEPTH_SUFFIXES = ("_perfect_depth.tiff", "_stereo_depth.tiff")
# Kept corners further than this (px) from their first-edge rectangle are "not a rectangle".
_SNIFF_LINES = 5


# -- reading ------------------------------------------------------------------------------------
def find(root: Path) -> list[Path]:
    """Every ``*_grasps.txt`` under ``root``, recursively, sorted, no backups."""
    return walk_files(Path(root), f"*{SUFFIX}")


def sniff(path: Path) -> bool:
    """The first non-blank lines each hold five ``;``-separated numbers."""
    lines = head_lines(path, limit=_SNIFF_LINES)
    if not lines:
        return False
    for ln in lines:
        parts = ln.split(";")
        if len(parts) != 5:
            return False
        try:
            [float(p) for p in parts]
        except ValueError:
            return False
    return True


def _sample_files(
    path: Path, root: Path, opts: ReadOptions, sid: str, skips: dict[str, Skip]
) -> tuple[Path | None, Path | None, Path | None]:
    """(RGB image, depth, mask) of sample ``sid``; in ``skips`` (by "image", "depth image",
    "mask") a Skip for one found where it may not be read."""
    found = []
    for what, names in (
        ("image", [f"{sid}_RGB.png"]),
        ("depth image", [f"{sid}{s}" for s in DEPTH_SUFFIXES]),
        ("mask", [f"{sid}_mask.png"]),
    ):
        f, skip = locate(path, root, opts, names, what=what)
        if skip:
            skips[what] = skip
        found.append(f)
    return found[0], found[1], found[2]


def _parse_lines(path: Path) -> tuple[np.ndarray, np.ndarray, list[Skip]]:
    """(N, 5) values of the good records and their 1-based line numbers, streamed batch by
    batch; a Skip for every bad record. No fixed-width arrays: a very long line costs its
    own length, once."""
    values, numbers, skips = [], [], []
    start = 0
    for lines in read_lines(path):
        stripped = list(map(str.strip, lines))
        nums = np.arange(start + 1, start + 1 + len(lines))
        start += len(lines)
        if "" in stripped:  # blank lines are ignored
            keep = [i for i, ln in enumerate(stripped) if ln]
            stripped, nums = [stripped[i] for i in keep], nums[keep]
        nfields = np.fromiter(map(str.count, stripped, repeat(";")), np.int64, len(stripped)) + 1
        five = nfields == 5
        v = np.full((len(stripped), 5), np.nan)
        text = set()  # rows with a field that is not a number
        try:
            fields = ";".join(
                stripped if five.all() else [stripped[i] for i in np.flatnonzero(five)]
            )
            v[five] = np.array(list(map(float, fields.split(";"))), np.float64).reshape(-1, 5)
        except ValueError:  # line by line, to name the lines
            for i in np.flatnonzero(five).tolist():
                try:
                    v[i] = list(map(float, stripped[i].split(";")))
                except ValueError:
                    text.add(i)
        ok = finite_rows(v) & (v[:, 3] > 0) & (v[:, 4] > 0)  # NaN rows (bad lines) fail too
        if not ok.all():
            for i in np.flatnonzero(~ok).tolist():
                skips.append(Skip(str(path), _why(nfields[i], i in text, v[i]), int(nums[i])))
            v, nums = v[ok], nums[ok]
        values.append(v)
        numbers.append(nums)
    if not values:
        return np.zeros((0, 5)), np.zeros(0, np.int64), skips
    if len(values) == 1:
        return values[0], numbers[0], skips
    return np.concatenate(values), np.concatenate(numbers), skips


def _why(nfields: int, text: bool, row: np.ndarray) -> str:
    """Why a record was left out (only called for bad records)."""
    if nfields != 5:
        return f"{nfields} fields, expected 5 (x;y;theta;w;h)"
    if text:
        return "non-numeric value"
    if not np.isfinite(row).all():
        return "NaN or infinite value"
    if not finite_values(row).all():
        return TOO_LARGE
    return "non-positive size (w or h <= 0)"


def read_file(
    path: Path, root: Path | None = None, opts: ReadOptions | None = None
) -> tuple[list[Sample], list[Skip]]:
    """One sample per grasp file; its id is the file name without ``_grasps.txt``."""
    path = Path(path)
    root = path.parent if root is None else root
    opts = opts or ReadOptions()
    values, _, skips = _parse_lines(path)
    sid = path.name[: -len(SUFFIX)] if path.name.endswith(SUFFIX) else path.stem
    x, y, t, w, h = values.T
    grasps = GraspSet.from_params(x, y, w, h, np.radians(t))
    meta: dict = {} if len(values) or skips else {"empty_files": {str(path): "grasps"}}
    image_skips: dict[str, Skip] = {}
    image, depth, mask = _sample_files(path, root, opts, sid, image_skips)
    skips += image_skips.values()
    if "image" in image_skips:
        meta[LEFT_OUT] = True
    try:
        rel = path.parent.resolve().relative_to(Path(root).resolve())
        if rel.parts:
            meta["jacquard_dir"] = rel.as_posix()
    except ValueError:
        pass
    sample = Sample(
        id=sid,
        grasps=grasps,
        image=image,
        depth=depth,
        mask=mask,
        annotation=path,
        size=image_size(image),
        meta=meta,
    )
    return [sample], skips


# -- writing ------------------------------------------------------------------------------------
def _out_base(sample: Sample) -> str:
    sub = sample.meta.get("jacquard_dir") if "/" not in sample.id else None
    return f"{sub}/{sample.id}" if sub else sample.id


def _is_png(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(8) == PNG_SIGNATURE


def _reencode(src: Path, dst: Path, ext: str) -> None:
    atomic_write_bytes(dst, encode_image(read_image(src), ext))


def _place(src: Path | None, dst: Path, mode: str, ext: str, notes: set[str]) -> int:
    """Copy/link ``src`` to ``dst``, re-encoding when ``src`` is not already ``ext``."""
    if mode == "none" or src is None:
        return 0
    src = Path(src)
    if not src.is_file():
        raise DataError("image file not found", src)
    native = _is_png(src) if ext == ".png" else src.suffix.lower() in (".tif", ".tiff")
    if native:
        return int(place_file(src, dst, mode))
    _reencode(src, dst, ext)
    if mode == "link":
        notes.add(f"images that are not {ext[1:].upper()} were re-encoded, not linked")
    return 1


def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """``<id>_grasps.txt`` per sample (CRLF, every line ended), images beside it."""
    opts = opts or WriteOptions()
    rep = WriteReport()
    notes: set[str] = set()
    seen: set[Path] = set()
    folders: set[str] = set()
    empty = 0
    for s in ds.samples:
        g = s.grasps
        src = str(s.annotation or s.id)
        neg = ~(g.label | HOLDS_NEGATIVES)
        if neg.any():
            why = "negative grasps: Jacquard stores positives only"
            rep.skips.append(Skip(source_of(s, False), why, count=int(neg.sum())))
        finite = np.isfinite(g.corners).all(axis=(1, 2))
        bad = ~neg & ~finite
        if bad.any():
            rep.skips.append(Skip(src, "non-finite corners", count=int(bad.sum())))
        keep = ~neg & finite
        small = keep & ~((g.w > 0) & (g.h > 0))
        if small.any():
            rep.skips.append(Skip(src, "zero-size grasps (w or h = 0)", count=int(small.sum())))
        g = g[keep & ~small]
        if len(g) == 0:
            empty += 1
            continue
        if (not HOLDS_NAMES and (g.name != "").any()) or (
            not HOLDS_SCORES and np.isfinite(g.score).any()
        ):
            notes.add("grasp names and scores are not stored in Jacquard files")
        phi = g.direction
        rect = corners_from_params(g.x, g.y, g.w, g.h, phi)
        if not HOLDS_QUADS and (np.abs(rect - g.corners) > RECT_TOL).any():
            notes.add(
                "non-rectangular quads were written as their first-edge rectangles "
                "(centre = corner mean, w = |p1-p0|, h = |p2-p1|)"
            )
        deg = angles.convert(phi, "image", "jacquard")
        # 10 places: the dataset itself has at most 6; more keeps chains through other
        # formats within 1e-6 px.
        values = plain_decimal_strings(np.stack([g.x, g.y, deg, g.w, g.h], axis=1), 10)
        text = ("%s;%s;%s;%s;%s\r\n" * len(g)) % tuple(values)
        base = _out_base(s)
        dst = safe_join(out, f"{base}{SUFFIX}")
        if dst in seen:
            raise DataError(f"two samples would both be written as {base}{SUFFIX}", src)
        seen.add(dst)
        write_new(dst, text.encode("utf-8"), folders)
        rep.files += 1
        rep.grasps += len(g)
        depth_suffix = DEPTH_SUFFIXES[0]
        if s.depth is not None and Path(s.depth).name.endswith(DEPTH_SUFFIXES[1]):
            depth_suffix = DEPTH_SUFFIXES[1]  # keep stereo depth named as such
        rep.images += _place(s.image, safe_join(out, f"{base}_RGB.png"), opts.images, ".png", notes)
        rep.images += _place(
            s.depth, safe_join(out, f"{base}{depth_suffix}"), opts.images, ".tiff", notes
        )
        rep.images += _place(s.mask, safe_join(out, f"{base}_mask.png"), opts.images, ".png", notes)
    if empty and not HOLDS_EMPTY:
        notes.add(
            f"{empty} sample(s) without positive grasps: no file written (Jacquard "
            "cannot store an empty sample)"
        )
    rep.notes.extend(sorted(notes))
    return rep
