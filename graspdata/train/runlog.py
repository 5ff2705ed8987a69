"""The run log: ``log.csv`` and ``log.json`` (one row per epoch and per mid-epoch evaluation)
and the line printed for each."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from ..outputs import atomic_write_text
from .presets import TrainConfig

LOG_FIELDS = [
    "epoch",
    "step",
    "time_s",
    "lr",
    "loss",
    "hm",
    "off",
    "size",
    "angle",
    "val_acc",
    "val_acc_strict",
    "val_iou",
    "val_angle_err",
    "val_images",
    "val_s",
    "best_acc",
    "cpu_s",
]


def write_logs(out: Path, history: list[dict], cfg: TrainConfig, summary: dict) -> None:
    """``out/log.csv`` (the LOG_FIELDS of every row, floats to 6 significant digits) and
    ``out/log.json`` (the configuration, the summary and every row)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, LOG_FIELDS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for row in history:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write_text(out / "log.csv", buf.getvalue())
    atomic_write_text(
        out / "log.json",
        json.dumps({"config": cfg.to_dict(), **summary, "history": history}, indent=2) + "\n",
    )


def row_line(row: dict, epochs: int) -> str:
    """One log row as the line printed for it."""
    msg = (
        f"epoch {row['epoch']}/{epochs} step {row['step']} {row['time_s']:.0f}s "
        f"loss {row['loss']:.4f} (hm {row['hm']:.3f} off {row['off']:.3f} "
        f"size {row['size']:.3f} angle {row['angle']:.3f})"
    )
    if "val_acc" in row:
        msg += (
            f" val acc {100 * row['val_acc']:.1f}% strict {100 * row['val_acc_strict']:.1f}%"
            f" iou {_num(row['val_iou'], '.2f')} angle err {_num(row['val_angle_err'], '.1f')}°"
            f" best {100 * row['best_acc']:.1f}%"
        )
    return msg


def _num(v: float | None, spec: str) -> str:
    return "n/a" if v is None else format(v, spec)
