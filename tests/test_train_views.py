"""`graspdata train --tensorboard`, and train without the plots or tensorboard extras
(curves.png and the validation pictures are checked on the smoke run in test_train_cli)."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import run_cli  # noqa: E402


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
