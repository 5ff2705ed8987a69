"""LabelImg2 / roLabelImg XML: the real files, the tools' corner formula, what each tool's own
reader accepts, round trips, and hostile or broken input."""

from __future__ import annotations

import ast
import base64
import json
import math
import os
import re
import tempfile
import threading
from dataclasses import replace
from pathlib import Path
from xml.sax.saxutils import escape

import cv2
import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree

from graspdata import converters
from graspdata.cli import main
from graspdata.converters import labelimg2, rolabelimg, voc_read, voc_write, xmlsafe
from graspdata.converters.base import ReadOptions, WriteOptions
from graspdata.converters.numbers import plain_decimal_strings, plain_decimals
from graspdata.dataset import Dataset, Sample
from graspdata.errors import DataError, Skip
from graspdata.schema import GraspSet

TWO_PI = 2 * math.pi
NUMBER = re.compile(r"^-?\d+\.\d{1,10}$")  # robndbox values: plain decimal, always a point
INT = re.compile(r"^-?\d+$")


# -- helpers: what the tools themselves do (from their code), written independently of graspdata ---
def rotate_point(xc, yc, xp, yp, theta):
    """Both tools' ``rotatePoint`` (pascal_voc_io.py); they call it with -angle."""
    xoff, yoff = xp - xc, yp - yc
    c, s = math.cos(theta), math.sin(theta)
    return xc + c * xoff + s * yoff, yc - s * xoff + c * yoff


def tool_polygon(cx, cy, w, h, angle):
    return [
        rotate_point(cx, cy, cx + dx * w / 2, cy + dy * h / 2, -angle)
        for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1))
    ]


def rolabelimg_tool_read(path: Path) -> list[tuple[str, list]]:
    """roLabelImg's reader rules: <filename> read unconditionally, <type> required in lower case
    (missing: the app aborts; other spelling: the object is skipped), int() bndbox corners."""
    root = etree.parse(str(path)).getroot()
    _ = root.find("filename").text  # AttributeError when missing, as in the tool
    shapes = []
    for obj in root.findall("object"):
        t = obj.find("type")
        assert t is not None, "roLabelImg aborts on an object without <type>"
        label = obj.find("name").text
        if t.text == "bndbox":
            b = obj.find("bndbox")
            x0, y0, x1, y1 = (int(b.find(k).text) for k in ("xmin", "ymin", "xmax", "ymax"))
            shapes.append((label, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]))
        elif t.text == "robndbox":
            r = obj.find("robndbox")
            v = [float(r.find(k).text) for k in ("cx", "cy", "w", "h", "angle")]
            shapes.append((label, tool_polygon(*v)))
    return shapes


def labelimg2_tool_read(path: Path) -> list[tuple[str, list]]:
    """LabelImg2's reader rules: loads nothing without <size>, <depth> or <filename>; numbers
    go through Python's eval (literal_eval here: same acceptance for numbers, so '08' fails);
    bndbox values truncated to int; <bndbox> preferred when both are present; <type> ignored."""
    root = etree.parse(str(path)).getroot()
    size = root.find("size")
    assert size is not None and size.find("depth") is not None, "LabelImg2 loads nothing"
    assert root.find("filename") is not None, "LabelImg2 loads nothing"
    _ = [int(ast.literal_eval(size.find(k).text)) for k in ("width", "height", "depth")]
    shapes = []
    for obj in root.findall("object"):
        label = obj.find("name").text
        b = obj.find("bndbox")
        if b is not None:
            x0, y0, x1, y1 = (
                int(ast.literal_eval(b.find(k).text)) for k in ("xmin", "ymin", "xmax", "ymax")
            )
            shapes.append((label, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]))
        else:
            r = obj.find("robndbox")
            v = [float(ast.literal_eval(r.find(k).text)) for k in ("cx", "cy", "w", "h", "angle")]
            shapes.append((label, tool_polygon(*v)))
    return shapes


def same_polygon(a, b, tol=1e-5) -> bool:
    """Same four vertices in the same cyclic order (any start, either direction)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    for seq in (b, b[::-1]):
        for k in range(4):
            if np.abs(np.roll(seq, k, axis=0) - a).max() <= tol:
                return True
    return False


def raw_objects(path: Path) -> list[dict]:
    """The objects of an XML file as plain lxml sees them (text values, no graspdata code)."""
    out = []
    for obj in etree.parse(str(path)).getroot().findall("object"):
        r, b = obj.find("robndbox"), obj.find("bndbox")
        d = {"name": obj.find("name").text}
        if r is not None:
            d["kind"] = "robndbox"
            d["text"] = [r.find(k).text for k in ("cx", "cy", "w", "h", "angle")]
        else:
            d["kind"] = "bndbox"
            d["text"] = [b.find(k).text for k in ("xmin", "ymin", "xmax", "ymax")]
        d["values"] = [float(t) for t in d["text"]]
        out.append(d)
    return out


def circ(a: float, b: float, period: float) -> float:
    d = (a - b) % period
    return min(d, period - d)


def read_one(path: Path, **opts) -> tuple[Sample, list]:
    samples, skips = voc_read.read_file(path, path.parent, ReadOptions(**opts))
    assert len(samples) == 1
    return samples[0], skips


L2_OBJ = """\t<object>
\t\t<name>{name}</name>
\t\t<pose>Unspecified</pose>
\t\t<truncated>0</truncated>
\t\t<difficult>{difficult}</difficult>
{box}\t\t<extra/>
\t</object>
"""
RO_OBJ = """  <object>
    <type>{kind}</type>
    <name>{name}</name>
    <pose>Unspecified</pose>
    <truncated>0</truncated>
    <difficult>{difficult}</difficult>
{box}  </object>
"""


def xml_text(objects, dialect="labelimg2", filename="img.png", size=(640, 480), verified=False):
    """A file in ``dialect``'s own layout. objects: (kind, name, values, difficult)."""
    ind = "\t" if dialect == "labelimg2" else "  "
    ver = ' verified="yes"' if verified else ("" if dialect == "labelimg2" else ' verified="no"')
    head = (
        f"<annotation{ver}>\n{ind}<folder>f</folder>\n{ind}<filename>{filename}</filename>\n"
        f"{ind}<size>\n{ind * 2}<width>{size[0]}</width>\n{ind * 2}<height>{size[1]}</height>\n"
        f"{ind * 2}<depth>3</depth>\n{ind}</size>\n{ind}<segmented>0</segmented>\n"
    )
    body = []
    for kind, name, values, difficult in objects:
        keys = (
            ("cx", "cy", "w", "h", "angle")
            if kind == "robndbox"
            else ("xmin", "ymin", "xmax", "ymax")
        )
        inner = "".join(f"{ind * 3}<{k}>{v}</{k}>\n" for k, v in zip(keys, values, strict=True))
        box = f"{ind * 2}<{kind}>\n{inner}{ind * 2}</{kind}>\n"
        name = escape(name).replace("\r", "&#13;")
        tpl = L2_OBJ if dialect == "labelimg2" else RO_OBJ
        body.append(tpl.format(name=name, difficult=int(difficult), box=box, kind=kind))
    return head + "".join(body) + "</annotation>\n"


def write_xml(tmp: Path, name: str, objects, **kw) -> Path:
    p = tmp / name
    p.write_text(xml_text(objects, **kw), encoding="utf-8")
    return p


def one_ro(cx, cy, w, h, angle, name="g"):
    return [("robndbox", name, [repr(float(v)) for v in (cx, cy, w, h, angle)], 0)]


# -- the real files --------------------------------------------------------------------------
# (rotated, axis-aligned) objects per file, counted in the files (`grep -c '<robndbox>'` and
# `grep -c '<bndbox>'`, each checked against the <object> count).
CORPUS_COUNTS = {
    "labelimg2/R-CenterNet/Annotations/001.xml": (1, 0),
    "labelimg2/R-CenterNet/Annotations/002.xml": (7, 0),
    "labelimg2/R-CenterNet/Annotations/003.xml": (5, 0),
    "labelimg2/R-CenterNet/Annotations/004.xml": (7, 0),
    "labelimg2/R-CenterNet/Annotations/005.xml": (2, 0),
    "labelimg2/R-CenterNet/imgs/001.xml": (1, 0),
    "labelimg2/R-CenterNet/imgs/024.xml": (26, 0),
    "labelimg2/R-CenterNet/imgs/027.xml": (21, 0),
    "rolabelimg/matlab-example/exampleXml.xml": (7, 0),
    # the Pascal VOC layout (images in ../JPEGImages); 1_130_60_0_10056 has no <object> at all
    "rolabelimg/HIT-UAV-voc/Annotations/0_100_30_0_03280.xml": (9, 0),
    "rolabelimg/HIT-UAV-voc/Annotations/0_130_80_0_09831.xml": (13, 0),
    "rolabelimg/HIT-UAV-voc/Annotations/0_70_40_0_06739.xml": (16, 0),
    "rolabelimg/HIT-UAV-voc/Annotations/0_80_80_0_02256.xml": (12, 0),
    "rolabelimg/HIT-UAV-voc/Annotations/1_110_60_0_09118.xml": (8, 0),
    "rolabelimg/HIT-UAV-voc/Annotations/1_120_80_0_02970.xml": (8, 0),
    "rolabelimg/HIT-UAV-voc/Annotations/1_130_60_0_07248.xml": (13, 0),
    "rolabelimg/HIT-UAV-voc/Annotations/1_130_60_0_10056.xml": (0, 0),
    "rolabelimg/HIT-UAV-voc/Annotations/1_60_50_0_00305.xml": (8, 0),
    "rolabelimg/roLabelImg-demo/demo.xml": (2, 2),
    "rolabelimg/roLabelImg-demo/demo2.xml": (2, 0),
    "rolabelimg/roLabelImg-demo/demo3.xml": (2, 2),
    "rolabelimg/roLabelImg-demo/demo4.xml": (1, 0),
}


def test_corpus_every_file_reads_with_its_counts(corpus):
    found = sorted(
        str(p.relative_to(corpus))
        for d in ("labelimg2", "rolabelimg")
        for p in voc_read.find(corpus / d)
    )
    assert found == sorted(CORPUS_COUNTS)
    for rel, (n_ro, n_bb) in CORPUS_COUNTS.items():
        dialect = rel.split("/")[0]
        reader = {"labelimg2": labelimg2, "rolabelimg": rolabelimg}[dialect]
        (s,), skips = reader.read_file(corpus / rel, corpus, ReadOptions())
        assert skips == [], rel
        assert len(s.grasps) == n_ro + n_bb, rel
        assert int(s.grasps.data["bndbox"].sum()) == n_bb, rel
        assert s.meta["dialect"] == dialect
        # a file without objects shows no dialect: it reads as its folder's (reader's)
        shown = dialect if n_ro + n_bb else None
        assert labelimg2.dialect_of(corpus / rel) == rolabelimg.dialect_of(corpus / rel) == shown
        assert labelimg2.sniff(corpus / rel) and rolabelimg.sniff(corpus / rel)
        assert s.id == Path(rel).stem and s.size is not None
        if "HIT-UAV" not in rel:  # (HIT-UAV keeps its images in ../JPEGImages)
            assert s.image is None
        # --bndbox skip leaves the axis-aligned objects out, one counted Skip each.
        s2, skips2 = read_one(corpus / rel, bndbox="skip")
        assert len(s2.grasps) == n_ro and len(skips2) == n_bb


def test_corpus_folders_detect_as_their_dialect(corpus):
    assert converters.detect(corpus / "labelimg2") == "labelimg2"
    assert converters.detect(corpus / "rolabelimg") == "rolabelimg"
    ds = converters.read(corpus / "rolabelimg")
    assert ds.format == "rolabelimg" and ds.n_grasps == 105 and ds.skips == []  # 18 + 87
    assert len(ds) == 14 and {s.meta["dialect"] for s in ds} == {"rolabelimg"}
    empty = [s for s in ds if len(s.grasps) == 0]
    assert [s.id for s in empty] == ["1_130_60_0_10056"]


def test_files_without_objects_do_not_decide_the_dialect(tmp_path):
    """60 empty files sort first (more than the 50 files detect looks at), two with objects."""
    for i in range(60):
        write_xml(tmp_path, f"a{i:02d}.xml", [], dialect="rolabelimg")
    for i in range(2):
        write_xml(tmp_path, f"z{i}.xml", one_ro(5, 5, 2, 2, 0.1), dialect="rolabelimg")
    assert (
        labelimg2.sniff(tmp_path / "a00.xml") and labelimg2.dialect_of(tmp_path / "a00.xml") is None
    )
    assert converters.detect(tmp_path) == "rolabelimg"
    ds = converters.read(tmp_path)
    assert len(ds) == 62 and ds.n_grasps == 2 and ds.skips == []
    assert {s.meta["dialect"] for s in ds} == {"rolabelimg"}
    # only files without objects: nothing decides, both readers read them alike → labelimg2
    for i in range(2):
        (tmp_path / f"z{i}.xml").unlink()
    assert converters.detect(tmp_path) == "labelimg2"
    assert converters.read(tmp_path).n_grasps == 0


def test_corpus_file_without_objects(corpus, tmp_path):
    src = corpus / "rolabelimg/HIT-UAV-voc/Annotations/1_130_60_0_10056.xml"
    assert b"<object" not in src.read_bytes()
    assert converters.detect(corpus / "rolabelimg/HIT-UAV-voc") == "rolabelimg"
    (tmp_path / src.name).write_bytes(src.read_bytes())  # a folder of just that file
    assert converters.detect(tmp_path) == "labelimg2"  # nothing decides: no failure
    ds = converters.read(tmp_path, "rolabelimg")
    (s,) = ds.samples
    assert len(s.grasps) == 0 and s.size == (640, 512) and s.meta["depth"] == 1
    assert s.meta["dialect"] == "rolabelimg" and ds.skips == []
    # validate: information, not an error (with its image beside it, nothing else to say)
    cv2.imwrite(str(tmp_path / "1_130_60_0_10056.jpg"), np.zeros((512, 640), np.uint8))
    r = CliRunner().invoke(main, ["validate", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["errors"] == doc["warnings"] == 0
    assert [(p["level"], p["code"]) for p in doc["problems"]] == [("info", "no-grasps")]


def test_corpus_metadata_of_demo3(corpus):
    s, _ = read_one(corpus / "rolabelimg/roLabelImg-demo/demo3.xml")
    assert s.size == (799, 401)
    m = s.meta
    assert m["verified"] is True and m["folder"] == "demo" and m["filename"] == "demo3"
    assert m["path"] == "/Users/haoyou/Codes/labelImg/demo/demo3.jpg" and m["depth"] == 3
    assert s.grasps.data["bndbox"].tolist() == [True, True, False, False]
    assert list(s.grasps.name) == ["dog", "cat", "person", "tv"]
    # dog: <bndbox> 354 162 499 269 → corners as the box's own, θ = 0.
    g = s.grasps[0]
    assert np.array_equal(g.corners[0], [[354, 162], [499, 162], [499, 269], [354, 269]])
    # centre (354+499)/2 = 426.5, (162+269)/2 = 215.5; w = 499-354 = 145, h = 269-162 = 107
    assert np.allclose(g.params[0], [426.5, 215.5, 145, 107, 0])


def test_corpus_corners_by_hand(corpus):
    """Annotations/001.xml: cx 602.1491, cy 523.8509, w 93, h 105, angle 0.54.
    cos 0.54 = 0.8577086814, sin 0.54 = 0.5141359917
    p0x = 602.1491 - 46.5·0.8577086814 + 52.5·0.5141359917 = 602.1491 - 39.8834537 + 26.9921396
        = 589.2577859
    p0y = 523.8509 - 46.5·0.5141359917 - 52.5·0.8577086814 = 523.8509 - 23.9073236 - 45.0297058
        = 454.9138706
    p1 = p0 + 93·(cos, sin) = (589.2577859 + 79.7669074, 454.9138706 + 47.8146472)
       = (669.0246933, 502.7285178)
    p2 = p1 + 105·(-sin, cos) = (669.0246933 - 53.9842791, 502.7285178 + 90.0594115)
       = (615.0404142, 592.7879293)
    p3 = p0 + 105·(-sin, cos) = (535.2735068, 544.9732821)"""
    s, _ = read_one(corpus / "labelimg2/R-CenterNet/Annotations/001.xml")
    expected = [
        [589.2577859, 454.9138706],
        [669.0246933, 502.7285178],
        [615.0404142, 592.7879293],
        [535.2735068, 544.9732821],
    ]
    assert np.abs(s.grasps.corners[0] - expected).max() < 1e-6
    assert np.allclose(s.grasps.params[0], [602.1491, 523.8509, 93, 105, 0.54])
    # and the tool's rotatePoint(…, -angle) gives the same
    assert np.abs(np.array(tool_polygon(602.1491, 523.8509, 93, 105, 0.54)) - expected).max() < 1e-6


def test_corpus_facing_kept_for_angles_past_pi(corpus):
    # imgs/024.xml object 1: angle 3.383185 (LabelImg2's [0, 2π) range): θ = 3.383185 - π,
    # the corners keep p0→p1 pointing at 3.383185.
    s, _ = read_one(corpus / "labelimg2/R-CenterNet/imgs/024.xml")
    g = s.grasps[0]
    assert g.theta[0] == pytest.approx(3.383185 - math.pi, abs=1e-12)
    assert g.direction[0] == pytest.approx(3.383185, abs=1e-9)


def test_corpus_round_trips_in_both_dialects(corpus, tmp_path):
    for rel in CORPUS_COUNTS:
        src = corpus / rel
        s, _ = read_one(src)
        orig = raw_objects(src)
        for dialect, period in (("labelimg2", TWO_PI), ("rolabelimg", math.pi)):
            out = tmp_path / dialect / Path(rel).parent
            rep = converters.write(Dataset([s]), out, dialect, WriteOptions(images="none"))
            assert rep.files == 1 and rep.skips == [] and rep.notes == []
            back = raw_objects(out / Path(rel).name)
            assert len(back) == len(orig)
            for a, b in zip(orig, back, strict=True):
                assert (a["name"], a["kind"]) == (b["name"], b["kind"])
                if a["kind"] == "bndbox":
                    assert a["text"] == b["text"]  # the same integers, written back as bndbox
                else:
                    assert np.allclose(a["values"][:4], b["values"][:4], rtol=0, atol=1e-6)
                    assert circ(a["values"][4], b["values"][4], period) < 1e-6
            s2, skips = read_one(out / Path(rel).name)
            assert skips == [] and s2.size == s.size
            assert np.allclose(s2.grasps.params[:, :4], s.grasps.params[:, :4], atol=1e-6)
            assert all(
                circ(a, b, math.pi) < 1e-6
                for a, b in zip(s2.grasps.theta, s.grasps.theta, strict=True)
            )


# -- the tools' formula, by hand ----------------------------------------------------------------
# cx 100, cy 50, w 40, h 20; u = (cos α, sin α), v = (-sin α, cos α);
# p0 = c - 20u - 10v, p1 = c + 20u - 10v, p2 = c + 20u + 10v, p3 = c - 20u + 10v.
FORMULA_CASES = [
    # α = 0: u = (1, 0), v = (0, 1)
    ("0.0", [[80, 40], [120, 40], [120, 60], [80, 60]], 0.0, 0.0),
    # α = π/2: u = (0, 1), v = (-1, 0): p0 = (100+10, 50-20)
    (repr(math.pi / 2), [[110, 30], [110, 70], [90, 70], [90, 30]], math.pi / 2, math.pi / 2),
    # α = π: u = (-1, 0), v = (0, -1): p0 = (100+20, 50+10); θ = 0 but p0→p1 points left
    (repr(math.pi), [[120, 60], [80, 60], [80, 40], [120, 40]], 0.0, math.pi),
    # α = 2π - 0.5: cos = 0.8775825619, sin = -0.4794255386; θ = π - 0.5 = 2.6415926536
    # p0 = (100 - 20·0.8775825619 - 10·0.4794255386, 50 + 20·0.4794255386 - 10·0.8775825619)
    #    = (100 - 17.5516512 - 4.7942554, 50 + 9.5885108 - 8.7758256) = (77.6540934, 50.8126852)
    # p1 = p0 + 40u = (77.6540934 + 35.1033025, 50.8126852 - 19.1770215) = (112.7573959, 31.6356637)
    # p2 = p1 + 20v = (112.7573959 + 9.5885108, 31.6356637 + 17.5516512) = (122.3459067, 49.1873149)
    # p3 = p0 + 20v = (87.2426042, 68.3643364)
    (
        repr(TWO_PI - 0.5),
        [
            [77.6540934, 50.8126852],
            [112.7573959, 31.6356637],
            [122.3459067, 49.1873149],
            [87.2426042, 68.3643364],
        ],
        math.pi - 0.5,
        TWO_PI - 0.5,
    ),
]


@pytest.mark.parametrize("angle,corners,theta,direction", FORMULA_CASES)
def test_formula_by_hand(tmp_path, angle, corners, theta, direction):
    p = write_xml(tmp_path, "a.xml", [("robndbox", "g", ["100", "50", "40", "20", angle], 0)])
    s, skips = read_one(p)
    g = s.grasps
    assert skips == [] and len(g) == 1
    assert np.abs(g.corners[0] - corners).max() < 1e-6
    assert g.theta[0] == pytest.approx(theta, abs=1e-9)
    assert g.direction[0] == pytest.approx(direction, abs=1e-9)
    assert (g.x[0], g.y[0], g.w[0], g.h[0]) == (100, 50, 40, 20)
    # roLabelImg's rotatePoint(-α) builds the same polygon
    assert np.abs(np.array(tool_polygon(100, 50, 40, 20, float(angle))) - corners).max() < 1e-6


def test_degrees_option(tmp_path):
    p = write_xml(tmp_path, "a.xml", [("robndbox", "g", ["100", "50", "40", "20", "90"], 0)])
    with pytest.raises(DataError, match="may hold degrees"):
        read_one(p)  # 90 rad > 2π
    s, _ = read_one(p, angle_unit="deg")
    assert np.abs(s.grasps.corners[0] - FORMULA_CASES[1][1]).max() < 1e-9
    assert s.grasps.theta[0] == pytest.approx(math.pi / 2)


def test_opening_along_h(tmp_path):
    # α = 0, w 40, h 20, opening drawn along h: the grasp's first edge is the XML h edge
    # p1→p2 = (120,40)→(120,60): θ = π/2, w = 20, h = 40, same polygon.
    p = write_xml(
        tmp_path,
        "a.xml",
        [
            ("robndbox", "g", ["100", "50", "40", "20", "0"], 0),
            ("bndbox", "b", ["10", "20", "50", "30"], 0),
        ],
    )
    s, _ = read_one(p, opening_edge="h")
    g = s.grasps
    assert np.allclose(g.corners[0], [[120, 40], [120, 60], [80, 60], [80, 40]])
    assert np.allclose(g.params[0], [100, 50, 20, 40, math.pi / 2])
    # the box (10,20)-(50,30): first edge (50,20)→(50,30), w = 10, h = 40, θ = π/2
    assert np.allclose(g.corners[1], [[50, 20], [50, 30], [10, 30], [10, 20]])
    assert np.allclose(g.params[1], [30, 25, 10, 40, math.pi / 2])
    # and written back along h, the file holds the same values
    out = tmp_path / "out"
    converters.write(Dataset([s]), out, "labelimg2", WriteOptions(opening_edge="h"))
    objs = raw_objects(out / "a.xml")
    assert objs[0]["kind"] == "robndbox"
    assert np.allclose(objs[0]["values"], [100, 50, 40, 20, 0], atol=1e-9)
    assert objs[1]["kind"] == "bndbox" and objs[1]["text"] == ["10", "20", "50", "30"]


def test_both_boxes_in_one_object_reads_robndbox(tmp_path):
    text = xml_text([("robndbox", "g", ["100", "50", "40", "20", "0.5"], 0)]).replace(
        "\t\t<robndbox>",
        "\t\t<bndbox><xmin>1</xmin><ymin>1</ymin><xmax>9</xmax>"
        "<ymax>9</ymax></bndbox>\n\t\t<robndbox>",
    )
    p = tmp_path / "a.xml"
    p.write_text(text)
    s, _ = read_one(p)
    assert np.allclose(s.grasps.params[0], [100, 50, 40, 20, 0.5])
    assert s.grasps.data["bndbox"].tolist() == [False]


# -- round trips (properties) ------------------------------------------------------------------
NAMES = st.text(
    st.characters(blacklist_categories=("Cs", "Cc", "Cn"), whitelist_characters="\n\t\r"),
    min_size=1,
    max_size=8,
).filter(lambda s: s.strip() != "")
RO = st.tuples(
    st.floats(-500, 3000),
    st.floats(-500, 3000),
    st.floats(0.5, 800),
    st.floats(0.5, 800),
    st.floats(0, TWO_PI, exclude_max=True),
).map(lambda v: ("robndbox", [repr(x) for x in v]))
BB = st.tuples(
    st.integers(0, 2000), st.integers(0, 2000), st.integers(1, 500), st.integers(1, 500)
).map(lambda v: ("bndbox", [str(v[0]), str(v[1]), str(v[0] + v[2]), str(v[1] + v[3])]))
OBJECTS = st.lists(st.tuples(st.one_of(RO, BB), NAMES, st.booleans()), min_size=0, max_size=6)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    objs=OBJECTS,
    src=st.sampled_from(["labelimg2", "rolabelimg"]),
    dst=st.sampled_from(["labelimg2", "rolabelimg"]),
    verified=st.booleans(),
)
def test_round_trip_xml_to_xml(objs, src, dst, verified):
    objects = [(k, name, v, d) for (k, v), name, d in objs]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        p = tmp / "in" / "s.xml"
        p.parent.mkdir()
        p.write_text(xml_text(objects, src, verified=verified), encoding="utf-8")
        s, skips = read_one(p)
        assert skips == [] and len(s.grasps) == len(objects)
        # the dialect shows in the objects; a file without any reads as the reader's dialect
        assert s.meta["dialect"] == (src if objects else "labelimg2")
        assert rolabelimg.read_file(p)[0][0].meta["dialect"] == (src if objects else "rolabelimg")
        assert s.meta["verified"] == verified
        rep = converters.write(Dataset([s]), tmp / "out", dst, WriteOptions(images="none"))
        assert rep.grasps == len(objects) and rep.notes == []
        out = tmp / "out" / "s.xml"
        period = TWO_PI if dst == "labelimg2" else math.pi
        back = raw_objects(out)
        for (kind, name, values, _d), b in zip(objects, back, strict=True):
            assert b["kind"] == kind and b["name"] == name
            if kind == "bndbox":
                assert b["text"] == values
            else:
                a = [float(v) for v in values]
                assert all(NUMBER.match(t) for t in b["text"]), b["text"]
                assert np.allclose(a[:4], b["values"][:4], rtol=0, atol=1e-6)
                assert circ(a[4], b["values"][4], period) < 1e-6
        s2, skips2 = read_one(out)
        # graspdata's LabelImg2 output carries <type> too; <extra/> still marks it LabelImg2
        assert skips2 == [] and labelimg2.dialect_of(out) == (dst if objects else None)
        assert s2.grasps.data["difficult"].tolist() == [d for *_, d in objects]
        assert s2.meta["verified"] == verified
        assert np.allclose(s2.grasps.params[:, :4], s.grasps.params[:, :4], atol=1e-6)
        assert all(
            circ(a, b, math.pi) < 1e-6 for a, b in zip(s2.grasps.theta, s.grasps.theta, strict=True)
        )
        # the written file loads in both tools' readers, with the same polygons
        for tool in (rolabelimg_tool_read, labelimg2_tool_read):
            shapes = tool(out)
            assert [n for n, _ in shapes] == list(s.grasps.name)
            for (_, poly), c, w, h in zip(
                shapes, s.grasps.corners, s.grasps.w, s.grasps.h, strict=True
            ):
                # 10 written decimals: angle off by ≤ 5e-11 rad; the tolerance allows far more
                assert same_polygon(poly, c, tol=1e-5 + 1e-6 * (w + h))


@settings(max_examples=40, deadline=None)
@given(objs=OBJECTS, unit=st.sampled_from(["rad", "deg"]), edge=st.sampled_from(["w", "h"]))
def test_round_trip_with_options(objs, unit, edge):
    """Written with angle unit / opening edge X and read back with X: the same grasps."""
    objects = [(k, name, v, d) for (k, v), name, d in objs]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        p = tmp / "s.xml"
        p.write_text(xml_text(objects), encoding="utf-8")
        s, _ = read_one(p)
        converters.write(
            Dataset([s]), tmp / "o", "labelimg2", WriteOptions(angle_unit=unit, opening_edge=edge)
        )
        s2, skips = read_one(tmp / "o" / "s.xml", angle_unit=unit, opening_edge=edge)
        assert skips == []
        assert np.allclose(s2.grasps.params[:, :4], s.grasps.params[:, :4], rtol=0, atol=1e-6)
        assert all(
            circ(a, b, TWO_PI) < 1e-6
            for a, b in zip(  # the facing kept as well
                s2.grasps.direction, s.grasps.direction, strict=True
            )
        )
        # Axis-aligned boxes stay <bndbox> along w; along h their XML corners start at
        # (xmin, ymax) (p0→p1 points up), which only a <robndbox> can say.
        kinds = ["bndbox" if b else "robndbox" for b in s2.grasps.data["bndbox"]]
        assert kinds == [k if edge == "w" else "robndbox" for k, *_ in objects]


# -- what the writers write ----------------------------------------------------------------------
def _sample(names=("a",), **kw) -> Sample:
    g = GraspSet.from_params([100.0] * len(names), 50, 40, 20, 3.5, name=list(names))
    return Sample(id="s1", grasps=g, **kw)


def test_labelimg2_layout(tmp_path):
    s = _sample(names=("中文 & <x>",), size=(640, 480))
    converters.write(Dataset([s]), tmp_path / "o", "labelimg2", WriteOptions(images="none"))
    raw = (tmp_path / "o" / "s1.xml").read_bytes()
    text = raw.decode("utf-8")
    assert text.startswith("<annotation>\n\t<folder>")  # no declaration, not verified
    assert "中文 &amp; &lt;x&gt;".encode() in raw  # raw UTF-8, escaped
    assert "\t<object>\n\t\t<type>robndbox</type>\n\t\t<name>" in text
    assert "\t\t</robndbox>\n\t\t<extra/>\n\t</object>\n" in text
    assert "  " not in text  # TAB indent only
    assert "<width>640</width>" in text and "<depth>3</depth>" in text
    # angle = direction of p0→p1 mod 2π: 3.5 stays 3.5 (facing kept)
    assert "<angle>3.5</angle>" in text and "<cx>100.0</cx>" in text
    assert text.endswith("</annotation>\n")


def test_rolabelimg_layout(tmp_path):
    s = _sample(names=("中文",), image=tmp_path / "pic.png", size=(640, 480))
    cv2.imwrite(str(tmp_path / "pic.png"), np.zeros((480, 640, 3), np.uint8))
    converters.write(Dataset([s]), tmp_path / "o", "rolabelimg", WriteOptions(images="none"))
    raw = (tmp_path / "o" / "s1.xml").read_bytes()
    text = raw.decode("ascii")  # non-ASCII as character references
    assert "<name>&#20013;&#25991;</name>" in text
    assert text.startswith('<annotation verified="no">\n  <folder>')
    assert "<filename>pic</filename>" in text and "\t" not in text
    assert "  <object>\n    <type>robndbox</type>\n" in text
    assert "    </robndbox>\n  </object>\n" in text and "extra" not in text
    # angle mod π: 3.5 - π = 0.3584073464 (10 places)
    assert "<angle>0.3584073464</angle>" in text


def test_numbers_plain_decimal(tmp_path):
    values = (157.0, 1e-7, -1e-7, 1e20, 2.5e-5, 1 / 3, -2.0)
    assert plain_decimals(values, 6, point=True).tolist() == [
        "157.0",
        "0.0",
        "0.0",
        "100000000000000000000.0",
        "0.000025",
        "0.333333",
        "-2.0",
    ]


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.floats(allow_nan=False, allow_infinity=False, min_value=-1e15, max_value=1e15)
        | st.sampled_from([0.0, -0.0, 5e-11, -5e-11, 157.0, 0.1, 2.5e-7]),
        max_size=40,
    ),
    st.integers(0, 10),
    st.booleans(),
)
def test_all_values_formatted_at_once_are_each_values_own_decimal(values, places, point):
    # the reference: each value on its own, Python's fixed-point format, zeros trimmed by hand
    def one(v: float) -> str:
        t = f"{round(v, places) + 0.0:.{places}f}"  # + 0.0: -0.0 is 0.0
        if "." in t:
            t = t.rstrip("0")
            return (t + "0" if point else t[:-1]) if t.endswith(".") else t
        return t + ".0" if point else t

    assert plain_decimal_strings(values, places, point) == [one(v) for v in values]


def test_batches_of_samples_write_the_same_files(tmp_path, monkeypatch):
    # Samples of 3 grasps (rotated, axis-aligned, difficult) written in batches of 4 grasps
    # (the numbers of several samples formatted together, split across files) and in one.
    objs = one_ro(10, 20, 30, 8, 0.5) + [("bndbox", "b", ["1", "2", "11", "9"], 1)]
    objs += one_ro(100.25, 7, 3, 2, 3.5, name="n")
    samples = [
        replace(read_one(write_xml(tmp_path, f"s{i}.xml", objs))[0], id=f"s{i}") for i in range(5)
    ]
    for d in ("labelimg2", "rolabelimg"):
        for opening in ("w", "h"):
            o = WriteOptions(images="none", opening_edge=opening)
            voc_write.write(Dataset(samples), tmp_path / f"one-{d}-{opening}", o, dialect=d)
            monkeypatch.setattr(voc_write, "_BATCH", 4)
            voc_write.write(Dataset(samples), tmp_path / f"many-{d}-{opening}", o, dialect=d)
            monkeypatch.undo()
            for i in range(5):
                one = (tmp_path / f"one-{d}-{opening}" / f"s{i}.xml").read_bytes()
                many = (tmp_path / f"many-{d}-{opening}" / f"s{i}.xml").read_bytes()
                assert one == many and one.count(b"<object>") == 3


def test_verified_attribute(tmp_path, corpus):
    s, _ = read_one(corpus / "rolabelimg/roLabelImg-demo/demo.xml")  # verified="yes"
    for d in ("labelimg2", "rolabelimg"):
        converters.write(Dataset([s]), tmp_path / d, d)
        assert (tmp_path / d / "demo.xml").read_text().startswith('<annotation verified="yes">')


def test_negatives_are_skipped_and_counted(tmp_path):
    g = GraspSet.from_params([10, 20, 30], 10, 5, 3, 0, label=[True, False, False])
    s = Sample(id="n", grasps=g, size=(64, 64))
    rep = converters.write(Dataset([s]), tmp_path / "o", "labelimg2", WriteOptions(images="none"))
    assert rep.grasps == 1 and len(rep.skips) == 1
    assert rep.skips[0].count == 2 and "positives only" in rep.skips[0].reason
    assert len(raw_objects(tmp_path / "o" / "n.xml")) == 1


def test_non_rectangular_quads_noted_once(tmp_path):
    quad = [[0, 0], [10, 0], [11, 5], [0, 5]]  # not a rectangle (Cornell-style hand clicks)
    g = GraspSet.from_corners([quad, quad, [[0, 0], [4, 0], [4, 2], [0, 2]]])
    samples = [Sample(id=f"q{i}", grasps=g, size=(64, 64)) for i in range(2)]
    rep = converters.write(Dataset(samples), tmp_path / "o", "labelimg2")
    assert len(rep.notes) == 1 and rep.notes[0].startswith("4 grasps were not exact rectangles")
    o = raw_objects(tmp_path / "o" / "q0.xml")[0]["values"]
    # first-edge rectangle: centre = mean (21/4, 10/4) = (5.25, 2.5), w = 10, h = |(1,5)| = √26
    assert np.allclose(o, [5.25, 2.5, 10, math.sqrt(26), 0], atol=1e-6)


def test_reversed_winding_is_still_a_rectangle(tmp_path):
    # p1→p2 turning the other way: same polygon written, no note.
    g = GraspSet.from_corners([[[0, 10], [10, 10], [10, 4], [0, 4]]])
    rep = converters.write(Dataset([Sample("w", g, size=(64, 64))]), tmp_path / "o", "labelimg2")
    assert rep.notes == []
    s, _ = read_one(tmp_path / "o" / "w.xml")
    assert same_polygon(s.grasps.corners[0], g.corners[0])


def test_moved_axis_aligned_box_becomes_robndbox(tmp_path, corpus):
    s, _ = read_one(corpus / "rolabelimg/roLabelImg-demo/demo.xml")
    moved = s.grasps.with_corners(s.grasps.corners + [0.5, 0])  # no longer integer corners
    converters.write(Dataset([replace(s, grasps=moved)]), tmp_path / "o", "rolabelimg")
    kinds = [o["kind"] for o in raw_objects(tmp_path / "o" / "demo.xml")]
    assert kinds == ["robndbox"] * 4


def test_images_placed_beside_the_xml_and_found_again(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    cv2.imwrite(str(src / "pic.png"), np.zeros((30, 40), np.uint8))  # grayscale 40×30
    g = GraspSet.from_params([10], 10, 5, 3, 0)
    ds = Dataset([Sample("s", g, image=src / "pic.png")])
    for mode in ("copy", "link", "none"):
        for d in ("labelimg2", "rolabelimg"):
            out = tmp_path / mode / d
            rep = converters.write(ds, out, d, WriteOptions(images=mode))
            assert rep.images == (0 if mode == "none" else 1)
            # the image is written as <id><ext> beside <id>.xml, as the tools look it up
            assert (out / "s.png").is_symlink() == (mode == "link")
            assert (out / "s.png").exists() == (mode != "none")
            xml = out / "s.xml"
            assert sorted(p.name for p in out.glob("*.xml")) == [xml.name]
            # a link points outside the output folder: read only when allowed
            s, _ = read_one(xml, allow_outside_images=mode == "link")
            # size and depth from the PNG header (grayscale → depth 1, as the tools store it)
            assert s.size == (40, 30) and s.meta["depth"] == 1
            assert s.image == (out / "s.png" if mode != "none" else None)
            name = "s.png" if mode != "none" else "pic.png"
            assert s.meta["filename"] == (name if d == "labelimg2" else name[:-4])


def labelimg2_xml_for(image: Path) -> Path:
    """LabelImg2's lookup (labelImg.py loadFile, a folder opened without another save dir):
    ``os.path.splitext(filePath)[0] + '.xml'``."""
    return Path(os.path.splitext(str(image))[0] + ".xml")


def rolabelimg_xml_for(image: Path) -> Path:
    """roLabelImg's lookup (roLabelImg.py loadFile, no save dir): ``filePath.split(".")[0] +
    '.xml'``, of the absolute path (``os.path.abspath``: links are not followed)."""
    return Path(os.path.abspath(image).split(".")[0] + ".xml")


TOOL_LOOKUP = {"labelimg2": labelimg2_xml_for, "rolabelimg": rolabelimg_xml_for}
TOOL_READ = {"labelimg2": labelimg2_tool_read, "rolabelimg": rolabelimg_tool_read}


@pytest.mark.parametrize("dialect", ["labelimg2", "rolabelimg"])
@pytest.mark.parametrize("mode", ["copy", "link"])
def test_each_tool_finds_the_boxes_of_the_images_written(tmp_path, dialect, mode):
    """Cornell-named samples (pcd0100 with pcd0100r.png), a second sample showing the same
    image, one with an image name another sample's XML would take, one without an image, a
    dotted image name, and a dotted sample id (which roLabelImg's rule would cut): each
    image written, looked up by the tool's own rule, finds the XML holding exactly that
    sample's grasps."""
    if "." in os.path.abspath(tmp_path):
        pytest.skip("roLabelImg's lookup cuts the whole path at its first dot")
    src = tmp_path / "src"
    src.mkdir()
    for n in ("pcd0100r.png", "pcd0101r.png", "x.y.png", "pcd0102.png", "v.png"):
        cv2.imwrite(str(src / n), np.zeros((48, 64, 3), np.uint8))
    gs = {
        k: GraspSet.from_params([10 + i, 20 + i], 30, 8, 4, 0.1 * i)
        for i, k in enumerate("abcdefg")
    }
    ds = Dataset(
        [
            Sample("pcd0100", gs["a"], image=src / "pcd0100r.png"),
            Sample("pcd0101", gs["b"], image=src / "pcd0101r.png"),
            Sample("pcd0101-again", gs["c"], image=src / "pcd0101r.png"),  # the same image
            Sample("pcd0102", gs["d"], size=(64, 48)),  # no image: pcd0102.xml, reserved
            Sample("other", gs["e"], image=src / "pcd0102.png"),  # its XML name is taken
            Sample("dotted", gs["f"], image=src / "x.y.png"),
            Sample("v1.2", gs["g"], image=src / "v.png"),
        ]
    )
    out = (tmp_path / "out").resolve()
    rep = converters.write(ds, out, dialect, WriteOptions(images=mode))
    images = sorted(p for p in out.iterdir() if p.suffix == ".png")
    assert rep.files == 7 and rep.images == len(images) == 6
    found = {}
    for img in images:
        xml = TOOL_LOOKUP[dialect](img)
        assert xml.is_file(), f"{dialect} finds no annotation for {img.name}"
        # a link points outside the output folder: read only when allowed
        opts = ReadOptions(allow_outside_images=mode == "link")
        (s,), _ = converters.get(dialect).read_file(xml, None, opts)
        assert s.image == img  # and the XML names that very image
        found[img.name] = s
        # the tool's own reader draws the sample's polygons
        shapes = TOOL_READ[dialect](xml)
        assert len(shapes) == 2
    by_grasps = {}
    for name, s in found.items():
        (k,) = [k for k, g in gs.items() if np.allclose(g.corners, s.grasps.corners, atol=1e-6)]
        by_grasps[k] = name
    # Each image is written as <sample id><ext>, so the id read back is the id written.
    assert by_grasps == {
        "a": "pcd0100.png",
        "b": "pcd0101.png",
        "c": "pcd0101-again.png",
        "e": "other.png",
        "f": "dotted.png",
        "g": "v1.2.png",
    }
    # roLabelImg looks for v1.xml beside v1.2.png: that sample's id comes back as v1.
    dotted_id = "v1" if dialect == "rolabelimg" else "v1.2"
    assert sorted(s.id for s in found.values()) == sorted(
        ["pcd0100", "pcd0101", "pcd0101-again", "other", "dotted", dotted_id]
    )
    assert (out / "pcd0102.xml").is_file()  # the sample without an image keeps its id


def test_without_images_the_xml_keeps_the_sample_id(tmp_path):
    src = tmp_path / "pcd0100r.png"
    cv2.imwrite(str(src), np.zeros((4, 4, 3), np.uint8))
    ds = Dataset([Sample("pcd0100", GraspSet.from_params([2], 2, 1, 1, 0), image=src)])
    for d in ("labelimg2", "rolabelimg"):
        converters.write(ds, tmp_path / d, d, WriteOptions(images="none"))
        assert [p.name for p in (tmp_path / d).iterdir()] == ["pcd0100.xml"]
        assert read_one(tmp_path / d / "pcd0100.xml")[0].meta["filename"] in (
            "pcd0100r.png",
            "pcd0100r",
        )


def test_image_headers(tmp_path):
    for name, img, depth in (
        ("a.png", np.zeros((7, 9, 3), np.uint8), 3),
        ("b.jpg", np.zeros((7, 9), np.uint8), 1),
        ("c.jpg", np.zeros((7, 9, 3), np.uint8), 3),
        ("d.bmp", np.zeros((7, 9, 3), np.uint8), 3),
        ("f.png", np.zeros((7, 9, 4), np.uint8), 3),  # RGBA: <depth> 3 as the tools store it
        ("g.png", np.zeros((7, 9), np.uint16), 1),
    ):
        cv2.imwrite(str(tmp_path / name), img)
        assert voc_write.image_header(tmp_path / name) == (9, 7, depth), name
    (tmp_path / "e.png").write_bytes(b"not an image")
    assert voc_write.image_header(tmp_path / "e.png") is None


def test_unknown_size_is_noted(tmp_path):
    g = GraspSet.from_params([10], 10, 5, 3, 0)
    rep = converters.write(Dataset([Sample("s", g)]), tmp_path / "o", "labelimg2")
    assert any("no known image size" in n for n in rep.notes)
    assert "<width>0</width>" in (tmp_path / "o" / "s.xml").read_text()


def test_image_lookup_beside_the_xml_before_path(tmp_path):
    other = tmp_path / "elsewhere"
    other.mkdir()
    cv2.imwrite(str(other / "x.jpg"), np.zeros((4, 4, 3), np.uint8))
    text = xml_text(one_ro(5, 5, 2, 2, 0), filename="x").replace(
        "<size>", f"<path>{other / 'x.jpg'}</path>\n\t<size>"
    )
    (tmp_path / "a.xml").write_text(text)
    s, _ = read_one(tmp_path / "a.xml")
    assert s.image == other / "x.jpg"  # <path> exists inside the dataset folder
    cv2.imwrite(str(tmp_path / "x.jpg"), np.zeros((4, 4, 3), np.uint8))
    s, _ = read_one(tmp_path / "a.xml")
    assert s.image == tmp_path / "x.jpg"  # extension-less <filename>: .jpg tried beside the XML


def test_unicode_raw_and_character_references_read_the_same(tmp_path):
    raw = write_xml(tmp_path, "raw.xml", one_ro(5, 5, 2, 2, 0, name="中文é"))
    ref = tmp_path / "ref.xml"
    ref.write_text(raw.read_text(encoding="utf-8").replace("中文é", "&#20013;&#25991;&#233;"))
    a, _ = read_one(raw)
    b, _ = read_one(ref)
    assert a.grasps.name[0] == b.grasps.name[0] == "中文é"


def test_bom_reads_the_same(tmp_path):
    plain = write_xml(tmp_path, "a.xml", one_ro(5, 5, 2, 2, 0.3))
    bom = tmp_path / "b.xml"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    a, _ = read_one(plain)
    b, _ = read_one(bom)
    assert np.array_equal(a.grasps.corners, b.grasps.corners)
    assert labelimg2.sniff(bom)


# -- sniffing ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text",
    [
        "<svg><object><bndbox/></object></svg>",
        "<project><annotation><object><bndbox/></object></annotation></project>",
        "<annotation><folder>x</folder></annotation>",
        "<annotation><object><name>x</name></object></annotation>",
        "<annotations><object><bndbox/></object></annotations>",
        "not xml at all <annotation><object><bndbox>",
        "",
    ],
)
def test_sniff_refuses_other_xml(tmp_path, text):
    p = tmp_path / "x.xml"
    p.write_text(text)
    assert not labelimg2.sniff(p) and not rolabelimg.sniff(p)


def test_sniff_accepts_a_declaration_and_comments(tmp_path):
    p = tmp_path / "x.xml"
    p.write_text(
        '<?xml version="1.0" encoding="utf-8"?>\n<!-- by hand -->\n'
        + xml_text(one_ro(5, 5, 2, 2, 0))
    )
    assert labelimg2.sniff(p) and labelimg2.dialect_of(p) == "labelimg2"
    s, _ = read_one(p)
    assert len(s.grasps) == 1


def test_find_is_recursive_and_ignores_backups(tmp_path):
    (tmp_path / "a" / "b").mkdir(parents=True)
    for name in ("a/b/1.xml", "a/2.xml", "a/2.xml~", "a/3.txt"):
        (tmp_path / name).write_text("x")
    assert labelimg2.find(tmp_path) == [tmp_path / "a/2.xml", tmp_path / "a/b/1.xml"]


# -- bad input -----------------------------------------------------------------------------------
def test_syntax_error_names_file_and_line(tmp_path):
    p = tmp_path / "bad.xml"
    p.write_text("<annotation>\n\t<object>\n\t\t<name>x</nam>\n\t</object>\n</annotation>\n")
    with pytest.raises(DataError) as e:
        read_one(p)
    assert e.value.file == str(p) and e.value.line == 3 and "syntax" in e.value.message


def test_empty_file(tmp_path):
    for data in (b"", b"  \n", b"\xef\xbb\xbf"):
        p = tmp_path / "e.xml"
        p.write_bytes(data)
        with pytest.raises(DataError, match="empty file") as e:
            read_one(p)
        assert e.value.file == str(p)


def test_root_must_be_annotation(tmp_path):
    p = tmp_path / "x.xml"
    p.write_text("<config>\n<a/>\n</config>")
    with pytest.raises(DataError, match="not <annotation>"):
        read_one(p)


# xml_text's layout: 9 head lines, then 14 lines an object; the second object starts on line
# 24 and its <cx> is on line 30, <cy> on 31.
BAD_OBJECTS = [
    # (robndbox values, reason, line of the skip)
    (["", "50", "40", "20", "0"], "<robndbox> <cx> is empty, not a number", 30),
    (["abc", "50", "40", "20", "0"], "<robndbox> <cx> is 'abc', not a number", 30),
    (["100", "nan", "40", "20", "0"], "<robndbox> <cy> is not a finite number", 24),
    (["100", "50", "0", "20", "0"], "<robndbox> size w=0 h=20 is not positive", 24),
    (["100", "50", "40", "-3", "0"], "<robndbox> size w=40 h=-3 is not positive", 24),
]


@pytest.mark.parametrize("values,reason,line", BAD_OBJECTS)
def test_bad_object_is_a_skip_with_its_line(tmp_path, values, reason, line):
    good = ("robndbox", "g", ["1", "2", "3", "4", "0"], 0)
    p = write_xml(tmp_path, "a.xml", [good, ("robndbox", "bad", values, 0), good])
    lines = p.read_text().splitlines()
    assert lines[23] == "\t<object>" and lines[29] == f"\t\t\t<cx>{values[0]}</cx>"
    s, skips = read_one(p)
    assert len(s.grasps) == 2 and list(s.grasps.name) == ["g", "g"]
    assert skips == [Skip(str(p), reason, line)]


def test_missing_cx_is_a_skip_on_the_object_line(tmp_path):
    p = write_xml(tmp_path, "a.xml", [("robndbox", "g", ["1", "2", "3", "4", "0"], 0)])
    p.write_text(p.read_text().replace("\t\t\t<cx>1</cx>\n", ""))
    s, skips = read_one(p)
    assert len(s.grasps) == 0 and len(skips) == 1
    assert skips[0].reason == "<robndbox> has no <cx>" and skips[0].line == 10
    assert p.read_text().splitlines()[9] == "\t<object>"


def test_bad_bndbox_and_boxless_objects(tmp_path):
    p = write_xml(
        tmp_path,
        "a.xml",
        [
            ("bndbox", "b", ["10", "10", "10", "20"], 0),
            ("bndbox", "c", ["10", "10", "5.5", "20"], 0),
        ],
    )
    p.write_text(
        p.read_text().replace("</annotation>", "\t<object><name>z</name></object>\n</annotation>")
    )
    s, skips = read_one(p)
    assert len(s.grasps) == 0
    assert [k.reason for k in skips] == [
        "<bndbox> 10,10 to 10,20 has no positive size",
        "<bndbox> 10,10 to 5.5,20 has no positive size",
        "object has neither <robndbox> nor <bndbox>",
    ]


def test_angle_above_two_pi_suggests_degrees(tmp_path):
    p = write_xml(
        tmp_path,
        "a.xml",
        [
            ("robndbox", "g", ["1", "2", "3", "4", "0.5"], 0),
            ("robndbox", "g", ["1", "2", "3", "4", "120"], 0),
        ],
    )
    with pytest.raises(DataError) as e:
        read_one(p)
    assert "may hold degrees" in e.value.message and e.value.file == str(p)
    assert "--" not in e.value.message  # library messages name no CLI flag
    assert p.read_text().splitlines()[e.value.line - 1].strip() == "<angle>120</angle>"
    # 2π written to 6 decimals (6.283185) and a hair above are still radians
    p2 = write_xml(tmp_path, "b.xml", one_ro(1, 2, 3, 4, 6.2831859))
    s, _ = read_one(p2)
    assert s.grasps.theta[0] == pytest.approx(6.2831859 - 2 * math.pi, abs=1e-9)


@pytest.mark.parametrize("first", ["bndbox", "robndbox"])
def test_degrees_on_one_line_name_the_angle_read(tmp_path, first):
    """A file on one line, the 270 in its second object: the error quotes that <angle>."""
    objs = [
        (first, "a", ["1", "2", "3", "4"] + (["0.5"] if first == "robndbox" else []), 0),
        ("robndbox", "b", ["1", "2", "3", "4", "270"], 0),
    ]
    p = tmp_path / "a.xml"
    p.write_text(xml_text(objs).replace("\n", "").replace("\t", ""))
    assert p.read_text().count("\n") == 0
    with pytest.raises(DataError) as e:
        read_one(p)
    assert (e.value.file, e.value.line) == (str(p), 1)
    assert e.value.message.startswith("<angle> 270 is above 2π") and "degrees" in e.value.message
    r = CliRunner().invoke(main, ["convert", str(p), str(tmp_path / "o"), "--to", "csv"])
    shown = str(e.value).replace("`angle_unit='deg'`", "--angle-unit deg")  # the CLI's flag
    assert r.exit_code == 1 and r.output.strip().splitlines() == [f"error: {shown}"]


@pytest.mark.parametrize(
    "values,reason",
    [
        (["1e16", "2", "3", "4", "0"], "<robndbox> <cx>: value beyond ±1e+15"),
        (["1", "2", "1e300", "1e300", "0"], "<robndbox> <w>: value beyond ±1e+15"),
        (["1", "2", "3", "4", "1e999"], "<robndbox> <angle> is not a finite number"),
        (["-inf", "2", "3", "4", "0"], "<robndbox> <cx> is not a finite number"),
    ],
)
def test_huge_and_non_finite_values_are_counted_skips(tmp_path, values, reason):
    p = write_xml(tmp_path, "a.xml", [("robndbox", "g", values, 0)] + one_ro(5, 5, 2, 2, 0))
    for unit in ("rad", "deg"):
        s, skips = read_one(p, angle_unit=unit)
        assert len(s.grasps) == 1 and [k.line for k in skips] == [10]
        assert skips[0].reason.startswith(reason)
        assert np.isfinite(s.grasps.corners).all()
    # a box of ±1.7e308 corners: its width would overflow to inf
    bb = [("bndbox", "b", ["-1" + "0" * 308, "0", "1" + "0" * 308, "5"], 0)]
    s, skips = read_one(write_xml(tmp_path, "b.xml", bb))
    assert len(s.grasps) == 0 and len(skips) == 1


def test_filename_with_path_components_is_refused(tmp_path):
    for bad in ("../../x", "..", "sub/x.png", "C:\\img\\x.png", "/etc/passwd"):
        p = write_xml(tmp_path, "a.xml", one_ro(5, 5, 2, 2, 0), filename=bad)
        with pytest.raises(DataError, match="path components") as e:
            read_one(p)
        assert e.value.file == str(p) and e.value.line == 3


# -- XML that reaches outside itself ------------------------------------------------------------
OLD_ATIME = 1_000_000  # s since the epoch: any read of the file (even under relatime) moves it


def _bait(tmp_path: Path, name="secret.txt", text="TOPSECRET-CONTENT") -> Path:
    """A file with an old access time: reading it (even under relatime) would change that."""
    f = tmp_path / name
    f.write_text(text)
    os.utime(f, (OLD_ATIME, os.stat(f).st_mtime))
    return f


def _untouched(f: Path) -> bool:
    return os.stat(f).st_atime == OLD_ATIME


def utf7_all(text: str) -> bytes:
    """``text`` as one UTF-7 base64 run: not one of its ASCII characters shows in the bytes."""
    return b"+" + base64.b64encode(text.encode("utf-16-be")).rstrip(b"=") + b"-"


ENCODINGS = {
    # name: text → bytes, as a file in that encoding holds it (libxml2 reads them all)
    "utf-8": lambda t: t.encode("utf-8"),
    "utf-8 BOM": lambda t: b"\xef\xbb\xbf" + t.encode("utf-8"),
    "utf-16-le BOM": lambda t: b"\xff\xfe" + t.encode("utf-16-le"),
    "utf-16-be BOM": lambda t: b"\xfe\xff" + t.encode("utf-16-be"),
    "utf-32 BOM": lambda t: t.encode("utf-32"),
    "utf-7": lambda t: b'<?xml version="1.0" encoding="UTF-7"?>\n' + utf7_all(t),
    "latin-1": lambda t: b'<?xml version="1.0" encoding="ISO-8859-1"?>\n' + t.encode("latin-1"),
}


def _doctypes(target: Path) -> dict[str, str]:
    """DOCTYPEs that would open ``target`` (or explode) if the parser followed them."""
    url = f"file://{target}"
    lol = "".join(f'<!ENTITY lol{i} "{("&lol" + str(i - 1) + ";") * 10}">' for i in range(1, 10))
    return {
        "external entity": f'<!DOCTYPE annotation [<!ENTITY xxe SYSTEM "{url}">]>',
        "external DTD": f'<!DOCTYPE annotation SYSTEM "{target}">',
        "public DTD": f'<!DOCTYPE annotation PUBLIC "-//x//y" "{url}">',
        "parameter entity": f'<!DOCTYPE annotation [<!ENTITY % pe SYSTEM "{target}"> %pe;]>',
        "billion laughs": f'<!DOCTYPE annotation [<!ENTITY lol0 "lol">{lol}]>',
        "internal entity": '<!DOCTYPE annotation [<!ENTITY xxe "inside">]>',
    }


def _hostile(tmp_path: Path, doctype: str, encoding: str, name="x.xml") -> Path:
    ref = "&lol9;" if "lol9" in doctype else "&xxe;"
    body = xml_text(one_ro(5, 5, 2, 2, 0, name="N")).replace(
        "<name>N</name>", f"<name>{ref}</name>"
    )
    p = tmp_path / name
    p.write_bytes(ENCODINGS[encoding](doctype + "\n" + body))
    return p


@pytest.mark.parametrize("encoding", sorted(ENCODINGS))
@pytest.mark.parametrize("kind", sorted(_doctypes(Path("/x"))))
def test_doctype_with_a_subset_is_refused_in_every_encoding(tmp_path, kind, encoding):
    secret = _bait(tmp_path)
    p = _hostile(tmp_path, _doctypes(secret)[kind], encoding)
    if encoding in ("utf-16-le BOM", "utf-16-be BOM", "utf-32 BOM", "utf-7"):
        assert b"<!DOCTYPE" not in p.read_bytes()  # only the parsed document shows it
    # (a bomb the bytes do not show is stopped by libxml2 itself, a syntax error, as quickly)
    why = "DOCTYPE with an internal or external subset|entity amplification factor exceeded"
    with pytest.raises(DataError, match=why) as e:
        read_one(p)
    assert e.value.file == str(p) and "\n" not in str(e.value)
    assert "TOPSECRET" not in str(e.value) and "inside" not in str(e.value)
    assert _untouched(secret)
    # the registry refuses it too, before anything is read
    with pytest.raises(DataError, match=why):
        converters.read(p.parent, "labelimg2")


def test_xxe_through_the_command_writes_nothing(tmp_path):
    secret = _bait(tmp_path)
    src = tmp_path / "src"
    src.mkdir()
    _hostile(src, _doctypes(secret)["external entity"], "utf-8")
    dst = tmp_path / "dst"
    r = CliRunner().invoke(
        main, ["convert", str(src), str(dst), "--from", "labelimg2", "--to", "labelimg2"]
    )
    assert r.exit_code == 1
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "x.xml" in lines[0]
    assert "TOPSECRET" not in r.output and not dst.exists() and _untouched(secret)


def _parse_with_deadline(path: Path, fifo: Path, seconds: float = 20.0):
    """xmlsafe.parse(path) in a thread; if it is still blocked after ``seconds`` (opening the
    FIFO waits for a writer forever), open the FIFO's other end to release it. Returns
    (finished in time, the exception raised)."""
    out: list = []

    def run():
        try:
            xmlsafe.parse(path)
            out.append(None)
        except Exception as e:  # noqa: BLE001 - handed to the test
            out.append(e)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    hung = t.is_alive()
    if hung:
        fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)  # the blocked reader gets EOF
        os.close(fd)
        t.join(5)
    return not hung, (out or [None])[0]


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16-le BOM", "utf-7"])
@pytest.mark.parametrize("kind", ["external entity", "external DTD", "parameter entity"])
def test_a_fifo_named_by_the_doctype_is_never_opened(tmp_path, kind, encoding):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    p = _hostile(tmp_path, _doctypes(fifo)[kind], encoding)
    in_time, err = _parse_with_deadline(p, fifo)
    assert in_time, "the parser opened the FIFO"
    assert isinstance(err, DataError) and "DOCTYPE" in err.message


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16-le BOM", "utf-7"])
def test_an_undeclared_entity_is_an_error_not_an_empty_name(tmp_path, encoding):
    body = xml_text(one_ro(5, 5, 2, 2, 0, name="N")).replace("<name>N</name>", "<name>&xxe;</name>")
    p = tmp_path / "a.xml"
    p.write_bytes(ENCODINGS[encoding](body))
    with pytest.raises(DataError, match="syntax error: Entity 'xxe' not defined") as e:
        read_one(p)
    # xml_text's layout: the first object's <name> is on line 11 (the UTF-7 declaration adds 1)
    assert e.value.file == str(p) and e.value.line == (12 if encoding == "utf-7" else 11)


def test_a_bare_doctype_reads(tmp_path):
    plain = write_xml(tmp_path, "a.xml", one_ro(5, 5, 2, 2, 0.3))
    p = tmp_path / "b.xml"
    p.write_text("<!DOCTYPE annotation>\n" + plain.read_text())
    a, _ = read_one(plain)
    b, _ = read_one(p)
    assert np.array_equal(a.grasps.corners, b.grasps.corners)


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16-le BOM"])
def test_xinclude_is_refused_and_never_followed(tmp_path, encoding):
    secret = _bait(tmp_path)
    xi = f'<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="{secret}" parse="text"/>'
    body = xml_text(one_ro(5, 5, 2, 2, 0, name="N")).replace("<name>N</name>", f"<name>{xi}</name>")
    p = tmp_path / "a.xml"
    p.write_bytes(ENCODINGS[encoding](body))
    with pytest.raises(DataError, match="XInclude") as e:
        read_one(p)
    assert e.value.file == str(p) and e.value.line == 11 and _untouched(secret)


# -- files larger than one chunk are streamed: the same grasps, skips, lines and refusals ----
def _many(n: int, bad_at: int | None = None):
    """n rotated objects with distinct values; the one at ``bad_at`` has an empty <cx>."""
    objs = [
        ("robndbox", f"g{i}", [f"{i % 600}.5", "7.25", "3", "2", f"{i % 300 / 100}"], 0)
        for i in range(n)
    ]
    if bad_at is not None:
        objs[bad_at][2][0] = ""
    return objs


def test_a_file_larger_than_a_chunk_reads_as_the_whole_tree(tmp_path):
    p = write_xml(tmp_path, "big.xml", _many(1500, bad_at=1200))
    assert p.stat().st_size > 4 * xmlsafe.CHUNK
    s, skips = read_one(p)
    # the expectation from lxml's own whole-tree parse of the file
    objs = etree.parse(str(p)).getroot().findall("object")
    good = [o for o in objs if o.find("robndbox/cx").text]
    assert list(s.grasps.name) == [o.find("name").text for o in good]
    assert s.grasps.x.tolist() == [float(o.find("robndbox/cx").text) for o in good]
    assert s.grasps.theta.tolist() == [float(o.find("robndbox/angle").text) for o in good]
    assert [(k.line, k.reason) for k in skips] == [
        (objs[1200].find("robndbox/cx").sourceline, "<robndbox> <cx> is empty, not a number")
    ]
    assert s.size == (640, 480) and s.meta["folder"] == "f" and s.meta["filename"] == "img.png"
    for encoding in ("utf-16-le BOM", "utf-32 BOM", "latin-1"):  # the same, streamed, in these
        q = tmp_path / "enc.xml"
        q.write_bytes(ENCODINGS[encoding](p.read_text()))
        t, t_skips = read_one(q)
        assert np.array_equal(t.grasps.corners, s.grasps.corners), encoding
        shift = encoding == "latin-1"  # its XML declaration is one more line
        assert [k.line for k in t_skips] == [k.line + shift for k in skips], encoding


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16-le BOM", "utf-32 BOM", "utf-7"])
@pytest.mark.parametrize("kind", ["external entity", "external DTD", "billion laughs"])
def test_a_large_hostile_file_is_refused_alike(tmp_path, kind, encoding):
    secret = _bait(tmp_path)
    body = xml_text(_many(400) + one_ro(5, 5, 2, 2, 0, name="N"))
    ref = "&lol9;" if kind == "billion laughs" else "&xxe;"
    p = tmp_path / "x.xml"
    doctype = _doctypes(secret)[kind]
    p.write_bytes(ENCODINGS[encoding](doctype + "\n" + body.replace("<name>N</name>", ref)))
    assert p.stat().st_size > xmlsafe.CHUNK
    why = "DOCTYPE with an internal or external subset|entity amplification factor exceeded"
    with pytest.raises(DataError, match=why) as e:
        read_one(p)
    assert e.value.file == str(p) and _untouched(secret)


def test_a_large_file_names_the_line_of_its_late_faults(tmp_path):
    text = xml_text(_many(800) + one_ro(5, 5, 2, 2, 0, name="N"))
    line = text.count("\n", 0, text.index("<name>N</name>")) + 1
    cases = {
        "&xxe;": "XML syntax error: Entity 'xxe' not defined",
        '<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="/etc/passwd"/>': "XInclude",
        "<name>N</nam>": "XML syntax error: Opening and ending tag mismatch",
    }
    for i, (repl, why) in enumerate(cases.items()):
        p = tmp_path / f"{i}.xml"
        p.write_text(text.replace("<name>N</name>", repl))
        assert p.stat().st_size > 2 * xmlsafe.CHUNK
        with pytest.raises(DataError, match=why) as e:
            read_one(p)
        assert (e.value.file, e.value.line) == (str(p), line)
    p = tmp_path / "root.xml"
    p.write_text(text.replace("annotation>", "notes>").replace("<annotation", "<notes"))
    with pytest.raises(DataError, match="root element is <notes>, not <annotation>"):
        read_one(p)
    # a root whose first chunk holds no element the reader looks for
    p.write_text("<notes>\n" + "<junk>x</junk>\n" * 9000 + "</notes>\n")
    with pytest.raises(DataError, match="root element is <notes>, not <annotation>") as e:
        read_one(p)
    assert e.value.line == 1


def test_bad_size_value(tmp_path):
    p = write_xml(tmp_path, "a.xml", one_ro(5, 5, 2, 2, 0))
    p.write_text(p.read_text().replace("<width>640</width>", "<width>wide</width>"))
    with pytest.raises(DataError, match="<width>") as e:
        read_one(p)
    assert e.value.line == 5


def test_registry_read_reports_skips_with_files(tmp_path):
    write_xml(tmp_path, "a.xml", [("robndbox", "g", ["1", "2", "0", "4", "0"], 0)])
    write_xml(tmp_path, "b.xml", one_ro(5, 5, 2, 2, 0))
    ds = converters.read(tmp_path, "labelimg2")
    assert ds.n_grasps == 1 and ds.n_skipped == 1
    assert ds.skips[0].file == str(tmp_path / "a.xml")


def test_options_are_checked(tmp_path):
    from graspdata.errors import UsageError

    p = write_xml(tmp_path, "a.xml", one_ro(5, 5, 2, 2, 0))
    with pytest.raises(UsageError):
        read_one(p, angle_unit="grad")
    with pytest.raises(UsageError):
        converters.write(Dataset([]), tmp_path / "o", "labelimg2", WriteOptions(opening_edge="x"))


def test_inputs_are_not_modified(tmp_path, corpus):
    f = corpus / "rolabelimg/roLabelImg-demo/demo.xml"
    before = (f.read_bytes(), os.stat(f).st_mtime_ns)
    read_one(f)
    assert (f.read_bytes(), os.stat(f).st_mtime_ns) == before


def test_two_images_of_one_name_do_not_overwrite_each_other(tmp_path):
    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        cv2.imwrite(str(tmp_path / d / "rgb.png"), np.full((4, 4, 3), ord(d), np.uint8))
    g = GraspSet.from_params([2], 2, 1, 1, 0)
    ds = Dataset([Sample(d, g, image=tmp_path / d / "rgb.png") for d in ("a", "b")])
    converters.write(ds, tmp_path / "o", "labelimg2")
    # each image takes its sample's name, and so does its XML
    a, _ = read_one(tmp_path / "o" / "a.xml")
    b, _ = read_one(tmp_path / "o" / "b.xml")
    assert a.image == tmp_path / "o" / "a.png" and b.image == tmp_path / "o" / "b.png"
    assert cv2.imread(str(b.image))[0, 0, 0] == ord("b")
    assert cv2.imread(str(a.image))[0, 0, 0] == ord("a")


def test_sample_ids_with_folders_write_bare_filenames(tmp_path):
    g = GraspSet.from_params([5], 5, 2, 2, 0)
    ds = Dataset([Sample("sub/dir/s7", g, size=(9, 9))])
    for d in ("labelimg2", "rolabelimg"):
        converters.write(ds, tmp_path / d, d)
        s, _ = read_one(tmp_path / d / "sub" / "dir" / "s7.xml")  # no path-component error
        assert s.meta["filename"] == "s7"


def test_missing_names_are_written_as_grasp(tmp_path):
    g = GraspSet.from_params([5, 6, 7], 5, 2, 2, 0, name=["", float("nan"), 3])
    converters.write(Dataset([Sample("s", g, size=(9, 9))]), tmp_path / "o", "labelimg2")
    assert [o["name"] for o in raw_objects(tmp_path / "o" / "s.xml")] == ["grasp", "grasp", "3"]


def test_corrupt_jpeg_header_is_no_size(tmp_path):
    p = tmp_path / "x.jpg"
    p.write_bytes(b"\xff\xd8\xff\xe0\x00\x00" + b"\x00" * 20)  # segment length 0
    assert voc_write.image_header(p) is None
    p.write_bytes(b"\xff\xd8\xff\xe0\x00\x10")  # truncated
    assert voc_write.image_header(p) is None
