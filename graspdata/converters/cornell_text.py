"""The Cornell text format: four lines ``x y`` per rectangle (its corners, in file order).

Parsing drops blank lines before grouping (GG-CNN's reader would shift every later rectangle)
and skips, with a reason and line, a group with a NaN, a non-numeric token, a wrong token
count, a truncated end or a zero width/height/area. Formatting writes each value in Python's
shortest round-trip form, in the "plain" (LF) or "original" (CRLF, a trailing space on lines
1–3 of each group, or each line's own recorded ending) style.
"""

from __future__ import annotations

import io
import re
import sys
from collections.abc import Iterable
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import Skip, UsageError
from .base import TOO_LARGE, finite_values, read_lines

_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_SPECIAL = r"[+-]?(?:nan|inf(?:inity)?)"
_VALUE = re.compile(rf"(?:{_NUM}|(?i:{_SPECIAL}))")
PAIR = re.compile(rf"{_VALUE.pattern}[ \t]+{_VALUE.pattern}")
_PAIR_LINE = re.compile(rf"[ \t]*{PAIR.pattern}")  # a right-stripped line holding one "x y"
_NUMBER_CHARS = b"0123456789.eE+-"


@dataclass(frozen=True)
class Rectangles:
    """The rectangles of one file: kept (N, 4, 2) corners, the 1-based first line of each in
    the file's own numbering, ``ends`` ((N, 4) str: what followed the numbers on each of the
    4 lines, trailing spaces and line end as read, e.g. ``" \\r\\n"``) and a Skip for every
    group left out."""

    corners: np.ndarray
    firsts: np.ndarray
    ends: np.ndarray
    skips: list[Skip]

    def kept(self, keep: np.ndarray) -> Rectangles:
        return replace(
            self, corners=self.corners[keep], firsts=self.firsts[keep], ends=self.ends[keep]
        )


def parse_lines(batches: Iterable[list[str]], file: str | Path) -> Rectangles:
    """Lines with their endings (in batches, as :func:`base.read_lines` gives them) → the
    rectangles. Blank lines are dropped before grouping; a group with a line that is not two
    numbers, with a NaN or inf, or cut short by the end of the file is skipped. Degenerate
    quads are judged later. Per batch: a few passes of C string methods and float(); per
    line only two floats, its number and a reference to its (shared) ending are kept."""
    rows, vals, ends = [], [], []
    why: dict[int, str] = {}  # 0-based line → reason, for the lines that are not a pair
    start = 0
    for lines in batches:
        bodies = list(map(str.rstrip, lines))
        tails = list(map(sys.intern, map(str.removeprefix, lines, bodies)))  # shared strs
        idx = np.arange(start, start + len(lines))
        start += len(lines)
        if "" in bodies:  # blank lines are dropped; the others keep their numbers
            kept = [i for i, b in enumerate(bodies) if b]
            bodies, tails, idx = [bodies[i] for i in kept], [tails[i] for i in kept], idx[kept]
        v = _plain_pairs(bodies)
        if v is None:  # some line is not a plain pair: line by line, to name it
            v = _pairs_line_by_line(bodies, idx, why)
        rows.append(idx)
        vals.append(v)
        ends.append(np.array(tails, dtype=object))
    if not rows:
        return Rectangles(np.zeros((0, 4, 2)), np.zeros(0, np.int64), np.zeros((0, 4), object), [])
    rows_a, vals_a, ends_a = (
        x[0] if len(x) == 1 else np.concatenate(x) for x in (rows, vals, ends)
    )
    del vals, ends
    pad = -len(rows_a) % 4
    if pad:  # a truncated last group: NaN corners, skipped below
        vals_a = np.concatenate([vals_a, np.full((pad, 2), np.nan)])
        ends_a = np.concatenate([ends_a, np.full(pad, "", object)])
    vals4, ends4, firsts = vals_a.reshape(-1, 4, 2), ends_a.reshape(-1, 4), rows_a[::4] + 1
    finite = finite_values(vals4)
    if finite.all():
        return Rectangles(vals4, firsts, ends4, [])
    keep = finite.all(axis=(1, 2))
    skips = []
    for g in np.flatnonzero(~keep).tolist():
        group = rows_a[4 * g : 4 * g + 4].tolist()
        skips.append(Skip(str(file), _group_why(group, why, vals4[g]), group[0] + 1, 1))
    return Rectangles(vals4[keep], firsts[keep], ends4[keep], skips)


def _pairs_line_by_line(bodies: list[str], idx: np.ndarray, why: dict[int, str]) -> np.ndarray:
    """(N, 2) values, NaN for a line that is not one ``x y`` pair (its reason put in ``why``
    under its 0-based line number ``idx[j]``)."""
    m = list(map(_PAIR_LINE.fullmatch, bodies))
    ok = np.fromiter((x is not None for x in m), bool, len(m))
    v = np.full((len(m), 2), np.nan)
    if ok.any():
        good = " ".join([b for b, x in zip(bodies, m, strict=True) if x])
        v[ok] = np.array(good.split(), np.float64).reshape(-1, 2)
    for j in np.flatnonzero(~ok).tolist():
        why[int(idx[j])] = _line_why(bodies[j], int(idx[j]) + 1)
    return v


def _plain_pairs(bodies: list[str]) -> np.ndarray | None:
    """(N, 2) values when every line is ``x y``, two plain decimals and one space (the real
    files), else None: tabs, other spacing, NaN, inf or anything else take the slow path.
    One check for all of it: with the number characters deleted, exactly one space per line
    must remain."""
    joined = "\n".join(bodies)
    if joined.encode().translate(None, _NUMBER_CHARS) != b" \n" * (len(bodies) - 1) + b" ":
        return None
    try:  # tokens of these characters: float() reads exactly what _VALUE accepts
        return np.array(list(map(float, joined.split())), np.float64).reshape(-1, 2)
    except ValueError:
        return None


def _line_why(body: str, line: int) -> str:
    """Why a non-blank line is not one ``x y`` pair."""
    toks = body.split()
    if len(toks) != 2:
        return f"line {line}: {len(toks)} values, expected 2 (x y)"
    for t in toks:
        if not _VALUE.fullmatch(t):
            return f"line {line}: non-numeric value {t[:20]!r}"
    return f"line {line}: the two values are not separated by spaces or tabs"


def _group_why(group: list[int], why: dict[int, str], values: np.ndarray) -> str:
    """The reason a group was skipped (only called for bad groups)."""
    for i in group:
        if i in why:
            return why[i]
    if len(group) < 4:
        return f"truncated rectangle: {len(group)} of 4 corner lines at the end of the file"
    if np.isnan(values).any():
        return "NaN corner"
    if np.isinf(values).any():
        return "infinite corner value"
    return TOO_LARGE


def parse_rectangles(text: str, file: str | Path) -> tuple[np.ndarray, np.ndarray, list[Skip]]:
    """Text of one file → (N, 4, 2) corners of the well-formed groups, the 1-based first line
    of each, and a Skip for every group left out (see :func:`parse_lines`)."""
    r = parse_lines([io.StringIO(text, newline="").readlines()], file)
    return r.corners, r.firsts, r.skips


def _degenerate(corners: np.ndarray) -> np.ndarray:
    """Quads whose w (first edge), h (second edge) or shoelace area is zero."""
    e0 = corners[:, 1] - corners[:, 0]
    e1 = corners[:, 2] - corners[:, 1]
    d0 = corners[:, 2] - corners[:, 0]
    d1 = corners[:, 3] - corners[:, 1]
    area2 = d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0]  # a quad's area is |d0 × d1| / 2
    return (
        (np.hypot(e0[:, 0], e0[:, 1]) < 1e-9)
        | (np.hypot(e1[:, 0], e1[:, 1]) < 1e-9)
        | (np.abs(area2) < 1e-9)
    )


def read_corners(path: Path, edge: str = "first") -> Rectangles:
    """One annotation file, streamed → its kept rectangles (degenerate ones skipped too); an
    empty file has none and no skips. DataError for undecodable bytes. ``edge="literal"``
    rolls the corners so p1→p2 becomes the first edge (the ends stay with their lines)."""
    if edge not in ("first", "literal"):
        raise UsageError(f"cornell_edge must be 'first' or 'literal', not {edge!r}")
    r = parse_lines(read_lines(path), path)
    if edge == "literal":
        r = replace(r, corners=r.corners[:, [1, 2, 3, 0]])
    with np.errstate(over="ignore", invalid="ignore"):
        bad = _degenerate(r.corners)
    if bad.any():
        why = "degenerate rectangle (zero width, height or area)"
        skips = r.skips + [Skip(str(path), why, line=int(ln), count=1) for ln in r.firsts[bad]]
        skips.sort(key=lambda s: s.line or 0)
        r = replace(r.kept(~bad), skips=skips)
    return r


@lru_cache(maxsize=256)
def _template(n: int, style: str) -> str:
    if style == "original":
        return ("%s %s \r\n" * 3 + "%s %s\r\n") * n
    return "%s %s\n" * (4 * n)


def _recorded(ends: np.ndarray) -> tuple[str, set[str]] | None:
    """The template of one file from the ends its lines were read with, and the characters
    that follow a number in it; None when some lines have no recorded end (not a str: grasps
    joined to others that had none, see ``GraspSet.concat``). An end without a line break (a
    file's last line) is only kept last."""
    tails = ends.ravel().tolist()
    if not tails:
        return "", set()
    if not all(isinstance(t, str) for t in set(tails)):
        return None
    if any(not t.endswith(("\n", "\r")) for t in tails[:-1]):
        tails[:-1] = [t if t.endswith(("\n", "\r")) else t + "\r\n" for t in tails[:-1]]
    return "%s %s" + "%s %s".join(tails), {t[:1] or "\x00" for t in set(tails)}


def format_many(
    corner_sets: list[np.ndarray], style: str = "plain", ends: list | None = None
) -> list[str]:
    """The text of one file per (N, 4, 2) corner array. Each value is written with the fewest
    digits that read back as the very same float (Python's shortest round-trip form), so
    ``286.999`` stays ``286.999`` and a computed ``1/3`` keeps its 17 significant digits;
    integers without a decimal point, never an exponent, ``-0`` as ``0``. ``style`` "plain"
    (LF) or "original": each line ends as it was read (``ends``: per set None or its (N, 4)
    str ends, see :class:`Rectangles`), else as Cornell's own files do (CRLF, a trailing
    space after lines 1–3 of each group).

    All files are formatted as one string: ``str`` of a float has no trailing zero except the
    ``.0`` of integers, which one ``replace`` per separator cuts; values whose ``str`` would
    use an exponent (|v| < 1e-4 or ≥ 1e16) are formatted positionally, one by one."""
    if not corner_sets:
        return []
    sets = [np.asarray(c, dtype=np.float64).reshape(-1, 4, 2) for c in corner_sets]
    v = np.concatenate([c.ravel() for c in sets]) + 0.0  # + 0.0 turns -0.0 into 0.0
    values: list = v.tolist()
    a = np.abs(v)
    for i in np.flatnonzero((v != 0) & ((a < 1e-4) | (a >= 1e16))).tolist():
        values[i] = np.format_float_positional(values[i], unique=True, trim="-")
    seps = {" ", "\r", "\n"} if style == "original" else {" ", "\n"}
    templates = []
    for c, e in zip(sets, ends or [None] * len(sets), strict=True):
        rec = _recorded(e) if style == "original" and e is not None and len(e) == len(c) else None
        if rec is not None:
            templates.append(rec[0])
            seps |= rec[1]
        else:
            templates.append(_template(len(c), style))
    text = ("\x00".join(templates) + "\x00") % tuple(values)
    for sep in sorted(seps):
        text = text.replace(".0" + sep, sep)
    return text.split("\x00")[:-1]


def format_rectangles(corners: np.ndarray, style: str = "plain") -> str:
    """The text of one file (see :func:`format_many`)."""
    return format_many([corners], style)[0]
