"""Plain-text formats of one quadrilateral a line (YOLO-OBB, DOTA): a file's non-blank lines
with their numbers, the number syntax, the checks a quad passes before it is kept, and how
the values are written.

A number is a plain decimal (``12``, ``-0.5``, ``3.``, ``.25``, ``1e-3``); Python's
``float`` alone would also take ``1_000``, ``nan`` and ``inf``, which no tool of these formats
writes.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..geometry import params_from_corners, shoelace_area
from .base import TOO_LARGE, finite_values, read_lines
from .numbers import plain_decimals

NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
TINY = 1e-9  # px: an edge or area below this is zero


def numbered_lines(path: Path) -> Iterator[tuple[int, str]]:
    """(1-based line number, stripped text) of every non-blank line, streamed."""
    n = 0
    for batch in read_lines(path):
        for line in batch:
            n += 1
            body = line.strip()
            if body:
                yield n, body


def numbers(tokens: list[str]) -> list[float] | None:
    """The tokens as floats, or None when one is not a :data:`NUMBER`."""
    if not all(NUMBER.fullmatch(t) for t in tokens):
        return None
    return [float(t) for t in tokens]


def first_non_number(tokens: list[str]) -> str:
    """The first token that is not a number, shortened, for a message."""
    bad = next(t for t in tokens if not NUMBER.fullmatch(t))
    return repr(bad[:20])


def quad_problems(corners: np.ndarray) -> np.ndarray:
    """(N,) reason a quad of (N, 4, 2) pixel corners cannot be kept, "" where it can: a value
    beyond :data:`base.MAX_VALUE`, or a zero first edge, second edge or area."""
    c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    why = np.full(len(c), "", dtype=object)
    big = ~np.asarray(finite_values(c).all(axis=(1, 2)), dtype=bool)
    why[big] = TOO_LARGE
    ok = ~big
    with np.errstate(over="ignore", invalid="ignore"):
        _, _, w, h, _ = params_from_corners(np.where(ok[:, None, None], c, 0.0))
        area = np.abs(shoelace_area(np.where(ok[:, None, None], c, 0.0)))
    flat = ok & ((w < TINY) | (h < TINY) | (area < TINY))
    why[flat] = "degenerate quadrilateral (zero width, height or area)"
    return why


def shortest(values: np.ndarray) -> np.ndarray:
    """Each value in the fewest digits that read back as the same float, never an exponent,
    ``-0`` as ``0``: a written fraction scales back to the very pixel it came from."""
    v = np.asarray(values, dtype=np.float64) + 0.0  # + 0.0 turns -0.0 into 0.0
    out = [np.format_float_positional(x, unique=True, trim="-") for x in v.ravel().tolist()]
    return np.array(out, dtype=object).reshape(v.shape)


def format_rows(values: np.ndarray, places: int | None = None) -> list[str]:
    """Each row of (N, K) values as K numbers joined by single spaces: plain decimals of
    ``places`` decimals (see :func:`.numbers.plain_decimals`), or :func:`shortest`."""
    if not len(values):
        return []
    text = shortest(values) if places is None else plain_decimals(values, places)
    return [" ".join(r) for r in text.tolist()]
