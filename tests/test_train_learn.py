"""Learning: overfit a handful of synthetic scenes on CPU, then predict their grasps and score
them with the rectangle metric (independently of the loop's own validation)."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from graspdata import metrics  # noqa: E402
from graspdata.synth import synth_dataset  # noqa: E402
from graspdata.train.checkpoint import load_checkpoint, model_from_checkpoint  # noqa: E402
from graspdata.train.loop import train  # noqa: E402
from graspdata.train.predict import image_batches, predict_batches  # noqa: E402
from graspdata.train.presets import preset  # noqa: E402


@pytest.mark.slow
def test_overfit_four_synthetic_scenes(tmp_path):
    torch.set_num_threads(1)
    ds = synth_dataset(tmp_path / "data", 4, seed=3, size=(128, 128))
    # 4 scenes × 5 per epoch, batch 4: 5 steps an epoch, 25 steps in all
    cfg = preset(
        "smoke",
        backbone="resnet18",
        attention="none",
        decoder="conv",
        angle_encoding="sincos",
        input_size=128,
        batch_size=4,
        epochs=5,
        lr=2e-3,
        augment=False,
        val_every=5,
        log_every=0,
        threads=1,
    )
    rows = []
    summary = train(
        ds.samples * 5, ds.samples, cfg, tmp_path / "run", on_eval=rows.append, log=lambda m: None
    )
    assert summary["steps"] == 25
    # the loss fell far below its start and never froze at −ln 1e-4 ≈ 9.21 (saturated heatmap)
    assert rows[-1]["hm"] < 1.0 and rows[-1]["loss"] < 0.5 * rows[0]["loss"]

    ck = load_checkpoint(tmp_path / "run" / "best.pt")
    model = model_from_checkpoint(ck, "best.pt")
    items = [(s.id, s.image, s.depth) for s in ds.samples]
    preds = predict_batches(model, image_batches(items, 128, 4), k=5)
    rep = metrics.score({s.id: s.grasps for s in ds.samples}, preds)
    assert rep.images == 4 and rep.accuracy == 1.0, rep.correct
    assert summary["best_acc"] == 1.0  # the loop's validation agrees
