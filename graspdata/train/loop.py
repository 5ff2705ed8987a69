"""The training loop: data, model, Adam, validation by the rectangle metric, checkpoints,
logs, AMP and channels-last on CUDA, DistributedDataParallel under torchrun.

Files in the run folder (written by rank 0 only, each atomically): ``config.json`` (the
resolved configuration), ``log.csv`` and ``log.json`` (one row per epoch and per mid-epoch
evaluation), ``last.pt`` (weights, optimizer, run state; written at every validation, at the
end, and every epoch when there is no validation set) and ``best.pt`` (the weights of the best
validation accuracy so far, without optimizer state; the last epoch's without validation).
``--resume`` continues from last.pt's epoch. The batch size is global: each of W processes
takes batch / W."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from .. import scoring
from ..dataset import Sample
from ..errors import DataError, UsageError
from ..outputs import atomic_write_text
from . import dist
from .backbones import load_backbone_weights
from .data import GraspAugment, GraspTorchDataset, to_tensor
from .loss import total_loss
from .model import STRIDE, GRCenterNet, ModelConfig, load_model_state
from .predict import (
    CKPT_FORMAT,
    init_from_checkpoint,
    load_checkpoint,
    predict_batches,
    save_checkpoint,
)
from .presets import TrainConfig
from .targets import TargetConfig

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
    "val_images",
    "val_s",
    "best_acc",
]
STRICT = {"iou_threshold": 0.5, "angle_threshold": math.radians(15)}


def stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def check_samples(samples: Sequence[Sample], what: str, keep_empty: bool) -> list[Sample]:
    """The samples, less those without a positive grasp unless ``keep_empty`` (training keeps
    them: all-background heatmaps); DataError when no sample has a positive grasp."""
    if not samples:
        raise DataError(f"the {what} set has no samples")
    keep = [s for s in samples if len(s.grasps) and s.grasps.label.any()]
    if keep and keep_empty:
        return list(samples)
    if not keep:
        root = samples[0].annotation or samples[0].image
        raise DataError(
            f"the {what} set has no positive grasps in its {len(samples)} samples", root
        )
    return keep


@dataclass
class RunState:
    epoch: int = 0  # epochs completed
    step: int = 0
    best_acc: float = -1.0
    best_epoch: int = 0
    elapsed: float = 0.0
    history: list | None = None


def _lr_at(cfg: TrainConfig, epoch: int) -> float:
    if cfg.schedule == "cosine":
        return cfg.lr * (0.01 + 0.99 * 0.5 * (1 + math.cos(math.pi * epoch / cfg.epochs)))
    return cfg.lr


def weights_digest(model: torch.nn.Module) -> str:
    h = hashlib.sha1()
    for k, v in model.state_dict().items():
        h.update(k.encode())
        h.update(v.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def evaluate(
    model: GRCenterNet,
    ds: GraspTorchDataset,
    info: dist.DistInfo,
    cfg: TrainConfig,
    batch: int,
) -> dict:
    """Rectangle-metric accuracy (top-1, IoU > 0.25, ≤ 30°) and the strict one (IoU > 0.5,
    ≤ 15°) over the whole validation set; each rank scores its share, the counts are summed."""
    mine = list(range(info.rank, len(ds), info.world))

    def batches():
        for i in range(0, len(mine), batch):
            idx = mine[i : i + batch]
            items = [ds.letterbox(j) for j in idx]
            yield (
                [ds.samples[j].id for j in idx],
                torch.stack([to_tensor(im, d) for im, d, _ in items]),
                [lb for _, _, lb in items],
            )

    cuda = info.device.startswith("cuda")
    preds = predict_batches(
        model,
        batches(),
        k=1,
        device=info.device,
        channels_last=cfg.channels_last and cuda,
        amp=cfg.amp and cuda,
    )
    gt = {ds.samples[j].id: ds.samples[j].grasps for j in mine}
    rep = scoring.score(gt, preds, iou_mode=cfg.iou_mode)
    strict = scoring.score(gt, preds, iou_mode=cfg.iou_mode, **STRICT)
    ok, ok_strict, n = dist.all_sum([rep.n_correct, strict.n_correct, rep.images], info)
    return {"val_acc": ok / n, "val_acc_strict": ok_strict / n, "val_images": int(n)}


def _collate(items: list[dict]) -> dict:
    return {k: torch.stack([torch.as_tensor(it[k]) for it in items]) for k in items[0]}


def _write_logs(out: Path, history: list, cfg: TrainConfig, extra: dict) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, LOG_FIELDS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for row in history:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write_text(out / "log.csv", buf.getvalue())
    atomic_write_text(
        out / "log.json",
        json.dumps({"config": cfg.to_dict(), **extra, "history": history}, indent=2) + "\n",
    )


def prepare_out(out: Path, resume: bool, overwrite: bool) -> None:
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"output {out} exists and is not a folder")
    if resume:
        if not (out / "last.pt").is_file():
            raise UsageError(f"--resume: {out / 'last.pt'} not found")
        return
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise UsageError(
                f"run folder {out} is not empty (use --resume to continue it or --overwrite)"
            )
        for f in ("last.pt", "best.pt", "log.csv", "log.json", "config.json"):
            (out / f).unlink(missing_ok=True)


def train(
    train_samples: Sequence[Sample],
    val_samples: Sequence[Sample],
    cfg: TrainConfig,
    out: Path,
    resume: bool = False,
    on_eval: Callable[[dict], None] | None = None,
    log: Callable[[str], None] = stderr,
) -> dict:
    """Train; returns the summary written to log.json (best accuracy, epochs, time)."""
    out = Path(out)
    info = dist.setup()
    try:
        return _train(train_samples, val_samples, cfg, out, resume, on_eval, log, info)
    finally:
        dist.cleanup(info)


def _train(train_samples, val_samples, cfg, out, resume, on_eval, log, info) -> dict:
    say = log if info.main else (lambda msg: None)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    elif info.enabled and not info.device.startswith("cuda"):
        torch.set_num_threads(max(1, torch.get_num_threads() // info.world))
    if cfg.batch_size % info.world:
        raise UsageError(f"batch size {cfg.batch_size} is not a multiple of {info.world} processes")
    train_samples = check_samples(train_samples, "training", keep_empty=True)
    dropped_val = 0
    if val_samples:
        n_val = len(val_samples)
        val_samples = check_samples(val_samples, "validation", keep_empty=False)
        dropped_val = n_val - len(val_samples)
    cuda = info.device.startswith("cuda")
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)

    model = GRCenterNet(cfg.model)
    if cfg.backbone_weights:
        load_backbone_weights(model.backbone, Path(cfg.backbone_weights))
    if cfg.init and resume:
        raise UsageError("a resumed run continues from its own last.pt: init is for new runs")
    if cfg.init:
        init_from_checkpoint(model, Path(cfg.init))
    model.to(info.device)
    if cfg.channels_last and cuda:
        model = model.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    scaler = torch.amp.GradScaler("cuda", enabled=cfg.amp and cuda)
    state = RunState(history=[])
    if resume:
        ck = load_checkpoint(out / "last.pt")
        if (
            ModelConfig.from_dict(ck["model_config"]) != cfg.model
            or ck["input_size"] != cfg.input_size
        ):
            raise UsageError(
                f"--resume: {out / 'last.pt'} was trained as {ck['model_config']} at "
                f"{ck['input_size']} px; this command asks for {cfg.model.to_dict()} at "
                f"{cfg.input_size} px"
            )
        load_model_state(model, ck["state_dict"], str(out / "last.pt"))
        opt.load_state_dict(ck["optimizer"])
        if ck.get("scaler"):
            scaler.load_state_dict(ck["scaler"])
        r = ck["run"]
        state = RunState(
            r["epoch"], r["step"], r["best_acc"], r["best_epoch"], r["elapsed"], list(r["history"])
        )
        if state.epoch >= cfg.epochs:
            raise UsageError(f"--resume: the run already has {state.epoch} of {cfg.epochs} epochs")
        say(f"resuming {out} after epoch {state.epoch}")
    net = model
    if info.enabled:
        net = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[info.local_rank] if cuda else None
        )

    tcfg = TargetConfig(STRIDE, cfg.max_objects, angle_encoding=cfg.model.angle_encoding)
    aug = GraspAugment(cfg.augment_pipeline) if cfg.augment else None
    ch = cfg.model.channels
    train_ds = GraspTorchDataset(train_samples, cfg.input_size, tcfg, aug, cfg.seed, channels=ch)
    val_ds = (
        GraspTorchDataset(val_samples, cfg.input_size, tcfg, channels=ch) if val_samples else None
    )
    if cfg.cache:
        for name, d in (("training", train_ds), ("validation", val_ds)):
            if d is not None:
                d.preload(_progress(say, f"decoding {name} images"))
    else:
        train_ds.cache = False
    sampler = torch.utils.data.DistributedSampler(
        train_ds, num_replicas=info.world, rank=info.rank, shuffle=True, seed=cfg.seed
    )
    per_rank = cfg.batch_size // info.world
    loader = torch.utils.data.DataLoader(
        train_ds,
        batch_size=per_rank,
        sampler=sampler,
        num_workers=cfg.workers,
        collate_fn=_collate,
        pin_memory=cuda,
        persistent_workers=False,
    )
    if info.main:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "config.json", json.dumps(cfg.to_dict(), indent=2) + "\n")
    say(
        f"training {cfg.model.backbone} / {cfg.model.attention} / {cfg.model.decoder} / "
        f"{cfg.model.angle_encoding} / {ch} at {cfg.input_size} px on {len(train_ds)} images"
        + (f", validating on {len(val_ds)}" if val_ds else ", no validation")
        + (f" ({dropped_val} without positive grasps left out)" if dropped_val else "")
        + f"; {info.world} process(es) on {info.device}, {torch.get_num_threads()} threads"
    )

    t0 = time.perf_counter() - state.elapsed
    cpu0 = time.process_time()  # for time_clock 'cpu': this process's CPU seconds
    steps_per_epoch = len(loader)
    stop = False

    def record(row: dict | None) -> bool:
        """Update best / history with an evaluation row; True when it is a new best."""
        if row is None:
            return False
        improved = "val_acc" in row and row["val_acc"] > state.best_acc
        if improved:
            state.best_acc, state.best_epoch = row["val_acc"], row["epoch"]
        row["best_acc"] = state.best_acc if "val_acc" in row else None
        state.history.append(row)
        _announce(say, row, cfg)
        if on_eval is not None and info.main:
            on_eval(row)
        return improved

    def save(best: bool, checkpoints: bool = True) -> None:
        """Logs always; last.pt (and best.pt when ``best``, or every time without validation)
        when ``checkpoints``. best.pt leaves out the optimizer state (it is for inference)."""
        if not info.main:
            return
        if checkpoints:
            ck = {
                "format": CKPT_FORMAT,
                "model_config": cfg.model.to_dict(),
                "train_config": cfg.to_dict(),
                "input_size": cfg.input_size,
                "stride": STRIDE,
                "state_dict": model.state_dict(),
                "run": {
                    "epoch": state.epoch,
                    "step": state.step,
                    "best_acc": state.best_acc,
                    "best_epoch": state.best_epoch,
                    "elapsed": time.perf_counter() - t0,
                    "history": state.history,
                },
            }
            if best or val_ds is None:
                save_checkpoint(out / "best.pt", ck)
            ck["optimizer"] = opt.state_dict()
            ck["scaler"] = scaler.state_dict() if scaler.is_enabled() else {}
            save_checkpoint(out / "last.pt", ck)
        _write_logs(out, state.history, cfg, summary())

    def summary() -> dict:
        return {
            "best_acc": state.best_acc if val_ds else None,
            "best_epoch": state.best_epoch,
            "epochs": state.epoch,
            "steps": state.step,
            "time_s": round(time.perf_counter() - t0, 2),
            "world_size": info.world,
            "val_left_out": dropped_val,
        }

    def make_row(epoch: float, parts: dict, n_parts: int, lr: float, validate: bool) -> dict:
        keys = ("total", "hm", "off", "size", "angle")
        sums = dist.all_sum([float(parts[k]) for k in keys] + [n_parts], info)  # mean over ranks
        n = max(sums[-1], 1)
        row = {
            "epoch": epoch,
            "step": state.step,
            "time_s": round(time.perf_counter() - t0, 2),
            "lr": lr,
        }
        row.update(
            {("loss" if k == "total" else k): v / n for k, v in zip(keys, sums[:-1], strict=True)}
        )
        dist.sync_buffers(model, info)
        if validate and val_ds is not None:
            t_val = time.perf_counter()
            row.update(evaluate(model, val_ds, info, cfg, max(1, per_rank * 2)))
            row["val_s"] = round(time.perf_counter() - t_val, 2)
        return row

    while state.epoch < cfg.epochs and not stop:
        epoch = state.epoch
        lr = _lr_at(cfg, epoch)
        for g in opt.param_groups:
            g["lr"] = lr
        sampler.set_epoch(epoch)
        train_ds.set_epoch(epoch)
        net.train()
        parts = {"total": 0.0, "hm": 0.0, "off": 0.0, "size": 0.0, "angle": 0.0}
        n_parts = 0
        t_ep = time.perf_counter()
        finished = True
        for i, batch in enumerate(loader):
            batch = {k: v.to(info.device, non_blocking=True) for k, v in batch.items()}
            x = batch["image"]
            if cfg.channels_last and cuda:
                x = x.contiguous(memory_format=torch.channels_last)
            with torch.autocast("cuda", enabled=cfg.amp and cuda):
                outputs = net(x)
            loss, p = total_loss(outputs, batch, cfg.loss)
            if not torch.isfinite(loss):
                raise DataError(
                    f"loss is {loss.item()} at epoch {epoch + 1} step {i + 1}; "
                    "lower --lr or check the grasps (zero or huge sizes?)"
                )
            opt.zero_grad(set_to_none=True)
            scaler.scale(loss).backward()
            scaler.step(opt)
            scaler.update()
            state.step += 1
            parts["total"] += loss.detach()
            for k, v in p.items():
                parts[k] += v
            n_parts += 1
            if cfg.log_every and (i + 1) % cfg.log_every == 0:
                rate = (i + 1) * cfg.batch_size / (time.perf_counter() - t_ep)
                say(
                    f"  epoch {epoch + 1} step {i + 1}/{steps_per_epoch} "
                    f"loss {float(parts['total']) / n_parts:.4f} ({rate:.1f} img/s)"
                )
            if cfg.time_limit_min is not None:
                spent = (
                    time.process_time() - cpu0
                    if cfg.time_clock == "cpu"
                    else time.perf_counter() - t0
                )
                late = spent > 60 * cfg.time_limit_min
                stop = dist.all_sum([float(late)], info)[0] > 0
            last = i + 1 == steps_per_epoch
            mid = bool(cfg.val_every_steps) and state.step % cfg.val_every_steps == 0
            if (mid or stop) and not last:
                frac = round(epoch + (i + 1) / steps_per_epoch, 3)
                save(record(make_row(frac, parts, n_parts, lr, True)))
                net.train()
            if stop and not last:
                finished = False
                break
        if not finished:
            break  # stopped by the time limit mid-epoch: evaluated and saved above
        state.epoch += 1
        do_val = state.epoch % cfg.val_every == 0 or state.epoch == cfg.epochs or stop
        final = state.epoch == cfg.epochs or stop
        save(
            record(make_row(state.epoch, parts, n_parts, lr, do_val)),
            checkpoints=do_val or val_ds is None or final,
        )
    if info.enabled:
        log(
            f"rank {info.rank}/{info.world}: weights {weights_digest(model)} "
            f"best_acc {state.best_acc:.6f} epochs {state.epoch} steps {state.step}"
        )
    dist.barrier(info)
    return summary()


def _progress(say, what: str) -> Callable[[int, int], None]:
    t = [time.perf_counter()]

    def show(i: int, n: int) -> None:
        if i == n or time.perf_counter() - t[0] > 10:
            say(f"  {what}: {i}/{n}")
            t[0] = time.perf_counter()

    return show


def _announce(say, row: dict, cfg: TrainConfig) -> None:
    msg = (
        f"epoch {row['epoch']}/{cfg.epochs} step {row['step']} {row['time_s']:.0f}s "
        f"loss {row['loss']:.4f} (hm {row['hm']:.3f} off {row['off']:.3f} "
        f"size {row['size']:.3f} angle {row['angle']:.3f})"
    )
    if "val_acc" in row:
        msg += (
            f" val acc {100 * row['val_acc']:.1f}% strict {100 * row['val_acc_strict']:.1f}%"
            f" best {100 * row['best_acc']:.1f}%"
        )
    say(msg)
