"""Numbers as annotation files write them: plain decimals, never an exponent."""

from __future__ import annotations

import numpy as np


def plain_decimals(values, places: int = 10, point: bool = False) -> np.ndarray:
    """Each value rounded to ``places`` decimals, trailing zeros trimmed, no exponent, ``-0``
    written as ``0``. With ``point`` whole numbers keep a ``.0`` (``157.0``, as the XML tools
    write them); without, they have no decimal point (``177``, as Cornell and Jacquard do).
    Returns a string array of the input's shape."""
    v = np.round(np.asarray(values, dtype=np.float64), places)
    v = np.where(v == 0, 0.0, v)  # -0.0 → 0.0
    s = np.char.rstrip(np.char.mod(f"%.{places}f", v), "0")
    whole = np.char.endswith(s, ".")
    return np.where(whole, np.char.add(s, "0") if point else np.char.rstrip(s, "."), s)
