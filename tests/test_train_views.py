"""What `graspdata train` shows besides its log: curves.png and validation pictures at each
validation, TensorBoard scalars with --tensorboard, and what happens without the extras."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import run_cli  # noqa: E402
from test_train_cli import smoke_run  # noqa: E402, F401  (the module's one smoke training)

from graspdata import converters  # noqa: E402
from graspdata.imageio import read_image  # noqa: E402
from graspdata.viz import GROUND_TRUTH, PREDICTION  # noqa: E402


@pytest.mark.slow
def test_curves_and_validation_pictures(smoke_run, sample_data):  # noqa: F811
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
    source = {s.id: s.image for s in converters.read(sample_data / "cornell")}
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
def test_tensorboard_scalars_and_no_matplotlib(sample_data, tmp_path, monkeypatch):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # as if the plots extra were missing
    run = tmp_path / "run"
    args = ("train", sample_data / "cornell", "--out", run, "--preset", "smoke")
    code, out = run_cli(*args, "--threads", "1", "--tensorboard", "--pictures", "1")
    assert code == 0, out
    assert out.count("warning: no curves.png (matplotlib is not installed") == 1  # 2 validations
    assert not (run / "curves.png").exists()
    hist = json.loads((run / "log.json").read_text())["history"]
    assert all(len(list(f.iterdir())) == 1 for f in (run / "val_images").iterdir())
    (events,) = (run / "tensorboard").iterdir()
    acc = EventAccumulator(str(events.parent))
    acc.Reload()
    for tag, key in (("loss/total", "loss"), ("loss/angle", "angle"), ("val/accuracy", "val_acc")):
        got = [(e.step, e.value) for e in acc.Scalars(tag)]
        want = [(r["step"], r[key]) for r in hist]
        assert [s for s, _ in got] == [s for s, _ in want]
        np.testing.assert_allclose([v for _, v in got], [v for _, v in want], rtol=1e-6)


def test_tensorboard_missing_is_one_line(sample_data, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "tensorboard", None)
    code, out = run_cli(
        "train",
        sample_data / "cornell",
        "--out",
        tmp_path / "r",
        "--preset",
        "smoke",
        "--tensorboard",
    )
    assert code == 2
    assert out.strip().splitlines()[-1] == (
        "error: this command needs tensorboard, which is not installed: pip install "
        "'graspdata[tensorboard]' (from a checkout: pip install -e '.[tensorboard]')"
    )
