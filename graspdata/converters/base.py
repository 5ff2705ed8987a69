"""What every format module shares: read/write options, the write report, annotation files.

A format module (``cornell``, ``labelimg2``, ...) defines:

- ``NAME``: the format's name on the command line;
- ``find(root) -> list[Path]``: its annotation files under ``root`` (a folder or one file),
  sorted, recursively, never editor backups (``*~``);
- ``sniff(path) -> bool``: whether one file looks like this format (used by ``detect``);
- ``read_file(path, root, opts) -> (list[Sample], list[Skip])``: raises DataError (file, line)
  for a file that cannot be read at all, returns a Skip for every record it leaves out;
  it finds a sample's image, depth and mask files with :func:`.images.locate`;
- ``write(dataset, out, opts) -> WriteReport``: writes into the (staging) folder ``out``,
  every path through :func:`graspdata.outputs.safe_join`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DataError, Skip


@dataclass(frozen=True)
class ReadOptions:
    """``angle_unit``: how XML angles are read ("rad" or "deg"). ``opening_edge``: which XML edge
    the annotator drew along the gripper opening ("w" or "h"; "h" swaps them and turns θ a
    quarter). ``bndbox``: "grasp" reads axis-aligned boxes as θ = 0 grasps, "skip" leaves them
    out (counted). ``cornell_edge``: "first" (p0→p1 = opening, the detectors' reading) or
    "literal" (the Cornell readme's: p0→p1 is a jaw plate). ``images_dir``: one more folder
    to find images (and depth, mask) in. ``allow_outside_images``: read image files that lie
    outside the dataset folder (see :mod:`graspdata.converters.images`)."""

    angle_unit: str = "rad"
    opening_edge: str = "w"
    bndbox: str = "grasp"
    cornell_edge: str = "first"
    images_dir: Path | None = None
    allow_outside_images: bool = False


@dataclass(frozen=True)
class WriteOptions:
    """``images``: "copy", "link" (symlink) or "none". ``cornell_style``: "plain" (LF) or
    "original" (CRLF, trailing space on lines 1–3 of each group). ``naming``: "keep" or
    "cornell" (pcd0000… in ROOT/01/, with mapping.csv). ``angle_unit`` / ``opening_edge`` as for
    reading, applied when writing XML."""

    images: str = "copy"
    cornell_style: str = "plain"
    naming: str = "keep"
    angle_unit: str = "rad"
    opening_edge: str = "w"


@dataclass
class WriteReport:
    """What a writer wrote and what it could not represent (each a Skip, counted)."""

    files: int = 0
    grasps: int = 0
    images: int = 0
    skips: list[Skip] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def is_backup(path: Path) -> bool:
    """Editor backups and temporary files are never annotation files."""
    n = path.name
    return n.endswith("~") or n.startswith(".#") or n.startswith("._") or n.endswith(".swp")


def _odd_name(name: str) -> bool:
    """A name with a line break, another control character, or bytes that are not UTF-8
    (decoded as surrogates): no output could carry it faithfully."""
    return any(ord(c) < 0x20 or 0xDC80 <= ord(c) <= 0xDCFF for c in name)


def walk(root: Path, pattern: str = "*") -> tuple[list[Path], list[Skip]]:
    """Files under ``root`` matching ``pattern`` (glob), recursively, sorted, through symbolic
    links to folders; and a Skip (0 grasps) for every file or folder the walk left out:
    hidden ones, editor backups, odd names (see :func:`_odd_name`), dangling links, folders
    it cannot list, links back to a folder already walked (loops). ``root`` may be one file:
    it is returned when it matches, whatever its name (the user named it)."""
    root = Path(root)
    if not root.is_dir():
        return ([root] if root.is_file() and root.match(pattern) else []), []
    files: list[Path] = []
    left: list[Skip] = []
    seen: set[tuple[int, int]] = set()
    stack = [root]
    while stack:
        folder = stack.pop()
        try:
            st = folder.stat()
            if (st.st_dev, st.st_ino) in seen:
                why = "folder already walked (a symbolic link loop)"
                left.append(Skip(str(folder), why, None, 0))
                continue
            seen.add((st.st_dev, st.st_ino))
            entries = list(os.scandir(folder))
        except OSError as e:
            left.append(Skip(str(folder), f"folder not read ({e.strerror})", None, 0))
            continue
        for entry in entries:
            p = Path(entry.path)
            try:
                is_dir = entry.is_dir()
                is_file = not is_dir and entry.is_file()
            except OSError as e:
                left.append(Skip(str(p), f"not read ({e.strerror})", None, 0))
                continue
            kind = "folder" if is_dir else "file"
            if not (is_dir or is_file):
                if entry.is_symlink():
                    left.append(Skip(str(p), "dangling symbolic link", None, 0))
                continue  # sockets, fifos, devices: never data
            if entry.name.startswith("."):
                why = f"hidden {kind}"
            elif _odd_name(entry.name):
                why = f"{kind} name has a line break, control character or non-UTF-8 bytes"
            elif is_file and is_backup(p):
                why = "editor backup or temporary file"
            elif is_file and not os.access(p, os.R_OK):
                why = "file not readable (permission denied)"
            elif is_dir:
                stack.append(p)
                continue
            elif p.match(pattern):
                files.append(p)
                continue
            else:
                continue
            if kind == "folder" or p.match(pattern):
                left.append(Skip(str(p), f"{why}: left out", None, 0))
    return sorted(files), sorted(left, key=lambda k: k.file)


def walk_files(root: Path, pattern: str) -> list[Path]:
    """The files of :func:`walk` (what it left out is reported by ``converters.read``)."""
    return walk(root, pattern)[0]


def read_text(path: Path) -> str:
    """UTF-8 text (a BOM is dropped); a clear DataError for undecodable bytes or empty files."""
    data = Path(path).read_bytes()
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise DataError(f"not UTF-8 text (byte {e.start})", path, line) from None
    if not text.strip():
        raise DataError("empty file", path)
    return text


def read_json(path: Path) -> object:
    """A JSON document (UTF-8, see :func:`read_text`); a DataError naming the file, never a
    traceback, for malformed JSON, nesting deeper than the parser's stack or an integer of
    more digits than Python converts."""
    import json

    text = read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise DataError(
            f"malformed JSON: {e.msg} (line {e.lineno}, column {e.colno})", path, e.lineno
        ) from None
    except RecursionError:
        raise DataError("JSON nested too deeply", path) from None
    except ValueError as e:  # an integer beyond sys.get_int_max_str_digits()
        raise DataError(f"JSON value not readable ({e})", path) from None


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
