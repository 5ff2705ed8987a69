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


def _same_grasps(a, b) -> None:
    """Every column and data column of ``a`` equals ``b``'s: values, dtype and shape."""
    from graspdata.schema import _FIELDS

    for f in _FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and x.shape == y.shape, f
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f
    assert list(a.data) == list(b.data)
    for k in a.data:
        assert a.data[k].dtype == b.data[k].dtype and np.array_equal(a.data[k], b.data[k]), k


def test_grasps_pickle_packed_and_plain():
    """A GraspSet comes back from pickle with every column as it was: float64 columns packed
    into one array, other dtypes (float32 set up by hand) as the dataclass; an empty set;
    data columns of any kind; the copy can be indexed and concatenated like the original."""
    import copy
    import pickle

    from graspdata.schema import GraspSet

    rng = np.random.default_rng(3)
    c = rng.uniform(0, 100, size=(5, 4, 2))
    data = {
        "difficult": np.array([0, 1, 0, 0, 1], bool),
        "line_ends": np.full((5, 4), " \n", object),
    }
    g = GraspSet.from_corners(
        c, label=[1, 0, 1, 1, 0], name=list("abcde"), score=[0.5] * 5, data=data
    )
    odd = GraspSet(
        **{f: getattr(g, f) for f in ("corners", "x", "y", "w", "h", "label", "name")},
        theta=g.theta.astype(np.float32),
        score=g.score,
        sample=g.sample,
        data=g.data,
    )
    for s in (g, GraspSet.empty(), odd, g[[2]]):
        back = pickle.loads(pickle.dumps(s, protocol=pickle.HIGHEST_PROTOCOL))
        _same_grasps(s, back)
        _same_grasps(s[::2], back[::2])
        _same_grasps(GraspSet.concat([s, s]), GraspSet.concat([back, back]))
    back = pickle.loads(pickle.dumps(g))
    back.x[0] = -1.0  # the packed columns are separate: one changed, no other moves
    assert back.y[0] == g.y[0] and back.corners[0, 0, 0] == g.corners[0, 0, 0]
    shallow, deep = copy.copy(g), copy.deepcopy(g)
    assert all(getattr(shallow, f) is getattr(g, f) for f in ("corners", "x", "name", "data"))
    _same_grasps(g, deep)
    assert not np.shares_memory(deep.x, g.x)


def _read_all(fmt: str, root: Path, opts) -> list:
    """Every sample and skip of the ``fmt`` files under ``root``, file by file, as plain
    values: (id, image, size, meta, grasp columns, data columns) and (file, reason, line)."""
    from graspdata import converters

    mod = converters.get(fmt)
    out = []
    for f in mod.find(root):
        samples, skips = mod.read_file(f, root, opts)
        for s in samples:
            g = s.grasps
            cols = [getattr(g, c).tolist() for c in ("corners", "x", "y", "w", "h", "theta")]
            cols += [g.label.tolist(), g.name.tolist()]
            data = {k: v.tolist() for k, v in g.data.items()}
            out.append((s.id, s.image, s.depth, s.size, repr(s.meta), cols, data))
        out += [(k.file, k.reason, k.line, k.count) for k in skips]
    return out


def _plain_and_fast(fmt: str, root: Path, monkeypatch) -> tuple[list, list]:
    """The reading of ``root`` with every shortcut (a folder listing, the row check's
    reductions) and with none."""
    from graspdata.converters.base import ReadOptions
    from graspdata.converters.images import Listing

    fast = _read_all(fmt, root, ReadOptions(listing=Listing()))
    with monkeypatch.context() as m:
        m.setattr(voc_read, "_all_good", lambda arr, deg: False)
        plain = _read_all(fmt, root, ReadOptions())
    return plain, fast


@pytest.mark.parametrize("fmt", ["labelimg2", "rolabelimg", "cornell"])
def test_corpus_reads_the_same_with_and_without_shortcuts(corpus, monkeypatch, fmt):
    """The conformance corpus: every sample, grasp, data column, image and skip is the same
    whether the shortcuts are taken or not."""
    plain, fast = _plain_and_fast(fmt, corpus / fmt, monkeypatch)
    assert plain and plain == fast


def test_irregular_files_read_the_same_with_and_without_shortcuts(tmp_path, monkeypatch):
    """Regular files, a file with one irregular object (NaN, zero size, missing value), an
    image beside some XML under its <filename>, under its stem, in JPEGImages/, and <path>."""
    import cv2

    ann = tmp_path / "Annotations"
    ann.mkdir()
    obj = (
        "<object><name>{n}</name><difficult>{d}</difficult><robndbox><cx>{cx}</cx><cy>50</cy>"
        "<w>{w}</w><h>10</h><angle>0.5</angle></robndbox></object>"
    )
    variants = {
        "clean": [dict(n="a", d=0, cx=40, w=20), dict(n="b", d=1, cx=60, w=30)],
        "nan": [dict(n="a", d=0, cx="nan", w=20), dict(n="b", d=0, cx=60, w=30)],
        "zero": [dict(n="a", d=0, cx=40, w=0), dict(n="", d="x", cx=60, w=30)],
        "text": [dict(n="a", d=0, cx="4O", w=20), dict(n="b", d=2, cx=60, w=30)],
    }
    for i, (stem, objs) in enumerate(variants.items()):
        body = "".join(obj.format(**o) for o in objs)
        name = f"<filename>{stem}.png</filename>" if i % 2 else ""
        (ann / f"{stem}.xml").write_text(
            f"<annotation>{name}<path>p{stem}.jpg</path>{body}</annotation>"
        )
    img = np.zeros((4, 4, 3), np.uint8)
    cv2.imwrite(str(ann / "nan.png"), img)
    (tmp_path / "JPEGImages").mkdir()
    cv2.imwrite(str(tmp_path / "JPEGImages" / "zero.PNG"), img)
    cv2.imwrite(str(ann / "ptext.jpg"), img)
    plain, fast = _plain_and_fast("labelimg2", ann, monkeypatch)
    assert plain == fast
    assert sum(isinstance(r[1], Path) for r in plain if len(r) == 7) == 3  # three images found
    assert sum(len(r) == 4 for r in plain) == 3  # NaN, zero size, not a number: three skips
