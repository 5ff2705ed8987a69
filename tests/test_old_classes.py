"""Issue 22, item 7: the rest of the old classes. The XML angle-range error names the flag and
the bound crossed; a CSV file named with --from csv that is empty or lacks a column is exit 1
naming the file (a folder of such files: exit 2, no file of that format); an output name too
long for the file system names the sample, not a staging path; the report's
Content-Security-Policy runs only the page's own script."""

from __future__ import annotations

import base64
import hashlib

import pytest
from conftest import run

from graspdata import htmlpage

XML = """<annotation><filename>a.png</filename><size><width>640</width><height>480</height>
<depth>3</depth></size><object><type>robndbox</type><name>g</name><robndbox><cx>10</cx>
<cy>10</cy><w>5</w><h>3</h><angle>{angle}</angle></robndbox></object></annotation>
"""


@pytest.mark.parametrize("angle, bound", [("270", "above 2π"), ("-400", "below -2π")])
def test_xml_angle_range_error_names_the_flag_and_the_bound(tmp_path, angle, bound):
    p = tmp_path / "a.xml"
    p.write_text(XML.format(angle=angle))
    r = run("convert", p, tmp_path / "out", "--from", "rolabelimg", "--to", "csv")
    assert r.exit_code == 1
    assert r.stderr.splitlines() == [
        f"error: {p}:3: <angle> {angle} is {bound} radians: the file may hold degrees "
        "(read it with --angle-unit deg)"
    ]
    assert not (tmp_path / "out").exists()
    r = run(
        "convert", p, tmp_path / "out", "--from", "rolabelimg", "--to", "csv", "--angle-unit", "deg"
    )
    assert r.exit_code == 0  # the flag the message names reads it


@pytest.mark.parametrize(
    "text, why",
    [("", "empty file"), ("sample,x,y,w,h\na,1,2,3,4\n", "1: header lacks column(s) theta")],
)
def test_csv_named_by_from_csv_that_is_empty_or_lacks_a_column(tmp_path, text, why):
    d = tmp_path / "data"
    d.mkdir()
    f = d / "grasps.csv"
    f.write_text(text)
    r = run("convert", f, tmp_path / "out", "--from", "csv", "--to", "cornell")
    assert r.exit_code == 1
    assert r.stderr.splitlines() == [
        f"error: {f}:{why}" if why[0].isdigit() else f"error: {f}: {why}"
    ]
    assert not (tmp_path / "out").exists()
    r = run("convert", d, tmp_path / "out", "--from", "csv", "--to", "cornell")  # the folder
    assert r.exit_code == 2 and r.stderr.startswith(f"error: {d}: no csv annotation files")
    assert not (tmp_path / "out").exists()


def test_an_output_name_too_long_names_the_sample(tmp_path):
    sid = "a" * 300
    src = tmp_path / "long.csv"
    src.write_text(f"sample,x,y,w,h,theta\n{sid},10,10,5,3,0.1\nb,10,10,5,3,0.1\n")
    for fmt in ("cornell", "labelimg2", "dota", "graspnet"):
        r = run("convert", src, tmp_path / "out", "--to", fmt, "--images", "none")
        assert r.exit_code == 1, fmt
        (line,) = r.stderr.splitlines()
        assert line.startswith(f"error: {src}: sample '{'a' * 40}'... (300 characters): its output")
        assert line.endswith("is too long for the file system") and ".partial-" not in line
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out") or p.name == "out"]


def test_the_reports_csp_allows_only_its_own_script():
    policy = dict(d.strip().split(" ", 1) for d in htmlpage.csp().split(";"))
    digest = base64.b64encode(hashlib.sha256(htmlpage.JS.encode()).digest()).decode()
    assert policy["script-src"] == f"'sha256-{digest}'"  # no 'unsafe-inline'
    assert policy["default-src"] == "'none'" and policy["img-src"] == "data:"
    assert policy["base-uri"] == policy["form-action"] == policy["frame-src"] == "'none'"
    page = htmlpage.page("t", [], [])
    assert f'content="{htmlpage.csp()}"' in page and f"<script>{htmlpage.JS}</script>" in page
