"""The training loop: data, model, Adam, validation by the rectangle metric, checkpoints,
logs, channels-last memory format, AMP on CUDA, DistributedDataParallel under torchrun.

Files in the run folder (written by rank 0 only, each atomically): ``config.json`` (the
resolved configuration), ``log.csv`` and ``log.json`` (one row per epoch and per mid-epoch
evaluation), ``last.pt`` (weights, optimizer, run state; written at every validation, at the
end, and every epoch when there is no validation set) and ``best.pt`` (the weights of the best
validation accuracy so far, without optimizer state; the last epoch's without validation).
``--resume`` continues from last.pt's epoch. The batch size is global: each of W processes
takes batch / W. At each validation rank 0 also draws ``curves.png``, a few validation
images with their predictions and, when asked, TensorBoard scalars (:mod:`.views`)."""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..dataset import Sample
from ..errors import DataError, UsageError
from ..outputs import atomic_write_text, check_parents
from . import dist
from .backbones import load_backbone_weights
from .checkpoint import init_from_checkpoint, resume_run, save_run
from .data import GraspAugment, GraspTorchDataset
from .evaluate import evaluate, letterboxed_batches
from .loss import total_loss
from .model import STRIDE, GRCenterNet
from .precise_bn import recompute_bn_stats
from .presets import TrainConfig
from .runlog import row_line, write_logs
from .targets import TargetConfig
from .views import TENSORBOARD, VAL_IMAGES, RunViews

LOSS_KEYS = ("total", "hm", "off", "size", "angle")
RUN_FILES = ("last.pt", "best.pt", "log.csv", "log.json", "config.json", "curves.png")
RUN_FOLDERS = (VAL_IMAGES, TENSORBOARD)


def stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _quiet(msg: str) -> None:
    """The log of ranks other than 0."""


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
    """A run's progress, saved in last.pt for ``--resume``."""

    epoch: int = 0  # epochs completed
    step: int = 0
    best_acc: float = -1.0
    best_epoch: int = 0
    elapsed: float = 0.0  # seconds, as of the last checkpoint
    history: list[dict] = field(default_factory=list)

    @classmethod
    def from_dict(cls, r: dict[str, Any]) -> RunState:
        return cls(
            r["epoch"], r["step"], r["best_acc"], r["best_epoch"], r["elapsed"], list(r["history"])
        )


def lr_at(cfg: TrainConfig, step: int, progress: float) -> float:
    """The learning rate of optimizer step ``step`` (0-based): a linear warm-up over
    ``cfg.warmup_steps``, then constant or cosine to 1 % of ``cfg.lr`` as ``progress`` (the
    fraction of the run's budget spent, see :meth:`_Run.progress_of`) goes from 0 to 1."""
    lr = cfg.lr
    if cfg.schedule == "cosine":
        p = min(max(progress, 0.0), 1.0)
        lr *= 0.01 + 0.99 * 0.5 * (1 + math.cos(math.pi * p))
    if step < cfg.warmup_steps:
        lr *= (step + 1) / cfg.warmup_steps
    return lr


def weights_digest(model: torch.nn.Module) -> str:
    h = hashlib.sha1()
    for k, v in model.state_dict().items():
        h.update(k.encode())
        h.update(v.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def prepare_out(out: Path, resume: bool, overwrite: bool) -> None:
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"output {out} exists and is not a folder")
    check_parents(out)
    if resume:
        if not (out / "last.pt").is_file():
            raise UsageError(f"`resume`: {out / 'last.pt'} not found")
        return
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise UsageError(
                f"run folder {out} is not empty "
                "(use `resume=True` to continue it or `overwrite=True`)"
            )
        for f in RUN_FILES:
            (out / f).unlink(missing_ok=True)
        for d in RUN_FOLDERS:
            shutil.rmtree(out / d, ignore_errors=True)


def train(
    train_samples: Sequence[Sample],
    val_samples: Sequence[Sample],
    cfg: TrainConfig,
    out: Path,
    resume: bool = False,
    on_eval: Callable[[dict], None] | None = None,
    log: Callable[[str], None] = stderr,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Train; returns the summary written to log.json (best accuracy, epochs, time).
    ``log(line)``: what is read, each epoch's row; ``progress(done, total)``: images
    decoded up front, then the steps of each epoch (rank 0 only, as ``log``)."""
    out = Path(out)
    info = dist.setup()
    try:
        progress = progress if info.main else None
        say = log if info.main else _quiet
        run = _start(train_samples, val_samples, cfg, out, resume, info, say, progress)
        run.progress = progress
        run.on_eval = on_eval
        run.fit()
        if info.enabled:
            log(
                f"rank {info.rank}/{info.world}: weights {weights_digest(run.model)} "
                f"best_acc {run.state.best_acc:.6f} epochs {run.state.epoch} "
                f"steps {run.state.step}"
            )
        dist.barrier(info)
        return run.summary()
    finally:
        dist.cleanup(info)


def _start(
    train_samples: Sequence[Sample],
    val_samples: Sequence[Sample],
    cfg: TrainConfig,
    out: Path,
    resume: bool,
    info: dist.DistInfo,
    say: Callable[[str], None],
    progress: Callable[[int, int], None] | None = None,
) -> _Run:
    """Check the samples, build the model, optimizer, data and loader (resuming from
    ``out/last.pt`` when ``resume``) and write config.json."""
    _set_threads(cfg, info)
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

    model = _model(cfg, info, resume)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    scaler = torch.amp.GradScaler("cuda", enabled=cfg.amp and cuda)
    state = RunState()
    if resume:
        state = RunState.from_dict(resume_run(out / "last.pt", cfg, model, opt, scaler))
        if state.epoch >= cfg.epochs:
            raise UsageError(f"`resume`: the run already has {state.epoch} of {cfg.epochs} epochs")
        say(f"resuming {out} after epoch {state.epoch}")
    net: torch.nn.Module = model
    if info.enabled:
        net = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[info.local_rank] if cuda else None
        )

    train_ds, val_ds = _datasets(train_samples, val_samples, cfg, say, progress)
    sampler: torch.utils.data.DistributedSampler = torch.utils.data.DistributedSampler(
        train_ds, num_replicas=info.world, rank=info.rank, shuffle=True, seed=cfg.seed
    )
    per_rank = cfg.batch_size // info.world
    loader = torch.utils.data.DataLoader(
        train_ds,
        batch_size=per_rank,
        sampler=sampler,
        # a last batch of 2 of 8 images would train BatchNorm on 2 images' statistics; the
        # dropped images differ every epoch (the sampler shuffles)
        drop_last=len(sampler) > per_rank,
        num_workers=cfg.workers,
        collate_fn=_collate,
        pin_memory=cuda,
        persistent_workers=False,
    )
    views = None
    if info.main:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "config.json", json.dumps(cfg.to_dict(), indent=2) + "\n")
        views = RunViews(out, cfg.pictures, cfg.tensorboard, say)
    m = cfg.model
    say(
        f"training {m.backbone} / {m.attention} / {m.decoder} / {m.angle_encoding} / "
        f"{m.channels} at {cfg.input_size} px"
        + (f" (centred {cfg.crop[0]}×{cfg.crop[1]} crop)" if cfg.crop else "")
        + f" on {len(train_ds)} images"
        + (f", validating on {len(val_ds)}" if val_ds else ", no validation")
        + (f" ({dropped_val} without positive grasps left out)" if dropped_val else "")
        + f"; {info.world} process(es) on {info.device}, {torch.get_num_threads()} threads"
    )
    return _Run(
        cfg,
        info,
        out,
        say,
        model,
        net,
        opt,
        scaler,
        state,
        train_ds,
        val_ds,
        sampler,
        loader,
        dropped_val,
        views,
    )


def _set_threads(cfg: TrainConfig, info: dist.DistInfo) -> None:
    """``cfg.threads``, or under torchrun on CPU the cores shared out between the processes."""
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    elif info.enabled and not info.device.startswith("cuda"):
        torch.set_num_threads(max(1, torch.get_num_threads() // info.world))


def _model(cfg: TrainConfig, info: dist.DistInfo, resume: bool) -> GRCenterNet:
    """The model on its device: fresh, or from backbone weights and/or ``cfg.init``."""
    model = GRCenterNet(cfg.model)
    if cfg.backbone_weights:
        load_backbone_weights(model.backbone, Path(cfg.backbone_weights))
    if cfg.init and resume:
        raise UsageError("a resumed run continues from its own last.pt: init is for new runs")
    if cfg.init:
        init_from_checkpoint(model, Path(cfg.init))
    model.to(info.device)
    if cfg.channels_last:  # CPU too: ~1.2x fewer CPU-s a step (bench/bench_train_steps.py)
        model = model.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
    return model


def _datasets(
    train_samples: Sequence[Sample],
    val_samples: Sequence[Sample],
    cfg: TrainConfig,
    say: Callable[[str], None],
    progress: Callable[[int, int], None] | None = None,
) -> tuple[GraspTorchDataset, GraspTorchDataset | None]:
    """The training set (augmented when ``cfg.augment``) and the validation set or None;
    decoded up front when ``cfg.cache``."""
    tcfg = TargetConfig(
        STRIDE,
        cfg.max_objects,
        angle_encoding=cfg.model.angle_encoding,
        regression=cfg.regression,
    )
    aug = GraspAugment(cfg.augment_pipeline) if cfg.augment else None  # see _Run.set_augment
    ch = cfg.model.channels
    size, crop = cfg.input_size, cfg.crop
    train_ds = GraspTorchDataset(train_samples, size, tcfg, aug, cfg.seed, channels=ch, crop=crop)
    val_ds = (
        GraspTorchDataset(val_samples, size, tcfg, channels=ch, crop=crop) if val_samples else None
    )
    if cfg.cache:
        for name, d in (("training", train_ds), ("validation", val_ds)):
            if d is not None:
                say(f"decoding {len(d)} {name} images")
                d.preload(progress)
    else:
        train_ds.cache = False
    return train_ds, val_ds


def _collate(items: list[dict]) -> dict:
    return {k: torch.stack([torch.as_tensor(it[k]) for it in items]) for k in items[0]}


@dataclass
class _Run:
    """One run's parts and progress, shared by the steps of the loop below."""

    cfg: TrainConfig
    info: dist.DistInfo
    out: Path
    say: Callable[[str], None]
    model: GRCenterNet  # the weights (``net`` wraps it under DDP)
    net: torch.nn.Module
    opt: torch.optim.Optimizer
    scaler: torch.amp.GradScaler
    state: RunState
    train_ds: GraspTorchDataset
    val_ds: GraspTorchDataset | None
    sampler: torch.utils.data.DistributedSampler
    loader: torch.utils.data.DataLoader
    dropped_val: int = 0
    views: RunViews | None = None  # rank 0's curves, pictures and TensorBoard scalars
    on_eval: Callable[[dict], None] | None = None
    progress: Callable[[int, int], None] | None = None  # steps of the epoch, rank 0
    t0: float = 0.0  # perf_counter at the run's start (earlier when resumed)
    cpu0: float = 0.0  # this process's CPU seconds at start, for time_clock 'cpu'
    stop: bool = False  # the time limit is reached
    spent: float = 0.0  # fraction of the time limit spent (0 without one), as of the last step
    quarter_turns: bool = False  # the curriculum's first stage is on (see set_augment)

    @property
    def cuda(self) -> bool:
        return self.info.device.startswith("cuda")

    def fit(self) -> None:
        """Train epochs until the last one or the time limit."""
        self.t0 = time.perf_counter() - self.state.elapsed
        self.cpu0 = time.process_time()
        try:
            while self.state.epoch < self.cfg.epochs and not self.stop:
                if not self.epoch():
                    break  # stopped by the time limit mid-epoch: evaluated and saved there
        finally:
            if self.views is not None:
                self.views.close()

    def progress_of(self) -> float:
        """The fraction of the run's budget spent: steps against the epochs' steps, or the
        time limit's share when that is larger (the schedule and the curriculum follow it)."""
        total = self.cfg.epochs * len(self.loader)
        return max(self.state.step / total, self.spent)

    def set_augment(self) -> None:
        """The curriculum: quarter turns and flips until ``cfg.curriculum`` of the budget, the
        default pipeline after it (set per epoch: DataLoader workers copy the dataset then)."""
        if not self.cfg.augment or not self.cfg.curriculum:
            return
        early = self.progress_of() < self.cfg.curriculum
        if early != self.quarter_turns:
            self.train_ds.augment = GraspAugment(quarter_turns=early)
            self.quarter_turns = early

    def epoch(self) -> bool:
        """Train one epoch, evaluating and saving mid-epoch when asked and at its end; False
        when the time limit stopped it before its end."""
        cfg, state = self.cfg, self.state
        epoch = state.epoch
        self.sampler.set_epoch(epoch)
        self.train_ds.set_epoch(epoch)
        self.set_augment()
        self.net.train()
        parts: dict[str, Any] = dict.fromkeys(LOSS_KEYS, 0.0)
        n_parts = 0
        t_ep = time.perf_counter()
        steps = len(self.loader)
        mid = False
        lr = lr_at(cfg, state.step, self.progress_of())
        for i, batch in enumerate(self.loader):
            lr = lr_at(cfg, state.step, self.progress_of())
            for g in self.opt.param_groups:
                g["lr"] = lr
            loss, p = self.step(batch, f"epoch {epoch + 1} step {i + 1}")
            parts["total"] += loss
            for k, v in p.items():
                parts[k] += v
            n_parts += 1
            if self.progress is not None:
                self.progress(i + 1, steps)
            if cfg.log_every and (i + 1) % cfg.log_every == 0:
                rate = (i + 1) * cfg.batch_size / (time.perf_counter() - t_ep)
                self.say(
                    f"  epoch {epoch + 1} step {i + 1}/{steps} "
                    f"loss {float(parts['total']) / n_parts:.4f} ({rate:.1f} img/s)"
                )
            if cfg.time_limit_min is not None:
                self.stop = self.late(cfg.time_limit_min)
            last = i + 1 == steps
            every = cfg.val_every_steps
            mid = bool(every and state.step % every == 0)
            if (mid or self.stop) and not last:
                frac = round(epoch + (i + 1) / steps, 3)
                self.checkpoint(frac, parts, n_parts, lr, validate=True)
                self.net.train()
            if self.stop and not last:
                return False
        state.epoch += 1
        final = state.epoch == cfg.epochs or self.stop
        # a step-based validation that falls on the epoch's last step is this row's
        do_val = state.epoch % cfg.val_every == 0 or final or mid
        self.checkpoint(
            state.epoch, parts, n_parts, lr, do_val, do_val or self.val_ds is None or final
        )
        return True

    def checkpoint(
        self,
        epoch: float,
        parts: dict,
        n_parts: int,
        lr: float,
        validate: bool,
        checkpoints: bool = True,
    ) -> None:
        """A log row, validated when ``validate``, and the checkpoints when ``checkpoints``:
        the BatchNorm statistics are re-estimated first for both (:mod:`.precise_bn`), so
        that the accuracy logged is the saved weights' own."""
        if (validate and self.val_ds is not None) or checkpoints:
            self.settle_bn()
        self.save(self.record(self.row(epoch, parts, n_parts, lr, validate)), checkpoints)

    def settle_bn(self) -> None:
        """Re-estimate BatchNorm statistics on up to ``cfg.bn_batches`` batches of this rank's
        training images, letterboxed as validation and predict see them (not augmented). Every
        rank takes as many equal batches (so the ranks' statistics, averaged in :meth:`row`,
        weigh alike and every rank keeps the same buffers)."""
        share = len(self.train_ds) // self.info.world
        per_batch = min(self.cfg.batch_size // self.info.world, share)
        n = min(self.cfg.bn_batches, share // per_batch) if per_batch else 0
        if not n:
            return
        g = torch.Generator().manual_seed(self.cfg.seed + self.state.step)
        order = torch.randperm(len(self.train_ds), generator=g).tolist()
        mine = order[self.info.rank :: self.info.world][: n * per_batch]
        batches = (x for _, x, _ in letterboxed_batches(self.train_ds, mine, per_batch))
        recompute_bn_stats(self.model, batches, self.info.device, self.cfg.channels_last)

    def step(self, batch: dict, where: str) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """One optimizer step on ``batch``; the (detached) loss and its parts."""
        batch = {k: v.to(self.info.device, non_blocking=True) for k, v in batch.items()}
        x = batch["image"]
        if self.cfg.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        with torch.autocast("cuda", enabled=self.cfg.amp and self.cuda):
            outputs = self.net(x)
        loss, p = total_loss(outputs, batch, self.cfg.loss)
        if not torch.isfinite(loss):
            raise DataError(
                f"loss is {loss.item()} at {where}; "
                "lower `lr` or check the grasps (zero or huge sizes?)"
            )
        self.opt.zero_grad(set_to_none=True)
        self.scaler.scale(loss).backward()
        self.scaler.step(self.opt)
        self.scaler.update()
        self.state.step += 1
        return loss.detach(), p

    def late(self, limit_min: float) -> bool:
        """Whether any rank has spent ``limit_min`` minutes of ``cfg.time_clock``; sets
        :attr:`spent` to the ranks' mean fraction of it (a collective: every rank calls it, so
        that every rank sets the same learning rate)."""
        if self.cfg.time_clock == "cpu":
            spent = time.process_time() - self.cpu0
        else:
            spent = time.perf_counter() - self.t0
        frac = spent / (60 * limit_min)
        total, late = dist.all_sum([frac, float(frac > 1)], self.info)
        self.spent = total / self.info.world
        return late > 0

    def row(self, epoch: float, parts: dict, n_parts: int, lr: float, validate: bool) -> dict:
        """A log row: the mean loss parts over ranks and, when ``validate``, the accuracy."""
        sums = dist.all_sum([float(parts[k]) for k in LOSS_KEYS] + [n_parts], self.info)
        n = max(sums[-1], 1)
        row: dict[str, Any] = {
            "epoch": epoch,
            "step": self.state.step,
            "time_s": round(time.perf_counter() - self.t0, 2),
            "cpu_s": round(time.process_time() - self.cpu0, 2),  # this process, since its start
            "lr": lr,
        }
        row.update(
            {
                ("loss" if k == "total" else k): v / n
                for k, v in zip(LOSS_KEYS, sums[:-1], strict=True)
            }
        )
        dist.sync_buffers(self.model, self.info)
        if validate and self.val_ds is not None:
            t_val = time.perf_counter()
            batch = max(1, self.cfg.batch_size // self.info.world * 2)
            row.update(evaluate(self.model, self.val_ds, self.info, self.cfg, batch))
            row["val_s"] = round(time.perf_counter() - t_val, 2)
        return row

    def record(self, row: dict) -> bool:
        """Add an evaluation row to the history and the best; True when it is a new best."""
        state = self.state
        improved = "val_acc" in row and row["val_acc"] > state.best_acc
        if improved:
            state.best_acc, state.best_epoch = row["val_acc"], row["epoch"]
        row["best_acc"] = state.best_acc if "val_acc" in row else None
        state.history.append(row)
        self.say(row_line(row, self.cfg.epochs))
        if self.views is not None:
            self.views.row(row, state.history, self.model, self.val_ds, self.info.device)
        if self.on_eval is not None and self.info.main:
            self.on_eval(row)
        return improved

    def save(self, best: bool, checkpoints: bool = True) -> None:
        """Rank 0: the logs always; last.pt (and best.pt when ``best``, or every time without
        validation) when ``checkpoints``."""
        if not self.info.main:
            return
        if checkpoints:
            self.state.elapsed = time.perf_counter() - self.t0
            run = asdict(self.state)
            save_run(
                self.out,
                self.cfg,
                self.model,
                run,
                self.opt,
                self.scaler,
                best=best or self.val_ds is None,
            )
        write_logs(self.out, self.state.history, self.cfg, self.summary())

    def summary(self) -> dict:
        """The run's summary, as written to log.json and returned by :func:`train`."""
        state = self.state
        return {
            "best_acc": state.best_acc if self.val_ds else None,
            "best_epoch": state.best_epoch,
            "epochs": state.epoch,
            "steps": state.step,
            "time_s": round(time.perf_counter() - self.t0, 2),
            "world_size": self.info.world,
            "val_left_out": self.dropped_val,
        }
