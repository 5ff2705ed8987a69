"""Dataset QA: summary statistics (``stats``) and a list of problems, each with its file
(``validate``). Arrays throughout: one pass of numpy over all grasps, not a loop per grasp."""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .dataset import Dataset, Sample
from .errors import DataError, Skip
from .geometry import rect_deviation, shoelace_area
from .schema import GraspSet

ERROR, WARNING, INFO = "error", "warning", "info"
XML_FORMATS = ("labelimg2", "rolabelimg")
TWO_PI = 2 * np.pi
NEAR_PX = 1.0  # near-duplicate: every corner at most this far from the other grasp's
# corner correspondences of one quad to another: 4 starting corners × 2 windings
_MATCHINGS = np.array(
    [[0, 1, 2, 3], [1, 2, 3, 0], [2, 3, 0, 1], [3, 0, 1, 2]]
    + [[0, 3, 2, 1], [3, 2, 1, 0], [2, 1, 0, 3], [1, 0, 3, 2]]
)


# -- stats ------------------------------------------------------------------------------------


def summary(values: np.ndarray) -> dict:
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0}
    q = np.percentile(v, [0, 5, 50, 95, 100])
    return {
        "n": int(v.size),
        "min": float(q[0]),
        "p5": float(q[1]),
        "median": float(q[2]),
        "mean": float(v.mean()),
        "p95": float(q[3]),
        "max": float(q[4]),
    }


def histogram(values: np.ndarray, bins: int = 10, value_range=None) -> dict:
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"edges": [], "counts": []}
    if value_range is None:
        lo, hi = float(v.min()), float(v.max())
        value_range = (lo, hi if hi > lo else lo + 1.0)
    counts, edges = np.histogram(v, bins=bins, range=value_range)
    return {"edges": [float(e) for e in edges], "counts": [int(c) for c in counts]}


def stats(ds: Dataset) -> dict:
    """Counts, grasps per sample, w / h / θ distributions, non-rectangularity, skips."""
    g = ds.grasps()
    per = np.array([len(s.grasps) for s in ds.samples], np.int64)
    dev = rect_deviation(g.corners)
    sizes = Counter(f"{s.size[0]}x{s.size[1]}" for s in ds.samples if s.size)
    names = Counter(str(n) for n in g.name if n)
    reasons = Counter(sk.reason for sk in ds.skips)
    theta_deg = np.rad2deg(g.theta)
    return {
        "format": ds.format,
        "samples": len(ds),
        "grasps": len(g),
        "positives": int(g.label.sum()),
        "negatives": int((~g.label).sum()),
        "grasps_per_sample": {
            "min": int(per.min()) if per.size else 0,
            "median": float(np.median(per)) if per.size else 0.0,
            "max": int(per.max()) if per.size else 0,
            "mean": float(per.mean()) if per.size else 0.0,
        },
        "samples_without_grasps": int((per == 0).sum()),
        "w": {**summary(g.w), "histogram": histogram(g.w)},
        "h": {**summary(g.h), "histogram": histogram(g.h)},
        "theta": {
            **summary(g.theta),
            "unit": "rad",
            "histogram": histogram(g.theta, 12, (0.0, np.pi)),
        },
        "theta_deg": summary(theta_deg),
        "w_over_h": summary(np.divide(g.w, g.h, out=np.full(len(g), np.nan), where=g.h > 0)),
        "non_rectangularity": {
            **summary(dev),
            "over_1px": int((dev > 1.0).sum()),
            "histogram": histogram(dev, 10, (0.0, max(1.0, float(np.nanmax(dev)))))
            if len(dev)
            else histogram(dev),
        },
        "images": {
            "with_image": sum(s.image is not None for s in ds.samples),
            "with_depth": sum(s.depth is not None for s in ds.samples),
            "sizes": dict(sizes.most_common()),
        },
        "names": dict(names.most_common(20)),
        "skipped": {
            "records": len(ds.skips),
            "grasps": ds.n_skipped,
            "by_reason": dict(reasons.most_common()),
            "examples": [str(s) for s in ds.skips[:10]],
        },
    }


def render_histogram(hist: dict, width: int = 40, fmt: str = "{:8.2f}") -> list[str]:
    """Terminal bars, one line per bin: ``lo – hi  ████  count``."""
    counts, edges = hist.get("counts", []), hist.get("edges", [])
    if not counts:
        return ["  (no values)"]
    top = max(counts) or 1
    eighths = " ▏▎▍▌▋▊▉█"
    lines = []
    for i, c in enumerate(counts):
        units = c / top * width
        full = int(units)
        bar = "█" * full + (eighths[int((units - full) * 8)] if full < width else "")
        lo, hi = fmt.format(edges[i]), fmt.format(edges[i + 1])
        lines.append(f"  {lo} – {hi}  {bar.rstrip():<{width}} {c}")
    return lines


# -- validate ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Problem:
    """One problem: ``level`` error, warning or info, a short ``code``, the file (and line) it is
    in, the sample id where there is one, and a sentence. ``grasps``: the indices (within the
    sample) of the grasps it is about, where it is about some."""

    level: str
    code: str
    file: str
    message: str
    line: int | None = None
    sample: str | None = None
    grasps: tuple[int, ...] = ()

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        return f"{self.level:<7} {where}: [{self.code}] {self.message}"

    def to_dict(self) -> dict:
        return asdict(self)


CODES = {
    "unreadable-annotation": "an annotation file cannot be read at all",
    "degrees-in-radians": "angles above 2π (or all whole numbers) in a file read as radians",
    "radians-in-degrees": "every angle of a file read as degrees is at most 2π",
    "skipped-record": "a record the reader left out (NaN corner, bad number, zero size, ...)",
    "missing-image": "no image file for the sample, or the named file does not exist",
    "unreadable-image": "the image file cannot be decoded",
    "size-mismatch": "the image is not the size the annotation states",
    "centre-outside": "a grasp centre lies outside the image",
    "degenerate": "zero-area or degenerate grasp (w or h below 1 px, or quad area below 1 px²)",
    "not-rectangle": "a kept quad is further than `tolerance` px from a rectangle",
    "duplicate": "the same grasp (same label) appears more than once in a sample",
    "near-duplicate": "every corner within NEAR_PX of another grasp's (same label and sample)",
    "wh-swapped": "w/h order against the dataset's majority (a convention mix-up?)",
    "no-grasps": "information: a sample without grasps (an image with nothing labelled)",
    "empty-file": "information: an empty annotation file, read as a sample with none of its grasps",
}


def _file_of(s: Sample) -> str:
    return str(s.annotation if s.annotation is not None else s.id)


def _grasp_list(idx: np.ndarray, k: int = 8) -> str:
    shown = ", ".join(str(int(i)) for i in idx[:k])
    return shown + (f", … ({len(idx) - k} more)" if len(idx) > k else "")


def read_for_validation(
    path: Path, fmt: str | None, opts=None, progress=None
) -> tuple[Dataset, list[Problem]]:
    """Read file by file, so that one unreadable file is a problem, not the end of the run.
    ``progress(done, total)``: files read."""
    from . import converters
    from .converters.base import ReadOptions

    path = Path(path)
    fmt = fmt or converters.detect(path)
    opts = opts or ReadOptions()
    mod = converters.get(fmt)
    root = path if path.is_dir() else path.parent
    ds = Dataset(format=fmt, root=root)
    problems: list[Problem] = []
    files = mod.find(path)
    for i, f in enumerate(files):
        try:
            samples, skips = mod.read_file(f, root, opts)
        except DataError as e:
            problems.append(_read_failure(f, e, fmt, opts))
            continue
        finally:
            if progress is not None:
                progress(i + 1, len(files))
        ds.samples.extend(samples)
        ds.skips.extend(skips)
    return ds, problems


def _read_failure(f: Path, e: DataError, fmt: str, opts) -> Problem:
    if fmt in XML_FORMATS and opts.angle_unit == "rad":
        hit = _xml_angle_above_2pi(f)
        if hit is not None:
            value, line = hit
            return Problem(
                ERROR,
                "degrees-in-radians",
                str(f),
                f"<angle> {value:g} is above 2π: the file holds degrees? (read it with "
                "`angle_unit='deg'`)",
                line,
            )
    return Problem(ERROR, "unreadable-annotation", e.file or str(f), e.message, e.line)


def _xml_angle_above_2pi(f: Path) -> tuple[float, int | None] | None:
    from .converters.xmlsafe import parse

    try:
        root = parse(f)
    except DataError:
        return None
    for el in root.iter("angle"):
        try:
            v = float((el.text or "").strip())
        except ValueError:
            continue
        if abs(v) > TWO_PI + 1e-5:
            return v, el.sourceline
    return None


def validate(
    ds: Dataset,
    tolerance: float = 2.0,
    decode: bool = False,
    angle_unit: str = "rad",
) -> list[Problem]:
    """Every problem in ``ds`` (already read), in sample order. ``tolerance``: px a kept quad
    may deviate from a rectangle; ``decode``: decode every image (else headers only)."""
    problems: list[Problem] = [
        Problem(WARNING, "skipped-record", sk.file, sk.reason + _lost(sk), sk.line)
        for sk in ds.skips
    ]
    g = ds.grasps()
    n = len(g)
    if n:
        start = np.cumsum([0] + [len(s.grasps) for s in ds.samples])
        dev = rect_deviation(g.corners)
        area = shoelace_area(g.corners)
        finite = np.isfinite(g.corners).all(axis=(1, 2))
        degenerate = ~finite | (g.w < 1) | (g.h < 1) | ~(area >= 1)
        keys = _duplicate_keys(g, start)
        dup = _duplicates(keys)
        near = _near_duplicates(g, start, keys)
        swapped = _wh_swapped(g, start, len(ds.samples))
    for k, s in enumerate(ds.samples):
        f = _file_of(s)
        for path, kind in s.meta.get("empty_files", {}).items():
            why = f"empty file: the sample has no {kind} (read as data, not an error)"
            problems.append(Problem(INFO, "empty-file", path, why, sample=s.id))
        size = _image_checks(s, f, decode, problems)
        if not len(s.grasps):
            problems.append(
                Problem(INFO, "no-grasps", f, "no grasps (nothing labelled)", sample=s.id)
            )
            continue
        lo, hi = start[k], start[k + 1]
        sl = slice(lo, hi)
        if size is not None:
            w, h = size
            x, y = g.x[sl], g.y[sl]
            out = np.flatnonzero(~((x >= 0) & (x < w) & (y >= 0) & (y < h)))
            if out.size:
                i = out[0]
                problems.append(
                    Problem(
                        ERROR,
                        "centre-outside",
                        f,
                        f"{out.size} grasp(s) centred outside the {w}x{h} image (index "
                        f"{_grasp_list(out)}; e.g. ({x[i]:.1f}, {y[i]:.1f}))",
                        sample=s.id,
                        grasps=tuple(out.tolist()),
                    )
                )
        bad = np.flatnonzero(degenerate[sl])
        if bad.size:
            i = lo + bad[0]
            problems.append(
                Problem(
                    ERROR,
                    "degenerate",
                    f,
                    f"{bad.size} zero-area or degenerate grasp(s) (index {_grasp_list(bad)}; "
                    "e.g. "
                    f"w={g.w[i]:.3g} h={g.h[i]:.3g} area={area[i]:.3g} px²)",
                    sample=s.id,
                    grasps=tuple(bad.tolist()),
                )
            )
        far = np.flatnonzero(dev[sl] > tolerance)
        if far.size:
            problems.append(
                Problem(
                    WARNING,
                    "not-rectangle",
                    f,
                    f"{far.size} quad(s) more than {tolerance:g} px from a rectangle (index "
                    f"{_grasp_list(far)}; worst {dev[sl].max():.2f} px)",
                    sample=s.id,
                    grasps=tuple(far.tolist()),
                )
            )
        d = np.flatnonzero(dup[sl])
        if d.size:
            problems.append(
                Problem(
                    WARNING,
                    "duplicate",
                    f,
                    f"{d.size} duplicate grasp(s) (index {_grasp_list(d)}: same as an earlier one)",
                    sample=s.id,
                    grasps=tuple(d.tolist()),
                )
            )
        pairs = near[slice(*np.searchsorted(near[:, 0], [lo, hi]))] if len(near) else near
        if pairs.size:
            problems += _near_problems(s, pairs - lo, g.corners[sl])
        if (swap := swapped[k]) is not None:
            problems.append(Problem(WARNING, "wh-swapped", f, swap, sample=s.id))
        ang = _angle_units(s, angle_unit, ds.format)
        if ang is not None:
            problems.append(Problem(WARNING, ang[0], f, ang[1], sample=s.id))
    return problems


def _lost(sk: Skip) -> str:
    return f" ({sk.count} grasps lost)" if sk.count > 1 else ""


def _image_checks(s: Sample, f: str, decode: bool, problems: list[Problem]):
    """Missing / unreadable image and size mismatch; returns the size to check centres."""
    from .converters.imageinfo import image_size

    if s.image is None:
        problems.append(Problem(WARNING, "missing-image", f, "no image file found", sample=s.id))
        return s.size
    p = Path(s.image)
    if not p.is_file():
        problems.append(
            Problem(WARNING, "missing-image", f, f"image {p} does not exist", sample=s.id)
        )
        return s.size
    got = image_size(p)
    if decode or got is None:
        from .imageio import read_image

        try:
            img = read_image(p)
        except DataError:
            problems.append(
                Problem(ERROR, "unreadable-image", str(p), "cannot decode the image", sample=s.id)
            )
            return s.size
        got = (int(img.shape[1]), int(img.shape[0]))
    if s.size is not None and tuple(s.size) != got:
        problems.append(
            Problem(
                ERROR,
                "size-mismatch",
                f,
                f"image {p.name} is {got[0]}x{got[1]}, the annotation says {s.size[0]}x{s.size[1]}",
                sample=s.id,
            )
        )
    return got


def _duplicate_keys(g: GraspSet, start: np.ndarray) -> np.ndarray:
    """(N, 7) rows equal for grasps that are the same (sample, label; centre, w, h to 0.01 px,
    θ to 1e-4 rad)."""
    sample_idx = np.repeat(np.arange(len(start) - 1), np.diff(start))
    th = np.round(g.theta, 4)
    th = np.where(th >= np.round(np.pi, 4), 0.0, th)
    keys = np.stack(
        [sample_idx, g.label.astype(np.int64), *(np.round(a, 2) for a in (g.x, g.y, g.w, g.h)), th],
        axis=1,
    )
    return np.nan_to_num(keys, nan=-1e18)


def _duplicates(keys: np.ndarray) -> np.ndarray:
    """(N,) True for a grasp whose key equals an earlier one's."""
    _, first = np.unique(keys, axis=0, return_index=True)
    dup = np.ones(len(keys), bool)
    dup[first] = False
    return dup


def _near_duplicates(g: GraspSet, start: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """(P, 2) global indices i < j of grasps of one sample and label whose kept corners match
    one to one (any start corner, either winding) within NEAR_PX, and that are not exact
    duplicates. Their centres lie within NEAR_PX too: candidates are the grasps of one
    NEAR_PX cell and of the next cells (right, and the three below), found in the sorted cell
    keys with searchsorted instead of trying all pairs."""
    c = g.corners
    idx = np.flatnonzero(np.isfinite(c).all(axis=(1, 2)))
    if idx.size < 2:
        return np.zeros((0, 2), np.int64)
    group = np.repeat(np.arange(len(start) - 1), np.diff(start))[idx] * 2 + g.label[idx]
    ctr = c.mean(axis=1)
    cell = np.floor(ctr[idx] / NEAR_PX).astype(np.int64)
    cell -= cell.min(axis=0) - 1  # ≥ 1: a neighbour never wraps into another row or group
    nx, ny = cell[:, 0].max() + 2, cell[:, 1].max() + 2
    key = (group * ny + cell[:, 1]) * nx + cell[:, 0]
    order = np.argsort(key)
    sk = key[order]
    a_parts, b_parts = [], []
    for off in (0, 1, nx - 1, nx, nx + 1):  # same cell; right; below left, below, below right
        lo = np.searchsorted(sk, sk + off, "left")
        hi = np.searchsorted(sk, sk + off, "right")
        if off == 0:
            lo = np.arange(sk.size) + 1  # within a cell: each pair once, i before j
        cnt = np.maximum(hi - lo, 0)
        a_parts.append(np.repeat(np.arange(sk.size), cnt))
        b_parts.append(np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(cnt.sum()))
    a, b = idx[order[np.concatenate(a_parts)]], idx[order[np.concatenate(b_parts)]]
    a, b = np.minimum(a, b), np.maximum(a, b)
    close = ((ctr[a] - ctr[b]) ** 2).sum(axis=1) <= NEAR_PX**2
    a, b = a[close], b[close]
    gap2 = ((c[a][:, None] - c[b][:, _MATCHINGS]) ** 2).sum(axis=-1).max(axis=-1).min(axis=1)
    near = (gap2 <= NEAR_PX**2) & ~(keys[a] == keys[b]).all(axis=1)
    pairs = np.stack([a[near], b[near]], axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _grasp_places(s: Sample) -> list[tuple[str, int | None]]:
    """(file, 1-based line) of each grasp of ``s``: the line of its first corner in a Cornell
    cpos / cneg file; elsewhere the annotation file without a line."""
    from .converters.cornell_text import read_corners

    n = len(s.grasps)
    files = [s.meta.get("positives"), s.meta.get("negatives")]
    if s.meta.get("layout") not in ("cornell", "ivalab", "ocid"):
        return [(_file_of(s), None)] * n
    out = []
    for f, label in zip(files, (True, False), strict=True):
        if f is None:
            continue
        lines = read_corners(Path(f), s.meta.get("edge", "first")).firsts.tolist()
        if len(lines) != int((s.grasps.label == label).sum()):
            return [(_file_of(s), None)] * n
        out += [(str(f), ln) for ln in lines]
    return out if len(out) == n else [(_file_of(s), None)] * n


def _near_problems(s: Sample, pairs: np.ndarray, corners: np.ndarray) -> list[Problem]:
    """One warning per near-duplicate pair (indices within the sample), naming both places."""
    places = _grasp_places(s)
    out = []
    for i, j in pairs.tolist():
        gap = np.linalg.norm(corners[i][None] - corners[j][_MATCHINGS], axis=-1).max(axis=-1)
        (_, li), (f, lj) = places[i], places[j]  # one label: one file
        at = "" if li is None else f" (line {li})"
        out.append(
            Problem(
                WARNING,
                "near-duplicate",
                f,
                f"grasp {j} repeats grasp {i}{at}: every corner within {gap.min():.2f} px of "
                "its (corner order or winding may differ)",
                lj,
                sample=s.id,
                grasps=(i, j),
            )
        )
    return out


def _wh_swapped(g: GraspSet, start: np.ndarray, n_samples: int) -> list[str | None]:
    """Per sample: a message where most of its positives have w and h the other way round from
    the dataset's majority (which must be clear: at least 75 % of unequal positives)."""
    out: list[str | None] = [None] * n_samples
    pos = g.label & np.isfinite(g.w) & np.isfinite(g.h) & (np.abs(g.w - g.h) > 1e-6)
    wider = g.w > g.h
    total = int(pos.sum())
    if total == 0:
        return out
    frac = float(wider[pos].mean())
    if 0.25 < frac < 0.75:
        return out
    majority_wider = frac >= 0.75
    sample_idx = np.repeat(np.arange(n_samples), np.diff(start))
    n_pos = np.bincount(sample_idx[pos], minlength=n_samples)
    n_wider = np.bincount(sample_idx[pos & wider], minlength=n_samples)
    against = n_pos - n_wider if majority_wider else n_wider
    for k in np.flatnonzero((n_pos > 0) & (against * 2 > n_pos)):
        rel = "w < h" if majority_wider else "w > h"
        share = frac if majority_wider else 1 - frac
        out[k] = (
            f"{against[k]} of {n_pos[k]} positive grasps have {rel}, against "
            f"{share:.0%} of the dataset: w and h swapped (opening drawn along the other edge)?"
        )
    return out


def degrees_in_radians(raw: np.ndarray) -> str | None:
    """What in angle values read as radians says they are degrees (one above 2π; or at
    least two non-zero ones, all whole numbers), or None. The XML files' rule, which
    ``score`` applies to prediction angles too."""
    raw = np.asarray(raw, dtype=np.float64)
    raw = raw[np.isfinite(raw)]
    big = raw[np.abs(raw) > TWO_PI + 1e-6]
    if big.size:
        return f"angle {big[0]:g} is above 2π"
    mag = np.abs(raw)
    nz = mag[(mag > 1e-6) & (mag < TWO_PI - 1e-6)]
    if nz.size >= 2 and np.all(np.abs(nz - np.round(nz)) < 1e-6):
        return f"every angle is a whole number ({', '.join(f'{v:g}' for v in np.round(nz[:5]))})"
    return None


def _angle_units(s: Sample, unit: str, fmt: str) -> tuple[str, str] | None:
    """Angle values of an XML file that suggest the other unit (raw value = the kept p0→p1
    direction, which is the file's angle mod 2π)."""
    if fmt not in XML_FORMATS or len(s.grasps) < 2:
        return None
    raw = s.grasps.direction
    raw = raw[np.isfinite(raw)]
    if unit == "rad":
        seen = degrees_in_radians(raw)
        if seen is not None:
            return (
                "degrees-in-radians",
                f"{seen}: degrees in a radians file? (read it with `angle_unit='deg'`)",
            )
    else:
        deg = np.rad2deg(raw)
        nz = deg[deg > 1e-6]
        if nz.size >= 3 and np.all(nz <= TWO_PI + 1e-5):
            return (
                "radians-in-degrees",
                f"every angle read as degrees is at most 2π (largest {nz.max():.3g}°): radians "
                "in a file read with `angle_unit='deg'`?",
            )
    return None


def count_levels(problems: list[Problem]) -> dict[str, int]:
    c = Counter(p.level for p in problems)
    return {ERROR: c.get(ERROR, 0), WARNING: c.get(WARNING, 0)}
