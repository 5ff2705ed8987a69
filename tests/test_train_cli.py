"""`graspdata train` / `predict` end to end on sample_data (smoke preset), then `score`;
resume; torchrun DDP on CPU; bad input with clear errors."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")


from conftest import run_cli, with_depth  # noqa: E402

from graspdata.converters import read as read_dataset  # noqa: E402
from graspdata.imageio import read_image  # noqa: E402
from graspdata.viz import GROUND_TRUTH, PREDICTION  # noqa: E402

RUN_FILES = {"best.pt", "config.json", "last.pt", "log.csv", "log.json", "curves.png", "val_images"}


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> Path:
    """One smoke training on sample_data/cornell (12 images: 9 train / 3 validate)."""
    repo = Path(__file__).resolve().parents[1]
    run = tmp_path_factory.mktemp("train") / "run"
    code, out = run_cli(
        "train",
        repo / "sample_data" / "cornell",
        "--out",
        run,
        "--preset",
        "smoke",
        "--threads",
        "1",
        "--json",
    )
    assert code == 0, out
    return run


@pytest.mark.slow
def test_train_predict_score_end_to_end(smoke_run, sample_data, tmp_path):
    assert {p.name for p in smoke_run.iterdir()} == RUN_FILES
    log = json.loads((smoke_run / "log.json").read_text())
    assert [r["epoch"] for r in log["history"]] == [1, 2]  # smoke: 2 epochs
    assert log["config"]["model"] == {
        "backbone": "resnet18",
        "attention": "eca-cbam",
        "decoder": "gsconv",
        "angle_encoding": "sincos",
        "head_channels": 64,
        "channels": "rgb",
    }
    rows = (smoke_run / "log.csv").read_text().splitlines()
    assert rows[0].startswith("epoch,step,time_s,lr,loss,hm,off,size,angle,val_acc")
    assert len(rows) == 3 and all(0 <= float(r.split(",")[9]) <= 1 for r in rows[1:])

    preds = tmp_path / "preds.json"
    code, out = run_cli(
        "predict",
        smoke_run / "best.pt",
        sample_data / "cornell",
        "--out",
        preds,
        "--top-k",
        "5",
        "--threads",
        "1",
    )
    assert code == 0, out
    doc = json.loads(preds.read_text())
    assert set(doc) == {"predictions"}
    assert [e["image"] for e in doc["predictions"]] == [f"pcd{i:04d}" for i in range(12)]
    for e in doc["predictions"]:
        assert set(e) == {"image", "grasps"} and len(e["grasps"]) == 5
        for g in e["grasps"]:
            assert set(g) == {"x", "y", "w", "h", "theta", "score"}
            # centres inside the 320×240 image (letterbox padding is never a peak)
            assert -4 <= g["x"] < 324 and -4 <= g["y"] < 244 and 0 <= g["theta"] < 3.1416
        scores = [g["score"] for g in e["grasps"]]
        assert scores == sorted(scores, reverse=True)

    code, out = run_cli("score", preds, "--gt", sample_data / "cornell", "--json")
    assert code == 0, out
    rep = json.loads(out[out.index("{") :])
    assert rep["images"] == 12 and rep["predictions"]["grasps"] == 60

    # images instead of a dataset: ids are the file names, which score also resolves
    imgs = tmp_path / "imgs"
    imgs.mkdir()
    for i in (0, 1):
        shutil.copy(sample_data / "cornell" / f"pcd000{i}r.png", imgs)
    code, out = run_cli(
        "predict",
        smoke_run / "best.pt",
        imgs,
        "--out",
        tmp_path / "p2.json",
        "--top-k",
        "1",
        "--threads",
        "1",
    )
    assert code == 0, out
    doc2 = json.loads((tmp_path / "p2.json").read_text())
    assert [e["image"] for e in doc2["predictions"]] == ["pcd0000r.png", "pcd0001r.png"]
    # same network, same image: the same top grasp as in the dataset run
    assert doc2["predictions"][0]["grasps"][0] == doc["predictions"][0]["grasps"][0]


@pytest.mark.slow
def test_curves_and_validation_pictures(smoke_run, sample_data):
    curves = read_image(smoke_run / "curves.png")
    assert curves.shape[:2] == (400, 1000)  # 10 × 4 in at 100 dpi
    rgb = curves[..., :3].reshape(-1, 3)
    assert len(np.unique(rgb, axis=0)) > 50  # axes, text and lines, not a blank canvas
    assert (rgb < 128).all(axis=1).mean() > 0.005  # dark text and axes are there
    hist = json.loads((smoke_run / "log.json").read_text())["history"]
    steps = [r["step"] for r in hist if r.get("val_acc") is not None]
    folders = sorted((smoke_run / "val_images").iterdir())
    assert [f.name for f in folders] == [f"step{s:07d}" for s in steps]
    n_val = hist[-1]["val_images"]
    source = {s.id: s.image for s in read_dataset(sample_data / "cornell")}
    for f in folders:
        pics = sorted(f.rglob("*.png"))
        assert len(pics) == min(4, n_val)
        for p in pics:
            img = read_image(p)
            sid = p.relative_to(f).with_suffix("").as_posix()
            assert img.shape == read_image(source[sid]).shape  # the image's own size
            # drawn without antialiasing: the exact colours; a prediction may be tiny (its
            # centre mark alone is ~13 px) after 6 smoke steps
            for style, least in ((GROUND_TRUTH, 100), (PREDICTION, 5)):
                assert (img == style.jaw).all(axis=2).sum() >= least, (p, style)


@pytest.mark.slow
def test_resume_continues_and_refuses_other_architecture(sample_data, tmp_path):
    run = tmp_path / "run"
    base = (
        "train",
        sample_data / "cornell",
        "--out",
        run,
        "--preset",
        "smoke",
        "--threads",
        "1",
        "--no-augment",
    )
    assert run_cli(*base, "--epochs", "1")[0] == 0
    code, out = run_cli(*base, "--epochs", "2", "--resume")
    assert code == 0, out
    hist = json.loads((run / "log.json").read_text())["history"]
    # 9 training images, batch 4: 2 steps an epoch (the last batch of 1 is dropped)
    assert [r["epoch"] for r in hist] == [1, 2] and hist[1]["step"] == 4
    code, out = run_cli(*base, "--epochs", "3", "--resume", "--decoder", "conv")
    assert code == 2 and "was trained as" in out and "'decoder': 'gsconv'" in out
    code, out = run_cli(*base, "--epochs", "3")
    assert code == 2 and "not empty" in out  # never silently overwrites a run


@pytest.mark.slow
def test_torchrun_two_processes_agree_and_only_rank0_writes(smoke_run, sample_data, tmp_path):
    torchrun = Path(sys.executable).with_name("torchrun")
    if not torchrun.exists():
        pytest.fail(f"torchrun not found beside {sys.executable}")
    run = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    p = subprocess.run(
        [
            str(torchrun),
            "--standalone",
            "--nproc_per_node",
            "2",
            "-m",
            "graspdata",
            "train",
            str(sample_data / "cornell"),
            "--out",
            str(run),
            "--preset",
            "smoke",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    err = p.stderr
    assert "2 process(es) on cpu" in err
    # one digest line per rank, identical weights and accuracy
    digests = sorted(line.split(": ", 1)[1] for line in err.splitlines() if "/2: weights" in line)
    assert len(digests) == 2 and digests[0] == digests[1], err[-2000:]
    # epoch lines come from rank 0 only; the same files as a single process, nothing else
    assert sum(line.startswith("epoch ") for line in err.splitlines()) == 2
    assert {q.name for q in run.iterdir()} == {q.name for q in smoke_run.iterdir()}
    ddp_log = json.loads((run / "log.json").read_text())
    one_log = json.loads((smoke_run / "log.json").read_text())
    assert ddp_log["world_size"] == 2 and one_log["world_size"] == 1
    assert [set(r) for r in ddp_log["history"]] == [set(r) for r in one_log["history"]]
    # global batch 4 = 2 × 2: the same number of steps per epoch as one process
    assert [r["step"] for r in ddp_log["history"]] == [r["step"] for r in one_log["history"]]


def test_help_does_not_import_torch():
    code = (
        "import sys\n"
        "from click.testing import CliRunner\n"
        "from graspdata.cli import main\n"
        "for c in (['--help'], ['train', '--help'], ['predict', '--help'], ['export', '--help']):\n"
        "    assert CliRunner().invoke(main, c).exit_code == 0\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


# -- bad input -------------------------------------------------------------------------------
def test_dataset_without_positive_grasps(sample_data, tmp_path):
    data = tmp_path / "neg_only"
    data.mkdir()
    for i in range(3):
        shutil.copy(sample_data / "cornell" / f"pcd000{i}r.png", data)
        shutil.copy(sample_data / "cornell" / f"pcd000{i}cneg.txt", data)
    code, out = run_cli(
        "train", data, "--out", tmp_path / "run", "--preset", "smoke", "--split", "none"
    )
    assert code == 1 and "no positive grasps" in out, out
    assert not (tmp_path / "run").exists()


def test_unreadable_image(sample_data, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(sample_data / "cornell", data)
    (data / "pcd0004r.png").write_bytes(b"this is not a PNG")
    code, out = run_cli(
        "train", data, "--out", tmp_path / "run", "--preset", "smoke", "--threads", "1"
    )
    assert code == 1, out
    assert "pcd0004r.png: cannot read image" in out


@pytest.mark.slow
def test_checkpoint_of_another_kind_or_architecture(smoke_run, sample_data, tmp_path):
    # a bare backbone state dict is not a run checkpoint
    bare = tmp_path / "resnet18.pth"
    torch.save({"conv1.weight": torch.zeros(64, 3, 7, 7)}, bare)
    code, out = run_cli("predict", bare, sample_data / "cornell", "--out", tmp_path / "p.json")
    assert code == 1 and "not a graspdata G-RCenterNet checkpoint" in out
    # a checkpoint whose weights belong to another architecture than it names
    ck = torch.load(smoke_run / "best.pt", weights_only=True)
    ck["model_config"]["decoder"] = "conv"
    bad = tmp_path / "other.pt"
    torch.save(ck, bad)
    code, out = run_cli("predict", bad, sample_data / "cornell", "--out", tmp_path / "p.json")
    assert code == 1 and "other.pt: checkpoint weights do not fit" in out
    assert not (tmp_path / "p.json").exists()
    # not a checkpoint at all
    junk = tmp_path / "junk.pt"
    junk.write_text("hello")
    code, out = run_cli("predict", junk, sample_data / "cornell", "--out", tmp_path / "p.json")
    assert code == 1 and "not a torch checkpoint" in out


def test_bad_options(sample_data, tmp_path):
    code, out = run_cli(
        "train",
        sample_data / "cornell",
        "--out",
        tmp_path / "r",
        "--preset",
        "smoke",
        "--input-size",
        "100",
    )
    assert code == 2 and "multiple of 32" in out
    code, out = run_cli(
        "train",
        sample_data / "cornell",
        "--out",
        tmp_path / "r",
        "--preset",
        "smoke",
        "--split",
        "object",
    )
    assert code == 2 and "does not match --object-regex" in out


def test_mismatched_backbone_weights_on_the_command_line(sample_data, tmp_path):
    # a ResNet50-shaped first conv for a ResNet18 run (the smoke preset): refused before training
    bad = tmp_path / "r50.pth"
    torch.save(
        {
            "conv1.weight": torch.zeros(64, 3, 7, 7),
            "layer1.0.conv3.weight": torch.zeros(256, 64, 1, 1),
        },
        bad,
    )
    code, out = run_cli(
        "train",
        sample_data / "cornell",
        "--out",
        tmp_path / "r",
        "--preset",
        "smoke",
        "--backbone-weights",
        bad,
    )
    assert code == 1 and "r50.pth: weights do not match torchvision's resnet18" in out
    assert "unexpected: layer1.0.conv3.weight" in out and "missing" in out


@pytest.mark.slow
def test_predict_with_intrinsics_writes_poses_that_score_ignores(smoke_run, sample_data, tmp_path):
    import cv2
    import numpy as np

    data = with_depth(sample_data, tmp_path / "data")
    cv2.imwrite(str(data / "pcd0003d.tiff"), np.zeros((240, 320), np.float32))  # all holes
    K = tmp_path / "K.json"
    K.write_text(json.dumps({"fx": 300, "fy": 300, "cx": 159.5, "cy": 119.5}))
    T = tmp_path / "T.json"
    T.write_text(
        json.dumps({"camera_to_base": [[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]})
    )
    preds = tmp_path / "preds.json"
    args = ("predict", smoke_run / "best.pt", data, "--top-k", "3", "--threads", "1")
    code, out = run_cli(*args, "--out", preds, "--intrinsics", K, "--json")
    assert code == 0, out
    doc = json.loads(preds.read_text())
    assert doc["meta"]["pose"] == {
        "frame": "camera",
        "without_pose": {"no valid depth inside the rectangle": 3},
    }
    for e in doc["predictions"]:
        for g in e["grasps"]:
            p = g["pose"]
            if e["image"] == "pcd0003":
                assert p is None
                continue
            # by hand: X = (x − cx)·Z/f, Y = (y − cy)·Z/f, Z = 0.7, width = w·Z/f
            assert p["position"] == pytest.approx(
                [(g["x"] - 159.5) * 0.7 / 300, (g["y"] - 119.5) * 0.7 / 300, 0.7]
            )
            assert p["width"] == pytest.approx(g["w"] * 0.7 / 300)
            assert p["yaw"] == pytest.approx(g["theta"], abs=1e-9)
    code, out = run_cli("score", preds, "--gt", data, "--json")
    assert code == 0, out
    # the extrinsics shift x by 0.5 m in the base frame
    code, out = run_cli(*args, "--out", tmp_path / "b.json", "--intrinsics", K, "--extrinsics", T)
    assert code == 0, out
    base = json.loads((tmp_path / "b.json").read_text())
    g0, b0 = doc["predictions"][0]["grasps"][0]["pose"], base["predictions"][0]["grasps"][0]["pose"]
    assert b0["frame"] == "base" and b0["position"] == pytest.approx(
        [g0["position"][0] + 0.5, *g0["position"][1:]]
    )
    # images alone have no depth: a clear error naming the sample
    code, out = run_cli(
        *args[:2], data / "pcd0000r.png", "--out", tmp_path / "c.json", "--intrinsics", K
    )
    assert code == 1 and "sample 'pcd0000r.png' has no depth file" in out, out


@pytest.mark.slow
def test_init_starts_a_new_run_from_a_checkpoint(smoke_run, sample_data, tmp_path):
    run = tmp_path / "warm"
    args = ("train", sample_data / "cornell", "--preset", "smoke", "--threads", "1")
    code, out = run_cli(
        *args, "--out", run, "--init", smoke_run / "best.pt", "--epochs", "1", "--lr", "1e-12",
        "--no-augment",
    )  # fmt: skip
    assert code == 0, out
    log = json.loads((run / "log.json").read_text())
    assert log["epochs"] == 1 and log["config"]["init"] == str(smoke_run / "best.pt")
    # with a vanishing learning rate every parameter (heads too) is still the checkpoint's;
    # BatchNorm running statistics are buffers, not parameters, and move regardless
    src = torch.load(smoke_run / "best.pt", weights_only=True)["state_dict"]
    new = torch.load(run / "best.pt", weights_only=True)["state_dict"]
    params = [k for k in src if not k.endswith(("running_mean", "running_var", "batches_tracked"))]
    assert any(k.startswith("heads.") for k in params)
    assert max(float((new[k] - src[k]).abs().max()) for k in params) < 1e-9
    # a from-scratch run with the same seed does not start there
    code, out = run_cli(*args, "--out", tmp_path / "cold", "--epochs", "1", "--lr", "1e-12")
    cold = torch.load(tmp_path / "cold" / "best.pt", weights_only=True)["state_dict"]
    assert max(float((cold[k] - src[k]).abs().max()) for k in params) > 1e-3

    # another architecture: a clear error listing what differs, nothing trained
    code, out = run_cli(
        *args, "--out", tmp_path / "x", "--init", smoke_run / "best.pt", "--angle-encoding", "theta"
    )
    assert code == 1 and "best.pt: cannot start from this checkpoint, another architecture" in out
    assert "angle_encoding sincos (this run: theta)" in out and not (tmp_path / "x").exists()
    # not a run checkpoint; and --init with --resume
    bare = tmp_path / "bare.pt"
    torch.save({"conv1.weight": torch.zeros(64, 3, 7, 7)}, bare)
    code, out = run_cli(*args, "--out", tmp_path / "y", "--init", bare)
    assert code == 1 and "not a graspdata G-RCenterNet checkpoint" in out
    code, out = run_cli(*args, "--out", run, "--init", smoke_run / "best.pt", "--resume")
    assert code == 2 and "init is for new runs" in out
