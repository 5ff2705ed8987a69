"""What every format module shares: read/write options, the write report, annotation files.

What a format module (``cornell``, ``labelimg2``, ...) defines is :class:`.protocol.Format`.
"""

from __future__ import annotations

import codecs
import fnmatch
import io
import math
import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TypeGuard

import numpy as np

from ..dataset import Sample
from ..errors import DataError, Skip
from ..limits import MAX_JSON_DEPTH, MAX_JSON_NUMBER

if TYPE_CHECKING:
    from .images import Listing


@dataclass(frozen=True)
class ReadOptions:
    """``angle_unit``: how XML angles are read ("rad" or "deg"). ``opening_edge``: which XML edge
    the annotator drew along the gripper opening ("w" or "h"; "h" swaps them and turns θ a
    quarter). ``bndbox``: "grasp" reads axis-aligned boxes as θ = 0 grasps, "skip" leaves them
    out (counted). ``cornell_edge``: "first" (p0→p1 = opening, the detectors' reading) or
    "literal" (the Cornell readme's: p0→p1 is a jaw plate). ``images_dir``: one more folder
    to find images (and depth, mask) in. ``allow_outside_images``: read image files that lie
    outside the dataset folder (see :mod:`graspdata.converters.images`). ``image_sizes``:
    (width, height) by sample id or image stem, for formats whose coordinates are fractions
    of the image size when no image file is at hand (a YOLO-OBB prediction folder).
    ``listing``: the folder listings of one read, which ``converters.read`` sets (None: each
    image candidate is looked up on disk)."""

    angle_unit: str = "rad"
    opening_edge: str = "w"
    bndbox: str = "grasp"
    cornell_edge: str = "first"
    images_dir: Path | None = None
    allow_outside_images: bool = False
    image_sizes: Mapping[str, tuple[int, int]] | None = field(
        default=None, hash=False, compare=False, repr=False
    )
    listing: Listing | None = field(default=None, hash=False, compare=False, repr=False)


@dataclass(frozen=True)
class WriteOptions:
    """``images``: "copy", "link" (symlink) or "none" ("hardlink": a hard link where
    possible, else a copy, for image files the caller removes afterwards).
    ``cornell_style``: "plain" (LF) or "original" (CRLF, trailing space on lines 1–3 of each
    group). ``naming``: "keep" or "cornell" (pcd0000… in ROOT/01/, with mapping.csv).
    ``angle_unit`` / ``opening_edge`` as for
    reading, applied when writing XML. For the formats with classes and splits (YOLO-OBB):
    ``classes`` the class names in id order (None: the grasp names, sorted);
    ``negative_class`` a class to write negative grasps as (None: left out, counted);
    ``split_fraction`` the share of samples put in the validation split, drawn with
    ``split_seed``; ``split_csv`` a CSV of ``sample,split`` (wins over the fraction)."""

    images: str = "copy"
    cornell_style: str = "plain"
    naming: str = "keep"
    angle_unit: str = "rad"
    opening_edge: str = "w"
    classes: tuple[str, ...] | None = None
    negative_class: str | None = None
    split_fraction: float | None = None
    split_seed: int = 0
    split_csv: Path | None = None


@dataclass
class WriteReport:
    """What a writer wrote and what it could not represent (each a Skip, counted)."""

    files: int = 0
    grasps: int = 0
    images: int = 0
    skips: list[Skip] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def is_backup(path: Path | str) -> bool:
    """Editor backups and temporary files are never annotation files."""
    n = os.path.basename(path)
    return n.endswith("~") or n.startswith(".#") or n.startswith("._") or n.endswith(".swp")


# A line break, another control character, or bytes that are not UTF-8 (decoded as
# surrogates): no output could carry such a name faithfully.
_ODD_NAME = re.compile("[\x00-\x1f\udc80-\udcff]")


def _odd_name(name: str) -> bool:
    """Whether ``name`` holds a character of :data:`_ODD_NAME`."""
    return _ODD_NAME.search(name) is not None


def walk(root: Path, pattern: str = "*") -> tuple[list[Path], list[Skip]]:
    """Files under ``root`` whose name matches ``pattern`` (a glob on the name), recursively,
    sorted, through symbolic links to folders; and a Skip (0 grasps) for every file or folder
    the walk left out: hidden ones, editor backups, odd names (see :func:`_odd_name`),
    dangling links, unreadable files, folders it cannot list, links back to a folder already
    walked (loops). ``root`` may be one file: it is returned when it matches, whatever its
    name (the user named it)."""
    root = Path(root)
    if not root.is_dir():
        return ([root] if root.is_file() and root.match(pattern) else []), []
    files, left = _walk(root, pattern)
    return [Path(f) for f in files], left


def walk_skips(root: Path) -> list[Skip]:
    """The Skips of :func:`walk` (pattern ``*``), without making a Path of every file."""
    root = Path(root)
    return _walk(root, "*")[1] if root.is_dir() else []


def _walk(root: Path, pattern: str) -> tuple[list[str], list[Skip]]:
    """:func:`walk` of a folder, its files as strings."""
    match = re.compile(fnmatch.translate(pattern)).match
    files: list[str] = []
    left: list[Skip] = []
    seen: set[tuple[int, int]] = set()
    stack = [str(root)]
    while stack:
        folder = stack.pop()
        try:
            st = os.stat(folder)
            if (st.st_dev, st.st_ino) in seen:
                why = "folder already walked (a symbolic link loop)"
                left.append(Skip(folder, why, None, 0))
                continue
            seen.add((st.st_dev, st.st_ino))
            entries = list(os.scandir(folder))
        except OSError as e:
            left.append(Skip(folder, f"folder not read ({e.strerror})", None, 0))
            continue
        for entry in entries:
            name, path = entry.name, entry.path
            try:
                is_dir = entry.is_dir()
                is_file = not is_dir and entry.is_file()
            except OSError as e:
                left.append(Skip(path, f"not read ({e.strerror})", None, 0))
                continue
            if not (is_dir or is_file):
                if entry.is_symlink():
                    left.append(Skip(path, "dangling symbolic link", None, 0))
                continue  # sockets, fifos, devices: never data
            kind = "folder" if is_dir else "file"
            if name.startswith("."):
                why = f"hidden {kind}"
            elif _ODD_NAME.search(name):
                why = f"{kind} name has a line break, control character or non-UTF-8 bytes"
            elif is_dir:
                stack.append(path)
                continue
            elif not match(name):
                continue
            elif is_backup(name):
                why = "editor backup or temporary file"
            elif not os.access(path, os.R_OK):
                why = "file not readable (permission denied)"
            else:
                files.append(path)
                continue
            if is_dir or match(name):
                left.append(Skip(path, f"{why}: left out", None, 0))
    files.sort(key=lambda f: f.split(os.sep))  # the order of Path objects: by parts
    return files, sorted(left, key=lambda k: k.file)


def walk_files(root: Path, pattern: str) -> list[Path]:
    """The files of :func:`walk` (what it left out is reported by ``converters.read``)."""
    return walk(root, pattern)[0]


def read_text(path: Path) -> str:
    """UTF-8 text (a BOM is dropped); a clear DataError for undecodable bytes or empty files."""
    data = Path(path).read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise not_utf8(path) from None
    if not text.strip():
        raise DataError("empty file", path)
    return text


def is_json_number(v: object) -> TypeGuard[int | float]:
    """A number of a parsed JSON document (``true`` and ``false`` are not numbers)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def read_json(path: Path) -> object:
    """A JSON document (UTF-8, see :func:`read_text`) as :func:`parse_json` reads it."""
    return parse_json(read_text(path), path)


#: A byte table for :func:`_suspect_numbers`: digits → 0, e and E → e, + and - → s, else space.
_NUMBER_CHARS = bytes(
    48 if 48 <= c <= 57 else 101 if c in b"eE" else 115 if c in b"+-" else 32 for c in range(256)
)


def _suspect_numbers(data: bytes) -> bool:
    """Whether the JSON text ``data`` may hold a number out of bounds: 19 digits in a row or
    an exponent of 3 digits (in a string too: a false alarm costs only speed)."""
    t = data.translate(_NUMBER_CHARS)
    return b"0" * 19 in t or b"e000" in t or b"es000" in t


def _json_number(text: str, kind: type) -> int | float:
    """A JSON number token: at most MAX_JSON_NUMBER characters, an integer within int64, a
    float finite (``1e999`` is not read as infinity)."""
    if len(text) > MAX_JSON_NUMBER:
        raise ValueError(
            f"a number of {len(text)} characters (at most {MAX_JSON_NUMBER}): {text[:20]}..."
        )
    v = kind(text)
    if kind is int and not -(2**63) <= v < 2**63:
        raise ValueError(f"integer {text} is beyond the 64-bit range")
    if kind is float and not math.isfinite(v):
        raise ValueError(f"number {text} is beyond the floating-point range")
    return v


def _deep_at(data: bytes) -> int | None:
    """The 1-based line where the JSON text ``data`` nests arrays and objects deeper than
    MAX_JSON_DEPTH (brackets inside strings not counted); None where it does not. Linear and
    vectorised, before parsing."""
    b = np.frombuffer(data, dtype=np.uint8)
    at = np.flatnonzero((b == 91) | (b == 123) | (b == 93) | (b == 125))  # [ { ] }
    if len(at) <= 2 * MAX_JSON_DEPTH:
        return None
    quotes = np.flatnonzero(b == 34)
    slash = np.flatnonzero(b == 92)  # only inside strings: a quote after an odd run is text
    if len(slash) and len(quotes):
        run_start = slash[np.r_[True, np.diff(slash) != 1]]
        i = np.searchsorted(slash, quotes - 1)
        ends_run = (i < len(slash)) & (slash[np.minimum(i, len(slash) - 1)] == quotes - 1)
        start = run_start[np.searchsorted(run_start, quotes - 1, side="right") - 1]
        quotes = quotes[~ends_run | ((quotes - start) % 2 == 0)]
    at = at[np.searchsorted(quotes, at) % 2 == 0]  # outside strings
    depth = np.cumsum(np.where((b[at] == 91) | (b[at] == 123), 1, -1))
    over = np.flatnonzero(depth > MAX_JSON_DEPTH)
    return None if not len(over) else data.count(b"\n", 0, int(at[over[0]])) + 1


def parse_json(text: str, path: Path | str) -> object:
    """The JSON document ``text``, read from ``path`` (named in errors). A DataError naming the
    file, never a traceback, for malformed JSON, nesting deeper than MAX_JSON_DEPTH, a number
    of more than MAX_JSON_NUMBER characters, an integer beyond int64 or a float beyond the
    float64 range. Only a text whose numbers may be out of bounds is parsed with the (slower)
    checks of :func:`_json_number`."""
    import json

    data = text.encode("utf-8", "surrogatepass")
    line = _deep_at(data)
    if line is not None:
        raise DataError(f"JSON nested too deeply (more than {MAX_JSON_DEPTH} levels)", path, line)
    checked = _suspect_numbers(data)
    try:
        return json.loads(
            text,
            parse_int=(lambda t: _json_number(t, int)) if checked else None,
            parse_float=(lambda t: _json_number(t, float)) if checked else None,
        )
    except json.JSONDecodeError as e:
        raise DataError(
            f"malformed JSON: {e.msg} (line {e.lineno}, column {e.colno})", path, e.lineno
        ) from None
    except RecursionError:
        raise DataError("JSON nested too deeply", path) from None
    except ValueError as e:  # a number _json_number refused
        raise DataError(f"JSON value not readable ({e})", path) from None


def read_lines(path: Path, batch: int = 1 << 18) -> Iterator[list[str]]:
    """The lines of a UTF-8 text file, in batches of about ``batch`` characters (a line is
    never cut), each line with its ending as in the file (``\\r\\n``, ``\\n``, ``\\r`` or none
    at the end); a BOM is dropped. Memory follows one batch, not the file. DataError (file,
    line) for bytes that are not UTF-8."""
    try:
        if os.stat(path).st_size <= batch:  # the usual small file: one batch, decoded at once
            with open(path, "rb") as f:
                text = f.read().decode("utf-8-sig")
            if lines := io.StringIO(text, newline="").readlines():
                yield lines
            return
        with open(path, encoding="utf-8-sig", newline="") as f:
            while lines := f.readlines(batch):
                yield lines
    except UnicodeDecodeError:
        raise not_utf8(path) from None


def not_utf8(path: Path) -> DataError:
    """The DataError for a file that is not UTF-8: the first bad byte and its line, found by
    reading the file again in blocks."""
    dec = codecs.getincrementaldecoder("utf-8")()
    done = newlines = 0
    with open(path, "rb") as f:
        while block := f.read(1 << 20):
            pending = len(dec.getstate()[0])
            try:
                dec.decode(block)
            except UnicodeDecodeError as e:
                at = max(e.start - pending, 0)
                line = newlines + block[:at].count(b"\n") + 1
                return DataError(f"not UTF-8 text (byte {done + at})", path, line)
            done += len(block)
            newlines += block.count(b"\n")
    return DataError("not UTF-8 text", path)


# The finiteness rule of the readers, in one place: a coordinate, size or angle must be a
# finite number of at most this magnitude. Beyond it a value cannot be a pixel, and the
# geometry computed from it (centres are sums, distances squares) would overflow to inf.
MAX_VALUE = 1e15
TOO_LARGE = f"value beyond ±{MAX_VALUE:.0e}: not a usable coordinate (it would overflow)"


def finite_values(values) -> np.ndarray:
    """Elementwise: the value is finite and within ±MAX_VALUE (False for NaN and ±inf)."""
    return np.abs(np.asarray(values, dtype=np.float64)) <= MAX_VALUE


def finite_rows(*columns: np.ndarray) -> np.ndarray:
    """(N,) True where every value of row i of every column ((N,) or (N, ...)) passes
    :func:`finite_values`: the rows a reader may keep."""
    ok = np.ones(len(columns[0]), bool)
    for c in columns:
        f = finite_values(c)
        ok &= f.all(axis=tuple(range(1, f.ndim))) if f.ndim > 1 else f
    return ok


def source_of(sample: Sample, label: bool) -> str:
    """The file a sample's grasps of one label were read from, for a Skip: a Cornell sample
    reads its negatives from their own ``cneg.txt`` (``meta["negatives"]``); every other
    sample from its annotation file (or, without one, its id)."""
    neg = None if label else sample.meta.get("negatives")
    return str(neg or sample.annotation or sample.id)


def head_lines(path: Path, size: int = 4096, limit: int = 8) -> list[str] | None:
    """The first ``limit`` non-blank lines (stripped) in the first ``size`` bytes, for
    ``sniff``: BOM dropped, undecodable bytes replaced, a last line the read may have cut left
    out. None when the file cannot be read."""
    try:
        with open(path, "rb") as f:
            head = f.read(size)
    except OSError:
        return None
    lines = head.decode("utf-8-sig", errors="replace").splitlines()
    if len(head) == size and len(lines) > 1:
        lines = lines[:-1]
    return [t for t in (ln.strip() for ln in lines) if t][:limit]
