"""How commands fail: every input named is read or refused, every fault is one `error:` line
with the documented exit code (1 data, 2 usage), every size option has an upper bound."""

from __future__ import annotations

import errno
import json
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import run

from graspdata import converters
from graspdata.limits import MAX_IMAGE_SIDE, MAX_INPUT_SIZE

REPO = Path(__file__).resolve().parents[1]
SQUARE = "10 10\n30 10\n30 20\n10 20\n"
CSV_HEADER = "sample,x,y,w,h,theta\n"


def one_error(r, code: int) -> str:
    """The command exited ``code`` with exactly one `error:` line and no traceback."""
    assert r.exit_code == code, (r.exit_code, r.output, r.exception)
    assert not isinstance(r.exception, Exception) or isinstance(r.exception, SystemExit), r.output
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "Traceback" not in r.output, r.output
    return errors[0]


def leftovers(folder: Path) -> list[str]:
    """Staging folders, lock files: anything hidden a run may leave beside its output."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def cornell(root: Path, n: int = 1) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        (root / f"pcd{i:04d}cpos.txt").write_text(SQUARE)
    return root


# -- 1. a wrong --from, an empty input -----------------------------------------------------------
def test_wrong_from_is_a_usage_error_naming_what_the_input_is(tmp_path, sample_data):
    for args in (
        [
            "convert",
            sample_data / "labelimg2",
            tmp_path / "out",
            "--from",
            "jacquard",
            "--to",
            "csv",
        ],
        ["stats", sample_data / "labelimg2", "--from", "jacquard"],
    ):
        line = one_error(run(*args), 2)
        assert "no jacquard annotation files" in line and "looks like labelimg2" in line
    assert not (tmp_path / "out").exists() and leftovers(tmp_path) == []


def test_wrong_gt_format_of_score_is_the_same_one_line(tmp_path, sample_data):
    preds = tmp_path / "p.json"
    preds.write_text(json.dumps({"predictions": [{"image": "a", "grasps": []}]}))
    r = run("score", preds, "--gt", sample_data / "cornell", "--gt-format", "labelimg2")
    line = one_error(r, 2)
    assert "no labelimg2 annotation files" in line and "looks like cornell" in line


@pytest.mark.parametrize("fmt", [None, "csv", "cornell"])
def test_empty_src_is_an_error_and_writes_nothing(tmp_path, fmt):
    (tmp_path / "empty").mkdir()
    args = ["convert", tmp_path / "empty", tmp_path / "out", "--to", "csv"]
    line = one_error(run(*args, *(["--from", fmt] if fmt else [])), 2)
    assert "no annotation files of a known format" in line
    assert not (tmp_path / "out").exists()


# -- 2. data never lost without a word ----------------------------------------------------------
@pytest.mark.parametrize(
    "text, expect",
    [
        ("sample;x;y;w;h;theta\na;1;2;3;4;0\n", ":1: header lacks column(s) sample, x, y"),
        ("sample,x,y,w,h\na,1,2,3,4\n", ":1: header lacks column(s) theta"),
        (CSV_HEADER, "no samples in 1 csv file(s)"),
    ],
    ids=["semicolons", "missing-column", "no-rows"],
)
def test_named_csv_that_is_not_readable_is_an_error_naming_it(tmp_path, text, expect):
    f = tmp_path / "mine.csv"
    f.write_text(text)
    line = one_error(run("convert", f, tmp_path / "out", "--from", "csv", "--to", "csv"), 1)
    assert f"{f}" in line and expect in line
    if "semicolons" in text or ";" in text:
        assert "separator must be a comma" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("to", ["cornell", "jacquard", "labelimg2", "csv"])
def test_two_ids_naming_one_output_path_are_refused_for_every_writer(tmp_path, to):
    f = tmp_path / "g.csv"
    f.write_text(CSV_HEADER + "a/b,10,10,5,3,0\na//b,20,20,5,3,0\n")
    r = run("convert", f, tmp_path / "out", "--to", to, "--images", "none")
    line = one_error(r, 1)
    assert "'a/b'" in line and "'a//b'" in line and "would both be written as 'a/b'" in line
    assert not (tmp_path / "out").exists()


def test_distinct_ids_still_convert(tmp_path):
    f = tmp_path / "g.csv"
    f.write_text(CSV_HEADER + "a/b,10,10,5,3,0\na_b,20,20,5,3,0\n")
    r = run("convert", f, tmp_path / "out", "--to", "cornell", "--images", "none", "--json")
    assert r.exit_code == 0, r.output
    out = tmp_path / "out"
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*.txt")) == [
        "a/bcpos.txt",
        "a_bcpos.txt",
    ]
    assert len(converters.read(out, "cornell")) == 2


def test_walk_follows_linked_folders_and_reports_every_file_it_leaves_out(tmp_path):
    src = cornell(tmp_path / "src", 1)
    cornell(tmp_path / "elsewhere", 2)
    (src / "linked").symlink_to(tmp_path / "elsewhere")
    (src / "loop").symlink_to(src)
    (src / ".pcd0005cpos.txt").write_text(SQUARE)
    (src / "pcd0006cpos.txt~").write_text(SQUARE)
    (src / "pcd\n0007cpos.txt").write_text(SQUARE)
    (src / "pcd0008cpos.txt").symlink_to(tmp_path / "nowhere")
    (src / ".git").mkdir()
    r = run("convert", src, tmp_path / "out", "--to", "csv", "--images", "none", "--json")
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    # pcd0000 here and pcd0000, pcd0001 through the link (the repeated id gets its folder)
    assert rep["samples"] == 3
    why = {Path(s["file"]).name: s["reason"] for s in rep["skips"]}
    assert why == {
        ".pcd0005cpos.txt": "hidden file: left out",
        "pcd0006cpos.txt~": "editor backup or temporary file: left out",
        "pcd\n0007cpos.txt": "file name has a line break, control character or non-UTF-8 "
        "bytes: left out",
        "pcd0008cpos.txt": "dangling symbolic link",
        ".git": "hidden folder: left out",
        "loop": "folder already walked (a symbolic link loop)",
    }
    assert all(s["count"] == 0 for s in rep["skips"]) and rep["skipped"] == 0
    strict = run("convert", src, tmp_path / "o2", "--to", "csv", "--images", "none", "--strict")
    assert strict.exit_code == 1 and not (tmp_path / "o2").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_unreadable_file_is_reported(tmp_path):
    src = cornell(tmp_path / "src", 2)
    (src / "pcd0001cpos.txt").chmod(0)
    r = run("convert", src, tmp_path / "out", "--to", "csv", "--images", "none", "--json")
    assert r.exit_code == 0, r.output
    reasons = [s["reason"] for s in json.loads(r.stdout)["skips"]]
    assert reasons == ["file not readable (permission denied): left out"]


def test_a_named_file_is_read_whatever_its_name(tmp_path):
    f = tmp_path / ".hidden.csv"
    f.write_text(CSV_HEADER + "a,10,10,5,3,0\n")
    r = run("convert", f, tmp_path / "out", "--from", "csv", "--to", "csv", "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["samples"] == 1


# -- 3. faults: one line, the documented exit code ----------------------------------------------
def _convert(src: Path, dst, *extra):
    return run("convert", src, dst, "--to", "csv", *extra)


def test_read_only_dst(tmp_path, monkeypatch):
    src = cornell(tmp_path / "src")
    parent = tmp_path / "ro"
    parent.mkdir()
    real = os.mkdir

    def refuse(path, *a, **k):  # what a read-only mount answers (root ignores chmod)
        if str(path).startswith(str(parent)):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real(path, *a, **k)

    monkeypatch.setattr(os, "mkdir", refuse)
    line = one_error(_convert(src, parent / "out"), 2)
    assert "Read-only file system" in line and str(parent) in line


def test_disk_full_while_copying_images(tmp_path, monkeypatch, sample_data):
    def full(src, dst, *a, **k):
        Path(dst).write_bytes(b"partial")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(shutil, "copyfile", full)
    line = one_error(_convert(sample_data / "cornell", tmp_path / "out"), 1)
    assert "No space left on device" in line and "images" in line  # names the file
    assert leftovers(tmp_path) == [] and not (tmp_path / "out").exists()


def test_file_size_limit_in_a_real_process(tmp_path, sample_data):
    limit = 4096  # below every image of sample_data/cornell

    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    r = subprocess.run(
        [sys.executable, "-m", "graspdata", "convert", sample_data / "cornell", tmp_path / "out"]
        + ["--to", "csv"],
        capture_output=True,
        text=True,
        preexec_fn=small_files,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=120,
    )
    assert r.returncode == 1, r.stderr
    assert r.stderr.count("error:") == 1 and "File too large" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert leftovers(tmp_path) == [] and not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "fmt, suffix",
    [
        ("labelimg2", ".xml"),
        ("rolabelimg", ".xml"),
        ("jacquard", "_grasps.txt"),
        ("cornell", ".txt"),
    ],
)
def test_a_failed_annotation_write_names_its_file(tmp_path, sample_data, fmt, suffix):
    # Annotation files are written plainly inside the staged folder: a write that fails
    # (here: over a 200-byte file-size limit) still names its file, in one line, and the
    # staged folder goes with DST untouched.
    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (200, 200))

    r = subprocess.run(
        [sys.executable, "-m", "graspdata", "convert", sample_data / "cornell", tmp_path / "out"]
        + ["--to", fmt, "--images", "none"],
        capture_output=True,
        text=True,
        preexec_fn=small_files,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=120,
    )
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1 and "File too large" in lines[0], r.stderr
    named = lines[0].removeprefix("error: ").split(":")[0]
    # named as it would be in DST, not by its staging path (issue 22)
    assert named.endswith(suffix) and ".partial-" not in named, lines[0]
    assert named.startswith(f"{tmp_path / 'out'}{os.sep}"), lines[0]
    assert leftovers(tmp_path) == [] and not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "make, expect",
    [
        (lambda t: t / ("n" * 300), "File name too long"),
        (lambda t: (t / "link").symlink_to(t / "gone") or t / "link", "dangling symbolic link"),
        (lambda t: (t / "f").write_text("x") and t / "f" / "sub" / "out", "which is a file"),
        (lambda t: (t / "g").write_text("x") and t / "g", "exists and is not a folder"),
    ],
    ids=["too-long", "dangling-link", "under-a-file", "is-a-file"],
)
def test_unusable_dst_is_a_usage_error(tmp_path, make, expect):
    src = cornell(tmp_path / "src")
    dst = make(tmp_path)
    assert expect in one_error(_convert(src, dst, "--images", "none"), 2)


def test_nul_in_an_output_path_is_refused(tmp_path):
    # argv cannot carry a NUL (exec refuses it); the library's callers can.
    from graspdata.errors import UsageError
    from graspdata.outputs import staged_dir

    with pytest.raises(UsageError, match="NUL character"):
        with staged_dir(tmp_path / "out\0put"):
            pass


def test_nul_in_a_sample_id_is_a_data_error(tmp_path):
    f = tmp_path / "g.csv"
    f.write_text(CSV_HEADER + "a\0b,10,10,5,3,0\n")
    line = one_error(_convert(f, tmp_path / "out", "--images", "none", "--to", "cornell"), 1)
    assert "NUL character" in line


def _preds(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "preds.json"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, expect",
    [
        ("[" * 100_000 + "]" * 100_000, "JSON nested too deeply"),
        (
            '{"predictions": [{"image": "pcd0000", "grasps": [{"x": ' + "9" * 5000 + "}]}]}",
            "JSON value not readable",
        ),
    ],
    ids=["deep", "huge-int"],
)
def test_predictions_json_that_python_cannot_hold(tmp_path, sample_data, text, expect):
    r = run("score", _preds(tmp_path, text), "--gt", sample_data / "cornell")
    line = one_error(r, 1)
    assert "preds.json" in line and expect in line


@pytest.mark.parametrize(
    "data, expect",
    [
        (b'{"transform": ' * 50_000 + b"1" + b"}" * 50_000, "JSON nested too deeply"),
        (b'{"transform": "caf\xe9"}', "not UTF-8 text"),
        (b'{"transform": ' + b"7" * 5000 + b"}", "JSON value not readable"),
    ],
    ids=["deep", "latin-1", "huge-int"],
)
def test_pipeline_file_faults_are_usage_errors(tmp_path, sample_data, data, expect):
    p = tmp_path / "pipe.json"
    p.write_bytes(data)
    r = run("augment", sample_data / "cornell", tmp_path / "out", "--pipeline", p)
    line = one_error(r, 2)
    assert "pipe.json" in line and expect in line
    assert not (tmp_path / "out").exists()


def _checkpoint(path: Path, **fields) -> Path:
    import torch

    from graspdata.train.checkpoint import CKPT_FORMAT

    ck = {"format": CKPT_FORMAT, "model_config": {}, "state_dict": {}, "input_size": 64}
    ck.update(fields)
    for k in [k for k, v in fields.items() if v is None]:
        del ck[k]
    torch.save(ck, path)
    return path


@pytest.mark.parametrize(
    "fields, expect",
    [
        ({"input_size": None}, "field 'input_size' is missing or not a int"),
        ({"input_size": "64"}, "field 'input_size' is missing or not a int"),
        ({"input_size": 10**6}, "at most"),
        ({"state_dict": [1, 2]}, "field 'state_dict' is missing or not a dict"),
        ({"state_dict": {"w": "not a tensor"}}, "weight 'w' is not a tensor"),
        ({"model_config": {"backbone": "no-such-net"}}, "no valid model config"),
    ],
    ids=[
        "no-input-size",
        "str-input-size",
        "huge-input-size",
        "list-weights",
        "str-weight",
        "bad-config",
    ],
)
def test_crafted_checkpoint_is_one_data_error(tmp_path, sample_data, fields, expect):
    ck = _checkpoint(tmp_path / "c.pt", **fields)
    r = run("predict", ck, sample_data / "cornell" / "pcd0000r.png", "--out", tmp_path / "p.json")
    line = one_error(r, 1)
    assert "c.pt" in line and expect in line
    assert not (tmp_path / "p.json").exists()


# -- 5. every size option has an upper bound ----------------------------------------------------
def test_size_options_are_bounded_before_anything_is_allocated(tmp_path, sample_data):
    huge = "100000x100000"
    cases = [
        (["synth", tmp_path / "s", "--size", huge], f"at most {MAX_IMAGE_SIDE} px"),
        (
            ["cornell", "depth", sample_data / "cornell", "--size", huge],
            f"at most {MAX_IMAGE_SIDE}",
        ),
        (
            ["augment", sample_data / "cornell", tmp_path / "a", "--crop", "100000"],
            f"at most {MAX_IMAGE_SIDE} px",
        ),
    ]
    for args, expect in cases:
        line = one_error(run(*args), 2)
        assert expect in line and "100000x100000" in line
    assert list(tmp_path.iterdir()) == []


def test_train_input_size_is_bounded(tmp_path, sample_data):
    r = run("train", sample_data / "cornell", "--out", tmp_path / "run", "--input-size", 100_032)
    line = one_error(r, 2)
    assert f"at most {MAX_INPUT_SIZE}" in line
    assert not (tmp_path / "run").exists()


def test_largest_allowed_size_is_accepted_by_the_check():
    from graspdata.limits import check_image_size

    assert check_image_size("size", (MAX_IMAGE_SIDE, 1)) == (MAX_IMAGE_SIDE, 1)


def test_a_missing_optional_dependency_is_one_line_naming_the_extra(monkeypatch, tmp_path):
    """`train` without torch installed: one error line that says how to install it."""
    import builtins

    from click.testing import CliRunner

    from graspdata.cli import main

    real = builtins.__import__

    def no_torch(name, *args, **kwargs):
        if name == "torch" or name.startswith("torch."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_torch)
    for mod in [m for m in sys.modules if m == "torch" or m.startswith("torch.")]:
        monkeypatch.delitem(sys.modules, mod)
    for mod in [m for m in sys.modules if m.startswith("graspdata.train")]:
        monkeypatch.delitem(sys.modules, mod)
    data = Path(__file__).resolve().parents[1] / "sample_data" / "cornell"
    r = CliRunner().invoke(main, ["train", str(data), "--out", str(tmp_path / "r")])
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert (
        lines[-1].startswith("error: this command needs torch") and "graspdata[train]" in lines[-1]
    )
    assert "Traceback" not in r.output


@pytest.mark.parametrize(
    "name,plain",
    [
        ("a", True),
        ("01/pcd0100", True),
        ("a.b-c_d/e.xml", True),
        ("a..b", True),  # a file name, not a parent folder
        ("..", False),
        ("../x", False),
        ("a/../../x", False),
        ("./a", False),
        ("a//b", False),
        ("/abs", False),
        ("a\\b", False),
        (".hidden", False),
        ("a/", False),
        ("", False),
        ("é", False),
        ("a\0b", False),
    ],
)
def test_plain_output_paths_take_the_fast_path_and_keep_their_key(tmp_path, name, plain):
    """The writers' fast path (outputs.is_plain) only takes names whose key the general rule
    gives unchanged, and leaves everything that could leave the folder to that rule."""
    from pathlib import PurePosixPath

    from graspdata.errors import DataError
    from graspdata.outputs import is_plain, output_key, safe_join

    assert is_plain(name) is plain
    if plain:
        assert output_key(name) == str(PurePosixPath(name)) == name
        assert safe_join(tmp_path, name) == tmp_path.joinpath(*name.split("/"))
    elif ".." in name.split("/") or name.startswith("/") or "\0" in name or not name:
        with pytest.raises(DataError):
            output_key(name)
