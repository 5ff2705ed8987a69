"""graspdata's CSV format: exact write→read identity, detection, invalid rows, images."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from graspdata.converters import csv as gcsv
from graspdata.converters.base import ReadOptions, WriteOptions
from graspdata.dataset import CORNER_COLUMNS, GRASP_COLUMNS, Dataset, Sample
from graspdata.errors import DataError
from graspdata.schema import GraspSet

OPTS = ReadOptions()
HEADER = ",".join([*GRASP_COLUMNS, *CORNER_COLUMNS])


def read(path: Path) -> Dataset:
    samples, skips = gcsv.read_file(path, path.parent, OPTS)
    return Dataset(samples=samples, skips=skips)


def assert_same(a: Dataset, b: Dataset, images: list | None = None) -> None:
    assert [s.id for s in a.samples] == [s.id for s in b.samples]
    for i, (sa, sb) in enumerate(zip(a.samples, b.samples, strict=True)):
        ga, gb = sa.grasps, sb.grasps
        for f in ("corners", "x", "y", "w", "h", "theta", "score"):
            np.testing.assert_array_equal(getattr(gb, f), getattr(ga, f), err_msg=f)
        assert gb.label.tolist() == ga.label.tolist()
        assert gb.name.tolist() == ga.name.tolist()
        want = images[i] if images is not None else sa.image
        assert sb.image == want


# -- identity -----------------------------------------------------------------------------------
text = st.text(
    st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12
)
coord = st.floats(-1e5, 1e5, allow_nan=False)
size = st.floats(0.01, 1e3)
score = st.one_of(st.just(math.nan), st.floats(-1e9, 1e9, allow_nan=False))


@st.composite
def grasp_sets(draw) -> GraspSet:
    n = draw(st.integers(0, 6))
    if n == 0:
        return GraspSet.empty()
    label = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    name = draw(st.lists(text, min_size=n, max_size=n))
    sc = draw(st.lists(score, min_size=n, max_size=n))
    if draw(st.booleans()):
        cols = [draw(st.lists(s, min_size=n, max_size=n)) for s in (coord, coord, size, size)]
        phi = draw(st.lists(st.floats(-10, 10), min_size=n, max_size=n))
        return GraspSet.from_params(*cols, phi, label=label, name=name, score=sc)
    # Hand-clicked quads: any four points whose first two edges are not degenerate.
    quads = np.array(
        draw(st.lists(st.lists(coord, min_size=8, max_size=8), min_size=n, max_size=n))
    ).reshape(n, 4, 2)
    g = GraspSet.from_corners(quads, label=label, name=name, score=sc)
    assume((g.w > 1e-3).all() and (g.h > 1e-3).all())
    return g


@st.composite
def datasets(draw) -> Dataset:
    ids = draw(st.lists(text.filter(bool), min_size=0, max_size=4, unique=True))
    samples = []
    for sid in ids:
        image = draw(st.one_of(st.none(), st.just(Path("/data/imgs") / f"{len(samples)}.png")))
        samples.append(Sample(id=sid, grasps=draw(grasp_sets()), image=image))
    return Dataset(samples=samples)


@pytest.mark.slow
@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(ds=datasets())
def test_property_write_read_identity(tmp_path_factory, ds):
    out = tmp_path_factory.mktemp("csv")
    rep = gcsv.write(ds, out, WriteOptions(images="none"))
    assert rep.skips == [] and rep.files == 1 and rep.grasps == ds.n_grasps
    back = read(out / "grasps.csv")
    assert back.skips == []
    assert_same(ds, back)


def test_rows_and_empty_sample_row(tmp_path):
    g = GraspSet.from_params(
        [1, 2],
        [3, 4],
        [5, 6],
        [7, 8],
        [0.5, 1.0],
        label=[True, False],
        name=["a,b", 'say "hi"'],
        score=[0.25, math.nan],
    )
    ds = Dataset(samples=[Sample(id="s1", grasps=g), Sample(id="empty", grasps=GraspSet.empty())])
    gcsv.write(ds, tmp_path, WriteOptions(images="none"))
    lines = (tmp_path / "grasps.csv").read_text().split("\n")
    assert lines[0] == HEADER
    assert lines[1].startswith('s1,,1.0,3.0,5.0,7.0,0.5,positive,"a,b",0.25,')
    assert lines[2].startswith('s1,,2.0,4.0,6.0,8.0,1.0,negative,"say ""hi""",,')
    assert lines[3] == "empty," + "," * 16  # sample, then 17 empty cells
    assert lines[4] == ""
    back = read(tmp_path / "grasps.csv")
    assert [s.id for s in back.samples] == ["s1", "empty"] and len(back[1].grasps) == 0


def test_floats_round_trip_bit_for_bit(tmp_path):
    # 0.1 + 0.2 = 0.30000000000000004, 1/3, and values that need all 17 significant digits.
    x = np.array([0.1 + 0.2, 1 / 3, 2.0**-30 * 3, 123456.78901234567, -5e-300])
    g = GraspSet.from_params(x, x, np.abs(x) + 1, np.abs(x) + 2, x)
    gcsv.write(Dataset(samples=[Sample(id="f", grasps=g)]), tmp_path, WriteOptions(images="none"))
    (s,) = read(tmp_path / "grasps.csv").samples
    assert s.grasps.x.tobytes() == g.x.tobytes()
    assert s.grasps.corners.tobytes() == g.corners.tobytes()


# -- reading files written by hand ------------------------------------------------------------
def test_params_only_hand_computed_corners(tmp_path):
    f = tmp_path / "mine.csv"
    f.write_text(f"sample,x,y,w,h,theta\nq,10,20,8,4,{math.pi / 2!r}\nq,0,0,2,2,0\n")
    (s,) = read(f).samples
    # θ = π/2: u = (0, 1), v = (-1, 0); p0 = c - 4u - 2v = (10 + 2, 20 - 4) = (12, 16),
    # p1 = (12, 24), p2 = (8, 24), p3 = (8, 16) (docs/conventions.md §1).
    np.testing.assert_allclose(
        s.grasps.corners[0], [[12, 16], [12, 24], [8, 24], [8, 16]], atol=1e-12
    )
    assert s.grasps.label.all() and s.image is None
    assert s.grasps.name.tolist() == ["", ""] and np.isnan(s.grasps.score).all()


def test_corners_win_over_missing_params(tmp_path):
    f = tmp_path / "c.csv"
    f.write_text(
        HEADER + "\n"
        # corners only: (0,0) (10,0) (10,4) (0,4): c = (5, 2), w = 10, h = 4, θ = 0
        "a,,,,,,,negative,,,0,0,10,0,10,4,0,4\n"
        # partial corners: the five parameters are used
        "a,,1,1,2,2,0,,,,0,0,,,,,,\n"
    )
    (s,) = read(f).samples
    g = s.grasps
    np.testing.assert_allclose(g.params[0], [5, 2, 10, 4, 0])
    assert g.label.tolist() == [False, True]
    np.testing.assert_allclose(g.params[1], [1, 1, 2, 2, 0])
    np.testing.assert_allclose(g.corners[1], [[0, 0], [2, 0], [2, 2], [0, 2]])


def test_invalid_rows_are_skipped_with_lines(tmp_path):
    good = "0,0,10,0,10,4,0,4"
    f = tmp_path / "bad.csv"
    f.write_bytes(
        (
            "\ufeff" + HEADER + "\n"  # 1 header, with a BOM
            f"a,p.png,5,2,10,4,0,positive,,,{good}\n"  # 2 good
            "a,,x5,2,10,4,0,positive,,,,,,,,,,\n"  # 3 non-numeric x
            "a,,5,2,nan,4,0,positive,,,,,,,,,,\n"  # 4 NaN w, no corners
            "\n"  # 5 blank: ignored
            "a,,5,2,0,4,0,positive,,,,,,,,,,\n"  # 6 w = 0
            f"a,,5,2,10,4,0,maybe,,,{good}\n"  # 7 unknown label
            f'a,,5,2,10,4,0,negative,"two\nlines",,{good}\n'  # 8-9 good, quoted newline
            f"a,,5,2,10,4,0,,,high,{good}\n"  # 10 non-numeric score
            f"a,,6,2,10,4,0,,,,{good}\n"  # 11 corners disagree with x
            f",,5,2,10,4,0,,,,{good}\n"  # 12 empty sample id
            "b,img.png,,,,,,,,,,,,,,,,\n"  # 13 sample b without grasps
            "a,other.png,5,2,10,4,0,,,,,,,,,,,\n"  # 14 image differs from a's first row
        ).encode()
    )
    ds = read(f)
    assert [s.id for s in ds.samples] == ["a", "b"]
    assert len(ds[0].grasps) == 2 and ds[0].grasps.name.tolist() == ["", "two\nlines"]
    assert ds[0].image == tmp_path / "p.png"  # rows without an image belong to it too
    assert len(ds[1].grasps) == 0 and ds[1].image == tmp_path / "img.png"
    got = [(k.line, k.reason.split(" ")[0]) for k in ds.skips]
    assert got == [
        (3, "non-numeric"),
        (4, "missing,"),
        (6, "non-positive"),
        (7, "unknown"),
        (10, "non-numeric"),
        (11, "corners"),
        (12, "empty"),
        (14, "image"),
    ]
    assert all(k.file == str(f) and k.count == 1 for k in ds.skips)


def test_relative_image_resolved_against_csv_folder(tmp_path, monkeypatch):
    d = tmp_path / "set"
    d.mkdir()
    (d / "grasps.csv").write_text("sample,image,x,y,w,h,theta\ns,pics/s.png,1,1,1,1,0\n")
    monkeypatch.chdir(tmp_path)
    (s,) = read(Path("set/grasps.csv")).samples
    assert s.image == Path("set/pics/s.png")


def test_empty_and_headerless_files(tmp_path):
    f = tmp_path / "e.csv"
    f.write_bytes(b"")
    with pytest.raises(DataError, match="empty") as e:
        read(f)
    assert e.value.file == str(f)
    f.write_text("sample,x,y,w,h\ns,1,2,3,4\n")
    with pytest.raises(DataError, match="theta"):
        read(f)
    f.write_text(HEADER + "\n")
    assert len(read(f)) == 0


def test_strings_that_look_like_missing_values_stay(tmp_path):
    g = GraspSet.from_params([1, 1], [1, 1], [1, 1], [1, 1], [0, 0], name=["NA", "nan"])
    ds = Dataset(samples=[Sample(id="null", grasps=g), Sample(id="0001", grasps=g)])
    gcsv.write(ds, tmp_path, WriteOptions(images="none"))
    back = read(tmp_path / "grasps.csv")
    assert [s.id for s in back.samples] == ["null", "0001"]
    assert back[0].grasps.name.tolist() == ["NA", "nan"]


# -- detection ----------------------------------------------------------------------------------
def test_mapping_csv_is_not_this_format(tmp_path):
    (tmp_path / "01").mkdir()
    m = tmp_path / "mapping.csv"
    m.write_text("id,sample,annotation,image\npcd0000,a/b,x.xml,x.png\n")  # Cornell writer's
    partial = tmp_path / "01" / "points.csv"
    partial.write_text("sample,x,y,w,h\ns,1,2,3,4\n")  # no theta
    assert not gcsv.sniff(m) and not gcsv.sniff(partial)
    assert gcsv.find(tmp_path) == []
    g = tmp_path / "01" / "grasps.csv"
    g.write_text(" sample , x,y,w,h,theta\n")  # header names are stripped
    bom = tmp_path / "b.csv"
    bom.write_bytes(b"\xef\xbb\xbfimage,theta,h,w,y,x,sample\n")  # any order, BOM
    assert gcsv.find(tmp_path) == sorted([g, bom])
    backup = tmp_path / "grasps.csv~"
    backup.write_text(HEADER + "\n")
    assert backup not in gcsv.find(tmp_path)


# -- images -------------------------------------------------------------------------------------
def test_images_copy_link_none(tmp_path):
    src = tmp_path / "src"
    (src / "deep").mkdir(parents=True)
    (src / "deep" / "a.png").write_bytes(b"\x89PNG fake bytes")
    g = GraspSet.from_params(1, 2, 3, 4, 0)
    ds = Dataset(
        samples=[
            Sample(id="x/a", grasps=g, image=src / "deep" / "a.png", depth=src / "d.tiff"),
            Sample(id="b", grasps=g),
        ]
    )
    out = tmp_path / "copy"
    rep = gcsv.write(ds, out, WriteOptions(images="copy"))
    assert rep.images == 1 and any("depth and mask" in n for n in rep.notes)
    rows = (out / "grasps.csv").read_text().splitlines()
    assert rows[1].startswith("x/a,images/x/a.png,") and rows[2].startswith("b,,")
    assert (out / "images" / "x" / "a.png").read_bytes() == b"\x89PNG fake bytes"
    assert_same(ds, read(out / "grasps.csv"), images=[out / "images/x/a.png", None])
    out = tmp_path / "link"
    gcsv.write(ds, out, WriteOptions(images="link"))
    assert (out / "images" / "x" / "a.png").is_symlink()
    out = tmp_path / "none"
    rep = gcsv.write(ds, out, WriteOptions(images="none"))
    assert rep.images == 0 and not (out / "images").exists()
    # the original paths lie outside the output folder: read only when allowed
    (back, _), _ = gcsv.read_file(out / "grasps.csv", out, ReadOptions(allow_outside_images=True))
    assert back.image == Path(os.path.abspath(src / "deep" / "a.png"))
    with pytest.raises(DataError, match="leave the output folder"):
        gcsv.write(
            Dataset(samples=[Sample(id="../../e", grasps=g, image=src / "deep" / "a.png")]),
            tmp_path / "esc",
            WriteOptions(images="copy"),
        )


def test_corpus_jacquard_to_csv_identity(corpus, tmp_path):
    from graspdata.converters import jacquard

    root = corpus / "jacquard" / "Samples"
    samples = []
    for f in jacquard.find(root):
        samples += jacquard.read_file(f, root, OPTS)[0]
    ds = Dataset(samples=samples)
    gcsv.write(ds, tmp_path, WriteOptions(images="none"))
    # the CSV names the corpus images: allowed as the images folder
    samples, skips = gcsv.read_file(tmp_path / "grasps.csv", tmp_path, ReadOptions(images_dir=root))
    back = Dataset(samples=samples, skips=skips)
    lines = sum(
        sum(1 for ln in f.read_text().splitlines() if ln.strip())
        for f in root.rglob("*_grasps.txt")
    )
    assert back.skips == [] and back.n_grasps == ds.n_grasps == lines
    assert_same(ds, back)
    assert all(s.size == (1024, 1024) for s in back.samples)
