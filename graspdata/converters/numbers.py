"""Numbers as annotation files write them: plain decimals, never an exponent."""

from __future__ import annotations

import re

import numpy as np

_TRAILING_ZEROS = re.compile("0+(?=\x00)")
_NEGATIVE_ZERO = re.compile(r"(?<=\x00)-(?=0\.\x00)")


def plain_decimal_strings(values, places: int = 10, point: bool = False) -> list[str]:
    """Each value (flattened) correctly rounded to ``places`` decimals, trailing zeros
    trimmed, no exponent, ``-0`` written as ``0``. With ``point`` whole numbers keep a ``.0``
    (``157.0``, as the XML tools write them); without, they have no decimal point (``177``, as
    Cornell and Jacquard do). All values are formatted as one string (one ``%``, one trim),
    which is what makes a whole dataset's numbers cheap to format at once."""
    v = np.asarray(values, dtype=np.float64).ravel().tolist()
    fmt = f"%.{places}f\x00" if places else "%.0f.\x00"  # every value has a point to trim to
    text = _TRAILING_ZEROS.sub("", "\x00" + (fmt * len(v)) % tuple(v))
    text = _NEGATIVE_ZERO.sub("", text).replace(".\x00", ".0\x00" if point else "\x00")
    return text.split("\x00")[1:-1]


def plain_decimals(values, places: int = 10, point: bool = False) -> np.ndarray:
    """:func:`plain_decimal_strings` as a string array of the input's shape."""
    shape = np.shape(values)
    return np.array(plain_decimal_strings(values, places, point), dtype=str).reshape(shape)
