"""The Format protocol: every registered module implements it, its capabilities say what a
write-then-read keeps, and a new format is one module plus one registry line."""

from __future__ import annotations

import inspect
import sys
import textwrap
from pathlib import Path

import cv2
import numpy as np
import pytest

from graspdata import converters
from graspdata.converters import (
    cornell,
    cvat,
    dota,
    graspnet,
    jacquard,
    labelimg2,
    rolabelimg,
    yolo_obb,
)
from graspdata.converters import csv as gcsv
from graspdata.converters.base import WriteOptions
from graspdata.converters.protocol import Format
from graspdata.dataset import Dataset, Sample
from graspdata.schema import GraspSet

# Checked by a type checker: each module, as a module, is a Format.
_STATIC: tuple[Format, ...] = (
    cornell,
    cvat,
    graspnet,
    gcsv,
    jacquard,
    labelimg2,
    rolabelimg,
    yolo_obb,
    dota,
)

CAPABILITIES = [n for n, t in Format.__annotations__.items() if n.startswith("HOLDS_")]


@pytest.mark.parametrize("name", list(converters.FORMATS))
def test_every_registered_module_satisfies_the_protocol(name):
    mod = converters.get(name)
    assert isinstance(mod, Format)
    assert mod.NAME == name
    assert all(isinstance(getattr(mod, c), bool) for c in CAPABILITIES)
    assert mod.ANGLE_UNIT in ("rad", "deg", None)
    assert isinstance(mod.DATA, tuple) and all(isinstance(k, str) for k in mod.DATA)
    for fn in ("find", "sniff", "read_file", "write"):
        want = list(inspect.signature(getattr(Format, fn)).parameters)[1:]  # without self
        got = inspect.signature(getattr(mod, fn)).parameters
        assert list(got)[: len(want)] == want, (name, fn)
        extra = list(got.values())[len(want) :]
        assert all(p.default is not p.empty for p in extra), (name, fn)


def test_a_module_missing_a_member_is_not_a_format():
    class Half:
        NAME = "half"

        def find(self, root):
            return []

    assert not isinstance(Half(), Format)


def _dataset(tmp_path: Path) -> Dataset:
    """Two samples: one with a positive rectangle, a named one, a scored one, a negative and a
    non-rectangular quad; one with no grasps. Images, depth and mask beside them."""
    files = {}
    for what, arr, ext in (
        ("rgb", np.full((40, 60, 3), 90, np.uint8), ".png"),
        ("depth", np.full((40, 60), 0.5, np.float32), ".tiff"),
        ("mask", np.full((40, 60), 1, np.uint8), ".png"),
    ):
        files[what] = tmp_path / f"{what}{ext}"
        cv2.imwrite(str(files[what]), arr)
    rect = GraspSet.from_params([20, 30, 40, 25], [20] * 4, [10] * 4, [4] * 4, [0.0] * 4)
    quad = np.array([[[10, 10], [20, 10], [21, 15], [10, 14]]], float)
    corners = np.concatenate([rect.corners, quad])
    g = GraspSet.from_corners(
        corners,
        label=[True, True, True, False, True],
        name=["", "cup", "", "", ""],
        score=[np.nan, np.nan, 0.7, np.nan, np.nan],
    )
    common = dict(image=files["rgb"], depth=files["depth"], mask=files["mask"], size=(60, 40))
    return Dataset(samples=[Sample("s1", g, **common), Sample("s2", GraspSet.empty(), **common)])


@pytest.mark.parametrize("name", list(converters.FORMATS))
def test_capabilities_say_what_a_round_trip_keeps(tmp_path, name):
    mod = converters.get(name)
    out = tmp_path / "out"
    converters.write(_dataset(tmp_path), out, name, WriteOptions(images="copy"))
    back = {s.id: s for s in converters.read(out, name)}
    g = back["s1"].grasps
    assert bool((~g.label).any()) == mod.HOLDS_NEGATIVES
    assert bool((g.name == "cup").any()) == mod.HOLDS_NAMES
    assert bool(np.isclose(g.score, 0.7).any()) == mod.HOLDS_SCORES
    kept_quad = np.abs(g.corners - [[10, 10], [20, 10], [21, 15], [10, 14]]).max(axis=(1, 2))
    assert bool((kept_quad < 1e-6).any()) == mod.HOLDS_QUADS
    assert (back["s1"].depth is not None) == mod.HOLDS_DEPTH
    assert (back["s1"].mask is not None) == mod.HOLDS_MASKS
    assert ("s2" in back) == mod.HOLDS_EMPTY


TINY = '''
"""A made-up format for the test: ``*.tiny``, one grasp a line ``x y w h theta``."""
from pathlib import Path

import numpy as np

from graspdata.converters.base import WriteReport, walk_files
from graspdata.dataset import Sample
from graspdata.schema import GraspSet

NAME = "tiny"
HOLDS_NEGATIVES = HOLDS_NAMES = HOLDS_SCORES = HOLDS_QUADS = False
HOLDS_DEPTH = HOLDS_MASKS = False
HOLDS_EMPTY = True
ANGLE_UNIT = "rad"
DATA = ()


def find(root):
    return walk_files(Path(root), "*.tiny")


def sniff(path):
    return Path(path).read_text().startswith("tiny")


def read_file(path, root=None, opts=None):
    v = np.loadtxt(path, skiprows=1, ndmin=2).reshape(-1, 5)
    return [Sample(Path(path).stem, GraspSet.from_params(*v.T), annotation=path)], []


def write(ds, out, opts=None):
    rep = WriteReport()
    for s in ds.samples:
        rows = "".join("%r %r %r %r %r\\n" % tuple(p) for p in s.grasps.params)
        (Path(out) / f"{s.id}.tiny").write_text("tiny\\n" + rows)
        rep.files += 1
    return rep
'''


def test_a_new_format_is_one_module_and_one_registry_line(tmp_path, monkeypatch):
    (tmp_path / "tinyfmt.py").write_text(textwrap.dedent(TINY))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(converters.FORMATS, "tiny", "tinyfmt")
    try:
        assert isinstance(converters.get("tiny"), Format)
        src = tmp_path / "data"
        src.mkdir()
        (src / "a.tiny").write_text("tiny\n10 20 8 4 0.5\n")
        assert converters.detect(src) == "tiny"
        ds = converters.read(src)
        out = tmp_path / "out"
        out.mkdir()
        converters.write(ds, out, "cornell", WriteOptions(images="none"))
        back = converters.read(out, "cornell")
        np.testing.assert_allclose(back.samples[0].grasps.params, [[10, 20, 8, 4, 0.5]])
    finally:
        sys.modules.pop("tinyfmt", None)
