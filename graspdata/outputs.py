"""Writing outputs safely: atomic files, a staged output folder, paths that stay inside it."""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import tempfile
from collections.abc import Iterator
from pathlib import Path, PurePosixPath

from .errors import DataError, UsageError

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    check_parents(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; outputs should not be
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(e, OSError) and e.filename is None:  # write() errors name no file
            raise OSError(e.errno, e.strerror, str(path)) from e
        raise


_NEW_FILE = (
    os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
)


def write_new(path: Path | str, data: bytes, folders: set[str] | None = None) -> None:
    """Write ``data`` to ``path`` plainly, for the many files of a folder that
    :func:`staged_dir` stages: its rename makes the whole output atomic, so a temporary file,
    mode change and rename per file would only cost time. ``folders``: parent folders already
    made (the caller's set, updated), so that each is made once. An OSError names the file."""
    parent = os.path.dirname(path)
    if folders is None or parent not in folders:
        os.makedirs(parent, exist_ok=True)
        if folders is not None:
            folders.add(parent)
    try:  # os.open, not open(): no buffered file object for one write (measured: 1 vs 8 µs)
        fd = os.open(path, _NEW_FILE, 0o666)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
        finally:
            os.close(fd)
    except OSError as e:
        if e.filename is None:  # write() errors name no file
            raise OSError(e.errno, e.strerror, str(path)) from e
        raise


def atomic_write_text(path: Path, text: str, newline: str = "\n") -> None:
    """Text with ``\\n`` line ends replaced by ``newline``; UTF-8, no BOM."""
    if newline != "\n":
        text = text.replace("\n", newline)
    atomic_write_bytes(path, text.encode("utf-8"))


# A relative path of plain parts (ASCII letters, digits, "_", ".", "-"; each part starting
# with a letter, digit or "_", so never "." or ".."): its own output key, nothing to check.
_PLAIN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*(?:/[A-Za-z0-9_][A-Za-z0-9_.-]*)*")


def is_plain(relative: str) -> bool:
    """Whether ``relative`` needs no check to stay inside the output folder (see
    :func:`output_key`): the fast path of the writers' many file names."""
    return _PLAIN.fullmatch(relative) is not None


def output_key(relative: str | os.PathLike) -> str:
    """The relative path ``relative`` names once written (``\\`` as ``/``, ``a//b`` and
    ``./a`` collapsed); DataError for an absolute path or any ``..`` that would leave the
    output folder. Two names with one key are one file."""
    if isinstance(relative, str) and is_plain(relative):
        return relative
    rel = PurePosixPath(str(relative).replace("\\", "/"))
    if rel.is_absolute() or any(part == ".." for part in rel.parts) or str(rel) in ("", "."):
        raise DataError(f"output path {str(relative)!r} would leave the output folder")
    if "\0" in str(rel):
        raise DataError(f"output path {str(relative)!r} contains a NUL character")
    return str(rel)


def safe_join(root: Path, relative: str | os.PathLike) -> Path:
    """``root / relative``, refusing absolute paths and any ``..`` that would leave ``root``."""
    if isinstance(relative, str) and is_plain(relative):
        return Path(root, relative)
    return Path(root, *PurePosixPath(output_key(relative)).parts)


def check_not_input(out: Path | str, *inputs: Path | str | None, folder: bool = False) -> None:
    """The one rule for every output path of every command: UsageError (naming both) when
    ``out`` is one of ``inputs`` (also through a link), lies inside an input folder, or, for
    a ``folder`` output (replaced whole), contains an input. None inputs are ignored."""
    o = Path(out).resolve()
    for given in inputs:
        if given is None or str(given) in ("-", "<stdin>"):
            continue
        i = Path(given).resolve()
        if o == i or (o.exists() and i.exists() and os.path.samefile(o, i)):
            raise UsageError(f"output {out} is the input {given}")
        if i in o.parents:
            raise UsageError(f"output {out} is inside the input {given}")
        if folder and o in i.parents:
            raise UsageError(f"output {out} contains the input {given}")


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    """SIGINT / SIGTERM wait until the block ends (a clean-up is not cut short)."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _check_output_path(dst: Path) -> None:
    """Refuse, before anything is read or written, an output path that cannot work."""
    if "\0" in str(dst):
        raise UsageError(f"output {str(dst)!r} contains a NUL character")
    if dst.is_symlink() and not dst.exists():
        raise UsageError(f"output {dst} is a dangling symbolic link")
    if dst.exists() and not dst.is_dir():
        raise UsageError(f"output {dst} exists and is not a folder")
    check_parents(dst)


def check_parents(path: Path) -> None:
    """UsageError when the nearest existing folder above ``path`` is a file (so its folders
    cannot be made)."""
    for up in Path(path).absolute().parents:
        if up.exists():
            if not up.is_dir():
                raise UsageError(f"output {path} is under {up}, which is a file")
            break


@contextlib.contextmanager
def output_lock(dst: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``dst`` (``flock`` on ``.<name>.lock`` beside it) for the
    block, so that two runs never write one output; the second gets a DataError at once.
    The lock file is removed when the block ends."""
    if fcntl is None:  # Windows: no lock
        yield
        return
    lock = dst.parent / f".{dst.name}.lock"
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise DataError(f"another graspdata run is writing {dst} (lock {lock})") from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed the file between our open and flock: take a new one
    try:
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)
        os.close(fd)


_TEMP_NAME = re.compile(r"\.(.+)\.[^./]+\.tmp")  # atomic_write_bytes's temporary file


def final_name(name: object, stage: Path, dst: Path) -> object:
    """``name`` (an OSError's file name) as it would be in ``dst`` once the staging folder
    ``stage`` is renamed to it, so that a message names the output, not a staging path
    (a temporary file by its final name); any other name unchanged."""
    try:
        rel = Path(os.path.abspath(os.fsdecode(name))).relative_to(os.path.abspath(stage))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return name
    if rel.name and (m := _TEMP_NAME.fullmatch(rel.name)):
        rel = rel.with_name(m.group(1))
    return str(Path(dst, rel))


@contextlib.contextmanager
def staged_dir(dst: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield an empty staging folder beside ``dst``; on success it becomes ``dst``.

    On any error, SIGINT or SIGTERM the staging folder is removed and ``dst`` is left as it
    was. An existing non-empty ``dst`` needs ``overwrite``; it is then replaced whole. The run
    holds :func:`output_lock` on ``dst`` throughout.
    """
    dst = Path(dst)
    _check_output_path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    with output_lock(dst):
        if dst.is_dir() and any(dst.iterdir()) and not overwrite:
            raise UsageError(
                f"output folder {dst} is not empty (use `overwrite=True` to replace it)"
            )
        stage = Path(tempfile.mkdtemp(dir=dst.parent, prefix=f".{dst.name}.partial-"))
        os.chmod(stage, 0o777 & ~_umask())  # mkdtemp makes it private; the output should not be
        try:
            yield stage
        except BaseException as e:
            with _signals_blocked():
                shutil.rmtree(stage, ignore_errors=True)
            if isinstance(e, OSError) and final_name(e.filename, stage, dst) != e.filename:
                raise OSError(e.errno, e.strerror, final_name(e.filename, stage, dst)) from e
            raise
        with _signals_blocked():
            old = None
            if dst.exists():
                old = Path(tempfile.mkdtemp(dir=dst.parent, prefix=f".{dst.name}.old-"))
                os.rmdir(old)
                os.replace(dst, old)
            os.replace(stage, dst)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
