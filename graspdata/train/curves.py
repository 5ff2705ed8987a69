"""``curves.png``: a run's loss (and its four parts) and validation accuracies (rectangle
metric, and the strict one) against the epoch, drawn from the run log's rows with matplotlib
(the ``plots`` extra; imported on first use). A bare ``Figure`` renders with Agg and leaves
pyplot's global state alone."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

from ..outputs import atomic_write_bytes

LOSSES = (
    ("loss", "total"),
    ("hm", "heatmap"),
    ("off", "offset"),
    ("size", "size"),
    ("angle", "angle"),
)
ACCURACIES = (("val_acc", "accuracy"), ("val_acc_strict", "strict (IoU > 0.5, 15°)"))


def draw_curves(history: Sequence[dict], path: Path) -> None:
    """Write ``path`` (PNG, atomically) from ``history`` (log rows: ``epoch``, the loss parts
    and, on validation rows, the accuracies). ModuleNotFoundError without matplotlib."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), dpi=100, layout="constrained")
    ax_loss, ax_acc = fig.subplots(1, 2)
    epochs = [r["epoch"] for r in history]
    for key, label in LOSSES:
        ax_loss.plot(epochs, [r[key] for r in history], label=label, lw=2 if key == "loss" else 1)
    ax_loss.set(xlabel="epoch", ylabel="training loss (mean over the steps)", yscale="log")
    ax_loss.legend(fontsize="small")
    val = [r for r in history if r.get("val_acc") is not None]
    for key, label in ACCURACIES:
        ax_acc.plot([r["epoch"] for r in val], [100 * r[key] for r in val], "o-", label=label)
    ax_acc.set(xlabel="epoch", ylabel="validation accuracy (%)", ylim=(0, 100))
    ax_acc.legend(fontsize="small", loc="lower right")
    for ax in (ax_loss, ax_acc):
        ax.grid(alpha=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(Path(path), buf.getvalue())
