"""NumPy ``.npy`` and ``.npz`` files read without trusting them: the one place graspdata reads
arrays from disk. A header's shape × dtype is checked against the bytes the file (or the
``.npz`` member) really holds and against :data:`graspdata.limits.MAX_ARRAY_BYTES` before
anything is allocated; object arrays are refused, nothing is ever unpickled."""

from __future__ import annotations

import math
import os
import zipfile
import zlib
from pathlib import Path
from typing import IO

import numpy as np

from . import limits
from .errors import DataError


def read_header(f: IO[bytes], path: Path | str) -> tuple[tuple[int, ...], bool, np.dtype]:
    """(shape, fortran order, dtype) of the ``.npy`` stream ``f``, left at its first data
    byte; DataError for a stream that is not a ``.npy`` array."""
    try:
        version = np.lib.format.read_magic(f)
        read = np.lib.format.read_array_header_1_0
        if version != (1, 0):
            read = np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read(f)
    except OSError as e:
        raise DataError(f"cannot read the file: {e.strerror or e}", path) from None
    except (ValueError, EOFError, SyntaxError, TypeError) as e:
        why = (str(e).splitlines() or [type(e).__name__])[0][:200]
        raise DataError(f"not a NumPy .npy array ({why})", path) from None
    return tuple(shape), bool(fortran), dtype


def header(path: Path) -> tuple[tuple[int, ...], np.dtype]:
    """(shape, dtype) from a ``.npy`` file's header, without reading the data."""
    try:
        with open(path, "rb") as f:
            shape, _, dtype = read_header(f, path)
    except OSError as e:
        raise DataError(f"cannot read the file: {e.strerror or e}", path) from None
    return shape, dtype


def _read_data(f: IO[bytes], held: int, path: Path | str, what: str, budget: int) -> np.ndarray:
    """The array whose header starts ``f``; ``held``: the bytes the file really holds after
    the header (at most), ``budget``: the bytes this array may still take."""
    shape, fortran, dtype = read_header(f, path)
    if dtype.hasobject:
        raise DataError(f"{what}pickled array (an object dtype): refused, never unpickled", path)
    if any(d < 0 for d in shape):
        raise DataError(f"{what}its header declares a negative dimension: shape {shape}", path)
    nbytes = math.prod(shape) * dtype.itemsize  # Python ints: no overflow
    start = f.tell()
    if nbytes > held - start:
        raise DataError(
            f"{what}cut short or lying about its size: its header declares shape {shape} of "
            f"{dtype} ({nbytes} bytes), the file holds {max(held - start, 0)}",
            path,
        )
    if nbytes > budget:
        raise DataError(
            f"{what}array of {nbytes} bytes is too large (at most {limits.MAX_ARRAY_BYTES} bytes "
            "per file)",
            path,
        )
    buf = bytearray(nbytes)
    got = f.readinto(buf) if nbytes else 0  # type: ignore[attr-defined]
    if got != nbytes:
        raise DataError(f"{what}cut short: {got} of {nbytes} data bytes", path)
    arr = np.frombuffer(buf, dtype=dtype)
    try:  # a zero dimension beside a huge one holds no bytes, yet no array has that shape
        return arr.reshape(shape[::-1]).T if fortran else arr.reshape(shape)
    except ValueError as e:
        raise DataError(f"{what}no array can have the declared shape {shape} ({e})", path) from None


def load_npy(path: Path) -> np.ndarray:
    """The array of a ``.npy`` file (see the module docstring); DataError naming the file."""
    try:
        with open(path, "rb") as f:
            return _read_data(f, os.fstat(f.fileno()).st_size, path, "", limits.MAX_ARRAY_BYTES)
    except OSError as e:
        raise DataError(f"cannot read the file: {e.strerror or e}", path) from None


def load_npz(path: Path) -> dict[str, np.ndarray]:
    """name → array of a ``.npz`` file (``np.savez``'s member ``a.npy`` is ``a``), every
    member checked against its real size and all together against ``MAX_ARRAY_BYTES``;
    DataError naming the file (and member) for a damaged, truncated or lying one."""
    out: dict[str, np.ndarray] = {}
    budget = limits.MAX_ARRAY_BYTES
    try:
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                if info.is_dir():
                    continue
                key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                what = f"member {key!r}: "
                if key in out:
                    raise DataError(f"{what}appears twice", path)
                with z.open(info) as f:
                    out[key] = arr = _read_data(f, info.file_size, path, what, budget)
                budget -= arr.nbytes
    except DataError:
        raise
    except OSError as e:
        raise DataError(f"cannot read the file: {e.strerror or e}", path) from None
    except (zipfile.BadZipFile, EOFError, ValueError, RuntimeError, zlib.error) as e:
        why = (str(e).splitlines() or [type(e).__name__])[0][:200]
        raise DataError(f"not a readable .npz file ({why})", path) from None
    return out
