"""What a run shows besides its log (rank 0, at each validation): ``curves.png``
(:mod:`.curves`), a few validation images with their predictions drawn
(``val_images/step<N>/<id>.png``, through :mod:`graspdata.viz`) and, when asked, the log's
scalars for TensorBoard (``tensorboard/``, with ``torch.utils.tensorboard``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch

from ..imageio import write_image
from ..outputs import safe_join
from .curves import draw_curves
from .data import GraspTorchDataset

CURVES = "curves.png"
VAL_IMAGES = "val_images"
TENSORBOARD = "tensorboard"
#: Log row keys written as TensorBoard scalars, under these tags.
SCALARS = {
    "loss": "loss/total",
    "hm": "loss/heatmap",
    "off": "loss/offset",
    "size": "loss/size",
    "angle": "loss/angle",
    "val_acc": "val/accuracy",
    "val_acc_strict": "val/accuracy_strict",
    "lr": "lr",
}


class RunViews:
    """Draws a run's views after each log row; ``pictures``: validation images drawn at
    each validation (the first ones of the set); ``tensorboard``: write the scalars too
    (ModuleNotFoundError now when tensorboard is missing). Without matplotlib, ``say`` warns
    once and there is no curves.png."""

    def __init__(
        self, out: Path, pictures: int, tensorboard: bool, say: Callable[[str], None]
    ) -> None:
        self.out, self.pictures, self.say = Path(out), pictures, say
        self.plots = True
        self.tb = None
        if tensorboard:
            import tensorboard as _  # noqa: F401  (ModuleNotFoundError names the package)
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(self.out / TENSORBOARD))

    def row(
        self,
        row: dict,
        history: list[dict],
        model: torch.nn.Module,
        val_ds: GraspTorchDataset | None,
        device: str,
    ) -> None:
        if self.tb is not None:
            for key, tag in SCALARS.items():
                if row.get(key) is not None:
                    self.tb.add_scalar(tag, float(row[key]), int(row["step"]))
            self.tb.flush()
        if row.get("val_acc") is None:
            return
        if self.plots:
            try:
                draw_curves(history, self.out / CURVES)
            except ModuleNotFoundError as e:
                self.plots = False
                self.say(
                    f"warning: no {CURVES} ({e.name} is not installed: pip install "
                    "'graspdata[plots]')"
                )
        if self.pictures and val_ds is not None:
            draw_predictions(model, val_ds, self.pictures, device, self.out, int(row["step"]))

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def draw_predictions(
    model: torch.nn.Module, ds: GraspTorchDataset, n: int, device: str, out: Path, step: int
) -> None:
    """The first ``n`` images of ``ds`` with their ground truth (blue) and top prediction
    (red), written as ``out/val_images/step<step>/<id>.png``."""
    from ..viz import draw_sample
    from .evaluate import letterboxed_batches
    from .predict import predict_batches

    idx = list(range(min(n, len(ds))))
    was_training = model.training
    preds = predict_batches(model, letterboxed_batches(ds, idx, len(idx)), k=1, device=device)  # type: ignore[arg-type]
    model.train(was_training)
    folder = out / VAL_IMAGES / f"step{step:07d}"
    for i in idx:
        s = ds.samples[i]
        img, _ = draw_sample(s, preds[s.id], top=1)
        write_image(safe_join(folder, f"{s.id}.png"), img)
