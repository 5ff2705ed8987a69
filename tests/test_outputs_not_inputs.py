"""Issue 22, item 3: one rule (outputs.check_not_input) for every output path of every
command: an output that is an input file, lies inside an input folder, or (a folder output,
replaced whole) contains an input is a usage error naming both, and nothing is written."""

from __future__ import annotations

import shutil

import pytest
from conftest import run, tree

from graspdata.errors import UsageError
from graspdata.outputs import check_not_input


@pytest.fixture
def data(tmp_path, sample_data):
    d = tmp_path / "data"
    shutil.copytree(sample_data / "cornell", d)
    return d


def refused(r, out, given, how) -> None:
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: output ")
    assert f"output {out} {how} {given}" in lines[0]


def test_report_out_that_is_the_annotation_file_read(data):
    ann = data / "pcd0000cpos.txt"
    before = tree(data)
    refused(run("report", ann, "--out", ann), ann, ann, "is the input")
    assert tree(data) == before


def test_report_out_inside_the_dataset_folder(data):
    before = tree(data)
    refused(
        run("report", data, "--out", data / "r.html"), data / "r.html", data, "is inside the input"
    )
    assert tree(data) == before


def test_report_out_that_is_the_predictions_file(tmp_path, data):
    preds = tmp_path / "p.json"
    preds.write_text('{"predictions": []}')
    refused(run("report", data, "--preds", preds, "--out", preds), preds, preds, "is the input")
    assert preds.read_text() == '{"predictions": []}'


def test_score_per_image_that_is_the_ground_truth_file(data):
    ann = data / "pcd0001cpos.txt"
    before = tree(data)
    r = run("score", data, "--gt", data, "--per-image", ann)
    refused(r, ann, data, "is inside the input")
    assert tree(data) == before


def test_score_per_image_that_is_the_predictions_file(tmp_path, data):
    preds = tmp_path / "p.json"
    preds.write_text('{"predictions": []}')
    refused(run("score", preds, "--gt", data, "--per-image", preds), preds, preds, "is the input")
    assert preds.read_text() == '{"predictions": []}'


def test_score_per_image_through_a_link_to_an_input(tmp_path, data):
    link = tmp_path / "link.csv"
    link.symlink_to(data / "pcd0002cpos.txt")
    before = tree(data)
    r = run(
        "score", data / "pcd0002cpos.txt", "--gt", data / "pcd0002cpos.txt", "--per-image", link
    )
    refused(r, link, data / "pcd0002cpos.txt", "is the input")
    assert tree(data) == before


def test_convert_dst_that_contains_the_splits_file(tmp_path, data):
    out = tmp_path / "out"
    out.mkdir()
    splits = out / "splits.csv"
    splits.write_text("sample,split\npcd0000,val\n")
    r = run("convert", data, out, "--to", "yolo-obb", "--splits", splits, "--overwrite")
    refused(r, out, splits, "contains the input")
    assert splits.read_text() == "sample,split\npcd0000,val\n"


def test_convert_dst_that_is_the_images_dir(tmp_path, data):
    imgs = tmp_path / "imgs"
    imgs.mkdir()
    r = run("convert", data, imgs / "x", "--to", "csv", "--images-dir", imgs)
    refused(r, imgs / "x", imgs, "is inside the input")
    assert not (imgs / "x").exists()


def test_augment_dst_inside_src(data):
    before = tree(data)
    refused(run("augment", data, data / "aug"), data / "aug", data, "is inside the input")
    assert tree(data) == before


def test_augment_preview_inside_src(data):
    before = tree(data)
    out = data / "preview.png"
    refused(run("augment", data, out, "--preview", "1"), out, data, "is inside the input")
    assert tree(data) == before


def test_draw_out_that_contains_the_data(tmp_path, data):
    before = tree(data)
    r = run("draw", data, "--out", tmp_path, "--overwrite")
    refused(r, tmp_path, data, "contains the input")
    assert tree(data) == before


def test_stats_plot_inside_the_dataset(data):
    before = tree(data)
    refused(
        run("stats", data, "--plot", data / "plots"), data / "plots", data, "is inside the input"
    )
    assert tree(data) == before


def test_export_onto_its_checkpoint(tmp_path):
    ckpt = tmp_path / "best.pt"
    ckpt.write_bytes(b"not a checkpoint")
    refused(run("export", ckpt, "--onnx", ckpt, "--overwrite"), ckpt, ckpt, "is the input")
    assert ckpt.read_bytes() == b"not a checkpoint"


def test_the_rule_itself(tmp_path):
    (tmp_path / "a").mkdir()
    f = tmp_path / "a" / "f.txt"
    f.write_text("x")
    hard = tmp_path / "hard.txt"
    hard.hardlink_to(f)
    with pytest.raises(UsageError, match="is the input"):
        check_not_input(hard, f)  # another name of the same file
    with pytest.raises(UsageError, match="contains the input"):
        check_not_input(tmp_path, f, folder=True)
    check_not_input(tmp_path, f)  # a file output beside the input's folder: allowed
    check_not_input(tmp_path / "b", tmp_path / "a", None, "-", folder=True)


def test_train_out_inside_the_training_data(data):
    pytest.importorskip("torch")
    before = tree(data)
    out = data / "run"
    refused(run("train", data, "--out", out, "--preset", "smoke"), out, data, "is inside the input")
    assert tree(data) == before


def test_predict_out_onto_its_checkpoint_or_into_its_images(data, tmp_path):
    """The checkpoint file is checked before it is read: any file stands in for it here."""
    pytest.importorskip("torch")
    ckpt = tmp_path / "best.pt"
    ckpt.write_bytes(b"not read")
    refused(run("predict", ckpt, data, "--out", ckpt), ckpt, ckpt, "is the input")
    out = data / "preds.json"
    refused(run("predict", ckpt, data, "--out", out), out, data, "is inside the input")
    assert ckpt.read_bytes() == b"not read" and not out.exists()
