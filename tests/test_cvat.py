"""CVAT for images 1.1 XML (``cvat``): files written by hand from CVAT's documented layout, its
rotation rule (datumaro's: the box corners tl, tr, br, bl turned by ``rotation`` degrees with
x' = cx + cos·dx − sin·dy, y' = cy + sin·dx + cos·dy, i.e. clockwise on screen), bad input,
detection, writing, and round trips with Cornell and LabelImg2."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from conftest import (
    GRASP_ROWS,
    assert_cross_format_round_trips,
    assert_every_command_reads,
    polygon_gap,
    run_cli,
    write_png,
)
from hypothesis import given, settings
from lxml import etree

from graspdata import converters as C
from graspdata.converters import cvat
from graspdata.dataset import Dataset, Sample
from graspdata.errors import DataError
from graspdata.schema import GraspSet

HEAD = '<?xml version="1.0" encoding="utf-8"?>\n<annotations>\n  <version>1.1</version>\n'
META = "  <meta><task><name>t</name><mode>annotation</mode></task></meta>\n"


def _xml(*images: str, meta: str = META) -> str:
    return HEAD + meta + "".join(images) + "</annotations>\n"


def _image(name: str, *shapes: str, size=(64, 48)) -> str:
    inner = "".join(f"    {s}\n" for s in shapes)
    return (
        f'  <image id="0" name="{name}" width="{size[0]}" height="{size[1]}">\n{inner}  </image>\n'
    )


def _write(folder: Path, text: str, name: str = "annotations.xml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / name
    p.write_text(text, encoding="utf-8")
    return p


def _cvat_corners(xtl, ytl, xbr, ybr, rotation_deg) -> np.ndarray:
    """CVAT's (datumaro's) rule, written out: tl, tr, br, bl turned about the centre."""
    cx, cy = (xtl + xbr) / 2, (ytl + ybr) / 2
    a = math.radians(rotation_deg)
    out = []
    for x, y in ((xtl, ytl), (xbr, ytl), (xbr, ybr), (xtl, ybr)):
        dx, dy = x - cx, y - cy
        out.append(
            (cx + math.cos(a) * dx - math.sin(a) * dy, cy + math.sin(a) * dx + math.cos(a) * dy)
        )
    return np.array(out)


BOX = (
    '<box label="mug" occluded="1" xtl="10" ytl="20" xbr="50" ybr="30" rotation="30" z_order="2"/>'
)
POLY = '<polygon label="grasp" occluded="0" points="5,5;15,5;16,9;5,8" z_order="0"/>'


def test_hand_written_box_and_polygon(tmp_path):
    src = tmp_path / "task"
    _write(src, _xml(_image("img1.png", BOX, POLY)))
    write_png(src / "images" / "img1.png", 64, 48)
    ds = C.read(src)
    assert ds.format == "cvat"
    (s,) = ds.samples
    assert s.id == "img1" and s.image == src / "images" / "img1.png" and s.size == (64, 48)
    g = s.grasps
    np.testing.assert_allclose(g.corners[0], _cvat_corners(10, 20, 50, 30, 30), atol=1e-12)
    np.testing.assert_allclose(g.corners[1], [[5, 5], [15, 5], [16, 9], [5, 8]])
    # the box's top edge (xbr - xtl) is the opening; its height the jaw; θ = rotation
    assert g.w[0] == pytest.approx(40) and g.h[0] == pytest.approx(10)
    assert g.theta[0] == pytest.approx(math.radians(30))
    assert list(g.name) == ["mug", "grasp"]
    assert g.data["occluded"].tolist() == [True, False]
    assert g.data["z_order"].tolist() == [2, 0]
    assert g.data["polygon"].tolist() == [False, True]
    assert ds.skips == []


def test_rotation_is_clockwise_on_screen(tmp_path):
    # 90° clockwise on screen turns the top edge (pointing +x) to point down (+y).
    _write(
        tmp_path,
        _xml(_image("a", '<box label="g" xtl="0" ytl="0" xbr="20" ybr="10" rotation="90"/>')),
    )
    g = C.read(tmp_path).samples[0].grasps
    e0 = g.corners[0, 1] - g.corners[0, 0]
    np.testing.assert_allclose(e0, [0, 20], atol=1e-12)


def test_opening_along_h(tmp_path):
    _write(tmp_path, _xml(_image("a", '<box label="g" xtl="0" ytl="0" xbr="20" ybr="10"/>')))
    g = C.read(tmp_path, opts=C.ReadOptions(opening_edge="h")).samples[0].grasps
    assert g.w[0] == pytest.approx(10) and g.h[0] == pytest.approx(20)
    assert g.theta[0] == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(
    ("shape", "reason"),
    [
        (
            '<box label="g" xtl="0" ytl="0" xbr="9" ybr="9" rotation="abc"/>',
            "rotation 'abc' is not a number",
        ),
        ('<box label="g" xtl="0" ytl="0" xbr="9" ybr="9" rotation="nan"/>', "not a finite number"),
        ('<box label="g" xtl="0" ytl="0" xbr="9" ybr="9" rotation="1e300"/>', "overflow"),
        ('<box label="g" ytl="0" xbr="9" ybr="9"/>', "<box> has no xtl"),
        ('<box label="g" xtl="9" ytl="0" xbr="9" ybr="9"/>', "has no positive size"),
        ('<polygon label="g" points="0,0;9,0;9,9"/>', "has 3 points; a grasp needs 4"),
        ('<polygon label="g" points="0,0;9,0;9,9;0,9;0,5"/>', "has 5 points; a grasp needs 4"),
        ('<polygon label="g" points="0,0;9,x;9,9;0,9"/>', "are not x,y numbers"),
        ('<polygon label="g" points="0,0,1;9,0;9,9;0,9"/>', "are not x,y pairs"),
        ('<polygon label="g" points="0,0;0,0;9,9;0,9"/>', "zero-length"),
        ('<polygon label="g"/>', "<polygon> has no points"),
        ('<polyline label="g" points="0,0;9,9"/>', "<polyline> is not a grasp"),
        ('<points label="g" points="0,0"/>', "<points> is not a grasp"),
        ('<ellipse label="g" cx="5" cy="5" rx="2" ry="2"/>', "<ellipse> is not a grasp"),
    ],
)
def test_bad_shapes_are_counted_skips_with_their_line(tmp_path, shape, reason):
    good = '<box label="g" xtl="0" ytl="0" xbr="9" ybr="9"/>'
    _write(tmp_path, _xml(_image("a", good, shape)))
    ds = C.read(tmp_path)
    assert len(ds.samples[0].grasps) == 1
    (skip,) = ds.skips
    assert reason in skip.reason and skip.count == 1
    assert skip.line == 7  # the shape's own line (head 3, meta 1, image 1, good box 1)


def test_tracks_and_nameless_images_are_counted(tmp_path):
    box = '<box frame="{}" xtl="0" ytl="0" xbr="9" ybr="9"/>'
    track = f'  <track id="0" label="g">{box.format(0)}{box.format(1)}</track>\n'
    nameless = f'  <image id="1" width="9" height="9">{box.format(0)}</image>\n'
    _write(tmp_path, _xml(_image("a"), track, nameless))
    ds = C.read(tmp_path)
    assert [s.id for s in ds.samples] == ["a"] and len(ds.samples[0].grasps) == 0
    reasons = sorted((k.reason, k.count) for k in ds.skips)
    assert reasons == [
        ("<image> has no name: left out", 1),
        ("<track> (CVAT for video) not read: export the task as CVAT for images", 2),
    ]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            HEAD.replace("<annotations>", '<!DOCTYPE annotations [<!ENTITY x "y">]>\n<annotations>')
            + "</annotations>",
            "DOCTYPE",
        ),
        (
            '<?xml version="1.0"?>\n<annotations><version>1.1</version><image name="a">',
            "XML syntax error",
        ),
    ],
)
def test_unreadable_files_are_one_line_errors(tmp_path, text, message):
    p = _write(tmp_path, text)
    with pytest.raises(DataError, match=message) as e:
        cvat.read_file(p)
    assert e.value.file == str(p)
    code, out = run_cli("stats", p, "--from", "cvat")
    assert code == 1 and message in out and "Traceback" not in out


def test_root_must_be_annotations(tmp_path):
    p = _write(tmp_path, "<annotation><filename>a.png</filename></annotation>", "x.xml")
    with pytest.raises(DataError, match="root element is <annotation>, not <annotations>"):
        cvat.read_file(p)


def test_missing_image_is_kept_without_image_and_counted_when_converting(tmp_path):
    _write(tmp_path / "src", _xml(_image("gone.png", BOX)))
    ds = C.read(tmp_path / "src")
    assert ds.samples[0].image is None and ds.skips == []
    code, out = run_cli("convert", tmp_path / "src", tmp_path / "out", "--to", "cornell")
    assert code == 0 and "no image file found, none copied" in out
    code, out = run_cli(
        "convert", tmp_path / "src", tmp_path / "out2", "--to", "cornell", "--strict"
    )
    assert code == 1 and not (tmp_path / "out2").exists()
    code, out = run_cli("validate", tmp_path / "src")
    assert "[missing-image] no image file found" in out


def test_strict_fails_on_a_bad_shape(tmp_path):
    _write(tmp_path / "src", _xml(_image("a", BOX, '<polygon label="g" points="0,0;1,1;2,2"/>')))
    code, out = run_cli(
        "convert", tmp_path / "src", tmp_path / "out", "--to", "csv", "--strict", "--images", "none"
    )
    assert code == 1 and "has 3 points" in out and not (tmp_path / "out").exists()


def test_sniff_takes_cvat_and_nothing_else(tmp_path):
    c = _write(tmp_path, _xml(_image("a", BOX)), "c.xml")
    voc = _write(tmp_path, "<annotation><filename>a.png</filename><size/></annotation>", "v.xml")
    other = _write(tmp_path, "<annotations><foo/></annotations>", "o.xml")
    assert cvat.sniff(c) and not cvat.sniff(voc) and not cvat.sniff(other)
    assert not C.get("labelimg2").sniff(c)
    assert cvat.find(tmp_path) == [c]
    assert C.detect(c) == "cvat"


def _parse_written(path: Path) -> list[tuple[str, np.ndarray]]:
    """(label, corners) of every shape in a written file, by CVAT's own rule."""
    out = []
    for shape in etree.parse(str(path)).getroot().iter("box", "polygon"):
        if shape.tag == "box":
            v = [float(shape.get(k)) for k in ("xtl", "ytl", "xbr", "ybr", "rotation")]
            out.append((shape.get("label"), _cvat_corners(*v)))
        else:
            pts = [[float(t) for t in p.split(",")] for p in shape.get("points").split(";")]
            out.append((shape.get("label"), np.array(pts)))
    return out


def test_written_file_has_meta_labels_and_corners_by_cvat_rule(tmp_path):
    rect = GraspSet.from_params([30, 20], [20, 30], [12, 8], [4, 6], [0.3, 4.0])
    quad = np.array([[[10, 10], [20, 10], [21, 15], [10, 14]]], float)
    mirrored = rect.corners[:1, ::-1]  # a rectangle wound the other way
    corners = np.concatenate([rect.corners, quad, mirrored])
    g = GraspSet.from_corners(
        corners, name=["cup", "", "cup", "bad\x01name"], label=[True, True, True, True]
    )
    neg = GraspSet.from_params([5], [5], [4], [2], [0.0], label=[False])
    ds = Dataset([Sample("s1", GraspSet.concat([g, neg]), size=(60, 40))])
    rep = C.write(ds, tmp_path, "cvat", C.WriteOptions(images="none"))
    assert rep.grasps == 4 and [k.count for k in rep.skips] == [1]
    assert any("U+FFFD" in n for n in rep.notes)
    root = etree.parse(str(tmp_path / "annotations.xml")).getroot()
    assert root.findtext("version") == "1.1"
    labels = [e.text for e in root.iterfind("meta/task/labels/label/name")]
    assert sorted(labels) == sorted(["cup", "grasp", "bad\ufffdname"])
    img = root.find("image")
    assert (img.get("name"), img.get("width"), img.get("height")) == ("s1", "60", "40")
    tags = [e.tag for e in img]
    assert tags == ["box", "box", "polygon", "polygon"]  # the quad and the mirrored one
    for (label, c), want, name in zip(
        _parse_written(tmp_path / "annotations.xml"),
        corners,
        ["cup", "grasp", "cup", "bad\ufffdname"],
        strict=True,
    ):
        assert label == name
        np.testing.assert_allclose(c, want, atol=1e-9)


def test_images_are_copied_under_images_and_found_again(tmp_path):
    png = tmp_path / "pics" / "pcd0100r.png"
    write_png(png, 40, 30)
    ds = Dataset([Sample("01/pcd0100", GraspSet.from_params([9], [9], [6], [3], [0.0]), image=png)])
    C.write(ds, tmp_path / "out", "cvat", C.WriteOptions(images="copy"))
    assert (tmp_path / "out" / "images" / "01" / "pcd0100.png").is_file()
    back = C.read(tmp_path / "out")
    (s,) = back.samples
    assert s.id == "01/pcd0100" and s.size == (40, 30)
    assert s.image == tmp_path / "out" / "images" / "01" / "pcd0100.png"
    C.write(ds, tmp_path / "none", "cvat", C.WriteOptions(images="none"))
    # without images, the image's own name, as a CVAT task holding the originals needs
    assert (
        etree.parse(str(tmp_path / "none" / "annotations.xml")).find("image").get("name")
        == "pcd0100r.png"
    )


@settings(max_examples=25, deadline=None)
@given(GRASP_ROWS)
def test_round_trips_with_cornell_and_labelimg2_keep_polygons(tmp_path_factory, rows):
    assert_cross_format_round_trips(rows, (1024, 1024), "cvat", tmp_path_factory.mktemp("rt"))


def test_to_itself_keeps_corners_in_order(tmp_path):
    quad = np.array([[[10.5, 10], [20, 10.25], [21, 15], [10, 14]]])
    g = GraspSet.concat(
        [GraspSet.from_corners(quad), GraspSet.from_params([40], [30], [9], [3], [5.5])]
    )
    ds = Dataset([Sample("a", g)])
    C.write(ds, tmp_path / "1", "cvat", C.WriteOptions(images="none"))
    back = C.read(tmp_path / "1")
    np.testing.assert_allclose(back.samples[0].grasps.corners, g.corners, atol=1e-9)


HAND = _xml(
    _image(
        "scene1.png",
        '<box label="grasp" occluded="0" xtl="20.5" ytl="30" xbr="60.5" ybr="42" '
        'rotation="15.5" z_order="0"/>',
        '<polygon label="grasp" occluded="0" points="70,10;90,12;89,20;69,18" z_order="0"/>',
        size=(128, 96),
    )
)


def test_cli_converts_a_hand_written_file_to_cornell_and_labelimg2_and_back(tmp_path):
    src = tmp_path / "task"
    _write(src, HAND)
    write_png(src / "images" / "scene1.png", 128, 96)
    want = C.read(src).samples[0].grasps.corners
    for fmt in ("cornell", "labelimg2"):
        code, out = run_cli("convert", src, tmp_path / fmt, "--to", fmt)
        assert code == 0, out
        code, out = run_cli("convert", tmp_path / fmt, tmp_path / f"{fmt}_cvat", "--to", "cvat")
        assert code == 0, out
        back = C.read(tmp_path / f"{fmt}_cvat").samples[0]
        assert back.image is not None
        # Cornell keeps the quad; LabelImg2 writes it as its first-edge rectangle (a note)
        tol = 1e-6 if fmt == "cornell" else None
        if tol:
            np.testing.assert_allclose(back.grasps.corners, want, atol=tol)
        else:
            assert polygon_gap(want[:1], back.grasps.corners[:1]) < 1e-6


def test_every_command_reads_it(tmp_path):
    src = tmp_path / "task"
    _write(src, HAND)
    write_png(src / "images" / "scene1.png", 128, 96)
    assert_every_command_reads(src, tmp_path)


def test_unreadable_image_size_is_a_counted_note_and_the_header_is_used(tmp_path):
    text = _xml('  <image id="0" name="a.png" width="wide" height="48">\n  </image>\n')
    _write(tmp_path, text)
    write_png(tmp_path / "a.png", 30, 20)
    ds = C.read(tmp_path)
    assert ds.samples[0].size == (30, 20)  # from the PNG header
    (skip,) = ds.skips
    assert "width/height 'wide'/'48': size unknown" in skip.reason and skip.count == 0


def test_real_cornell_quads_survive_cvat_exactly(corpus, tmp_path):
    ds = C.read(corpus / "cornell-release", "cornell")
    pos = Dataset([Sample(s.id, s.grasps.positives(), size=s.size) for s in ds.samples])
    C.write(pos, tmp_path / "cvat", "cvat", C.WriteOptions(images="none"))
    back = {s.id: s for s in C.read(tmp_path / "cvat")}
    assert sorted(back) == sorted(s.id for s in pos.samples)
    shapes = Counter(
        e.tag for e in etree.parse(str(tmp_path / "cvat" / cvat.FILENAME)).iter("box", "polygon")
    )
    assert shapes["polygon"] > 0  # hand-clicked quads are polygons
    for s in pos.samples:
        np.testing.assert_allclose(back[s.id].grasps.corners, s.grasps.corners, atol=1e-9)


@pytest.mark.parametrize(
    ("name", "sid"),
    [
        ("sub/b.jpg", "sub/b"),
        ("../../up/c.png", "c"),
        ("/abs/d.png", "d"),
        ("C:\\pics\\e.png", "e"),
        ("f", "f"),
    ],
)
def test_sample_ids_never_leave_the_output_folder(tmp_path, name, sid):
    _write(tmp_path / "src", _xml(_image(name, BOX)))
    ds = C.read(tmp_path / "src")
    assert [s.id for s in ds.samples] == [sid]
    C.write(ds, tmp_path / "out", "cornell", C.WriteOptions(images="none"))
    assert C.read(tmp_path / "out").n_grasps == 1


def test_opening_along_h_written_and_read_back(tmp_path):
    g = GraspSet.from_params([40, 20], [30, 25], [12, 9], [4, 3], [0.4, 3.5])
    C.write(
        Dataset([Sample("a", g)]), tmp_path, "cvat", C.WriteOptions(images="none", opening_edge="h")
    )
    box = etree.parse(str(tmp_path / cvat.FILENAME)).find("image/box")
    # the opening (w = 12) lies along the box's height
    assert float(box.get("ybr")) - float(box.get("ytl")) == pytest.approx(12)
    back = C.read(tmp_path, opts=C.ReadOptions(opening_edge="h")).samples[0].grasps
    np.testing.assert_allclose(back.corners, g.corners, atol=1e-9)
