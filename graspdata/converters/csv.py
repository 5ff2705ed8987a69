"""graspdata's own CSV: ``grasps.csv``, one row a grasp, read and written with pandas.

Columns: sample, image, x, y, w, h, theta (radians, [0, π)), label (positive / negative),
name, score (empty = none), then the kept corners x0, y0, … y3. Floats are written as Python's
shortest round-trip repr, so a file reads back to the same bits. A sample without grasps is one
row with its sample and image and empty geometry. ``image`` is relative to the CSV's folder
(or absolute; see :func:`.images.csv_image`). Depth and mask paths and image sizes are not
stored.

Reading takes any CSV whose header has at least sample, x, y, w, h, theta: corners come from
the 8 corner values when all are present, else from the five parameters; when both are
present they must agree (1e-6), and the file's parameters are then kept as written.
"""

from __future__ import annotations

import csv as _csv
import io
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..dataset import CORNER_COLUMNS, GRASP_COLUMNS, Dataset, Sample
from ..errors import DataError, Skip
from ..outputs import atomic_write_text, safe_join
from ..schema import GraspSet, params_from_corners, wrap_pi
from .base import (
    TOO_LARGE,
    ReadOptions,
    WriteOptions,
    WriteReport,
    finite_rows,
    walk_files,
)
from .imageinfo import image_size
from .images import LEFT_OUT, csv_image, place_file

NAME = "csv"
# What the file holds (see .protocol.Format).
HOLDS_NEGATIVES = True
HOLDS_NAMES = True
HOLDS_SCORES = True
HOLDS_QUADS = True
HOLDS_DEPTH = False
HOLDS_MASKS = False
HOLDS_EMPTY = True  # a row with the sample and empty geometry
ANGLE_UNIT = "rad"
DATA: tuple[str, ...] = ()  # the columns are fixed: GraspSet.data is not stored
FILENAME = "grasps.csv"
IMAGES_DIR = "images"
REQUIRED = ("sample", "x", "y", "w", "h", "theta")
PARAMS = ("x", "y", "w", "h", "theta")
COLUMNS = [*GRASP_COLUMNS, *CORNER_COLUMNS]
# Corners and parameters that disagree by more than this are a bad row (px, and rad for θ).
AGREE_TOL = 1e-6
_LABELS = {"positive": True, "negative": False, "": True}


# -- detection ----------------------------------------------------------------------------------
def _header(path: Path) -> list[str] | None:
    try:
        with open(path, "rb") as f:
            head = f.read(65536)
    except OSError:
        return None
    if head.startswith(b"\xef\xbb\xbf"):
        head = head[3:]
    text = head.decode("utf-8", "replace")
    try:
        row = next(_csv.reader(io.StringIO(text)), None)
    except _csv.Error:
        return None
    return None if row is None else [c.strip() for c in row]


def sniff(path: Path) -> bool:
    """The header names at least sample, x, y, w, h, theta (so Cornell's mapping.csv is not
    taken for this format)."""
    cols = _header(path)
    return cols is not None and set(REQUIRED) <= set(cols)


def find(root: Path) -> list[Path]:
    """Every ``*.csv`` under ``root`` whose header has this format's columns; a named file
    whatever its header (reading it then says what is wrong)."""
    root = Path(root)
    files = walk_files(root, "*.csv")
    return files if root.is_file() else [p for p in files if sniff(p)]


# -- reading ------------------------------------------------------------------------------------
def _floats(col: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Strings → float64 (exact, Python's parser) and a mask of tokens that are not numbers.
    Empty cells are NaN, not errors."""
    s = np.where(col == "", "nan", col).astype(str)
    try:
        return np.asarray(s, dtype=np.float64), np.zeros(s.shape, dtype=bool)
    except ValueError:
        out = np.full(s.shape, np.nan)
        bad = np.zeros(s.shape, dtype=bool)
        for i, t in enumerate(s):  # only on the error path: find which cells are bad
            try:
                out[i] = float(t)
            except ValueError:
                bad[i] = True
        return out, bad


def _row_lines(path: Path, n: int) -> np.ndarray:
    """1-based line where each data row starts (header = line 1), counting quoted newlines and
    leaving out the blank lines that pandas skips. Used only to report skips."""
    lines = np.arange(n, dtype=np.int64) + 2
    with open(path, encoding="utf-8-sig", newline="") as f:
        reader = _csv.reader(f)
        start = 1
        rows: list[int] = []
        for row in reader:
            if row and any(c != "" for c in row) or len(row) > 1:
                rows.append(start)
            start = reader.line_num + 1
    rows = rows[1:]  # the header
    m = min(len(rows), n)
    lines[:m] = rows[:m]
    return lines


CHUNK_ROWS = 8192  # rows parsed and checked at a time: memory follows the kept columns


def _read_frames(path: Path) -> Iterator:
    """The file's rows, ``CHUNK_ROWS`` at a time, every cell a string."""
    import pandas as pd

    try:
        with pd.read_csv(
            path,
            dtype=str,
            keep_default_na=False,
            na_filter=False,
            encoding="utf-8-sig",
            chunksize=CHUNK_ROWS,
        ) as frames:
            yield from frames
    except pd.errors.EmptyDataError:
        raise DataError("empty file", path) from None
    except UnicodeDecodeError as e:
        raise DataError(f"not UTF-8 text (byte {e.start})", path) from None
    except pd.errors.ParserError as e:
        raise DataError(f"malformed CSV: {e}", path) from None


def _strings(values: np.ndarray) -> np.ndarray:
    """An object array of the same strings, each distinct one held once (sample ids and
    images repeat on every row of their sample)."""
    import pandas as pd

    codes, uniques = pd.factorize(values)
    return np.asarray(uniques, dtype=object)[codes] if len(values) else values


def _rows(df, path: Path) -> dict[str, np.ndarray]:
    """One chunk of rows → its columns, checked: sample, image, name (strings), corners, x, y,
    w, h, theta, label, score, ``marker`` (a sample without grasps) and ``reason`` (why a row
    is left out, "" if kept)."""
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in REQUIRED if c not in df.columns]
    if missing:
        hint = ""
        if len(df.columns) == 1 and any(c in df.columns[0] for c in ";\t|"):
            hint = " (the separator must be a comma)"
        raise DataError(f"header lacks column(s) {', '.join(missing)}{hint}", path, 1)
    n = len(df)

    def col(name: str) -> np.ndarray:
        if name not in df.columns:
            return np.full(n, "", dtype=object)
        return df[name].to_numpy(dtype=object)

    reasons = np.full(n, "", dtype=object)

    def flag(mask: np.ndarray, reason: str) -> None:
        reasons[mask & (reasons == "")] = reason

    sample = col("sample")
    flag(sample == "", "empty sample id")
    geo_names = [*PARAMS, *(c for c in CORNER_COLUMNS if c in df.columns)]
    raw = {c: col(c) for c in geo_names}
    blank = np.logical_and.reduce([raw[c] == "" for c in geo_names])
    label_raw = np.char.lower(np.char.strip(col("label").astype(str)))
    marker = blank & (label_raw == "")  # a sample without grasps
    vals = {}
    for c in geo_names:
        vals[c], bad = _floats(raw[c])
        flag(bad & ~marker, f"non-numeric value in column {c}")
    del raw
    p = np.stack([vals[c] for c in PARAMS], axis=1)
    have_params = np.isfinite(p).all(axis=1)
    if all(c in vals for c in CORNER_COLUMNS):
        cor = np.stack([vals[c] for c in CORNER_COLUMNS], axis=1).reshape(n, 4, 2)
        have_corners = np.isfinite(cor).all(axis=(1, 2))
    else:
        cor = np.full((n, 4, 2), np.nan)
        have_corners = np.zeros(n, dtype=bool)
    del vals
    flag(~marker & ~have_params & ~have_corners, "missing, NaN or infinite geometry")
    # Corners where complete, else the five parameters; the file's parameters kept where
    # they agree with the corners.
    with np.errstate(invalid="ignore", over="ignore"):  # rows left out above hold NaN / inf
        from_p = GraspSet.from_params(*p.T)
        cx, cy, cw, ch, ct = params_from_corners(np.where(have_corners[:, None, None], cor, 0.0))
        both = have_corners & have_params
        scale = np.maximum(1.0, np.abs(p[:, :4]))
        dev = np.abs(np.stack([cx, cy, cw, ch], axis=1) - p[:, :4]) / scale
        dth = np.abs(wrap_pi(ct - p[:, 4] + np.pi / 2) - np.pi / 2)
    flag(
        both & ((dev > AGREE_TOL).any(axis=1) | (dth > AGREE_TOL)),
        "corners disagree with x, y, w, h, theta",
    )
    corners = np.where(have_corners[:, None, None], cor, from_p.corners)
    x = np.where(have_params, p[:, 0], cx)
    y = np.where(have_params, p[:, 1], cy)
    w = np.where(have_params, p[:, 2], cw)
    h = np.where(have_params, p[:, 3], ch)
    theta = wrap_pi(np.where(have_params, p[:, 4], ct))
    flag(~marker & ~finite_rows(corners, x, y, w, h, theta), TOO_LARGE)
    flag(~marker & ~((w > 0) & (h > 0)), "non-positive size (w or h <= 0)")
    known = np.isin(label_raw, list(_LABELS))
    flag(~known, "unknown label (expected positive or negative)")
    score, bad_score = _floats(col("score"))
    flag(bad_score, "non-numeric score")
    return {
        "sample": _strings(sample),
        "image": _strings(col("image")),
        "name": _strings(col("name")),
        "corners": corners,
        "x": x,
        "y": y,
        "w": w,
        "h": h,
        "theta": theta,
        "label": label_raw != "negative",
        "score": score,
        "marker": marker,
        "reason": _strings(reasons),
    }


def _cut(column: np.ndarray, rows: list[np.ndarray]) -> list[np.ndarray]:
    return [column[r] for r in rows]


_GRASP_FIELDS = ("corners", "x", "y", "w", "h", "theta", "label", "name", "score")


def read_file(
    path: Path, root: Path | None = None, opts: ReadOptions | None = None
) -> tuple[list[Sample], list[Skip]]:
    """Rows grouped by sample in order of first appearance; a Skip (with its line) for every
    invalid row: non-numeric or missing geometry, non-positive size, corners that disagree
    with the parameters, an unknown label, a non-numeric score, an empty sample id. The file
    is parsed and checked ``CHUNK_ROWS`` rows at a time; only the kept columns grow with it."""
    import pandas as pd

    path = Path(path)
    root = path.parent if root is None else root
    opts = opts or ReadOptions()
    parts = [_rows(df, path) for df in _read_frames(path)]
    c = {k: np.concatenate([part.pop(k) for part in parts]) for k in list(parts[0])}
    sample, image, reasons = c["sample"], c["image"], c["reason"]
    n = len(sample)

    samples: list[Sample] = []
    skips: list[Skip] = []
    ids = sample.copy()
    ids[sample == ""] = None  # no id: factorize's missing value
    codes, uniques = pd.factorize(ids, use_na_sentinel=True)
    del ids
    order = np.argsort(codes, kind="stable")
    bounds = np.searchsorted(codes[order], np.arange(len(uniques) + 1))
    del codes
    groups = [order[bounds[k] : bounds[k + 1]] for k in range(len(uniques))]
    first_image = []
    for rows in groups:
        named = rows[image[rows] != ""]
        img = image[named[0]] if named.size else ""
        first_image.append(img)
        flag_rows = rows[(image[rows] != "") & (image[rows] != img)]
        reasons[flag_rows[reasons[flag_rows] == ""]] = "image differs from the sample's first row"
    grasp_row = (reasons == "") & ~c["marker"]
    kept = [rows[grasp_row[rows]] for rows in groups]
    # Each column cut into its samples' pieces, then let go: the file's columns are held once.
    pieces = {k: _cut(c.pop(k), kept) for k in _GRASP_FIELDS}
    for i, (sid, img) in enumerate(zip(uniques, first_image, strict=True)):
        cut = {k: pieces[k][i] for k in _GRASP_FIELDS}
        g = GraspSet(
            corners=cut["corners"],
            x=cut["x"],
            y=cut["y"],
            w=cut["w"],
            h=cut["h"],
            theta=cut["theta"],
            label=cut["label"],
            name=cut["name"],
            score=cut["score"],
            sample=np.full(kept[i].size, "", dtype=object),
        )
        img_path, skip = csv_image(path, root, opts, img, str(sid)) if img else (None, None)
        if skip:
            skips.append(skip)
        samples.append(
            Sample(
                id=str(sid),
                grasps=g,
                image=img_path,
                annotation=path,
                size=image_size(img_path),
                meta={LEFT_OUT: True} if skip else {},
            )
        )
    bad_rows = np.flatnonzero(reasons != "")
    if bad_rows.size:
        lines = _row_lines(path, n)
        skips[:0] = [Skip(str(path), str(reasons[i]), int(lines[i])) for i in bad_rows]
    return samples, skips


# -- writing ------------------------------------------------------------------------------------
def write(ds: Dataset, out: Path, opts: WriteOptions | None = None) -> WriteReport:
    """``grasps.csv`` in ``out``; with images copy/link the images go under ``images/`` and
    the ``image`` column is relative to ``out``, with none it is the original (absolute) path."""
    import pandas as pd

    opts = opts or WriteOptions()
    rep = WriteReport()
    kept: list[Sample] = []
    for s in ds.samples:
        if s.id == "":
            rep.skips.append(
                Skip(
                    str(s.annotation or ""), "empty sample id cannot be stored", count=len(s.grasps)
                )
            )
            continue
        kept.append(s)
    images = []
    for s in kept:
        if s.image is None:
            images.append("")
        elif opts.images == "none":
            images.append(os.path.abspath(s.image))
        else:
            rel = f"{IMAGES_DIR}/{s.id}{Path(s.image).suffix}"
            rep.images += int(place_file(Path(s.image), safe_join(out, rel), opts.images))
            images.append(rel)
    if not (HOLDS_DEPTH or HOLDS_MASKS) and any(
        s.depth is not None or s.mask is not None for s in kept
    ):
        rep.notes.append("depth and mask images are not stored in the CSV format")
    sub = Dataset(samples=kept)
    df = sub.to_dataframe()
    df["label"] = np.where(df["label"].to_numpy(bool), "positive", "negative")
    counts = np.array([len(s.grasps) for s in kept], dtype=np.int64)
    df["image"] = np.repeat(np.array(images, dtype=object), counts) if kept else []
    df["_order"] = np.repeat(np.arange(len(kept)), counts)
    empty = np.flatnonzero(counts == 0)
    if empty.size:
        blank = pd.DataFrame({c: [np.nan] * empty.size for c in COLUMNS})
        blank["sample"] = [kept[i].id for i in empty]
        blank["image"] = [images[i] for i in empty]
        blank["label"] = ""
        blank["name"] = ""
        blank["_order"] = empty
        df = pd.concat([df, blank], ignore_index=True)
    df = df.sort_values("_order", kind="stable")[COLUMNS]
    # The csv module does not quote a lone "\r" when lines end with "\n"; quote every text
    # field then, or a reader would take it for a line end.
    has_cr = any(
        df[c].astype(str).str.contains("\r", regex=False).any() for c in ("sample", "image", "name")
    )
    quoting = _csv.QUOTE_NONNUMERIC if has_cr else _csv.QUOTE_MINIMAL
    text = df.to_csv(index=False, lineterminator="\n", na_rep="", quoting=quoting)
    atomic_write_text(safe_join(out, FILENAME), text)
    rep.files = 1
    rep.grasps = int(counts.sum())
    return rep
