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


def walk_files(root: Path, pattern: str) -> list[Path]:
    """Files under ``root`` matching ``pattern`` (glob), recursively, sorted, no backups or
    hidden folders. ``root`` may be a single file, returned if it matches."""
    root = Path(root)
    if root.is_file():
        return [root] if root.match(pattern) and not is_backup(root) else []
    out = [
        p
        for p in root.rglob(pattern)
        if p.is_file()
        and not is_backup(p)
        and not any(part.startswith(".") for part in p.relative_to(root).parts[:-1])
    ]
    return sorted(out)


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
