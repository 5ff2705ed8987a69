"""Numbers as annotation files write them: plain decimals, never an exponent."""

from __future__ import annotations

import re

import numpy as np

_TRAILING_ZEROS = re.compile("0+(?=\x00)")


def plain_decimal_strings(values, places: int = 10, point: bool = False) -> list[str]:
    """Each value (flattened) rounded to ``places`` decimals, trailing zeros trimmed, no
    exponent, ``-0`` written as ``0``. With ``point`` whole numbers keep a ``.0`` (``157.0``,
    as the XML tools write them); without, they have no decimal point (``177``, as Cornell and
    Jacquard do). All values are formatted as one string (one ``%``, one trim), which is what
    makes a whole dataset's numbers cheap to format at once."""
    v = np.round(np.asarray(values, dtype=np.float64), places).ravel()
    v = np.where(v == 0, 0.0, v)  # -0.0 → 0.0
    text = _TRAILING_ZEROS.sub("", (f"%.{places}f\x00" * v.size) % tuple(v.tolist()))
    return text.replace(".\x00", ".0\x00" if point else "\x00").split("\x00")[:-1]


def plain_decimals(values, places: int = 10, point: bool = False) -> np.ndarray:
    """:func:`plain_decimal_strings` as a string array of the input's shape."""
    shape = np.shape(values)
    return np.array(plain_decimal_strings(values, places, point), dtype=str).reshape(shape)
