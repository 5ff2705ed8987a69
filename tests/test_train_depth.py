"""Depth as network input: normalisation, nearest-neighbour letterbox and augmentation, RGB
weights in an RGB-D first convolution, and train → predict with --channels on real Jacquard
scenes and on sample data."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import run_cli, with_depth  # noqa: E402

from graspdata.schema import GraspSet  # noqa: E402
from graspdata.train.backbones import build_backbone, load_backbone_weights  # noqa: E402
from graspdata.train.data import (  # noqa: E402
    GraspAugment,
    GraspTorchDataset,
    Letterbox,
    read_depth,
)
from graspdata.train.targets import TargetConfig  # noqa: E402


def test_depth_is_hole_filled_and_mean_centred(tmp_path):
    # a plane at 0.7 m with a hole (0) and a NaN: inpainting fills them with 0.7, so after
    # subtracting the mean the whole map is 0
    d = np.full((40, 50), 0.7, np.float32)
    d[10:14, 20:25] = 0.0
    d[30, 3] = np.nan
    cv2.imwrite(str(tmp_path / "a.tiff"), d)
    np.testing.assert_allclose(read_depth(tmp_path / "a.tiff"), 0.0, atol=1e-6)
    # two halves 0.5 / 0.9 m: mean 0.7, so −0.2 / +0.2; a 3 m step is clipped to +1
    d = np.full((40, 50), 0.5, np.float32)
    d[:, 25:] = 0.9
    cv2.imwrite(str(tmp_path / "b.tiff"), d)
    out = read_depth(tmp_path / "b.tiff")
    np.testing.assert_allclose(out[:, :25], -0.2, atol=1e-6)
    np.testing.assert_allclose(out[:, 25:], 0.2, atol=1e-6)
    d[:, 25:] = 4.0
    cv2.imwrite(str(tmp_path / "c.tiff"), d)
    assert read_depth(tmp_path / "c.tiff")[0, -1] == 1.0


def test_depth_letterbox_is_nearest_neighbour_padded_with_the_mean():
    d = np.zeros((30, 60), np.float32)
    d[:, 30:] = 0.25
    d[:, :30] = -0.25
    lb = Letterbox.fit(60, 30, 32)  # 60×30 → 32×16, padded 8 rows top and bottom
    out = lb.plane(d)
    assert set(np.unique(out)) == {-0.25, 0.0, 0.25}  # no blended values
    assert (out[:8] == 0).all() and (out[24:] == 0).all()
    assert (out[8:24, :16] == -0.25).all() and (out[8:24, 16:] == 0.25).all()


def test_augmented_depth_follows_the_image_and_is_never_blurred():
    # a bright square in the image where the depth is raised: after the default pipeline
    # (rotation, shift, scale, blur/sharpen on the image only) the raised depth stays under
    # the bright square and takes only the original values (or 0 where filled)
    size = 64
    img = np.zeros((size, size, 3), np.uint8)
    img[10:30, 34:56] = 255
    depth = np.full((size, size), -0.1, np.float32)
    depth[10:30, 34:56] = 0.3
    aug = GraspAugment()
    g = GraspSet.from_params([44.0], [20.0], [10.0], [5.0], [0.3])
    for seed in range(5):
        im2, _, d2 = aug(img, g, seed, depth)
        assert set(np.unique(d2)) <= {np.float32(-0.1), 0.0, np.float32(0.3)}
        bright, raised = im2[..., 0] > 127, d2 > 0.2
        inter, union = (bright & raised).sum(), (bright | raised).sum()
        assert inter / union > 0.85, (seed, inter, union)


def test_rgb_weights_load_into_depth_and_rgbd_first_convolutions(tmp_path):
    sd = build_backbone("resnet18").state_dict()
    sd["conv1.weight"] = torch.randn(64, 3, 7, 7)
    f = tmp_path / "r18.pth"
    torch.save(sd, f)
    rgbd = build_backbone("resnet18", 4)
    load_backbone_weights(rgbd, f)
    w = rgbd.conv1.weight.detach()
    assert w.shape == (64, 4, 7, 7)
    torch.testing.assert_close(w[:, :3], sd["conv1.weight"])
    torch.testing.assert_close(w[:, 3], sd["conv1.weight"].mean(dim=1))
    depth = build_backbone("resnet18", 1)
    load_backbone_weights(depth, f)
    torch.testing.assert_close(depth.conv1.weight.detach()[:, 0], sd["conv1.weight"].mean(dim=1))
    torch.testing.assert_close(depth.layer1[0].conv1.weight.detach(), sd["layer1.0.conv1.weight"])
    mb = build_backbone("mobilenet_v2", 4)
    msd = build_backbone("mobilenet_v2").state_dict()
    torch.save(msd, tmp_path / "mb.pth")
    load_backbone_weights(mb, tmp_path / "mb.pth")
    assert mb.features[0][0].weight.shape == (32, 4, 3, 3)


def test_dataset_items_stack_rgb_then_depth(sample_data, tmp_path):
    data = with_depth(sample_data, tmp_path / "d", z=0.7)
    from graspdata import converters

    s = converters.read(data).samples[:2]
    ds = GraspTorchDataset(s, 64, TargetConfig(4, 16), channels="rgbd")
    x = ds[0]["image"]
    assert x.shape == (4, 64, 64)
    torch.testing.assert_close(x[3], torch.zeros(64, 64))  # a plane minus its mean
    rgb = GraspTorchDataset(s, 64, TargetConfig(4, 16))[0]["image"]
    torch.testing.assert_close(x[:3], rgb)
    assert GraspTorchDataset(s, 64, TargetConfig(4, 16), channels="depth")[0]["image"].shape == (
        1,
        64,
        64,
    )


@pytest.fixture
def jacquard_three(corpus, tmp_path) -> Path:
    """Three real Jacquard scenes (RGB, perfect depth, grasps) of one object."""
    src = sorted((corpus / "jacquard" / "Samples").iterdir())[0]
    dst = tmp_path / "jq" / src.name
    dst.mkdir(parents=True)
    for f in src.iterdir():
        if f.name.split("_", 1)[0] in ("0", "1", "2") and not f.name.endswith("_mask.png"):
            shutil.copy(f, dst)
    return tmp_path / "jq"


@pytest.mark.parametrize("channels", ["rgbd", "depth"])
@pytest.mark.slow
def test_train_and_predict_with_depth_on_real_jacquard(jacquard_three, tmp_path, channels):
    run = tmp_path / "run"
    code, out = run_cli(
        "train", jacquard_three, "--out", run, "--preset", "smoke", "--channels", channels,
        "--input-size", "64", "--epochs", "1", "--batch", "2", "--threads", "1", "--split", "none",
    )  # fmt: skip
    assert code == 0, out
    ck = torch.load(run / "best.pt", weights_only=True)
    assert ck["model_config"]["channels"] == channels
    n_in = {"rgbd": 4, "depth": 1}[channels]
    assert ck["state_dict"]["backbone.conv1.weight"].shape == (64, n_in, 7, 7)
    code, out = run_cli("predict", run / "best.pt", jacquard_three, "--out", tmp_path / "p.json")
    assert code == 0, out
    doc = json.loads((tmp_path / "p.json").read_text())
    assert len(doc["predictions"]) == 3
    # the same checkpoint on an image alone: it needs depth, and says so in one line
    img = next(jacquard_three.rglob("0_*_RGB.png"))
    code, out = run_cli("predict", run / "best.pt", img, "--out", tmp_path / "q.json")
    assert code == 1 and f"this checkpoint's {channels} input needs depth images" in out, out
    assert len(out.strip().splitlines()) == 1


def test_sample_without_depth_is_a_one_line_error(sample_data, tmp_path):
    data = with_depth(sample_data, tmp_path / "d")
    (data / "pcd0005d.tiff").unlink()
    code, out = run_cli(
        "train", data, "--out", tmp_path / "run", "--preset", "smoke", "--channels", "rgbd",
        "--threads", "1",
    )  # fmt: skip
    assert code == 1, out
    last = out.strip().splitlines()[-1]
    assert (
        last.startswith("error: ") and "pcd0005cpos.txt: sample 'pcd0005' has no depth file" in last
    )


@pytest.mark.slow
def test_dataloader_workers_give_the_same_run(sample_data, tmp_path):
    # 2 worker processes load, augment and batch exactly what the main process would: the
    # per-sample augmentation seed depends on (seed, epoch, index) only, so the weights agree
    data = with_depth(sample_data, tmp_path / "d")
    for f in data.iterdir():
        if int(f.name[3:7]) >= 4:  # keep pcd0000-0003: 2 steps of 2
            f.unlink()
    states = []
    for workers in ("0", "2"):
        run = tmp_path / f"run{workers}"
        code, out = run_cli(
            "train", data, "--out", run, "--preset", "smoke", "--channels", "rgbd",
            "--input-size", "64", "--epochs", "1", "--batch", "2", "--split", "none",
            "--threads", "1", "--workers", workers,
        )  # fmt: skip
        assert code == 0, out
        states.append(torch.load(run / "last.pt", weights_only=True)["state_dict"])
    a, b = states
    assert max(float((a[k].double() - b[k].double()).abs().max()) for k in a) < 1e-5
