"""`graspdata convert` / `detect` as a user runs them: reports, exit codes, atomic output."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import run, tree

# Two rectangles, the second with a NaN corner: 1 read, 1 skipped.
CPOS = "10 10\n30 10\n30 20\n10 20\nNaN NaN\n40 40\n40 50\nNaN NaN\n"


def _cornell(root: Path) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "pcd0100cpos.txt").write_text(CPOS)
    return root


def test_convert_reports_counts_and_skips(tmp_path):
    src = _cornell(tmp_path / "src")
    r = run("convert", src, tmp_path / "out", "--to", "csv", "--images", "none", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    assert rep["from"] == "cornell"  # detected
    assert (rep["samples"], rep["grasps_read"], rep["grasps_written"], rep["skipped"]) == (
        1,
        1,
        1,
        1,
    )
    assert rep["skips"][0]["line"] == 5 and "pcd0100cpos.txt" in rep["skips"][0]["file"]
    text = run("convert", src, tmp_path / "out2", "--to", "csv", "--images", "none")
    assert "grasps skipped  1" in text.output and "pcd0100cpos.txt:5" in text.output


def test_strict_turns_a_skip_into_failure_and_writes_nothing(tmp_path):
    src = _cornell(tmp_path / "src")
    before = tree(src)
    r = run("convert", src, tmp_path / "out", "--to", "csv", "--strict")
    assert r.exit_code == 1
    assert not (tmp_path / "out").exists()
    assert tree(src) == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]  # no staging left


@pytest.mark.parametrize("where", ["same", "inside"])
def test_dst_equal_to_or_inside_src_is_a_usage_error(tmp_path, where):
    src = _cornell(tmp_path / "src")
    dst = src if where == "same" else src / "sub"
    r = run("convert", src, dst, "--to", "cornell")
    assert r.exit_code == 2
    assert "input" in r.output
    assert sorted(p.name for p in src.iterdir()) == ["pcd0100cpos.txt"]


def test_non_empty_dst_needs_overwrite(tmp_path):
    src = _cornell(tmp_path / "src")
    dst = tmp_path / "out"
    dst.mkdir()
    (dst / "keep.txt").write_text("mine")
    r = run("convert", src, dst, "--to", "cornell")
    assert r.exit_code == 2 and "--overwrite" in r.output
    assert (dst / "keep.txt").read_text() == "mine"
    r = run("convert", src, dst, "--to", "cornell", "--overwrite")
    assert r.exit_code == 0, r.output
    assert not (dst / "keep.txt").exists() and (dst / "pcd0100cpos.txt").exists()


def test_failed_write_leaves_dst_as_it_was(tmp_path, monkeypatch):
    from graspdata import converters

    src = _cornell(tmp_path / "src")
    dst = tmp_path / "out"
    dst.mkdir()
    (dst / "old.txt").write_text("old")

    def broken(ds, out, fmt, opts=None):
        (out / "half.txt").write_text("half-written")
        raise converters.DataError("disk on fire", out)

    monkeypatch.setattr(converters, "write", broken)
    r = run("convert", src, dst, "--to", "cornell", "--overwrite")
    assert r.exit_code == 1 and "disk on fire" in r.output
    assert tree(dst) == {"old.txt": b"old"}
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_detect_prints_the_format_and_names_candidates(tmp_path):
    src = _cornell(tmp_path / "mixed")
    assert run("detect", src).output.strip() == "cornell"
    (src / "x_grasps.txt").write_text("10;10;0;20;5\n")
    r = run("detect", src)
    assert r.exit_code == 2
    assert "cornell" in r.output and "jacquard" in r.output
    empty = tmp_path / "empty"
    empty.mkdir()
    r = run("detect", empty)
    assert r.exit_code == 2 and "no annotation files" in r.output


def test_unknown_format_is_a_usage_error(tmp_path):
    src = _cornell(tmp_path / "src")
    r = run("convert", src, tmp_path / "o", "--to", "nope")
    assert r.exit_code == 2


def test_python_dash_m_and_help_do_not_import_torch():
    code = (
        "import sys, runpy; sys.argv = ['graspdata', 'convert', '--help'];\n"
        "try:\n runpy.run_module('graspdata', run_name='__main__')\n"
        "except SystemExit: pass\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
        "assert 'albumentations' not in sys.modules, 'albumentations imported'\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "Convert the dataset at SRC" in r.stdout
