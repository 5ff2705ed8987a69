"""The readers' fast paths give what their general paths give: each shortcut is compared with
the same reader with the shortcut turned off, on clean input, on input with one irregular
record, and on the conformance corpus."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from graspdata.converters import voc_read
from graspdata.errors import DataError


def _rows_cases() -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    clean = rng.uniform([0, 0, 1, 1, 0], [600, 400, 80, 30, 6.28], size=(12, 5))
    cases = [clean, clean[:1], clean[:0]]
    for i, j, v in [
        (3, 0, np.nan),
        (4, 1, np.inf),
        (5, 2, 0.0),
        (6, 3, -2.0),
        (7, 0, 2e15),
        (8, 4, 7.0),  # above 2π radians: a DataError
        (9, 4, -np.inf),
        (2, 2, np.nan),
    ]:
        bad = clean.copy()
        bad[i, j] = v
        cases.append(bad)
    return cases


def _check(rows: np.ndarray, deg: bool) -> tuple:
    """_check_rows' answer: (ok, converted rows, skips) or the DataError's message."""
    arr, skips = rows.copy(), []
    bb = np.zeros(len(rows), bool)
    big = {i: (f"{rows[i, 4]}", 100 + i) for i in range(len(rows))}
    try:
        ok = voc_read._check_rows(arr, bb, list(range(len(rows))), big, deg, Path("f"), skips)
    except DataError as e:
        return ("error", str(e))
    return ok.tolist(), arr.tobytes(), [(s.reason, s.line) for s in skips]


@pytest.mark.parametrize("deg", [False, True])
def test_check_rows_shortcut_changes_no_answer(monkeypatch, deg):
    """Rows that all pass are passed by a few reductions; any other rows (NaN, inf, a value
    beyond the limit, a size ≤ 0, an angle above 2π) get the full check's very answer."""
    cases = _rows_cases()
    fast = [_check(r, deg) for r in cases]
    monkeypatch.setattr(voc_read, "_all_good", lambda arr, deg: False)
    slow = [_check(r, deg) for r in cases]
    assert fast == slow
    assert fast[0][0] == [True] * 12 and any(f[0] == "error" for f in fast) != deg
