"""GraspNet-1Billion planar rectangle labels: ``scenes/scene_XXXX/<camera>/rect/NNNN.npy``.

Each file is an (N, 7) float array, one grasp a row ``[centre x, centre y, open x, open y,
height, score, object id]`` (graspnetAPI's ``RectGraspGroup``): the open point is one end of
the gripper opening, so the opening is ``w = 2·|open − centre|`` along θ = direction of
open − centre, and ``height`` is the jaw size h. The rectangle graspnetAPI draws,
``centre ± (open − centre) ± n`` with n the opening turned +90° (towards +y) scaled to h/2, is
the schema's rectangle with p0→p1 pointing at the open point. The score (1.1 − the friction
coefficient: higher is better) is the score column, the object id (an integer) the grasp's
name. Beside ``rect/`` the camera folder holds ``rgb/NNNN.png``, ``depth/NNNN.png`` (uint16
millimetres) and ``label/NNNN.png`` (the per-pixel object ids, the mask). Files are read by
:mod:`graspdata.npyfile` (header checked against the file's size, nothing ever unpickled).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from .. import npyfile
from ..dataset import Dataset, Sample
from ..errors import DataError, Skip
from ..geometry import is_rectangle
from ..outputs import atomic_write_bytes, safe_join
from ..schema import GraspSet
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
from .imageinfo import image_size
from .images import LEFT_OUT, image_names, locate, pick, place_file

NAME = "graspnet"
# What the files hold (see .protocol.Format).
HOLDS_NEGATIVES = False
HOLDS_NAMES = False  # only object ids: a name that is an integer is kept
HOLDS_SCORES = True
HOLDS_QUADS = False
HOLDS_DEPTH = True
HOLDS_MASKS = True
HOLDS_EMPTY = True  # a (0, 7) array
ANGLE_UNIT: str | None = None  # points, not angles
DATA: tuple[str, ...] = ()
RECT_DIR = "rect"
#: The folders beside ``rect/`` that hold a sample's image, depth and mask.
FOLDERS = {"image": "rgb", "depth image": "depth", "mask": "label"}
COLUMNS = 7
NO_OBJECT = -1  # the object id written for a grasp without an integer name


# -- finding and sniffing -------------------------------------------------------------------------
def find(root: Path) -> list[Path]:
    """Every ``rect/*.npy`` under ``root``; a named ``.npy`` file wherever it lies."""
    root = Path(root)
    files = walk_files(root, "*.npy")
    return files if root.is_file() else [p for p in files if p.parent.name == RECT_DIR]


def _layout_error(shape: tuple[int, ...], dtype: np.dtype) -> str | None:
    """Why an array of this header is not a rectangle-label array (None: it is one)."""
    if dtype.hasobject:
        return "pickled .npy (an object array): refused, never unpickled"
    if dtype.kind not in "fiu" or dtype.fields is not None:
        return f"dtype {dtype}: expected real numbers (float32 in GraspNet-1Billion)"
    if len(shape) != 2 or shape[1] != COLUMNS:
        return f"array of shape {shape}: expected (N, 7) rows [cx, cy, ox, oy, h, score, object]"
    return None


def sniff(path: Path) -> bool:
    """A ``.npy`` header saying (N, 7) real numbers."""
    try:
        return _layout_error(*npyfile.header(path)) is None
    except DataError:
        return False


# -- reading --------------------------------------------------------------------------------------
def _load(path: Path) -> np.ndarray:
    why = _layout_error(*npyfile.header(path))
    if why is not None:
        raise DataError(why, path)
    return np.asarray(npyfile.load_npy(path), dtype=np.float64)


def _row_reasons(a: np.ndarray) -> np.ndarray:
    """Per row, why it cannot be a grasp ("" where it can)."""
    why = np.full(len(a), "", dtype=object)

    def flag(mask: np.ndarray, reason: str) -> None:
        why[mask & (why == "")] = reason

    geo = a[:, :5]
    flag(~np.isfinite(geo).all(axis=1), "NaN or infinite value in cx, cy, ox, oy or height")
    flag(~finite_rows(geo), TOO_LARGE)
    with np.errstate(invalid="ignore"):
        flag((a[:, 0] == a[:, 2]) & (a[:, 1] == a[:, 3]), "open point = centre (no opening)")
        flag(~(a[:, 4] > 0), "non-positive height")
    flag(np.isinf(a[:, 5]), "infinite score")
    flag(~finite_values(a[:, 6]), "object id not a finite number")
    return why


def _rel_parts(folder: Path, root: Path) -> tuple[str, ...]:
    """``folder`` relative to ``root`` as parts; () where it is not inside."""
    rel = os.path.relpath(os.path.abspath(folder), os.path.abspath(root))
    return () if rel == "." or rel.split(os.sep)[0] == ".." else tuple(Path(rel).parts)


def read_file(
    path: Path, root: Path | None = None, opts: ReadOptions | None = None
) -> tuple[list[Sample], list[Skip]]:
    """One sample per file; its id is the camera folder relative to ``root`` and the file's
    stem (``scenes/scene_0000/kinect/0000``). A Skip (with the row) for every row left out."""
    path = Path(path)
    root = path.parent if root is None else Path(root)
    opts = opts or ReadOptions()
    a = _load(path)
    why = _row_reasons(a)
    skips = [Skip(str(path), f"row {i}: {why[i]}") for i in np.flatnonzero(why != "")]
    a = a[why == ""]
    cx, cy, ox, oy, h, score, obj = a.T
    obj_id = np.round(obj).astype(np.int64)
    names = np.array(["" if k == NO_OBJECT else str(k) for k in obj_id.tolist()], dtype=object)
    theta = np.arctan2(oy - cy, ox - cx)
    grasps = GraspSet.from_params(
        cx, cy, 2 * np.hypot(ox - cx, oy - cy), h, theta, name=names, score=score
    )
    camera = path.parent.parent if path.parent.name == RECT_DIR else path.parent
    sid = "/".join([*_rel_parts(camera, root), path.stem])
    found: dict[str, Path | None] = {}
    meta: dict = {}
    for what, folder in FOLDERS.items():
        cands = [camera / folder / n for n in image_names(path.stem)]
        f, skip = pick(cands, path, root, opts, what, siblings=tuple(FOLDERS.values()))
        if what == "image" and f is None and skip is None:  # the usual rule (images_dir, ...)
            f, skip = locate(path, root, opts, image_names(path.stem))
        if skip is not None:
            skips.append(skip)
            if what == "image":
                meta[LEFT_OUT] = True
        found[what] = f
    image = found["image"]
    sample = Sample(
        id=sid,
        grasps=grasps,
        image=image,
        depth=found["depth image"],
        mask=found["mask"],
        annotation=path,
        size=image_size(image),
        meta=meta,
    )
    return [sample], skips


# -- writing --------------------------------------------------------------------------------------
def _object_ids(names: np.ndarray) -> tuple[np.ndarray, int]:
    """Object ids from grasp names: an integer name is its id, "" is NO_OBJECT; the count of
    other names (written as NO_OBJECT)."""
    ids = np.full(len(names), NO_OBJECT, dtype=np.float64)
    other = 0
    for i, n in enumerate(names.tolist()):
        text = n.strip() if isinstance(n, str) else ""
        if not text:
            continue
        try:
            ids[i] = int(text)
        except ValueError:
            other += 1
    return ids, other


def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """``<dir>/rect/<stem>.npy`` per sample id ``<dir>/<stem>`` (float64, see docs/graspnet.md),
    and per ``opts.images`` the image, depth and mask as ``<dir>/rgb|depth|label/<stem><ext>``.
    Negatives and non-finite grasps are skipped (counted)."""
    opts = opts or WriteOptions()
    rep = WriteReport()
    other_names = non_rect = no_score = 0
    seen: set[Path] = set()
    for s in ds.samples:
        g = s.grasps
        neg = ~g.label
        if neg.any():
            why = "negative grasp: GraspNet rectangle labels hold positives only"
            rep.skips.append(Skip(source_of(s, False), why, None, int(neg.sum())))
        finite = np.isfinite(g.corners).all(axis=(1, 2))
        bad = ~neg & ~finite
        if bad.any():
            rep.skips.append(
                Skip(str(s.annotation or s.id), "non-finite corners", None, int(bad.sum()))
            )
        g = g[~neg & finite]
        non_rect += int((~is_rectangle(g.corners)).sum())
        phi = g.direction
        ids, other = _object_ids(g.name)
        other_names += other
        no_score += int(np.isnan(g.score).sum())
        rows = np.stack(
            [g.x, g.y, g.x + g.w / 2 * np.cos(phi), g.y + g.w / 2 * np.sin(phi), g.h, g.score, ids],
            axis=1,
        ).reshape(-1, COLUMNS)
        *folder, stem = s.id.split("/")
        dst = safe_join(out, "/".join([*folder, RECT_DIR, f"{stem}.npy"]))
        if dst in seen:
            raise DataError(f"two samples would both be written as {dst}", s.annotation or s.id)
        seen.add(dst)
        buf = io.BytesIO()
        np.save(buf, rows.astype(np.float64), allow_pickle=False)
        atomic_write_bytes(dst, buf.getvalue())
        rep.files += 1
        rep.grasps += len(g)
        for src, sub in ((s.image, "rgb"), (s.depth, "depth"), (s.mask, "label")):
            if src is not None:
                rel = "/".join([*folder, sub, f"{stem}{Path(src).suffix.lower()}"])
                rep.images += int(place_file(Path(src), safe_join(out, rel), opts.images))
    if non_rect:
        rep.notes.append(
            f"{non_rect} grasps were not exact rectangles: written as the rectangle of their "
            "first edge (centre = mean of the corners, w = |p1-p0|, h = |p2-p1|)"
        )
    if other_names:
        rep.notes.append(
            f"{other_names} grasp names are not integer object ids: written as object id "
            f"{NO_OBJECT}"
        )
    if no_score:
        rep.notes.append(
            f"{no_score} grasps have no score: written as NaN (graspnetAPI's loadGrasp "
            "threshold leaves such rows out)"
        )
    return rep
