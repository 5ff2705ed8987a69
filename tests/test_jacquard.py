"""Jacquard format: the real sample scenes, Jacquard's sign convention, round trips, bad input."""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from graspdata.converters import jacquard
from graspdata.converters.base import ReadOptions, WriteOptions
from graspdata.converters.numbers import plain_decimals
from graspdata.dataset import Dataset, Sample
from graspdata.errors import DataError
from graspdata.schema import GraspSet

OPTS = ReadOptions()
NUMBER = re.compile(r"^-?\d+(\.\d{1,10})?$")  # plain decimal, at most 10 places, no exponent


def plain_parse(path: Path) -> list[list[float]]:
    """The file's grasps as plain Python reads them: non-blank lines, ';'-split floats."""
    text = path.read_bytes().decode("utf-8-sig")
    return [[float(v) for v in ln.split(";")] for ln in text.splitlines() if ln.strip()]


def ggcnn_corners(x, y, theta_deg, w, h) -> np.ndarray:
    """Corners as GG-CNN builds them for Jacquard (its loader passes Grasp([y, x], -θ·π/180,
    length=w, width=h) and ``as_gr`` uses (row, col) points), converted here to (x, y)."""
    angle = -theta_deg / 180.0 * math.pi  # GG-CNN: positive = anticlockwise
    xo, yo = math.cos(angle), math.sin(angle)
    cy, cx = y, x
    y1, x1 = cy + w / 2 * yo, cx - w / 2 * xo
    y2, x2 = cy - w / 2 * yo, cx + w / 2 * xo
    rc = [
        (y1 - h / 2 * xo, x1 - h / 2 * yo),
        (y2 - h / 2 * xo, x2 - h / 2 * yo),
        (y2 + h / 2 * xo, x2 + h / 2 * yo),
        (y1 + h / 2 * xo, x1 + h / 2 * yo),
    ]
    return np.array([(c, r) for r, c in rc])


def read_dir(root: Path) -> Dataset:
    ds = Dataset(format="jacquard", root=root)
    for f in jacquard.find(root):
        samples, skips = jacquard.read_file(f, root, OPTS)
        ds.samples += samples
        ds.skips += skips
    return ds


def write_file(tmp_path: Path, name: str, data: bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


# -- the real scenes ----------------------------------------------------------------------------
def test_corpus_every_file_reads(corpus):
    root = corpus / "jacquard" / "Samples"
    expected = sorted(
        Path(d, f) for d, _, fs in os.walk(root) for f in fs if f.endswith("_grasps.txt")
    )
    # The corpus README says 28 scenes; the folder holds 30 (scenes 0-2 of 10 objects).
    assert len(expected) == 30
    assert jacquard.find(root) == expected
    ds = read_dir(root)
    assert ds.skips == []
    assert [s.annotation for s in ds.samples] == expected
    for f, s in zip(expected, ds.samples, strict=True):
        rows = plain_parse(f)
        assert len(s.grasps) == len(rows) > 0
        v = np.array(rows)
        g = s.grasps
        assert s.id == f.name[: -len("_grasps.txt")]
        np.testing.assert_array_equal(g.x, v[:, 0])
        np.testing.assert_array_equal(g.y, v[:, 1])
        np.testing.assert_array_equal(g.w, v[:, 3])
        np.testing.assert_array_equal(g.h, v[:, 4])
        np.testing.assert_allclose(g.theta, np.mod(np.radians(v[:, 2]), np.pi), atol=1e-12)
        # The kept corners keep the file's direction (θ = -45° points up-right, not down-left).
        d = np.mod(np.radians(v[:, 2]) - g.direction + np.pi, 2 * np.pi) - np.pi
        np.testing.assert_allclose(d, 0, atol=1e-9)
        assert g.label.all()
        assert s.image == f.parent / f"{s.id}_RGB.png"
        assert s.depth == f.parent / f"{s.id}_perfect_depth.tiff"
        assert s.mask == f.parent / f"{s.id}_mask.png"
        assert s.image.is_file() and s.depth.is_file() and s.mask.is_file()
        img = cv2.imread(str(s.image), cv2.IMREAD_UNCHANGED)
        assert s.size == (img.shape[1], img.shape[0]) == (1024, 1024)


def test_corpus_corners_match_ggcnn_formula(corpus):
    ds = read_dir(corpus / "jacquard" / "Samples")
    for s in ds.samples:
        rows = plain_parse(s.annotation)
        ref = np.array([ggcnn_corners(*r) for r in rows])
        np.testing.assert_allclose(s.grasps.corners, ref, atol=1e-9)


def test_sign_convention_hand_computed(tmp_path):
    f = write_file(tmp_path, "0_obj_grasps.txt", b"10;20;90;8;4\r\n100;50;30;20;10\r\n")
    (s,), skips = jacquard.read_file(f, tmp_path, OPTS)
    assert skips == []
    # Line 1: θ = 90° clockwise on screen (y down): u = (cos 90°, sin 90°) = (0, 1) points down,
    # v = (-sin 90°, cos 90°) = (-1, 0). w/2 = 4, h/2 = 2, c = (10, 20):
    #   p0 = c - 4u - 2v = (10 + 2, 20 - 4) = (12, 16)
    #   p1 = c + 4u - 2v = (10 + 2, 20 + 4) = (12, 24)   -> opening p0→p1 vertical, downwards
    #   p2 = c + 4u + 2v = (10 - 2, 20 + 4) = (8, 24)
    #   p3 = c - 4u + 2v = (10 - 2, 20 - 4) = (8, 16)
    np.testing.assert_allclose(
        s.grasps.corners[0], [[12, 16], [12, 24], [8, 24], [8, 16]], atol=1e-12
    )
    # Line 2: θ = 30°: u = (√3/2, 1/2), v = (-1/2, √3/2); w/2 = 10, h/2 = 5, c = (100, 50):
    #   p0 = (100 - 10·0.8660254 + 5·0.5, 50 - 10·0.5 - 5·0.8660254) = (93.839746, 40.669873)
    #   p1 = (100 + 8.660254 + 2.5, 50 + 5 - 4.330127) = (111.160254, 50.669873)
    # p1 lies right of and BELOW p0 on screen: a positive Jacquard angle turns clockwise.
    np.testing.assert_allclose(
        s.grasps.corners[1, :2], [[93.839746, 40.669873], [111.160254, 50.669873]], atol=1e-6
    )
    np.testing.assert_allclose(s.grasps.theta, [math.pi / 2, math.pi / 6])
    np.testing.assert_allclose(s.grasps.w, [8, 20])
    np.testing.assert_allclose(s.grasps.h, [4, 10])


def test_pairing_stereo_depth_and_missing_files(tmp_path):
    (tmp_path / "a").mkdir()
    write_file(tmp_path / "a", "1_x_grasps.txt", b"1;2;3;4;5\r\n")
    write_file(tmp_path / "a", "1_x_stereo_depth.tiff", b"not read")
    (s,), _ = jacquard.read_file(tmp_path / "a" / "1_x_grasps.txt", tmp_path, OPTS)
    assert s.depth == tmp_path / "a" / "1_x_stereo_depth.tiff"
    assert s.image is None and s.mask is None and s.size is None
    assert s.meta["jacquard_dir"] == "a"
    write_file(tmp_path / "a", "1_x_perfect_depth.tiff", b"not read")
    (s,), _ = jacquard.read_file(tmp_path / "a" / "1_x_grasps.txt", tmp_path, OPTS)
    assert s.depth == tmp_path / "a" / "1_x_perfect_depth.tiff"


def test_size_from_png_header(tmp_path):
    write_file(tmp_path, "s_grasps.txt", b"1;2;3;4;5\r\n")
    cv2.imwrite(str(tmp_path / "s_RGB.png"), np.zeros((37, 53, 3), np.uint8))  # h=37, w=53
    (s,), _ = jacquard.read_file(tmp_path / "s_grasps.txt", tmp_path, OPTS)
    assert s.size == (53, 37)


# -- find / sniff -------------------------------------------------------------------------------
def test_find_recursive_no_backups(tmp_path):
    (tmp_path / "o" / "p").mkdir(parents=True)
    a = write_file(tmp_path / "o" / "p", "0_o_grasps.txt", b"1;2;3;4;5\r\n")
    write_file(tmp_path / "o" / "p", "0_o_grasps.txt~", b"1;2;3;4;5\r\n")
    write_file(tmp_path / "o", "notes.txt", b"1;2;3;4;5\r\n")
    assert jacquard.find(tmp_path) == [a]
    assert jacquard.sniff(a)


@pytest.mark.parametrize(
    "data, ok",
    [
        (b"\xef\xbb\xbf\r\n\r\n1;2;3;4;5\r\n", True),
        (b"1 2\n3 4\n5 6\n7 8\n", False),  # Cornell corners
        (b"1;2;3;4\n", False),
        (b"a;b;c;d;e\n", False),
        (b"", False),
    ],
)
def test_sniff(tmp_path, data, ok):
    assert jacquard.sniff(write_file(tmp_path, "x_grasps.txt", data)) is ok


# -- bad input ----------------------------------------------------------------------------------
def test_bad_records_are_skipped_with_lines(tmp_path):
    data = (
        "\ufeff1;2;3;4;5\r\n"  # 1 good (BOM)
        "\r\n"  # 2 blank: ignored
        "1;2;3;4\r\n"  # 3 four fields
        "1;2;3;4;5;6\r\n"  # 4 six fields
        "1;2;abc;4;5\r\n"  # 5 non-numeric
        "1;2;3;nan;5\r\n"  # 6 NaN
        "1;2;3;4;inf\r\n"  # 7 infinite
        "1;2;3;0;5\r\n"  # 8 w = 0
        "1;2;3;4;-1\r\n"  # 9 h < 0
        "   \r\n"  # 10 blank
        "6;7;-45.5;8;9"  # 11 good, no final newline
    ).encode()
    f = write_file(tmp_path, "b_grasps.txt", data)
    (s,), skips = jacquard.read_file(f, tmp_path, OPTS)
    assert len(s.grasps) == 2
    np.testing.assert_array_equal(s.grasps.x, [1, 6])
    assert [k.line for k in skips] == [3, 4, 5, 6, 7, 8, 9]
    assert all(k.file == str(f) and k.count == 1 for k in skips)
    reasons = [k.reason for k in skips]
    assert "4 fields" in reasons[0] and "6 fields" in reasons[1]
    assert "non-numeric" in reasons[2]
    assert "NaN" in reasons[3] and "infinite" in reasons[4]
    assert "non-positive" in reasons[5] and "non-positive" in reasons[6]


@pytest.mark.parametrize("data", [b"", b"\r\n \r\n", b"\xef\xbb\xbf"])
def test_empty_file_is_a_sample_without_grasps(tmp_path, data):
    # No grasp lines: a scene with no grasps, not an error nor a skip; meta records the file.
    f = write_file(tmp_path, "e_grasps.txt", data)
    (s,), skips = jacquard.read_file(f, tmp_path, OPTS)
    assert (s.id, len(s.grasps), skips) == ("e", 0, [])
    assert s.meta["empty_files"] == {str(f): "grasps"}


def test_not_utf8_is_an_error(tmp_path):
    f = write_file(tmp_path, "u_grasps.txt", b"1;2;3;4;5\r\n\xff\xfe;1\r\n")
    with pytest.raises(DataError) as e:
        jacquard.read_file(f, tmp_path, OPTS)
    assert e.value.file == str(f) and e.value.line == 2


# -- writing ------------------------------------------------------------------------------------
def _check_written(text_bytes: bytes) -> None:
    assert text_bytes.endswith(b"\r\n")
    lines = text_bytes.split(b"\r\n")
    assert lines[-1] == b""  # every line, the last too, ends with CRLF
    for ln in lines[:-1]:
        assert b"\n" not in ln and b"\r" not in ln
        for v in ln.decode().split(";"):
            assert NUMBER.match(v), v


def test_corpus_roundtrip_same_values(corpus, tmp_path):
    root = corpus / "jacquard" / "Samples"
    ds = read_dir(root)
    rep = jacquard.write(ds, tmp_path, WriteOptions(images="none"))
    assert rep.skips == [] and rep.notes == [] and rep.images == 0
    assert rep.files == len(ds) and rep.grasps == ds.n_grasps
    for s in ds.samples:
        out = tmp_path / s.annotation.relative_to(root)  # same layout as the source
        data = out.read_bytes()
        _check_written(data)
        a, b = np.array(plain_parse(s.annotation)), np.array(plain_parse(out))
        assert a.shape == b.shape
        for j in (0, 1, 3, 4):
            np.testing.assert_allclose(b[:, j], a[:, j], rtol=0, atol=1e-6)
        dtheta = np.mod(b[:, 2] - a[:, 2] + 90, 180) - 90
        np.testing.assert_allclose(dtheta, 0, atol=1e-6)
        assert ((b[:, 2] >= -90) & (b[:, 2] < 90)).all()


def ggcnn_read(path: Path) -> list[list[float]]:
    """GG-CNN's Jacquard loop: text mode, ``l[:-1].split(';')`` (drops each line's last char)."""
    with open(path) as f:
        return [[float(v) for v in ln[:-1].split(";")] for ln in f]


finite = st.floats(-2000, 3000, allow_nan=False)
size = st.floats(0.01, 500)


@st.composite
def grasp_sets(draw):
    n = draw(st.integers(1, 12))
    cols = [draw(st.lists(s, min_size=n, max_size=n)) for s in (finite, finite, size, size)]
    phi = draw(st.lists(st.floats(-4 * math.pi, 4 * math.pi), min_size=n, max_size=n))
    return GraspSet.from_params(cols[0], cols[1], cols[2], cols[3], phi)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(g=grasp_sets())
def test_property_write_read_same_values(tmp_path_factory, g):
    tmp = tmp_path_factory.mktemp("j")
    ds = Dataset(samples=[Sample(id="3_obj", grasps=g)])
    rep = jacquard.write(ds, tmp, WriteOptions(images="none"))
    assert rep.grasps == len(g) and rep.skips == [] and rep.notes == []
    f = tmp / "3_obj_grasps.txt"
    _check_written(f.read_bytes())
    (s,), skips = jacquard.read_file(f, tmp, OPTS)
    assert skips == []
    r = s.grasps
    for a in ("x", "y", "w", "h"):
        np.testing.assert_allclose(getattr(r, a), getattr(g, a), rtol=0, atol=1e-6)
    dt = np.mod(r.theta - g.theta + np.pi / 2, np.pi) - np.pi / 2
    np.testing.assert_allclose(dt, 0, atol=1e-6 * math.pi / 180)
    # GG-CNN's loader, which cuts each line's last character, reads the same numbers.
    np.testing.assert_array_equal(np.array(ggcnn_read(f)), np.array(plain_parse(f)))


def test_number_format():
    got = plain_decimals(
        np.array([177.0, -0.0, 1e-11, -1e-11, 0.12345678905, 12345678.5, 1e20, -2.5])
    )
    # 1e-11 rounds to 0 at 10 places; 0.12345678905 → ...7890 or ...7891 (binary), not 11 digits.
    assert got[:4].tolist() == ["177", "0", "0", "0"]
    assert got[4] in ("0.123456789", "0.1234567891")
    assert got[5:].tolist() == ["12345678.5", "100000000000000000000", "-2.5"]


def test_write_negatives_quads_and_notes(tmp_path):
    # A Cornell-like quad, not a rectangle: (0,0) (10,0) (12,5) (0,5).
    # First-edge rectangle: centre = mean = (22/4, 10/4) = (5.5, 2.5), w = |p1-p0| = 10,
    # h = |p2-p1| = |(2, 5)| = √29 = 5.3851648071 (10 places), θ = atan2(0, 10) = 0°.
    quad = np.array([[[0, 0], [10, 0], [12, 5], [0, 5]]], float)
    rect = GraspSet.from_params([1, 2], [3, 4], [5, 6], [7, 8], [0.1, 0.2])
    neg = GraspSet.from_params([9, 9, 9], [9, 9, 9], [2, 2, 2], [1, 1, 1], [0, 0, 0], label=False)
    g = GraspSet.concat([GraspSet.from_corners(quad, name="mug", score=0.5), rect, neg])
    s2 = Sample(id="only_neg", grasps=neg)
    ds = Dataset(samples=[Sample(id="q", grasps=g), s2])
    rep = jacquard.write(ds, tmp_path, WriteOptions(images="none"))
    assert rep.files == 1 and rep.grasps == 3
    assert [(k.count, "negative" in k.reason) for k in rep.skips] == [(3, True), (3, True)]
    assert sum("first-edge rectangle" in n for n in rep.notes) == 1
    assert any("names and scores" in n for n in rep.notes)
    assert any("1 sample(s) without positive grasps" in n for n in rep.notes)
    assert not (tmp_path / "only_neg_grasps.txt").exists()
    first = (tmp_path / "q_grasps.txt").read_text().splitlines()[0]
    assert first == "5.5;2.5;0;10;5.3851648071"


def test_write_paths_subfolders_and_escape(tmp_path):
    g = GraspSet.from_params(1, 2, 3, 4, 0)
    ds = Dataset(
        samples=[
            Sample(id="a/b/0_x", grasps=g),
            Sample(id="1_y", grasps=g, meta={"jacquard_dir": "obj"}),
        ]
    )
    jacquard.write(ds, tmp_path / "o", WriteOptions(images="none"))
    assert (tmp_path / "o" / "a" / "b" / "0_x_grasps.txt").is_file()
    assert (tmp_path / "o" / "obj" / "1_y_grasps.txt").is_file()
    bad = Dataset(samples=[Sample(id="../evil", grasps=g)])
    with pytest.raises(DataError, match="leave the output folder"):
        jacquard.write(bad, tmp_path / "p", WriteOptions(images="none"))
    assert not (tmp_path / "evil_grasps.txt").exists()


def test_write_images_copy_link_reencode(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    rgb = np.random.default_rng(0).integers(0, 255, (20, 30, 3), dtype=np.uint8)
    cv2.imwrite(str(src / "a.png"), rgb)
    cv2.imwrite(str(src / "b.bmp"), rgb)  # not PNG: must be re-encoded
    depth = np.linspace(0.5, 1.5, 600, dtype=np.float32).reshape(20, 30)
    cv2.imwrite(str(src / "d.tiff"), depth)
    cv2.imwrite(str(src / "m.png"), (rgb[..., 0] > 128).astype(np.uint8) * 255)
    g = GraspSet.from_params(1, 2, 3, 4, 0)
    ds = Dataset(
        samples=[
            Sample(
                id="0_a", grasps=g, image=src / "a.png", depth=src / "d.tiff", mask=src / "m.png"
            ),
            Sample(id="0_b", grasps=g, image=src / "b.bmp"),
        ]
    )
    out = tmp_path / "copy"
    rep = jacquard.write(ds, out, WriteOptions(images="copy"))
    assert rep.images == 4
    assert (out / "0_a_RGB.png").read_bytes() == (src / "a.png").read_bytes()
    assert (out / "0_a_perfect_depth.tiff").read_bytes() == (src / "d.tiff").read_bytes()
    assert (out / "0_a_mask.png").read_bytes() == (src / "m.png").read_bytes()
    b = (out / "0_b_RGB.png").read_bytes()
    assert b.startswith(b"\x89PNG\r\n\x1a\n")
    np.testing.assert_array_equal(cv2.imread(str(out / "0_b_RGB.png")), rgb)
    out = tmp_path / "link"
    rep = jacquard.write(ds, out, WriteOptions(images="link"))
    assert (out / "0_a_RGB.png").is_symlink()
    assert (out / "0_a_RGB.png").resolve() == (src / "a.png").resolve()
    assert not (out / "0_b_RGB.png").is_symlink()
    assert any("re-encoded" in n for n in rep.notes)
    # Reading the written folder pairs the images again (links point outside it: allowed).
    (s,), _ = jacquard.read_file(
        out / "0_a_grasps.txt", out, ReadOptions(allow_outside_images=True)
    )
    assert s.image == out / "0_a_RGB.png" and s.mask == out / "0_a_mask.png"
    assert s.depth == out / "0_a_perfect_depth.tiff" and s.size == (30, 20)
    with pytest.raises(DataError, match="not found"):
        jacquard.write(
            Dataset(samples=[Sample(id="z", grasps=g, image=src / "gone.png")]),
            tmp_path / "z",
            WriteOptions(images="copy"),
        )


@pytest.mark.parametrize(
    "line, reason",
    [
        ("1;2;3;-inf;5", "NaN or infinite value"),
        ("1;2;1e400;4;5", "NaN or infinite value"),  # overflows while parsing
        ("1e308;2;3;1e308;5", "beyond"),  # finite, but the corners would overflow
        ("1;2;3;4;2e15", "beyond"),
    ],
)
def test_non_finite_and_huge_values_are_counted_skips(tmp_path, line, reason):
    f = write_file(tmp_path, "n_grasps.txt", f"1;2;3;4;5\r\n{line}\r\n6;7;8;9;10\r\n".encode())
    (s,), skips = jacquard.read_file(f, tmp_path, OPTS)
    assert [(k.file, k.line, k.count) for k in skips] == [(str(f), 2, 1)]
    assert reason in skips[0].reason
    np.testing.assert_array_equal(s.grasps.x, [1, 6])
    assert np.isfinite(s.grasps.corners).all()
