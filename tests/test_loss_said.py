"""Issue 22, item 5: loss is said out loud. A conversion that writes no grasp of an input that
has some fails; a missing image is not a lost grasp; repeated reasons are one line with a
count; -q keeps one warning line; an option that does nothing is a usage error; negatives
written as a class get a note; score warns about angles that look like degrees; printed
names cannot forge a line."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from conftest import SAMPLE_DATA, run, tree

from graspdata import converters as C
from graspdata.jobs.convert import WRITE_OPTION_FORMATS


@pytest.fixture
def cornell(tmp_path, sample_data):
    d = tmp_path / "cornell"
    shutil.copytree(sample_data / "cornell", d)
    return d


def _counts(path, fmt=None) -> tuple[int, int]:
    """(positives, negatives) as graspdata reads ``path``."""
    ds = C.read(path, fmt)
    pos = sum(int(s.grasps.label.sum()) for s in ds)
    return pos, ds.n_grasps - pos


def test_a_conversion_that_writes_no_grasp_fails_in_one_line(tmp_path, cornell):
    for f in cornell.glob("*cpos.txt"):
        f.write_text("")  # negatives only
    _, neg = _counts(cornell, "cornell")
    assert neg > 0
    error = (
        f"error: {cornell}: none of the {neg} grasps could be written as jacquard: "
        "negative grasps: Jacquard stores positives only; nothing written"
    )
    for quiet in (False, True):
        args = ["--from", "cornell", "--to", "jacquard"] + ["-q"] * quiet
        r = run("convert", cornell, tmp_path / "out", *args)
        assert r.exit_code == 1
        lines = r.stderr.splitlines()
        assert [ln for ln in lines if ln.startswith("error")] == [error] == lines[-1:]
        if quiet:
            assert lines == [error] and r.stdout == ""
        assert not (tmp_path / "out").exists()
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]


def test_q_still_prints_one_warning_line_when_grasps_are_left_out(tmp_path, cornell):
    pos, neg = _counts(cornell)
    r = run("convert", cornell, tmp_path / "out", "--to", "jacquard", "-q")
    assert r.exit_code == 0
    assert r.stderr.splitlines() == [
        f"warning: {neg} of {pos + neg} grasps not written: negative grasps: Jacquard stores "
        "positives only"
    ]
    assert r.stdout.splitlines() == [f"wrote {tmp_path / 'out'}"]
    assert _counts(tmp_path / "out", "jacquard") == (pos, 0)
    r = run("convert", cornell, tmp_path / "all", "--to", "csv", "-q")  # nothing left out
    assert r.exit_code == 0 and r.stderr == ""


def test_missing_images_are_counted_apart_and_grouped_into_one_line(tmp_path, cornell):
    for png in sorted(cornell.glob("*r.png"))[:5]:
        png.unlink()
    r = run("convert", cornell, tmp_path / "out", "--to", "csv", "--json")
    rep = json.loads(r.output)
    pos, neg = _counts(cornell)
    assert r.exit_code == 0
    assert (rep["grasps_written"], rep["skipped"], rep["files_left_out"]) == (pos + neg, 0, 5)
    r = run("convert", cornell, tmp_path / "out2", "--to", "csv")
    lines = [ln for ln in r.stdout.splitlines() if "record(s)" in ln]
    assert len(lines) == 1 and lines[0].split(":")[0].split() == [
        "5",
        "record(s),",
        "0",
        "grasp(s)",
    ]
    assert "grasps skipped  0" in r.stdout and "files left out  5" in r.stdout
    assert "warning:" not in r.stderr  # no grasp was lost


@pytest.mark.parametrize(
    "option, value",
    [
        ("--negative-class", "neg"),
        ("--classes", "cup"),
        ("--split-fraction", "0.5"),
        ("--seed", "3"),
        ("--naming", "cornell"),
        ("--cornell-style", "original"),
        ("--out-angle-unit", "deg"),
        ("--out-opening-edge", "h"),
    ],
)
def test_an_option_that_does_nothing_for_the_target_is_a_usage_error(
    tmp_path, cornell, option, value
):
    name = {
        "--negative-class": "negative_class",
        "--classes": "classes",
        "--split-fraction": "split_fraction",
        "--seed": "split_seed",
        "--naming": "naming",
        "--cornell-style": "cornell_style",
        "--out-angle-unit": "angle_unit",
        "--out-opening-edge": "opening_edge",
    }[option]
    uses = WRITE_OPTION_FORMATS[name]
    target = next(f for f in ("csv", "jacquard") if f not in uses)
    r = run("convert", cornell, tmp_path / "out", "--to", target, option, value)
    assert r.exit_code == 2
    assert r.stderr.splitlines() == [
        f"error: {option} does nothing when writing {target} (it applies to {', '.join(uses)})"
    ]
    assert not (tmp_path / "out").exists()
    r = run("convert", cornell, tmp_path / "ok", "--to", uses[0], option, value, "-q")
    assert r.exit_code in (0, 1) and "does nothing" not in r.stderr


def test_negatives_written_as_a_class_get_a_note(tmp_path, cornell):
    pos, neg = _counts(cornell)
    r = run("convert", cornell, tmp_path / "out", "--to", "yolo-obb", "--negative-class", "neg")
    assert r.exit_code == 0
    assert (
        f"note: {neg} negative grasp(s) written as class 'neg': yolo-obb has no negatives, so "
        "graspdata (and every other reader) reads them back as positive grasps of that class"
    ) in r.stderr.splitlines()
    back = C.read(tmp_path / "out", "yolo-obb")
    names = np.concatenate([s.grasps.name[s.grasps.label] for s in back])
    assert int((names == "neg").sum()) == neg and back.n_grasps == pos + neg
    r = run("convert", tmp_path / "out", tmp_path / "back", "--to", "cornell")  # the read side
    assert r.exit_code == 0
    assert (
        f"note: yolo-obb holds no negative grasps: {neg} of class 'neg' are written as "
        "positives (if they were negatives written as a class with --negative-class, they are "
        "positives now)"
    ) in r.stderr.splitlines()
    assert _counts(tmp_path / "back", "cornell") == (pos + neg, 0)
    # classes that do not say "neg" get no such note (sample_data's LabelImg2 classes)
    r = run("convert", SAMPLE_DATA / "labelimg2", tmp_path / "plain", "--to", "cornell")
    assert r.exit_code == 0 and "holds no negative grasps" not in r.stderr


def test_score_warns_when_prediction_angles_look_like_degrees(tmp_path, cornell):
    def preds(thetas, conv=None):
        doc = {
            "predictions": [
                {
                    "image": "pcd0000",
                    "grasps": [{"x": 50, "y": 40, "w": 20, "h": 10, "theta": t} for t in thetas],
                }
            ]
        }
        if conv:
            doc["angle_convention"] = conv
        p = tmp_path / f"p{len(list(tmp_path.iterdir()))}.json"
        p.write_text(json.dumps(doc))
        return p

    def warned(p):
        r = run("score", p, "--gt", cornell)
        assert r.exit_code == 0, r.output
        return [ln for ln in r.stderr.splitlines() if "are the angles degrees?" in ln]

    assert warned(preds([45, 90])) == [
        f"warning: {tmp_path / 'p1.json'}: angle 45 is above 2π, but angle_convention 'image' "
        "is in radians: are the angles degrees? (name a degrees convention in the file: "
        '"jacquard" is `image` in degrees)'
    ]
    (line,) = warned(preds([1, 3]))  # whole numbers below 2π: the XML rule's second half
    assert "every angle is a whole number (1, 3)" in line
    assert warned(preds([0.4, 1.2])) == []  # radians
    assert warned(preds([45, 90], "clock-deg")) == []  # a degrees convention


def test_a_name_with_a_line_break_cannot_forge_a_line(tmp_path, cornell):
    forged = tmp_path / "out\nerror: forged"
    forged.write_text("a file")
    r = run("convert", cornell, forged, "--to", "csv")
    assert r.exit_code == 2
    assert r.stderr.splitlines() == [
        f"error: output {tmp_path}/out\\nerror: forged exists and is not a folder"
    ]
    before = tree(cornell)
    (cornell / "pcd0000cpos.txt").rename(cornell / "pcd0000\ncpos.txt")
    r = run("stats", cornell)
    assert r.exit_code == 0
    assert not [ln for ln in r.output.splitlines() if ln.startswith("cpos.txt")]
    assert any("pcd0000\\ncpos.txt" in ln for ln in r.output.splitlines())
    assert len(tree(cornell)) == len(before)
