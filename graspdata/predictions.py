"""Predicted grasps: reading and writing the predictions JSON file, reading a dataset folder in
any format read by graspdata as predictions, and matching its images to the ground truth's
samples.

The JSON file (``docs/score.md``)::

    {"angle_convention": "image",
     "predictions": [{"image": "pcd0100",
                      "grasps": [{"x": 320.5, "y": 240, "w": 60, "h": 30, "theta": 0.4,
                                  "score": 0.93}]}]}

``theta`` is in the ``image`` convention (radians, clockwise on screen) unless
``angle_convention`` names another one of :mod:`graspdata.angles`. ``h`` may be left out only
when a default jaw ratio is given (h = ratio · w). ``score`` is optional: without one, the file
order ranks an image's grasps, and either all grasps of an entry have a score or none has.
``meta`` (top level) and a grasp's ``pose`` (``graspdata predict --intrinsics``) are
free-form and ignored. Every other problem is a DataError that names
the entry (its 0-based index and image) and grasp.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING

import numpy as np

from . import angles
from .converters.base import MAX_VALUE, is_json_number
from .dataset import Dataset
from .errors import DataError, UsageError
from .maps import from_maps as from_maps  # graspdata.predictions.from_maps
from .schema import GraspSet

if TYPE_CHECKING:
    from .converters.base import ReadOptions
    from .pose import Poses

TOP_KEYS = {"predictions", "angle_convention", "meta"}
ENTRY_KEYS = {"image", "grasps"}
GRASP_FIELDS = ("x", "y", "w", "h", "theta", "score")
REQUIRED = ("x", "y", "w", "theta")
IGNORED_GRASP_KEYS = {"pose"}


@dataclass
class Entry:
    """One image's predictions: ``image`` as given (a sample id or image file name), ``alt``
    another name to try (a folder sample's image file), ``where`` how errors name it."""

    image: str
    grasps: GraspSet
    where: str
    alt: str | None = None


@dataclass
class Predictions:
    entries: list[Entry]
    source: Path
    angle_convention: str = "image"
    warnings: list[str] = field(default_factory=list)

    @property
    def n_grasps(self) -> int:
        return sum(len(e.grasps) for e in self.entries)


# -- the JSON file -----------------------------------------------------------------------------
def read_json(path: Path, default_jaw: float | None = None, text: str | None = None) -> Predictions:
    """Read and check a predictions JSON file (see the module docstring); ``text``: its
    content, already read (from stdin: ``path`` then only names it)."""
    from .converters.base import parse_json
    from .converters.base import read_json as load

    path = Path(path)
    doc = load(path) if text is None else parse_json(text, path)
    if not isinstance(doc, dict):
        raise DataError(
            'expected a JSON object {"predictions": [...]}, found ' + type(doc).__name__, path
        )
    unknown = sorted(set(doc) - TOP_KEYS)
    if unknown:
        raise DataError(
            f"unknown top-level field {unknown[0]!r} (known: {', '.join(sorted(TOP_KEYS))})",
            path,
        )
    if "predictions" not in doc:
        raise DataError('missing top-level field "predictions"', path)
    conv = doc.get("angle_convention", "image")
    if not isinstance(conv, str) or conv not in angles.CONVENTIONS:
        raise DataError(
            f"unknown angle_convention {conv!r}; known: {', '.join(angles.CONVENTIONS)}", path
        )
    items = doc["predictions"]
    if not isinstance(items, list):
        raise DataError('"predictions" must be a list of {"image", "grasps"} entries', path)
    if not items:
        raise DataError('no predictions: the "predictions" list is empty', path)

    entries = [_entry(path, i, item, conv, default_jaw) for i, item in enumerate(items)]
    return Predictions(entries, path, conv)


def _entry(path: Path, i: int, item, conv: str, default_jaw: float | None) -> Entry:
    if not isinstance(item, dict):
        raise DataError(f"entry {i}: expected an object with image and grasps", path)
    image = item.get("image")
    if not isinstance(image, str) or not image.strip():
        raise DataError(
            f"entry {i}: missing or empty field 'image' (a sample id or file name)", path
        )
    where = f"entry {i} (image {image!r})"
    extra = sorted(set(item) - ENTRY_KEYS)
    if extra:
        raise DataError(f"{where}: unknown field {extra[0]!r} (expected image, grasps)", path)
    grasps = item.get("grasps")
    if not isinstance(grasps, list):
        raise DataError(f"{where}: missing field 'grasps' (a list, may be empty)", path)

    cols: dict[str, list] = {f: [] for f in GRASP_FIELDS}
    for j, g in enumerate(grasps):
        at = f"{where}, grasp {j}"
        if not isinstance(g, dict):
            raise DataError(f"{at}: expected an object with x, y, w, h, theta, score", path)
        bad = sorted(set(g) - set(GRASP_FIELDS) - IGNORED_GRASP_KEYS)
        if bad:
            raise DataError(
                f"{at}: unknown field {bad[0]!r} (expected {', '.join(GRASP_FIELDS)})", path
            )
        for f in REQUIRED:
            if f not in g:
                raise DataError(f"{at}: missing field {f!r}", path)
        if "h" not in g and default_jaw is None:
            raise DataError(
                f"{at}: missing field 'h' (give `default_jaw=RATIO` for h = RATIO·w; "
                "the GG-CNN family uses 0.5)",
                path,
            )
        for f in GRASP_FIELDS:
            v = g.get(f)
            if v is None and f in ("h", "score") and f not in g:
                v = math.nan
            elif not is_json_number(v):
                raise DataError(f"{at}: {f} must be a number, got {json.dumps(v)[:40]}", path)
            elif not abs(v) <= MAX_VALUE:
                raise DataError(
                    f"{at}: {f} is {v} (must be a finite number within ±{MAX_VALUE:.0e})", path
                )
            cols[f].append(v)
        if g["w"] < 0 or g.get("h", 0) < 0:
            which = "w" if g["w"] < 0 else "h"
            raise DataError(f"{at}: negative size {which} = {g[which]}", path)

    a = {f: np.asarray(v, dtype=np.float64) for f, v in cols.items()}
    has_score = ~np.isnan(a["score"])
    if has_score.any() and not has_score.all():
        j = int(np.flatnonzero(~has_score)[0])
        raise DataError(
            f"{where}, grasp {j}: no score while other grasps of the entry have one "
            "(give every grasp a score, or none: file order then ranks them)",
            path,
        )
    h = np.where(np.isnan(a["h"]), (default_jaw or 0.0) * a["w"], a["h"])
    w, h, theta = angles.box_from(conv, a["w"], h, a["theta"])
    g = GraspSet.from_params(a["x"], a["y"], w, h, theta, score=a["score"])
    return Entry(image, g, where)


def to_json(
    preds: Mapping[str, GraspSet],
    poses: Mapping[str, Poses] | None = None,
    frame: str = "camera",
) -> dict:
    """The predictions document of ``preds`` (image id → grasps; a NaN score is left out, so
    write all of an image's grasps with scores or none). With ``poses``
    (image id → one pose row a grasp), each grasp gets its "pose" (null where it has none)
    and ``meta.pose`` states the ``frame`` and how many grasps have no pose, by reason."""
    entries = []
    for sid, g in preds.items():
        rows: list[dict] = [
            {
                "x": float(g.x[i]),
                "y": float(g.y[i]),
                "w": float(g.w[i]),
                "h": float(g.h[i]),
                "theta": float(g.theta[i]),
                **({} if math.isnan(g.score[i]) else {"score": float(g.score[i])}),
            }
            for i in range(len(g))
        ]
        if poses is not None:
            for i, row in enumerate(rows):
                row["pose"] = poses[sid].to_json(i)
        entries.append({"image": sid, "grasps": rows})
    doc: dict = {"predictions": entries}
    if poses is not None:
        doc["meta"] = {"pose": {"frame": frame, "without_pose": without_pose(poses)}}
    return doc


def without_pose(poses: Mapping[str, Poses]) -> dict[str, int]:
    """Grasps without a pose, by reason (in the order first met)."""
    return dict(Counter(r for p in poses.values() for r in p.reason if r))


def write(
    path: Path,
    preds: Mapping[str, GraspSet],
    poses: Mapping[str, Poses] | None = None,
    frame: str = "camera",
) -> None:
    """Write the predictions JSON file (:func:`to_json`) atomically."""
    from .outputs import atomic_write_text

    atomic_write_text(Path(path), dumps(to_json(preds, poses, frame)))


def dumps(doc: dict) -> str:
    """The text of a predictions file holding ``doc`` (:func:`to_json`); a DataError, not a
    file holding ``NaN`` or ``Infinity``, when a value is not finite."""
    try:
        return json.dumps(doc, indent=1, allow_nan=False) + "\n"
    except ValueError:
        raise DataError("a prediction holds a NaN or infinite value: nothing written") from None


# -- a dataset folder --------------------------------------------------------------------------
def read_folder(
    path: Path, fmt: str | None = None, jobs: int = 1, opts: ReadOptions | None = None
) -> Predictions:
    """Predictions stored as a dataset (any format graspdata reads). Negative-labelled grasps
    are not predictions and are left out (with a warning); without scores, file order ranks."""
    from . import converters

    ds = converters.read(Path(path), fmt, opts, jobs=jobs)
    if not ds.samples:
        raise DataError("no predictions: the folder holds no samples", path)
    warnings = [f"predictions: skipped {s}" for s in ds.skips]
    entries, n_neg = [], 0
    for s in ds.samples:
        n_neg += int((~s.grasps.label).sum())
        alt = None if s.image is None else Path(s.image).name
        where = f"sample {s.id!r} ({s.annotation})" if s.annotation else f"sample {s.id!r}"
        entries.append(Entry(s.id, s.grasps.positives(), where, alt))
    if n_neg:
        warnings.append(f"predictions: {n_neg} negative-labelled grasps left out")
    return Predictions(entries, Path(path), "image", warnings)


# -- output maps (GG-CNN family) ---------------------------------------------------------------
def read_maps(path: Path, num_peaks: int | None = 1) -> Predictions:
    """Predictions from ``.npz`` files of GG-CNN-style maps (:mod:`graspdata.maps`): one entry
    per file (a folder's, or the one file given), named by the file stem."""
    from . import maps

    files = maps.find_npz(Path(path))
    if not files:
        raise DataError("no predictions: no .npz map files", path)
    entries = [Entry(f.stem, maps.read_npz(f, num_peaks), f"maps {f.name!r}") for f in files]
    return Predictions(entries, Path(path), "image")


def read(
    path: Path,
    default_jaw: float | None = None,
    fmt: str | None = None,
    jobs: int = 1,
    num_peaks: int | None = 1,
    opts: ReadOptions | None = None,
) -> Predictions:
    """A predictions JSON file, ``.npz`` output maps (``fmt="maps"``, ``num_peaks`` grasps per
    file, None: every peak; a folder of them whose format is not detected is read as maps),
    or a dataset folder / annotation file of another format (read with ``opts``)."""
    path = Path(path)
    if not path.exists():
        raise DataError("no such file or folder", path)
    if fmt == "maps" or (fmt is None and path.is_file() and path.suffix.lower() == ".npz"):
        return read_maps(path, num_peaks)
    if path.is_file() and (fmt is None and path.suffix.lower() == ".json"):
        return read_json(path, default_jaw)
    if fmt == "json":
        return read_json(path, default_jaw)
    try:
        return read_folder(path, fmt, jobs, opts)
    except UsageError:
        from .maps import find_npz

        if fmt is None and path.is_dir() and find_npz(path):  # a folder of maps, undetected
            return read_maps(path, num_peaks)
        raise


# -- matching to the ground truth --------------------------------------------------------------
def match(
    preds: Predictions, gt: Dataset, ignore_unknown: bool = False
) -> tuple[dict[str, GraspSet], list[str]]:
    """Map each entry to a ground-truth sample id: the id itself, else an image file name
    (``pcd0100r.png``; folders in the name are ignored when the name alone is unique) or its
    stem (``pcd0100r``: YOLO names a label file after its image). Returns
    (sample id → grasps, warnings). Unknown images are a DataError unless ``ignore_unknown``;
    two entries naming one sample always are."""
    order = [s.id for s in gt.samples]
    ids = set(order)
    by_name: dict[str, list[str]] = {}
    for s in gt.samples:
        if s.image is not None:
            for key in dict.fromkeys((Path(s.image).name, Path(s.image).stem)):
                by_name.setdefault(key, []).append(s.id)
    out: dict[str, GraspSet] = {}
    owner: dict[str, Entry] = {}
    warnings: list[str] = []
    for e in preds.entries:
        sid = _resolve(e.image, ids, by_name, e, preds.source)
        if sid is None and e.alt is not None:
            sid = _resolve(e.alt, ids, by_name, e, preds.source)
        if sid is None:
            hint = ", ".join(repr(i) for i in order[:3])
            msg = (
                f"{e.where}: image is not in the ground truth ({len(ids)} samples, e.g. {hint}; "
                "a sample id or an image file name is expected)"
            )
            if not ignore_unknown:
                raise DataError(msg + "; use `ignore_unknown=True` to only warn", preds.source)
            warnings.append(msg + "; ignored")
            continue
        if sid in owner:
            raise DataError(
                f"{owner[sid].where} and {e.where} both give predictions for sample {sid!r}",
                preds.source,
            )
        owner[sid] = e
        out[sid] = e.grasps
    return out, warnings


def _resolve(key: str, ids: set[str], by_name: dict[str, list[str]], e: Entry, src) -> str | None:
    """The sample id ``key`` names: an id, an image file name, or either after folders."""
    name = PurePosixPath(key.replace("\\", "/")).name
    for cand in dict.fromkeys((key, name)):
        if cand in ids:
            return cand
        hits = by_name.get(cand, [])
        if len(hits) > 1:
            raise DataError(
                f"{e.where}: image name {cand!r} belongs to several samples "
                f"({', '.join(hits)}); use the sample id",
                src,
            )
        if hits:
            return hits[0]
    return None
