"""Writing outputs safely: atomic files, a staged output folder, paths that stay inside it."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path, PurePosixPath

from .errors import DataError, UsageError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; outputs should not be
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str, newline: str = "\n") -> None:
    """Text with ``\\n`` line ends replaced by ``newline``; UTF-8, no BOM."""
    if newline != "\n":
        text = text.replace("\n", newline)
    atomic_write_bytes(path, text.encode("utf-8"))


def safe_join(root: Path, relative: str | os.PathLike) -> Path:
    """``root / relative``, refusing absolute paths and any ``..`` that would leave ``root``."""
    rel = PurePosixPath(str(relative).replace("\\", "/"))
    if rel.is_absolute() or any(part == ".." for part in rel.parts) or str(rel) in ("", "."):
        raise DataError(f"output path {str(relative)!r} would leave the output folder")
    return Path(root, *rel.parts)


def check_src_dst(src: Path, dst: Path) -> None:
    """DST may not be SRC, inside SRC, or contain SRC (inputs are never touched)."""
    s, d = Path(src).resolve(), Path(dst).resolve()
    if d == s or s in d.parents:
        raise UsageError(f"output {dst} is {'the input' if d == s else 'inside the input'} {src}")
    if d in s.parents:
        raise UsageError(f"output {dst} contains the input {src}")


@contextlib.contextmanager
def staged_dir(dst: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield an empty staging folder beside ``dst``; on success it becomes ``dst``.

    On any error the staging folder is removed and ``dst`` is left as it was. An existing
    non-empty ``dst`` needs ``overwrite``; it is then replaced whole.
    """
    dst = Path(dst)
    if dst.exists() and not dst.is_dir():
        raise UsageError(f"output {dst} exists and is not a folder")
    if dst.is_dir() and any(dst.iterdir()) and not overwrite:
        raise UsageError(f"output folder {dst} is not empty (use --overwrite to replace it)")
    dst.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=dst.parent, prefix=f".{dst.name}.partial-"))
    os.chmod(stage, 0o777 & ~_umask())  # mkdtemp makes it private; the output should not be
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    old = None
    if dst.exists():
        old = Path(tempfile.mkdtemp(dir=dst.parent, prefix=f".{dst.name}.old-"))
        os.rmdir(old)
        os.replace(dst, old)
    os.replace(stage, dst)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
