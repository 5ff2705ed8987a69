"""The trainer reports what its weights do: BatchNorm statistics re-estimated before every
validation and checkpoint, the accuracy it logs equal to `predict` + `score` of the checkpoint,
and real Cornell images learned (the overfit acceptance test); the schedule, the last batch,
step-based validation and the quarter-turn curriculum."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import gs, run_cli  # noqa: E402

from graspdata.train.data import GraspAugment  # noqa: E402
from graspdata.train.loop import _Run, lr_at, train  # noqa: E402
from graspdata.train.precise_bn import recompute_bn_stats  # noqa: E402
from graspdata.train.presets import preset  # noqa: E402


def test_precise_bn_is_the_plain_average_of_the_batches_statistics():
    """Each layer's running mean / variance become the mean over the batches of each batch's
    own mean / unbiased variance (computed here with numpy), whatever they were before; the
    weights, the layer's momentum and the model's mode are left as they were."""
    bn = torch.nn.BatchNorm2d(3, momentum=0.1)
    model = torch.nn.Sequential(bn).eval()
    bn.running_mean.fill_(7.0)
    bn.running_var.fill_(0.01)
    weight = bn.weight.detach().clone()
    g = torch.Generator().manual_seed(0)
    batches = [torch.randn(4, 3, 5, 6, generator=g) * (i + 1) + i for i in range(3)]
    assert recompute_bn_stats(model, batches) == 3
    per = [b.numpy().transpose(1, 0, 2, 3).reshape(3, -1) for b in batches]
    mean = np.mean([p.mean(axis=1) for p in per], axis=0)
    var = np.mean([p.var(axis=1, ddof=1) for p in per], axis=0)
    np.testing.assert_allclose(bn.running_mean.numpy(), mean, rtol=1e-5)
    np.testing.assert_allclose(bn.running_var.numpy(), var, rtol=1e-5)
    assert bn.momentum == 0.1 and not model.training and torch.equal(bn.weight, weight)
    # no batch at all leaves the statistics alone
    before = bn.running_mean.clone()
    assert recompute_bn_stats(model, []) == 0 and torch.equal(bn.running_mean, before)


def test_learning_rate_warms_up_then_follows_the_budget():
    cfg = preset("cornell", lr=1e-3, warmup_steps=10)
    assert cfg.schedule == "cosine"
    assert lr_at(cfg, 0, 0.0) == pytest.approx(1e-4)  # (0 + 1) / 10 of the rate
    assert lr_at(cfg, 9, 0.0) == pytest.approx(1e-3)
    assert lr_at(cfg, 50, 0.5) == pytest.approx(1e-3 * (0.01 + 0.99 * 0.5))
    assert lr_at(cfg, 50, 1.0) == pytest.approx(1e-5)  # 1 % at the end of the budget
    assert lr_at(cfg, 50, 3.0) == pytest.approx(1e-5)  # a budget overrun stays there
    flat = preset("synthetic", lr=2e-3)
    assert lr_at(flat, 0, 0.0) == lr_at(flat, 500, 0.9) == 2e-3


def test_the_curriculum_switches_at_its_fraction_of_the_budget():
    """Quarter turns until ``curriculum`` of the budget, the default pipeline after it."""
    for progress, quarter in ((0.0, True), (0.59, True), (0.6, False), (1.2, False)):
        run = SimpleNamespace(
            cfg=preset("cornell", curriculum=0.6),
            progress_of=lambda p=progress: p,
            train_ds=SimpleNamespace(augment=None),
            quarter_turns=False,
        )
        _Run.set_augment(run)  # type: ignore[arg-type]
        assert run.quarter_turns is quarter
        assert (run.train_ds.augment is not None) is quarter  # only a switch sets a new one


def test_quarter_turns_keep_every_angle_among_the_squares_symmetries():
    """Under quarter turns and flips an angle θ becomes ±θ + kπ/2 (mod π), exactly."""
    img = np.zeros((96, 96, 3), np.uint8)
    g = gs((40, 50, 30, 10, 0.3), (60, 40, 20, 8, 1.1))
    aug = GraspAugment(quarter_turns=True)
    seen = set()
    for seed in range(24):
        _, out, _ = aug(img, g, seed)
        assert len(out) == 2
        for t0, t1 in zip(g.theta, out.theta, strict=True):
            cands = [(s * t0 + k * math.pi / 2) % math.pi for s in (1, -1) for k in range(4)]
            err = min(min(abs(t1 - c), math.pi - abs(t1 - c)) for c in cands)
            assert err < 1e-3, (seed, t0, t1)
        seen.add(round(float(out.theta[0]) % math.pi, 3))
    # the 8 symmetries give 4 angles mod π (θ, θ + π/2, −θ, −θ + π/2), all of them drawn
    assert len(seen) == 4


def _cornell_subset(corpus: Path, dst: Path, names: list[str]) -> Path:
    dst.mkdir()
    for n in names:
        for suffix in ("cpos.txt", "cneg.txt", "r.png"):
            shutil.copy(corpus / "cornell-release" / "01" / f"{n}{suffix}", dst)
    return dst


def test_step_validation_on_an_epochs_last_step_and_the_last_batch(sample_data, tmp_path):
    """9 training images, batch 4: 2 steps an epoch (the batch of 1 is dropped); a validation
    every 2 steps falls on each epoch's last step and is kept (it was skipped)."""
    from graspdata import converters

    ds = converters.read(sample_data / "cornell")
    cfg = preset(
        "smoke", epochs=3, val_every=100, val_every_steps=2, augment=False, threads=1, pictures=0
    )
    rows: list[dict] = []
    s = train(ds.samples[:9], ds.samples[9:], cfg, tmp_path / "run", on_eval=rows.append, log=print)
    assert s["steps"] == 6
    assert [(r["step"], "val_acc" in r) for r in rows] == [(2, True), (4, True), (6, True)]


@pytest.mark.slow
def test_overfit_real_cornell_and_logged_equals_predict_plus_score(corpus, tmp_path):
    """The acceptance test of the pipeline on real data: 8 real Cornell release images, no
    augmentation, 256 px. The trainer's own validation reaches ≥ 95 %, and the accuracy and
    top-1 IoU it logs for best.pt and last.pt are exactly what `graspdata predict` +
    `graspdata score` give for those checkpoints."""
    names = [f"pcd01{i}" for i in range(50, 58)]
    data = _cornell_subset(corpus, tmp_path / "eight", names)
    run = tmp_path / "run"
    code, out = run_cli(
        "train", data, "--val", data, "--out", run, "--preset", "synthetic",
        "--input-size", "256", "--batch", "8", "--epochs", "75", "--val-every", "25",
        "--no-augment", "--threads", "2", "--pictures", "0", "-q",
    )  # fmt: skip
    assert code == 0, out
    log = json.loads((run / "log.json").read_text())
    rows = [r for r in log["history"] if "val_acc" in r]
    assert [r["step"] for r in rows] == [25, 50, 75]
    assert rows[-1]["val_acc"] >= 0.95, rows
    best = next(r for r in rows if r["epoch"] == log["best_epoch"])
    assert best["val_acc"] == log["best_acc"] >= 0.95
    for ckpt, row in (("best.pt", best), ("last.pt", rows[-1])):
        preds = tmp_path / f"{ckpt}.json"
        code, out = run_cli(
            "predict", run / ckpt, data, "--out", preds, "--top-k", "1", "--threads", "2"
        )
        assert code == 0, out
        code, out = run_cli("score", preds, "--gt", data, "--json")
        assert code == 0, out
        rep = json.loads(out[out.index("{") :])
        assert rep["images"] == 8
        assert rep["accuracy"] == row["val_acc"], (ckpt, rep["accuracy"], row)
        # the same grasps; batches of another size change the network's last float bits
        assert rep["mean_top1_iou"] == pytest.approx(row["val_iou"], abs=1e-6)
        assert rep["mean_top1_angle_error_deg"] == pytest.approx(row["val_angle_err"], abs=1e-4)


@pytest.mark.slow
def test_budget_options_reach_the_run(sample_data, tmp_path):
    """--time-clock, --warmup-steps, --curriculum and --bn-batches land in config.json, and a
    cosine schedule under a time limit decays within it."""
    run = tmp_path / "run"
    code, out = run_cli(
        "train", sample_data / "cornell", "--out", run, "--preset", "smoke", "--epochs", "1000",
        "--time-limit", "0.15", "--time-clock", "cpu", "--schedule", "cosine",
        "--warmup-steps", "2", "--curriculum", "0.5", "--bn-batches", "2", "--val-every", "2",
        "--threads", "1", "--pictures", "0", "-q",
    )  # fmt: skip
    assert code == 0, out
    cfg = json.loads((run / "config.json").read_text())
    assert (cfg["time_clock"], cfg["warmup_steps"], cfg["curriculum"], cfg["bn_batches"]) == (
        "cpu",
        2,
        0.5,
        2,
    )
    lrs = [r["lr"] for r in json.loads((run / "log.json").read_text())["history"]]
    assert len(lrs) >= 3 and lrs[-1] < 0.5 * max(lrs), lrs


def test_a_crop_letterboxes_the_centred_region_and_maps_back_exactly():
    """A 320×320 centred crop of 640×480 at 256 px: origin (160, 80), scale 0.8, no padding;
    the crop's pixel edge maps to the canvas edge, its pixels are the image's, and grasps map
    back exactly."""
    from graspdata.train.data import Letterbox

    lb = Letterbox.fit(640, 480, 256, crop=(320, 320))
    assert (lb.origin, lb.region, lb.scale, lb.pad, lb.new) == (
        (160, 80),
        (320, 320),
        (0.8, 0.8),
        (0, 0),
        (256, 256),
    )
    np.testing.assert_allclose(lb.points(np.array([[159.5, 79.5], [479.5, 399.5]])), [
        [-0.5, -0.5], [255.5, 255.5]
    ])  # fmt: skip
    img = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    same = Letterbox.fit(640, 480, 256, crop=(256, 256))  # scale 1: the very pixels
    np.testing.assert_array_equal(same.image(img), img[112:368, 192:448])
    g = gs((300, 250, 40, 12, 0.7), (350, 200, 30, 9, 2.0))
    back = lb.inverse(np.c_[lb.forward(g).params, np.ones(2)])
    np.testing.assert_allclose(back.corners, g.corners, atol=1e-9)
    # a crop larger than the image is the whole image
    assert Letterbox.fit(640, 480, 256, crop=(1000, 1000)) == Letterbox.fit(640, 480, 256)


@pytest.mark.slow
def test_a_crop_reaches_the_checkpoint_and_predict(sample_data, tmp_path):
    """`train --crop` records the crop in the checkpoint and predict letterboxes the same
    region: its top grasps lie inside the crop; the ONNX metadata names it too."""
    run = tmp_path / "run"
    code, out = run_cli(
        "train", sample_data / "cornell", "--out", run, "--preset", "smoke", "--epochs", "1",
        "--crop", "160x120", "--threads", "1", "--pictures", "0", "-q",
    )  # fmt: skip
    assert code == 0, out
    ck = torch.load(run / "best.pt", weights_only=True)
    assert ck["crop"] == [160, 120]
    preds = tmp_path / "p.json"
    code, out = run_cli("predict", run / "best.pt", sample_data / "cornell", "--out", preds,
                        "--top-k", "20", "--threads", "1")  # fmt: skip
    assert code == 0, out
    xy = [
        (g["x"], g["y"]) for e in json.loads(preds.read_text())["predictions"] for g in e["grasps"]
    ]
    # sample_data images are 320×240: the crop spans x 80..240, y 60..180 (peaks at cell
    # centres, so within a cell of its edges)
    assert xy and all(76 <= x <= 244 and 56 <= y <= 184 for x, y in xy), xy[:5]
    code, out = run_cli("train", sample_data / "cornell", "--out", tmp_path / "r2", "--crop", "0x5")
    assert code == 2 and "--crop" in out
