"""The Cornell reader and writer against hand-counted corpus files, hand-computed corners, the
GG-CNN loader's own reading (re-implemented here from its code) and round-trip properties."""

from __future__ import annotations

import csv
import glob
import math
import os
import struct
import tempfile
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import write_png
from hypothesis import given, settings
from hypothesis import strategies as st

from graspdata import converters
from graspdata.converters import cornell, cornell_text
from graspdata.converters.base import ReadOptions, WriteOptions
from graspdata.dataset import Dataset, Sample
from graspdata.errors import DataError, UsageError
from graspdata.schema import GraspSet

# -- helpers written for the tests, independent of the module ------------------------------


def png_ihdr(path: Path) -> tuple[int, int, int, int]:
    """(width, height, bit depth, colour type) straight from the PNG bytes."""
    b = Path(path).read_bytes()
    assert b[:8] == b"\x89PNG\r\n\x1a\n" and b[12:16] == b"IHDR"
    w, h, depth, ctype = struct.unpack(">IIBB", b[16:26])
    return w, h, depth, ctype


def tiff_tags(path: Path) -> dict[int, int]:
    """First-IFD tags of a classic TIFF (SHORT/LONG values that fit in the entry)."""
    b = Path(path).read_bytes()
    end = {b"II": "<", b"MM": ">"}[b[:2]]
    assert struct.unpack(end + "H", b[2:4])[0] == 42
    off = struct.unpack(end + "I", b[4:8])[0]
    n = struct.unpack(end + "H", b[off : off + 2])[0]
    tags = {}
    for k in range(n):
        e = b[off + 2 + 12 * k : off + 14 + 12 * k]
        tag, typ, _count = struct.unpack(end + "HHI", e[:8])
        tags[tag] = struct.unpack(end + ("H" if typ == 3 else "I"), e[8:10] if typ == 3 else e[8:])[
            0
        ]
    return tags


def read_one(tmp_path: Path, text: str | bytes, name="pcd0100cpos.txt", opts=None):
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    (sample,), skips = cornell.read_file(p, tmp_path, opts)
    return sample, skips


SQUARE = "0 0\n4 0\n4 2\n0 2\n"


def ds_of(*samples: Sample) -> Dataset:
    return Dataset(list(samples), format="test")


# -- the real corpus, counted by hand ------------------------------------------------------

# file: (positives read, negatives read, skipped lines). Counted from the files:
# pcd0132cpos has 20 lines = 5 groups, groups 3 and 4 (lines 9 and 13) hold NaN corners;
# pcd0165cpos has 12 lines = 3 groups, group 3 (line 9) holds NaN; the rest are clean 12-line
# (3-group) files.
CORPUS_COUNTS = {
    "pcd0132cpos.txt": ("pcd0132", 3, 0, [9, 13]),
    "pcd0165cpos.txt": ("pcd0165", 2, 0, [9]),
    "pcd0116cneg.txt": ("pcd0116", 0, 3, []),
    "pcd0140cneg.txt": ("pcd0140", 0, 3, []),
    "pcd0100r_annotations.txt": ("pcd0100", 3, 0, []),
    "pcd0101r_annotations.txt": ("pcd0101", 3, 0, []),
}


@pytest.mark.parametrize("name", sorted(CORPUS_COUNTS))
def test_corpus_file_counts(corpus, name):
    sid, n_pos, n_neg, skipped = CORPUS_COUNTS[name]
    (s,), skips = cornell.read_file(corpus / "cornell" / name, corpus / "cornell", ReadOptions())
    assert s.id == sid
    assert int(s.grasps.label.sum()) == n_pos
    assert int((~s.grasps.label).sum()) == n_neg
    assert [k.line for k in skips] == skipped
    assert all(k.reason == "NaN corner" and k.count == 1 for k in skips)
    assert all(k.file.endswith(name) for k in skips)


def test_corpus_folder_through_registry(corpus):
    ds = converters.read(corpus / "cornell", "cornell")
    assert [s.id for s in ds] == ["pcd0100", "pcd0101", "pcd0116", "pcd0132", "pcd0140", "pcd0165"]
    assert ds.n_grasps == 3 + 3 + 3 + 3 + 3 + 2
    assert ds.n_skipped == 3
    assert {s.meta["layout"] for s in ds} == {"cornell", "ivalab"}
    # No images beside these files: no image, no size.
    assert all(s.image is None and s.size is None and s.depth is None for s in ds)


def test_corpus_values(corpus):
    (s,), _ = cornell.read_file(corpus / "cornell" / "pcd0132cpos.txt")
    # Group 1 as written in the file, in file order:
    np.testing.assert_array_equal(
        s.grasps.corners[0], [[283, 286.999], [284, 315], [313, 314], [312, 285.999]]
    )
    # The third rectangle read is group 5 (groups 3 and 4 skipped, nothing shifted):
    np.testing.assert_array_equal(
        s.grasps.corners[2], [[233, 289.772], [236, 316], [262, 313], [259, 286.772]]
    )
    # Group 1: w = |(284,315) - (283,286.999)| = hypot(1, 28.001); θ = atan2(28.001, 1)
    assert s.grasps.w[0] == pytest.approx(math.hypot(1, 28.001))
    assert s.grasps.theta[0] == pytest.approx(math.atan2(28.001, 1))


def test_corpus_ivalab_values(corpus):
    (s,), _ = cornell.read_file(corpus / "cornell" / "pcd0101r_annotations.txt")
    np.testing.assert_array_equal(
        s.grasps.corners[1], [[266.5, 319.5], [277, 272], [296.553, 276.3222], [286.053, 323.8222]]
    )
    assert s.grasps.label.all()


# -- the first-edge rule and the literal option, by hand -----------------------------------


def test_first_edge_axis_aligned(tmp_path):
    # corners (0,0) (4,0) (4,2) (0,2): centre = mean = (2, 1); w = |p1-p0| = 4;
    # h = |p2-p1| = 2; θ = atan2(0, 4) = 0
    s, skips = read_one(tmp_path, SQUARE)
    g = s.grasps
    assert not skips
    assert (g.x[0], g.y[0], g.w[0], g.h[0], g.theta[0]) == (2, 1, 4, 2, 0)


def test_first_edge_winding_reversed(tmp_path):
    # the same rectangle clicked the other way round: (0,0) (0,2) (4,2) (4,0)
    # p0→p1 = (0, 2): w = 2, θ = atan2(2, 0) = π/2; p1→p2 = (4, 0): h = 4; centre (2, 1)
    s, _ = read_one(tmp_path, "0 0\n0 2\n4 2\n4 0\n")
    g = s.grasps
    assert (g.x[0], g.y[0], g.w[0], g.h[0]) == (2, 1, 2, 4)
    assert g.theta[0] == pytest.approx(math.pi / 2)


def test_first_edge_diagonal(tmp_path):
    # (0,0) (2,2) (1,3) (-1,1): p0→p1 = (2,2): w = 2√2, θ = π/4; p1→p2 = (-1,1): h = √2;
    # centre = ((0+2+1-1)/4, (0+2+3+1)/4) = (0.5, 1.5)
    s, _ = read_one(tmp_path, "0 0\n2 2\n1 3\n-1 1\n")
    g = s.grasps
    assert g.w[0] == pytest.approx(2 * math.sqrt(2))
    assert g.h[0] == pytest.approx(math.sqrt(2))
    assert g.theta[0] == pytest.approx(math.pi / 4)
    assert (g.x[0], g.y[0]) == (0.5, 1.5)


def test_literal_edge_rolls_corners(tmp_path):
    # literal: p0→p1 is a jaw plate, so the opening is the original p1→p2 = (4,2)-(4,0) = (0, 2)
    # kept corners become (4,0) (4,2) (0,2) (0,0): w = 2, h = |(0,2)-(4,2)| = 4, θ = π/2
    s, _ = read_one(tmp_path, SQUARE, opts=ReadOptions(cornell_edge="literal"))
    g = s.grasps
    np.testing.assert_array_equal(g.corners[0], [[4, 0], [4, 2], [0, 2], [0, 0]])
    assert (g.x[0], g.y[0], g.w[0], g.h[0]) == (2, 1, 2, 4)
    assert g.theta[0] == pytest.approx(math.pi / 2)


def test_unknown_edge_option(tmp_path):
    with pytest.raises(UsageError):
        read_one(tmp_path, SQUARE, opts=ReadOptions(cornell_edge="second"))


# -- bad input -----------------------------------------------------------------------------


def test_truncated_final_group(tmp_path):
    s, skips = read_one(tmp_path, SQUARE + "1 1\n5 1\n")
    assert len(s.grasps) == 1
    assert [(k.line, k.count) for k in skips] == [(5, 1)]
    assert "truncated" in skips[0].reason


def test_non_numeric_token_skips_only_its_group(tmp_path):
    text = SQUARE + "10 10\n14 abc\n14 12\n10 12\n" + "20 20\n24 20\n24 22\n20 22\n"
    s, skips = read_one(tmp_path, text)
    # groups 1 and 3 kept, unshifted
    np.testing.assert_array_equal(s.grasps.corners[1], [[20, 20], [24, 20], [24, 22], [20, 22]])
    assert [k.line for k in skips] == [5]
    assert "non-numeric" in skips[0].reason and "abc" in skips[0].reason


@pytest.mark.parametrize("bad", ["1_0 5", "0x10 5", "5,5", "1 2 3", "7"])
def test_strict_tokens(tmp_path, bad):
    s, skips = read_one(tmp_path, SQUARE + f"10 10\n{bad}\n14 12\n10 12\n")
    assert len(s.grasps) == 1 and [k.line for k in skips] == [5]


def test_nan_and_inf(tmp_path):
    text = "NaN NaN\n4 0\n4 2\nnan 2\n" + SQUARE + "0 0\n4 inf\n4 2\n0 2\n"
    s, skips = read_one(tmp_path, text)
    assert len(s.grasps) == 1
    assert [(k.line, k.reason) for k in skips] == [(1, "NaN corner"), (9, "infinite corner value")]


def test_blank_lines_do_not_shift(tmp_path):
    clean = SQUARE + "10 10\n14 10\n14 12\n10 12\n"
    blanky = "\n" + "0 0\n4 0\n\n  \n4 2\n0 2\n\n\n10 10\n14 10\n14 12\n10 12\n\n"
    a, _ = read_one(tmp_path, clean, "a" + "cpos.txt")
    b, skips = read_one(tmp_path, blanky, "b" + "cpos.txt")
    assert not skips
    np.testing.assert_array_equal(a.grasps.corners, b.grasps.corners)


def test_skip_line_numbers_count_blank_lines(tmp_path):
    # line 1 blank; group 1 on lines 2-5; line 6 blank; group 2 (NaN) starts at line 7
    text = "\n" + SQUARE + "\nNaN NaN\n4 0\n4 2\nNaN NaN\n"
    _, skips = read_one(tmp_path, text)
    assert [k.line for k in skips] == [7]


def test_crlf_trailing_spaces_and_bom(tmp_path):
    lf, _ = read_one(tmp_path, SQUARE, "acpos.txt")
    crlf, _ = read_one(tmp_path, SQUARE.replace("\n", " \r\n"), "bcpos.txt")
    bom, _ = read_one(tmp_path, b"\xef\xbb\xbf" + SQUARE.encode(), "ccpos.txt")
    for s in (crlf, bom):
        np.testing.assert_array_equal(s.grasps.corners, lf.grasps.corners)


@pytest.mark.parametrize("content", [b"", b"\xef\xbb\xbf", b"\n\n  \r\n"])
def test_empty_file_is_a_sample_without_grasps(tmp_path, content):
    # An empty cneg (the real release has one) is a sample with no negatives; an empty cpos
    # one with no positives. Neither is an error nor a skip; the sample's meta records it.
    (tmp_path / "pcd0100cneg.txt").write_bytes(content)
    s, skips = read_one(tmp_path, SQUARE)
    assert (int(s.grasps.label.sum()), int((~s.grasps.label).sum()), skips) == (1, 0, [])
    assert s.meta["empty_files"] == {str(tmp_path / "pcd0100cneg.txt"): "negative grasps"}
    s, skips = read_one(tmp_path, content)
    assert (len(s.grasps), skips) == (0, [])
    assert set(s.meta["empty_files"].values()) == {"positive grasps", "negative grasps"}


def test_zero_byte_file_is_a_sample_without_grasps(tmp_path):
    # what the writer writes for an image with nothing labelled (and the release's 0-byte cneg)
    s, skips = read_one(tmp_path, b"")
    assert s.id == "pcd0100" and len(s.grasps) == 0 and skips == []


def test_undecodable_file(tmp_path):
    with pytest.raises(DataError) as e:
        read_one(tmp_path, b"0 0\n\xff\xfe 1\n")
    assert e.value.line == 2


def test_degenerate_quads_skipped(tmp_path):
    # group 1: p0 = p1 → w = 0; group 2: p1 = p2 → h = 0; group 3: collinear, zero area
    text = "1 1\n1 1\n4 2\n0 2\n" + "0 0\n4 0\n4 0\n0 2\n" + "0 0\n1 1\n2 2\n3 3\n" + SQUARE
    s, skips = read_one(tmp_path, text)
    assert len(s.grasps) == 1
    assert [k.line for k in skips] == [1, 5, 9]
    assert all("degenerate" in k.reason for k in skips)


# -- finding files and pairing them --------------------------------------------------------


def test_find_layouts(tmp_path):
    for rel in [
        "01/pcd0100cpos.txt",
        "01/pcd0100cneg.txt",
        "01/pcd0101cneg.txt",  # negatives only: the cneg is the key
        "02/pcd0200cpos.txt",
        "ivalab/pcd0300r_annotations.txt",
        "ocid/seq1/Annotations/result_1.txt",
    ]:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(SQUARE)
    (tmp_path / "ocid/seq1/rgb").mkdir()
    # never listed: point clouds, editor backups, hidden folders, Annotations without rgb/
    (tmp_path / "01/pcd0100.txt").write_text("# .PCD v.7\n")
    (tmp_path / "01/pcd0100cpos.txt~").write_text(SQUARE)
    (tmp_path / "01/.#pcd0100cpos.txt").write_text(SQUARE)
    (tmp_path / ".git").mkdir()
    (tmp_path / ".git/pcd0900cpos.txt").write_text(SQUARE)
    (tmp_path / "voc/Annotations").mkdir(parents=True)
    (tmp_path / "voc/Annotations/classes.txt").write_text("mug\n")
    (tmp_path / "jq/0_x_grasps.txt").parent.mkdir()
    (tmp_path / "jq/0_x_grasps.txt").write_text("1;2;3;4;5\n")
    found = [p.relative_to(tmp_path).as_posix() for p in cornell.find(tmp_path)]
    assert found == [
        "01/pcd0100cpos.txt",
        "01/pcd0101cneg.txt",
        "02/pcd0200cpos.txt",
        "ivalab/pcd0300r_annotations.txt",
        "ocid/seq1/Annotations/result_1.txt",
    ]


def test_pairing_images_depth_and_negatives(tmp_path):
    d = tmp_path / "03"
    d.mkdir()
    (d / "pcd0300cpos.txt").write_text(SQUARE)
    (d / "pcd0300cneg.txt").write_text("10 10\n14 10\n14 12\n10 12\n" + SQUARE)
    write_png(d / "pcd0300r.png", 32, 24)
    cv2.imwrite(str(d / "pcd0300d.tiff"), np.zeros((24, 32), np.float32))
    (s,), skips = cornell.read_file(d / "pcd0300cpos.txt", tmp_path)
    assert not skips
    assert s.id == "pcd0300"
    assert s.grasps.label.tolist() == [True, False, False]
    assert s.image == d / "pcd0300r.png" and s.depth == d / "pcd0300d.tiff"
    assert s.size == (32, 24)  # from the PNG header, not assumed
    assert s.annotation == d / "pcd0300cpos.txt"


def test_negatives_only_sample(tmp_path):
    (tmp_path / "pcd0400cneg.txt").write_text(SQUARE)
    (s,), _ = cornell.read_file(tmp_path / "pcd0400cneg.txt", tmp_path)
    assert s.id == "pcd0400" and s.grasps.label.tolist() == [False]
    assert s.image is None and s.size is None


def test_ivalab_and_ocid_pairing(tmp_path):
    (tmp_path / "pcd0100r_annotations.txt").write_text(SQUARE)
    write_png(tmp_path / "pcd0100r.png", 40, 30)
    (s,), _ = cornell.read_file(tmp_path / "pcd0100r_annotations.txt")
    assert (s.id, s.image, s.size) == ("pcd0100", tmp_path / "pcd0100r.png", (40, 30))
    seq = tmp_path / "seq"
    (seq / "Annotations").mkdir(parents=True)
    (seq / "Annotations/res_7.txt").write_text(SQUARE)
    write_png(seq / "rgb/res_7.png", 64, 48)
    write_png(seq / "depth/res_7.png", 64, 48, channels=1)
    (s,), _ = cornell.read_file(seq / "Annotations/res_7.txt")
    assert (s.id, s.image, s.depth) == ("res_7", seq / "rgb/res_7.png", seq / "depth/res_7.png")
    assert s.size == (64, 48) and s.grasps.label.all()


def test_sniff(tmp_path, corpus):
    assert all(cornell.sniff(p) for p in (corpus / "cornell").glob("*.txt"))
    (tmp_path / "a.txt").write_text("1;2;3;4;5\n")
    (tmp_path / "b.txt").write_text("")
    assert not cornell.sniff(tmp_path / "a.txt") and not cornell.sniff(tmp_path / "b.txt")


# -- number formatting ---------------------------------------------------------------------


def test_number_format_by_hand():
    c = np.array([[1.0, 2.5], [-0.0, 1e20], [1 / 3, 100], [0.000012, -7]])
    # 1.0 → "1" (no decimal point); -0.0 → "0"; 1e20 and 0.000012 without an exponent
    # (Python's repr would say "1e+20" and "1.2e-05"); 1/3 with every digit it needs to come
    # back as the same float
    expect = "1 2.5\n0 100000000000000000000\n0.3333333333333333 100\n0.000012 -7\n"
    assert cornell_text.format_rectangles(c) == expect
    # 254.445 and 286.999 (Cornell's 3 decimals) are written as they were read
    q = np.array([[251, 254.445], [248, 279], [196, 272], [199, 286.999]])
    assert cornell_text.format_rectangles(q, "original") == (
        "251 254.445 \r\n248 279 \r\n196 272 \r\n199 286.999\r\n"
    )


def test_original_style_is_byte_exact(corpus, tmp_path):
    src = corpus / "cornell"
    ds = converters.read(src, "cornell")
    ds.samples = [s for s in ds if s.id in ("pcd0116", "pcd0140")]
    rep = cornell.write(ds, tmp_path, WriteOptions(cornell_style="original", images="none"))
    assert rep.files == 2 and rep.grasps == 6
    for name in ("pcd0116cneg.txt", "pcd0140cneg.txt"):
        assert (tmp_path / name).read_bytes() == (src / name).read_bytes()
    assert not (tmp_path / "pcd0116cpos.txt").exists()  # no positives: no cpos file


def test_corpus_round_trip_same_numbers(corpus, tmp_path):
    ds = converters.read(corpus / "cornell", "cornell")
    for style in ("plain", "original"):
        out = tmp_path / style
        cornell.write(ds, out, WriteOptions(cornell_style=style, images="none"))
        back = {s.id: s for s in converters.read(out, "cornell")}
        for s in ds:
            np.testing.assert_array_equal(back[s.id].grasps.corners, s.grasps.corners)
            np.testing.assert_array_equal(back[s.id].grasps.label, s.grasps.label)
    plain = (tmp_path / "plain/pcd0132cpos.txt").read_bytes()
    assert b"\r" not in plain and b" \n" not in plain


coords = st.floats(-5000, 5000, allow_nan=False, allow_infinity=False)


def _quads(draw_n):
    return st.lists(
        st.tuples(*[coords] * 8).filter(_not_degenerate), min_size=1, max_size=draw_n
    ).map(lambda q: np.array(q, np.float64).reshape(-1, 4, 2))


def _not_degenerate(t) -> bool:
    c = np.array(t).reshape(4, 2)
    e0, e1 = c[1] - c[0], c[2] - c[1]
    d0, d1 = c[2] - c[0], c[3] - c[1]
    return min(np.hypot(*e0), np.hypot(*e1)) > 1e-3 and abs(d0[0] * d1[1] - d0[1] * d1[0]) > 1e-3


@settings(max_examples=150, deadline=None)
@given(_quads(6), st.sampled_from(["plain", "original"]))
def test_format_parse_round_trip(quads, style):
    text = cornell_text.format_rectangles(quads, style)
    assert "e" not in text and "E" not in text and "-0 " not in text
    for tok in text.split():
        assert not ("." in tok and tok.endswith("0")) and not tok.endswith(".")
    back, firsts, skips = cornell_text.parse_rectangles(text, "x")
    assert not skips
    np.testing.assert_array_equal(back, quads + 0.0)  # the very same floats (-0.0 read as 0)
    np.testing.assert_array_equal(firsts, 1 + 4 * np.arange(len(quads)))


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(*[st.integers(-(10**7), 10**7)] * 8), min_size=1, max_size=5))
def test_three_decimal_values_survive_exactly(ints):
    # values with 3 decimals, as Cornell writes them, come back as the very same floats
    q = np.array([[i / 1000 for i in t] for t in ints]).reshape(-1, 4, 2)
    back, _, _ = cornell_text.parse_rectangles(cornell_text.format_rectangles(q), "x")
    np.testing.assert_array_equal(back, q)


lines = st.lists(
    st.one_of(
        st.just(""),
        st.just("NaN NaN"),
        st.just("1 2 3"),
        st.just("oops 1"),
        st.tuples(st.integers(-99, 99), st.integers(-99, 99)).map(lambda t: f"{t[0]} {t[1]}"),
    ),
    min_size=1,
    max_size=30,
)


@settings(max_examples=150, deadline=None)
@given(lines, st.sampled_from(["\n", "\r\n"]))
def test_blank_lines_never_change_what_is_read(ls, eol):
    # Removing the blank lines changes the line numbers, never the rectangles or the groups
    # skipped (the same groups, their lines mapped back through the removed blanks).
    text = eol.join(ls) + eol
    if not text.strip():
        return
    c1, f1, s1 = cornell_text.parse_rectangles(text, "x")
    kept = [i + 1 for i, ln in enumerate(ls) if ln.strip()]  # original numbers of kept lines
    c2, f2, s2 = cornell_text.parse_rectangles(eol.join(ln for ln in ls if ln.strip()) + eol, "x")
    np.testing.assert_array_equal(c1, c2)
    assert [kept[n - 1] for n in f2] == list(f1)
    assert [(kept[k.line - 1], k.reason.split(":")[-1]) for k in s2] == [
        (k.line, k.reason.split(":")[-1]) for k in s1
    ]


# -- writing: keep naming --------------------------------------------------------------------


def _grasps(quads, labels=None) -> GraspSet:
    return GraspSet.from_corners(np.asarray(quads, float), label=labels)


Q1 = [[10, 20], [50, 20], [50, 30], [10, 30]]
Q2 = [[100.25, 80.5], [130, 60], [140, 75.125], [110.25, 95.625]]


@settings(max_examples=25, deadline=None)
@given(_quads(5), st.lists(st.booleans(), min_size=5, max_size=5))
def test_write_read_round_trip_files(quads, labels):
    lab = np.array(labels[: len(quads)])
    ds = ds_of(Sample("pcd0001", _grasps(quads, lab)))
    with tempfile.TemporaryDirectory() as tmp:
        rep = cornell.write(ds, Path(tmp), WriteOptions(images="none"))
        assert rep.grasps == len(quads) and rep.files == int(lab.any()) + int((~lab).any())
        (back,) = converters.read(Path(tmp), "cornell").samples
    order = np.argsort(~lab, kind="stable")  # positives are read first, then negatives
    np.testing.assert_array_equal(back.grasps.corners, quads[order])
    np.testing.assert_array_equal(back.grasps.label, lab[order])


def test_keep_naming_images_and_subfolders(tmp_path):
    src = tmp_path / "src"
    write_png(src / "a.png", 16, 12)
    cv2.imwrite(str(src / "a_depth.tiff"), np.ones((12, 16), np.float32))
    s1 = Sample("scene/pcd0001", _grasps([Q1]), image=src / "a.png", depth=src / "a_depth.tiff")
    s2 = Sample("b", _grasps([Q2], [False]))
    out = tmp_path / "out"
    rep = cornell.write(ds_of(s1, s2), out, WriteOptions(images="copy"))
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()) == [
        "bcneg.txt",
        "scene/pcd0001cpos.txt",
        "scene/pcd0001d.tiff",
        "scene/pcd0001r.png",
    ]
    assert (rep.files, rep.grasps, rep.images) == (2, 2, 2)
    assert (out / "scene/pcd0001r.png").read_bytes() == (src / "a.png").read_bytes()
    assert (out / "scene/pcd0001cpos.txt").read_text() == "10 20\n50 20\n50 30\n10 30\n"
    assert (out / "bcneg.txt").read_text() == ("100.25 80.5\n130 60\n140 75.125\n110.25 95.625\n")
    # links, and annotations only
    out2 = tmp_path / "out2"
    rep2 = cornell.write(ds_of(s1), out2, WriteOptions(images="link"))
    assert (out2 / "scene/pcd0001r.png").is_symlink() and rep2.images == 2
    out3 = tmp_path / "out3"
    rep3 = cornell.write(ds_of(s1), out3, WriteOptions(images="none"))
    assert [p.name for p in out3.rglob("*") if p.is_file()] == ["pcd0001cpos.txt"]
    assert rep3.images == 0
    # and reading the output back pairs the image and depth again
    back = {s.id: s for s in converters.read(out, "cornell")}
    assert back["pcd0001"].image.name == "pcd0001r.png" and back["pcd0001"].size == (16, 12)


def test_escaping_ids_refused(tmp_path):
    with pytest.raises(DataError):
        cornell.write(ds_of(Sample("../evil", _grasps([Q1]))), tmp_path / "o", WriteOptions())


def test_write_notes_and_unwritable(tmp_path):
    bad = np.array([Q1, [[np.nan, 0], [1, 0], [1, 1], [0, 1]]], float)
    ds = ds_of(
        Sample("a", GraspSet.from_corners(bad)),
        Sample("empty", GraspSet.empty()),
        Sample("negonly", _grasps([Q2], [False])),
    )
    rep = cornell.write(ds, tmp_path / "o", WriteOptions(images="none", naming="cornell"))
    assert [(k.count, "non-finite" in k.reason) for k in rep.skips] == [(1, True)]
    assert rep.grasps == 2
    notes = " | ".join(rep.notes)
    assert "1 sample(s) without grasps" in notes and "negatives only" in notes
    assert "unknown image size" in notes


def test_bad_write_options(tmp_path):
    with pytest.raises(UsageError):
        cornell.write(ds_of(), tmp_path, WriteOptions(cornell_style="fancy"))
    with pytest.raises(UsageError):
        cornell.write(ds_of(), tmp_path, WriteOptions(naming="x"))


# -- writing: naming=cornell for the GG-CNN / GR-ConvNet loaders ---------------------------


@pytest.fixture
def mixed_sources(tmp_path):
    """Samples whose images and depth are of every kind the loaders choke on, plus good ones."""
    src = tmp_path / "src"
    src.mkdir()
    rng = np.random.default_rng(1)
    rgba = rng.integers(0, 255, (48, 64, 4), dtype=np.uint8)
    gray = rng.integers(0, 255, (480, 640), dtype=np.uint8)
    rgb = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    g16 = (rng.integers(0, 65535, (30, 40))).astype(np.uint16)
    depth = rng.random((48, 64), dtype=np.float32)
    cv2.imwrite(str(src / "rgba.png"), rgba)
    cv2.imwrite(str(src / "gray.png"), gray)
    cv2.imwrite(str(src / "rgb.png"), rgb)
    cv2.imwrite(str(src / "g16.png"), g16)
    cv2.imwrite(str(src / "photo.jpg"), rgb)
    cv2.imwrite(str(src / "lzw.tiff"), depth, [cv2.IMWRITE_TIFF_COMPRESSION, 5])
    cv2.imwrite(str(src / "raw.tiff"), depth, [cv2.IMWRITE_TIFF_COMPRESSION, 1])
    assert tiff_tags(src / "lzw.tiff")[259] == 5  # the input really is LZW
    quads = {
        "rgba": [Q1, Q2],
        "gray": [Q2],
        "rgb": [Q1],
        "g16": [Q2, Q1],
        "photo": [Q1],
    }
    samples = [
        Sample(
            "rgba_scene", _grasps(quads["rgba"], [True, False]), src / "rgba.png", src / "lzw.tiff"
        ),
        Sample("gray_scene", _grasps(quads["gray"]), src / "gray.png", src / "raw.tiff"),
        Sample("rgb_scene", _grasps(quads["rgb"]), src / "rgb.png"),
        Sample("g16_scene", _grasps(quads["g16"]), src / "g16.png"),
        Sample("photo_scene", _grasps(quads["photo"]), src / "photo.jpg"),
    ]
    return src, ds_of(*samples), dict(rgba=rgba, gray=gray, rgb=rgb, g16=g16, depth=depth)


def test_cornell_naming_layout(mixed_sources, tmp_path):
    src, ds, arrays = mixed_sources
    out = tmp_path / "gg"
    rep = cornell.write(ds, out, WriteOptions(naming="cornell", images="copy"))
    assert sorted(p.name for p in out.iterdir()) == ["01", "mapping.csv"]
    names = sorted(p.name for p in (out / "01").iterdir())
    assert names == [
        "pcd0000cneg.txt", "pcd0000cpos.txt", "pcd0000d.tiff", "pcd0000r.png",
        "pcd0001cpos.txt", "pcd0001d.tiff", "pcd0001r.png",
        "pcd0002cpos.txt", "pcd0002r.png",
        "pcd0003cpos.txt", "pcd0003r.png",
        "pcd0004cpos.txt", "pcd0004r.png",
    ]  # fmt: skip
    assert (rep.files, rep.grasps, rep.images) == (6 + 1, 7, 7)
    with open(out / "mapping.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["new_id", "original_id", "original_annotation", "original_image"]
    assert [(r[0], r[1], r[3]) for r in rows[1:]] == [
        (f"pcd{i:04d}", s.id, str(s.image)) for i, s in enumerate(ds)
    ]
    # every image an 8-bit RGB PNG (IHDR colour type 2, depth 8)
    for i in range(5):
        assert png_ihdr(out / f"01/pcd{i:04d}r.png")[2:] == (8, 2)
    # RGBA: alpha dropped, colours kept; gray: three equal channels; good RGB: copied as is
    np.testing.assert_array_equal(cv2.imread(str(out / "01/pcd0000r.png")), arrays["rgba"][..., :3])
    g = cv2.imread(str(out / "01/pcd0001r.png"))
    assert all(np.array_equal(g[..., k], arrays["gray"]) for k in range(3))
    assert (out / "01/pcd0002r.png").read_bytes() == (src / "rgb.png").read_bytes()
    g16 = cv2.imread(str(out / "01/pcd0003r.png"))
    np.testing.assert_array_equal(g16[..., 0], np.round(arrays["g16"] / 257.0).astype(np.uint8))
    # depth: float32, uncompressed (TIFF tags: Compression 259 = 1, BitsPerSample 258 = 32,
    # SampleFormat 339 = 3 = IEEE float), values kept; the LZW input re-encoded, the raw copied
    for i in (0, 1):
        t = tiff_tags(out / f"01/pcd{i:04d}d.tiff")
        assert (t[259], t[258], t.get(339)) == (1, 32, 3)
    d0 = cv2.imread(str(out / "01/pcd0000d.tiff"), cv2.IMREAD_UNCHANGED)
    assert d0.dtype == np.float32 and np.array_equal(d0, arrays["depth"])
    assert (out / "01/pcd0001d.tiff").read_bytes() == (src / "raw.tiff").read_bytes()
    # the loaders assume 640x480: the others are named in a note
    note = next(n for n in rep.notes if "640x480" in n)
    # (rgba 64x48 and g16 40x30; gray, rgb and the JPEG are 640x480)
    assert note.startswith("2 image(s)") and "rgba_scene (64x48), g16_scene (40x30)" in note


def test_cornell_naming_link_reencodes_what_it_must(mixed_sources, tmp_path):
    _, ds, _ = mixed_sources
    out = tmp_path / "gg"
    cornell.write(ds, out, WriteOptions(naming="cornell", images="link"))
    assert (out / "01/pcd0002r.png").is_symlink()  # already 8-bit RGB: linked
    assert not (out / "01/pcd0000r.png").is_symlink()  # RGBA: re-encoded file
    assert not (out / "01/pcd0000d.tiff").is_symlink()  # LZW: re-encoded, never linked


def ggcnn_read(root: Path) -> dict[str, list[list[list[int]]]]:
    """The GG-CNN / GR-ConvNet Cornell loader, as its code reads: glob
    ROOT/*/pcd*cpos.txt (one folder down), read 4 lines at a time, each line "x y" becoming
    [round(y), round(x)]; a group that fails to parse is dropped."""
    out = {}
    for fn in sorted(glob.glob(os.path.join(root, "*", "pcd*cpos.txt"))):
        rects = []
        with open(fn) as f:
            while True:
                p0 = f.readline()
                if not p0:
                    break
                group = [p0, f.readline(), f.readline(), f.readline()]
                try:
                    pts = []
                    for ln in group:
                        x, y = ln.split()
                        pts.append([int(round(float(y))), int(round(float(x)))])
                    rects.append(pts)
                except ValueError:
                    continue
        assert os.path.exists(fn.replace("cpos.txt", "r.png"))
        out[os.path.basename(fn)[: -len("cpos.txt")]] = rects
    return out


@pytest.mark.parametrize("style", ["plain", "original"])
def test_ggcnn_loader_reads_what_was_written(mixed_sources, tmp_path, style):
    _, ds, _ = mixed_sources
    out = tmp_path / "gg"
    cornell.write(ds, out, WriteOptions(naming="cornell", images="copy", cornell_style=style))
    assert not glob.glob(os.path.join(out, "pcd*cpos.txt"))  # nothing the glob would miss
    got = ggcnn_read(out)
    with open(out / "mapping.csv", newline="") as f:
        new_of = {r["original_id"]: r["new_id"] for r in csv.DictReader(f)}
    by_id = {s.id: s for s in ds}
    assert set(got) == {new_of[k] for k in by_id}
    for oid, s in by_id.items():
        pos = s.grasps.corners[s.grasps.label]
        expect = [[[int(round(y)), int(round(x))] for x, y in q] for q in pos.tolist()]
        assert got[new_of[oid]] == expect


# -- line endings, empty files, values too large, where negatives came from ----------------


def test_original_style_keeps_each_line_ending(tmp_path):
    # Mixed CRLF / LF, trailing spaces and a tab as read, a last line without a line end:
    # "original" writes every line back with its own ending, so the bytes are the same.
    src = tmp_path / "src"
    src.mkdir()
    data = b"0 0 \r\n4 0\n4 2 \t\r\n0 2\r\n10 10\n14 10 \n14 12  \r\n10 12"
    (src / "pcd0100cpos.txt").write_bytes(data)
    ds = converters.read(src, "cornell")
    out = tmp_path / "out"
    cornell.write(ds, out, WriteOptions(cornell_style="original", images="none"))
    assert (out / "pcd0100cpos.txt").read_bytes() == data
    # plain ignores them; grasps built anew (no line_ends column) get Cornell's own layout
    cornell.write(ds, tmp_path / "plain", WriteOptions(images="none"))
    assert (tmp_path / "plain/pcd0100cpos.txt").read_bytes() == b"0 0\n4 0\n4 2\n0 2\n" + (
        b"10 10\n14 10\n14 12\n10 12\n"
    )
    (s,) = ds.samples
    fresh = ds_of(replace(s, grasps=GraspSet.from_corners(s.grasps.corners[:1])))
    cornell.write(fresh, tmp_path / "new", WriteOptions(cornell_style="original", images="none"))
    assert (tmp_path / "new/pcd0100cpos.txt").read_bytes() == b"0 0 \r\n4 0 \r\n4 2 \r\n0 2\r\n"
    # a subset of the grasps read keeps the endings of its own lines (GraspSet.data)
    for part, expect in ((slice(0, 1), data[:22]), (slice(1, 2), data[22:])):
        one = ds_of(replace(s, grasps=s.grasps[part]))
        out = tmp_path / f"one{part.start}"
        cornell.write(one, out, WriteOptions(cornell_style="original", images="none"))
        assert (out / "pcd0100cpos.txt").read_bytes() == expect


def test_original_style_writes_an_empty_file_read_empty(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "pcd0100cpos.txt").write_text(SQUARE)
    (src / "pcd0100cneg.txt").write_bytes(b"")
    ds = converters.read(src, "cornell")
    cornell.write(ds, tmp_path / "orig", WriteOptions(cornell_style="original", images="none"))
    assert (tmp_path / "orig/pcd0100cneg.txt").read_bytes() == b""
    cornell.write(ds, tmp_path / "plain", WriteOptions(images="none"))
    assert not (tmp_path / "plain/pcd0100cneg.txt").exists()  # plain: no negatives, no file


@pytest.mark.parametrize(
    "value, reason",
    [
        ("inf", "infinite corner value"),
        ("-inf", "infinite corner value"),
        ("1e400", "infinite corner value"),  # overflows while parsing
        ("1e308", "beyond"),  # finite, but its sums overflow
        ("2e15", "beyond"),
    ],
)
def test_non_finite_and_huge_values_are_counted_skips(tmp_path, value, reason):
    text = SQUARE + f"0 0\n{value} 0\n4 2\n0 2\n" + "10 10\n14 10\n14 12\n10 12\n"
    s, skips = read_one(tmp_path, text)
    assert [(k.line, k.count) for k in skips] == [(5, 1)]
    assert reason in skips[0].reason and skips[0].file == str(tmp_path / "pcd0100cpos.txt")
    assert np.isfinite(s.grasps.x).all() and len(s.grasps) == 2
    cornell.write(ds_of(s), tmp_path / "out", WriteOptions(images="none"))
    written = (tmp_path / "out/pcd0100cpos.txt").read_text().split()
    assert value not in written and len(written) == 16


def test_negatives_dropped_by_other_writers_name_the_cneg_file(tmp_path):
    (tmp_path / "pcd0100cneg.txt").write_text("1 1\n5 1\n5 3\n1 3\n" * 2)
    s, _ = read_one(tmp_path, SQUARE)
    for fmt in ("labelimg2", "jacquard"):
        rep = converters.write(ds_of(s), tmp_path / fmt, fmt, WriteOptions(images="none"))
        assert [(k.file, k.count) for k in rep.skips] == [(str(tmp_path / "pcd0100cneg.txt"), 2)]
