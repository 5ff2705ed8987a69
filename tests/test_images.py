"""Where every format finds a sample's image, and which image files may be read or copied."""

from __future__ import annotations

import json
import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import run

from graspdata import converters
from graspdata.converters import cornell, jacquard, voc_read
from graspdata.converters import csv as gcsv
from graspdata.converters.base import ReadOptions
from graspdata.converters.images import OUTSIDE

ALLOW = ReadOptions(allow_outside_images=True)
SQUARE = "10 10\n30 10\n30 20\n10 20\n"
XML = """<annotation>
  <filename>{filename}</filename>
  <path>{path}</path>
  <size><width>8</width><height>6</height><depth>3</depth></size>
  <object><type>robndbox</type><name>g</name>
    <robndbox><cx>4</cx><cy>3</cy><w>2</w><h>1</h><angle>0</angle></robndbox>
  </object>
</annotation>
"""


def png(path: Path, w: int = 8, h: int = 6) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    img = np.random.default_rng(len(str(path))).integers(0, 255, (h, w, 3), dtype=np.uint8)
    assert cv2.imwrite(str(path), img)
    return path


def tree_bytes(root: Path) -> list[bytes]:
    return [p.read_bytes() for p in root.rglob("*") if p.is_file()]


def assert_outside_skip(skip, path: Path) -> None:
    assert OUTSIDE in skip.reason and str(path) in skip.reason
    assert "allow_outside_images" in skip.reason and "--" not in skip.reason  # no CLI flag


# -- the Pascal VOC layout of the corpus ---------------------------------------------------------
def _voc_expected(voc: Path) -> dict[str, Path]:
    """Sample id → JPEGImages/<filename>.jpg, the VOC convention, from the XML itself."""
    out = {}
    for x in sorted((voc / "Annotations").glob("*.xml")):
        name = ET.parse(x).getroot().findtext("filename").strip()
        out[x.stem] = voc / "JPEGImages" / f"{name}.jpg"
    return out


@pytest.mark.parametrize("sub", ["", "Annotations"])
def test_voc_layout_every_image_found(corpus, sub):
    voc = corpus / "rolabelimg" / "HIT-UAV-voc"
    expected = _voc_expected(voc)
    assert len(expected) == 9 and all(p.is_file() for p in expected.values())
    ds = converters.read(voc / sub if sub else voc, "rolabelimg")
    assert ds.skips == []
    assert {s.id: s.image for s in ds.samples} == expected
    assert sorted(expected.values()) == sorted((voc / "JPEGImages").glob("*.jpg"))


def test_voc_layout_validates_and_copies_every_image(corpus, tmp_path):
    voc = corpus / "rolabelimg" / "HIT-UAV-voc"
    r = run("validate", voc, "--json")
    codes = [p["code"] for p in json.loads(r.output)["problems"]]
    assert "missing-image" not in codes, r.output
    out = tmp_path / "out"
    r = run("convert", voc, out, "--to", "csv", "--images", "copy", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    assert rep["images_written"] == 9 and rep["skipped"] == 0
    back, _ = gcsv.read_file(out / "grasps.csv", out, ReadOptions())
    expected = _voc_expected(voc)
    assert len(back) == 9
    for s in back:
        assert s.image.parent == out / "images"
        assert s.image.read_bytes() == expected[s.id].read_bytes()


# -- the ivalab annotation tool's layout ---------------------------------------------------------
def test_ivalab_layout_images_beside_annotations(corpus, tmp_path):
    data = tmp_path / "data"
    (data / "Annotations").mkdir(parents=True)
    shutil.copy(corpus / "cornell" / "pcd0100r_annotations.txt", data / "Annotations")
    img = png(data / "Images" / "pcd0100r.png", 64, 48)
    ds = converters.read(data, "cornell")
    (s,) = ds.samples
    assert (s.id, s.image, s.size) == ("pcd0100", img, (64, 48)) and ds.skips == []
    assert len(s.grasps) == 3  # 12 lines, 4 per rectangle
    out = tmp_path / "out"
    r = run("convert", data, out, "--to", "cornell", "--images", "copy", "--json")
    assert r.exit_code == 0 and json.loads(r.output)["images_written"] == 1, r.output
    assert (out / "pcd0100r.png").read_bytes() == img.read_bytes()


# -- --images-dir ---------------------------------------------------------------------------------
def test_images_dir_finds_what_no_rule_does(tmp_path):
    labels = tmp_path / "labels" / "shelf"
    labels.mkdir(parents=True)
    (labels / "a.xml").write_text(XML.format(filename="a", path=""))
    (labels / "b.xml").write_text(XML.format(filename="b.jpg", path=""))
    pics = tmp_path / "photos"
    a = png(pics / "a.png")  # images_dir itself
    b = png(pics / "shelf" / "b.jpg")  # images_dir at the annotation's place under the root
    ds = converters.read(tmp_path / "labels", "rolabelimg")
    assert [s.image for s in ds.samples] == [None, None] and ds.skips == []
    ds = converters.read(tmp_path / "labels", "rolabelimg", ReadOptions(images_dir=pics))
    assert [s.image for s in ds.samples] == [a, b] and ds.skips == []
    r = run("validate", tmp_path / "labels", "--json")
    assert [p["code"] for p in json.loads(r.output)["problems"]].count("missing-image") == 2
    r = run("validate", tmp_path / "labels", "--images-dir", pics, "--json")
    assert r.exit_code == 0 and json.loads(r.output)["problems"] == [], r.output
    r = run("stats", tmp_path / "labels", "--images-dir", pics, "--json")
    assert json.loads(r.output)["images"]["with_image"] == 2


def test_images_dir_allows_a_linked_dataset_back_in(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "pcd0100cpos.txt").write_text(SQUARE)
    img = png(src / "pcd0100r.png")
    out = tmp_path / "linked"
    r = run("convert", src, out, "--to", "cornell", "--images", "link")
    assert r.exit_code == 0 and (out / "pcd0100r.png").is_symlink(), r.output
    (s,), (skip,) = cornell.read_file(out / "pcd0100cpos.txt", out, ReadOptions())
    assert s.image is None
    assert_outside_skip(skip, out / "pcd0100r.png")
    (s,), skips = cornell.read_file(out / "pcd0100cpos.txt", out, ReadOptions(images_dir=src))
    assert s.image == out / "pcd0100r.png" and skips == []
    assert Path(os.path.realpath(s.image)) == img.resolve()


# -- a copy that names no image -------------------------------------------------------------------
def test_copy_without_an_image_is_a_counted_skip(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for sid in ("pcd0100", "pcd0101"):
        (src / f"{sid}cpos.txt").write_text(SQUARE)
    png(src / "pcd0101r.png")
    r = run("convert", src, tmp_path / "out", "--to", "csv", "--json")
    rep = json.loads(r.output)
    # a missing image loses no grasp: counted as a file left out, not a skipped grasp
    assert r.exit_code == 0 and rep["images_written"] == 1 and rep["grasps_written"] == 2
    assert (rep["skipped"], rep["files_left_out"]) == (0, 1)
    (skip,) = rep["skips"]
    assert "pcd0100" in skip["reason"] and "no image" in skip["reason"]
    assert skip["file"].endswith("pcd0100cpos.txt")
    r = run("convert", src, tmp_path / "strict", "--to", "csv", "--strict")
    assert r.exit_code == 1 and not (tmp_path / "strict").exists()
    r = run("convert", src, tmp_path / "none", "--to", "csv", "--images", "none", "--json")
    assert json.loads(r.output)["skipped"] == 0  # nothing was to be copied


# -- containment: hostile inputs ------------------------------------------------------------------
@pytest.fixture
def hostile(tmp_path) -> tuple[Path, Path]:
    """A CSV dataset two folders down whose rows name a secret outside it five ways."""
    secret = tmp_path / "secret" / "key.png"
    secret.parent.mkdir()
    secret.write_bytes(b"\x89PNG\r\n\x1a\nSECRET-BYTES")
    ds = tmp_path / "a" / "ds"
    ok = png(ds / "img" / "ok.png")
    (ds / "img" / "evil.png").symlink_to(Path("../../../secret/key.png"))
    (ds / "img" / "good.png").symlink_to(Path("ok.png"))
    rows = [
        ("abs", str(secret)),
        ("dotdot", "../../secret/key.png"),
        ("symlink_out", "img/evil.png"),
        ("symlink_in", "img/good.png"),
        ("plain", "img/ok.png"),
    ]
    text = "sample,image,x,y,w,h,theta\n" + "".join(f"{s},{i},4,3,2,1,0\n" for s, i in rows)
    (ds / "grasps.csv").write_text(text)
    assert ok.is_file()
    return ds, secret


def test_csv_images_outside_are_counted_skips(hostile):
    ds_dir, secret = hostile
    ds = converters.read(ds_dir, "csv")
    got = {s.id: s.image for s in ds.samples}
    assert got["abs"] is None and got["dotdot"] is None and got["symlink_out"] is None
    assert got["symlink_in"] == ds_dir / "img" / "good.png"
    assert got["plain"] == ds_dir / "img" / "ok.png"
    assert len(ds.skips) == 3 and ds.n_skipped == 0  # images left out, no grasp lost
    for skip, name in zip(ds.skips, ["abs", "dotdot", "symlink_out"], strict=True):
        assert_outside_skip(skip, secret)
        assert repr(name) in skip.reason
    back = converters.read(ds_dir, "csv", ALLOW)
    assert all(s.image is not None for s in back.samples) and back.skips == []


def test_convert_copy_never_copies_a_file_from_outside(hostile, tmp_path):
    ds_dir, secret = hostile
    out = tmp_path / "out"
    r = run("convert", ds_dir, out, "--to", "csv", "--images", "copy")
    assert r.exit_code == 0, r.output
    assert "images written  2" in r.output and "files left out  3" in r.output
    assert "--allow-outside-images" in r.output  # the CLI's hint
    assert not any(b"SECRET-BYTES" in b for b in tree_bytes(out))
    r = run("convert", ds_dir, tmp_path / "strict", "--to", "csv", "--strict")
    assert r.exit_code == 1 and not (tmp_path / "strict").exists()
    r = run("convert", ds_dir, tmp_path / "allowed", "--to", "csv", "--allow-outside-images")
    assert r.exit_code == 0 and "images written  5" in r.output, r.output
    assert any(b"SECRET-BYTES" in b for b in tree_bytes(tmp_path / "allowed"))


def test_xml_path_outside_is_a_skip_not_a_copy(tmp_path):
    outside = png(tmp_path / "elsewhere" / "x.png")
    ds_dir = tmp_path / "ds"
    ds_dir.mkdir()
    (ds_dir / "a.xml").write_text(XML.format(filename="x", path=outside))
    (s,), (skip,) = voc_read.read_file(ds_dir / "a.xml", ds_dir, ReadOptions())
    assert s.image is None
    assert_outside_skip(skip, outside)
    (s,), skips = voc_read.read_file(ds_dir / "a.xml", ds_dir, ALLOW)
    assert s.image == outside and skips == []
    # a <path> that exists inside the dataset folder is used
    inside = png(ds_dir / "deep" / "x.png")
    (ds_dir / "b.xml").write_text(XML.format(filename="y", path=inside))
    (s,), skips = voc_read.read_file(ds_dir / "b.xml", ds_dir, ReadOptions())
    assert s.image == inside and skips == []


def test_symlinks_beside_the_annotation_per_format(tmp_path):
    target = png(tmp_path / "outside" / "t.png")
    ds_dir = tmp_path / "ds"
    ds_dir.mkdir()
    (ds_dir / "pcd0100cpos.txt").write_text(SQUARE)
    (ds_dir / "pcd0100r.png").symlink_to(target)
    (ds_dir / "0_obj_grasps.txt").write_text("4;3;0;2;1\r\n")
    (ds_dir / "0_obj_RGB.png").symlink_to(target)
    (ds_dir / "0_obj_mask.png").symlink_to(Path("0_obj_RGB.png"))  # inside, but on to outside
    (ds_dir / "v.xml").write_text(XML.format(filename="v.png", path=""))
    (ds_dir / "v.png").symlink_to(target)
    for mod, key in ((cornell, "pcd0100cpos.txt"), (jacquard, "0_obj_grasps.txt")):
        (s,), skips = mod.read_file(ds_dir / key, ds_dir, ReadOptions())
        assert s.image is None and skips, mod.NAME
        for k in skips:
            assert OUTSIDE in k.reason and str(target) in k.reason
    (s,), skips = jacquard.read_file(ds_dir / "0_obj_grasps.txt", ds_dir, ReadOptions())
    assert s.mask is None and [k.reason.split()[0] for k in skips] == ["image", "mask"]
    (s,), (skip,) = voc_read.read_file(ds_dir / "v.xml", ds_dir, ReadOptions())
    assert s.image is None
    assert_outside_skip(skip, ds_dir / "v.png")
    # an image folder that is a symlink to outside does not carry its target in
    voc = tmp_path / "voc"
    (voc / "Annotations").mkdir(parents=True)
    (voc / "Annotations" / "t.xml").write_text(XML.format(filename="t", path=""))
    (voc / "JPEGImages").symlink_to(target.parent, target_is_directory=True)
    for root in (voc, voc / "Annotations"):
        (s,), (skip,) = voc_read.read_file(voc / "Annotations" / "t.xml", root, ReadOptions())
        assert s.image is None and OUTSIDE in skip.reason
        (s,), _ = voc_read.read_file(voc / "Annotations" / "t.xml", root, ALLOW)
        assert s.image == voc / "JPEGImages" / "t.png"


# -- the CLI ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "cmd", ["convert", "stats", "validate", "draw", "score", "augment", "train", "predict"]
)
def test_every_reading_command_takes_the_image_options(cmd):
    r = run(cmd, "--help")
    assert r.exit_code == 0 and "--images-dir" in r.output
    assert "--allow-outside-images" in r.output


def test_augment_reads_images_from_images_dir(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "pcd0100cpos.txt").write_text(SQUARE)
    pics = tmp_path / "pics"
    png(pics / "pcd0100r.png", 40, 30)
    r = run("augment", src, tmp_path / "none", "--copies", 1, "--seed", 0)
    assert r.exit_code == 1 and "no image" in r.output
    out = tmp_path / "aug"
    r = run("augment", src, out, "--copies", 1, "--seed", 0, "--images-dir", pics, "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["images"] == 1 and len(list(out.glob("*r.png"))) == 1


def test_listing_finds_what_a_stat_per_candidate_finds(tmp_path):
    """A read's folder listing only spares stat calls: with and without it, every
    annotation finds the same image (or none), whatever the case of the extension, an image
    folder beside it, a folder or dangling link named like an image, a non-ASCII name."""
    from graspdata.converters.images import Listing, voc_image

    ann, imgs = tmp_path / "Annotations", tmp_path / "JPEGImages"
    png(ann / "upper.PNG")
    png(imgs / "beside.jpg")
    png(ann / "é.png")
    (ann / "dir.png").mkdir()
    (ann / "dangling.png").symlink_to(tmp_path / "nowhere.png")
    cases = {  # stem -> <filename>, expected image
        "upper": ("upper", ann / "upper.PNG"),
        "beside": ("beside.jpg", imgs / "beside.jpg"),
        "é": ("é.png", ann / "é.png"),
        "dir": ("dir.png", None),
        "dangling": ("dangling.png", None),
        "none": ("none.png", None),
    }
    listed = ReadOptions(listing=Listing())
    for stem, (filename, want) in cases.items():
        xml = ann / f"{stem}.xml"
        plain = voc_image(xml, tmp_path, ReadOptions(), filename, None)
        fast = voc_image(xml, tmp_path, listed, filename, None)
        assert plain == fast == (want, None), stem


def test_listing_keys_all_names_as_one_by_one():
    """The keys of a list of names, made at once for plain names, are each name's own key
    (None for a name a listing cannot tell: a separator, non-ASCII, "", ".", "..")."""
    from graspdata.converters.images import _key, _keys

    cases = [
        ["a.png", "A.PNG", "x.b", "pcd0100r.tiff"],
        ["a.png", "é.png"],
        ["a/b.png", "c.png"],
        ["", "d.png"],
        [".", "..", "e.png"],
        ["f\x00g.png", "h.png"],
        [],
    ]
    for names in cases:
        assert _keys(names) == [_key(n) for n in names], names


def test_listing_finds_the_path_text_as_a_stat_does(tmp_path):
    """<path> is tried where the search found nothing: with a listing, a plain name beside
    the XML is ruled out by it, other paths are still looked up on disk; the same image (or
    none) as without a listing."""
    from graspdata.converters.images import Listing, voc_image

    ann = tmp_path / "ann"
    png(ann / "other.PNG")
    png(tmp_path / "up.png")
    png(ann / "sub" / "deep.png")
    cases = {  # <path> -> expected image
        "other.PNG": ann / "other.PNG",
        "OTHER.png": None,  # case-sensitive file system: not the same file
        "missing.png": None,
        "../up.png": ann / "../up.png",
        "sub/deep.png": ann / "sub/deep.png",
        str(tmp_path / "up.png"): tmp_path / "up.png",
    }
    listed = ReadOptions(listing=Listing(), allow_outside_images=True)
    plain = ReadOptions(allow_outside_images=True)
    for text, want in cases.items():
        if text == "OTHER.png" and (ann / "OTHER.png").exists():
            want = ann / "OTHER.png"  # a case-insensitive file system finds it
        xml = ann / "x.xml"
        assert voc_image(xml, tmp_path, plain, "nothing.png", text) == (want, None), text
        assert voc_image(xml, tmp_path, listed, "nothing.png", text) == (want, None), text


def test_listing_is_one_read_s_snapshot(tmp_path):
    """A folder is listed once per read: an image added after that is found by the next read
    (a new listing), not by the one already made."""
    from graspdata.converters.images import Listing, locate

    xml = tmp_path / "a.xml"
    listed = ReadOptions(listing=Listing())
    assert locate(xml, tmp_path, listed, ["a.png"]) == (None, None)
    png(tmp_path / "a.png")
    assert locate(xml, tmp_path, listed, ["a.png"]) == (None, None)
    fresh = ReadOptions(listing=Listing())
    assert locate(xml, tmp_path, fresh, ["a.png"]) == (tmp_path / "a.png", None)
